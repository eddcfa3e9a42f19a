//! Tabulated net pressure P_DDL(h) − p_vdW(h) for one pair of minerals (physics.md §4.4).
//!
//! Built once per job on a uniform grid in ln h from h_min to the cut-off, interpolated by
//! monotone cubic Hermite in ln h, with dP/dh for time-step and servo stiffness bounds.

use super::ddl::DdlPair;
use super::numeric::limit_monotone;
use super::vdw;

/// Grid nodes per unit of ln h (Δ ln h = 0.01).
const NODES_PER_LN: f64 = 100.0;

/// The interaction law of one mineral pair: double layer plus, when on, van der Waals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairLaw {
    pub ddl: DdlPair,
    /// (A12 in J, t1, t2 in m) when van der Waals is on.
    pub vdw: Option<(f64, f64, f64)>,
}

impl PairLaw {
    /// (P_DDL, p_vdW) at gap h, Pa; p_vdW is positive when attractive.
    pub fn components(&self, h: f64) -> (f64, f64) {
        let p = self.ddl.pressure(h);
        let a = self
            .vdw
            .map_or(0.0, |(a, t1, t2)| vdw::pressure(a, t1, t2, h));
        (p, a)
    }

    /// Net repulsive pressure P_DDL − p_vdW at gap h, Pa.
    pub fn net(&self, h: f64) -> f64 {
        let (p, a) = self.components(h);
        p - a
    }
}

/// Net pressure table of one pair.
#[derive(Debug, Clone, PartialEq)]
pub struct PressureTable {
    x0: f64,
    inv_dx: f64,
    dx: f64,
    /// Net pressure at the nodes, Pa.
    p: Vec<f64>,
    /// dP/d(ln h) at the nodes, Pa.
    m: Vec<f64>,
    /// Interaction energy per unit area at the nodes, W(h) = ∫_h^h_cut P dh', J/m².
    w: Vec<f64>,
    /// Floor gap: pressures below it are evaluated at h_min, m.
    pub h_min: f64,
    /// Cut-off gap: beyond it the pressure is taken as zero, m.
    pub h_cut: f64,
    /// Largest |dP/dh| over the table, Pa/m (the stiffest tangent of the law).
    pub max_stiffness: f64,
    /// Largest net pressure over the table, Pa.
    pub max_pressure: f64,
    /// Strongest net attraction over the table (0 when the law never attracts), Pa: with van
    /// der Waals, the primary minimum that pulls two faces into contact.
    pub max_attraction: f64,
}

impl PressureTable {
    /// Tabulate `law` from `h_min` outwards until both the double-layer and the van der Waals
    /// pressure fall below `tol` (Pa), or `h_cut_max` is reached.
    pub fn build(law: &PairLaw, h_min: f64, h_cut_max: f64, tol: f64) -> PressureTable {
        let dx = 1.0 / NODES_PER_LN;
        let x0 = h_min.ln();
        let mut p = Vec::with_capacity(1024);
        // Nodes run 3 past the cut-off so the slopes up to it are central differences.
        let mut cut_node = None;
        loop {
            let h = (x0 + p.len() as f64 * dx).exp();
            let (ddl, att) = law.components(h);
            p.push(ddl - att);
            if cut_node.is_none()
                && ((ddl.abs() < tol && att.abs() < tol && p.len() > 8) || h >= h_cut_max)
            {
                cut_node = Some(p.len() - 1);
            }
            if cut_node.is_some_and(|c| p.len() > c + 3) {
                break;
            }
        }
        let n = p.len();
        let mut m = vec![0.0; n];
        for i in 0..n {
            m[i] = if i >= 2 && i + 2 < n {
                (p[i - 2] - 8.0 * p[i - 1] + 8.0 * p[i + 1] - p[i + 2]) / (12.0 * dx)
            } else if i == 0 {
                (-3.0 * p[0] + 4.0 * p[1] - p[2]) / (2.0 * dx)
            } else if i == n - 1 {
                (3.0 * p[n - 1] - 4.0 * p[n - 2] + p[n - 3]) / (2.0 * dx)
            } else {
                (p[i + 1] - p[i - 1]) / (2.0 * dx)
            };
        }
        limit_monotone(dx, &p, &mut m);
        let h_cut = (x0 + cut_node.expect("loop sets it") as f64 * dx).exp();
        let mut max_stiffness: f64 = 0.0;
        for (i, mi) in m.iter().enumerate() {
            let h = (x0 + i as f64 * dx).exp();
            max_stiffness = max_stiffness.max(mi.abs() / h);
        }
        let max_pressure = p.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let max_attraction = p.iter().map(|x| -x).fold(0.0, f64::max);
        let mut table = PressureTable {
            x0,
            inv_dx: 1.0 / dx,
            dx,
            p,
            m,
            w: Vec::new(),
            h_min,
            h_cut,
            max_stiffness,
            max_pressure,
            max_attraction,
        };
        table.w = table.energy_nodes(cut_node.expect("loop sets it"));
        table
    }

