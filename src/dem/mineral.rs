//! Clay minerals: surface charge, plate thickness, surface potential (physics.md §3).

use super::constants::{FARADAY, WATER_DENSITY};
use super::fluid::Fluid;
use super::spec::MineralSpec;

/// The two minerals of a mixture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MineralKind {
    Montmorillonite,
    Kaolinite,
}

impl MineralKind {
    pub const ALL: [MineralKind; 2] = [MineralKind::Montmorillonite, MineralKind::Kaolinite];

    pub fn name(self) -> &'static str {
        match self {
            MineralKind::Montmorillonite => "montmorillonite",
            MineralKind::Kaolinite => "kaolinite",
        }
    }
}

/// Defaults of physics.md §3, in the units of the job spec.
#[derive(Debug, Clone, Copy)]
pub struct MineralDefaults {
    pub specific_surface_m2_per_g: f64,
    pub cec_meq_per_100g: f64,
    pub specific_gravity: f64,
    pub length_nm: f64,
    pub hamaker_j: f64,
    pub flexible: bool,
    pub segments: u32,
    pub youngs_modulus_gpa: f64,
}

impl MineralDefaults {
    pub const MONTMORILLONITE: MineralDefaults = MineralDefaults {
        specific_surface_m2_per_g: 800.0,
        cec_meq_per_100g: 100.0,
        specific_gravity: 2.70,
        length_nm: 200.0,
        hamaker_j: 2.2e-20,
        flexible: true,
        segments: 4,
        youngs_modulus_gpa: 100.0,
    };
    pub const KAOLINITE: MineralDefaults = MineralDefaults {
        specific_surface_m2_per_g: 15.0,
        cec_meq_per_100g: 3.0,
        specific_gravity: 2.60,
        length_nm: 500.0,
        hamaker_j: 2.2e-20,
        flexible: false,
        segments: 1,
        youngs_modulus_gpa: 100.0,
    };

    pub fn of(kind: MineralKind) -> MineralDefaults {
        match kind {
            MineralKind::Montmorillonite => Self::MONTMORILLONITE,
            MineralKind::Kaolinite => Self::KAOLINITE,
        }
    }
}

/// A mineral with every parameter resolved, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mineral {
    /// Specific surface, m²/g.
    pub specific_surface_m2_per_g: f64,
    /// Cation exchange capacity, meq/100 g.
    pub cec_meq_per_100g: f64,
    pub specific_gravity: f64,
    /// Plate length, m.
    pub length: f64,
    /// Thickness of one layer, m.
    pub layer_thickness: f64,
    /// Hamaker constant in water, J.
    pub hamaker: f64,
    pub flexible: bool,
    /// Rigid segments per plate (1 when not flexible).
    pub segments: u32,
    /// Layers stacked in one particle (tactoid); particle thickness = layers · layer thickness.
    pub layers_per_particle: u32,
    /// Young's modulus of the layer, Pa.
    pub youngs_modulus: f64,
}

/// Plate thickness of paper Eq. 5, t = 2/(Gs ρw S), in nm: 2000/(S·Gs) with S in m²/g.
pub fn eq5_thickness_nm(specific_surface_m2_per_g: f64, specific_gravity: f64) -> f64 {
    // t [m] = 2 / (Gs ρw [kg/m³] · S [m²/kg]); S [m²/kg] = 1000 · S [m²/g].
    2.0 / (specific_gravity * WATER_DENSITY * specific_surface_m2_per_g * 1000.0) * 1e9
}

