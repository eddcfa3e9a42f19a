//! The HTTP routes. [`ROUTES`] and the router are generated from one table, so the list the
//! tests compare with `api/openapi.yaml` is exactly what the router serves.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;

use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{Path, Query, Request, State};
use axum::http::{header, HeaderMap, HeaderValue, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::{Json, Router};
use serde_json::{json, Value};

use super::assets;
use super::error::{ApiError, ApiResult};
use super::events;
use super::job::{now_ms, JobRecord, Status};
use super::metrics::Gauges;
use super::predict;
use super::queue::{CancelOutcome, SubmitError};
use super::store::StoreError;
use super::sweeps;
use super::AppState;
use crate::dem::result::JobResult;
use crate::dem::JobSpec;

/// Largest request body accepted.
pub const BODY_LIMIT: usize = 1 << 20;
/// `Retry-After` seconds when the queue is full.
const RETRY_AFTER_S: u64 = 5;
/// How long a cancel request waits for a running job to stop before answering 202.
const CANCEL_WAIT: Duration = Duration::from_secs(1);
/// Default and largest page of `GET /api/jobs`.
const PAGE_DEFAULT: u32 = 50;
const PAGE_MAX: u32 = 500;

/// The OpenAPI document, served as is.
pub const OPENAPI: &str = include_str!("../../api/openapi.yaml");

type AppStateRef = State<Arc<AppState>>;

macro_rules! routes {
    ($($method:ident $path:literal => $handler:path;)*) => {
        /// Every route of the router as (method, path), in axum's path syntax.
        pub const ROUTES: &[(&str, &str)] = &[$((stringify!($method), $path)),*];

        fn table() -> Router<Arc<AppState>> {
            Router::new()$(.route($path, axum::routing::$method($handler)))*
        }
    };
}

routes! {
    get "/" => assets::index;
    get "/static/{*path}" => assets::static_file;
    get "/healthz" => healthz;
    get "/metrics" => metrics;
    get "/api/openapi.yaml" => openapi;
    post "/api/jobs" => submit_job;
    get "/api/jobs" => list_jobs;
    get "/api/jobs/{id}" => get_job;
    delete "/api/jobs/{id}" => delete_job;
    get "/api/jobs/{id}/result" => get_result;
    get "/api/jobs/{id}/curve.csv" => get_curve_csv;
    get "/api/jobs/{id}/events" => job_events;
    post "/api/jobs/{id}/cancel" => cancel_job;
    post "/api/sweeps" => sweeps::create;
    get "/api/sweeps/{id}" => sweeps::get;
    get "/api/sweeps/{id}/events" => sweeps::events;
    get "/api/sweeps/{id}/table.csv" => sweeps::table_csv;
    get "/api/predict" => predict::handler;
}

/// The application routes with their JSON fallbacks (no middleware).
pub fn router(state: Arc<AppState>) -> Router {
    table()
        .fallback(|method: Method, uri: axum::http::Uri| async move {
            ApiError::not_found(format!("no route for {method} {}", uri.path()))
        })
        .method_not_allowed_fallback(|method: Method, uri: axum::http::Uri| async move {
            ApiError::new(
                StatusCode::METHOD_NOT_ALLOWED,
                format!("method {method} is not allowed on {}", uri.path()),
            )
        })
        .layer(axum::middleware::from_fn_with_state(
            Arc::clone(&state),
            require_token,
        ))
        .with_state(state)
}

impl From<StoreError> for ApiError {
    fn from(e: StoreError) -> Self {
        ApiError::internal(e.to_string())
    }
}

/// Mutating routes need `Authorization: Bearer <token>` when the server has a token.
async fn require_token(
    State(state): AppStateRef,
    request: Request,
    next: Next,
) -> Result<Response, ApiError> {
    let safe = matches!(
        *request.method(),
        Method::GET | Method::HEAD | Method::OPTIONS
    );
    if let (false, Some(token)) = (safe, state.token.as_deref()) {
        let given = request
            .headers()
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "))
            .unwrap_or("");
        if !constant_time_eq(given.as_bytes(), token.as_bytes()) {
            return Err(ApiError::unauthorized());
        }
    }
    Ok(next.run(request).await)
}

/// Compare secrets without an early exit on the first differing byte.
fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// The JSON body of a request: `application/json` required (415), size limited (413),
/// well-formed (400).
pub(super) fn json_body(
    headers: &HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> ApiResult<Value> {
    let content_type = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    let essence = content_type.split(';').next().unwrap_or("").trim();
    if !essence.eq_ignore_ascii_case("application/json") {
        return Err(ApiError::new(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            format!("the body must be `Content-Type: application/json`, got {content_type:?}"),
        ));
    }
    let body = body.map_err(|e| {
        if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::new(
                StatusCode::PAYLOAD_TOO_LARGE,
                format!("the body is larger than {BODY_LIMIT} bytes"),
            )
        } else {
            ApiError::bad_request(format!("could not read the body: {e}"))
        }
    })?;
    serde_json::from_slice(&body).map_err(|e| ApiError::bad_request(format!("malformed JSON: {e}")))
}

/// Check a spec against the server's configurable limits.
pub(super) fn check_limits(state: &AppState, spec: &JobSpec) -> ApiResult<()> {
    let l = state.limits;
    if spec.sample.particles > l.max_particles {
        return Err(ApiError::limit(
            "max_particles",
            format!(
                "sample.particles = {} exceeds this server's limit max_particles = {}",
                spec.sample.particles, l.max_particles
            ),
            "/sample/particles",
        ));
    }
    let stages = spec.loading.stage_count();
    if stages > l.max_stages {
        return Err(ApiError::limit(
            "max_stages",
            format!(
                "{stages} stages (loading + unloading) exceed this server's limit max_stages = {}",
                l.max_stages
            ),
            "/loading",
        ));
    }
    if spec.solver.max_steps_per_stage > l.max_steps_per_stage {
        return Err(ApiError::limit(
            "max_steps_per_stage",
            format!(
                "solver.max_steps_per_stage = {} exceeds this server's limit \
                 max_steps_per_stage = {} (claydem serve --max-steps-per-stage)",
                spec.solver.max_steps_per_stage, l.max_steps_per_stage
            ),
            "/solver/max_steps_per_stage",
        ));
    }
    Ok(())
}

/// Check what the server stores of a spec, its canonical form (every mineral default filled
/// in, derived ones such as the Eq. 5 thickness included): a worker validates it again before
/// computing, so a spec whose defaults fall out of range is refused now, naming the field,
/// rather than failing later as a job.
pub(super) fn check_canonical(spec: &JobSpec) -> ApiResult<()> {
    spec.canonical().validate().map_err(|e| {
        ApiError::unprocessable(
            format!(
                "{} (as filled in from the mineral's other fields and defaults: give it explicitly \
                 or change them)",
                e.message
            ),
            e.field,
        )
    })
}

/// The sections of a spec, which must be JSON objects: serde would also read each from an
/// array (its fields by position), which the contract does not allow.
const SECTIONS: &[&str] = &[
    "/mixture",
    "/fluid",
    "/minerals",
    "/minerals/montmorillonite",
    "/minerals/kaolinite",
    "/sample",
    "/loading",
    "/solver",
];

fn check_sections(value: &Value) -> ApiResult<()> {
    match SECTIONS
        .iter()
        .find(|p| value.pointer(p).is_some_and(|v| !v.is_object()))
    {
        Some(p) => Err(ApiError::unprocessable(
            format!("must be an object, got {}", value.pointer(p).unwrap()),
            *p,
        )),
        None => Ok(()),
    }
}

/// Parse a request body into a validated spec within the limits.
pub(super) fn spec_of(state: &AppState, value: Value) -> ApiResult<JobSpec> {
    let spec = JobSpec::from_value(value.clone())?;
    check_sections(&value)?;
    check_canonical(&spec)?;
    check_limits(state, &spec)?;
    Ok(spec)
}

pub(super) fn job_location(id: &str) -> HeaderValue {
    HeaderValue::from_str(&format!("/api/jobs/{id}")).expect("uuid is a valid header")
}

/// Queue a job for a validated spec (blocking store access on the blocking pool).
pub(super) async fn enqueue(
    state: &AppState,
    spec: &JobSpec,
    sweep_id: Option<String>,
) -> ApiResult<JobRecord> {
    let job = JobRecord::new(spec, sweep_id, now_ms());
    let queue = state.queue.clone();
    let record = job.clone();
    let submitted = tokio::task::spawn_blocking(move || queue.submit(&record))
        .await
        .map_err(|e| ApiError::internal(e.to_string()))?;
    match submitted {
        Ok(()) => Ok(job),
        Err(SubmitError::Full { capacity }) => Err(ApiError::queue_full(capacity, RETRY_AFTER_S)),
        Err(SubmitError::ShuttingDown) => {
            let mut e = ApiError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                "the server is shutting down",
            );
            e.retry_after = Some(RETRY_AFTER_S);
            Err(e)
        }
        Err(SubmitError::Store(e)) => Err(e.into()),
    }
}

