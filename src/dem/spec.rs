//! The job spec: what a user asks claydem to compute, as JSON.
//!
//! Field names carry their units (`stress_kpa`, `length_nm`, ...). Every field has the default of
//! `physics.md`, so `{}` is a valid spec. Unknown fields are rejected. [`JobSpec::parse`] and
//! [`JobSpec::validate`] report errors with a JSON pointer to the offending field.

use serde::{Deserialize, Serialize};

/// A spec error: the JSON pointer of the field (e.g. `/mixture/montmorillonite_fraction`) and why.
/// Shown as "field: why", or "why" alone for the document itself.
#[derive(Debug, Clone, PartialEq, thiserror::Error, Serialize)]
#[error("{field}{sep}{message}", sep = if .field.is_empty() { "" } else { ": " })]
pub struct SpecError {
    /// JSON pointer to the offending field ("" for the document itself).
    pub field: String,
    /// Human-readable reason.
    pub message: String,
}

impl SpecError {
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// `v` as a non-negative integer when it has no fractional part and fits a u64 (JSON Schema's
/// `integer` counts 3.0 as 3).
pub fn whole_number(v: f64) -> Option<u64> {
    // 2^64 is the first float past u64::MAX.
    (v.fract() == 0.0 && (0.0..18_446_744_073_709_551_616.0).contains(&v)).then_some(v as u64)
}

/// The integer fields read a JSON number as JSON Schema's `integer` does (api/openapi.yaml): any
/// number without a fractional part, so `3.0` is the integer 3 as much as `3` is; `2.5`, a
/// negative number or one past the field's type is refused like any other invalid value.
mod whole {
    use serde::de::{Error, Unexpected, Visitor};
    use serde::{Deserialize, Deserializer};

    /// A non-negative integer, written with or without a zero fractional part.
    struct Whole(u64);

    impl<'de> Deserialize<'de> for Whole {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V;
            impl Visitor<'_> for V {
                type Value = Whole;
                fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                    f.write_str("a non-negative integer")
                }
                fn visit_u64<E: Error>(self, v: u64) -> Result<Whole, E> {
                    Ok(Whole(v))
                }
                fn visit_i64<E: Error>(self, v: i64) -> Result<Whole, E> {
                    u64::try_from(v)
                        .map(Whole)
                        .map_err(|_| E::invalid_value(Unexpected::Signed(v), &self))
                }
                fn visit_f64<E: Error>(self, v: f64) -> Result<Whole, E> {
                    super::whole_number(v)
                        .map(Whole)
                        .ok_or_else(|| E::invalid_value(Unexpected::Float(v), &self))
                }
            }
            d.deserialize_any(V)
        }
    }

    fn narrow<E: Error>(v: u64) -> Result<u32, E> {
        u32::try_from(v).map_err(|_| E::invalid_value(Unexpected::Unsigned(v), &"a u32"))
    }

    pub fn u64<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
        Whole::deserialize(d).map(|w| w.0)
    }

    pub fn u32<'de, D: Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
        narrow(Whole::deserialize(d)?.0)
    }

    pub fn option_u32<'de, D: Deserializer<'de>>(d: D) -> Result<Option<u32>, D::Error> {
        Option::<Whole>::deserialize(d)?
            .map(|w| narrow(w.0))
            .transpose()
    }
}

/// Which model computes the curve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, Hash)]
#[serde(rename_all = "snake_case")]
pub enum Model {
    /// The one-dimensional parallel-stack theory of physics.md §7 (instant).
    Theory,
    /// The discrete element simulation of the oedometer test.
    #[default]
    Dem,
}

impl Model {
    /// Every model, in the order the spec lists them.
    pub const ALL: [Model; 2] = [Model::Theory, Model::Dem];

    /// The spec's name of the model.
    pub fn name(self) -> &'static str {
        match self {
            Model::Theory => "theory",
            Model::Dem => "dem",
        }
    }
}

/// Electrical boundary condition on the plate surfaces (physics.md §4.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, Hash)]
#[serde(rename_all = "snake_case")]
pub enum BoundaryCondition {
    #[default]
    ConstantPotential,
    ConstantCharge,
}

/// Initial arrangement of the plates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, Hash)]
#[serde(rename_all = "snake_case")]
pub enum Fabric {
    /// Loose, non-overlapping random placement and orientation.
    #[default]
    Random,
    /// A face-to-face stack (validation against the theory curve).
    Parallel,
}