    /// W at every node, integrating the interpolant itself (see [`Self::interval_integral`]),
    /// so −dW/dh is the P that `eval` returns and the strip forces are the gradient of the
    /// energy `energy` reports.
    fn energy_nodes(&self, cut: usize) -> Vec<f64> {
        let mut w = vec![0.0; self.p.len()];
        for i in (0..cut).rev() {
            w[i] = w[i + 1] + self.interval_integral(i, 0.0);
        }
        w
    }

    /// ∫ P dh over interval i from s (fraction of the interval in ln h) to its end, J/m².
    /// On the interval P is a cubic in s and dh = h_i e^{s Δx} Δx ds; with e^{s Δx} to its
    /// fifth Taylor term (error below 1e-12 at Δx = 0.01) the integrand is a polynomial of
    /// degree 7, integrated exactly.
    fn interval_integral(&self, i: usize, s: f64) -> f64 {
        let (p0, p1) = (self.p[i], self.p[i + 1]);
        let (m0, m1) = (self.m[i] * self.dx, self.m[i + 1] * self.dx);
        let a = [
            p0,
            m0,
            -3.0 * p0 - 2.0 * m0 + 3.0 * p1 - m1,
            2.0 * p0 + m0 - 2.0 * p1 + m1,
        ];
        let dx = self.dx;
        let b = [
            1.0,
            dx,
            dx * dx / 2.0,
            dx * dx * dx / 6.0,
            dx * dx * dx * dx / 24.0,
        ];
        let mut total = 0.0;
        let mut s_pow = s;
        for n in 0..8 {
            let c: f64 = (0..4)
                .filter(|&j| n >= j && n - j < 5)
                .map(|j| a[j] * b[n - j])
                .sum();
            total += c * (1.0 - s_pow) / (n + 1) as f64;
            s_pow *= s;
        }
        let h_i = (self.x0 + i as f64 * dx).exp();
        total * h_i * dx
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.p.len()
    }

    pub fn is_empty(&self) -> bool {
        self.p.is_empty()
    }

    /// Gap of node i, m.
    pub fn node_gap(&self, i: usize) -> f64 {
        (self.x0 + i as f64 * self.dx).exp()
    }

    /// Net pressure at node i, Pa.
    pub fn node_pressure(&self, i: usize) -> f64 {
        self.p[i]
    }

    /// Net pressure (Pa) and its derivative dP/dh (Pa/m) at gap h (m).
    /// Below h_min: the value at h_min and zero slope; beyond h_cut: zero.
    #[inline]
    pub fn eval(&self, h: f64) -> (f64, f64) {
        if h >= self.h_cut {
            return (0.0, 0.0);
        }
        if h <= self.h_min {
            return (self.p[0], 0.0);
        }
        let t = (h.ln() - self.x0) * self.inv_dx;
        let i = (t as usize).min(self.p.len() - 2);
        let s = t - i as f64;
        let (p0, p1) = (self.p[i], self.p[i + 1]);
        let (m0, m1) = (self.m[i] * self.dx, self.m[i + 1] * self.dx);
        let s2 = s * s;
        let s3 = s2 * s;
        let value = (2.0 * s3 - 3.0 * s2 + 1.0) * p0
            + (s3 - 2.0 * s2 + s) * m0
            + (-2.0 * s3 + 3.0 * s2) * p1
            + (s3 - s2) * m1;
        let dvds = (6.0 * s2 - 6.0 * s) * p0
            + (3.0 * s2 - 4.0 * s + 1.0) * m0
            + (-6.0 * s2 + 6.0 * s) * p1
            + (3.0 * s2 - 2.0 * s) * m1;
        (value, dvds * self.inv_dx / h)
    }

    /// Interaction energy per unit area W(h) = ∫_h^h_cut P dh', J/m²: zero beyond the cut-off,
    /// and below h_min it grows by P(h_min) per metre of approach, as the force stays P(h_min).
    pub fn energy(&self, h: f64) -> f64 {
        if h >= self.h_cut {
            return 0.0;
        }
        if h <= self.h_min {
            return self.w[0] + self.p[0] * (self.h_min - h);
        }
        let t = (h.ln() - self.x0) * self.inv_dx;
        let i = (t as usize).min(self.p.len() - 2);
        self.w[i + 1] + self.interval_integral(i, t - i as f64)
    }

