//! `claydem bench`: DEM throughput against assembly size and thread count, as a markdown table;
//! `claydem bench --speed-error`: see [`speed_error`].

pub mod speed_error;

use std::time::Instant;

use crate::dem::oedometer::Scene;
use crate::dem::spec::{JobSpec, Model, Scheme, StripRule};

/// One measured row.
#[derive(Debug, Clone, Copy)]
pub struct Row {
    pub segments: usize,
    pub threads: usize,
    pub steps: u64,
    pub seconds: f64,
    pub segment_steps_per_s: f64,
    pub pair_evals_per_s: f64,
    /// Neighbour-list rebuilds during the measured steps: each costs about half a step, and the two
    /// bodies that moved most trigger it for all, so larger samples rebuild more often.
    pub rebuilds: u64,
    /// Wall time of those rebuilds, s.
    pub rebuild_seconds: f64,
}

/// A random 50 % mixture with `particles` plates on its own pool of `threads`, under `scheme`
/// (at that scheme's default time-step factor) and the strip rule `rule`, loaded by the first
/// stage's stress, stepped in timed windows.
struct Sample {
    pool: rayon::ThreadPool,
    scene: Scene,
    stress: f64,
    threads: usize,
}

impl Sample {
    fn new(
        particles: u32,
        threads: usize,
        scheme: Scheme,
        rule: StripRule,
    ) -> Result<Self, String> {
        let mut spec = JobSpec {
            model: Model::Dem,
            ..JobSpec::default()
        };
        spec.sample.particles = particles;
        spec.solver.scheme = scheme;
        spec.solver.strip_rule = rule;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| e.to_string())?;
        let (scene, _) = pool
            .install(|| Scene::build(&spec))
            .map_err(|e| e.to_string())?;
        Ok(Sample {
            pool,
            scene,
            stress: spec.loading.stages_kpa[0] * 1e3,
            threads,
        })
    }

    /// `steps` untimed steps.
    fn advance(&mut self, steps: u64) {
        let (scene, stress) = (&mut self.scene, self.stress);
        self.pool.install(|| {
            for _ in 0..steps {
                scene.step(Some(stress));
            }
        });
    }

    /// `steps` timed steps, as a row.
    fn window(&mut self, steps: u64) -> Row {
        let (scene, stress) = (&mut self.scene, self.stress);
        let (builds0, build_s0) = (scene.inter.builds, scene.inter.build_seconds);
        let (seconds, evals) = self.pool.install(|| {
            let start = Instant::now();
            let mut evals = 0u64;
            for _ in 0..steps {
                scene.step(Some(stress));
                evals += scene.forces.pair_evaluations;
            }
            (start.elapsed().as_secs_f64(), evals)
        });
        let n = scene.bodies.len();
        Row {
            segments: n,
            threads: self.threads,
            steps,
            seconds,
            segment_steps_per_s: (n as u64 * steps) as f64 / seconds,
            pair_evals_per_s: evals as f64 / seconds,
            rebuilds: scene.inter.builds - builds0,
            rebuild_seconds: scene.inter.build_seconds - build_s0,
        }
    }
}

/// One sample of `particles` plates on 1 and on 2 threads: the first step (which builds the
/// neighbour list) and `warmup` more untimed, then `repeats` windows of `steps` steps each, the
/// two thread counts taking turns window by window so that a slow spell of the machine falls on
/// both. The runs are deterministic, so window w does the same work on both thread counts (but
/// not the same as window w + 1: the list rebuilds come and go); the rows are those of the one
/// window that took least time on both together, the least disturbed by the machine
/// (interruptions only ever lengthen a window).
/// Without a warm-up the steps are those of the loose placement falling into its first stage,
/// when plates move by the displacement cap and the list is rebuilt every few steps; a stage
/// spends most of its steps later, settling slowly.
pub fn throughput(
    particles: u32,
    steps: u64,
    warmup: u64,
    repeats: u32,
    scheme: Scheme,
    rule: StripRule,
) -> Result<(Row, Row), String> {
    let mut one = Sample::new(particles, 1, scheme, rule)?;
    let mut two = Sample::new(particles, 2, scheme, rule)?;
    one.advance(1 + warmup);
    two.advance(1 + warmup);
    let total = |(a, b): &(Row, Row)| a.seconds + b.seconds;
    let mut best: Option<(Row, Row)> = None;
    for _ in 0..repeats.max(1) {
        let pair = (one.window(steps), two.window(steps));
        if best.as_ref().is_none_or(|b| total(&pair) < total(b)) {
            best = Some(pair);
        }
    }
    best.ok_or_else(|| "no window was timed".to_string())
}

