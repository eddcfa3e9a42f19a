//! Sweeps (`/api/sweeps`): one base spec run at several montmorillonite fractions with several
//! seeds each. Its jobs are ordinary jobs (same queue, cache and store); the sweep adds the
//! table fraction → Cc and Cs mean ± std over the seeds, with the theory indices beside.

use std::collections::{HashMap, HashSet};
use std::convert::Infallible;
use std::sync::Arc;
use std::time::Duration;

use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{Path, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde_json::{json, Value};

use super::error::{ApiError, ApiResult};
use super::job::{now_ms, rfc3339, JobRecord, Status};
use super::queue::SubmitError;
use super::routes::{json_body, last_event_id, spec_of};
use super::stats::{self, Run, TheoryIndices};
use super::store::{Member, Store, SweepRecord};
use super::AppState;
use crate::dem::{self, JobSpec, Model};

/// Most fractions in one sweep.
pub const MAX_FRACTIONS: usize = 101;
/// Most seeds per fraction.
pub const MAX_SEEDS: u64 = 20;
/// How often a sweep's event stream looks for changes.
const POLL: Duration = Duration::from_millis(250);

/// The theory indices of `spec` at fraction `f`; none when the theory model cannot compute
/// the spec (it panics on some valid but extreme ones, e.g. a CEC of 1e-300): they annotate a
/// sweep or prediction, which must not fail with them.
pub fn theory_at(spec: &JobSpec, f: f64) -> TheoryIndices {
    let mut s = spec.clone();
    s.model = Model::Theory;
    s.mixture.montmorillonite_fraction = f;
    let run = std::panic::catch_unwind(|| dem::theory::run(&s));
    let Ok(r) = run else {
        tracing::warn!(fraction = f, "the theory model panicked; no theory indices");
        return TheoryIndices { cc: None, cs: None };
    };
    TheoryIndices {
        cc: r.cc.map(|x| x.value).filter(|v| v.is_finite()),
        cs: r.cs.map(|x| x.value).filter(|v| v.is_finite()),
    }
}

/// The specs of a sweep: each fraction with seeds `base.sample.seed + 0..seeds`.
pub fn member_specs(base: &JobSpec, fractions: &[f64], seeds: u64) -> Vec<JobSpec> {
    let mut out = Vec::with_capacity(fractions.len() * seeds as usize);
    for &f in fractions {
        for k in 0..seeds {
            let mut s = base.clone();
            s.mixture.montmorillonite_fraction = f;
            s.sample.seed = base.sample.seed.wrapping_add(k);
            out.push(s);
        }
    }
    out
}

/// A JSON number as JSON Schema's `integer` reads it: without a fractional part, `3.0` as
/// much as `3`.
fn whole(v: &Value) -> Option<u64> {
    v.as_u64()
        .or_else(|| v.as_f64().and_then(crate::dem::spec::whole_number))
}

/// A validated sweep request.
struct SweepRequest {
    base: JobSpec,
    fractions: Vec<f64>,
    seeds: u64,
}

fn parse_request(state: &AppState, value: Value) -> ApiResult<SweepRequest> {
    let Value::Object(mut obj) = value else {
        return Err(ApiError::unprocessable("a sweep must be a JSON object", ""));
    };
    if let Some(k) = obj
        .keys()
        .find(|k| !["base", "montmorillonite_fractions", "seeds"].contains(&k.as_str()))
    {
        return Err(ApiError::unprocessable(
            format!("unknown field {k:?}: expected base, montmorillonite_fractions, seeds"),
            format!("/{k}"),
        ));
    }
    let base =
        spec_of(state, obj.remove("base").unwrap_or_else(|| json!({}))).map_err(|mut e| {
            e.field = Some(format!("/base{}", e.field.as_deref().unwrap_or("")));
            e
        })?;
    let field = "/montmorillonite_fractions";
    let list = obj
        .remove("montmorillonite_fractions")
        .ok_or_else(|| ApiError::unprocessable("montmorillonite_fractions is required", field))?;
    let list = list.as_array().ok_or_else(|| {
        ApiError::unprocessable(
            "montmorillonite_fractions must be an array of numbers",
            field,
        )
    })?;
    if list.is_empty() || list.len() > MAX_FRACTIONS {
        return Err(ApiError::unprocessable(
            format!("montmorillonite_fractions must hold 1 to {MAX_FRACTIONS} fractions"),
            field,
        ));
    }
    let mut fractions = Vec::with_capacity(list.len());
    for (i, v) in list.iter().enumerate() {
        let f = v
            .as_f64()
            .filter(|f| (0.0..=1.0).contains(f))
            .ok_or_else(|| {
                ApiError::unprocessable(
                    format!("a fraction must be a number from 0 to 1, got {v}"),
                    format!("{field}/{i}"),
                )
            })?;
        if fractions
            .iter()
            .any(|g: &f64| (g - f).abs() < stats::SAME_FRACTION)
        {
            return Err(ApiError::unprocessable(
                format!("fraction {f} is listed twice"),
                format!("{field}/{i}"),
            ));
        }
        fractions.push(f);
    }
    let seeds = match obj.remove("seeds") {
        None => 1,
        Some(v) => whole(&v)
            .filter(|n| (1..=MAX_SEEDS).contains(n))
            .ok_or_else(|| {
                ApiError::unprocessable(
                    format!("seeds must be an integer from 1 to {MAX_SEEDS}, got {v}"),
                    "/seeds",
                )
            })?,
    };
    let jobs = fractions.len() as u64 * seeds;
    if jobs as usize > state.queue.capacity() {
        return Err(ApiError::unprocessable(
            format!(
                "{jobs} runs exceed the queue capacity of {}",
                state.queue.capacity()
            ),
            "/seeds",
        ));
    }
    Ok(SweepRequest {
        base,
        fractions,
        seeds,
    })
}

/// Existing jobs to reuse (succeeded or in flight with the same canonical spec), new jobs to
/// queue, and the membership list (fraction, seed, job id).
type Plan = (Vec<JobRecord>, Vec<(f64, u64, String)>);

fn plan(
    store: &Store,
    specs: &[JobSpec],
    sweep_id: &str,
) -> Result<Plan, super::store::StoreError> {
    let mut new = Vec::new();
    let mut members = Vec::new();
    for spec in specs {
        let hash = spec.canonical_hash();
        let existing = match store.succeeded_with_hash(&hash)? {
            Some(j) => Some(j),
            None => store.active_with_hash(&hash)?,
        };
        let id = match existing {
            Some(j) => j.id,
            None => {
                let job = JobRecord::new(spec, Some(sweep_id.to_string()), now_ms());
                let id = job.id.clone();
                new.push(job);
                id
            }
        };
        members.push((spec.mixture.montmorillonite_fraction, spec.sample.seed, id));
    }
    Ok((new, members))
}

/// `POST /api/sweeps`.
pub async fn create(
    State(state): State<Arc<AppState>>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> ApiResult<Response> {
    let req = parse_request(&state, json_body(&headers, body)?)?;
    let id = uuid::Uuid::new_v4().to_string();
    let theory: Vec<TheoryIndices> = req
        .fractions
        .iter()
        .map(|&f| theory_at(&req.base, f))
        .collect();
    let sweep = SweepRecord {
        id: id.clone(),
        created_ms: now_ms(),
        base: serde_json::to_string(&req.base.canonical()).expect("spec serializes"),
        fractions: req.fractions.clone(),
        seeds: req.seeds as u32,
        theory: serde_json::to_string(&theory).expect("numbers serialize"),
    };
    let specs = member_specs(&req.base, &req.fractions, req.seeds);
    let queue = state.queue.clone();
    let store = state.store.clone();
    let created = tokio::task::spawn_blocking(move || -> Result<(), ApiError> {
        let (new, members) = plan(&store, &specs, &sweep.id)?;
        queue.submit_all(&new).map_err(|e| match e {
            SubmitError::Full { capacity } => ApiError::queue_full(capacity, 5),
            SubmitError::ShuttingDown => {
                ApiError::new(StatusCode::SERVICE_UNAVAILABLE, "the server is shutting down")
            }
            SubmitError::Store(e) => e.into(),
        })?;
        store.insert_sweep(&sweep, &members)?;
        tracing::info!(sweep = %sweep.id, runs = members.len(), queued = new.len(), "sweep created");
        Ok(())
    })
    .await
    .map_err(|e| ApiError::internal(e.to_string()))?;
    created?;
    let view = view_of(&state.store, &id).await?;
    Ok((
        StatusCode::CREATED,
        [(
            header::LOCATION,
            HeaderValue::from_str(&format!("/api/sweeps/{id}")).expect("uuid header"),
        )],
        Json(view.json),
    )
        .into_response())
}

/// A sweep as the API shows it, with the id of its current event.
struct View {
    json: Value,
    finished: bool,
    event_id: u64,
    rows: Vec<stats::Row>,
}

fn build_view(sweep: &SweepRecord, members: &[Member]) -> View {
    let theory: Vec<TheoryIndices> = serde_json::from_str(&sweep.theory).unwrap_or_default();
    let runs: Vec<Run> = members
        .iter()
        .filter(|m| m.status == Some(Status::Succeeded))
        .map(|m| Run {
            fraction: m.fraction,
            cc: m.cc,
            cs: m.cs,
        })
        .collect();
    let rows = stats::table(&sweep.fractions, &runs, &theory);
    let mut counts: HashMap<&str, usize> = HashMap::new();
    let mut progress = 0.0;
    let mut finished = 0;
    for m in members {
        let terminal = m.status.is_none_or(Status::is_terminal);
        if terminal {
            finished += 1;
            progress += 1.0;
        } else {
            progress += m.progress.clamp(0.0, 1.0);
        }
        *counts
            .entry(m.status.map_or("deleted", Status::as_str))
            .or_default() += 1;
    }
    let total = members.len();
    let done = finished == total;
    let count = |s: &str| counts.get(s).copied().unwrap_or(0);
    let distinct: HashSet<&str> = members.iter().map(|m| m.job_id.as_str()).collect();
    let json = json!({
        "id": sweep.id,
        "created_at": rfc3339(sweep.created_ms),
        "status": if done { "finished" } else { "running" },
        "progress": if total == 0 { 1.0 } else { progress / total as f64 },
        "base": serde_json::from_str::<Value>(&sweep.base).unwrap_or(Value::Null),
        "montmorillonite_fractions": sweep.fractions,
        "seeds": sweep.seeds,
        "runs": {
            "total": total,
            "distinct_jobs": distinct.len(),
            "finished": finished,
            "succeeded": count("succeeded"),
            "failed": count("failed"),
            "cancelled": count("cancelled"),
            "deleted": count("deleted"),
        },
        "table": rows,
        "jobs": members.iter().map(|m| json!({
            "id": m.job_id,
            "montmorillonite_fraction": m.fraction,
            "seed": m.seed,
            "status": m.status.map_or("deleted", Status::as_str),
            "cc": m.cc.map(|i| i.value),
            "cs": m.cs.map(|i| i.value),
            "cc_estimate": m.cc.map(|i| i.estimate),
            "cs_estimate": m.cs.map(|i| i.estimate),
        })).collect::<Vec<_>>(),
    });
    View {
        json,
        finished: done,
        event_id: members.iter().map(|m| m.event_seq).sum::<u64>() + u64::from(done),
        rows,
    }
}

async fn view_of(store: &Store, id: &str) -> ApiResult<View> {
    let key = id.to_string();
    let (sweep, members) = store
        .call(move |s| {
            let sweep = s.get_sweep(&key)?;
            let members = match &sweep {
                Some(_) => s.sweep_members(&key)?,
                None => Vec::new(),
            };
            Ok((sweep, members))
        })
        .await?;
    let sweep = sweep.ok_or_else(|| ApiError::not_found(format!("no sweep with id {id:?}")))?;
    Ok(build_view(&sweep, &members))
}

/// `GET /api/sweeps/{id}`.
pub async fn get(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> ApiResult<Json<Value>> {
    Ok(Json(view_of(&state.store, &id).await?.json))
}

/// `GET /api/sweeps/{id}/table.csv`.
pub async fn table_csv(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
) -> ApiResult<Response> {
    let view = view_of(&state.store, &id).await?;
    Ok((
        [(header::CONTENT_TYPE, "text/csv; charset=utf-8")],
        stats::table_csv(&view.rows),
    )
        .into_response())
}

/// `GET /api/sweeps/{id}/events`: a `progress` event whenever a run advances (data
/// `SweepProgressEvent`), then one `result` event with the whole sweep when every run has
/// finished. Event ids increase; `Last-Event-ID` resumes.
pub async fn events(
    State(state): State<Arc<AppState>>,
    Path(id): Path<String>,
    headers: HeaderMap,
) -> ApiResult<Response> {
    let last = last_event_id(&headers)?;
    view_of(&state.store, &id).await?;
    let store = state.store.clone();
    let shutdown = state.shutdown.clone();
    let stream = futures::stream::unfold(
        (last, false, shutdown),
        move |(mut last, done, mut shutdown)| {
            let store = store.clone();
            let id = id.clone();
            async move {
                if done {
                    return None;
                }
                loop {
                    let view = view_of(&store, &id).await.ok()?;
                    if last.is_none_or(|l| view.event_id > l) {
                        last = Some(view.event_id);
                        let event = Event::default().id(view.event_id.to_string());
                        let event = if view.finished {
                            event.event("result").data(view.json.to_string())
                        } else {
                            event.event("progress").data(
                                json!({
                                    "sweep": id,
                                    "status": "running",
                                    "progress": view.json["progress"],
                                    "runs": view.json["runs"],
                                })
                                .to_string(),
                            )
                        };
                        let finished = view.finished;
                        return Some((Ok::<_, Infallible>(event), (last, finished, shutdown)));
                    }
                    if view.finished {
                        return None;
                    }
                    tokio::select! {
                        _ = tokio::time::sleep(POLL) => {}
                        _ = shutdown.changed() => return None,
                    }
                }
            }
        },
    );
    Ok(Sse::new(stream)
        .keep_alive(KeepAlive::new().interval(Duration::from_secs(15)))
        .into_response())
}
