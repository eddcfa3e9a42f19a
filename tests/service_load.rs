//! Load: 500 submissions from 50 concurrent clients (distinct theory specs, computed for real)
//! into a queue of 64, a client answered 503 retrying 20 ms later, while 50 pollers read jobs.
//! Every answer is 201, 200 or 503; every submission is accepted in the end and no job is lost
//! or duplicated; memory stays bounded. Latencies are printed, not asserted (speed is measured by
//! `cargo bench --bench service_load`).

mod service_support;

use std::time::Duration;

use claydem::service::load::{self, quantile, Plan};
use service_support::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn five_hundred_submissions_from_fifty_clients_lose_and_duplicate_nothing() {
    let t = TestServer::start(|c| c.queue_capacity = 64).await;
    let before = load::rss_mib().expect("VmRSS in /proc/self/status");
    let spec = |k: usize| {
        let mut s = theory_spec(k as f64 / 499.0);
        s["name"] = format!("load {k}").into();
        s
    };
    let plan = Plan {
        clients: 50,
        per_client: 10,
        retry_503: Some(Duration::from_millis(20)),
        deadline: Duration::from_secs(120),
    };
    let mut r = load::run(&t.base, plan, spec).await;
    let after = load::rss_mib().unwrap();

    assert!(
        r.errors.is_empty(),
        "{:#?}",
        &r.errors[..r.errors.len().min(10)]
    );
    assert!(
        r.statuses.keys().all(|s| [200, 201, 503].contains(s)),
        "{:?}",
        r.statuses
    );
    assert_eq!(
        r.ids.len(),
        500,
        "every submission accepted in the end: {:?}",
        r.statuses
    );
    let mut unique = r.ids.clone();
    unique.sort();
    unique.dedup();
    assert_eq!(unique.len(), r.ids.len(), "an id was returned twice");
    assert_eq!(
        r.finished.get("succeeded").copied().unwrap_or(0),
        r.ids.len(),
        "every accepted job finishes: {:?}",
        r.finished
    );
    let listed = t.get("/api/jobs?limit=1", &[]).await.json;
    assert_eq!(
        listed["total"],
        r.ids.len() as u64,
        "the store holds exactly the accepted jobs"
    );
    let one = t.get("/api/jobs/{id}", &[&r.ids[0]]).await;
    assert_eq!(one.json["status"], "succeeded");
    // Generous: the jobs, their results and the server's buffers are a few MiB.
    assert!(
        after - before < 256.0,
        "RSS grew from {before:.0} to {after:.0} MiB"
    );

    eprintln!(
        "load: answers {:?} in {:.2} s ({:.0} submissions/s), drained in {:.2} s; submit p50 {:.1} ms \
         p99 {:.1} ms; GET /api/jobs/{{id}} ({} requests) p50 {:.1} ms p99 {:.1} ms; \
         RSS {before:.0} → {after:.0} MiB",
        r.statuses,
        r.submit_seconds,
        r.ids.len() as f64 / r.submit_seconds,
        r.drain_seconds,
        quantile(&mut r.submit_ms, 0.5),
        quantile(&mut r.submit_ms, 0.99),
        r.poll_ms.len(),
        quantile(&mut r.poll_ms, 0.5),
        quantile(&mut r.poll_ms, 0.99),
    );
}
