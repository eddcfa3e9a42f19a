//! The one-dimensional stack model (physics.md §7): each mineral as a face-to-face stack in
//! equilibrium with the applied stress, P_DDL(h) − p_vdW(h) = p, e = h/t; mixtures add volumes.

use std::time::Instant;

use super::indices::{compression_index, swelling_index};
use super::mineral::MineralKind;
use super::numeric::brent;
use super::pairs::{self, Materials, PairTables};
use super::result::{Branch, JobResult, ParticleCounts, StagePoint};
use super::spec::{JobSpec, Model};
use super::table::PressureTable;

/// Equilibrium gap of a stack under stress `p` (Pa).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StackGap {
    /// Gap, m.
    pub gap: f64,
    /// The stack collapsed to contact (p exceeds every net repulsion above the floor).
    pub collapsed: bool,
}

/// Root of P(h) = p on the table interval [node i, node i+1].
fn refine(t: &PressureTable, i: usize, p: f64) -> f64 {
    let (a, b) = (t.node_gap(i).ln(), t.node_gap(i + 1).ln());
    brent(|x| t.pressure(x.exp()) - p, a, b, 1e-14).exp()
}

/// The largest gap with P(h) = p: the branch reached by compressing from a loose state.
pub fn loading_gap(t: &PressureTable, p: f64) -> StackGap {
    let n = t.len();
    for i in (0..n - 1).rev() {
        if t.node_pressure(i) >= p {
            return StackGap {
                gap: refine(t, i, p),
                collapsed: false,
            };
        }
    }
    StackGap {
        gap: t.h_min,
        collapsed: true,
    }
}

/// Unloading a collapsed stack: it stays at contact while the net pressure there is below p,
/// otherwise it opens to the first gap above the floor where P falls to p.
pub fn unloading_gap_from_contact(t: &PressureTable, p: f64) -> StackGap {
    if t.node_pressure(0) <= p {
        return StackGap {
            gap: t.h_min,
            collapsed: true,
        };
    }
    for i in 0..t.len() - 1 {
        if t.node_pressure(i + 1) < p {
            return StackGap {
                gap: refine(t, i, p),
                collapsed: false,
            };
        }
    }
    StackGap {
        gap: t.h_cut,
        collapsed: false,
    }
}

/// The stages of a spec in order, with their branch, in kPa.
pub fn stages(spec: &JobSpec) -> Vec<(f64, Branch)> {
    let l = &spec.loading;
    l.stages_kpa
        .iter()
        .map(|&s| (s, Branch::Loading))
        .chain(l.unloading_kpa.iter().map(|&s| (s, Branch::Unloading)))
        .collect()
}

/// Least-squares indices of a finished curve, each with the count of its fitted stages that did
/// not converge.
pub fn indices_of(
    curve: &[StagePoint],
) -> (
    Option<super::result::IndexFit>,
    Option<super::result::IndexFit>,
) {
    let load: Vec<&StagePoint> = curve
        .iter()
        .filter(|p| p.branch == Branch::Loading)
        .collect();
    let unload: Vec<&StagePoint> = curve
        .iter()
        .filter(|p| p.branch == Branch::Unloading)
        .collect();
    let xy = |ps: &[&StagePoint]| -> Vec<(f64, f64)> {
        ps.iter().map(|p| (p.stress_kpa, p.void_ratio)).collect()
    };
    // The stages a fit spans: its points are a run of the branch, and a branch's stresses are
    // strictly monotone, so the stress range picks them out.
    let count = |fit: Option<super::result::IndexFit>, ps: &[&StagePoint]| {
        fit.map(|mut f| {
            f.unconverged_points = ps
                .iter()
                .filter(|p| p.stress_kpa >= f.from_kpa && p.stress_kpa <= f.to_kpa && !p.converged)
                .count();
            f
        })
    };
    let cc = count(compression_index(&xy(&load)), &load);
    let cs = if unload.is_empty() {
        None
    } else {
        let fit = swelling_index(
            load.last().map(|p| (p.stress_kpa, p.void_ratio)),
            &xy(&unload),
        );
        let peak: Vec<&StagePoint> = load.last().into_iter().copied().chain(unload).collect();
        count(fit, &peak)
    };
    (cc, cs)
}

