//! The job queue: a bounded FIFO of job ids served by a rayon pool of `workers` threads, so the
//! CPU-bound solver never runs on the async runtime. Each pool thread runs one long-lived
//! worker loop (so the pool's own queue stays empty and a thread waiting inside a solver's
//! parallel section can never pick up a whole other job), and each job computes inside a pool
//! of its own with `job_threads` threads for the solver's data parallelism. Each queued or running job has a
//! [`LiveJob`]: its cancel flag and a watch channel carrying its latest [`Snapshot`] to the
//! event streams. Every snapshot is written to the store before it is published, so the event
//! ids and the last progress survive a restart.

use std::collections::{HashMap, VecDeque};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use tokio::sync::watch;

use super::config::Runner;
use super::job::{now_ms, JobRecord, ProgressView, Status};
use super::metrics::Metrics;
use super::stats::Index;
use super::store::{Outcome, Store, StoreError};
use crate::dem::{Checkpoint, JobResult, JobSpec, Progress, RunError};

/// Shortest interval between two published progress events of one job (stage changes are
/// always published).
const PROGRESS_INTERVAL: Duration = Duration::from_millis(200);

/// What the event streams see of a live job.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Id of the event this snapshot is (monotonic per job, persisted).
    pub seq: u64,
    pub status: Status,
    pub progress: Option<ProgressView>,
}

/// A job that is queued or running.
pub struct LiveJob {
    /// Passed to the solver: set by a cancel request or by shutdown.
    cancel: AtomicBool,
    /// Set by a cancel request only (shutdown returns the job to the queue instead).
    user_cancelled: AtomicBool,
    tx: watch::Sender<Snapshot>,
}

impl LiveJob {
    fn new(snapshot: Snapshot) -> Arc<LiveJob> {
        Arc::new(LiveJob {
            cancel: AtomicBool::new(false),
            user_cancelled: AtomicBool::new(false),
            tx: watch::channel(snapshot).0,
        })
    }
}

/// Why a submission was not queued.
#[derive(Debug)]
pub enum SubmitError {
    Full { capacity: usize },
    Store(StoreError),
    ShuttingDown,
}

/// Result of a cancel request.
#[derive(Debug, Clone, PartialEq)]
pub enum CancelOutcome {
    /// The job was queued and is now cancelled.
    Cancelled,
    /// The job is running; its solver has been told to stop.
    Stopping,
    /// The job had already finished (or was never live).
    NotLive,
}

struct Inner {
    pool: rayon::ThreadPool,
    pending: Mutex<VecDeque<String>>,
    /// Signalled when a job is queued or at shutdown.
    available: Condvar,
    /// Solver threads of each job.
    job_threads: usize,
    live: Mutex<HashMap<String, Arc<LiveJob>>>,
    capacity: usize,
    store: Store,
    runner: Runner,
    running: AtomicUsize,
    shutting_down: AtomicBool,
    metrics: Arc<Metrics>,
}

/// Handle to the queue; cheap to clone.
#[derive(Clone)]
pub struct Queue {
    inner: Arc<Inner>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Queue {
    pub fn new(
        workers: usize,
        job_threads: usize,
        capacity: usize,
        store: Store,
        runner: Runner,
        metrics: Arc<Metrics>,
    ) -> std::io::Result<Queue> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(workers)
            .thread_name(|i| format!("claydem-worker-{i}"))
            .build()
            .map_err(std::io::Error::other)?;
        let inner = Arc::new(Inner {
            pool,
            pending: Mutex::new(VecDeque::new()),
            available: Condvar::new(),
            job_threads: job_threads.max(1),
            live: Mutex::new(HashMap::new()),
            capacity,
            store,
            runner,
            running: AtomicUsize::new(0),
            shutting_down: AtomicBool::new(false),
            metrics,
        });
        let started = Arc::new(AtomicUsize::new(0));
        for _ in 0..workers {
            let worker = Arc::clone(&inner);
            let started = Arc::clone(&started);
            inner.pool.spawn(move || {
                started.fetch_add(1, Ordering::SeqCst);
                worker_loop(&worker);
            });
        }
        // Once every loop runs, nothing is ever queued on the pool again, so a worker waiting
        // for its job's solver pool finds nothing of its own pool to steal (a loop picked up
        // that way would never return).
        while started.load(Ordering::SeqCst) < workers {
            std::thread::sleep(Duration::from_millis(1));
        }
        Ok(Queue { inner })
    }