/// `POST /api/jobs`: 201 with a new queued job, or 200 with the succeeded job of an identical
/// canonical spec (no recomputation).
async fn submit_job(
    State(state): AppStateRef,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> ApiResult<Response> {
    let spec = spec_of(&state, json_body(&headers, body)?)?;
    let hash = spec.canonical_hash();
    if let Some(hit) = state
        .store
        .call(move |s| s.succeeded_with_hash(&hash))
        .await?
    {
        tracing::info!(job = %hit.id, "cache hit");
        return Ok((
            StatusCode::OK,
            [(header::LOCATION, job_location(&hit.id))],
            Json(hit.view()),
        )
            .into_response());
    }
    let job = enqueue(&state, &spec, None).await?;
    tracing::info!(job = %job.id, model = %job.model, "job queued");
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, job_location(&job.id))],
        Json(job.view()),
    )
        .into_response())
}

/// A query parameter parsed with `parse`, or 422 naming it.
pub(super) fn param<T>(
    q: &HashMap<String, String>,
    name: &str,
    parse: impl FnOnce(&str) -> Option<T>,
    what: &str,
) -> ApiResult<Option<T>> {
    match q.get(name) {
        None => Ok(None),
        Some(raw) => parse(raw).map(Some).ok_or_else(|| {
            ApiError::unprocessable(format!("{name} must be {what}, got {raw:?}"), name)
        }),
    }
}

