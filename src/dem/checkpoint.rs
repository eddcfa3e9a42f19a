//! A DEM run's state between two stages, as data: what a run needs to go on from the next stage
//! and end with the result the uninterrupted run gives, bit for bit.
//!
//! A stage starts from the poses of the last one with every velocity zeroed, so between stages
//! the state is small: the poses, the platen's height, the neighbour list with its friction
//! history, the integrator's stiffness memories and damping coefficient, the contact
//! stiffening, and the curve so far. The solver reads and writes no files; the caller keeps the
//! checkpoint wherever it likes (`claydem run --checkpoint`). Floats must survive the round
//! trip exactly: serde_json's `float_roundtrip` feature parses them back to the same bits.

use serde::{Deserialize, Serialize};

use super::dynamics::integrate::Memory;
use super::dynamics::neighbours::ListSnapshot;
use super::result::StagePoint;

/// The state of a DEM run after its first `next_stage` stages.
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
        (!finite).then(|| {
            "checkpoint: a pose, the platen or the contact stiffening is not finite".into()
        })
    }
}
