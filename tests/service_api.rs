//! The HTTP API against a real server on an ephemeral port: submission, events, results, the
//! cache, error statuses, auth, the queue limit, and the OpenAPI document (every response of
//! these tests is validated against it by the harness).

mod service_support;

use std::collections::BTreeSet;

use claydem::service::routes::ROUTES;
use serde_json::{json, Value};
use service_support::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn submit_streams_progress_then_the_result_and_resumes() {
    let t = TestServer::start(|c| c.runner = slow_runner()).await;
    let job = t.submit(&slow_spec(120, 1)).await;
    assert_eq!(job["status"], "queued");
    let id = job["id"].as_str().unwrap().to_string();

    let events = t.events(&id, None, usize::MAX).await;
    let (last, progress) = events.split_last().expect("events");
    assert_eq!(last.event, "result", "final event: {last:?}");
    assert!(progress.len() >= 3, "progress events: {}", progress.len());
    assert!(progress.iter().all(|e| e.event == "progress"));
    let ids: Vec<u64> = events
        .iter()
        .map(|e| e.id.expect("every event has an id"))
        .collect();
    assert!(ids.windows(2).all(|w| w[0] < w[1]), "ids increase: {ids:?}");
    let fractions: Vec<f64> = progress
        .iter()
        .map(|e| e.data["fraction"].as_f64().unwrap())
        .collect();
    assert!(
        fractions.windows(2).all(|w| w[0] <= w[1]),
        "progress increases: {fractions:?}"
    );
    assert!(fractions.last().unwrap() > fractions.first().unwrap());

    let result = t.get("/api/jobs/{id}/result", &[&id]).await;
    assert_eq!(result.status, 200);
    assert_eq!(last.data, result.json, "final event equals the result");
    let done = t.get("/api/jobs/{id}", &[&id]).await.json;
    assert_eq!(done["status"], "succeeded");
    assert_eq!(done["progress"], 1.0);
    assert_eq!(done["result"], result.json);

    // Resuming after a progress event sends only newer events, ending with the result.
    let k = ids[1];
    let resumed = t.events(&id, Some(k), usize::MAX).await;
    assert_eq!(resumed.len(), 1, "{resumed:?}");
    assert_eq!(resumed[0].event, "result");
    assert_eq!(resumed[0].id, ids.last().copied());
    // After the final event there is nothing more.
    assert!(t
        .events(&id, ids.last().copied(), usize::MAX)
        .await
        .is_empty());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn resuming_a_running_job_continues_from_the_last_event() {
    let t = TestServer::start(|c| c.runner = slow_runner()).await;
    let id = t.submit(&slow_spec(200, 2)).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    t.wait_status(&id, "running").await;
    let first = t.events(&id, None, 2).await;
    assert_eq!(first.len(), 2);
    let seen = first[1].id.unwrap();
    let rest = t.events(&id, Some(seen), usize::MAX).await;
    assert!(!rest.is_empty());
    assert!(rest.iter().all(|e| e.id.unwrap() > seen), "{rest:?}");
    assert_eq!(rest.last().unwrap().event, "result");
    let before = first[1].data["fraction"].as_f64().unwrap();
    let after: Vec<f64> = rest
        .iter()
        .filter(|e| e.event == "progress")
        .map(|e| e.data["fraction"].as_f64().unwrap())
        .collect();
    assert!(after.iter().all(|f| *f >= before));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn identical_spec_is_a_cache_hit_and_a_changed_field_is_not() {
    let t = TestServer::start(|_| {}).await;
    let spec = theory_spec(0.3);
    let first = t.post("/api/jobs", &[], &spec).await;
    assert_eq!(first.status, 201);
    let id = first.json["id"].as_str().unwrap().to_string();
    assert_eq!(
        first.header("location"),
        Some(format!("/api/jobs/{id}").as_str())
    );
    t.wait_status(&id, "succeeded").await;

    // The same computation written differently (defaults spelt out, other key order).
    let same = json!({
        "fluid": { "valence": 1, "concentration_mol_per_l": 0.01 },
        "mixture": { "montmorillonite_fraction": 0.3 },
        "van_der_waals": true,
        "model": "theory",
    });
    let hit = t.post("/api/jobs", &[], &same).await;
    assert_eq!(hit.status, 200, "{}", hit.text);
    assert_eq!(hit.json["id"], id);
    assert_eq!(hit.json["status"], "succeeded");
    assert_eq!(
        hit.header("location"),
        Some(format!("/api/jobs/{id}").as_str())
    );
    let jobs = t.get("/api/jobs", &[]).await;
    assert_eq!(jobs.json["total"], 1, "no new job for a cache hit");
    // The finished job's last report is its last stage, done: no "stage 0 of 13" left over.
    let current = &hit.json["current"];
    assert_eq!(current["fraction"], 1.0, "{current}");
    assert_eq!(current["stage"], 12, "{current}");
    assert_eq!(hit.json["stage"], 12);

    let mut other = spec.clone();
    other["fluid"]["concentration_mol_per_l"] = json!(0.02);
    let miss = t.post("/api/jobs", &[], &other).await;
    assert_eq!(miss.status, 201);
    assert_ne!(miss.json["id"], id);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_requests_get_the_documented_statuses() {
    let t = TestServer::start(|c| {
        c.runner = slow_runner();
        c.limits.max_particles = 500;
        c.limits.max_stages = 13;
        c.limits.max_steps_per_stage = 100_000;
    })
    .await;
    let raw = |ct: &'static str, body: &str| Some((ct, body.as_bytes().to_vec()));

    let r = t
        .call_raw("POST", "/api/jobs", &[], raw("", "{}"), &[])
        .await;
    assert_eq!(r.status, 415, "{}", r.text);
    let r = t
        .call_raw("POST", "/api/jobs", &[], raw("text/plain", "{}"), &[])
        .await;
    assert_eq!(r.status, 415);
    let r = t
        .call_raw(
            "POST",
            "/api/jobs",
            &[],
            raw("application/json", "{\"model\":"),
            &[],
        )
        .await;
    assert_eq!(r.status, 400);
    assert!(r.json["error"].as_str().unwrap().contains("malformed JSON"));
    let big = format!("{{\"name\": \"{}\"}}", "x".repeat((1 << 20) + 10));
    let r = t
        .call_raw(
            "POST",
            "/api/jobs",
            &[],
            Some(("application/json", big.into_bytes())),
            &[],
        )
        .await;
    assert_eq!(r.status, 413);

    let r = t
        .post(
            "/api/jobs",
            &[],
            &json!({"mixture": {"montmorillonite_fraction": 1.5}}),
        )
        .await;
    assert_eq!(r.status, 422);
    assert_eq!(r.json["field"], "/mixture/montmorillonite_fraction");
    let r = t
        .post("/api/jobs", &[], &json!({"sample": {"particle": 3}}))
        .await;
    assert_eq!(r.status, 422);
    assert_eq!(r.json["field"], "/sample/particle");
    let r = t.post("/api/jobs", &[], &json!([1, 2])).await;
    assert_eq!(r.status, 422);
    assert_eq!(r.json["field"], "");
    let r = t
        .post("/api/jobs", &[], &json!({"sample": {"particles": 501}}))
        .await;
    assert_eq!(r.status, 422);
    assert_eq!(r.json["limit"], "max_particles");
    assert_eq!(r.json["field"], "/sample/particles");
    let stages: Vec<f64> = (1..=14).map(f64::from).collect();
    let r = t
        .post(
            "/api/jobs",
            &[],
            &json!({"loading": {"stages_kpa": stages, "unloading_kpa": []}}),
        )
        .await;
    assert_eq!(r.status, 422);
    assert_eq!(r.json["limit"], "max_stages");
    // The step budget: over the limit refused wherever a spec is submitted (job, sweep base,
    // prediction), naming the field, the limit and the flag; at the limit accepted.
    let over = json!({"model": "theory", "solver": {"max_steps_per_stage": 100_001}});
    let r = t.post("/api/jobs", &[], &over).await;
    refused_for_limit(&r, "max_steps_per_stage", "/solver/max_steps_per_stage");
    let error = r.json["error"].as_str().unwrap();
    assert!(
        error.contains("solver.max_steps_per_stage = 100001")
            && error.contains("max_steps_per_stage = 100000")
            && error.contains("--max-steps-per-stage"),
        "{error}"
    );
    let r = t
        .post(
            "/api/sweeps",
            &[],
            &json!({"base": over, "montmorillonite_fractions": [0.5]}),
        )
        .await;
    refused_for_limit(
        &r,
        "max_steps_per_stage",
        "/base/solver/max_steps_per_stage",
    );
    let r = t
        .get(
            "/api/predict?montmorillonite_fraction=0.5&particles=50&refine=true&solver.max_steps_per_stage=100001",
            &[],
        )
        .await;
    refused_for_limit(&r, "max_steps_per_stage", "solver.max_steps_per_stage");
    let r = t
        .post(
            "/api/jobs",
            &[],
            &json!({"model": "theory", "solver": {"max_steps_per_stage": 100_000}}),
        )
        .await;
    assert_eq!(r.status, 201, "{}", r.text);

    let nobody = "5b0c7d1e-0000-4000-8000-000000000000";
    for path in [
        "/api/jobs/{id}",
        "/api/jobs/{id}/result",
        "/api/jobs/{id}/curve.csv",
        "/api/jobs/{id}/events",
    ] {
        assert_eq!(t.get(path, &[nobody]).await.status, 404, "{path}");
    }
    assert_eq!(
        t.call("POST", "/api/jobs/{id}/cancel", &[nobody], None, &[])
            .await
            .status,
        404
    );
    assert_eq!(
        t.call("DELETE", "/api/jobs/{id}", &[nobody], None, &[])
            .await
            .status,
        404
    );
    let r = t.get("/api/jobs?status=done", &[]).await;
    assert_eq!(r.status, 422);
    assert_eq!(r.json["field"], "status");
    let r = t.get("/api/jobs?limit=0", &[]).await;
    assert_eq!(r.json["field"], "limit");

    // Not ready: 404 with the reason; a running job cannot be deleted.
    let id = t.submit(&slow_spec(100_000, 3)).await["id"]
        .as_str()
        .unwrap()
        .to_string();
    t.wait_status(&id, "running").await;
    let r = t.get("/api/jobs/{id}/result", &[&id]).await;
    assert_eq!(r.status, 404);
    assert!(r.json["error"].as_str().unwrap().contains("running"));
    assert_eq!(t.get("/api/jobs/{id}/curve.csv", &[&id]).await.status, 404);
    assert_eq!(
        t.call("DELETE", "/api/jobs/{id}", &[&id], None, &[])
            .await
            .status,
        409
    );
    let r = t
        .call("POST", "/api/jobs/{id}/cancel", &[&id], None, &[])
        .await;
    assert_eq!(r.status, 200);
    assert_eq!(
        t.call("POST", "/api/jobs/{id}/cancel", &[&id], None, &[])
            .await
            .status,
        409
    );

    // Unknown routes and methods answer JSON too.
    let r = t
        .client
        .get(format!("{}/api/nothing", t.base))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
    let body: Value = r.json().await.unwrap();
    validate_named(&t.doc, "Error", &body);
    let r = t
        .client
        .put(format!("{}/api/jobs", t.base))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 405);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn full_queue_answers_503_with_retry_after() {
    let t = TestServer::start(|c| {
        c.runner = slow_runner();
        c.workers = 1;
        c.queue_capacity = 2;
    })
    .await;
    let running = t.submit(&slow_spec(100_000, 1)).await;
    let running = running["id"].as_str().unwrap().to_string();
    t.wait_status(&running, "running").await;
    let a = t.submit(&slow_spec(100_000, 2)).await;
    let b = t.submit(&slow_spec(100_000, 3)).await;
    let r = t.post("/api/jobs", &[], &slow_spec(100_000, 4)).await;
    assert_eq!(r.status, 503, "{}", r.text);
    let retry: u64 = r.header("retry-after").unwrap().parse().unwrap();
    assert!(retry >= 1);

    let m = t
        .client
        .get(format!("{}/metrics", t.base))
        .send()
        .await
        .unwrap();
    assert!(m
        .headers()
        .get("content-type")
        .unwrap()
        .to_str()
        .unwrap()
        .starts_with("text/plain"));
    let text = m.text().await.unwrap();
    assert!(text.contains("claydem_queue_depth 2"), "{text}");
    assert!(text.contains("claydem_jobs_running 1"), "{text}");
    let health = t.get("/healthz", &[]).await;
    assert_eq!(health.json["queue_depth"], 2);

    // Cancelling a queued job frees its place at once.
    let r = t
        .call(
            "POST",
            "/api/jobs/{id}/cancel",
            &[a["id"].as_str().unwrap()],
            None,
            &[],
        )
        .await;
    assert_eq!(r.status, 200);
    assert_eq!(r.json["status"], "cancelled");
    assert_eq!(
        t.post("/api/jobs", &[], &slow_spec(100_000, 4))
            .await
            .status,
        201
    );
    for id in [running.as_str(), b["id"].as_str().unwrap()] {
        t.call("POST", "/api/jobs/{id}/cancel", &[id], None, &[])
            .await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_token_guards_every_mutating_route() {
    let t = TestServer::start(|c| c.token = Some("s3cret".into())).await;
    let spec = theory_spec(0.5);
    let no = t
        .call(
            "POST",
            "/api/jobs",
            &[],
            Some(&spec),
            &[("authorization", "")],
        )
        .await;
    assert_eq!(no.status, 401);
    assert_eq!(no.header("www-authenticate"), Some("Bearer"));
    let wrong = t
        .call(
            "POST",
            "/api/jobs",
            &[],
            Some(&spec),
            &[("authorization", "Bearer s3cre7")],
        )
        .await;
    assert_eq!(wrong.status, 401);
    let ok = t.post("/api/jobs", &[], &spec).await;
    assert_eq!(ok.status, 201);
    let id = ok.json["id"].as_str().unwrap().to_string();
    let anon = [("authorization", "")];
    assert_eq!(
        t.call("GET", "/api/jobs/{id}", &[&id], None, &anon)
            .await
            .status,
        200
    );
    t.wait_status(&id, "succeeded").await;
    for (method, path) in [
        ("POST", "/api/jobs/{id}/cancel"),
        ("DELETE", "/api/jobs/{id}"),
    ] {
        assert_eq!(t.call(method, path, &[&id], None, &anon).await.status, 401);
    }
    assert_eq!(
        t.call("DELETE", "/api/jobs/{id}", &[&id], None, &[])
            .await
            .status,
        204
    );
}

#[tokio::test]
async fn a_non_loopback_address_needs_a_token() {
    let dir = tempfile::tempdir().unwrap();
    let mut c = config(&dir);
    c.addr = "0.0.0.0:0".parse().unwrap();
    let err = claydem::service::serve(c)
        .await
        .err()
        .expect("refused without a token");
    assert!(err.to_string().contains("token"), "{err}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn jobs_are_listed_paged_filtered_and_deleted() {
    let t = TestServer::start(|_| {}).await;
    let mut ids = Vec::new();
    for i in 0..5 {
        let j = t.submit(&theory_spec(0.1 * f64::from(i))).await;
        ids.push(j["id"].as_str().unwrap().to_string());
    }
    for id in &ids {
        t.wait_status(id, "succeeded").await;
    }
    let page = t.get("/api/jobs?limit=2", &[]).await.json;
    assert_eq!(page["total"], 5);
    assert_eq!(page["jobs"].as_array().unwrap().len(), 2);
    assert_eq!(page["jobs"][0]["id"], ids[4].as_str(), "newest first");
    assert_eq!(page["next_offset"], 2);
    let last = t.get("/api/jobs?limit=2&offset=4", &[]).await.json;
    assert_eq!(last["jobs"].as_array().unwrap().len(), 1);
    assert_eq!(last["next_offset"], Value::Null);
    let succeeded = t.get("/api/jobs?status=succeeded", &[]).await.json;
    assert_eq!(succeeded["total"], 5);
    let queued = t.get("/api/jobs?status=queued", &[]).await.json;
    assert_eq!(queued["total"], 0);

    let csv = t.get("/api/jobs/{id}/curve.csv", &[&ids[0]]).await;
    assert_eq!(csv.status, 200);
    let result = t.get("/api/jobs/{id}/result", &[&ids[0]]).await.json;
    let lines: Vec<&str> = csv.text.lines().collect();
    assert!(lines[0].starts_with("stage,branch,stress_kpa"));
    assert_eq!(lines.len(), 1 + result["curve"].as_array().unwrap().len());

    let r = t
        .call("DELETE", "/api/jobs/{id}", &[&ids[0]], None, &[])
        .await;
    assert_eq!(r.status, 204);
    assert_eq!(t.get("/api/jobs/{id}", &[&ids[0]]).await.status, 404);
    assert_eq!(t.get("/api/jobs", &[]).await.json["total"], 4);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn service_routes_answer() {
    let t = TestServer::start(|_| {}).await;
    let h = t.get("/healthz", &[]).await;
    assert_eq!(h.status, 200);
    assert_eq!(h.json["status"], "ok");
    assert_eq!(h.json["solver_revision"], claydem::dem::REVISION);
    let doc = t.get("/api/openapi.yaml", &[]).await;
    assert_eq!(doc.status, 200);
    assert_eq!(
        doc.text,
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/api/openapi.yaml")).unwrap()
    );
    let page = t.get("/", &[]).await;
    assert_eq!(page.status, 200);
    assert!(page
        .header("content-type")
        .unwrap()
        .starts_with("text/html"));
    for (file, ct) in [
        ("app.js", "text/javascript"),
        ("style.css", "text/css"),
        ("index.html", "text/html"),
    ] {
        let r = t.get("/static/{path}", &[file]).await;
        assert_eq!(r.status, 200, "{file}");
        assert!(r.header("content-type").unwrap().starts_with(ct), "{file}");
    }
    assert_eq!(t.get("/static/{path}", &["nope.js"]).await.status, 404);
    let m = t.get("/metrics", &[]).await;
    for name in [
        "claydem_queue_depth",
        "claydem_jobs_running",
        "claydem_jobs_finished_total{status=\"succeeded\"}",
        "claydem_solver_segment_steps_per_second",
    ] {
        assert!(m.text.contains(name), "{name} in {}", m.text);
    }
    // A request id is set on every response, and a client's is echoed.
    assert!(h.header("x-request-id").is_some());
    let echoed = t
        .call("GET", "/healthz", &[], None, &[("x-request-id", "abc-123")])
        .await;
    assert_eq!(echoed.header("x-request-id"), Some("abc-123"));
}

/// The router's routes and the document's operations are the same set.
#[test]
fn every_route_is_documented_and_every_documented_route_exists() {
    let doc = openapi();
    let documented: BTreeSet<(String, String)> = doc["paths"]
        .as_object()
        .unwrap()
        .iter()
        .flat_map(|(path, item)| {
            item.as_object()
                .unwrap()
                .keys()
                .filter(|k| ["get", "post", "put", "delete", "patch"].contains(&k.as_str()))
                .map(move |m| (m.clone(), path.clone()))
        })
        .collect();
    let routed: BTreeSet<(String, String)> = ROUTES
        .iter()
        .map(|(m, p)| (m.to_string(), p.replace("{*", "{")))
        .collect();
    assert_eq!(routed, documented);
}

/// Every component schema compiles, and the example specs validate against `JobSpec`.
#[test]
fn the_schemas_compile_and_the_examples_are_specs() {
    let doc = openapi();
    for name in doc["components"]["schemas"].as_object().unwrap().keys() {
        let schema = json!({
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "$ref": format!("#/components/schemas/{name}"),
            "components": doc["components"].clone(),
        });
        jsonschema::options()
            .build(&schema)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/api/examples");
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let spec: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        validate_named(&doc, "JobSpec", &spec);
    }
}

/// An integer written with a zero fractional part (`2.0`) is an integer to JSON Schema and so
/// to the contract: the server accepts it (it answered 422 "expected u32" before) and caches it
/// as the same computation as `2`; a real fraction is still refused naming the field.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn integers_with_a_zero_fractional_part_are_integers() {
    let t = TestServer::start(|_| {}).await;
    let mut spec = theory_spec(0.3);
    spec["fluid"]["valence"] = json!(2);
    spec["sample"] = json!({"particles": 10, "seed": 3});
    let first = t.post("/api/jobs", &[], &spec).await;
    assert_eq!(first.status, 201, "{}", first.text);
    let id = first.json["id"].as_str().unwrap().to_string();
    t.wait_status(&id, "succeeded").await;

    spec["fluid"]["valence"] = json!(2.0);
    spec["sample"] = json!({"particles": 10.0, "seed": 3.0});
    let hit = t.post("/api/jobs", &[], &spec).await;
    assert_eq!(hit.status, 200, "{}", hit.text);
    assert_eq!(hit.json["id"], id);

    spec["fluid"]["valence"] = json!(2.5);
    let r = t.post("/api/jobs", &[], &spec).await;
    assert_eq!(r.status, 422, "{}", r.text);
    assert_eq!(r.json["field"], "/fluid/valence");
}

/// Every request example of the document (schemathesis sends them first) validates against
/// its schema, and the server accepts it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_documented_request_examples_are_valid_and_accepted() {
    let t = TestServer::start(|c| c.runner = slow_runner()).await;
    let mut seen = 0;
    for (path, item) in t.doc["paths"].as_object().unwrap().clone() {
        for (method, op) in item.as_object().unwrap() {
            let Some(media) = op.pointer("/requestBody/content/application~1json") else {
                continue;
            };
            let examples = media["examples"].as_object().cloned().unwrap_or_default();
            for (name, example) in examples {
                let what = format!("{method} {path} example {name}");
                validate(&t.doc, &media["schema"], &example["value"], &what);
                let r = t
                    .call(
                        &method.to_uppercase(),
                        &path,
                        &[],
                        Some(&example["value"]),
                        &[],
                    )
                    .await;
                assert!([200, 201].contains(&r.status), "{what}: {}", r.text);
                seen += 1;
            }
        }
    }
    assert!(seen >= 3, "{seen} examples");
}

/// `r` is a 422 for the server limit `limit`, naming the spec field `field`.
fn refused_for_limit(r: &Resp, limit: &str, field: &str) {
    assert_eq!(r.status, 422, "{}", r.text);
    assert_eq!(r.json["limit"], limit, "{}", r.text);
    assert_eq!(r.json["field"], field, "{}", r.text);
}