/// Least-squares slope of ln(cost per step) against ln(N), the cost being each row's wall
/// time less `minus(row)` seconds.
pub fn scaling_exponent(rows: &[Row], minus: impl Fn(&Row) -> f64) -> f64 {
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| {
            let cost = (r.seconds - minus(r)) / r.steps as f64;
            ((r.segments as f64).ln(), cost.ln())
        })
        .collect();
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    sxy / sxx
}

/// The markdown report of a throughput sweep.
pub fn report(
    particle_counts: &[u32],
    steps: u64,
    warmup: u64,
    repeats: u32,
    scheme: Scheme,
    rule: StripRule,
) -> Result<String, String> {
    let name = format!("{scheme:?}").to_lowercase();
    let rule_name = format!("{rule:?}").to_lowercase();
    let mut out = format!(
        "Relaxation scheme: {name}; strip rule: {rule_name}; 1 + {warmup} steps untimed, then {repeats} windows of {steps} steps, 1 and 2 threads taking turns; each size's rows are its window that took least time on both.\n\n| segments | threads | steps | wall s | segment-steps/s | pair evaluations/s | list rebuilds | of the wall s, rebuilding |\n|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    let mut one = Vec::new();
    let mut speedups = Vec::new();
    for &p in particle_counts {
        let (r1, r2) = throughput(p, steps, warmup, repeats, scheme, rule)?;
        for r in [r1, r2] {
            out.push_str(&format!(
                "| {} | {} | {} | {:.2} | {:.3e} | {:.3e} | {} | {:.2} |\n",
                r.segments,
                r.threads,
                r.steps,
                r.seconds,
                r.segment_steps_per_s,
                r.pair_evals_per_s,
                r.rebuilds,
                r.rebuild_seconds
            ));
        }
        speedups.push((r1.segments, r1.seconds / r2.seconds));
        one.push(r1);
    }
    if one.len() >= 2 {
        out.push_str(&format!(
            "\nFitted exponent of cost per step against N (1 thread): {:.2}; without the list rebuilds: {:.2} (a larger sample rebuilds more often: the two bodies that moved most trigger it for all)\n",
            scaling_exponent(&one, |_| 0.0),
            scaling_exponent(&one, |r| r.rebuild_seconds)
        ));
    }
    for (n, s) in speedups {
        out.push_str(&format!("2-thread speedup at {n} segments: {s:.2}\n"));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A toy sweep: one row per thread count, both of the same sample, every figure finite and
    /// positive, and the windows named in the header.
    #[test]
    fn the_throughput_table_has_a_row_per_thread_count_of_one_sample() {
        let (one, two) = throughput(4, 3, 2, 2, Scheme::Cundall, StripRule::Hybrid).unwrap();
        assert_eq!((one.threads, two.threads), (1, 2));
        assert_eq!(one.segments, two.segments);
        // One window of one deterministic run: the same rebuilds on both thread counts.
        assert_eq!(one.rebuilds, two.rebuilds);
        for r in [one, two] {
            assert_eq!(r.steps, 3);
            for x in [r.seconds, r.segment_steps_per_s, r.pair_evals_per_s] {
                assert!(x.is_finite() && x > 0.0, "{r:?}");
            }
            assert!(
                (0.0..=r.seconds).contains(&r.rebuild_seconds),
                "the rebuilds take part of the window: {r:?}"
            );
        }
        let md = report(&[4, 8], 3, 0, 2, Scheme::Cundall, StripRule::Ray).unwrap();
        assert!(md.contains("2 windows of 3 steps"), "{md}");
        assert_eq!(
            md.lines()
                .filter(|l| l.starts_with("| ") && !l.starts_with("| segments"))
                .count(),
            4,
            "{md}"
        );
        assert!(md.contains("Fitted exponent"), "{md}");
        assert!(md.contains("without the list rebuilds"), "{md}");
    }
}