/// `GET /api/jobs?status=&limit=&offset=`: newest first.
async fn list_jobs(
    State(state): AppStateRef,
    Query(q): Query<HashMap<String, String>>,
) -> ApiResult<Json<Value>> {
    let status = param(
        &q,
        "status",
        Status::parse,
        "one of queued, running, succeeded, failed, cancelled",
    )?;
    let limit = param(
        &q,
        "limit",
        |s| s.parse::<u32>().ok().filter(|n| (1..=PAGE_MAX).contains(n)),
        &format!("an integer from 1 to {PAGE_MAX}"),
    )?
    .unwrap_or(PAGE_DEFAULT);
    let offset = param(
        &q,
        "offset",
        |s| s.parse::<u64>().ok().filter(|n| *n <= i64::MAX as u64),
        &format!("an integer from 0 to {}", i64::MAX),
    )?
    .unwrap_or(0);
    let (jobs, total) = state
        .store
        .call(move |s| s.list(status, limit, offset))
        .await?;
    let next = offset + jobs.len() as u64;
    Ok(Json(json!({
        "jobs": jobs.iter().map(JobRecord::summary).collect::<Vec<_>>(),
        "total": total,
        "limit": limit,
        "offset": offset,
        "next_offset": (next < total).then_some(next),
    })))
}

/// The stored job `id`, or 404.
pub(super) async fn job_of(state: &AppState, id: String) -> ApiResult<JobRecord> {
    let key = id.clone();
    state
        .store
        .call(move |s| s.get(&key))
        .await?
        .ok_or_else(|| ApiError::not_found(format!("no job with id {id:?}")))
}

/// `GET /api/jobs/{id}`.
async fn get_job(State(state): AppStateRef, Path(id): Path<String>) -> ApiResult<Json<Value>> {
    Ok(Json(job_of(&state, id).await?.view()))
}

