//! Tabulated net pressure P_DDL(h) − p_vdW(h) for one pair of minerals (physics.md §4.4).
//!
//! Built once per job and interpolated by monotone cubic Hermite, with dP/dh for time-step and
//! servo stiffness bounds. The grid is geometric in steps of binary octaves: in x = h/h_min the
//! nodes are 2^e (1 + j/128), j = 0..127, 128 per octave (a relative spacing of 1/256 to 1/128,
//! finer than Δ ln h = 0.01). So the cell of a gap and the place in it come from the bits of the
//! double x: the exponent and the top seven mantissa bits give the cell, the other mantissa
//! bits the fraction, exactly, with no logarithm and no division in the lookup (most of a step's
//! table cost, which is 16–25 % of a step).

use super::ddl::DdlPair;
use super::numeric::{lagrange_slope, limit_monotone};
use super::vdw;

/// Cells per binary octave, as a power of two.
const OCTAVE_BITS: u32 = 7;
/// Mantissa bits below the cell index.
const SHIFT: u32 = 52 - OCTAVE_BITS;
/// Mask of the fraction bits within a cell.
const FRACTION_MASK: u64 = (1 << SHIFT) - 1;
/// One over 2^SHIFT: the fraction bits as a number in [0, 1).
const FRACTION_SCALE: f64 = 1.0 / (1u64 << SHIFT) as f64;

/// Cell index (counted from x = 1), fraction s in [0, 1) and width of the cell holding x ≥ 1.
#[inline]
fn cell_of(x: f64) -> (usize, f64, u64) {
    let b = x.to_bits();
    let i = ((b >> SHIFT) - (1f64.to_bits() >> SHIFT)) as usize;
    let s = (b & FRACTION_MASK) as f64 * FRACTION_SCALE;
    (i, s, b >> 52)
}

/// Width 2^(e − 7) of the cells in the octave of biased exponent `e`, and its inverse.
#[inline]
fn cell_width(e: u64) -> (f64, f64) {
    let k = OCTAVE_BITS as u64;
    (
        f64::from_bits((e - k) << 52),
        f64::from_bits((2046 + k - e) << 52),
    )
}

