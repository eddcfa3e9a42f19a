//! `claydem bench --speed-error` (issue #7): what each resolution knob costs in wall time and what
//! it buys in accuracy of Cc, Cs and the e–log σ′ curve.
//!
//! The reference scene (50 % montmorillonite, random fabric, seed 1) runs on a ladder of rungs,
//! each changing one knob of the base setting (base particles, the job spec's defaults otherwise:
//! see [`settings`]), plus the theory model. The errors are measured against a dedicated
//! **reference rung** at the finest settings of the ladder: particles ×4 with tolerance 1e-5, the
//! other knobs at their defaults. Every DEM run uses one solver thread and the runs are
//! sequential, so each wall time is that of one run alone.

use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use crate::dem::spec::{JobSpec, Model, Scheme, StripRule};
use crate::dem::{self, JobResult};

mod plot;
mod report;

pub use plot::plot;
#[cfg(test)]
use plot::{wrap, INDENT};
use report::fixed4;
pub use report::{cell, notes, size_note, spread, table};

/// What to run.
#[derive(Debug, Clone)]
pub struct Options {
    /// Particles of the base rung (the issue's reference scene has 1000).
    pub base_particles: u32,
    /// Overrides `solver.max_steps_per_stage` on every rung.
    pub max_steps: Option<u64>,
    /// Loading stages, kPa (default: the spec default).
    pub stages_kpa: Option<Vec<f64>>,
    /// Unloading stages, kPa (default: the spec default).
    pub unloading_kpa: Option<Vec<f64>>,
    /// Seeds at the base resolution for the spread (seed 1, 2, ...).
    pub seeds: u64,
    /// Step budget per stage of the reference rung; `None`: the larger of the spec default and
    /// the step-budget rung's, so the finest run is also the one with the most steps.
    pub reference_max_steps: Option<u64>,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            base_particles: 1000,
            max_steps: None,
            stages_kpa: None,
            unloading_kpa: None,
            seeds: 3,
            reference_max_steps: None,
        }
    }
}

/// One rung of the ladder: a label and the spec it runs.
#[derive(Debug, Clone)]
pub struct Rung {
    pub name: String,
    pub spec: JobSpec,
}

/// The measured outcome of one rung.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub name: String,
    pub wall_s: f64,
    pub segment_steps: u64,
    pub cc: Option<f64>,
    pub cs: Option<f64>,
    /// (target stress kPa, void ratio) per stage.
    pub curve: Vec<(f64, f64)>,
    pub converged: usize,
    pub stages: usize,
}

impl Outcome {
    pub fn from_result(name: &str, wall_s: f64, r: &JobResult) -> Self {
        Self {
            name: name.to_string(),
            wall_s,
            segment_steps: r.segment_steps,
            cc: r.cc.as_ref().map(|f| f.value),
            cs: r.cs.as_ref().map(|f| f.value),
            curve: r
                .curve
                .iter()
                .map(|p| (p.stress_kpa, p.void_ratio))
                .collect(),
            converged: r.curve.iter().filter(|p| p.converged).count(),
            stages: r.curve.len(),
        }
    }
}

/// Errors of one outcome against the reference; `None` where undefined.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Errors {
    pub cc_rel: Option<f64>,
    pub cs_rel: Option<f64>,
    pub max_de: Option<f64>,
}

/// |x − r| / |r|; `None` when either is missing or not finite, or r = 0.
pub fn relative_error(x: Option<f64>, r: Option<f64>) -> Option<f64> {
    let (x, r) = (x?, r?);
    let e = (x - r).abs() / r.abs();
    (r != 0.0 && e.is_finite()).then_some(e)
}

/// max |e − e_ref| over the stages; `None` unless both curves have the same stages.
pub fn max_void_ratio_error(curve: &[(f64, f64)], reference: &[(f64, f64)]) -> Option<f64> {
    if curve.is_empty() || curve.len() != reference.len() {
        return None;
    }
    let mut worst: f64 = 0.0;
    for (a, b) in curve.iter().zip(reference) {
        if (a.0 - b.0).abs() > 1e-9 * b.0.abs().max(1.0) {
            return None;
        }
        worst = worst.max((a.1 - b.1).abs());
    }
    worst.is_finite().then_some(worst)
}

pub fn errors(o: &Outcome, reference: &Outcome) -> Errors {
    Errors {
        cc_rel: relative_error(o.cc, reference.cc),
        cs_rel: relative_error(o.cs, reference.cs),
        max_de: max_void_ratio_error(&o.curve, &reference.curve),
    }
}