/// Lateral boundary of the oedometer cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, Hash)]
#[serde(rename_all = "snake_case")]
pub enum LateralBoundary {
    #[default]
    Periodic,
    Walls,
}

/// How the strip rule of physics.md §5 turns the pressure on each strip into forces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, Hash)]
#[serde(rename_all = "snake_case")]
pub enum StripRule {
    /// physics.md §5 (Anandarajah's approximate treatment): P Δs along each strip's ray, at
    /// the hit point. Not conservative once plates tilt.
    Ray,
    /// The exact gradient of the strip energy ½W(h)Δs: normal to the face hit (P Δs / cos),
    /// the sideways force of a strip's cover changing where a face ends, the torque of a
    /// platen image turning, and a taper where rays graze a face. Conserves energy; the cover
    /// forces (about W, the double layer's energy per area) push overlapping faces apart
    /// sideways. The energy is made continuous in its gradient as well: each face is weighed
    /// by a ramp over its last two strips at free ends and by a partition of unity across
    /// joints, the strip energy is interpolated linearly between strip centres, and hits whose
    /// ray starts inside the other plate fade out before the floor λ = −t/2.
    Conservative,
    /// The ray rule, and the conservative rule for the rest of any stage whose unbalanced
    /// ratio stops falling (it has not halved over a window of steps, `oedometer`): the ray
    /// rule's cheaper steps where they settle, and where its net work keeps a stage from
    /// settling, the exact gradient, under which that stage ends at an equilibrium of a
    /// conserved energy. Each stage starts again on the ray rule. The default: it converges
    /// more stages of random fabrics than either rule alone, in fewer steps (README).
    #[default]
    Hybrid,
}

impl StripRule {
    /// Every rule, in the order the spec lists them.
    pub const ALL: [StripRule; 3] = [StripRule::Ray, StripRule::Conservative, StripRule::Hybrid];

    /// The spec's name of the rule.
    pub fn name(self) -> &'static str {
        match self {
            StripRule::Ray => "ray",
            StripRule::Conservative => "conservative",
            StripRule::Hybrid => "hybrid",
        }
    }
}

/// Quasi-static relaxation scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, Hash)]
#[serde(rename_all = "snake_case")]
pub enum Scheme {
    /// FIRE (Bitzek et al. 2006) on top of local damping.
    Fire,
    /// Cundall local non-viscous damping at the constant coefficient `solver.damping`, with a
    /// mass tensor per body and one mass matrix per flexible plate.
    Cundall,
    /// Cundall damping whose coefficient follows the assembly's power Σ F·v: `solver.damping`
    /// on every step where the bodies move against their net forces, easing toward a floor
    /// while they move with them (`dynamics::damping::AdaptiveDamping`). Coherent motions
    /// (a column compressing or swelling under the platen) keep their momentum; rattles are
    /// damped as hard as under plain Cundall damping.
    #[default]
    Adaptive,
}

impl Scheme {
    /// Every scheme, in the order the spec lists them.
    pub const ALL: [Scheme; 3] = [Scheme::Fire, Scheme::Cundall, Scheme::Adaptive];

