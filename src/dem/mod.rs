//! The claydem solver: pore fluid, minerals, interaction laws, the theory model and the DEM
//! oedometer. Independent of any service code: no async runtime, database, file or network I/O.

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
pub mod table;
pub mod theory;
pub mod vdw;

use std::sync::atomic::AtomicBool;

pub use result::{JobResult, Progress, RunError};
pub use spec::{JobSpec, Model, SpecError};

/// Run a validated job: the theory model at once, or the DEM oedometer with progress reports
/// through `progress` and a stop when `cancel` is set.
pub fn run(
    spec: &JobSpec,
    progress: &mut (dyn FnMut(&Progress) + Send),
    cancel: &AtomicBool,
) -> Result<JobResult, RunError> {
    spec.validate()?;
    match spec.model {
        Model::Theory => Ok(theory::run(spec)),
        Model::Dem => match spec.solver.threads {
            Some(n) => rayon::ThreadPoolBuilder::new()
                .num_threads(n as usize)
                .build()
                .map_err(|e| RunError::Failed(format!("thread pool: {e}")))?
                .install(|| oedometer::run(spec, progress, cancel)),
            None => oedometer::run(spec, progress, cancel),
        },
    }
}
