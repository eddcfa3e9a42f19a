//! Shared harness of the service integration tests: a real server on an ephemeral loopback
//! port with a temporary database, a client whose every response is checked against
//! `api/openapi.yaml`, an SSE reader, and a deterministic slow solver for queue mechanics.

#![allow(dead_code)]

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use claydem::dem::{self, JobResult, JobSpec, Model, Progress, RunError};
use claydem::service::{self, Config, Runner, Server};
use futures::StreamExt;
use serde_json::{json, Value};

/// Generous bound on every wait of the tests.
pub const TIMEOUT: Duration = Duration::from_secs(30);

/// The OpenAPI document as JSON.
pub fn openapi() -> Value {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/api/openapi.yaml"))
        .expect("api/openapi.yaml");
    serde_yaml::from_str(&text).expect("openapi.yaml is YAML")
}

/// Validate `instance` against `schema` (which may `$ref` the document's components).
pub fn validate(doc: &Value, schema: &Value, instance: &Value, what: &str) {
    let mut root = schema.clone();
    if let Some(obj) = root.as_object_mut() {
        obj.insert(
            "$schema".into(),
            json!("https://json-schema.org/draft/2020-12/schema"),
        );
        obj.insert("components".into(), doc["components"].clone());
    }
    let validator = jsonschema::options()
        .should_validate_formats(true)
        .build(&root)
        .unwrap_or_else(|e| panic!("schema for {what} does not compile: {e}"));
    let errors: Vec<String> = validator
        .iter_errors(instance)
        .map(|e| format!("{} at {}", e, e.instance_path))
        .collect();
    assert!(
        errors.is_empty(),
        "{what}: body does not match the schema: {errors:#?}\nbody: {instance:#}"
    );
}

/// Whether `instance` matches the named component schema.
pub fn is_valid(doc: &Value, name: &str, instance: &Value) -> bool {
    let mut root = json!({ "$ref": format!("#/components/schemas/{name}") });
    root["$schema"] = json!("https://json-schema.org/draft/2020-12/schema");
    root["components"] = doc["components"].clone();
    jsonschema::options()
        .build(&root)
        .expect("schema compiles")
        .is_valid(instance)
}

/// Validate against a named component schema.
pub fn validate_named(doc: &Value, name: &str, instance: &Value) {
    validate(
        doc,
        &json!({ "$ref": format!("#/components/schemas/{name}") }),
        instance,
        name,
    );
}

/// Follow a `$ref` inside the document.
fn resolve<'a>(doc: &'a Value, v: &'a Value) -> &'a Value {
    match v.get("$ref").and_then(Value::as_str) {
        Some(r) => doc
            .pointer(r.trim_start_matches('#'))
            .unwrap_or_else(|| panic!("dangling $ref {r}")),
        None => v,
    }
}

/// A response, already checked against the document.
#[derive(Debug)]
pub struct Resp {
    pub status: u16,
    pub headers: reqwest::header::HeaderMap,
    pub text: String,
    pub json: Value,
}

impl Resp {
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers.get(name).and_then(|v| v.to_str().ok())
    }
}

/// A server for one test.
pub struct TestServer {
    pub server: Option<Server>,
    pub base: String,
    pub client: reqwest::Client,
    pub doc: Value,
    pub db: PathBuf,
    pub token: Option<String>,
    _dir: Option<tempfile::TempDir>,
}

/// A config on a fresh temporary database and an ephemeral loopback port.
pub fn config(dir: &tempfile::TempDir) -> Config {
    let mut c = Config::new(dir.path().join("claydem.db"));
    c.addr = "127.0.0.1:0".parse().unwrap();
    c.workers = 2;
    c.queue_capacity = 16;
    c
}

impl TestServer {
    pub async fn start(tune: impl FnOnce(&mut Config)) -> TestServer {
        let dir = tempfile::tempdir().expect("temp dir");
        let mut c = config(&dir);
        tune(&mut c);
        let mut t = Self::start_with(c).await;
        t._dir = Some(dir);
        t
    }

    /// Start on an explicit config (the caller keeps its database directory).
    pub async fn start_with(config: Config) -> TestServer {
        let db = config.db.clone();
        let token = config.token.clone();
        let server = service::serve(config).await.expect("server starts");
        let base = format!("http://{}", server.addr());
        TestServer {
            server: Some(server),
            base,
            client: reqwest::Client::builder()
                .timeout(TIMEOUT)
                .build()
                .expect("client"),
            doc: openapi(),
            db,
            token,
            _dir: None,
        }
    }

