//! The result of a job and the progress reports sent while it runs.

use serde::{Deserialize, Serialize};

use super::spec::Model;

/// Which branch of the loading path a point belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Branch {
    Loading,
    Unloading,
}

/// One stage of the e–log σ' curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StagePoint {
    /// Target vertical effective stress of the stage, kPa.
    pub stress_kpa: f64,
    /// Stress measured on the top platen at the end of the stage, kPa.
    pub measured_stress_kpa: f64,
    pub void_ratio: f64,
    pub branch: Branch,
    pub converged: bool,
    /// Why the stage did not converge (absent when it did).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// Integration steps spent on the stage (0 for the theory model).
    pub steps: u64,
    /// Final unbalanced-force ratio (0 for the theory model).
    pub unbalanced_ratio: f64,
    /// Largest mechanical overlap divided by the thinner plate's thickness, over every step of
    /// the stage (transients of the seating and of force chains included).
    pub max_overlap_ratio: f64,
    /// The same at the stage's last step: at a converged stage the equilibrium's, which the
    /// contact stiffness keeps within 1.1 × `solver.max_overlap_ratio` (physics.md §6).
    #[serde(default)]
    pub final_overlap_ratio: f64,
    /// Mean angle of the plates from the horizontal, degrees (0 = face-to-face stack).
    pub mean_orientation_deg: f64,
    /// Mean number of interacting neighbours per plate.
    pub coordination: f64,
    /// The theory stack collapsed to contact (van der Waals beat the double layer).
    #[serde(default)]
    pub collapsed: bool,
    /// Under `solver.strip_rule: "hybrid"`, the step from which the stage ran under the
    /// conservative rule because it had stalled under the ray rule (absent when it did not).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub conservative_from_step: Option<u64>,
}

impl StagePoint {
    /// A point that an exact (not stepped) model reaches: converged, the measured stress the
    /// target, no steps, no overlap, no orientation or coordination.
    pub fn exact(stress_kpa: f64, void_ratio: f64, branch: Branch) -> Self {
        Self {
            stress_kpa,
            measured_stress_kpa: stress_kpa,
            void_ratio,
            branch,
            converged: true,
            reason: None,
            steps: 0,
            unbalanced_ratio: 0.0,
            max_overlap_ratio: 0.0,
            final_overlap_ratio: 0.0,
            mean_orientation_deg: 0.0,
            coordination: 0.0,
            collapsed: false,
            conservative_from_step: None,
        }
    }
}

/// A least-squares slope −Δe/Δlog10 σ' over a stress range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IndexFit {
    pub value: f64,
    pub from_kpa: f64,
    pub to_kpa: f64,
    pub r2: f64,
    /// Number of points in the fit.
    pub points: usize,
    /// How many of those points are stages that did not converge: a fit with any is an estimate
    /// from budget-bound states, not from equilibria.
    #[serde(default)]
    pub unconverged_points: usize,
}

/// How many plates of each mineral the sample holds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ParticleCounts {
    pub montmorillonite: u32,
    pub kaolinite: u32,
}

/// Result of one job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobResult {
    pub model: Model,
    pub curve: Vec<StagePoint>,
    /// Compression index (null when the loading branch has fewer than 2 points).
    pub cc: Option<IndexFit>,
    /// Swelling index (null without an unloading branch), next to the peak stress (see
    /// [`super::indices::swelling_index`]).
    pub cs: Option<IndexFit>,
    pub particles: ParticleCounts,
    /// Segment-steps performed (bodies × steps summed over stages).
    pub segment_steps: u64,
    pub wall_time_s: f64,
    pub warnings: Vec<String>,
}

/// A progress report from a running job.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// Index of the current stage (0-based).
    pub stage: usize,
    pub stages: usize,
    /// Steps done in the current stage.
    pub step: u64,
    pub void_ratio: f64,
    pub unbalanced_ratio: f64,
    /// Fraction of the whole job done, 0..=1.
    pub fraction: f64,
}

/// Why a job did not produce a result.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RunError {
    #[error("cancelled")]
    Cancelled,
    #[error("invalid spec: {0}")]
    Invalid(#[from] super::spec::SpecError),
    #[error("{0}")]
    Failed(String),
}