/// The result of a succeeded job, or 404 saying why there is none.
fn result_of(job: &JobRecord) -> ApiResult<&str> {
    match (job.status, job.result.as_deref()) {
        (Status::Succeeded, Some(r)) => Ok(r),
        (Status::Queued, _) => Err(ApiError::not_found(
            "the job has no result yet: it is queued",
        )),
        (Status::Running, _) => Err(ApiError::not_found(format!(
            "the job has no result yet: it is running ({:.0} % done)",
            job.progress * 100.0
        ))),
        (status, _) => Err(ApiError::not_found(format!(
            "the job has no result: it {}{}",
            status.as_str(),
            job.error
                .as_deref()
                .map(|e| format!(" ({e})"))
                .unwrap_or_default()
        ))),
    }
}

/// `GET /api/jobs/{id}/result`: the result JSON of a succeeded job.
async fn get_result(State(state): AppStateRef, Path(id): Path<String>) -> ApiResult<Response> {
    let job = job_of(&state, id).await?;
    let result = result_of(&job)?.to_string();
    Ok(([(header::CONTENT_TYPE, "application/json")], result).into_response())
}

/// The e–log σ' curve of a result as CSV.
pub fn curve_csv(result: &JobResult) -> String {
    let mut out = String::from(
        "stage,branch,stress_kpa,measured_stress_kpa,void_ratio,converged,steps,\
         unbalanced_ratio,max_overlap_ratio,final_overlap_ratio,mean_orientation_deg,\
         coordination,collapsed,reason\n",
    );
    for (i, p) in result.curve.iter().enumerate() {
        let branch = match p.branch {
            crate::dem::result::Branch::Loading => "loading",
            crate::dem::result::Branch::Unloading => "unloading",
        };
        let reason = p.reason.as_deref().unwrap_or("").replace('"', "\"\"");
        out.push_str(&format!(
            "{i},{branch},{},{},{},{},{},{},{},{},{},{},{},\"{reason}\"\n",
            p.stress_kpa,
            p.measured_stress_kpa,
            p.void_ratio,
            p.converged,
            p.steps,
            p.unbalanced_ratio,
            p.max_overlap_ratio,
            p.final_overlap_ratio,
            p.mean_orientation_deg,
            p.coordination,
            p.collapsed
        ));
    }
    out
}

/// `GET /api/jobs/{id}/curve.csv`.
async fn get_curve_csv(State(state): AppStateRef, Path(id): Path<String>) -> ApiResult<Response> {
    let job = job_of(&state, id).await?;
    let result: JobResult = serde_json::from_str(result_of(&job)?)
        .map_err(|e| ApiError::internal(format!("stored result unreadable: {e}")))?;
    Ok((
        [
            (header::CONTENT_TYPE, "text/csv; charset=utf-8".to_string()),
            (
                header::CONTENT_DISPOSITION,
                format!("inline; filename=\"{}.csv\"", job.id),
            ),
        ],
        curve_csv(&result),
    )
        .into_response())
}

/// The `Last-Event-ID` header as an event id.
pub(super) fn last_event_id(headers: &HeaderMap) -> ApiResult<Option<u64>> {
    match headers.get("last-event-id") {
        None => Ok(None),
        Some(v) => v
            .to_str()
            .ok()
            .and_then(|s| s.trim().parse::<u64>().ok())
            .map(Some)
            .ok_or_else(|| {
                ApiError::bad_request("Last-Event-ID must be an event id (an integer)")
                    .with_field("Last-Event-ID")
            }),
    }
}

/// `GET /api/jobs/{id}/events`: server-sent events.
async fn job_events(
    State(state): AppStateRef,
    Path(id): Path<String>,
    headers: HeaderMap,
) -> ApiResult<Response> {
    let last = last_event_id(&headers)?;
    // Subscribe before reading the store: a job that finishes in between is then seen
    // terminal in the store, never missed.
    let rx = state.queue.subscribe(&id);
    let job = job_of(&state, id).await?;
    Ok(events::job_stream(
        job.id,
        state.store.clone(),
        rx,
        state.shutdown.clone(),
        last,
    )
    .into_response())
}

