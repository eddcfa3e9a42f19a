//! The service under load (issue 7): 500 submissions of distinct theory specs (computed for
//! real) from 10 and from 50 concurrent clients, a client answered 503 retrying 20 ms later,
//! while as many pollers read `GET /api/jobs/{id}` every 10 ms each. A fresh server on loopback
//! and a temporary database per row; markdown on stdout. `cargo bench --bench service_load`.

use std::time::Duration;

use claydem::service::load::{self, quantile, Plan};
use claydem::service::{self, config::Config};
use serde_json::json;

const SUBMISSIONS: usize = 500;

fn spec(k: usize) -> serde_json::Value {
    json!({
        "model": "theory",
        "name": format!("load {k}"),
        "mixture": { "montmorillonite_fraction": k as f64 / (SUBMISSIONS - 1) as f64 },
        "fluid": { "concentration_mol_per_l": 0.01 },
    })
}

fn main() {
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    println!(
        "| clients | queue | accepted | 503 answers | accepted/s | submit p50 ms | submit p99 ms \
         | GET job requests | GET job p50 ms | GET job p99 ms | drain s | RSS MiB before → after |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|");
    for clients in [10, 50] {
        rt.block_on(async {
            let dir = tempfile::tempdir().expect("temp dir");
            let mut c = Config::new(dir.path().join("claydem.db"));
            c.addr = "127.0.0.1:0".parse().unwrap();
            c.queue_capacity = 64;
            let server = service::serve(c).await.expect("serve");
            let base = format!("http://{}", server.addr());
            let before = load::rss_mib().unwrap_or(f64::NAN);
            let plan = Plan {
                clients,
                per_client: SUBMISSIONS / clients,
                retry_503: Some(Duration::from_millis(20)),
                deadline: Duration::from_secs(300),
            };
            let mut r = load::run(&base, plan, spec).await;
            let after = load::rss_mib().unwrap_or(f64::NAN);
            assert!(r.errors.is_empty(), "{:?}", r.errors);
            println!(
                "| {clients} | 64 | {} | {} | {:.0} | {:.1} | {:.1} | {} | {:.1} | {:.1} | {:.2} | {before:.0} → {after:.0} |",
                r.ids.len(),
                r.statuses.get(&503).copied().unwrap_or(0),
                r.ids.len() as f64 / r.submit_seconds,
                quantile(&mut r.submit_ms, 0.5),
                quantile(&mut r.submit_ms, 0.99),
                r.poll_ms.len(),
                quantile(&mut r.poll_ms, 0.5),
                quantile(&mut r.poll_ms, 0.99),
                r.drain_seconds,
            );
            server.shutdown().await.expect("shutdown");
        });
    }
}