impl Mineral {
    /// Resolve the spec's overrides against the defaults.
    pub fn resolve(s: &MineralSpec, d: &MineralDefaults) -> Mineral {
        let ss = s
            .specific_surface_m2_per_g
            .unwrap_or(d.specific_surface_m2_per_g);
        let gs = s.specific_gravity.unwrap_or(d.specific_gravity);
        let flexible = s.flexible.unwrap_or(d.flexible);
        let segments = if flexible {
            s.segments.unwrap_or(d.segments.max(2))
        } else {
            1
        };
        Mineral {
            specific_surface_m2_per_g: ss,
            cec_meq_per_100g: s.cec_meq_per_100g.unwrap_or(d.cec_meq_per_100g),
            specific_gravity: gs,
            length: s.length_nm.unwrap_or(d.length_nm) * 1e-9,
            layer_thickness: s.thickness_nm.unwrap_or_else(|| eq5_thickness_nm(ss, gs)) * 1e-9,
            hamaker: s.hamaker_j.unwrap_or(d.hamaker_j),
            flexible,
            segments,
            layers_per_particle: s.layers_per_particle.unwrap_or(1),
            youngs_modulus: s.youngs_modulus_gpa.unwrap_or(d.youngs_modulus_gpa) * 1e9,
        }
    }

    /// The spec with every field explicit (the canonical form), each the spec's own value or
    /// the default that [`Mineral::resolve`] takes for it, in the spec's units: never converted
    /// to SI and back (200 nm would come back as 200.00000000000003), so the canonical form
    /// resolves to this very mineral, bit for bit, and the server, which runs the canonical
    /// form, computes what `claydem run` computes of the spec as written.
    pub fn filled(s: &MineralSpec, d: &MineralDefaults) -> MineralSpec {
        let m = Mineral::resolve(s, d);
        let ss = m.specific_surface_m2_per_g;
        let gs = m.specific_gravity;
        MineralSpec {
            specific_surface_m2_per_g: Some(ss),
            cec_meq_per_100g: Some(m.cec_meq_per_100g),
            specific_gravity: Some(gs),
            length_nm: Some(s.length_nm.unwrap_or(d.length_nm)),
            thickness_nm: Some(s.thickness_nm.unwrap_or_else(|| eq5_thickness_nm(ss, gs))),
            hamaker_j: Some(m.hamaker),
            flexible: Some(m.flexible),
            segments: Some(m.segments),
            layers_per_particle: Some(m.layers_per_particle),
            youngs_modulus_gpa: Some(s.youngs_modulus_gpa.unwrap_or(d.youngs_modulus_gpa)),
        }
    }

    /// Thickness of one particle (a tactoid of `layers_per_particle` layers), m.
    pub fn particle_thickness(&self) -> f64 {
        self.layer_thickness * self.layers_per_particle as f64
    }

    /// Surface charge density σ = CEC · 1e-5 · F / S, C/m².
    pub fn surface_charge(&self) -> f64 {
        surface_charge(self.cec_meq_per_100g, self.specific_surface_m2_per_g)
    }

    /// Dimensionless surface potential of an isolated plate in `fluid` (paper Eq. 6).
    pub fn surface_potential(&self, fluid: &Fluid) -> f64 {
        surface_potential(self.surface_charge(), fluid)
    }

    /// Solid density, kg/m³.
    pub fn density(&self) -> f64 {
        self.specific_gravity * WATER_DENSITY
    }
}

/// σ = CEC · 1e-5 · F / S, C/m² (CEC in meq/100 g, S in m²/g).
pub fn surface_charge(cec_meq_per_100g: f64, specific_surface_m2_per_g: f64) -> f64 {
    cec_meq_per_100g * 1e-5 * FARADAY / specific_surface_m2_per_g
}

/// Grahame relation (paper Eq. 6, SI): z = 2 asinh(σ / sqrt(8 n εr ε0 k T)).
pub fn surface_potential(sigma: f64, fluid: &Fluid) -> f64 {
    2.0 * (sigma / (8.0 * fluid.ion_density() * fluid.permittivity() * fluid.kt()).sqrt()).asinh()
}

