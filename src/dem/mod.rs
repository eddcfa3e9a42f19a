//! The claydem solver: pore fluid, minerals, interaction laws, the theory model and the DEM
//! oedometer. Independent of any service code: no async runtime, database, file or network I/O.

pub mod constants;
pub mod ddl;
pub mod fluid;
pub mod indices;
pub mod mineral;
pub mod numeric;
pub mod pairs;
pub mod result;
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
    progress: &mut dyn FnMut(&Progress),
    cancel: &AtomicBool,
) -> Result<JobResult, RunError> {
    spec.validate()?;
    let _ = (&progress, cancel);
    match spec.model {
        Model::Theory => Ok(theory::run(spec)),
        Model::Dem => Err(RunError::Failed(
            "the DEM model is not available yet in this build".into(),
        )),
    }
}
