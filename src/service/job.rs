//! A job as the service sees it: its status, the stored record and the JSON views the API
//! returns (schemas `Job`, `JobSummary` and `ProgressView` in `api/openapi.yaml`).

use serde::Serialize;
use serde_json::Value;

use super::stats::Index;
use crate::dem::{JobSpec, Progress};

/// Lifecycle of a job: `queued` → `running` → one of the three terminal states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Queued,
    Running,
    Succeeded,
    Failed,
    Cancelled,
}

impl Status {
    pub const ALL: [Status; 5] = [
        Status::Queued,
        Status::Running,
        Status::Succeeded,
        Status::Failed,
        Status::Cancelled,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Status::Queued => "queued",
            Status::Running => "running",
            Status::Succeeded => "succeeded",
            Status::Failed => "failed",
            Status::Cancelled => "cancelled",
        }
    }

    pub fn parse(s: &str) -> Option<Status> {
        Status::ALL.into_iter().find(|st| st.as_str() == s)
    }

    /// Succeeded, failed or cancelled: nothing more will happen to the job.
    pub fn is_terminal(self) -> bool {
        matches!(self, Status::Succeeded | Status::Failed | Status::Cancelled)
    }
}

/// The family key of a spec: its canonical form without the seed, the montmorillonite
/// fraction and the free-text name. Runs of one family at one fraction are repeats of the same
/// computation on other random samples; across fractions they are what predictions
/// interpolate between.
pub fn family_hash(spec: &JobSpec) -> String {
    family_hash_at(spec, crate::dem::REVISION)
}

/// [`family_hash`] as solver revision `revision` computes it.
pub fn family_hash_at(spec: &JobSpec, revision: u32) -> String {
    let mut c = spec.canonical();
    c.sample.seed = 0;
    c.mixture.montmorillonite_fraction = 0.0;
    c.name.clear();
    c.digest_at(revision)
}

/// A finite number or `None`: JSON has no NaN or infinity.
pub fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// A progress report as sent to clients, with non-finite values as null.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProgressView {
    pub stage: usize,
    pub stages: usize,
    pub step: u64,
    pub void_ratio: Option<f64>,
    pub unbalanced_ratio: Option<f64>,
    pub fraction: f64,
}

impl From<&Progress> for ProgressView {
    fn from(p: &Progress) -> Self {
        Self {
            stage: p.stage,
            stages: p.stages,
            step: p.step,
            void_ratio: finite(p.void_ratio),
            unbalanced_ratio: finite(p.unbalanced_ratio),
            fraction: finite(p.fraction).unwrap_or(0.0).clamp(0.0, 1.0),
        }
    }
}

/// One job as stored in the database.
#[derive(Debug, Clone, PartialEq)]
pub struct JobRecord {
    pub id: String,
    pub status: Status,
    pub name: String,
    pub model: String,
    /// Canonical spec JSON.
    pub spec: String,
    pub spec_hash: String,
    pub family_hash: String,
    pub montmorillonite_fraction: f64,
    pub seed: u64,
    pub sweep_id: Option<String>,
    pub created_ms: i64,
    pub started_ms: Option<i64>,
    pub finished_ms: Option<i64>,
    /// Id of the last server-sent event of this job (progress or final).
    pub event_seq: u64,
    pub progress: f64,
    /// Last progress report (JSON of [`ProgressView`]).
    pub progress_json: Option<String>,
    /// Times the job was started.
    pub attempts: u32,
    /// Times the server stopped uncleanly while the job was running.
    pub interruptions: u32,
    /// Result JSON when succeeded.
    pub result: Option<String>,
    pub error: Option<String>,
    pub cc: Option<Index>,
    pub cs: Option<Index>,
}