/// Σ = σ² / (2 εr ε0 n k T): the dimensionless charge of the constant-charge condition (§4.2).
pub fn charge_parameter(sigma: f64, fluid: &Fluid) -> f64 {
    sigma * sigma / (2.0 * fluid.permittivity() * fluid.ion_density() * fluid.kt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::constants::{AVOGADRO, BOLTZMANN};

    /// The canonical form of a mineral, through JSON as the server stores it, resolves to the
    /// same mineral bit for bit: defaults, overrides and the Eq. 5 thickness of an overridden
    /// surface alike.
    #[test]
    fn a_filled_mineral_spec_resolves_to_the_same_mineral() {
        let overrides = MineralSpec {
            specific_surface_m2_per_g: Some(612.3),
            length_nm: Some(333.3),
            youngs_modulus_gpa: Some(71.7),
            layers_per_particle: Some(3),
            ..MineralSpec::default()
        };
        for d in [MineralDefaults::MONTMORILLONITE, MineralDefaults::KAOLINITE] {
            for s in [MineralSpec::default(), overrides.clone()] {
                let json = serde_json::to_string(&Mineral::filled(&s, &d)).unwrap();
                let back: MineralSpec = serde_json::from_str(&json).unwrap();
                assert_eq!(
                    Mineral::resolve(&back, &d),
                    Mineral::resolve(&s, &d),
                    "{json}"
                );
            }
        }
        let f = Mineral::filled(&MineralSpec::default(), &MineralDefaults::MONTMORILLONITE);
        assert_eq!(
            f.length_nm,
            Some(200.0),
            "the default as written, not via metres"
        );
    }

    #[test]
    fn charge_and_thickness_match_physics_md() {
        let m = Mineral::resolve(&MineralSpec::default(), &MineralDefaults::MONTMORILLONITE);
        let k = Mineral::resolve(&MineralSpec::default(), &MineralDefaults::KAOLINITE);
        assert!((m.surface_charge() - 0.1206).abs() < 5e-5);
        assert!((k.surface_charge() - 0.193).abs() < 5e-4);
        assert!((m.layer_thickness * 1e9 - 0.926).abs() < 5e-4);
        assert!((k.layer_thickness * 1e9 - 51.3).abs() < 0.05);
        // Eq. 5 is 2000/(S·Gs) nm exactly.
        assert!((eq5_thickness_nm(800.0, 2.7) - 2000.0 / 2160.0).abs() < 1e-12);
    }

    /// physics.md's φ0 checks sit 0.0011–0.0013 above what both its SI form and its own Gaussian
    /// form (with 230.068) give with CODATA constants, so they are held to 2e-4 relative.
    #[test]
    fn surface_potential_matches_physics_md() {
        for (c, z) in [(1e-4, 10.633), (1e-3, 8.331), (1e-2, 6.032), (0.1, 3.771)] {
            let f = Fluid::new(c, 1.0, 298.0, 80.0);
            let got = surface_potential(0.1206, &f);
            assert!(((got - z) / z).abs() <= 2e-4, "c={c}: {got} vs {z}");
        }
    }

    /// The paper's Gaussian form φ0 = 2 asinh(ρ / (230 sqrt(n ε T))) equals the SI form.
    #[test]
    fn gaussian_form_equals_si() {
        let c230 = (2.0 * AVOGADRO * 1e-3 * BOLTZMANN * 1e7 / std::f64::consts::PI).sqrt();
        assert!((c230 - 230.068).abs() < 1e-3, "{c230}");
        for &c in &[1e-6, 1e-4, 1e-3, 1e-2, 0.1, 1.0] {
            for &eps in &[10.0, 80.0] {
                for &t in &[273.0, 298.0, 373.0] {
                    let f = Fluid::new(c, 1.0, t, eps);
                    let sigma = 0.1206;
                    let rho_esu = sigma * 2.997_924_58e5;
                    let gauss = 2.0 * (rho_esu / (c230 * (c * eps * t).sqrt())).asinh();
                    let si = surface_potential(sigma, &f);
                    assert!(((gauss - si) / si).abs() < 1e-6, "{gauss} vs {si}");
                }
            }
        }
    }
}
