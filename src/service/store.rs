//! The durable store: jobs, their last progress and their results in one SQLite file (WAL mode),
//! so nothing is lost across a restart. One connection behind a mutex with short critical
//! sections; async code reaches it through [`Store::call`] (a blocking-pool task), solver
//! threads call it directly.

use std::path::Path;
use std::sync::{Arc, Mutex, MutexGuard};

use rusqlite::{params, Connection, OptionalExtension, Row};

use super::job::{JobRecord, Status};
use super::stats::{Index, Run};
use crate::dem::result::JobResult;

/// Error of the store (SQLite or a corrupt row).
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("database: {0}")]
    Sqlite(#[from] rusqlite::Error),
    #[error("database task: {0}")]
    Task(String),
}

pub type StoreResult<T> = Result<T, StoreError>;

/// Schema version stored in `PRAGMA user_version`: 2 added `cc_estimate` and `cs_estimate`
/// (see [`migrate`]), 3 the `checkpoints` table (created where missing, like every table).
const SCHEMA_VERSION: i64 = 3;

const SCHEMA: &str = "
CREATE TABLE IF NOT EXISTS jobs (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    id TEXT NOT NULL UNIQUE,
    status TEXT NOT NULL,
    name TEXT NOT NULL,
    model TEXT NOT NULL,
    spec TEXT NOT NULL,
    spec_hash TEXT NOT NULL,
    family_hash TEXT NOT NULL,
    fraction REAL NOT NULL,
    seed INTEGER NOT NULL,
    sweep_id TEXT,
    created_ms INTEGER NOT NULL,
    started_ms INTEGER,
    finished_ms INTEGER,
    event_seq INTEGER NOT NULL DEFAULT 0,
    progress REAL NOT NULL DEFAULT 0,
    progress_json TEXT,
    attempts INTEGER NOT NULL DEFAULT 0,
    interruptions INTEGER NOT NULL DEFAULT 0,
    result TEXT,
    error TEXT,
    cc REAL,
    cs REAL,
    cc_estimate INTEGER,
    cs_estimate INTEGER
);
CREATE INDEX IF NOT EXISTS jobs_by_status ON jobs(status, seq);
CREATE INDEX IF NOT EXISTS jobs_by_hash ON jobs(spec_hash, status);
CREATE INDEX IF NOT EXISTS jobs_by_family ON jobs(family_hash, model, status, fraction);
CREATE TABLE IF NOT EXISTS sweeps (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    id TEXT NOT NULL UNIQUE,
    created_ms INTEGER NOT NULL,
    base TEXT NOT NULL,
    fractions TEXT NOT NULL,
    seeds INTEGER NOT NULL,
    theory TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS checkpoints (
    job_id TEXT PRIMARY KEY,
    next_stage INTEGER NOT NULL,
    data TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS sweep_jobs (
    sweep_id TEXT NOT NULL,
    job_id TEXT NOT NULL,
    fraction REAL NOT NULL,
    seed INTEGER NOT NULL,
    PRIMARY KEY (sweep_id, job_id)
);
";

const COLUMNS: &str = "id, status, name, model, spec, spec_hash, family_hash, fraction, seed, \
    sweep_id, created_ms, started_ms, finished_ms, event_seq, progress, progress_json, attempts, \
    interruptions, result, error, cc, cs, cc_estimate, cs_estimate";

/// An index from its value and estimate columns (an estimate when the flag is set).
fn index(row: &Row<'_>, value: usize, estimate: usize) -> rusqlite::Result<Option<Index>> {
    let v: Option<f64> = row.get(value)?;
    let e: Option<bool> = row.get(estimate)?;
    Ok(v.map(|value| Index {
        value,
        estimate: e.unwrap_or(false),
    }))
}

/// Bring a database of schema version 1 up to version 2: add the estimate columns and fill them
/// for the results already stored, by recounting each fit's stages that did not converge from
/// the stored curve (results stored before `unconverged_points` existed carry no count).
fn migrate(conn: &Connection) -> StoreResult<()> {
    let has: i64 = conn.query_row(
        "SELECT COUNT(*) FROM pragma_table_info('jobs') WHERE name = 'cc_estimate'",
        [],
        |r| r.get(0),
    )?;
    if has > 0 {
        return Ok(());
    }
    // One transaction: a crash halfway leaves version 1 as it was, to be migrated again.
    let tx = conn.unchecked_transaction()?;
    tx.execute_batch(
        "ALTER TABLE jobs ADD COLUMN cc_estimate INTEGER; \
         ALTER TABLE jobs ADD COLUMN cs_estimate INTEGER;",
    )?;
    let stored: Vec<(String, String)> = tx
        .prepare("SELECT id, result FROM jobs WHERE result IS NOT NULL")?
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?
        .collect::<Result<_, _>>()?;
    for (id, json) in stored {
        // A result that no longer reads as one has no curve to count: its indices are
        // flagged as estimates, the cautious reading.
        let (cc, cs) = match serde_json::from_str::<JobResult>(&json) {
            Ok(result) => {
                let (cc, cs) = crate::dem::theory::indices_of(&result.curve);
                let estimate = |f: Option<crate::dem::result::IndexFit>| {
                    f.is_some_and(|f| f.unconverged_points > 0)
                };
                (estimate(cc), estimate(cs))
            }
            Err(_) => (true, true),
        };
        tx.execute(
            "UPDATE jobs SET cc_estimate = ?2, cs_estimate = ?3 WHERE id = ?1",
            params![id, cc, cs],
        )?;
    }
    tx.commit()?;
    Ok(())
}

fn record(row: &Row<'_>) -> rusqlite::Result<JobRecord> {
    let status: String = row.get(1)?;
    Ok(JobRecord {
        id: row.get(0)?,
        status: Status::parse(&status).unwrap_or(Status::Failed),
        name: row.get(2)?,
        model: row.get(3)?,
        spec: row.get(4)?,
        spec_hash: row.get(5)?,
        family_hash: row.get(6)?,
        montmorillonite_fraction: row.get(7)?,
        seed: row.get::<_, i64>(8)? as u64,
        sweep_id: row.get(9)?,
        created_ms: row.get(10)?,
        started_ms: row.get(11)?,
        finished_ms: row.get(12)?,
        event_seq: row.get::<_, i64>(13)? as u64,
        progress: row.get(14)?,
        progress_json: row.get(15)?,
        attempts: row.get::<_, i64>(16)? as u32,
        interruptions: row.get::<_, i64>(17)? as u32,
        result: row.get(18)?,
        error: row.get(19)?,
        cc: index(row, 20, 22)?,
        cs: index(row, 21, 23)?,
    })
}

/// A sweep: its canonical base spec, fractions and seed count, and the theory indices per
/// fraction (JSON).
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRecord {
    pub id: String,
    pub created_ms: i64,
    pub base: String,
    pub fractions: Vec<f64>,
    pub seeds: u32,
    pub theory: String,
}

/// What a sweep needs of one of its jobs.
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    pub job_id: String,
    pub fraction: f64,
    pub seed: u64,
    /// `None` when the job was deleted.
    pub status: Option<Status>,
    pub progress: f64,
    pub event_seq: u64,
    pub cc: Option<Index>,
    pub cs: Option<Index>,
}

/// How a job ended, as written by [`Store::finish`].
#[derive(Debug, Clone)]
pub struct Outcome {
    pub status: Status,
    pub result: Option<String>,
    pub error: Option<String>,
    pub cc: Option<Index>,
    pub cs: Option<Index>,
    pub event_seq: u64,
    pub finished_ms: i64,
}

/// Handle to the database; cheap to clone.
///
/// One connection writes; reads of single jobs and sweeps (what clients poll) go through a few
/// read-only connections of their own, which WAL lets run beside the writer, so polling does
/// not queue behind the workers' progress writes.
#[derive(Clone)]
pub struct Store {
    conn: Arc<Mutex<Connection>>,
    readers: Arc<Vec<Mutex<Connection>>>,
}

/// Read-only connections beside the writer.
const READERS: usize = 4;

impl Store {
    /// Open (or create) the database file and bring its schema up to date.
    pub fn open(path: &Path) -> StoreResult<Store> {
        let conn = Connection::open(path)?;
        conn.pragma_update(None, "journal_mode", "WAL")?;
        conn.pragma_update(None, "synchronous", "NORMAL")?;
        conn.busy_timeout(std::time::Duration::from_secs(5))?;
        conn.execute_batch(SCHEMA)?;
        migrate(&conn)?;
        conn.pragma_update(None, "user_version", SCHEMA_VERSION)?;
        let readers = (0..READERS)
            .map(|_| {
                let r = Connection::open_with_flags(
                    path,
                    rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY
                        | rusqlite::OpenFlags::SQLITE_OPEN_NO_MUTEX,
                )?;
                r.busy_timeout(std::time::Duration::from_secs(5))?;
                Ok(Mutex::new(r))
            })
            .collect::<StoreResult<Vec<_>>>()?;
        Ok(Store {
            conn: Arc::new(Mutex::new(conn)),
            readers: Arc::new(readers),
        })
    }

    /// A free read-only connection, else the first one to come free.
    fn reader(&self) -> MutexGuard<'_, Connection> {
        for r in self.readers.iter() {
            if let Ok(g) = r.try_lock() {
                return g;
            }
        }
        self.readers[0].lock().unwrap_or_else(|e| e.into_inner())
    }

    fn lock(&self) -> MutexGuard<'_, Connection> {
        // A panic while holding the lock leaves SQLite consistent (each statement is atomic).
        self.conn.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Run a blocking store operation off the async runtime.
    pub async fn call<T, F>(&self, f: F) -> StoreResult<T>
    where
        T: Send + 'static,
        F: FnOnce(&Store) -> StoreResult<T> + Send + 'static,
    {
        let store = self.clone();
        tokio::task::spawn_blocking(move || f(&store))
            .await
            .map_err(|e| StoreError::Task(e.to_string()))?
    }

    pub fn insert(&self, job: &JobRecord) -> StoreResult<()> {
        self.lock().execute(
            "INSERT INTO jobs (id, status, name, model, spec, spec_hash, family_hash, fraction, \
             seed, sweep_id, created_ms, event_seq, progress, attempts, interruptions) \
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15)",
            params![
                job.id,
                job.status.as_str(),
                job.name,
                job.model,
                job.spec,
                job.spec_hash,
                job.family_hash,
                job.montmorillonite_fraction,
                job.seed as i64,
                job.sweep_id,
                job.created_ms,
                job.event_seq as i64,
                job.progress,
                job.attempts,
                job.interruptions,
            ],
        )?;
        Ok(())
    }

    pub fn get(&self, id: &str) -> StoreResult<Option<JobRecord>> {
        Ok(self
            .lock()
            .query_row(
                &format!("SELECT {COLUMNS} FROM jobs WHERE id = ?1"),
                [id],
                record,
            )
            .optional()?)
    }

    /// The oldest succeeded job with this canonical spec hash (the cache).
    pub fn succeeded_with_hash(&self, hash: &str) -> StoreResult<Option<JobRecord>> {
        Ok(self
            .lock()
            .query_row(
                &format!(
                    "SELECT {COLUMNS} FROM jobs WHERE spec_hash = ?1 AND status = 'succeeded' \
                     ORDER BY seq LIMIT 1"
                ),
                [hash],
                record,
            )
            .optional()?)
    }

    /// A page of jobs, newest first, optionally of one status; with the total count.
    pub fn list(
        &self,
        status: Option<Status>,
        limit: u32,
        offset: u64,
    ) -> StoreResult<(Vec<JobRecord>, u64)> {
        let conn = self.reader();
        let filter = status.map(|s| s.as_str().to_string());
        let total: i64 = conn.query_row(
            "SELECT COUNT(*) FROM jobs WHERE ?1 IS NULL OR status = ?1",
            [&filter],
            |r| r.get(0),
        )?;
        let mut stmt = conn.prepare(&format!(
            "SELECT {COLUMNS} FROM jobs WHERE ?1 IS NULL OR status = ?1 \
             ORDER BY seq DESC LIMIT ?2 OFFSET ?3"
        ))?;
        let rows = stmt
            .query_map(params![filter, limit, offset as i64], record)?
            .collect::<Result<Vec<_>, _>>()?;
        Ok((rows, total as u64))
    }

    /// Jobs per status, over the whole database.
    pub fn count_by_status(&self) -> StoreResult<Vec<(Status, u64)>> {
        let conn = self.lock();
        let mut stmt = conn.prepare("SELECT status, COUNT(*) FROM jobs GROUP BY status")?;
        let rows = stmt
            .query_map([], |r| Ok((r.get::<_, String>(0)?, r.get::<_, i64>(1)?)))?
            .collect::<Result<Vec<_>, _>>()?;
        Ok(rows
            .into_iter()
            .filter_map(|(s, n)| Status::parse(&s).map(|s| (s, n as u64)))
            .collect())
    }

    /// Mark a queued job running; returns the new attempt count, or `None` when the job is no
    /// longer queued (cancelled or deleted meanwhile).
    pub fn start(&self, id: &str, now_ms: i64, event_seq: u64) -> StoreResult<Option<u32>> {
        let conn = self.lock();
        let n = conn.execute(
            "UPDATE jobs SET status = 'running', started_ms = ?2, attempts = attempts + 1, \
             progress = 0, progress_json = NULL, event_seq = ?3 \
             WHERE id = ?1 AND status = 'queued'",
            params![id, now_ms, event_seq as i64],
        )?;
        if n == 0 {
            return Ok(None);
        }
        Ok(Some(
            conn.query_row("SELECT attempts FROM jobs WHERE id = ?1", [id], |r| {
                r.get::<_, i64>(0)
            })? as u32,
        ))
    }

    pub fn progress(&self, id: &str, event_seq: u64, fraction: f64, json: &str) -> StoreResult<()> {
        self.lock().execute(
            "UPDATE jobs SET event_seq = ?2, progress = ?3, progress_json = ?4 \
             WHERE id = ?1 AND status = 'running'",
            params![id, event_seq as i64, fraction, json],
        )?;
        Ok(())
    }

    /// Keep the state of running job `id` after `next_stage` stages (a [`crate::dem::Checkpoint`]
    /// as JSON), replacing the one before; nothing when the job is no longer running.
    pub fn save_checkpoint(&self, id: &str, next_stage: usize, json: &str) -> StoreResult<()> {
        self.lock().execute(
            "INSERT OR REPLACE INTO checkpoints (job_id, next_stage, data) \
             SELECT ?1, ?2, ?3 WHERE EXISTS \
             (SELECT 1 FROM jobs WHERE id = ?1 AND status = 'running')",
            params![id, next_stage as i64, json],
        )?;
        Ok(())
    }

    /// The last checkpoint of job `id` (its stages done and the JSON), if one was kept.
    pub fn checkpoint(&self, id: &str) -> StoreResult<Option<(usize, String)>> {
        Ok(self
            .lock()
            .query_row(
                "SELECT next_stage, data FROM checkpoints WHERE job_id = ?1",
                [id],
                |r| Ok((r.get::<_, i64>(0)? as usize, r.get(1)?)),
            )
            .optional()?)
    }

    /// Record the end of a job (terminal status) or its return to the queue (`queued`). A job
    /// that ends drops its checkpoint; one that goes back to the queue keeps it to resume from.
    pub fn finish(&self, id: &str, o: &Outcome) -> StoreResult<()> {
        let finished = o.status.is_terminal().then_some(o.finished_ms);
        let conn = self.lock();
        if o.status.is_terminal() {
            conn.execute("DELETE FROM checkpoints WHERE job_id = ?1", [id])?;
        }
        conn.execute(
            "UPDATE jobs SET status = ?2, result = ?3, error = ?4, cc = ?5, cs = ?6, \
             event_seq = ?7, finished_ms = ?8, cc_estimate = ?9, cs_estimate = ?10, \
             progress = CASE WHEN ?2 = 'succeeded' THEN 1.0 ELSE progress END \
             WHERE id = ?1",
            params![
                id,
                o.status.as_str(),
                o.result,
                o.error,
                o.cc.map(|i| i.value),
                o.cs.map(|i| i.value),
                o.event_seq as i64,
                finished,
                o.cc.map(|i| i.estimate),
                o.cs.map(|i| i.estimate),
            ],
        )?;
        Ok(())
    }

    /// Cancel a job that is still queued; false when it is not queued any more.
    pub fn cancel_queued(&self, id: &str, event_seq: u64, now_ms: i64) -> StoreResult<bool> {
        let conn = self.lock();
        let n = conn.execute(
            "UPDATE jobs SET status = 'cancelled', error = 'cancelled before it started', \
             event_seq = ?2, finished_ms = ?3 WHERE id = ?1 AND status = 'queued'",
            params![id, event_seq as i64, now_ms],
        )?;
        if n > 0 {
            conn.execute("DELETE FROM checkpoints WHERE job_id = ?1", [id])?;
        }
        Ok(n > 0)
    }

    /// Delete a finished job; false when it does not exist or is not finished.
    pub fn delete_finished(&self, id: &str) -> StoreResult<bool> {
        let n = self.lock().execute(
            "DELETE FROM jobs WHERE id = ?1 AND status IN ('succeeded', 'failed', 'cancelled')",
            [id],
        )?;
        Ok(n > 0)
    }

    /// Startup recovery: jobs left `running` by a server that stopped uncleanly go back to the
    /// queue (their interruption counted); those interrupted `max_interruptions` times, or whose
    /// stored spec no longer parses, fail with reason `interrupted`. Returns the jobs to queue,
    /// oldest first, and the number failed.
    pub fn recover(
        &self,
        max_interruptions: u32,
        now_ms: i64,
        valid: impl Fn(&str) -> Result<(), String>,
    ) -> StoreResult<(Vec<JobRecord>, usize)> {
        let mut conn = self.lock();
        let tx = conn.transaction()?;
        tx.execute(
            "UPDATE jobs SET status = 'queued', interruptions = interruptions + 1, \
             event_seq = event_seq + 1 WHERE status = 'running'",
            [],
        )?;
        let pending = {
            let mut stmt = tx.prepare(&format!(
                "SELECT {COLUMNS} FROM jobs WHERE status = 'queued' ORDER BY seq"
            ))?;
            let rows = stmt.query_map([], record)?;
            rows.collect::<Result<Vec<_>, _>>()?
        };
        let mut keep = Vec::with_capacity(pending.len());
        let mut failed = 0;
        for job in pending {
            let reason = if job.interruptions >= max_interruptions {
                Some(format!(
                    "interrupted: the server stopped {} times while this job ran",
                    job.interruptions
                ))
            } else {
                valid(&job.spec)
                    .err()
                    .map(|e| format!("interrupted: the stored spec cannot be resumed: {e}"))
            };
            match reason {
                Some(reason) => {
                    tx.execute(
                        "UPDATE jobs SET status = 'failed', error = ?2, finished_ms = ?3, \
                         event_seq = event_seq + 1 WHERE id = ?1",
                        params![job.id, reason, now_ms],
                    )?;
                    tx.execute("DELETE FROM checkpoints WHERE job_id = ?1", [&job.id])?;
                    failed += 1;
                }
                None => keep.push(job),
            }
        }
        tx.commit()?;
        Ok((keep, failed))
    }

    /// A queued or running job with this canonical spec hash.
    pub fn active_with_hash(&self, hash: &str) -> StoreResult<Option<JobRecord>> {
        Ok(self
            .lock()
            .query_row(
                &format!(
                    "SELECT {COLUMNS} FROM jobs WHERE spec_hash = ?1 \
                     AND status IN ('queued', 'running') ORDER BY seq LIMIT 1"
                ),
                [hash],
                record,
            )
            .optional()?)
    }

    /// Fraction, Cc and Cs of the succeeded DEM runs of a spec family.
    pub fn family_runs(&self, family: &str) -> StoreResult<Vec<Run>> {
        let conn = self.lock();
        let mut stmt = conn.prepare_cached(
            "SELECT fraction, cc, cs, cc_estimate, cs_estimate FROM jobs \
             WHERE family_hash = ?1 AND model = 'dem' \
             AND status = 'succeeded' ORDER BY fraction",
        )?;
        let rows = stmt
            .query_map([family], |r| {
                Ok(Run {
                    fraction: r.get(0)?,
                    cc: index(r, 1, 3)?,
                    cs: index(r, 2, 4)?,
                })
            })?
            .collect::<Result<Vec<_>, _>>()?;
        Ok(rows)
    }

    /// Store a sweep and its member jobs (fraction, seed, job id).
    pub fn insert_sweep(
        &self,
        sweep: &SweepRecord,
        members: &[(f64, u64, String)],
    ) -> StoreResult<()> {
        let mut conn = self.lock();
        let tx = conn.transaction()?;
        tx.execute(
            "INSERT INTO sweeps (id, created_ms, base, fractions, seeds, theory) \
             VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
            params![
                sweep.id,
                sweep.created_ms,
                sweep.base,
                serde_json::to_string(&sweep.fractions).expect("numbers serialize"),
                sweep.seeds,
                sweep.theory,
            ],
        )?;
        for (fraction, seed, job) in members {
            tx.execute(
                "INSERT OR IGNORE INTO sweep_jobs (sweep_id, job_id, fraction, seed) \
                 VALUES (?1, ?2, ?3, ?4)",
                params![sweep.id, job, fraction, *seed as i64],
            )?;
        }
        tx.commit()?;
        Ok(())
    }

    pub fn get_sweep(&self, id: &str) -> StoreResult<Option<SweepRecord>> {
        let row = self
            .lock()
            .query_row(
                "SELECT id, created_ms, base, fractions, seeds, theory FROM sweeps WHERE id = ?1",
                [id],
                |r| {
                    Ok((
                        r.get::<_, String>(0)?,
                        r.get::<_, i64>(1)?,
                        r.get::<_, String>(2)?,
                        r.get::<_, String>(3)?,
                        r.get::<_, i64>(4)?,
                        r.get::<_, String>(5)?,
                    ))
                },
            )
            .optional()?;
        Ok(row.map(
            |(id, created_ms, base, fractions, seeds, theory)| SweepRecord {
                id,
                created_ms,
                base,
                fractions: serde_json::from_str(&fractions).unwrap_or_default(),
                seeds: seeds as u32,
                theory,
            },
        ))
    }

    /// The jobs of a sweep, by fraction then seed.
    pub fn sweep_members(&self, id: &str) -> StoreResult<Vec<Member>> {
        let conn = self.reader();
        let mut stmt = conn.prepare_cached(
            "SELECT m.job_id, m.fraction, m.seed, j.status, j.progress, j.event_seq, j.cc, j.cs, \
             j.cc_estimate, j.cs_estimate \
             FROM sweep_jobs m LEFT JOIN jobs j ON j.id = m.job_id \
             WHERE m.sweep_id = ?1 ORDER BY m.fraction, m.seed",
        )?;
        let rows = stmt
            .query_map([id], |r| {
                let status: Option<String> = r.get(3)?;
                Ok(Member {
                    job_id: r.get(0)?,
                    fraction: r.get(1)?,
                    seed: r.get::<_, i64>(2)? as u64,
                    status: status.as_deref().and_then(Status::parse),
                    progress: r.get::<_, Option<f64>>(4)?.unwrap_or(0.0),
                    event_seq: r.get::<_, Option<i64>>(5)?.unwrap_or(0) as u64,
                    cc: index(r, 6, 8)?,
                    cs: index(r, 7, 9)?,
                })
            })?
            .collect::<Result<Vec<_>, _>>()?;
        Ok(rows)
    }

    /// Test helper and crash simulation: force a job's status.
    pub fn set_status(&self, id: &str, status: Status) -> StoreResult<()> {
        self.lock().execute(
            "UPDATE jobs SET status = ?2 WHERE id = ?1",
            params![id, status.as_str()],
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::spec::JobSpec;

    /// The jobs table of schema version 1 (before the estimate columns).
    const SCHEMA_V1: &str = "CREATE TABLE jobs (
        seq INTEGER PRIMARY KEY AUTOINCREMENT, id TEXT NOT NULL UNIQUE, status TEXT NOT NULL,
        name TEXT NOT NULL, model TEXT NOT NULL, spec TEXT NOT NULL, spec_hash TEXT NOT NULL,
        family_hash TEXT NOT NULL, fraction REAL NOT NULL, seed INTEGER NOT NULL, sweep_id TEXT,
        created_ms INTEGER NOT NULL, started_ms INTEGER, finished_ms INTEGER,
        event_seq INTEGER NOT NULL DEFAULT 0, progress REAL NOT NULL DEFAULT 0,
        progress_json TEXT, attempts INTEGER NOT NULL DEFAULT 0,
        interruptions INTEGER NOT NULL DEFAULT 0, result TEXT, error TEXT, cc REAL, cs REAL);
        PRAGMA user_version = 1;";

    /// A succeeded DEM run stored by an earlier solver revision (its hashes computed at that
    /// revision) is neither served as a cache hit nor counted in its family's predictions, while
    /// the same run stored by this revision is both.
    #[test]
    fn runs_of_another_solver_revision_are_neither_cache_hits_nor_family_runs() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("rev.db")).unwrap();
        let spec = JobSpec::parse(r#"{"model": "dem", "sample": {"particles": 5}}"#).unwrap();
        let done = |job: &JobRecord| {
            store.insert(job).unwrap();
            let outcome = Outcome {
                status: Status::Succeeded,
                result: Some("{}".into()),
                error: None,
                cc: Some(Index {
                    value: 1.5,
                    estimate: false,
                }),
                cs: Some(Index {
                    value: 0.2,
                    estimate: false,
                }),
                event_seq: 1,
                finished_ms: 1,
            };
            store.finish(&job.id, &outcome).unwrap();
        };
        let mut old = JobRecord::new(&spec, None, 0);
        let earlier = crate::dem::REVISION - 1;
        old.spec_hash = spec.canonical_hash_at(earlier);
        old.family_hash = super::super::job::family_hash_at(&spec, earlier);
        assert_ne!(old.spec_hash, spec.canonical_hash());
        done(&old);
        let hash = spec.canonical_hash();
        let family = super::super::job::family_hash(&spec);
        assert_eq!(store.succeeded_with_hash(&hash).unwrap(), None);
        assert!(store.family_runs(&family).unwrap().is_empty());
        let new = JobRecord::new(&spec, None, 0);
        done(&new);
        assert_eq!(
            store.succeeded_with_hash(&hash).unwrap().unwrap().id,
            new.id
        );
        assert_eq!(store.family_runs(&family).unwrap().len(), 1);
    }

    /// A checkpoint is kept only for a running job; it survives the job's return to the queue
    /// (a shutdown) and is dropped when the job ends, is cancelled while queued, or fails in
    /// recovery after too many interruptions.
    #[test]
    fn a_checkpoint_lives_as_long_as_its_job_can_resume() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("ckpt.db")).unwrap();
        let spec = JobSpec::parse(r#"{"model": "dem", "sample": {"particles": 5}}"#).unwrap();
        let outcome = |status| Outcome {
            status,
            result: None,
            error: None,
            cc: None,
            cs: None,
            event_seq: 1,
            finished_ms: 1,
        };
        let job = |store: &Store| {
            let j = JobRecord::new(&spec, None, 0);
            store.insert(&j).unwrap();
            j.id
        };
        let a = job(&store);
        store.save_checkpoint(&a, 1, "{}").unwrap();
        assert_eq!(store.checkpoint(&a).unwrap(), None, "queued: nothing kept");
        store.start(&a, 1, 1).unwrap();
        store.save_checkpoint(&a, 1, "one").unwrap();
        store.save_checkpoint(&a, 2, "two").unwrap();
        assert_eq!(store.checkpoint(&a).unwrap(), Some((2, "two".into())));
        store.finish(&a, &outcome(Status::Queued)).unwrap();
        assert_eq!(store.checkpoint(&a).unwrap(), Some((2, "two".into())));
        store.start(&a, 2, 2).unwrap();
        store.finish(&a, &outcome(Status::Succeeded)).unwrap();
        assert_eq!(store.checkpoint(&a).unwrap(), None, "ended");
        let b = job(&store);
        store.start(&b, 1, 1).unwrap();
        store.save_checkpoint(&b, 1, "b").unwrap();
        store.finish(&b, &outcome(Status::Queued)).unwrap();
        assert!(store.cancel_queued(&b, 2, 2).unwrap());
        assert_eq!(
            store.checkpoint(&b).unwrap(),
            None,
            "cancelled while queued"
        );
        let c = job(&store);
        store.start(&c, 1, 1).unwrap();
        store.save_checkpoint(&c, 1, "c").unwrap();
        let (kept, failed) = store.recover(1, 5, |_| Ok(())).unwrap();
        assert_eq!((kept.len(), failed), (0, 1));
        assert_eq!(store.checkpoint(&c).unwrap(), None, "failed as interrupted");
    }

    /// A version-1 database's stored results get their estimate flags from their own curves:
    /// a result whose loading stages below the peak did not converge (stored before
    /// `unconverged_points` existed, so without the count) comes back with Cc an estimate and
    /// Cs not; one that does not read as a result, with both flagged.
    #[test]
    fn a_version_1_database_gains_estimate_flags_counted_from_its_curves() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("v1.db");
        let spec = JobSpec::parse(r#"{"model": "theory"}"#).unwrap();
        let mut result = crate::dem::theory::run(&spec);
        let loading = spec.loading.stages_kpa.len();
        // Every loading stage but the peak, which Cs's count includes.
        for p in &mut result.curve[..loading - 1] {
            p.converged = false;
        }
        let mut json: serde_json::Value = serde_json::to_value(&result).unwrap();
        for fit in ["cc", "cs"] {
            json[fit]
                .as_object_mut()
                .unwrap()
                .remove("unconverged_points");
        }
        {
            let conn = Connection::open(&path).unwrap();
            conn.execute_batch(SCHEMA_V1).unwrap();
            let mut job = JobRecord::new(&spec, None, 0);
            job.model = "dem".into();
            conn.execute(
                "INSERT INTO jobs (id, status, name, model, spec, spec_hash, family_hash, \
                 fraction, seed, created_ms, result, cc, cs) \
                 VALUES (?1, 'succeeded', '', 'dem', ?2, ?3, ?4, 0.5, 1, 0, ?5, 1.5, 0.2)",
                params![
                    job.id,
                    job.spec,
                    job.spec_hash,
                    job.family_hash,
                    json.to_string()
                ],
            )
            .unwrap();
            // A result of a shape this version cannot read.
            let old = JobRecord::new(&spec, None, 0);
            conn.execute(
                "INSERT INTO jobs (id, status, name, model, spec, spec_hash, family_hash, \
                 fraction, seed, created_ms, result, cc, cs) \
                 VALUES (?1, 'succeeded', '', 'dem', ?2, ?3, ?4, 0.5, 2, 0, '{\"e\": []}', 1.7, 0.3)",
                params![old.id, old.spec, old.spec_hash, old.family_hash],
            )
            .unwrap();
        }
        let store = Store::open(&path).unwrap();
        let family = super::super::job::family_hash(&spec);
        let runs = store.family_runs(&family).unwrap();
        assert_eq!(runs.len(), 2);
        let of = |value: f64| {
            let r = runs.iter().find(|r| r.cc.unwrap().value == value).unwrap();
            (r.cc.unwrap(), r.cs.unwrap())
        };
        let (cc, cs) = of(1.5);
        assert_eq!((cc.estimate, cs.value, cs.estimate), (true, 0.2, false));
        let (cc, cs) = of(1.7);
        assert_eq!(
            (cc.estimate, cs.estimate),
            (true, true),
            "unreadable: an estimate"
        );
        let version: i64 = store
            .lock()
            .query_row("PRAGMA user_version", [], |r| r.get(0))
            .unwrap();
        assert_eq!(version, SCHEMA_VERSION);
        drop(store);
        // Opening it again changes nothing.
        let store = Store::open(&path).unwrap();
        assert_eq!(store.family_runs(&family).unwrap(), runs);
    }
}
