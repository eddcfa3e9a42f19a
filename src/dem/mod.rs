//! The claydem solver: pore fluid, minerals, interaction laws, the theory model and the DEM
//! oedometer. Independent of any service code: no async runtime, database, file or network I/O.

pub mod checkpoint;
pub mod constants;
pub mod ddl;
pub mod dynamics;
pub mod fluid;
pub mod geometry;
pub mod indices;
pub mod mineral;
pub mod numeric;
pub mod oedometer;
pub mod pairs;
pub mod result;
pub mod rng;
pub mod sample;
pub mod spec;
pub mod stage;
pub mod table;
pub mod theory;
pub mod vdw;

use std::sync::atomic::AtomicBool;

/// The revision of the computation: raised by every change that moves any number a run
/// returns (a force law, a constant of the relaxation, the sample generator), never by one
/// that only makes it faster bit for bit. It is part of every spec hash
/// ([`JobSpec::canonical_hash`]), so a database written by an older solver serves none of its
/// results as cache hits and feeds none of them into a newer solver's predictions.
pub const REVISION: u32 = 3;

pub use checkpoint::Checkpoint;
pub use result::{JobResult, Progress, RunError};
pub use spec::{JobSpec, Model, SpecError};

/// Run a validated job: the theory model at once (one progress report, of its end), or the
/// DEM oedometer with progress reports through `progress` and a stop when `cancel` is set.
pub fn run(
    spec: &JobSpec,
    progress: &mut (dyn FnMut(&Progress) + Send),
    cancel: &AtomicBool,
) -> Result<JobResult, RunError> {
    run_from(spec, progress, cancel, None, &mut |_| {})
}

/// [`run`] from a [`Checkpoint`] of a DEM run of the same spec (or from the start), handing
/// `checkpoint` the state after each DEM stage but the last and every
/// [`oedometer::MID_STAGE_EVERY`] steps within a stage (see [`oedometer::run_from`]).
pub fn run_from(
    spec: &JobSpec,
    progress: &mut (dyn FnMut(&Progress) + Send),
    cancel: &AtomicBool,
    resume: Option<&Checkpoint>,
    checkpoint: &mut (dyn FnMut(&Checkpoint) + Send),
) -> Result<JobResult, RunError> {
    spec.validate()?;
    match spec.model {
        Model::Theory => {
            let result = theory::run(spec);
            // It is computed at once: one report, of its last stage done.
            if let Some(last) = result.curve.last() {
                progress(&Progress {
                    stage: result.curve.len() - 1,
                    stages: result.curve.len(),
                    step: 0,
                    void_ratio: last.void_ratio,
                    unbalanced_ratio: 0.0,
                    fraction: 1.0,
                });
            }
            Ok(result)
        }
        // The solve runs on a worker of its pool: called from outside one (the command line),
        // every parallel loop of every step would otherwise be handed to the pool and waited
        // for, a thread wake-up each.
        Model::Dem => match spec.solver.threads {
            None if rayon::current_thread_index().is_some() => {
                oedometer::run_from(spec, progress, cancel, resume, checkpoint)
            }
            threads => rayon::ThreadPoolBuilder::new()
                .num_threads(threads.map_or_else(rayon::current_num_threads, |n| n as usize))
                .build()
                .map_err(|e| RunError::Failed(format!("thread pool: {e}")))?
                .install(|| oedometer::run_from(spec, progress, cancel, resume, checkpoint)),
        },
    }
}
