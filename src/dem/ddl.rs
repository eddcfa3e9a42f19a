//! Diffuse double-layer repulsion between parallel plates (physics.md §4).
//!
//! Dimensionless potential y = v e ψ / (k T); z is the surface value, u the mid-plane (minimum)
//! value. Pressures are in Pa, gaps in m.

use super::fluid::Fluid;
use super::mineral::{charge_parameter, surface_potential};
use super::numeric::{brent, carlson_rf, integrate};
use super::spec::BoundaryCondition;

/// I(u, z) = ∫_u^z dy / sqrt(2 cosh y − 2 cosh u), the spacing–potential integral.
///
/// Closed form through Legendre's complement: I = 2 e^{−u/2} [F(π/2|m) − F(θ|m)] with m = e^{−2u},
/// sin θ = e^{−(z−u)/2}, rewritten as one Carlson integral
/// I = 2 e^{−u/2} cos θ · R_F(k'² sin²θ, k'², cos²θ + k'² sin²θ), k'² = 1 − m,
/// which has no cancellation when z → u and stays accurate for u → 0.
pub fn spacing_integral(u: f64, z: f64) -> f64 {
    if z <= u {
        return 0.0;
    }
    let kp2 = -(-2.0 * u).exp_m1();
    let s2 = (-(z - u)).exp();
    let c2 = -(-(z - u)).exp_m1();
    2.0 * (-0.5 * u).exp() * c2.sqrt() * carlson_rf(kp2 * s2, kp2, c2 + kp2 * s2)
}

/// J(q) = ∫_{z2}^{z1} dy / sqrt(4 sinh²(y/2) + q): the spacing integral when the field has no
/// zero between dissimilar constant-potential plates and C = 2 − q < 2 (attractive side).
fn no_minimum_integral(q: f64, z1: f64, z2: f64) -> f64 {
    // Integrate in s = ln y so a small z2 (1/y behaviour) costs nothing.
    integrate(
        |s| {
            let y = s.exp();
            let sh = (0.5 * y).sinh();
            y / (4.0 * sh * sh + q).sqrt()
        },
        z2.ln(),
        z1.ln(),
        1e-12,
    )
}

/// The electrical condition on one surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Surface {
    /// Fixed dimensionless potential z.
    Potential(f64),
    /// Fixed charge, through Σ = σ²/(2 εr ε0 n k T): z(u) = acosh(cosh u + Σ/2).
    Charge(f64),
}

impl Surface {
    /// Surface potential when the mid-plane potential is u.
    pub fn z(&self, u: f64) -> f64 {
        match *self {
            Surface::Potential(z) => z,
            Surface::Charge(sig) => {
                if u > 20.0 {
                    u + (sig * (-u).exp()).ln_1p()
                } else {
                    (u.cosh() + 0.5 * sig).acosh()
                }
            }
        }
    }
}

/// How the double layer between two plates was solved at a given gap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MidPlane {
    /// The potential has an interior minimum u.
    Minimum(f64),
    /// Constant potential, dissimilar plates, below the switch gap: no zero-field point.
    /// The constant C of (dy/dξ)² = 2 cosh y − C; P = n k T (C − 2).
    NoMinimum(f64),
}

/// Double-layer interaction of two plates in one fluid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DdlPair {
    /// Inverse Debye length, 1/m.
    pub kappa: f64,
    /// 2 n k T, Pa.
    pub pressure_scale: f64,
    /// Surface 1 has the larger potential (for constant potential).
    pub s1: Surface,
    pub s2: Surface,
}