    /// Stop gracefully (running jobs go back to the queue in the store).
    pub async fn stop(&mut self) {
        if let Some(s) = self.server.take() {
            tokio::time::timeout(TIMEOUT, s.shutdown())
                .await
                .expect("shutdown in time")
                .expect("clean shutdown");
        }
    }

    /// Send a request to `target`: a path of the document with `args` substituted in order for
    /// its `{...}` segments, optionally followed by `?query`; and check the response against the document: the status is
    /// documented for the operation, the content type matches and a JSON body validates.
    pub async fn call(
        &self,
        method: &str,
        target: &str,
        args: &[&str],
        body: Option<&Value>,
        headers: &[(&str, &str)],
    ) -> Resp {
        let body = body.map(|b| ("application/json", b.to_string().into_bytes()));
        self.call_raw(method, target, args, body, headers).await
    }

    /// [`Self::call`] with a raw body and its content type.
    pub async fn call_raw(
        &self,
        method: &str,
        target: &str,
        args: &[&str],
        body: Option<(&str, Vec<u8>)>,
        headers: &[(&str, &str)],
    ) -> Resp {
        let (template, query) = match target.split_once('?') {
            Some((t, q)) => (t, Some(q)),
            None => (target, None),
        };
        let mut path = template.to_string();
        for a in args {
            let start = path.find('{').expect("a placeholder per argument");
            let end = path[start..].find('}').expect("closing brace") + start;
            path.replace_range(start..=end, a);
        }
        let url = match query {
            Some(q) => format!("{}{path}?{q}", self.base),
            None => format!("{}{path}", self.base),
        };
        let m = reqwest::Method::from_bytes(method.as_bytes()).unwrap();
        let mut req = self.client.request(m, url);
        if let Some((content_type, bytes)) = body {
            if !content_type.is_empty() {
                req = req.header("content-type", content_type);
            }
            req = req.body(bytes);
        }
        if let (Some(t), false) = (
            &self.token,
            headers.iter().any(|(k, _)| *k == "authorization"),
        ) {
            req = req.header("authorization", format!("Bearer {t}"));
        }
        for (k, v) in headers {
            req = req.header(*k, *v);
        }
        let resp = req.send().await.expect("request sent");
        let status = resp.status().as_u16();
        let headers = resp.headers().clone();
        let text = resp.text().await.expect("body read");
        let json = serde_json::from_str(&text).unwrap_or(Value::Null);
        let r = Resp {
            status,
            headers,
            text,
            json,
        };
        self.check(method, template, &r);
        r
    }

    pub async fn get(&self, target: &str, args: &[&str]) -> Resp {
        self.call("GET", target, args, None, &[]).await
    }

    pub async fn post(&self, target: &str, args: &[&str], body: &Value) -> Resp {
        self.call("POST", target, args, Some(body), &[]).await
    }

    /// Check a response against the operation's documented responses.
    pub fn check(&self, method: &str, template: &str, r: &Resp) {
        let doc = &self.doc;
        let op = doc["paths"][template]
            .get(method.to_lowercase())
            .unwrap_or_else(|| panic!("{method} {template} is not in api/openapi.yaml"));
        let what = format!("{method} {template} → {}", r.status);
        let response = op["responses"]
            .get(r.status.to_string())
            .unwrap_or_else(|| panic!("{what}: status not documented; body {}", r.text));
        let response = resolve(doc, response);
        let Some(content) = response.get("content").and_then(Value::as_object) else {
            assert!(r.text.is_empty(), "{what}: undocumented body {}", r.text);
            return;
        };
        let ct = r.header("content-type").unwrap_or("").to_string();
        let essence = ct.split(';').next().unwrap_or("").trim().to_string();
        let media = content
            .get(&essence)
            .or_else(|| content.get("*/*"))
            .unwrap_or_else(|| panic!("{what}: content type {ct:?} not documented"));
        if essence == "application/json" {
            assert!(
                !r.json.is_null() || r.text.trim() == "null",
                "{what}: invalid JSON {}",
                r.text
            );
            validate(doc, &media["schema"], &r.json, &what);
            assert_finite(&r.json, &what);
        }
    }

