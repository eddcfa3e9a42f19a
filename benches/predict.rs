//! Latency of `GET /api/predict` with 10 000 finished jobs in the store (issue 6): median and
//! p99 over 500 requests against the real server on loopback. `cargo bench --bench predict`.

use std::time::Instant;

use claydem::dem::spec::{JobSpec, Model};
use claydem::service::{
    self, config::Config, job::JobRecord, stats::Index, store::Outcome, store::Store,
};

const JOBS: usize = 10_000;
const REQUESTS: usize = 500;

fn seed_store(path: &std::path::Path) {
    let store = Store::open(path).expect("open store");
    for k in 0..JOBS {
        let mut spec = JobSpec {
            model: Model::Dem,
            ..JobSpec::default()
        };
        // 100 families (concentrations) × 20 fractions × 5 seeds.
        spec.fluid.concentration_mol_per_l = 1e-4 * (1.0 + (k / 100) as f64 % 100.0);
        spec.mixture.montmorillonite_fraction = (k % 20) as f64 / 19.0;
        spec.sample.seed = (k % 5) as u64;
        let job = JobRecord::new(&spec, None, 0);
        store.insert(&job).expect("insert");
        let cc = 0.1 + spec.mixture.montmorillonite_fraction;
        store
            .finish(
                &job.id,
                &Outcome {
                    status: service::job::Status::Succeeded,
                    result: Some("{}".into()),
                    error: None,
                    cc: Some(Index {
                        value: cc,
                        estimate: k % 2 == 0,
                    }),
                    cs: Some(Index {
                        value: 0.1 * cc,
                        estimate: false,
                    }),
                    event_seq: 1,
                    finished_ms: 1,
                },
            )
            .expect("finish");
    }
}

fn main() {
    let dir = tempfile::tempdir().expect("temp dir");
    let db = dir.path().join("claydem.db");
    let t0 = Instant::now();
    seed_store(&db);
    eprintln!("stored {JOBS} jobs in {:.1} s", t0.elapsed().as_secs_f64());
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    rt.block_on(async {
        let mut c = Config::new(&db);
        c.addr = "127.0.0.1:0".parse().unwrap();
        let server = service::serve(c).await.expect("serve");
        let base = format!("http://{}", server.addr());
        let client = reqwest::Client::new();
        let mut lat = Vec::with_capacity(REQUESTS);
        for k in 0..REQUESTS {
            let conc = 1e-4 * (1.0 + (k % 100) as f64);
            let frac = (k % 37) as f64 / 36.0;
            let url = format!(
                "{base}/api/predict?montmorillonite_fraction={frac}&concentration_mol_per_l={conc}"
            );
            let t = Instant::now();
            let r = client.get(&url).send().await.expect("request");
            assert!(r.status().is_success(), "{}", r.status());
            let _ = r.bytes().await.expect("body");
            lat.push(t.elapsed().as_secs_f64() * 1e3);
        }
        lat.sort_by(|a, b| a.partial_cmp(b).unwrap());
        println!(
            "GET /api/predict with {JOBS} stored jobs, {REQUESTS} requests: median {:.2} ms, p99 {:.2} ms, max {:.2} ms",
            lat[REQUESTS / 2],
            lat[REQUESTS * 99 / 100],
            lat[REQUESTS - 1]
        );
        server.shutdown().await.expect("shutdown");
    });
}