    /// The spec's name of the scheme.
    pub fn name(self) -> &'static str {
        match self {
            Scheme::Fire => "fire",
            Scheme::Cundall => "cundall",
            Scheme::Adaptive => "adaptive",
        }
    }

    /// Whether the scheme is local (Cundall) damping with its mass tensors, at a constant or an
    /// adaptive coefficient.
    pub fn is_local_damping(self) -> bool {
        matches!(self, Scheme::Cundall | Scheme::Adaptive)
    }

    /// The time-step factor each scheme was measured best at (README): Cundall damping at 0.35,
    /// FIRE, whose own step grows to twice the base step, at 0.2. The adaptive scheme keeps
    /// Cundall damping's.
    pub fn default_time_step_factor(self) -> f64 {
        match self {
            Scheme::Cundall | Scheme::Adaptive => 0.35,
            Scheme::Fire => 0.2,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Mixture {
    /// Dry-mass fraction of montmorillonite, 0..=1 (the rest is kaolinite).
    pub montmorillonite_fraction: f64,
}

impl Default for Mixture {
    fn default() -> Self {
        Self {
            montmorillonite_fraction: 0.5,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FluidSpec {
    /// Concentration of each ion species, mol/L.
    pub concentration_mol_per_l: f64,
    /// Ion valence of the symmetric v:v electrolyte.
    #[serde(deserialize_with = "whole::u32")]
    pub valence: u32,
    pub temperature_k: f64,
    pub relative_permittivity: f64,
    pub boundary_condition: BoundaryCondition,
}

impl Default for FluidSpec {
    fn default() -> Self {
        Self {
            concentration_mol_per_l: 1e-3,
            valence: 1,
            temperature_k: 298.15,
            relative_permittivity: 78.5,
            boundary_condition: BoundaryCondition::ConstantPotential,
        }
    }
}

/// Optional per-mineral overrides; `None` takes the mineral's default of physics.md §3.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct MineralSpec {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub specific_surface_m2_per_g: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cec_meq_per_100g: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub specific_gravity: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub length_nm: Option<f64>,
    /// Thickness of one layer; default from paper Eq. 5, t = 2000/(S·Gs) nm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub thickness_nm: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hamaker_j: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flexible: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "whole::option_u32")]
    pub segments: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "whole::option_u32")]
    pub layers_per_particle: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub youngs_modulus_gpa: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct MineralsSpec {
    pub montmorillonite: MineralSpec,
    pub kaolinite: MineralSpec,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SampleSpec {
    /// Total number of plates (all minerals).
    #[serde(deserialize_with = "whole::u32")]
    pub particles: u32,
    #[serde(deserialize_with = "whole::u64")]
    pub seed: u64,
    pub fabric: Fabric,
    pub lateral_boundary: LateralBoundary,
    /// Void ratio of a generated `random` sample before the first stage; `None` starts from
    /// 1.2 times the theory model's void ratio at the first stage (`oedometer::Scene::build`).
    /// A `parallel` stack starts at the theory's gaps whatever this is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub initial_void_ratio: Option<f64>,
}

impl Default for SampleSpec {
    fn default() -> Self {
        Self {
            particles: 200,
            seed: 1,
            fabric: Fabric::Random,
            lateral_boundary: LateralBoundary::Periodic,
            initial_void_ratio: None,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoadingSpec {
    /// Loading stages, strictly increasing, kPa.
    pub stages_kpa: Vec<f64>,
    /// Unloading stages after the last loading stage, strictly decreasing, kPa.
    pub unloading_kpa: Vec<f64>,
}

impl LoadingSpec {
    /// Stages in all, loading and unloading.
    pub fn stage_count(&self) -> usize {
        self.stages_kpa.len() + self.unloading_kpa.len()
    }
}

impl Default for LoadingSpec {
    fn default() -> Self {
        Self {
            stages_kpa: vec![10.0, 20.0, 50.0, 100.0, 200.0, 400.0, 800.0, 1600.0],
            unloading_kpa: vec![800.0, 400.0, 200.0, 100.0, 50.0],
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverSpec {
    pub scheme: Scheme,
    /// Local damping coefficient α (Cundall); under the adaptive scheme, the coefficient of the
    /// steps where the bodies move against their forces.
    pub damping: f64,
    /// Equilibrium tolerance on the unbalanced-force ratio (physics.md §6).
    pub tolerance: f64,
    /// Step budget per stage; a stage that hits it is reported as not converged. The default,
    /// 50 000, converged 86 of 104 stages of eight 30-plate montmorillonite-bearing samples
    /// at 30aa14b where 20 000 converged 73, for 1.6 times the steps (README): the loose card-houses of
    /// the first loading stages need more than 20 000 steps to seat.
    #[serde(deserialize_with = "whole::u64")]
    pub max_steps_per_stage: u64,
    /// Safety factor on the critical time step; `None` uses the scheme's own
    /// ([`Scheme::default_time_step_factor`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub time_step_factor: Option<f64>,
    /// Strips per plate face; `None` uses the rule of physics.md §5 (≤ min(0.25/K, L/20)).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "whole::option_u32")]
    pub strips_per_face: Option<u32>,
    /// Coulomb friction coefficient μ of mechanical contact.
    pub friction_coefficient: f64,
    /// Largest admissible overlap as a fraction of the thinner plate (sets k_n).
    pub max_overlap_ratio: f64,
    /// How strip pressures become forces. Always written out in the canonical form, so that a
    /// spec that leaves it implicit does not share a cache key with results of an earlier
    /// default.
    pub strip_rule: StripRule,
    /// Under [`StripRule::Hybrid`], the window in steps over which a stage must halve its best
    /// unbalanced ratio; a stage that does not has stalled under the ray rule and finishes under
    /// the conservative rule. Always written out in the canonical form, so that a change of the
    /// default changes the cache key. The default, 5000, converged more random-fabric stages
    /// than 2000 at 20 and 30 plates with fewer conservative steps, and 10 000 fared no better
    /// (docs/measurements.md, sessions 28 and 29). Ignored under the other rules.
    #[serde(deserialize_with = "whole::u64")]
    pub stall_window_steps: u64,
    /// Worker threads for force evaluation; `None` uses the ambient rayon pool.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "whole::option_u32")]
    pub threads: Option<u32>,
}

impl Default for SolverSpec {
    fn default() -> Self {
        Self {
            scheme: Scheme::Adaptive,
            damping: 0.7,
            tolerance: 1e-4,
            max_steps_per_stage: 50_000,
            time_step_factor: None,
            strips_per_face: None,
            friction_coefficient: 0.3,
            max_overlap_ratio: 0.02,
            strip_rule: StripRule::Hybrid,
            stall_window_steps: 5000,
            threads: None,
        }
    }
}

impl SolverSpec {
    /// The time-step factor in force: the spec's, or the scheme's default.
    pub fn time_step_factor(&self) -> f64 {
        self.time_step_factor
            .unwrap_or_else(|| self.scheme.default_time_step_factor())
    }
}

/// A whole job spec. `{}` is valid: every field defaults to physics.md.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JobSpec {
    pub name: String,
    pub mixture: Mixture,
    pub fluid: FluidSpec,
    pub minerals: MineralsSpec,
    pub van_der_waals: bool,
    pub sample: SampleSpec,
    pub loading: LoadingSpec,
    pub model: Model,
    pub solver: SolverSpec,
}

impl Default for JobSpec {
    fn default() -> Self {
        Self {
            name: String::new(),
            mixture: Mixture::default(),
            fluid: FluidSpec::default(),
            minerals: MineralsSpec::default(),
            van_der_waals: true,
            sample: SampleSpec::default(),
            loading: LoadingSpec::default(),
            model: Model::Dem,
            solver: SolverSpec::default(),
        }
    }
}

/// Turn a serde path into a JSON pointer (`/a/b/3`).
fn pointer_of(path: &serde_path_to_error::Path) -> String {
    use serde_path_to_error::Segment;
    let mut out = String::new();
    for seg in path.iter() {
        match seg {
            Segment::Seq { index } => out.push_str(&format!("/{index}")),
            Segment::Map { key } => {
                out.push('/');
                out.push_str(&key.replace('~', "~0").replace('/', "~1"));
            }
            Segment::Enum { variant } => {
                out.push('/');
                out.push_str(variant);
            }
            Segment::Unknown => {}
        }
    }
    out
}

impl JobSpec {
    /// Parse and validate a spec from JSON text.
    pub fn parse(text: &str) -> Result<JobSpec, SpecError> {
        let value: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| SpecError::new("", format!("malformed JSON: {e}")))?;
        Self::from_value(value)
    }

    /// Deserialize and validate a spec from a JSON value.
    pub fn from_value(value: serde_json::Value) -> Result<JobSpec, SpecError> {
        if !value.is_object() {
            return Err(SpecError::new("", "a job spec must be a JSON object"));
        }
        // serde reads a struct from an array by position; a section must be an object.
        for section in [
            "fluid", "mixture", "minerals", "sample", "loading", "solver",
        ] {
            let v = &value[section];
            if !v.is_null() && !v.is_object() {
                return Err(SpecError::new(
                    format!("/{section}"),
                    "must be a JSON object",
                ));
            }
        }
        for mineral in ["montmorillonite", "kaolinite"] {
            let v = &value["minerals"][mineral];
            if !v.is_null() && !v.is_object() {
                return Err(SpecError::new(
                    format!("/minerals/{mineral}"),
                    "must be a JSON object",
                ));
            }
        }
        let spec: JobSpec = serde_path_to_error::deserialize(value).map_err(|e| {
            let field = pointer_of(e.path());
            let inner = e.into_inner().to_string();
            SpecError::new(field, inner)
        })?;
        spec.validate()?;
        Ok(spec)
    }

    /// Check every value against its admissible range.
    pub fn validate(&self) -> Result<(), SpecError> {
        // Bounds allow one part in 1e12, so a value at a bound survives the unit round trip of
        // the canonical form (1000 nm → m → 1000.0000000000001 nm).
        const SLACK: f64 = 1e-12;
        fn range(field: &str, v: f64, lo: f64, hi: f64, unit: &str) -> Result<(), SpecError> {
            if !v.is_finite() || v < lo - lo.abs() * SLACK || v > hi + hi.abs() * SLACK {
                let unit = if unit.is_empty() {
                    String::new()
                } else {
                    format!(" {unit}")
                };
                Err(SpecError::new(
                    field,
                    format!("must be between {lo} and {hi}{unit}, got {v}"),
                ))
            } else {
                Ok(())
            }
        }
        fn positive(field: &str, v: f64, hi: f64, unit: &str) -> Result<(), SpecError> {
            if !v.is_finite() || v <= 0.0 || v > hi + hi.abs() * SLACK {
                Err(SpecError::new(
                    field,
                    format!("must be positive and at most {hi} {unit}, got {v}"),
                ))
            } else {
                Ok(())
            }
        }
        fn count(field: &str, v: u64, lo: u64, hi: u64) -> Result<(), SpecError> {
            if v < lo || v > hi {
                Err(SpecError::new(
                    field,
                    format!("must be an integer from {lo} to {hi}, got {v}"),
                ))
            } else {
                Ok(())
            }
        }
        if self.name.chars().count() > 200 {
            return Err(SpecError::new("/name", "must be at most 200 characters"));
        }
        range(
            "/mixture/montmorillonite_fraction",
            self.mixture.montmorillonite_fraction,
            0.0,
            1.0,
            "(dry-mass fraction)",
        )?;
        let f = &self.fluid;
        if !f.concentration_mol_per_l.is_finite() || f.concentration_mol_per_l <= 0.0 {
            return Err(SpecError::new(
                "/fluid/concentration_mol_per_l",
                format!("must be positive, got {}", f.concentration_mol_per_l),
            ));
        }
        range(
            "/fluid/concentration_mol_per_l",
            f.concentration_mol_per_l,
            1e-7,
            1.0,
            "mol/L",
        )?;
        count("/fluid/valence", f.valence as u64, 1, 3)?;
        range("/fluid/temperature_k", f.temperature_k, 250.0, 450.0, "K")?;
        range(
            "/fluid/relative_permittivity",
            f.relative_permittivity,
            1.0,
            200.0,
            "",
        )?;
        for (name, m) in [
            ("montmorillonite", &self.minerals.montmorillonite),
            ("kaolinite", &self.minerals.kaolinite),
        ] {
            let p = |k: &str| format!("/minerals/{name}/{k}");
            if let Some(v) = m.specific_surface_m2_per_g {
                positive(&p("specific_surface_m2_per_g"), v, 3000.0, "m²/g")?;
            }
            if let Some(v) = m.cec_meq_per_100g {
                positive(&p("cec_meq_per_100g"), v, 1000.0, "meq/100 g")?;
            }
            if let Some(v) = m.specific_gravity {
                range(&p("specific_gravity"), v, 1.0, 10.0, "")?;
            }
            if let Some(v) = m.length_nm {
                range(&p("length_nm"), v, 5.0, 1e5, "nm")?;
            }
            if let Some(v) = m.thickness_nm {
                range(&p("thickness_nm"), v, 0.1, 1e3, "nm")?;
            }
            if let Some(v) = m.hamaker_j {
                range(&p("hamaker_j"), v, 0.0, 1e-18, "J")?;
            }
            if let Some(v) = m.segments {
                count(&p("segments"), v as u64, 1, 64)?;
            }
            if let Some(v) = m.layers_per_particle {
                count(&p("layers_per_particle"), v as u64, 1, 100)?;
            }
            if let Some(v) = m.youngs_modulus_gpa {
                positive(&p("youngs_modulus_gpa"), v, 1e4, "GPa")?;
            }
        }
        let s = &self.sample;
        count("/sample/particles", s.particles as u64, 1, 1_000_000)?;
        if let Some(e0) = s.initial_void_ratio {
            range("/sample/initial_void_ratio", e0, 0.5, 200.0, "")?;
        }
        let l = &self.loading;
        if l.stages_kpa.is_empty() {
            return Err(SpecError::new(
                "/loading/stages_kpa",
                "must hold at least one stress",
            ));
        }
        if l.stage_count() > 1000 {
            return Err(SpecError::new(
                "/loading/stages_kpa",
                "at most 1000 stages in all",
            ));
        }
        for (i, &p) in l.stages_kpa.iter().enumerate() {
            let field = format!("/loading/stages_kpa/{i}");
            positive(&field, p, 1e7, "kPa")?;
            if i > 0 && p <= l.stages_kpa[i - 1] {
                return Err(SpecError::new(
                    field,
                    format!(
                        "loading stages must be strictly increasing: {p} follows {}",
                        l.stages_kpa[i - 1]
                    ),
                ));
            }
        }
        let mut prev = *l.stages_kpa.last().expect("non-empty");
        for (i, &p) in l.unloading_kpa.iter().enumerate() {
            let field = format!("/loading/unloading_kpa/{i}");
            positive(&field, p, 1e7, "kPa")?;
            if p >= prev {
                return Err(SpecError::new(
                    field,
                    format!("unloading stages must be strictly decreasing below the last stage: {p} follows {prev}"),
                ));
            }
            prev = p;
        }
        let v = &self.solver;
        range("/solver/damping", v.damping, 0.0, 0.99, "")?;
        range("/solver/tolerance", v.tolerance, 1e-9, 0.5, "")?;
        count(
            "/solver/max_steps_per_stage",
            v.max_steps_per_stage,
            1,
            1_000_000_000,
        )?;
        count(
            "/solver/stall_window_steps",
            v.stall_window_steps,
            super::oedometer::CHECK_EVERY,
            1_000_000_000,
        )?;
        if let Some(f) = v.time_step_factor {
            range("/solver/time_step_factor", f, 1e-3, 1.0, "")?;
        }
        if let Some(n) = v.strips_per_face {
            count("/solver/strips_per_face", n as u64, 1, 1000)?;
        }
        range(
            "/solver/friction_coefficient",
            v.friction_coefficient,
            0.0,
            10.0,
            "",
        )?;
        range(
            "/solver/max_overlap_ratio",
            v.max_overlap_ratio,
            1e-4,
            0.5,
            "",
        )?;
        if let Some(n) = v.threads {
            count("/solver/threads", n as u64, 1, 256)?;
        }
        Ok(())
    }

    /// The canonical form: every mineral default filled in, so two specs that mean the same
    /// computation serialize identically (used as the cache key).
    pub fn canonical(&self) -> JobSpec {
        let mut c = self.clone();
        c.solver.time_step_factor = Some(c.solver.time_step_factor());
        for (m, d) in [
            (
                &mut c.minerals.montmorillonite,
                super::mineral::MineralDefaults::MONTMORILLONITE,
            ),
            (
                &mut c.minerals.kaolinite,
                super::mineral::MineralDefaults::KAOLINITE,
            ),
        ] {
            *m = super::mineral::Mineral::filled(m, &d);
        }
        c
    }

    /// A stable hex digest of the computation a spec asks for: the [`digest`](Self::digest) of
    /// the canonical form without the name (a label, not an input of the computation).
    pub fn canonical_hash(&self) -> String {
        self.canonical_hash_at(crate::dem::REVISION)
    }

    /// [`canonical_hash`](Self::canonical_hash) as solver revision `revision` computes it (how
    /// the hashes of a database written by another revision are recognised).
    pub fn canonical_hash_at(&self, revision: u32) -> String {
        let mut c = self.canonical();
        c.name.clear();
        c.digest_at(revision)
    }

    /// SHA-256 (hex) of the solver's [`REVISION`](crate::dem::REVISION) and this spec's JSON
    /// as it stands: the same spec asks a different computation of another revision.
    pub fn digest(&self) -> String {
        self.digest_at(crate::dem::REVISION)
    }

    /// [`digest`](Self::digest) as solver revision `revision` computes it.
    pub fn digest_at(&self, revision: u32) -> String {
        use sha2::Digest;
        let json = serde_json::to_string(self).expect("spec serializes");
        let mut hasher = sha2::Sha256::new();
        hasher.update(format!("claydem solver revision {revision}\n"));
        hasher.update(json.as_bytes());
        hasher
            .finalize()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }
}