    /// Submit a spec; expects 201 (new job) or 200 (cache hit) and returns the job.
    pub async fn submit(&self, spec: &Value) -> Value {
        let r = self.post("/api/jobs", &[], spec).await;
        assert!(
            r.status == 201 || r.status == 200,
            "submit: {} {}",
            r.status,
            r.text
        );
        r.json
    }

    /// Poll the job until `pred` holds (bounded by [`TIMEOUT`]).
    pub async fn wait_job(&self, id: &str, pred: impl Fn(&Value) -> bool) -> Value {
        let deadline = Instant::now() + TIMEOUT;
        loop {
            let j = self.get("/api/jobs/{id}", &[id]).await;
            assert_eq!(j.status, 200, "{}", j.text);
            if pred(&j.json) {
                return j.json;
            }
            assert!(
                Instant::now() < deadline,
                "job {id} never reached the state; last {:#}",
                j.json
            );
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    }

    pub async fn wait_status(&self, id: &str, status: &str) -> Value {
        self.wait_job(id, |j| j["status"] == status).await
    }

    /// Read a job's event stream to its end (or `max` events).
    pub async fn events(&self, id: &str, last_event_id: Option<u64>, max: usize) -> Vec<Sse> {
        self.stream("jobs", id, last_event_id, max).await
    }

    /// Read a sweep's event stream to its end (or `max` events).
    pub async fn sweep_events(&self, id: &str, last_event_id: Option<u64>, max: usize) -> Vec<Sse> {
        self.stream("sweeps", id, last_event_id, max).await
    }

    async fn stream(
        &self,
        kind: &str,
        id: &str,
        last_event_id: Option<u64>,
        max: usize,
    ) -> Vec<Sse> {
        let mut req = self
            .client
            .get(format!("{}/api/{kind}/{id}/events", self.base))
            .header("accept", "text/event-stream");
        if let Some(l) = last_event_id {
            req = req.header("last-event-id", l.to_string());
        }
        let resp = req.send().await.expect("events request");
        assert_eq!(resp.status(), 200);
        assert!(resp
            .headers()
            .get("content-type")
            .and_then(|v| v.to_str().ok())
            .unwrap_or("")
            .starts_with("text/event-stream"));
        let mut stream = resp.bytes_stream();
        let mut buf = String::new();
        let mut out = Vec::new();
        let deadline = Instant::now() + TIMEOUT;
        while out.len() < max {
            let left = deadline.saturating_duration_since(Instant::now());
            let chunk = match tokio::time::timeout(left, stream.next()).await {
                Err(_) => panic!("event stream of {id} stalled"),
                Ok(None) => break,
                Ok(Some(c)) => c.expect("stream chunk"),
            };
            buf.push_str(&String::from_utf8_lossy(&chunk));
            while let Some(end) = buf.find("\n\n") {
                let block: String = buf.drain(..end + 2).collect();
                if let Some(e) = Sse::parse(&block) {
                    self.check_event(kind, &e);
                    out.push(e);
                    if out.len() >= max {
                        break;
                    }
                }
            }
        }
        out
    }

    /// Check the data of an event against its documented schema.
    pub fn check_event(&self, kind: &str, e: &Sse) {
        let schema = match (kind, e.event.as_str()) {
            ("jobs", "progress") => "ProgressEvent",
            ("jobs", "result") => "JobResult",
            ("jobs", "error") => "ErrorEvent",
            ("sweeps", "progress") => "SweepProgressEvent",
            ("sweeps", "result") => "Sweep",
            (_, other) => panic!("undocumented {kind} event {other:?}"),
        };
        validate_named(&self.doc, schema, &e.data);
        assert_finite(&e.data, schema);
    }
}

/// One server-sent event.
#[derive(Debug, Clone)]
pub struct Sse {
    pub event: String,
    pub id: Option<u64>,
    pub data: Value,
}

impl Sse {
    fn parse(block: &str) -> Option<Sse> {
        let mut event = "message".to_string();
        let mut id = None;
        let mut data = String::new();
        for line in block.lines() {
            if let Some(v) = line.strip_prefix("event:") {
                event = v.trim().to_string();
            } else if let Some(v) = line.strip_prefix("id:") {
                id = v.trim().parse().ok();
            } else if let Some(v) = line.strip_prefix("data:") {
                data.push_str(v.strip_prefix(' ').unwrap_or(v));
            }
        }
        if data.is_empty() {
            return None;
        }
        Some(Sse {
            event,
            id,
            data: serde_json::from_str(&data).expect("event data is JSON"),
        })
    }
}

/// No NaN sneaks in as null where a number is expected (serde_json writes NaN as null, so
/// the schema check catches that); this checks the numbers present are finite.
pub fn assert_finite(v: &Value, what: &str) {
    match v {
        Value::Number(n) => assert!(
            n.as_f64().is_some_and(f64::is_finite),
            "{what}: non-finite number"
        ),
        Value::Array(a) => a.iter().for_each(|x| assert_finite(x, what)),
        Value::Object(o) => o.values().for_each(|x| assert_finite(x, what)),
        _ => {}
    }
}

/// A deterministic stand-in for the DEM model: runs `solver.max_steps_per_stage` ticks of
/// 5 ms over the stages, reporting progress and honouring cancel, then answers with the
/// theory curve; a spec named "panic" panics. The theory model runs for real.
pub fn slow_runner() -> Runner {
    Arc::new(
        |spec: &JobSpec,
         progress: &mut (dyn FnMut(&Progress) + Send),
         cancel: &AtomicBool,
         _resume: Option<&dem::Checkpoint>,
         _checkpoint: &mut (dyn FnMut(&dem::Checkpoint) + Send)|
         -> Result<JobResult, RunError> {
            if spec.model == Model::Theory {
                return dem::run(spec, progress, cancel);
            }
            if spec.name == "panic" {
                panic!("deliberate test panic");
            }
            let stages = spec.loading.stages_kpa.len() + spec.loading.unloading_kpa.len();
            let ticks = spec.solver.max_steps_per_stage.max(1);
            for i in 0..ticks {
                if cancel.load(Ordering::SeqCst) {
                    return Err(RunError::Cancelled);
                }
                let fraction = i as f64 / ticks as f64;
                progress(&Progress {
                    stage: ((fraction * stages as f64) as usize).min(stages - 1),
                    stages,
                    step: i,
                    void_ratio: 2.0 - fraction,
                    unbalanced_ratio: 1e-3,
                    fraction,
                });
                std::thread::sleep(Duration::from_millis(5));
            }
            let mut r = dem::theory::run(spec);
            r.model = Model::Dem;
            if spec.sample.seed == UNCONVERGED_SEED {
                for p in &mut r.curve {
                    p.converged = false;
                    p.reason = Some("the stand-in runner's step budget".into());
                }
                (r.cc, r.cs) = dem::theory::indices_of(&r.curve);
            }
            r.segment_steps = ticks * spec.sample.particles as u64;
            Ok(r)
        },
    )
}

/// The seed for which [`slow_runner`] ends every stage unconverged, so Cc and Cs are estimates.
pub const UNCONVERGED_SEED: u64 = 2;

/// A stand-in DEM spec that runs about `ticks × 5 ms`.
pub fn slow_spec(ticks: u64, seed: u64) -> Value {
    json!({
        "model": "dem",
        "name": format!("slow {ticks}"),
        "sample": { "particles": 50, "seed": seed },
        "solver": { "max_steps_per_stage": ticks },
    })
}

pub fn theory_spec(fraction: f64) -> Value {
    json!({
        "model": "theory",
        "mixture": { "montmorillonite_fraction": fraction },
        "fluid": { "concentration_mol_per_l": 0.01 },
    })
}

/// A real DEM spec small enough to finish in about a second: 10 plates, three stages, a
/// step budget that ends each stage early.
pub fn tiny_dem_spec(seed: u64) -> Value {
    json!({
        "model": "dem",
        "sample": { "particles": 10, "seed": seed },
        "loading": { "stages_kpa": [10, 100], "unloading_kpa": [50] },
        "solver": { "max_steps_per_stage": 3000 },
    })
}

/// A real DEM spec that runs for minutes (to be cancelled).
pub fn long_dem_spec() -> Value {
    json!({
        "model": "dem",
        "sample": { "particles": 20 },
        "loading": { "stages_kpa": [10, 100], "unloading_kpa": [50] },
    })
}