/// `POST /api/jobs/{id}/cancel`: cancel a queued or running job; answers once it is cancelled
/// (200) or, if the solver has not stopped within a second, with the job still running (202).
async fn cancel_job(State(state): AppStateRef, Path(id): Path<String>) -> ApiResult<Response> {
    let mut rx = state.queue.subscribe(&id);
    let queue = state.queue.clone();
    let key = id.clone();
    let outcome = tokio::task::spawn_blocking(move || queue.cancel(&key))
        .await
        .map_err(|e| ApiError::internal(e.to_string()))??;
    match outcome {
        CancelOutcome::Cancelled => {}
        CancelOutcome::Stopping => {
            if let Some(rx) = rx.as_mut() {
                let _ = tokio::time::timeout(CANCEL_WAIT, rx.wait_for(|s| s.status.is_terminal()))
                    .await;
            }
        }
        CancelOutcome::NotLive => {
            let job = job_of(&state, id).await?;
            if job.status.is_terminal() {
                return Err(ApiError::conflict(format!(
                    "the job has already finished: it {}",
                    job.status.as_str()
                )));
            }
            return Ok((StatusCode::ACCEPTED, Json(job.view())).into_response());
        }
    }
    let job = job_of(&state, id).await?;
    let code = if job.status.is_terminal() {
        StatusCode::OK
    } else {
        StatusCode::ACCEPTED
    };
    Ok((code, Json(job.view())).into_response())
}

/// `DELETE /api/jobs/{id}`: remove a finished job (204); 409 while it is queued or running.
async fn delete_job(State(state): AppStateRef, Path(id): Path<String>) -> ApiResult<StatusCode> {
    let key = id.clone();
    if state.store.call(move |s| s.delete_finished(&key)).await? {
        tracing::info!(job = %id, "job deleted");
        return Ok(StatusCode::NO_CONTENT);
    }
    let job = job_of(&state, id).await?;
    Err(ApiError::conflict(format!(
        "the job is {}: cancel it before deleting it",
        job.status.as_str()
    )))
}

/// `GET /healthz`.
async fn healthz(State(state): AppStateRef) -> Json<Value> {
    Json(json!({
        "status": "ok",
        "version": env!("CARGO_PKG_VERSION"),
        "solver_revision": crate::dem::REVISION,
        "workers": state.queue.workers(),
        "queue_depth": state.queue.depth(),
        "queue_capacity": state.queue.capacity(),
        "running": state.queue.running(),
    }))
}

/// `GET /metrics`: Prometheus text format.
async fn metrics(State(state): AppStateRef) -> ApiResult<Response> {
    let stored = state.store.call(|s| s.count_by_status()).await?;
    let gauges = Gauges {
        queue_depth: state.queue.depth(),
        queue_capacity: state.queue.capacity(),
        running: state.queue.running(),
        workers: state.queue.workers(),
        stored,
    };
    Ok((
        [(
            header::CONTENT_TYPE,
            "text/plain; version=0.0.4; charset=utf-8",
        )],
        state.metrics.render(&gauges),
    )
        .into_response())
}

/// `GET /api/openapi.yaml`.
async fn openapi() -> Response {
    ([(header::CONTENT_TYPE, "application/yaml")], OPENAPI).into_response()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::{self, JobSpec};
    use std::collections::BTreeSet;

    /// The CSV has a column for every field of a stage (and the stage's index), and every row
    /// as many fields as the header, which api/openapi.yaml documents: a field added to
    /// `StagePoint` must reach the CSV and its description.
    #[test]
    fn the_curve_csv_has_every_stage_field() {
        let mut result = dem::theory::run(&JobSpec::default());
        result.curve[0].reason = Some("a reason, with a comma".into());
        let csv = curve_csv(&result);
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let fields: BTreeSet<String> = serde_json::to_value(&result.curve[0])
            .unwrap()
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .chain(["stage".to_string()])
            .collect();
        let columns: BTreeSet<String> = header.iter().map(|c| c.to_string()).collect();
        assert_eq!(columns, fields);
        // The contract documents that same header.
        assert!(OPENAPI.contains(&format!("Header `{}`", header.join(","))));
        for row in lines {
            // The reason is the last, quoted column; the others hold no comma.
            let (head, reason) = row.split_once(",\"").unwrap();
            assert!(reason.ends_with('"'), "{row}");
            assert_eq!(head.split(',').count() + 1, header.len(), "{row}");
        }
    }
}