    /// Jobs waiting for a worker.
    pub fn depth(&self) -> usize {
        lock(&self.inner.pending).len()
    }

    /// Jobs being computed now.
    pub fn running(&self) -> usize {
        self.inner.running.load(Ordering::SeqCst)
    }

    pub fn capacity(&self) -> usize {
        self.inner.capacity
    }

    pub fn workers(&self) -> usize {
        self.inner.pool.current_num_threads()
    }

    /// Store a new job and queue it, unless the queue is full. Blocking (database write).
    pub fn submit(&self, job: &JobRecord) -> Result<(), SubmitError> {
        if self.inner.shutting_down.load(Ordering::SeqCst) {
            return Err(SubmitError::ShuttingDown);
        }
        let mut pending = lock(&self.inner.pending);
        if pending.len() >= self.inner.capacity {
            return Err(SubmitError::Full {
                capacity: self.inner.capacity,
            });
        }
        self.inner.store.insert(job).map_err(SubmitError::Store)?;
        self.enqueue_locked(&mut pending, job);
        drop(pending);
        self.wake_worker();
        Ok(())
    }

    /// Store and queue several jobs, all or none: the queue must have room for every one.
    pub fn submit_all(&self, jobs: &[JobRecord]) -> Result<(), SubmitError> {
        if self.inner.shutting_down.load(Ordering::SeqCst) {
            return Err(SubmitError::ShuttingDown);
        }
        let mut pending = lock(&self.inner.pending);
        if pending.len() + jobs.len() > self.inner.capacity {
            return Err(SubmitError::Full {
                capacity: self.inner.capacity,
            });
        }
        for job in jobs {
            self.inner.store.insert(job).map_err(SubmitError::Store)?;
        }
        for job in jobs {
            self.enqueue_locked(&mut pending, job);
        }
        drop(pending);
        for _ in jobs {
            self.wake_worker();
        }
        Ok(())
    }

    /// Queue jobs recovered from the store at startup, whatever the capacity: nothing that
    /// was accepted is dropped.
    pub fn restore(&self, jobs: &[JobRecord]) {
        let mut pending = lock(&self.inner.pending);
        for job in jobs {
            self.enqueue_locked(&mut pending, job);
        }
        drop(pending);
        for _ in jobs {
            self.wake_worker();
        }
    }

    fn enqueue_locked(&self, pending: &mut VecDeque<String>, job: &JobRecord) {
        let live = LiveJob::new(Snapshot {
            seq: job.event_seq,
            status: Status::Queued,
            progress: None,
        });
        lock(&self.inner.live).insert(job.id.clone(), live);
        pending.push_back(job.id.clone());
    }

    fn wake_worker(&self) {
        self.inner.available.notify_one();
    }

    /// The latest snapshot of a live job and a receiver of the next ones.
    pub fn subscribe(&self, id: &str) -> Option<watch::Receiver<Snapshot>> {
        lock(&self.inner.live).get(id).map(|j| j.tx.subscribe())
    }

    /// Cancel a job: a queued one at once, a running one through its solver's cancel flag.
    /// Blocking (database write).
    pub fn cancel(&self, id: &str) -> Result<CancelOutcome, StoreError> {
        let Some(job) = lock(&self.inner.live).get(id).cloned() else {
            return Ok(CancelOutcome::NotLive);
        };
        job.user_cancelled.store(true, Ordering::SeqCst);
        job.cancel.store(true, Ordering::SeqCst);
        let seq = job.tx.borrow().seq + 1;
        if self.inner.store.cancel_queued(id, seq, now_ms())? {
            lock(&self.inner.pending).retain(|p| p != id);
            lock(&self.inner.live).remove(id);
            self.inner.metrics.finished(Status::Cancelled);
            job.tx.send_replace(Snapshot {
                seq,
                status: Status::Cancelled,
                progress: None,
            });
            return Ok(CancelOutcome::Cancelled);
        }
        Ok(CancelOutcome::Stopping)
    }

