//! The speed-error report's markdown: the table of rungs, the seed spread and the notes drawn
//! from what the outcomes show.

use super::{errors, mean_std, relative_error, Options, Outcome};

/// A number for the table, or "–" when missing or not finite.
pub fn cell(v: Option<f64>, fmt: impl Fn(f64) -> String) -> String {
    match v {
        Some(x) if x.is_finite() => fmt(x),
        _ => "–".to_string(),
    }
}

pub(super) fn sci(x: f64) -> String {
    format!("{x:.2e}")
}

pub(super) fn fixed4(x: f64) -> String {
    format!("{x:.4}")
}

/// The markdown table of `outcomes` against `reference`.
pub fn table(outcomes: &[Outcome], reference: &Outcome) -> String {
    let mut out = String::from(
        "| # | rung | wall s | segment-steps | converged | Cc | \\|ΔCc\\|/Cc_ref | Cs | \\|ΔCs\\|/\\|Cs_ref\\| | max \\|e − e_ref\\| |\n\
         |---:|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for (i, o) in outcomes.iter().enumerate() {
        let e = errors(o, reference);
        out.push_str(&format!(
            "| {} | {} | {} | {} | {}/{} | {} | {} | {} | {} | {} |\n",
            i + 1,
            o.name,
            cell(Some(o.wall_s), |x| format!("{x:.2}")),
            sci(o.segment_steps as f64),
            o.converged,
            o.stages,
            cell(o.cc, fixed4),
            cell(e.cc_rel, sci),
            cell(o.cs, fixed4),
            cell(e.cs_rel, sci),
            cell(e.max_de, sci),
        ));
    }
    out
}

/// The seed-spread lines: Cc and Cs mean ± sample std over the base seeds, and the std relative to
/// the reference (the statistical floor of the relative errors).
pub fn spread(seeds: &[Outcome], reference: &Outcome) -> String {
    let mut out = String::new();
    for (name, vals, r) in [
        (
            "Cc",
            seeds.iter().map(|o| o.cc).collect::<Vec<_>>(),
            reference.cc,
        ),
        ("Cs", seeds.iter().map(|o| o.cs).collect(), reference.cs),
    ] {
        let ms = mean_std(&vals);
        let floor = ms.and_then(|(_, s)| relative_error(r.map(|r| r + s), r));
        out.push_str(&format!(
            "* {name} over {} seeds at the base resolution: mean {}, sample std {}; std/\\|{name}_ref\\| = {}\n",
            seeds.len(),
            cell(ms.map(|m| m.0), fixed4),
            cell(ms.map(|m| m.1), fixed4),
            cell(floor, sci),
        ));
    }
    out
}

/// The notes under the table, from what the outcomes show. `sizes` are the rungs that differ
/// from the base only in their particle count (the base among them), as (particles, outcome).
pub fn notes(
    opts: &Options,
    dem: &[&Outcome],
    reference: &Outcome,
    seeds: &[Outcome],
    sizes: &[(u32, &Outcome)],
) -> String {
    let mut out = String::new();
    if reference.converged < reference.stages {
        out.push_str(&format!(
            "* The reference itself converged {} of its {} stages: its Cc, Cs and curve are \
             those of a budget-limited state, so the errors here are differences between runs, \
             not distances from the converged answer.\n",
            reference.converged, reference.stages
        ));
    }
    out.push_str(&size_note(sizes, seeds));
    if opts.base_particles < 1000 {
        // Wall time of the runs, in seconds below two minutes, else in minutes.
        let took = |o: &[&Outcome]| match o.iter().map(|o| o.wall_s).sum::<f64>() {
            s if s < 120.0 => format!("{s:.0} s"),
            s => format!("{:.0} min", s / 60.0),
        };
        out.push_str(&format!(
            "* Scale: this run uses a base of {} particles, not the issue's 1000, so that the whole \
             ladder finishes in {} on this machine ({} of it the reference). The 1000-particle \
             ladder is left for a faster solver.\n",
            opts.base_particles,
            took(dem),
            took(&[reference]),
        ));
    }
    let conv: usize = dem.iter().map(|o| o.converged).sum();
    let total: usize = dem.iter().map(|o| o.stages).sum();
    if total > 0 && 2 * conv < total {
        out.push_str(&format!(
            "* Most DEM stages did not converge at these step budgets ({conv} of {total} stages \
             over all DEM rungs): those stages end on the step budget, not on equilibrium, so the \
             tolerance rungs change nothing where no stage reaches its tolerance, and the errors \
             here measure budget-limited states, not converged ones.\n"
        ));
    } else if total > 0 {
        out.push_str(&format!(
            "* {conv} of {total} DEM stages converged over all DEM rungs.\n"
        ));
    }
    let negative = dem.iter().filter(|o| o.cs.is_some_and(|c| c < 0.0)).count();
    if negative > 0 {
        out.push_str(&format!(
            "* Cs < 0 on {negative} of {} DEM runs: there the void ratio still fell during \
             unloading, i.e. the sample had not swelled (or was still creeping) within the budget.\n",
            dem.len()
        ));
    }
    let cs_std = mean_std(&seeds.iter().map(|o| o.cs).collect::<Vec<_>>()).map(|m| m.1);
    if let (Some(s), Some(r)) = (cs_std, reference.cs) {
        if s > r.abs() {
            out.push_str(&format!(
                "* The reference Cs ({r:.4}) is smaller in size than the seed spread of Cs at the \
                 base resolution (σ = {s:.4}), so the relative Cs errors are dominated by noise.\n"
            ));
        }
    }
    out
}

/// How Cc moves with the particle count, against the seed spread of Cc at the base: a range
/// wider than twice that spread says the answer has not converged in the size of the sample.
pub fn size_note(sizes: &[(u32, &Outcome)], seeds: &[Outcome]) -> String {
    let mut pts: Vec<(u32, f64)> = sizes
        .iter()
        .filter_map(|&(n, o)| o.cc.filter(|c| c.is_finite()).map(|c| (n, c)))
        .collect();
    if pts.len() < 3 {
        return String::new();
    }
    pts.sort_by_key(|p| p.0);
    let list = pts
        .iter()
        .map(|(n, c)| format!("{n} → {c:.4}"))
        .collect::<Vec<_>>()
        .join(", ");
    let (lo, hi) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.1), hi.max(p.1))
        });
    let sigma = mean_std(&seeds.iter().map(|o| o.cc).collect::<Vec<_>>()).map(|m| m.1);
    let verdict = match sigma {
        Some(s) if hi - lo > 2.0 * s => format!(
            "its range ({:.4}) is {:.1} times the seed spread of Cc at the base (σ = {s:.4}): \
             at these sizes the answer has not converged in the size of the sample, and the \
             particle count, more than any other knob, decides it",
            hi - lo,
            (hi - lo) / s
        ),
        Some(s) => format!(
            "its range ({:.4}) is within twice the seed spread of Cc at the base (σ = {s:.4}): \
             no effect of the sample's size is resolved",
            hi - lo
        ),
        None => "no seed spread to compare it with".into(),
    };
    format!("* Cc against the particle count (the rungs that change only it): {list}; {verdict}.\n")
}