/// The minerals a spec's mixture holds.
fn kinds_of(spec: &JobSpec) -> Vec<MineralKind> {
    let present = pairs::present(spec.mixture.montmorillonite_fraction);
    MineralKind::ALL
        .into_iter()
        .filter(|k| present[*k as usize])
        .collect()
}

/// The tables the theory model needs: one stack (self pair) per mineral present.
pub fn tables_for(spec: &JobSpec, materials: &Materials) -> PairTables {
    let self_pairs: Vec<(MineralKind, MineralKind)> =
        kinds_of(spec).iter().map(|&k| (k, k)).collect();
    PairTables::build(materials, &self_pairs, pairs::cut_tolerance(spec))
}

/// Run the theory model for a validated spec.
pub fn run(spec: &JobSpec) -> JobResult {
    let start = Instant::now();
    let materials = Materials::from_spec(spec);
    let tables = tables_for(spec, &materials);
    let mut r = run_with(spec, &materials, &tables);
    r.wall_time_s = start.elapsed().as_secs_f64();
    r
}

/// The theory curve from prebuilt tables (see [`tables_for`]).
pub fn run_with(spec: &JobSpec, materials: &Materials, tables: &PairTables) -> JobResult {
    let start = Instant::now();
    let w = spec.mixture.montmorillonite_fraction;
    let kinds = kinds_of(spec);
    let weights: Vec<f64> = kinds
        .iter()
        .map(|k| {
            let wk = if *k == MineralKind::Montmorillonite {
                w
            } else {
                1.0 - w
            };
            wk / materials.mineral(*k).specific_gravity
        })
        .collect();
    let wsum: f64 = weights.iter().sum();
    let mut collapsed = vec![false; kinds.len()];
    let mut warnings = Vec::new();
    let mut curve = Vec::new();
    for (stress_kpa, branch) in stages(spec) {
        let p = stress_kpa * 1e3;
        let mut e = 0.0;
        let mut any_collapsed = false;
        for (j, &k) in kinds.iter().enumerate() {
            let t = tables.get(k, k);
            let g = if collapsed[j] && branch == Branch::Unloading {
                unloading_gap_from_contact(t, p)
            } else {
                loading_gap(t, p)
            };
            if g.collapsed && !collapsed[j] {
                warnings.push(format!(
                    "the {} stack collapsed to contact at {stress_kpa} kPa: van der Waals attraction exceeds the double-layer repulsion (largest net repulsion {:.4} kPa)",
                    k.name(),
                    t.max_pressure / 1e3
                ));
            }
            collapsed[j] = g.collapsed;
            any_collapsed |= g.collapsed;
            e += weights[j] * g.gap / materials.mineral(k).particle_thickness();
        }
        e /= wsum;
        curve.push(StagePoint {
            coordination: 2.0,
            collapsed: any_collapsed,
            ..StagePoint::exact(stress_kpa, e, branch)
        });
    }
    let (cc, cs) = indices_of(&curve);
    JobResult {
        model: Model::Theory,
        curve,
        cc,
        cs,
        particles: ParticleCounts::default(),
        segment_steps: 0,
        wall_time_s: start.elapsed().as_secs_f64(),
        warnings,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(c: f64, vdw: bool) -> JobSpec {
        let mut s = JobSpec::default();
        s.model = Model::Theory;
        s.mixture.montmorillonite_fraction = 1.0;
        s.fluid.concentration_mol_per_l = c;
        s.fluid.relative_permittivity = 80.0;
        s.fluid.temperature_k = 298.0;
        s.van_der_waals = vdw;
        s.loading.stages_kpa = vec![10.0, 100.0, 200.0, 400.0, 800.0, 1600.0, 3200.0];
        s.loading.unloading_kpa = vec![];
        s
    }

    #[test]
    fn theory_table_of_physics_md() {
        let table = [
            (1e-4, [31.37, 9.69, 6.67, 4.53, 3.01, 1.92, 1.14]),
            (1e-3, [26.75, 9.47, 6.59, 4.50, 3.00, 1.92, 1.14]),
            (1e-2, [15.90, 8.01, 5.96, 4.25, 2.90, 1.89, 1.13]),
            (1e-1, [7.07, 4.59, 3.83, 3.06, 2.32, 1.63, 1.03]),
        ];
        for (c, es) in table {
            let r = run(&spec(c, false));
            for (p, want) in r.curve.iter().zip(es) {
                // Two decimals given: the value must round to it (half a unit of 0.01), and
                // stay within 1e-3 relative where that is looser.
                let tol = (0.005f64).max(1e-3 * want) + 1e-9;
                assert!(
                    (p.void_ratio - want).abs() <= tol,
                    "c={c} σ={}: e={} want {want}",
                    p.stress_kpa,
                    p.void_ratio
                );
                assert!(!p.collapsed);
            }
        }
    }

    #[test]
    fn collapse_returns_flag_and_floor() {
        // High salt: the double layer is short, van der Waals wins at high stress.
        let mut s = spec(1.0, true);
        s.loading.stages_kpa = vec![10.0, 1e5];
        let r = run(&s);
        let t = Materials::from_spec(&s)
            .mineral(MineralKind::Montmorillonite)
            .particle_thickness();
        let last = r.curve.last().unwrap();
        assert!(last.collapsed, "{r:?}");
        assert!((last.void_ratio - pairs::H_MIN / t).abs() < 1e-12);
        assert!(r.curve.iter().all(|p| p.void_ratio.is_finite()));
        assert!(!r.warnings.is_empty());
    }

    #[test]
    fn mixture_adds_volumes() {
        let mut s = spec(1e-3, true);
        s.mixture.montmorillonite_fraction = 0.3;
        let mix = run(&s);
        s.mixture.montmorillonite_fraction = 1.0;
        let m = run(&s);
        s.mixture.montmorillonite_fraction = 0.0;
        let k = run(&s);
        let (gm, gk) = (2.70, 2.60);
        for i in 0..mix.curve.len() {
            let want = (0.3 * m.curve[i].void_ratio / gm + 0.7 * k.curve[i].void_ratio / gk)
                / (0.3 / gm + 0.7 / gk);
            assert!((mix.curve[i].void_ratio - want).abs() < 1e-12);
        }
        assert!(m.cc.unwrap().value > mix.cc.unwrap().value);
        assert!(mix.cc.unwrap().value > k.cc.unwrap().value);
    }

    #[test]
    fn a_fit_counts_the_stages_it_spans_that_did_not_converge() {
        // A straight loading line (Cc = 1) whose 10 kPa seating missed, which the virgin-line
        // fit spans, and an unloading branch (Cs = 0.2) whose 400 kPa stage missed, which the
        // fit next to the peak spans too; its 50 kPa stage missed but lies outside that fit.
        let point = |s: f64, e: f64, branch, converged| StagePoint {
            converged,
            ..StagePoint::exact(s, e, branch)
        };
        let mut curve = Vec::new();
        for (i, s) in [10.0f64, 100.0, 1000.0].into_iter().enumerate() {
            curve.push(point(s, 3.0 - s.log10(), Branch::Loading, i != 0));
        }
        for s in [400.0f64, 200.0, 100.0] {
            let e = 0.2 * (1000.0f64 / s).log10();
            curve.push(point(s, e, Branch::Unloading, s != 400.0));
        }
        // A kink below 100 kPa keeps 50 kPa out of the straight run next to the peak.
        curve.push(point(50.0, 1.0, Branch::Unloading, false));
        let (cc, cs) = indices_of(&curve);
        let (cc, cs) = (cc.unwrap(), cs.unwrap());
        assert!((cc.value - 1.0).abs() < 1e-12);
        assert_eq!((cc.points, cc.unconverged_points), (3, 1));
        assert!((cs.value - 0.2).abs() < 1e-12, "Cs {}", cs.value);
        assert_eq!((cs.from_kpa, cs.to_kpa), (100.0, 1000.0));
        assert_eq!((cs.points, cs.unconverged_points), (4, 1));
    }
}
