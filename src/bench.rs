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
    /// Neighbour-list rebuilds during the measured steps: each costs a few steps, and one body
    /// moving half the skin triggers it for all, so larger samples rebuild more often.
    pub rebuilds: u64,
}

/// Run `steps` relaxation steps of a random 50 % mixture with `particles` plates on `threads`
/// under `scheme` (at that scheme's default time-step factor) and the strip rule `rule`, after
/// the first step (which builds the neighbour list) and `warmup` more, none of them timed.
/// Without a warm-up the steps are those of the loose placement falling into its first stage,
/// when plates move by the displacement cap and the list is rebuilt every few steps; a stage
/// spends most of its steps later, settling slowly.
pub fn throughput(
    particles: u32,
    threads: usize,
    steps: u64,
    warmup: u64,
    scheme: Scheme,
    rule: StripRule,
) -> Result<Row, String> {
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
    pool.install(|| {
        let (mut scene, _) = Scene::build(&spec).map_err(|e| e.to_string())?;
        let stress = spec.loading.stages_kpa[0] * 1e3;
        for _ in 0..=warmup {
            scene.step(Some(stress));
        }
        let builds0 = scene.inter.builds;
        let start = Instant::now();
        let mut evals = 0u64;
        for _ in 0..steps {
            scene.step(Some(stress));
            evals += scene.forces.pair_evaluations;
        }
        let seconds = start.elapsed().as_secs_f64();
        let n = scene.bodies.len();
        Ok(Row {
            segments: n,
            threads,
            steps,
            seconds,
            segment_steps_per_s: (n as u64 * steps) as f64 / seconds,
            pair_evals_per_s: evals as f64 / seconds,
            rebuilds: scene.inter.builds - builds0,
        })
    })
}

/// Least-squares slope of ln(cost per step) against ln(N).
pub fn scaling_exponent(rows: &[Row]) -> f64 {
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| ((r.segments as f64).ln(), (r.seconds / r.steps as f64).ln()))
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
    scheme: Scheme,
    rule: StripRule,
) -> Result<String, String> {
    let name = format!("{scheme:?}").to_lowercase();
    let rule_name = format!("{rule:?}").to_lowercase();
    let mut out = format!(
        "Relaxation scheme: {name}; strip rule: {rule_name}; {steps} steps timed after 1 + {warmup} untimed.\n\n| segments | threads | steps | wall s | segment-steps/s | pair evaluations/s | list rebuilds |\n|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    let mut one = Vec::new();
    let mut speedups = Vec::new();
    for &p in particle_counts {
        let r1 = throughput(p, 1, steps, warmup, scheme, rule)?;
        let r2 = throughput(p, 2, steps, warmup, scheme, rule)?;
        for r in [r1, r2] {
            out.push_str(&format!(
                "| {} | {} | {} | {:.2} | {:.3e} | {:.3e} | {} |\n",
                r.segments,
                r.threads,
                r.steps,
                r.seconds,
                r.segment_steps_per_s,
                r.pair_evals_per_s,
                r.rebuilds
            ));
        }
        speedups.push((r1.segments, r1.seconds / r2.seconds));
        one.push(r1);
    }
    if one.len() >= 2 {
        out.push_str(&format!(
            "\nFitted exponent of cost per step against N (1 thread): {:.2}\n",
            scaling_exponent(&one)
        ));
    }
    for (n, s) in speedups {
        out.push_str(&format!("2-thread speedup at {n} segments: {s:.2}\n"));
    }
    Ok(out)
}
