//! Server configuration: the `claydem serve` flags (each with an environment variable), the
//! request limits, and the solver entry point the workers call.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use crate::dem::{self, Checkpoint, JobResult, JobSpec, Progress, RunError};

/// The function that computes one job: [`dem::run_from`] in production, from the job's last
/// checkpoint if it has one and handing on a checkpoint after each stage and every few thousand
/// steps within one; tests may substitute
/// a slower or failing one to exercise the queue deterministically.
pub type Runner = Arc<
    dyn Fn(
            &JobSpec,
            &mut (dyn FnMut(&Progress) + Send),
            &AtomicBool,
            Option<&Checkpoint>,
            &mut (dyn FnMut(&Checkpoint) + Send),
        ) -> Result<JobResult, RunError>
        + Send
        + Sync,
>;

/// Limits a submitted spec must respect (sizes that bound the work of one job).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Largest `sample.particles`.
    pub max_particles: u32,
    /// Largest number of stages, loading plus unloading.
    pub max_stages: usize,
    /// Largest `solver.max_steps_per_stage`, the step budget of each stage.
    pub max_steps_per_stage: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_particles: 5000,
            max_stages: 64,
            // 4 × the spec's default budget (50 000): room for runs that need more steps to
            // converge, while one job of the largest sample and programme allowed stays
            // bounded (the schema alone admits 1e9 steps a stage, days of one worker).
            max_steps_per_stage: 200_000,
        }
    }
}

/// Everything [`super::serve`] needs.
#[derive(Clone)]
pub struct Config {
    pub addr: SocketAddr,
    pub db: PathBuf,
    /// Jobs computed at once.
    pub workers: usize,
    /// Solver threads of each job (`None`: the cores shared among the workers, at least 1).
    pub job_threads: Option<usize>,
    /// Jobs allowed to wait in the queue; beyond it a submission gets 503.
    pub queue_capacity: usize,
    /// Bearer token required on mutating routes; mandatory off loopback.
    pub token: Option<String>,
    pub limits: Limits,
    pub runner: Runner,
}

impl std::fmt::Debug for Config {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Config")
            .field("addr", &self.addr)
            .field("db", &self.db)
            .field("workers", &self.workers)
            .field("job_threads", &self.job_threads)
            .field("queue_capacity", &self.queue_capacity)
            .field("token", &self.token.as_ref().map(|_| "<set>"))
            .field("limits", &self.limits)
            .finish()
    }
}

impl Config {
    /// Defaults of `claydem serve`: loopback port 8080, `./claydem.db`, one worker per core.
    pub fn new(db: impl Into<PathBuf>) -> Self {
        Self {
            addr: SocketAddr::from(([127, 0, 0, 1], 8080)),
            db: db.into(),
            workers: num_cpus::get().max(1),
            job_threads: None,
            queue_capacity: 256,
            token: None,
            limits: Limits::default(),
            runner: Arc::new(dem::run_from),
        }
    }

    /// Solver threads each job gets.
    pub fn job_threads(&self) -> usize {
        self.job_threads
            .unwrap_or_else(|| num_cpus::get() / self.workers.max(1))
            .max(1)
    }

    /// Refuse configurations that would be unsafe or cannot work.
    pub fn check(&self) -> Result<(), String> {
        if !self.addr.ip().is_loopback() && self.token.as_deref().unwrap_or("").is_empty() {
            return Err(format!(
                "binding {} (not a loopback address) requires a token: pass --token or set CLAYDEM_TOKEN",
                self.addr
            ));
        }
        if self.workers == 0 {
            return Err("--workers must be at least 1".into());
        }
        if self.queue_capacity == 0 {
            return Err("--queue-capacity must be at least 1".into());
        }
        Ok(())
    }
}

/// The `claydem serve` command line.
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(long, env = "CLAYDEM_ADDR", default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,
    /// SQLite database file (created when missing).
    #[arg(long, env = "CLAYDEM_DB", default_value = "./claydem.db")]
    pub db: PathBuf,
    /// Jobs computed at once (default: the number of CPU cores).
    #[arg(long, env = "CLAYDEM_WORKERS")]
    pub workers: Option<usize>,
    /// Solver threads of each job (default: the cores divided among the workers, at least 1).
    #[arg(long, env = "CLAYDEM_JOB_THREADS")]
    pub job_threads: Option<usize>,
    /// Jobs allowed to wait in the queue before submissions get 503.
    #[arg(long, env = "CLAYDEM_QUEUE_CAPACITY", default_value_t = 256)]
    pub queue_capacity: usize,
    /// Bearer token for mutating routes (required when binding a non-loopback address).
    #[arg(long, env = "CLAYDEM_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// Largest `sample.particles` a submitted spec may ask for.
    #[arg(long, env = "CLAYDEM_MAX_PARTICLES", default_value_t = Limits::default().max_particles)]
    pub max_particles: u32,
    /// Largest number of stages (loading + unloading) a submitted spec may ask for.
    #[arg(long, env = "CLAYDEM_MAX_STAGES", default_value_t = Limits::default().max_stages)]
    pub max_stages: usize,
    /// Largest `solver.max_steps_per_stage` (the step budget of each stage) a submitted spec may
    /// ask for; the default is 4 × the spec's own default budget of 50 000.
    #[arg(long, env = "CLAYDEM_MAX_STEPS_PER_STAGE", default_value_t = Limits::default().max_steps_per_stage)]
    pub max_steps_per_stage: u64,
}

impl ServeArgs {
    pub fn into_config(self) -> Config {
        let mut c = Config::new(self.db);
        c.addr = self.addr;
        if let Some(w) = self.workers {
            c.workers = w;
        }
        c.job_threads = self.job_threads;
        c.queue_capacity = self.queue_capacity;
        c.token = self.token.filter(|t| !t.is_empty());
        c.limits = Limits {
            max_particles: self.max_particles,
            max_stages: self.max_stages,
            max_steps_per_stage: self.max_steps_per_stage,
        };
        c
    }
}