impl JobRecord {
    /// A new queued job for a validated spec.
    pub fn new(spec: &JobSpec, sweep_id: Option<String>, now_ms: i64) -> Self {
        let canonical = spec.canonical();
        Self {
            id: uuid::Uuid::new_v4().to_string(),
            status: Status::Queued,
            name: canonical.name.clone(),
            model: canonical.model.name().to_string(),
            spec: serde_json::to_string(&canonical).expect("spec serializes"),
            spec_hash: spec.canonical_hash(),
            family_hash: family_hash(spec),
            montmorillonite_fraction: canonical.mixture.montmorillonite_fraction,
            seed: canonical.sample.seed,
            sweep_id,
            created_ms: now_ms,
            started_ms: None,
            finished_ms: None,
            event_seq: 0,
            progress: 0.0,
            progress_json: None,
            attempts: 0,
            interruptions: 0,
            result: None,
            error: None,
            cc: None,
            cs: None,
        }
    }

    fn progress_value(&self) -> Value {
        self.progress_json
            .as_deref()
            .and_then(|s| serde_json::from_str(s).ok())
            .unwrap_or(Value::Null)
    }

    /// The full view of `GET /api/jobs/{id}` (schema `Job`).
    pub fn view(&self) -> Value {
        let mut v = self.summary();
        let obj = v.as_object_mut().expect("summary is an object");
        obj.insert(
            "spec".into(),
            serde_json::from_str(&self.spec).unwrap_or(Value::Null),
        );
        obj.insert(
            "result".into(),
            self.result
                .as_deref()
                .and_then(|s| serde_json::from_str(s).ok())
                .unwrap_or(Value::Null),
        );
        v
    }

    /// The short view of the job list (schema `JobSummary`).
    pub fn summary(&self) -> Value {
        let detail = self.progress_value();
        let stage = detail.get("stage").cloned().unwrap_or(Value::Null);
        let stages = detail.get("stages").cloned().unwrap_or(Value::Null);
        let progress = if self.status == Status::Succeeded {
            1.0
        } else {
            self.progress
        };
        serde_json::json!({
            "id": self.id,
            "status": self.status,
            "name": self.name,
            "model": self.model,
            "spec_hash": self.spec_hash,
            "montmorillonite_fraction": self.montmorillonite_fraction,
            "seed": self.seed,
            "sweep_id": self.sweep_id,
            "created_at": rfc3339(self.created_ms),
            "started_at": self.started_ms.map(rfc3339),
            "finished_at": self.finished_ms.map(rfc3339),
            "progress": progress,
            "stage": stage,
            "stages": stages,
            "current": detail,
            "attempts": self.attempts,
            "cc": self.cc.map(|i| i.value),
            "cs": self.cs.map(|i| i.value),
            "error": self.error,
        })
    }
}

/// Milliseconds since the Unix epoch, now.
pub fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

/// RFC 3339 UTC timestamp with milliseconds (`2026-12-12T05:25:27.123Z`).
pub fn rfc3339(ms: i64) -> String {
    let secs = ms.div_euclid(1000);
    let millis = ms.rem_euclid(1000);
    let days = secs.div_euclid(86_400);
    let sod = secs.rem_euclid(86_400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}.{millis:03}Z",
        sod / 3600,
        (sod / 60) % 60,
        sod % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc3339_formats_known_instants() {
        assert_eq!(rfc3339(0), "1970-01-01T00:00:00.000Z");
        assert_eq!(rfc3339(951_782_400_123), "2000-02-29T00:00:00.123Z");
        assert_eq!(rfc3339(1_796_967_927_000), "2026-12-11T05:45:27.000Z");
    }

    #[test]
    fn status_round_trips() {
        for s in Status::ALL {
            assert_eq!(Status::parse(s.as_str()), Some(s));
        }
        assert_eq!(Status::parse("done"), None);
    }

    #[test]
    fn family_ignores_seed_fraction_and_name_only() {
        let a = JobSpec::parse(
            r#"{"sample": {"seed": 1}, "name": "a", "mixture": {"montmorillonite_fraction": 0.2}}"#,
        )
        .unwrap();
        let b = JobSpec::parse(r#"{"sample": {"seed": 2}, "name": "b"}"#).unwrap();
        let c = JobSpec::parse(r#"{"sample": {"seed": 2, "particles": 100}}"#).unwrap();
        assert_eq!(family_hash(&a), family_hash(&b));
        assert_ne!(family_hash(&a), family_hash(&c));
    }
}