/// Node j of the grid in x = h/h_min.
fn node_x(j: usize) -> f64 {
    f64::from_bits(((1f64.to_bits() >> SHIFT) + j as u64) << SHIFT)
}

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
    /// 1/h_min, 1/m: x = h/h_min is the grid variable.
    inv_h_min: f64,
    /// Net pressure at the nodes, Pa.
    p: Vec<f64>,
    /// dP/dx at the nodes, Pa.
    m: Vec<f64>,
    /// Interaction energy per unit area at the nodes, W(h) = ∫_h^h_cut P dh', J/m².
    w: Vec<f64>,
    /// Floor gap (node 0): pressures below it are evaluated at h_min, m.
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
        let mut x = Vec::with_capacity(2048);
        let mut p = Vec::with_capacity(2048);
        // Nodes run 2 past the cut-off so the slopes up to it are central differences.
        let mut cut_node = None;
        loop {
            let xj = node_x(p.len());
            let h = xj * h_min;
            let (ddl, att) = law.components(h);
            x.push(xj);
            p.push(ddl - att);
            if cut_node.is_none()
                && ((ddl.abs() < tol && att.abs() < tol && p.len() > 8) || h >= h_cut_max)
            {
                cut_node = Some(p.len() - 1);
            }
            if cut_node.is_some_and(|c| p.len() > c + 2) {
                break;
            }
        }
        let n = p.len();
        // Slopes dP/dx from the polynomial through five nodes (three at the ends): fourth order
        // on the uneven spacing where an octave ends.
        let mut m: Vec<f64> = (0..n)
            .map(|i| {
                let (lo, hi) = if i < 2 || i + 2 >= n {
                    let lo = i.saturating_sub(1).min(n - 3);
                    (lo, lo + 3)
                } else {
                    (i - 2, i + 3)
                };
                lagrange_slope(&x[lo..hi], &p[lo..hi], i - lo)
            })
            .collect();
        limit_monotone(&x, &p, &mut m);
        let cut = cut_node.expect("loop sets it");
        let h_cut = x[cut] * h_min;
        let inv_h_min = 1.0 / h_min;
        let max_stiffness = m.iter().fold(0.0f64, |a, mi| a.max(mi.abs())) * inv_h_min;
        let max_pressure = p.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let max_attraction = p.iter().map(|x| -x).fold(0.0, f64::max);
        let mut table = PressureTable {
            inv_h_min,
            p,
            m,
            w: Vec::new(),
            h_min,
            h_cut,
            max_stiffness,
            max_pressure,
            max_attraction,
        };
        table.w = table.energy_nodes(cut);
        table
    }

    /// W at every node, integrating the interpolant itself (see [`Self::cell_integral`]), so
    /// −dW/dh is the P that `eval` returns and the strip forces are the gradient of the energy
    /// `energy` reports.
    fn energy_nodes(&self, cut: usize) -> Vec<f64> {
        let mut w = vec![0.0; self.p.len()];
        for i in (0..cut).rev() {
            let (_, _, e) = cell_of(node_x(i));
            w[i] = w[i + 1] + self.cell_integral(i, 0.0, cell_width(e).0);
        }
        w
    }

    /// ∫ P dh over cell i (of width `dx` in x) from fraction s to its end, J/m²: the cubic in
    /// s integrated exactly, with dh = h_min dx ds.
    fn cell_integral(&self, i: usize, s: f64, dx: f64) -> f64 {
        let (p0, p1) = (self.p[i], self.p[i + 1]);
        let (m0, m1) = (self.m[i] * dx, self.m[i + 1] * dx);
        let a = [
            p0,
            m0,
            -3.0 * p0 - 2.0 * m0 + 3.0 * p1 - m1,
            2.0 * p0 + m0 - 2.0 * p1 + m1,
        ];
        let mut total = 0.0;
        let mut s_pow = s;
        for (k, ak) in a.iter().enumerate() {
            total += ak * (1.0 - s_pow) / (k + 1) as f64;
            s_pow *= s;
        }
        total * dx * self.h_min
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
        node_x(i) * self.h_min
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
        // Just above h_min, h/h_min may round to below 1.
        let (i, s, e) = cell_of((h * self.inv_h_min).max(1.0));
        let i = i.min(self.p.len() - 2);
        let (dx, inv_dx) = cell_width(e);
        let (p0, p1) = (self.p[i], self.p[i + 1]);
        let (m0, m1) = (self.m[i] * dx, self.m[i + 1] * dx);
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
        (value, dvds * inv_dx * self.inv_h_min)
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
        let (i, s, e) = cell_of((h * self.inv_h_min).max(1.0));
        let i = i.min(self.p.len() - 2);
        self.w[i + 1] + self.cell_integral(i, s, cell_width(e).0)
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

    /// Where an octave ends the cells double in width: the lookup must still find the right
    /// cell and fraction on both sides, so P and dP/dh are continuous there (and at a node
    /// inside an octave), P at a node is the tabulated value, and dP/dh is the slope of P.
    #[test]
    fn lookup_is_continuous_across_octaves() {
        let f = Fluid::new(1e-3, 1.0, 298.0, 80.0);
        let law = PairLaw {
            ddl: DdlPair::new(&f, 0.1206, 0.1206, BoundaryCondition::ConstantPotential),
            vdw: Some((2.2e-20, 0.96e-9, 0.96e-9)),
        };
        let t = PressureTable::build(&law, 0.4e-9, 1e-6, 1.0);
        let mut checked = 0;
        for j in 1..t.len() - 3 {
            let h = t.node_gap(j);
            if h >= t.h_cut {
                break;
            }
            let (lo, hi) = (t.eval(h * (1.0 - 1e-12)), t.eval(h * (1.0 + 1e-12)));
            let p = t.node_pressure(j);
            let scale = p.abs().max(1.0);
            assert!(
                (lo.0 - p).abs() <= 1e-9 * scale,
                "node {j}: {} vs {p}",
                lo.0
            );
            assert!(
                (hi.0 - p).abs() <= 1e-9 * scale,
                "node {j}: {} vs {p}",
                hi.0
            );
            let dscale = lo.1.abs().max(hi.1.abs()).max(1.0 / h);
            assert!(
                (lo.1 - hi.1).abs() <= 1e-6 * dscale,
                "node {j}: {lo:?} vs {hi:?}"
            );
            // dP/dh inside the cell against a central difference of the table's own P.
            let hm = 0.5 * (h + t.node_gap(j + 1));
            let fd = (t.pressure(hm * (1.0 + 1e-7)) - t.pressure(hm * (1.0 - 1e-7))) / (2e-7 * hm);
            let d = t.eval(hm).1;
            assert!(
                (d - fd).abs() <= 1e-5 * d.abs().max(1.0 / hm),
                "{hm}: {d} vs {fd}"
            );
            checked += 1;
        }
        // Some ten octaves of 128 nodes.
        assert!(checked > 1000, "{checked}");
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