    /// Stop taking jobs, tell running solvers to stop (their jobs return to the queue in the
    /// store) and wait up to `timeout` for the workers to be idle.
    pub async fn shutdown(&self, timeout: Duration) {
        self.inner.shutting_down.store(true, Ordering::SeqCst);
        {
            let _pending = lock(&self.inner.pending);
            self.inner.available.notify_all();
        }
        for job in lock(&self.inner.live).values() {
            job.cancel.store(true, Ordering::SeqCst);
        }
        let deadline = Instant::now() + timeout;
        while self.running() > 0 && Instant::now() < deadline {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        if self.running() > 0 {
            tracing::warn!(
                running = self.running(),
                "workers still busy at shutdown; their jobs will be re-queued at the next start"
            );
        }
    }
}

/// A worker: take the oldest pending job and compute it, until shutdown.
fn worker_loop(inner: &Inner) {
    loop {
        let id = {
            let mut pending = lock(&inner.pending);
            loop {
                if inner.shutting_down.load(Ordering::SeqCst) {
                    return;
                }
                if let Some(id) = pending.pop_front() {
                    break id;
                }
                pending = inner
                    .available
                    .wait(pending)
                    .unwrap_or_else(|e| e.into_inner());
            }
        };
        let Some(live) = lock(&inner.live).get(&id).cloned() else {
            continue;
        };
        inner.running.fetch_add(1, Ordering::SeqCst);
        let span = tracing::info_span!("job", id = %id);
        let _enter = span.enter();
        if let Err(e) = run_job(inner, &id, &live) {
            tracing::error!(error = %e, "job bookkeeping failed");
        }
        inner.running.fetch_sub(1, Ordering::SeqCst);
    }
}

/// Publish a snapshot: persist it, then send it to the streams.
struct Publisher<'a> {
    inner: &'a Inner,
    id: &'a str,
    live: &'a LiveJob,
    seq: u64,
}

impl Publisher<'_> {
    fn progress(&mut self, view: ProgressView) {
        self.seq += 1;
        let json = serde_json::to_string(&view).expect("progress serializes");
        if let Err(e) = self
            .inner
            .store
            .progress(self.id, self.seq, view.fraction, &json)
        {
            tracing::warn!(error = %e, "could not store progress");
        }
        self.live.tx.send_replace(Snapshot {
            seq: self.seq,
            status: Status::Running,
            progress: Some(view),
        });
    }
}

fn run_job(inner: &Inner, id: &str, live: &LiveJob) -> Result<(), StoreError> {
    let Some(record) = inner.store.get(id)? else {
        lock(&inner.live).remove(id);
        return Ok(());
    };
    let seq = live.tx.borrow().seq.max(record.event_seq) + 1;
    if inner.store.start(id, now_ms(), seq)?.is_none() {
        lock(&inner.live).remove(id);
        return Ok(());
    }
    tracing::info!(model = %record.model, "job started");
    let mut publisher = Publisher {
        inner,
        id,
        live,
        seq: seq - 1,
    };
    let outcome = match JobSpec::parse(&record.spec) {
        Err(e) => Err(format!("the stored spec is invalid: {e}")),
        Ok(spec) => {
            let stages = spec.loading.stage_count();
            publisher.progress(ProgressView {
                stage: 0,
                stages,
                step: 0,
                void_ratio: None,
                unbalanced_ratio: None,
                fraction: 0.0,
            });
            Ok(compute(inner, &spec, live, &mut publisher))
        }
    };
    let seq = publisher.seq + 1;
    let now = now_ms();
    let mut o = Outcome {
        status: Status::Failed,
        result: None,
        error: None,
        cc: None,
        cs: None,
        event_seq: seq,
        finished_ms: now,
    };
    match outcome {
        Err(reason) => o.error = Some(reason),
        Ok(Computed::Done(result)) => match check_finite(&result) {
            Ok(()) => {
                if result.segment_steps > 0 {
                    inner
                        .metrics
                        .solver_work(result.segment_steps, result.wall_time_s);
                }
                o.status = Status::Succeeded;
                o.cc = result.cc.as_ref().map(Index::of);
                o.cs = result.cs.as_ref().map(Index::of);
                o.result = Some(serde_json::to_string(&result).expect("result serializes"));
            }
            Err(where_) => {
                o.error = Some(format!(
                    "the solver produced a non-finite value at {where_}"
                ))
            }
        },
        Ok(Computed::Cancelled) if live.user_cancelled.load(Ordering::SeqCst) => {
            o.status = Status::Cancelled;
            o.error = Some("cancelled".into());
        }
        Ok(Computed::Cancelled) => {
            // Server shutdown: the job goes back to the queue for the next start.
            o.status = Status::Queued;
        }
        Ok(Computed::Failed(reason)) => o.error = Some(reason),
    }
    inner.store.finish(id, &o)?;
    if o.status.is_terminal() {
        inner.metrics.finished(o.status);
    }
    tracing::info!(status = o.status.as_str(), error = ?o.error, "job finished");
    lock(&inner.live).remove(id);
    live.tx.send_replace(Snapshot {
        seq,
        status: o.status,
        progress: None,
    });
    Ok(())
}

