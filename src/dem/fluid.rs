//! The pore fluid: a symmetric v:v electrolyte (physics.md §2).

use super::constants::{AVOGADRO, BOLTZMANN, ELEMENTARY_CHARGE, VACUUM_PERMITTIVITY};
use super::spec::FluidSpec;

/// Pore-fluid state in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fluid {
    /// Concentration of each ion species, mol/L.
    pub concentration_mol_per_l: f64,
    pub valence: f64,
    /// Temperature, K.
    pub temperature: f64,
    pub relative_permittivity: f64,
}

impl Fluid {
    pub fn new(concentration_mol_per_l: f64, valence: f64, temperature: f64, eps_r: f64) -> Self {
        Self {
            concentration_mol_per_l,
            valence,
            temperature,
            relative_permittivity: eps_r,
        }
    }

    pub fn from_spec(s: &FluidSpec) -> Self {
        Self::new(
            s.concentration_mol_per_l,
            s.valence as f64,
            s.temperature_k,
            s.relative_permittivity,
        )
    }

    /// Ion number density n = c · 1000 · N_A, 1/m³.
    pub fn ion_density(&self) -> f64 {
        self.concentration_mol_per_l * 1000.0 * AVOGADRO
    }

    /// Thermal energy k T, J.
    pub fn kt(&self) -> f64 {
        BOLTZMANN * self.temperature
    }

    /// Permittivity εr ε0, F/m.
    pub fn permittivity(&self) -> f64 {
        self.relative_permittivity * VACUUM_PERMITTIVITY
    }

    /// Inverse Debye length K = sqrt(2 n v² e² / (εr ε0 k T)), 1/m (paper Eq. 4).
    pub fn inverse_debye_length(&self) -> f64 {
        let ve = self.valence * ELEMENTARY_CHARGE;
        (2.0 * self.ion_density() * ve * ve / (self.permittivity() * self.kt())).sqrt()
    }

    /// Osmotic pressure scale 2 n k T, Pa: P = 2nkT (cosh u − 1).
    pub fn pressure_scale(&self) -> f64 {
        2.0 * self.ion_density() * self.kt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn debye_lengths_match_physics_md() {
        for (c, expect_nm) in [(1e-4, 30.70), (1e-3, 9.709), (1e-2, 3.070), (0.1, 0.971)] {
            let f = Fluid::new(c, 1.0, 298.0, 80.0);
            let got = 1e9 / f.inverse_debye_length();
            assert!(
                ((got - expect_nm) / expect_nm).abs() < 5e-4,
                "c={c}: {got} nm vs {expect_nm}"
            );
        }
    }

    #[test]
    fn pressure_scale_is_4956_kpa_per_molar() {
        let f = Fluid::new(1.0, 1.0, 298.0, 80.0);
        assert!((f.pressure_scale() / 1e3 - 4956.0).abs() < 1.0);
    }
}
