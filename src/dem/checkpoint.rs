//! A DEM run's state as data, between two stages or in the middle of one: what a run needs to
//! go on and end with the result the uninterrupted run gives, bit for bit.
//!
//! A stage starts from the poses of the last one with every velocity zeroed, so between stages
//! the state is small: the poses, the platen's height, the neighbour list with its friction
//! history, the integrator's stiffness memories and damping coefficient, the contact
//! stiffening, and the curve so far. In the middle of a stage ([`InStage`]) it adds the
//! motion (velocities, the FIRE state, the flexible plates' last mass matrices), the contact
//! stiffness of the moment and the stage's own state ([`StageState`]). The solver reads and
//! writes no files; the caller keeps the checkpoint wherever it likes (`claydem run
//! --checkpoint`). Floats must survive the round trip exactly: serde_json's `float_roundtrip`
//! feature parses them back to the same bits.

use serde::{Deserialize, Serialize};

use super::dynamics::integrate::{Memory, Motion};
use super::dynamics::neighbours::ListSnapshot;
use super::result::StagePoint;
use super::stage::StageState;

/// The state of a DEM run after its first `next_stage` stages, and within the next one if
/// `in_stage` is set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The spec's canonical hash ([`super::JobSpec::canonical_hash`], solver revision
    /// included): a checkpoint resumes only the computation it was taken from.
    pub spec_hash: String,
    /// Wall time of the stages done, s.
    pub elapsed_s: f64,
    pub segment_steps: u64,
    /// The stages done, one point each: the run goes on with stage `curve.len()` (0-based).
    pub curve: Vec<StagePoint>,
    pub warnings: Vec<String>,
    /// Centre of every segment, m, and its angle, rad.
    pub pos: Vec<[f64; 2]>,
    pub angle: Vec<f64>,
    /// Height of the top platen, m.
    pub top: f64,
    /// Factor on the contact stiffness raised at an equilibrium (`Scene::stiffen_contacts`).
    pub contact_boost: f64,
    pub integrator: Memory,
    pub list: ListSnapshot,
    /// The stage in progress, for a checkpoint taken in its middle; None between stages (and in
    /// the checkpoints of claydem before it had these).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub in_stage: Option<InStage>,
}

/// What a checkpoint taken in the middle of stage [`Checkpoint::next_stage`] adds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InStage {
    pub stage: StageState,
    /// Velocity of every segment, m per scaled time unit, its angular velocity, rad per scaled
    /// time unit, and the top platen's velocity.
    pub vel: Vec<[f64; 2]>,
    pub omega: Vec<f64>,
    pub top_vel: f64,
    /// Contact stiffnesses of the moment, N/m² (the stage's, times any stiffening within it).
    pub k_n: f64,
    pub k_s: f64,
    /// Whether the strips follow the conservative rule now (the hybrid rule switches on a stall).
    pub conservative: bool,
    pub motion: Motion,
}

impl InStage {
    /// Why this cannot be the state of a stage of `bodies` segments, or None if it can.
    fn mismatch(&self, bodies: usize) -> Option<String> {
        let s = &self.stage;
        if self.vel.len() != bodies || self.omega.len() != bodies || s.x_start.len() != bodies {
            return Some(format!(
                "checkpoint: its stage in progress does not have the run's {bodies} segments"
            ));
        }
        let m = &self.motion;
        let finite = s.is_finite()
            && self
                .vel
                .iter()
                .flatten()
                .chain(&self.omega)
                .chain([&self.top_vel, &self.k_n, &self.k_s, &m.fire_dt, &m.fire_a])
                .all(|x| x.is_finite());
        (!finite)
            .then(|| "checkpoint: its stage in progress holds a number that is not finite".into())
    }
}

impl Checkpoint {
    /// Stages done, the (0-based) stage the run goes on with.
    pub fn next_stage(&self) -> usize {
        self.curve.len()
    }

    /// Why this checkpoint cannot resume the run of a spec of canonical hash `spec_hash` with
    /// `bodies` segments and `stages` stages, or None if it can.
    pub fn mismatch(&self, spec_hash: &str, bodies: usize, stages: usize) -> Option<String> {
        if self.spec_hash != spec_hash {
            return Some(format!(
                "checkpoint: taken from another spec or solver revision (hash {}, this run's {spec_hash})",
                self.spec_hash
            ));
        }
        if self.pos.len() != bodies || self.angle.len() != bodies {
            return Some(format!(
                "checkpoint: {} segments, this run has {bodies}",
                self.pos.len()
            ));
        }
        if self.next_stage() > stages {
            return Some(format!(
                "checkpoint: {} stages done, of {stages}",
                self.next_stage()
            ));
        }
        let finite = self
            .pos
            .iter()
            .flatten()
            .chain(&self.angle)
            .all(|x| x.is_finite())
            && self.top.is_finite()
            && self.contact_boost.is_finite()
            && self.contact_boost >= 1.0;
        if !finite {
            return Some(
                "checkpoint: a pose, the platen or the contact stiffening is not finite".into(),
            );
        }
        if self.in_stage.is_some() && self.next_stage() == stages {
            return Some(format!(
                "checkpoint: a stage in progress after all {stages} stages"
            ));
        }
        self.in_stage.as_ref().and_then(|s| s.mismatch(bodies))
    }
}
