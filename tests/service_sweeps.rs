//! Sweeps and predictions against a real server (with the deterministic stand-in solver,
//! whose "DEM" indices are the theory's, so the expected numbers are known).

mod service_support;

use std::time::{Duration, Instant};

use serde_json::{json, Value};
use service_support::*;

fn approx(a: &Value, b: &Value) -> bool {
    (a.as_f64().unwrap() - b.as_f64().unwrap()).abs() < 1e-9
}

async fn finished_sweep(t: &TestServer) -> (String, Value) {
    let body = json!({
        "base": slow_spec(1, 1),
        "montmorillonite_fractions": [0.0, 0.5, 1.0],
        "seeds": 2,
    });
    let r = t.post("/api/sweeps", &[], &body).await;
    assert_eq!(r.status, 201, "{}", r.text);
    let id = r.json["id"].as_str().unwrap().to_string();
    assert_eq!(
        r.header("location"),
        Some(format!("/api/sweeps/{id}").as_str())
    );
    assert_eq!(r.json["runs"]["total"], 6);
    let events = t.sweep_events(&id, None, usize::MAX).await;
    let last = events.last().unwrap();
    assert_eq!(last.event, "result");
    let ids: Vec<u64> = events.iter().map(|e| e.id.unwrap()).collect();
    assert!(ids.windows(2).all(|w| w[0] < w[1]), "{ids:?}");
    let sweep = t.get("/api/sweeps/{id}", &[&id]).await.json;
    assert_eq!(sweep, last.data);
    (id, sweep)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_sweep_tabulates_mean_and_spread_per_fraction_beside_the_theory() {
    let t = TestServer::start(|c| c.runner = slow_runner()).await;
    let (id, sweep) = finished_sweep(&t).await;
    assert_eq!(sweep["status"], "finished");
    assert_eq!(sweep["progress"], 1.0);
    assert_eq!(sweep["runs"]["succeeded"], 6);
    let table = sweep["table"].as_array().unwrap();
    assert_eq!(table.len(), 3);
    for row in table {
        assert_eq!(row["runs"], 2);
        assert_eq!(row["cc"]["n"], 2);
        // Seeds 1 and 2: the stand-in runner ends every stage of seed 2 unconverged.
        assert_eq!(row["cc"]["estimates"], 1, "{row}");
        assert_eq!(row["cs"]["estimates"], 1, "{row}");
        assert_eq!(row["cc"]["std"], 0.0);
        assert!(approx(&row["cc"]["mean"], &row["theory"]["cc"]), "{row}");
        assert!(approx(&row["cs"]["mean"], &row["theory"]["cs"]), "{row}");
    }
    for job in sweep["jobs"].as_array().unwrap() {
        let flagged = job["seed"] == UNCONVERGED_SEED;
        assert_eq!(job["cc_estimate"], flagged, "{job}");
        assert_eq!(job["cs_estimate"], flagged, "{job}");
    }
    let csv = t.get("/api/sweeps/{id}/table.csv", &[&id]).await;
    assert_eq!(csv.status, 200);
    let lines: Vec<&str> = csv.text.lines().collect();
    assert_eq!(lines.len(), 4);
    assert!(lines[0].starts_with("montmorillonite_fraction,runs,cc_mean"));
    assert!(lines[1].starts_with("0,2,"));
    let header: Vec<&str> = lines[0].split(',').collect();
    let cells: Vec<&str> = lines[1].split(',').collect();
    for col in ["cc_estimates", "cs_estimates"] {
        let at = header.iter().position(|h| *h == col).unwrap();
        assert_eq!(cells[at], "1", "{col} of {}", lines[1]);
    }

    // The same sweep again reuses every finished run.
    let again = t
        .post(
            "/api/sweeps",
            &[],
            &json!({"base": slow_spec(1, 1), "montmorillonite_fractions": [0.0, 0.5, 1.0], "seeds": 2}),
        )
        .await;
    assert_eq!(again.status, 201);
    assert_eq!(again.json["status"], "finished");
    assert_eq!(t.get("/api/jobs", &[]).await.json["total"], 6);
    // Resuming after the final event gives nothing more.
    let last = t.sweep_events(&id, None, usize::MAX).await;
    let final_id = last.last().unwrap().id;
    assert!(t.sweep_events(&id, final_id, usize::MAX).await.is_empty());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn predictions_come_from_runs_interpolation_or_theory() {
    let t = TestServer::start(|c| c.runner = slow_runner()).await;
    let (_, sweep) = finished_sweep(&t).await;
    let family = "particles=50&solver.max_steps_per_stage=1";

    let p = t
        .get(
            &format!("/api/predict?montmorillonite_fraction=0.5&{family}"),
            &[],
        )
        .await;
    assert_eq!(p.status, 200, "{}", p.text);
    assert_eq!(p.json["source"], "dem");
    assert_eq!(p.json["runs"], 2);
    assert_eq!(p.json["spread"]["cc"], 0.0);
    assert_eq!(
        p.json["estimates"],
        json!({"cc": 1, "cs": 1}),
        "seed 2 is an estimate"
    );
    assert!(approx(&p.json["cc"], &sweep["table"][1]["cc"]["mean"]));
    let notes = |p: &Value| p["notes"].as_array().unwrap().clone();
    let dem_notes = notes(&p.json);
    assert_eq!(
        dem_notes.len(),
        2,
        "the estimate and the size: {dem_notes:?}"
    );
    assert!(dem_notes[0].as_str().unwrap().contains("1 (Cc) and 1 (Cs)"));
    assert!(dem_notes[1].as_str().unwrap().contains("50 plates"));

    let p = t
        .get(
            &format!("/api/predict?montmorillonite_fraction=0.25&{family}"),
            &[],
        )
        .await;
    assert_eq!(p.json["source"], "interpolated", "{}", p.text);
    assert_eq!(p.json["runs"], 4);
    assert_eq!(p.json["estimates"], json!({"cc": 2, "cs": 2}));
    let (a, b) = (
        sweep["table"][0]["cc"]["mean"].as_f64().unwrap(),
        sweep["table"][1]["cc"]["mean"].as_f64().unwrap(),
    );
    let cc = p.json["cc"].as_f64().unwrap();
    assert!(cc >= a.min(b) && cc <= a.max(b), "{cc} between {a} and {b}");
    assert!(notes(&p.json)[0].as_str().unwrap().contains("interpolated"));

    let p = t
        .get(
            &format!(
                "/api/predict?montmorillonite_fraction=0.25&concentration_mol_per_l=0.02&{family}"
            ),
            &[],
        )
        .await;
    assert_eq!(p.json["source"], "theory");
    assert_eq!(p.json["runs"], 0);
    assert_eq!(p.json["estimates"], Value::Null);
    assert_eq!(p.json["cc"], p.json["theory"]["cc"]);
    let theory_notes = notes(&p.json);
    assert_eq!(theory_notes.len(), 1, "{theory_notes:?}");
    assert!(theory_notes[0]
        .as_str()
        .unwrap()
        .contains("its Cs equals its Cc"));

    for (query, field) in [
        ("montmorillonite_fraction=2", "montmorillonite_fraction"),
        ("montmorillonite_fraction=0.5&valence=7", "valence"),
        ("montmorillonite_fraction=0.5&colour=red", "colour"),
        ("concentration_mol_per_l=0.1", "montmorillonite_fraction"),
        ("montmorillonite_fraction=0.5&refine=maybe", "refine"),
        ("montmorillonite_fraction=0.5&particles=100000", "particles"),
    ] {
        let r = t.get(&format!("/api/predict?{query}"), &[]).await;
        assert_eq!(r.status, 422, "{query}: {}", r.text);
        assert_eq!(r.json["field"], field, "{query}");
    }

    // refine queues the missing DEM run; once it is done the answer is the DEM one.
    let q = format!("/api/predict?montmorillonite_fraction=0.25&{family}&refine=true");
    let r = t.get(&q, &[]).await;
    let jobs = r.json["jobs"].as_array().unwrap().clone();
    assert_eq!(jobs.len(), 1, "{}", r.text);
    t.wait_status(jobs[0].as_str().unwrap(), "succeeded").await;
    let r = t.get(&q, &[]).await;
    assert_eq!(r.json["source"], "dem");
    assert!(r.json["jobs"].as_array().unwrap().is_empty());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_sweeps_get_422_naming_the_field() {
    let t = TestServer::start(|c| c.runner = slow_runner()).await;
    for (body, field) in [
        (
            json!({"montmorillonite_fractions": [0.1, 1.2]}),
            "/montmorillonite_fractions/1",
        ),
        (
            json!({"montmorillonite_fractions": [0.1, 0.1]}),
            "/montmorillonite_fractions/1",
        ),
        (
            json!({"montmorillonite_fractions": []}),
            "/montmorillonite_fractions",
        ),
        (json!({"seeds": 2}), "/montmorillonite_fractions"),
        (
            json!({"montmorillonite_fractions": [0.1], "seeds": 0}),
            "/seeds",
        ),
        (
            json!({"montmorillonite_fractions": [0.1], "seeds": 1.5}),
            "/seeds",
        ),
        (
            json!({"montmorillonite_fractions": [0.1], "colour": 1}),
            "/colour",
        ),
        (
            json!({"montmorillonite_fractions": [0.1], "base": {"fluid": {"valence": 9}}}),
            "/base/fluid/valence",
        ),
    ] {
        let r = t.post("/api/sweeps", &[], &body).await;
        assert_eq!(r.status, 422, "{body}: {}", r.text);
        assert_eq!(r.json["field"], field, "{body}");
    }
    // `2.0` is the integer 2 to JSON Schema, and so to the contract.
    let body = json!({"base": slow_spec(1, 1), "montmorillonite_fractions": [0.1], "seeds": 2.0});
    let r = t.post("/api/sweeps", &[], &body).await;
    assert_eq!(r.status, 201, "{}", r.text);
    assert_eq!(r.json["seeds"], 2);
    let nobody = "5b0c7d1e-0000-4000-8000-000000000000";
    for path in [
        "/api/sweeps/{id}",
        "/api/sweeps/{id}/table.csv",
        "/api/sweeps/{id}/events",
    ] {
        assert_eq!(t.get(path, &[nobody]).await.status, 404, "{path}");
    }
}

/// The same check on the real DEM: a sweep over 3 fractions × 2 seeds of small random samples
/// (20 plates, 1500 steps a stage) completes, its Cc column rises with the fraction (kaolinite
/// is mechanically stiff, montmorillonite swells), and the CSV matches the JSON.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_real_dem_sweep_has_cc_rising_with_the_fraction() {
    let t = TestServer::start(|_| {}).await;
    let base = json!({"model": "dem", "sample": {"particles": 20}, "solver": {"max_steps_per_stage": 1500}});
    let body = json!({"base": base, "montmorillonite_fractions": [0.0, 0.5, 1.0], "seeds": 2});
    let r = t.post("/api/sweeps", &[], &body).await;
    assert_eq!(r.status, 201, "{}", r.text);
    let id = r.json["id"].as_str().unwrap().to_string();
    let deadline = Instant::now() + Duration::from_secs(600);
    let sweep = loop {
        let s = t.get("/api/sweeps/{id}", &[&id]).await.json;
        if s["status"] == "finished" {
            break s;
        }
        assert!(Instant::now() < deadline, "sweep not finished: {s}");
        tokio::time::sleep(Duration::from_millis(500)).await;
    };
    assert_eq!(sweep["runs"]["succeeded"], 6, "{sweep}");
    let table = sweep["table"].as_array().unwrap();
    let cc: Vec<f64> = table
        .iter()
        .map(|row| {
            row["cc"]["mean"]
                .as_f64()
                .unwrap_or_else(|| panic!("no Cc: {row}"))
        })
        .collect();
    assert!(cc[0] < cc[1] && cc[1] < cc[2], "Cc by fraction: {cc:?}");
    let csv = t.get("/api/sweeps/{id}/table.csv", &[&id]).await;
    let header: Vec<&str> = csv.text.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "cc_mean").unwrap();
    for (line, want) in csv.text.lines().skip(1).zip(&cc) {
        let got: f64 = line.split(',').nth(col).unwrap().parse().unwrap();
        assert!((got - want).abs() <= 1e-9 * want.abs(), "{line} vs {want}");
    }
}