impl DdlPair {
    /// Two plates of surface charges σ1, σ2 (C/m²) under boundary condition `bc`.
    pub fn new(fluid: &Fluid, sigma1: f64, sigma2: f64, bc: BoundaryCondition) -> DdlPair {
        let (hi, lo) = if sigma1 >= sigma2 {
            (sigma1, sigma2)
        } else {
            (sigma2, sigma1)
        };
        let surf = |s: f64| match bc {
            BoundaryCondition::ConstantPotential => Surface::Potential(surface_potential(s, fluid)),
            BoundaryCondition::ConstantCharge => Surface::Charge(charge_parameter(s, fluid)),
        };
        DdlPair {
            kappa: fluid.inverse_debye_length(),
            pressure_scale: fluid.pressure_scale(),
            s1: surf(hi),
            s2: surf(lo),
        }
    }

    /// Directly from surface potentials (constant potential), for tests and tables.
    pub fn with_potentials(fluid: &Fluid, z1: f64, z2: f64) -> DdlPair {
        DdlPair {
            kappa: fluid.inverse_debye_length(),
            pressure_scale: fluid.pressure_scale(),
            s1: Surface::Potential(z1.max(z2)),
            s2: Surface::Potential(z1.min(z2)),
        }
    }

    /// I(u, z1(u)) + I(u, z2(u)) − K h: zero at the mid-plane potential; decreasing in u.
    fn residual(&self, u: f64, kh: f64) -> f64 {
        spacing_integral(u, self.s1.z(u)) + spacing_integral(u, self.s2.z(u)) - kh
    }

    /// Gap below which constant-potential dissimilar plates have no interior minimum, m.
    pub fn switch_gap(&self) -> f64 {
        match (self.s1, self.s2) {
            (Surface::Potential(z1), Surface::Potential(z2)) => {
                spacing_integral(z2, z1) / self.kappa
            }
            _ => 0.0,
        }
    }

    /// Solve the double layer at gap h (m).
    pub fn midplane(&self, h: f64) -> MidPlane {
        let kh = self.kappa * h;
        if let (Surface::Potential(z1), Surface::Potential(z2)) = (self.s1, self.s2) {
            let khs = spacing_integral(z2, z1);
            if kh < khs {
                return MidPlane::NoMinimum(self.no_minimum_c(z1, z2, kh));
            }
            if kh == khs {
                return MidPlane::Minimum(z2);
            }
        }
        // Weak-overlap estimate of u, then expand a bracket in ln u.
        let t = |s: Surface| (s.z(0.0) / 4.0).tanh().max(1e-300);
        let est = 8.0 * (t(self.s1) * t(self.s2)).sqrt() * (-0.5 * kh).exp();
        let u_max = match self.s2 {
            Surface::Potential(z2) => z2,
            Surface::Charge(_) => 700.0,
        };
        // Not `clamp`: u_max may fall below the floor for a vanishing surface charge.
        let mut hi = est.min(u_max).max(1e-300);
        while self.residual(hi, kh) > 0.0 && hi < u_max {
            hi = (hi * 4.0).min(u_max);
        }
        let mut lo = (hi * 0.5).max(1e-300);
        while self.residual(lo, kh) < 0.0 && lo > 1e-300 {
            lo = (lo * 0.1).max(1e-300);
        }
        let x = brent(|x| self.residual(x.exp(), kh), lo.ln(), hi.ln(), 1e-13);
        MidPlane::Minimum(x.exp())
    }

    /// The constant C of the no-minimum branch, where ∫_{z2}^{z1} dy/sqrt(2cosh y − C) = K h.
    fn no_minimum_c(&self, z1: f64, z2: f64, kh: f64) -> f64 {
        // C = 2 cosh a with a in [0, z2]: closed form through I.
        let j_at = |a: f64| spacing_integral(a, z1) - spacing_integral(a, z2);
        let j0 = ((z1 / 4.0).tanh() / (z2 / 4.0).tanh()).ln();
        if kh >= j0 {
            let a = brent(|a| j_at(a.max(1e-300)) - kh, 0.0, z2, 1e-14 * z2);
            return 2.0 * a.cosh();
        }
        // C = 2 − q, q > 0: J falls as q grows; J(q) ≤ (z1 − z2)/sqrt(q).
        let mut qhi = ((z1 - z2) / kh).powi(2);
        while no_minimum_integral(qhi, z1, z2) > kh {
            qhi *= 4.0;
        }
        let mut qlo = qhi * 0.25;
        while no_minimum_integral(qlo, z1, z2) < kh && qlo > 1e-300 {
            qlo *= 0.1;
        }
        let x = brent(
            |x| no_minimum_integral(x.exp(), z1, z2) - kh,
            qlo.ln(),
            qhi.ln(),
            1e-13,
        );
        2.0 - x.exp()
    }

