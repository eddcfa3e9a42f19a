//! Job lifecycle against a real server: cancelling a running job, panics, and restarts on the
//! same database (graceful, and after an unclean stop).

mod service_support;

use std::time::{Duration, Instant};

use claydem::service::job::Status;
use claydem::service::store::Store;
use serde_json::Value;
use service_support::*;

fn id_of(job: &Value) -> String {
    job["id"].as_str().expect("job id").to_string()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cancelling_a_running_dem_job_takes_effect_within_a_second_and_frees_the_pool() {
    let t = TestServer::start(|c| c.workers = 1).await;
    let id = id_of(&t.submit(&long_dem_spec()).await);
    t.wait_job(&id, |j| {
        j["status"] == "running" && j["progress"].as_f64().unwrap() > 0.0
    })
    .await;
    let waiting = id_of(&t.submit(&theory_spec(0.4)).await);

    let r = t
        .call("POST", "/api/jobs/{id}/cancel", &[&id], None, &[])
        .await;
    let answered = Instant::now();
    assert!(r.status == 200 || r.status == 202, "{}", r.text);
    let job = t.wait_status(&id, "cancelled").await;
    let latency = answered.elapsed();
    assert!(latency < Duration::from_secs(1), "cancel took {latency:?}");
    assert_eq!(job["error"], "cancelled");
    assert_eq!(t.get("/api/jobs/{id}/result", &[&id]).await.status, 404);

    // The single worker is free: the job queued behind runs to completion.
    t.wait_status(&waiting, "succeeded").await;
    let fin = t.events(&id, None, usize::MAX).await;
    assert_eq!(fin.len(), 1);
    assert_eq!(fin[0].event, "error");
    assert_eq!(fin[0].data["status"], "cancelled");
    let m = t.get("/metrics", &[]).await.text;
    assert!(
        m.contains("claydem_jobs_finished_total{status=\"cancelled\"} 1"),
        "{m}"
    );
    assert!(m.contains("claydem_jobs_running 0"), "{m}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_dem_job_streams_progress_and_its_result_matches() {
    let t = TestServer::start(|_| {}).await;
    let id = id_of(&t.submit(&tiny_dem_spec(3)).await);
    let events = t.events(&id, None, usize::MAX).await;
    let (last, progress) = events.split_last().unwrap();
    assert_eq!(last.event, "result", "{last:?}");
    assert!(progress.len() >= 2, "{progress:?}");
    let fractions: Vec<f64> = progress
        .iter()
        .map(|e| e.data["fraction"].as_f64().unwrap())
        .collect();
    assert!(fractions.windows(2).all(|w| w[0] <= w[1]), "{fractions:?}");
    let result = t.get("/api/jobs/{id}/result", &[&id]).await;
    assert_eq!(result.json, last.data);
    assert_eq!(result.json["model"], "dem");
    assert_eq!(result.json["curve"].as_array().unwrap().len(), 3);
    let m = t.get("/metrics", &[]).await.text;
    let rate: f64 = m
        .lines()
        .find_map(|l| l.strip_prefix("claydem_solver_segment_steps_per_second "))
        .unwrap()
        .parse()
        .unwrap();
    assert!(rate > 0.0, "{m}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_panicking_job_fails_with_a_reason_and_the_server_goes_on() {
    let t = TestServer::start(|c| c.runner = slow_runner()).await;
    let mut spec = slow_spec(1, 1);
    spec["name"] = "panic".into();
    let id = id_of(&t.submit(&spec).await);
    let job = t.wait_status(&id, "failed").await;
    assert!(
        job["error"].as_str().unwrap().contains("panicked"),
        "{job:#}"
    );
    let events = t.events(&id, None, usize::MAX).await;
    assert_eq!(events.last().unwrap().event, "error");
    let ok = id_of(&t.submit(&theory_spec(0.2)).await);
    t.wait_status(&ok, "succeeded").await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_restart_keeps_results_and_reruns_the_job_that_was_running() {
    let dir = tempfile::tempdir().unwrap();
    let make = || {
        let mut c = config(&dir);
        c.runner = slow_runner();
        c.workers = 1;
        c
    };
    let mut a = TestServer::start_with(make()).await;
    let done = id_of(&a.submit(&theory_spec(0.6)).await);
    a.wait_status(&done, "succeeded").await;
    let result = a.get("/api/jobs/{id}/result", &[&done]).await.json;
    let running = id_of(&a.submit(&slow_spec(300, 1)).await);
    let queued = id_of(&a.submit(&theory_spec(0.7)).await);
    a.wait_job(&running, |j| {
        j["status"] == "running" && j["progress"].as_f64().unwrap() > 0.0
    })
    .await;
    let seen = a.events(&running, None, 2).await;
    let last_id = seen.last().unwrap().id.unwrap();
    a.stop().await;

    let b = TestServer::start_with(make()).await;
    assert_eq!(b.get("/api/jobs/{id}/result", &[&done]).await.json, result);
    // Event ids keep increasing across the restart: resuming sees the rerun, then the result.
    let rest = b.events(&running, Some(last_id), usize::MAX).await;
    assert!(rest.iter().all(|e| e.id.unwrap() > last_id), "{rest:?}");
    assert_eq!(rest.last().unwrap().event, "result");
    let job = b.wait_status(&running, "succeeded").await;
    assert_eq!(job["attempts"], 2);
    b.wait_status(&queued, "succeeded").await;
    // A cache hit still works on the reopened store.
    let hit = b.post("/api/jobs", &[], &theory_spec(0.6)).await;
    assert_eq!(hit.status, 200);
    assert_eq!(hit.json["id"], done.as_str());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn after_an_unclean_stop_running_jobs_are_requeued_or_failed_as_interrupted() {
    let dir = tempfile::tempdir().unwrap();
    let make = || {
        let mut c = config(&dir);
        c.runner = slow_runner();
        c
    };
    let mut a = TestServer::start_with(make()).await;
    let resumable = id_of(&a.submit(&slow_spec(20, 1)).await);
    let doomed = id_of(&a.submit(&slow_spec(20, 2)).await);
    a.wait_status(&resumable, "succeeded").await;
    a.wait_status(&doomed, "succeeded").await;
    a.stop().await;

    // What a crash leaves behind: rows still `running`; one of them already interrupted
    // twice before.
    let store = Store::open(&a.db).unwrap();
    store.set_status(&resumable, Status::Running).unwrap();
    store.set_status(&doomed, Status::Running).unwrap();
    let conn = rusqlite::Connection::open(&a.db).unwrap();
    conn.execute(
        "UPDATE jobs SET interruptions = 2, result = NULL WHERE id = ?1",
        [&doomed],
    )
    .unwrap();
    drop(conn);
    drop(store);

    let b = TestServer::start_with(make()).await;
    let job = b.wait_status(&resumable, "succeeded").await;
    assert_eq!(job["attempts"], 2);
    let failed = b.wait_status(&doomed, "failed").await;
    assert!(
        failed["error"].as_str().unwrap().starts_with("interrupted"),
        "{failed:#}"
    );
    let fin = b.events(&doomed, None, usize::MAX).await;
    assert_eq!(fin.last().unwrap().event, "error");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn no_more_jobs_run_at_once_than_workers_even_with_parallel_solvers() {
    let t = TestServer::start(|c| {
        c.workers = 2;
        c.job_threads = Some(2);
    })
    .await;
    let mut ids = Vec::new();
    for seed in 0..6 {
        ids.push(id_of(&t.submit(&tiny_dem_spec(seed)).await));
    }
    let deadline = Instant::now() + TIMEOUT;
    loop {
        let h = t.get("/healthz", &[]).await.json;
        assert!(h["running"].as_u64().unwrap() <= 2, "{h}");
        let jobs = t.get("/api/jobs?status=succeeded", &[]).await.json;
        if jobs["total"] == 6 {
            break;
        }
        assert!(Instant::now() < deadline, "jobs did not all finish: {jobs}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}
