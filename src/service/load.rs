//! A load generator for the service: `clients` concurrent clients each submit `per_client`
//! specs (a client answered 503 retries after a pause, as `Retry-After` asks, when the plan
//! says so) while as many pollers read `GET /api/jobs/{id}` of the jobs accepted so far (every
//! 10 ms each, as a page or a script would); then every accepted job is polled until it has
//! finished. `tests/service_load.rs` checks that no job is lost or duplicated,
//! `cargo bench --bench service_load` reports the latencies and the throughput.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::Value;

/// Pause of each poller between two requests.
const POLL_PAUSE: Duration = Duration::from_millis(10);

/// What a load run saw.
#[derive(Debug, Default)]
pub struct LoadReport {
    /// Status of each submission attempt → count.
    pub statuses: BTreeMap<u16, usize>,
    /// Ids of the accepted submissions (201 or 200), in the order of the answers.
    pub ids: Vec<String>,
    /// Latency of each submission attempt, ms.
    pub submit_ms: Vec<f64>,
    /// Latency of each `GET /api/jobs/{id}` during the submissions, ms.
    pub poll_ms: Vec<f64>,
    /// Wall time of the submission phase, s.
    pub submit_seconds: f64,
    /// Final status of each accepted job → count (`unfinished` when the deadline passed).
    pub finished: BTreeMap<String, usize>,
    /// Wall time from the end of the submissions until every job had finished, s.
    pub drain_seconds: f64,
    /// Transport errors and unexpected statuses.
    pub errors: Vec<String>,
}

/// The `q` quantile (0..=1) of some values (sorted in place); NaN when there are none.
pub fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((q * v.len() as f64) as usize).min(v.len() - 1)]
}

fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

/// How much load, and how clients behave.
#[derive(Debug, Clone, Copy)]
pub struct Plan {
    pub clients: usize,
    pub per_client: usize,
    /// Retry a submission answered 503 after this pause (`None`: give it up).
    pub retry_503: Option<Duration>,
    /// Bound on the whole run.
    pub deadline: Duration,
}

/// Run the load against the server at `base`: submission `k` posts `spec(k)`.
pub async fn run(
    base: &str,
    plan: Plan,
    spec: impl Fn(usize) -> Value + Send + Sync + 'static,
) -> LoadReport {
    let Plan {
        clients,
        per_client,
        retry_503,
        deadline,
    } = plan;
    let client = reqwest::Client::builder()
        .timeout(deadline)
        .build()
        .expect("http client");
    let report = Arc::new(Mutex::new(LoadReport::default()));
    let spec = Arc::new(spec);
    let done = Arc::new(AtomicBool::new(false));
    let start = Instant::now();
    let mut pollers = Vec::new();
    for p in 0..clients {
        let (client, report, done) = (client.clone(), report.clone(), done.clone());
        let base = base.to_string();
        pollers.push(tokio::spawn(async move {
            let mut k = p;
            while !done.load(Ordering::SeqCst) {
                let id = {
                    let r = report.lock().unwrap();
                    (!r.ids.is_empty()).then(|| r.ids[k % r.ids.len()].clone())
                };
                if let Some(id) = id {
                    let t = Instant::now();
                    let resp = client.get(format!("{base}/api/jobs/{id}")).send().await;
                    let ok = match resp {
                        Ok(r) if r.status() == 200 => r.bytes().await.is_ok(),
                        _ => false,
                    };
                    let mut r = report.lock().unwrap();
                    r.poll_ms.push(ms(t));
                    if !ok {
                        r.errors.push(format!("GET /api/jobs/{id} failed"));
                    }
                    k += clients;
                }
                tokio::time::sleep(POLL_PAUSE).await;
            }
        }));
    }
    let next = Arc::new(AtomicUsize::new(0));
    let total = clients * per_client;
    let mut submitters = Vec::new();
    for _ in 0..clients {
        let (client, report, spec, next) =
            (client.clone(), report.clone(), spec.clone(), next.clone());
        let url = format!("{base}/api/jobs");
        submitters.push(tokio::spawn(async move {
            loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                if k >= total {
                    break;
                }
                while submit(&client, &url, &report, k, &spec(k)).await == 503 {
                    match retry_503 {
                        Some(pause) if start.elapsed() < deadline => {
                            tokio::time::sleep(pause).await
                        }
                        _ => break,
                    }
                }
            }
        }));
    }
    for s in submitters {
        s.await.expect("submitter");
    }
    let submitted = Instant::now();
    done.store(true, Ordering::SeqCst);
    for p in pollers {
        p.await.expect("poller");
    }
    let ids = report.lock().unwrap().ids.clone();
    let finished = drain(&client, base, &ids, start + deadline).await;
    let mut r = Arc::try_unwrap(report)
        .expect("tasks are done")
        .into_inner()
        .unwrap();
    r.submit_seconds = (submitted - start).as_secs_f64();
    r.drain_seconds = submitted.elapsed().as_secs_f64();
    r.finished = finished;
    r
}

/// One submission attempt, recorded in the report; its status (0: no answer).
async fn submit(
    client: &reqwest::Client,
    url: &str,
    report: &Mutex<LoadReport>,
    k: usize,
    spec: &Value,
) -> u16 {
    let t = Instant::now();
    let (status, body) = match client.post(url).json(spec).send().await {
        Ok(r) => (r.status().as_u16(), r.json::<Value>().await.ok()),
        Err(e) => (0, Some(Value::String(e.to_string()))),
    };
    let mut r = report.lock().unwrap();
    r.submit_ms.push(ms(t));
    *r.statuses.entry(status).or_default() += 1;
    match (status, body) {
        (200 | 201, Some(Value::Object(job))) if job["id"].is_string() => {
            r.ids.push(job["id"].as_str().unwrap().to_string())
        }
        (503, _) => {}
        (status, body) => r.errors.push(format!("submission {k}: {status} {body:?}")),
    }
    status
}

/// Poll every job until it has finished (or the deadline): final status → count.
async fn drain(
    client: &reqwest::Client,
    base: &str,
    ids: &[String],
    deadline: Instant,
) -> BTreeMap<String, usize> {
    let mut out = BTreeMap::new();
    for id in ids {
        let status = loop {
            let job: Value = match client.get(format!("{base}/api/jobs/{id}")).send().await {
                Ok(r) => r.json().await.unwrap_or(Value::Null),
                Err(_) => Value::Null,
            };
            let s = job["status"].as_str().unwrap_or("missing").to_string();
            if !matches!(s.as_str(), "queued" | "running") {
                break s;
            }
            if Instant::now() > deadline {
                break "unfinished".to_string();
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        };
        *out.entry(status).or_default() += 1;
    }
    out
}

/// Resident set size of this process in MiB (Linux; `None` elsewhere).
pub fn rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}