    /// Net pressure only, Pa.
    #[inline]
    pub fn pressure(&self, h: f64) -> f64 {
        self.eval(h).0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::fluid::Fluid;
    use crate::dem::spec::BoundaryCondition;

    /// The table against the direct solution at `n` gaps spread (in ln h) over the fraction
    /// [from, to] of its range, to 1e-4 relative (absolute below the 1 Pa cut tolerance).
    fn assert_matches_direct(law: &PairLaw, from: f64, to: f64, n: usize) {
        let t = PressureTable::build(law, 0.4e-9, 1e-6, 1.0);
        for k in 0..n {
            let u = from + (to - from) * (k as f64 / n as f64 + 0.0013);
            let h = 0.4e-9 * (t.h_cut / 0.4e-9).powf(u);
            if h >= t.h_cut {
                continue;
            }
            let direct = law.net(h);
            let got = t.pressure(h);
            assert!(
                (got - direct).abs() <= 1e-4 * direct.abs().max(1.0),
                "{law:?} h={h}: {got} vs {direct}"
            );
        }
    }

    /// The double layer alone, constant potential, between charges σ1 and σ2 (C/m²).
    fn ddl_only(f: &Fluid, s1: f64, s2: f64) -> PairLaw {
        PairLaw {
            ddl: DdlPair::new(f, s1, s2, BoundaryCondition::ConstantPotential),
            vdw: None,
        }
    }

    #[test]
    fn table_matches_direct_solution() {
        let f = Fluid::new(1e-3, 1.0, 298.0, 80.0);
        for bc in [
            BoundaryCondition::ConstantPotential,
            BoundaryCondition::ConstantCharge,
        ] {
            for vdw in [None, Some((2.2e-20, 0.926e-9, 51.3e-9))] {
                let law = PairLaw {
                    ddl: DdlPair::new(&f, 0.1206, 0.193, bc),
                    vdw,
                };
                assert_matches_direct(&law, 0.0, 1.0, 200);
            }
        }
    }

    /// W(h) against an independent quadrature of the law itself from h to the cut-off (the
    /// table interpolates P to 1e-4), and −dW/dh against the table's own P (the consistency
    /// that makes strip forces the gradient of the strip energy), with and without van der
    /// Waals, below h_min and beyond the cut-off.
    #[test]
    fn energy_is_the_integral_of_the_pressure() {
        let f = Fluid::new(1e-3, 1.0, 298.0, 80.0);
        for vdw in [None, Some((2.2e-20, 0.96e-9, 0.96e-9))] {
            let law = PairLaw {
                ddl: DdlPair::new(&f, 0.1206, 0.1206, BoundaryCondition::ConstantPotential),
                vdw,
            };
            let t = PressureTable::build(&law, 0.4e-9, 1e-6, 1.0);
            let scale =
                crate::dem::numeric::integrate(|h| law.net(h).abs(), 0.4e-9, t.h_cut, 1e-10);
            for h in [0.45e-9, 0.7e-9, 1.3e-9, 3e-9, 10e-9, 40e-9, 0.9 * t.h_cut] {
                let direct = crate::dem::numeric::integrate(|x| law.net(x), h, t.h_cut, 1e-10);
                let got = t.energy(h);
                assert!(
                    (got - direct).abs() <= 1e-4 * scale,
                    "vdw {vdw:?} h {h}: {got} vs {direct}"
                );
                let dh = 1e-6 * h;
                let slope = -(t.energy(h + dh) - t.energy(h - dh)) / (2.0 * dh);
                let p = t.pressure(h);
                assert!(
                    (slope - p).abs() <= 1e-6 * p.abs().max(1.0),
                    "h {h}: {slope} vs {p}"
                );
            }
            let below = t.energy(0.2e-9) - t.energy(0.4e-9);
            assert!((below - t.pressure(0.4e-9) * 0.2e-9).abs() <= 1e-9 * below.abs());
            assert_eq!(t.energy(t.h_cut), 0.0);
        }
    }

    /// A case proptest once found: the last nodes before the cut-off at 1 M, εr = 10.
    #[test]
    fn table_tail_at_high_salt_and_low_permittivity() {
        let law = ddl_only(&Fluid::new(1.0, 1.0, 273.0, 10.0), 0.5, 0.5);
        assert_matches_direct(&law, 0.99, 1.0, 400);
    }

    /// A case proptest found: constant potential, σ = 0.0049 against 0.223 C/m², where the
    /// pressure peaks at the switch gap (0.818 nm). Fritsch–Carlson limiting zeroed the slopes
    /// beside the peak and cost 1.9e-4 there; the peak is sampled densely on both sides.
    #[test]
    fn table_keeps_the_switch_gap_maximum() {
        let law = ddl_only(&Fluid::new(0.2047, 2.0, 328.2, 38.97), 0.00485, 0.2229);
        let t = PressureTable::build(&law, 0.4e-9, 1e-6, 1.0);
        let hs = law.ddl.switch_gap();
        let at = |h: f64| (h / 0.4e-9).ln() / (t.h_cut / 0.4e-9).ln();
        assert_matches_direct(&law, at(hs / 1.03), at(hs * 1.03), 600);
    }
}