/// Sample mean and standard deviation (n − 1) of the finite values; `None` below two values.
pub fn mean_std(values: &[Option<f64>]) -> Option<(f64, f64)> {
    let v: Vec<f64> = values
        .iter()
        .flatten()
        .copied()
        .filter(|x| x.is_finite())
        .collect();
    if v.len() < 2 {
        return None;
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
    Some((mean, var.sqrt()))
}

/// The base spec of the ladder: the reference scene at `opts`' scale, one solver thread.
pub fn base_spec(opts: &Options) -> JobSpec {
    let mut s = JobSpec::default();
    s.name = "speed-error".into();
    s.model = Model::Dem;
    s.mixture.montmorillonite_fraction = 0.5;
    s.sample.fabric = crate::dem::spec::Fabric::Random;
    s.sample.particles = opts.base_particles.max(1);
    s.sample.seed = 1;
    s.solver.threads = Some(1);
    if let Some(n) = opts.max_steps {
        s.solver.max_steps_per_stage = n;
    }
    if let Some(st) = &opts.stages_kpa {
        s.loading.stages_kpa = st.clone();
    }
    if let Some(u) = &opts.unloading_kpa {
        s.loading.unloading_kpa = u.clone();
    }
    s
}

/// The solver settings of a rung in words: tolerance, strips per face, time-step factor, scheme,
/// strip rule.
pub fn settings(s: &JobSpec) -> String {
    let strips = s
        .solver
        .strips_per_face
        .map_or("default strips".to_string(), |n| {
            format!("{n} strips per face")
        });
    let scheme = match s.solver.scheme {
        Scheme::Cundall => "Cundall damping",
        Scheme::Adaptive => "adaptive Cundall damping",
        Scheme::Fire => "FIRE",
    };
    format!(
        "tol {:.0e}, {strips}, dt {}, {scheme}, {} strip rule",
        s.solver.tolerance,
        s.solver.time_step_factor(),
        s.solver.strip_rule.name()
    )
}

fn scaled(p: u32, f: f64) -> u32 {
    ((p as f64 * f).round() as u32).max(1)
}

/// The reference rung's step budget: the option's, else the larger of the spec default and
/// `raised` (the step-budget rung's).
fn reference_budget(opts: &Options, raised: u64) -> u64 {
    opts.reference_max_steps
        .unwrap_or_else(|| raised.max(crate::dem::spec::SolverSpec::default().max_steps_per_stage))
}

/// The rungs, the reference rung first and the base rung second. Knobs at their base value are
/// not repeated (the base rung stands for them).
pub fn ladder(opts: &Options) -> Vec<Rung> {
    let base = base_spec(opts);
    let p = base.sample.particles;
    let with = |name: String, f: &dyn Fn(&mut JobSpec)| {
        let mut spec = base.clone();
        f(&mut spec);
        Rung { name, spec }
    };
    let budget = base.solver.max_steps_per_stage;
    let more = budget.saturating_mul(5) / 2;
    let ref_budget = reference_budget(opts, more);
    let mut rungs = vec![
        with(
            format!(
                "reference: particles ×4 ({}), tolerance 1e-5, step budget {ref_budget}",
                scaled(p, 4.0)
            ),
            &|s| {
                s.sample.particles = scaled(p, 4.0);
                s.solver.tolerance = 1e-5;
                s.solver.max_steps_per_stage = ref_budget;
            },
        ),
        with(format!("base: {p} particles, {}", settings(&base)), &|_| {}),
    ];
    for (label, f) in [("¼", 0.25), ("½", 0.5), ("2", 2.0), ("4", 4.0)] {
        rungs.push(with(
            format!("particles ×{label} ({})", scaled(p, f)),
            &|s| s.sample.particles = scaled(p, f),
        ));
    }
    for tol in [1e-2, 1e-3, 1e-5] {
        rungs.push(with(format!("tolerance {tol:.0e}"), &|s| {
            s.solver.tolerance = tol
        }));
    }
    for n in [4, 8] {
        rungs.push(with(format!("strips per face {n}"), &|s| {
            s.solver.strips_per_face = Some(n)
        }));
    }
    // A larger step budget: whether stages that end on the budget were near their equilibrium.
    rungs.push(with(format!("step budget ×2.5 ({more})"), &|s| {
        s.solver.max_steps_per_stage = more
    }));
    let dt0 = base.solver.time_step_factor();
    for dt in [0.5 * dt0, 1.5 * dt0] {
        // Rounded for the label: 1.5 × 0.35 prints as 0.5249999999999999.
        let label = (dt * 1e4).round() / 1e4;
        rungs.push(with(format!("time-step factor {label}"), &|s| {
            s.solver.time_step_factor = Some(dt)
        }));
    }
    // The other relaxation schemes, each at its own default time-step factor.
    for other in Scheme::ALL {
        if other != base.solver.scheme {
            rungs.push(with(format!("scheme {}", other.name()), &|s| {
                s.solver.scheme = other;
                s.solver.time_step_factor = None;
            }));
        }
    }
    for rule in StripRule::ALL {
        if rule != base.solver.strip_rule {
            rungs.push(with(format!("strip rule {}", rule.name()), &|s| {
                s.solver.strip_rule = rule
            }));
        }
    }
    rungs.push(with("theory model".into(), &|s| s.model = Model::Theory));
    rungs
}

/// The extra seeds of the base rung (seed 1 is the base rung itself).
pub fn seed_specs(opts: &Options) -> Vec<JobSpec> {
    (2..=opts.seeds.max(1))
        .map(|seed| {
            let mut s = base_spec(opts);
            s.sample.seed = seed;
            s
        })
        .collect()
}

/// Run the ladder, write the markdown report at `out` and its SVG beside it; return the markdown.
pub fn run(opts: &Options, command_line: &str, out: &Path) -> Result<String, String> {
    let rungs = ladder(opts);
    let seeds = seed_specs(opts);
    for s in rungs.iter().map(|r| &r.spec).chain(&seeds) {
        s.validate().map_err(|e| format!("spec: {e}"))?;
    }
    let total = rungs.len() + seeds.len();
    let load = std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|l| l.split_whitespace().next().map(str::to_string));
    let cancel = AtomicBool::new(false);
    let mut done = 0usize;
    let mut measure = |name: &str, spec: &JobSpec| -> Result<Outcome, String> {
        let start = Instant::now();
        let r = dem::run(spec, &mut |_: &dem::Progress| {}, &cancel)
            .map_err(|e| format!("{name}: {e}"))?;
        let o = Outcome::from_result(name, start.elapsed().as_secs_f64(), &r);
        done += 1;
        eprintln!(
            "[{done}/{total}] {name}: {:.2} s, {}/{} stages converged, Cc {}, Cs {}",
            o.wall_s,
            o.converged,
            o.stages,
            cell(o.cc, fixed4),
            cell(o.cs, fixed4)
        );
        Ok(o)
    };
    let mut outcomes = Vec::new();
    for r in &rungs {
        outcomes.push(measure(&r.name, &r.spec)?);
    }
    let mut seed_runs = vec![outcomes[1].clone()];
    for s in &seeds {
        seed_runs.push(measure(&format!("base, seed {}", s.sample.seed), s)?);
    }
    let reference = outcomes[0].clone();
    let svg = out.with_extension("svg");
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let floor = mean_std(&seed_runs.iter().map(|o| o.cc).collect::<Vec<_>>())
        .and_then(|(_, s)| relative_error(reference.cc.map(|r| r + s), reference.cc));
    plot(&outcomes, &reference, floor, &svg)?;
    let base = base_spec(opts);
    let dem_outcomes: Vec<&Outcome> = rungs
        .iter()
        .zip(&outcomes)
        .filter(|(r, _)| r.spec.model == Model::Dem)
        .map(|(_, o)| o)
        .chain(seed_runs.iter().skip(1))
        .collect();
    let sizes: Vec<(u32, &Outcome)> = rungs
        .iter()
        .zip(&outcomes)
        .filter(|(r, _)| {
            let mut s = r.spec.clone();
            s.sample.particles = base.sample.particles;
            s == base
        })
        .map(|(r, o)| (r.spec.sample.particles, o))
        .collect();
    let svg_name = svg
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let md = format!(
        "# Speed against error (issue #7)\n\n\
         Generated by:\n\n```\n{command_line}\n```\n\n\
         Machine: {} logical cores ({} physical), load average {} at the start; runs are \
         sequential, each DEM run on one solver thread (`solver.threads = 1`); wall time is \
         measured around each `dem::run` call. Solver revision {} (`dem::REVISION`).\n\n\
         Scene: model dem, 50 % montmorillonite, random fabric, seed 1, base {} particles, \
         loading {:?} kPa, unloading {:?} kPa, step budget {} per stage on every rung but the one that raises it. \
         Each rung changes one knob of the base ({}); the **reference** is a dedicated rung \
         with particles ×4, tolerance 1e-5 and a step budget of {} a stage, the base's other \
         settings unchanged. Errors are \
         against the reference; \"–\" marks an index that is missing (or undefined) for that \
         run.\n\n\
         {}\n{}\n{}\n![]({svg_name})\n",
        num_cpus::get(),
        num_cpus::get_physical(),
        load.as_deref().unwrap_or("unknown"),
        dem::REVISION,
        base.sample.particles,
        base.loading.stages_kpa,
        base.loading.unloading_kpa,
        base.solver.max_steps_per_stage,
        settings(&base),
        rungs[0].spec.solver.max_steps_per_stage,
        table(&outcomes, &reference),
        spread(&seed_runs, &reference),
        notes(opts, &dem_outcomes, &reference, &seed_runs, &sizes),
    );
    std::fs::write(out, &md).map_err(|e| format!("{}: {e}", out.display()))?;
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(name: &str, cc: Option<f64>, cs: Option<f64>, es: &[f64]) -> Outcome {
        Outcome {
            name: name.into(),
            wall_s: 1.5,
            segment_steps: 1000,
            cc,
            cs,
            curve: es
                .iter()
                .enumerate()
                .map(|(i, &e)| (10.0 * (i + 1) as f64, e))
                .collect(),
            converged: 1,
            stages: es.len(),
        }
    }

    #[test]
    fn a_rung_identical_to_the_reference_has_zero_error() {
        let r = outcome("ref", Some(0.8), Some(-0.07), &[3.0, 2.5, 2.6]);
        let e = errors(&r.clone(), &r);
        assert_eq!(e.cc_rel, Some(0.0));
        assert_eq!(e.cs_rel, Some(0.0));
        assert_eq!(e.max_de, Some(0.0));
    }

    #[test]
    fn errors_are_relative_and_the_curve_error_is_the_worst_stage() {
        let r = outcome("ref", Some(0.8), Some(-0.1), &[3.0, 2.5, 2.6]);
        let o = outcome("o", Some(0.6), Some(-0.15), &[3.1, 2.0, 2.6]);
        let e = errors(&o, &r);
        assert!((e.cc_rel.unwrap() - 0.25).abs() < 1e-12);
        assert!((e.cs_rel.unwrap() - 0.5).abs() < 1e-12);
        assert!((e.max_de.unwrap() - 0.5).abs() < 1e-12);
        // Different stages: no curve error.
        let short = outcome("s", Some(0.8), None, &[3.0, 2.5]);
        assert_eq!(errors(&short, &r).max_de, None);
        assert_eq!(relative_error(Some(1.0), Some(0.0)), None);
        assert_eq!(relative_error(Some(f64::NAN), Some(1.0)), None);
    }

    #[test]
    fn missing_indices_render_as_a_dash_and_every_cell_is_finite() {
        let r = outcome("ref", Some(0.8), None, &[3.0, 2.5]);
        let o = outcome("no cc", None, Some(f64::INFINITY), &[3.0, 2.4]);
        let t = table(&[r.clone(), o], &r);
        let row = t.lines().find(|l| l.starts_with("| 2 | no cc")).unwrap();
        let cells: Vec<&str> = row.split(" | ").collect();
        // Cc, its error, Cs and its error are all "–".
        assert_eq!(&cells[5..9], ["–", "–", "–", "–"]);
        assert!(row.contains("1.00e-1"), "{row}");
        assert!(!t.contains("NaN") && !t.contains("inf"), "{t}");
        assert_eq!(cell(None, fixed4), "–");
        assert_eq!(cell(Some(f64::NAN), fixed4), "–");
        assert_eq!(t.lines().count(), 4);
    }

    #[test]
    fn the_size_note_compares_the_range_of_cc_with_the_seed_spread() {
        let o = |cc| outcome("n", Some(cc), None, &[1.0]);
        let (a, b, c) = (o(0.2), o(0.5), o(1.2));
        let sizes = [(40, &c), (10, &a), (20, &b)];
        let tight = [o(0.50), o(0.52), o(0.48)];
        let note = size_note(&sizes, &tight);
        assert!(
            note.contains("10 → 0.2000, 20 → 0.5000, 40 → 1.2000"),
            "{note}"
        );
        assert!(note.contains("has not converged"), "{note}");
        let wide = [o(0.0), o(1.0), o(2.0)];
        assert!(size_note(&sizes, &wide).contains("no effect"));
        assert_eq!(size_note(&sizes[..2], &tight), "");
    }

    #[test]
    fn spread_is_the_sample_standard_deviation() {
        let (m, s) = mean_std(&[Some(1.0), Some(2.0), Some(3.0), None]).unwrap();
        assert!((m - 2.0).abs() < 1e-12 && (s - 1.0).abs() < 1e-12);
        assert_eq!(mean_std(&[Some(1.0), None]), None);
        let r = outcome("ref", Some(2.0), None, &[1.0]);
        let seeds = [
            outcome("a", Some(1.0), None, &[1.0]),
            outcome("b", Some(3.0), None, &[1.0]),
        ];
        let text = spread(&seeds, &r);
        assert!(text.contains("std 1.4142"), "{text}");
        assert!(
            text.contains("Cs over 2 seeds at the base resolution: mean –"),
            "{text}"
        );
    }

    #[test]
    fn the_ladder_has_every_family_and_a_finest_reference() {
        let opts = Options {
            base_particles: 40,
            max_steps: Some(100),
            ..Options::default()
        };
        let rungs = ladder(&opts);
        assert_eq!(rungs.len(), 19);
        let reference = &rungs[0].spec;
        assert_eq!(reference.sample.particles, 160);
        assert_eq!(reference.solver.tolerance, 1e-5);
        assert_eq!(
            reference.solver.max_steps_per_stage, 50_000,
            "the reference has the spec default's budget, the most of any rung"
        );
        assert!(rungs[1..].iter().all(|r| r.spec.solver.threads == Some(1)
            && r.spec.validate().is_ok()
            && r.spec.solver.max_steps_per_stage
                == if r.name.starts_with("step budget") {
                    250
                } else {
                    100
                }));
        let given = Options {
            reference_max_steps: Some(7),
            ..opts.clone()
        };
        assert_eq!(ladder(&given)[0].spec.solver.max_steps_per_stage, 7);
        let big = Options {
            max_steps: Some(40_000),
            ..opts.clone()
        };
        assert_eq!(
            ladder(&big)[0].spec.solver.max_steps_per_stage,
            100_000,
            "at least the step-budget rung's"
        );
        assert_eq!(rungs[2].spec.sample.particles, 10);
        // The base rung says what it runs.
        let base = &rungs[1];
        assert!(base.name.contains(&settings(&base.spec)), "{}", base.name);
        // One rung for each scheme and each strip rule the base does not run: a family's rungs
        // and the base together run every variant once (the names, sorted).
        let covered = |family: &str, name: &dyn Fn(&JobSpec) -> &'static str| {
            let mut names: Vec<&str> = rungs
                .iter()
                .filter(|r| r.name.starts_with(family))
                .map(|r| name(&r.spec))
                .chain([name(&base.spec)])
                .collect();
            names.sort();
            names
        };
        assert_eq!(
            covered("scheme", &|s| s.solver.scheme.name()),
            ["adaptive", "cundall", "fire"]
        );
        assert_eq!(
            covered("strip rule", &|s| s.solver.strip_rule.name()),
            ["conservative", "hybrid", "ray"]
        );
        assert_eq!(rungs.last().unwrap().spec.model, Model::Theory);
        assert_eq!(seed_specs(&opts).len(), 2);
        // Time-step labels are short decimals, not the round-off of 1.5 × 0.35.
        let dts: Vec<&str> = rungs
            .iter()
            .filter_map(|r| r.name.strip_prefix("time-step factor "))
            .collect();
        assert_eq!(dts, ["0.175", "0.525"]);
    }

    #[test]
    fn the_plot_is_an_svg_and_tolerates_no_points() {
        let dir = tempfile::tempdir().unwrap();
        let r = outcome("ref", Some(0.8), None, &[1.0]);
        let o = outcome("o", Some(0.7), None, &[1.0]);
        let p = dir.path().join("a.svg");
        plot(&[r.clone(), o], &r, Some(0.05), &p).unwrap();
        assert!(std::fs::read_to_string(&p).unwrap().contains("<svg"));
        let q = dir.path().join("b.svg");
        plot(
            std::slice::from_ref(&r),
            &outcome("none", None, None, &[]),
            None,
            &q,
        )
        .unwrap();
        assert!(std::fs::read_to_string(&q).unwrap().contains("<svg"));
    }

    #[test]
    fn key_lines_wrap_at_spaces_and_keep_every_word() {
        let name = "2: base: 20 particles, tol 1e-4, default strips, dt 0.35, adaptive Cundall \
                    damping, hybrid strip rule";
        let lines = wrap(name, 50);
        assert!(lines.len() > 1, "{lines:?}");
        assert!(lines.iter().all(|l| l.chars().count() <= 50), "{lines:?}");
        assert!(
            lines[1..].iter().all(|l| l.starts_with(INDENT)),
            "{lines:?}"
        );
        let words: Vec<&str> = lines.iter().flat_map(|l| l.split_whitespace()).collect();
        assert_eq!(words, name.split_whitespace().collect::<Vec<_>>());
        assert_eq!(wrap("3: particles ×¼ (5)", 50), ["3: particles ×¼ (5)"]);
    }
}