enum Computed {
    Done(JobResult),
    Cancelled,
    Failed(String),
}

/// Run the solver with throttled progress, turning a panic into a failure.
fn compute(inner: &Inner, spec: &JobSpec, live: &LiveJob, publisher: &mut Publisher) -> Computed {
    let id = publisher.id;
    let resume = last_checkpoint(inner, id, spec);
    let mut last = Instant::now();
    let mut last_stage = 0;
    let mut on_progress = |p: &Progress| {
        if last.elapsed() >= PROGRESS_INTERVAL || p.stage != last_stage {
            last = Instant::now();
            last_stage = p.stage;
            publisher.progress(ProgressView::from(p));
        }
    };
    let pool = match rayon::ThreadPoolBuilder::new()
        .num_threads(inner.job_threads)
        .thread_name(|i| format!("claydem-solver-{i}"))
        .build()
    {
        Ok(p) => p,
        Err(e) => return Computed::Failed(format!("could not start the solver threads: {e}")),
    };
    // A checkpoint that cannot be kept costs the job nothing but the chance to resume.
    let mut keep = |c: &Checkpoint| {
        let json = serde_json::to_string(c).expect("a checkpoint serializes");
        if let Err(e) = inner.store.save_checkpoint(id, c.next_stage(), &json) {
            tracing::warn!(error = %e, "could not store the checkpoint");
        }
    };
    let run = pool.install(|| {
        catch_unwind(AssertUnwindSafe(|| {
            (inner.runner)(
                spec,
                &mut on_progress,
                &live.cancel,
                resume.as_ref(),
                &mut keep,
            )
        }))
    });
    match run {
        Ok(Ok(result)) => Computed::Done(result),
        Ok(Err(RunError::Cancelled)) => Computed::Cancelled,
        Ok(Err(RunError::Invalid(e))) => Computed::Failed(format!("invalid spec: {e}")),
        Ok(Err(RunError::Failed(reason))) => Computed::Failed(reason),
        Err(panic) => {
            let msg = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            tracing::error!(panic = %msg, "solver panicked");
            Computed::Failed(format!("the solver panicked: {msg}"))
        }
    }
}

/// The checkpoint job `id` left when it was last interrupted, if it has one that resumes
/// `spec` under this solver revision; otherwise the job starts from its first stage.
fn last_checkpoint(inner: &Inner, id: &str, spec: &JobSpec) -> Option<Checkpoint> {
    let (stage, json) = match inner.store.checkpoint(id) {
        Ok(found) => found?,
        Err(e) => {
            tracing::warn!(error = %e, "could not read the checkpoint; starting afresh");
            return None;
        }
    };
    match serde_json::from_str::<Checkpoint>(&json) {
        Ok(c) if c.spec_hash == spec.canonical_hash() => {
            tracing::info!(stage, "resuming from the checkpoint");
            Some(c)
        }
        Ok(_) => {
            tracing::info!("the checkpoint is of another solver revision; starting afresh");
            None
        }
        Err(e) => {
            tracing::warn!(error = %e, "the checkpoint does not parse; starting afresh");
            None
        }
    }
}

/// The first non-finite number of a result, as a path; JSON cannot carry it.
fn check_finite(r: &JobResult) -> Result<(), String> {
    let check = |v: f64, path: String| if v.is_finite() { Ok(()) } else { Err(path) };
    check(r.wall_time_s, "wall_time_s".into())?;
    for (i, p) in r.curve.iter().enumerate() {
        for (name, v) in [
            ("stress_kpa", p.stress_kpa),
            ("measured_stress_kpa", p.measured_stress_kpa),
            ("void_ratio", p.void_ratio),
            ("unbalanced_ratio", p.unbalanced_ratio),
            ("max_overlap_ratio", p.max_overlap_ratio),
            ("final_overlap_ratio", p.final_overlap_ratio),
            ("mean_orientation_deg", p.mean_orientation_deg),
            ("coordination", p.coordination),
        ] {
            check(v, format!("curve[{i}].{name}"))?;
        }
    }
    for (name, fit) in [("cc", r.cc), ("cs", r.cs)] {
        if let Some(f) = fit {
            for (k, v) in [
                ("value", f.value),
                ("from_kpa", f.from_kpa),
                ("to_kpa", f.to_kpa),
                ("r2", f.r2),
            ] {
                check(v, format!("{name}.{k}"))?;
            }
        }
    }
    Ok(())
}