    /// Double-layer pressure at gap h, Pa (positive = repulsive).
    pub fn pressure(&self, h: f64) -> f64 {
        match self.midplane(h) {
            MidPlane::Minimum(u) => {
                let s = (0.5 * u).sinh();
                2.0 * self.pressure_scale * s * s
            }
            MidPlane::NoMinimum(c) => 0.5 * self.pressure_scale * (c - 2.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::mineral::surface_potential;

    fn i_by_quadrature(u: f64, z: f64) -> f64 {
        // y = u + w² removes the 1/sqrt endpoint singularity.
        let (cu, su) = (u.cosh(), u.sinh());
        integrate(
            |w| {
                if w == 0.0 {
                    return 2.0 / (2.0 * su).sqrt();
                }
                let w2 = w * w;
                // 2cosh(u+w²) − 2cosh u = 2[cosh u · 2sinh²(w²/2) + sinh u sinh w²]
                let sh = (0.5 * w2).sinh();
                let d = 2.0 * (cu * 2.0 * sh * sh + su * w2.sinh());
                2.0 * w / d.sqrt()
            },
            0.0,
            (z - u).sqrt(),
            1e-13,
        )
    }

    #[test]
    fn spacing_integral_check_values() {
        for (u, z, v) in [
            (0.5, 3.0, 2.280_018_965_1),
            (2.0, 8.0, 1.124_427_839_7),
            (6.0, 12.0, 0.151_451_373_8),
            (0.001, 8.0, 8.950_560_905_0),
            (7.9, 8.0, 0.012_076_520_5),
        ] {
            let got = spacing_integral(u, z);
            assert!(((got - v) / v).abs() < 1e-9, "I({u},{z}) = {got}, want {v}");
        }
    }

    #[test]
    fn spacing_integral_equals_quadrature() {
        for &u in &[1e-3, 0.01, 0.1, 0.5, 1.0, 2.0, 5.0, 10.0] {
            for &dz in &[1e-3, 0.1, 1.0, 3.0, 8.0] {
                let z = u + dz;
                let a = spacing_integral(u, z);
                let b = i_by_quadrature(u, z);
                assert!(((a - b) / b).abs() < 1e-9, "u={u} z={z}: {a} vs {b}");
            }
        }
    }

    fn check_kpa(got_pa: f64, want_kpa: f64) {
        let got = got_pa / 1e3;
        assert!(
            ((got - want_kpa) / want_kpa).abs() < 1e-3,
            "{got} kPa vs {want_kpa} kPa"
        );
    }

    #[test]
    fn identical_plates_table() {
        let f = Fluid::new(1e-3, 1.0, 298.0, 80.0);
        let gaps = [0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0];
        let cp = [6442.0, 3412.0, 1341.0, 288.5, 77.16, 17.19, 0.81];
        let cc = [9607.0, 3878.0, 1382.0, 289.3, 77.19, 17.19, 0.81];
        let pot = DdlPair::new(&f, 0.1206, 0.1206, BoundaryCondition::ConstantPotential);
        let chg = DdlPair::new(&f, 0.1206, 0.1206, BoundaryCondition::ConstantCharge);
        for i in 0..gaps.len() {
            let h = gaps[i] * 1e-9;
            // The 50 nm entries are given to two digits only.
            if gaps[i] == 50.0 {
                assert!((pot.pressure(h) / 1e3 - cp[i]).abs() < 0.005);
                assert!((chg.pressure(h) / 1e3 - cc[i]).abs() < 0.005);
                continue;
            }
            check_kpa(pot.pressure(h), cp[i]);
            check_kpa(chg.pressure(h), cc[i]);
        }
    }

    /// physics.md's table, to 1e-3 relative, except at 0.5 nm under constant potential: there
    /// (the no-minimum branch) P moves ~2e-3 per 1e-4 of φ0, and physics.md's φ0 values sit 1.3e-4
    /// above CODATA's (see mineral.rs), so that entry is held to 3e-3.
    #[test]
    fn dissimilar_plates_table() {
        let f = Fluid::new(1e-3, 1.0, 298.0, 80.0);
        let gaps = [0.5, 1.0, 2.0, 5.0, 10.0, 20.0];
        let cc = [6855.0, 2858.0, 1085.0, 251.7, 71.11, 16.34];
        let cp = [873.7, 1697.0, 941.7, 247.2, 70.91, 16.33];
        let pot = DdlPair::new(&f, 0.1206, 0.05, BoundaryCondition::ConstantPotential);
        let chg = DdlPair::new(&f, 0.05, 0.1206, BoundaryCondition::ConstantCharge);
        for i in 0..gaps.len() {
            let h = gaps[i] * 1e-9;
            check_kpa(chg.pressure(h), cc[i]);
            let p = pot.pressure(h) / 1e3;
            let tol = if gaps[i] == 0.5 { 3e-3 } else { 1e-3 };
            assert!(
                ((p - cp[i]) / cp[i]).abs() < tol,
                "{p} kPa vs {} kPa",
                cp[i]
            );
        }
    }

    #[test]
    fn switch_gap_and_continuity() {
        let f = Fluid::new(1e-3, 1.0, 298.0, 80.0);
        let pair = DdlPair::with_potentials(&f, 8.32, 6.57);
        let hs = pair.switch_gap();
        // Independent: adaptive quadrature of I(z2, z1) / K gives 0.82939 nm; physics.md's
        // 0.828 is 1.7e-3 below it (mpmath at 30 digits agrees with the quadrature).
        let quad = i_by_quadrature(6.57, 8.32) / pair.kappa;
        assert!(((hs - quad) / quad).abs() < 1e-9, "{hs} vs {quad}");
        assert!(
            ((hs * 1e9 - 0.828) / 0.828).abs() < 2e-3,
            "h* = {} nm",
            hs * 1e9
        );
        let below = pair.pressure(hs * (1.0 - 1e-9));
        let above = pair.pressure(hs * (1.0 + 1e-9));
        assert!(((below - above) / above).abs() < 1e-6, "{below} vs {above}");
        assert!(matches!(pair.midplane(hs * 0.99), MidPlane::NoMinimum(_)));
        // Below the switch the pressure falls and turns attractive.
        let p: Vec<f64> = [0.8, 0.6, 0.4, 0.2, 0.1, 0.05]
            .iter()
            .map(|x| pair.pressure(x * 1e-9))
            .collect();
        for w in p.windows(2) {
            assert!(w[1] < w[0], "{p:?}");
        }
        assert!(*p.last().unwrap() < 0.0, "{p:?}");
        // The check-table potentials round to (8.32, 6.57).
        assert!((surface_potential(0.1206, &f) - 8.32).abs() < 0.01);
        assert!((surface_potential(0.05, &f) - 6.57).abs() < 0.01);
    }

    #[test]
    fn weak_overlap_limit() {
        let f = Fluid::new(1e-3, 1.0, 298.0, 80.0);
        let pair = DdlPair::new(&f, 0.1206, 0.1206, BoundaryCondition::ConstantPotential);
        let z = surface_potential(0.1206, &f);
        let h = 16.0 / pair.kappa;
        let approx =
            32.0 * pair.pressure_scale * (z / 4.0).tanh().powi(2) * (-pair.kappa * h).exp();
        assert!(((pair.pressure(h) - approx) / approx).abs() < 1e-4);
    }
}
