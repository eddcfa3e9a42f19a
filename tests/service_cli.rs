//! The `claydem serve` binary: flags and environment, serving, and graceful shutdown on
//! SIGTERM.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_claydem");

/// A temporary directory holding `spec.json` with `json` in it; the directory lives as long as
/// the returned guard.
fn spec_file(json: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("spec.json");
    std::fs::write(&spec, json).unwrap();
    (dir, spec)
}

/// Run the binary with `args` to its end and take its output.
fn claydem(args: &[&str]) -> std::process::Output {
    Command::new(BIN).args(args).output().unwrap()
}

/// Assert that a command succeeded, showing its stderr when it did not.
fn succeeded(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Start `claydem serve` and wait for the address it listens on.
fn spawn(args: &[&str], envs: &[(&str, &str)]) -> (std::process::Child, String) {
    let mut cmd = Command::new(BIN);
    cmd.arg("serve")
        .args(args)
        .env("RUST_LOG", "info")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    for (k, v) in envs {
        cmd.env(k, v);
    }
    let mut child = cmd.spawn().expect("claydem starts");
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(addr) = line.strip_prefix("claydem listening on ") {
                let _ = tx.send(addr.to_string());
            }
        }
    });
    let url = rx
        .recv_timeout(Duration::from_secs(30))
        .expect("the server reports its address");
    (child, url)
}

#[tokio::test]
async fn serve_answers_and_stops_gracefully_on_sigterm() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("cli.db");
    let (mut child, url) = spawn(
        &["--addr", "127.0.0.1:0", "--workers", "1"],
        &[("CLAYDEM_DB", db.to_str().unwrap())],
    );
    let client = reqwest::Client::new();
    let health = get_json(&client, &format!("{url}/healthz")).await;
    assert_eq!(health["status"], "ok");
    assert_eq!(health["workers"], 1);
    let id = &submit(&client, &url, &serde_json::json!({"model": "theory"})).await;
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let j = job_json(&client, &url, id).await;
        if j["status"] == "succeeded" {
            break;
        }
        assert!(Instant::now() < deadline, "{j}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert!(
        db.exists(),
        "the database file is where --db/CLAYDEM_DB says"
    );

    let killed = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let deadline = Instant::now() + Duration::from_secs(20);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < deadline, "no exit after SIGTERM");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "{status:?}");
}

#[test]
fn a_public_address_without_a_token_is_refused() {
    let out = Command::new(BIN)
        .args([
            "serve",
            "--addr",
            "0.0.0.0:0",
            "--db",
            "/nonexistent/never.db",
        ])
        .env_remove("CLAYDEM_TOKEN")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("requires a token"), "{err}");
}

#[test]
fn predict_without_a_server_answers_with_the_theory() {
    let out = Command::new(BIN)
        .args([
            "predict",
            "--montmorillonite-fraction",
            "0.3",
            "--concentration-mol-per-l",
            "0.01",
        ])
        .env_remove("CLAYDEM_SERVER")
        .output()
        .unwrap();
    succeeded(&out);
    let p: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(p["source"], "theory");
    assert_eq!(p["cc"], p["theory"]["cc"]);
    assert!(p["cc"].as_f64().unwrap() > 0.0);
    assert!(
        p["notes"][0]
            .as_str()
            .unwrap()
            .contains("its Cs equals its Cc"),
        "the theory's answer says it is the reversible bound: {p}"
    );
    let bad = Command::new(BIN)
        .args(["predict", "--montmorillonite-fraction", "1.5"])
        .env_remove("CLAYDEM_SERVER")
        .output()
        .unwrap();
    assert!(!bad.status.success());
}

#[tokio::test]
async fn predict_asks_the_server_when_given_one() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("p.db");
    let (mut child, url) = spawn(
        &["--addr", "127.0.0.1:0", "--db", db.to_str().unwrap()],
        &[],
    );
    let out = tokio::task::spawn_blocking(move || {
        claydem(&[
            "predict",
            "--montmorillonite-fraction",
            "0.4",
            "--server",
            &url,
        ])
    })
    .await
    .unwrap();
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let _ = child.wait();
    succeeded(&out);
    let p: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(p["source"], "theory");
    assert_eq!(p["montmorillonite_fraction"], 0.4);
}

#[test]
fn sweep_prints_the_table_as_csv() {
    let (_dir, spec) = spec_file(r#"{"model": "theory"}"#);
    let out = claydem(&[
        "sweep",
        spec.to_str().unwrap(),
        "--fractions",
        "0,0.5,1",
        "--seeds",
        "2",
        "--csv",
        "--quiet",
    ]);
    succeeded(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("warning"), "{err}");
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 4, "{text}");
    assert!(lines[0].starts_with("montmorillonite_fraction,runs,cc_mean,cc_std"));
    let header: Vec<&str> = lines[0].split(',').collect();
    let row: Vec<&str> = lines[2].split(',').collect();
    let col = |name: &str| row[header.iter().position(|h| *h == name).unwrap()];
    assert_eq!(col("montmorillonite_fraction"), "0.5");
    assert_eq!(col("runs"), "2");
    assert_eq!(
        col("cc_mean"),
        col("theory_cc"),
        "theory runs: the mean is the theory's Cc"
    );
    assert_eq!(col("cc_estimates"), "0", "theory runs are no estimates");
}

/// A sweep whose DEM runs end their stages on a tiny budget says, per run, that its indices fit
/// stages that did not converge; a theory sweep (above) converges by construction and says
/// nothing.
#[test]
fn sweep_warns_of_indices_from_stages_that_did_not_converge() {
    let (_dir, spec) = spec_file(
        r#"{"model": "dem", "sample": {"particles": 6, "seed": 1},
            "solver": {"threads": 1, "max_steps_per_stage": 300}}"#,
    );
    let out = claydem(&[
        "sweep",
        spec.to_str().unwrap(),
        "--fractions",
        "0",
        "--quiet",
    ]);
    succeeded(&out);
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("warning: fraction 0 seed 1:") && err.contains("Cc fits did not converge"),
        "{err}"
    );
    let table = String::from_utf8(out.stdout).unwrap();
    assert!(
        table.contains("(1 est.)"),
        "the table marks the mean: {table}"
    );
}

/// `sweep --runs` lists each run as `claydem run` of the same member spec reports it: its
/// stages converged and its segment-steps, and the totals over the runs. (On this budget the
/// kaolinite run converges every stage and the montmorillonite run only some.)
#[test]
fn sweep_runs_lists_each_run_as_run_reports_it() {
    let spec = r#"{"model": "dem", "mixture": {"montmorillonite_fraction": 0},
        "sample": {"particles": 5, "seed": 1},
        "solver": {"threads": 1, "max_steps_per_stage": 2000}}"#;
    let (_dir, path) = spec_file(spec);
    let out = claydem(&[
        "sweep",
        path.to_str().unwrap(),
        "--fractions",
        "0,1",
        "--runs",
        "--quiet",
    ]);
    succeeded(&out);
    let text = String::from_utf8(out.stdout).unwrap();
    let runs: Vec<Vec<&str>> = text
        .lines()
        .skip_while(|l| !l.trim_start().starts_with("fraction   seed"))
        .skip(1)
        .map(|l| l.split_whitespace().collect())
        .collect();
    assert_eq!(runs.len(), 3, "two runs and the totals: {text}");
    let (mut conv, mut stages, mut work) = (0, 0, 0.0);
    for (row, fraction) in runs[..2].iter().zip(["0", "1"]) {
        assert_eq!((row[0], row[1]), (fraction, "1"), "{text}");
        let member = spec.replace(
            r#""montmorillonite_fraction": 0"#,
            &format!(r#""montmorillonite_fraction": {fraction}"#),
        );
        let (_d, p) = spec_file(&member);
        let one = claydem(&["run", "--quiet", p.to_str().unwrap()]);
        succeeded(&one);
        let r: serde_json::Value = serde_json::from_slice(&one.stdout).unwrap();
        let curve = r["curve"].as_array().unwrap();
        let c = curve.iter().filter(|p| p["converged"] == true).count();
        assert_eq!(row[2], format!("{c}/{}", curve.len()), "{text}");
        let steps = r["segment_steps"].as_f64().unwrap();
        let listed: f64 = row[3].parse().unwrap();
        assert!(
            (listed - steps).abs() <= 1e-3 * steps,
            "{listed} against {steps}"
        );
        conv += c;
        stages += curve.len();
        work += steps;
    }
    let total = runs[2].join(" ");
    assert!(
        total.starts_with(&format!("converged {conv} of {stages} stages in ")),
        "{total}"
    );
    let listed: f64 = runs[2][6].parse().unwrap();
    assert!((listed - work).abs() <= 1e-3 * work, "{total}");
    let refused = claydem(&[
        "sweep",
        path.to_str().unwrap(),
        "--fractions",
        "0",
        "--runs",
        "--csv",
    ]);
    let why = String::from_utf8_lossy(&refused.stderr);
    assert!(
        !refused.status.success() && why.contains("'--runs' cannot be used with '--csv'"),
        "--runs and --csv do not mix: {why}"
    );
}

async fn get_json(client: &reqwest::Client, url: &str) -> serde_json::Value {
    client.get(url).send().await.unwrap().json().await.unwrap()
}

async fn job_json(client: &reqwest::Client, url: &str, id: &str) -> serde_json::Value {
    get_json(client, &format!("{url}/api/jobs/{id}")).await
}

async fn submit(client: &reqwest::Client, url: &str, spec: &serde_json::Value) -> String {
    let job: serde_json::Value = client
        .post(format!("{url}/api/jobs"))
        .json(spec)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    job["id"].as_str().expect("a job id").to_string()
}

/// Poll a job until `pred` holds (30 s at most).
async fn wait_for(
    client: &reqwest::Client,
    url: &str,
    id: &str,
    pred: impl Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let j = job_json(client, url, id).await;
        if pred(&j) {
            return j;
        }
        assert!(Instant::now() < deadline, "{j}");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

fn integrity(db: &std::path::Path) -> String {
    let conn = rusqlite::Connection::open(db).unwrap();
    conn.query_row("PRAGMA integrity_check", [], |r| r.get(0))
        .unwrap()
}

/// Stages done of job `id`'s checkpoint in the database, if it has one.
fn checkpoint_stage(db: &std::path::Path, id: &str) -> Option<i64> {
    let conn = rusqlite::Connection::open(db).unwrap();
    conn.query_row(
        "SELECT next_stage FROM checkpoints WHERE job_id = ?1",
        [id],
        |r| r.get(0),
    )
    .ok()
}

/// Where job `id`'s checkpoint in the database stands: stages done and steps into the next.
fn checkpoint_at(db: &std::path::Path, id: &str) -> Option<(u64, u64)> {
    let conn = rusqlite::Connection::open(db).unwrap();
    let data: String = conn
        .query_row(
            "SELECT data FROM checkpoints WHERE job_id = ?1",
            [id],
            |r| r.get(0),
        )
        .ok()?;
    let c: claydem::dem::Checkpoint = serde_json::from_str(&data).expect("a whole checkpoint");
    Some((
        c.next_stage() as u64,
        c.in_stage.map_or(0, |s| s.stage.steps),
    ))
}

/// SIGKILL mid-DEM-job, once it has kept a checkpoint, then a restart on the same database: the
/// DEM job is never lost and resumes from its last checkpoint, after a stage or within one (no
/// progress below it is reported again), to the uninterrupted run's result bit for bit, which
/// drops the checkpoint;
/// the theory job that had finished is untouched; the database passes SQLite's integrity check
/// right after the kill and after the restarted server stops.
#[tokio::test]
async fn a_dem_job_running_when_the_server_is_killed_resumes_after_a_restart() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("crash.db");
    let args = [
        "--addr",
        "127.0.0.1:0",
        "--db",
        db.to_str().unwrap(),
        "--workers",
        "1",
    ];
    let (mut child, url) = spawn(&args, &[]);
    let client = reqwest::Client::new();
    let theory = submit(&client, &url, &serde_json::json!({"model": "theory"})).await;
    let finished = wait_for(&client, &url, &theory, |j| j["status"] == "succeeded").await;
    // api/examples/dem-small.json, cut down to a few seconds.
    let mut spec: serde_json::Value =
        serde_json::from_str(include_str!("../api/examples/dem-small.json")).unwrap();
    spec["sample"]["particles"] = 10.into();
    spec["loading"] =
        serde_json::json!({ "stages_kpa": [10, 100, 200], "unloading_kpa": [100, 50] });
    spec["solver"] = serde_json::json!({ "max_steps_per_stage": 10000 });
    let id = submit(&client, &url, &spec).await;
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        if checkpoint_stage(&db, &id).is_some() {
            break;
        }
        let j = job_json(&client, &url, &id).await;
        assert!(j["status"] == "queued" || j["status"] == "running", "{j}");
        assert!(Instant::now() < deadline, "no checkpoint: {j}");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert_eq!(integrity(&db), "ok", "after the kill");
    let (stages_kept, steps_kept) = checkpoint_at(&db, &id).expect("the checkpoint stays");
    assert!((0..5).contains(&stages_kept), "{stages_kept}");
    assert!(
        stages_kept > 0 || steps_kept > 0,
        "{stages_kept} {steps_kept}"
    );
    let kept = (stages_kept as f64 + steps_kept as f64 / 10000.0) / 5.0;

    let (mut child, url) = spawn(&args, &[]);
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut least = f64::INFINITY;
    let done = loop {
        let j = job_json(&client, &url, &id).await;
        if j["status"] == "succeeded" || j["status"] == "failed" {
            break j;
        }
        assert!(
            j["status"] == "queued" || j["status"] == "running",
            "re-queued, not lost: {j}"
        );
        if let Some(f) = j["progress"].as_f64().filter(|f| *f > 0.0) {
            least = least.min(f);
        }
        assert!(Instant::now() < deadline, "{j}");
        tokio::time::sleep(Duration::from_millis(5)).await;
    };
    assert_eq!(job_json(&client, &url, &theory).await, finished);
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    assert!(child.wait().unwrap().success());
    assert_eq!(
        done["status"], "succeeded",
        "one interruption resumes: {done}"
    );
    assert_eq!(done["attempts"], 2);
    assert!(
        least >= kept - 1e-9,
        "progress {least} reported again below the {stages_kept} stages and {steps_kept} steps kept"
    );
    assert_eq!(
        checkpoint_stage(&db, &id),
        None,
        "a finished job drops its checkpoint"
    );
    assert_eq!(integrity(&db), "ok", "after the restart");
    let parsed = claydem::dem::JobSpec::parse(&spec.to_string()).unwrap();
    // The reference run is seconds of solver work: off the runtime's thread.
    let whole = tokio::task::spawn_blocking(move || {
        claydem::dem::run(
            &parsed,
            &mut |_| {},
            &std::sync::atomic::AtomicBool::new(false),
        )
    })
    .await
    .unwrap()
    .unwrap();
    let whole = serde_json::to_value(&whole).unwrap();
    for key in ["curve", "cc", "cs", "segment_steps", "warnings"] {
        assert_eq!(done["result"][key], whole[key], "{key}");
    }
}

#[test]
fn run_hash_is_the_canonical_spec_hash_and_ignores_the_name() {
    let dir = tempfile::tempdir().unwrap();
    let hash_of = |name: &str, text: &str| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        let out = Command::new(BIN)
            .args(["run", "--hash"])
            .arg(&path)
            .output()
            .unwrap();
        succeeded(&out);
        String::from_utf8(out.stdout).unwrap().trim().to_string()
    };
    let implicit = hash_of(
        "a.json",
        r#"{"name": "a", "mixture": {"montmorillonite_fraction": 0.3}}"#,
    );
    let explicit = hash_of(
        "b.json",
        r#"{"name": "b", "mixture": {"montmorillonite_fraction": 0.3}, "fluid": {"concentration_mol_per_l": 0.001}}"#,
    );
    let other = hash_of(
        "c.json",
        r#"{"mixture": {"montmorillonite_fraction": 0.4}}"#,
    );
    let spec =
        claydem::dem::JobSpec::parse(r#"{"mixture": {"montmorillonite_fraction": 0.3}}"#).unwrap();
    assert_eq!(implicit, spec.canonical_hash());
    assert_eq!(implicit, explicit);
    assert_ne!(implicit, other);
}

/// `claydem run --trace FILE` writes the run's progress reports as JSON lines: every stage
/// appears, in order, its steps rising within it up to the steps the result reports for it.
#[test]
fn run_trace_writes_each_stages_convergence_history() {
    let (dir, spec) = spec_file(
        r#"{"model": "dem", "mixture": {"montmorillonite_fraction": 0}, "sample": {"particles": 4},
            "loading": {"stages_kpa": [20, 100], "unloading_kpa": [50]},
            "solver": {"max_steps_per_stage": 1000}}"#,
    );
    let trace = dir.path().join("trace.jsonl");
    let out = Command::new(BIN)
        .args(["run", "--quiet", "--trace"])
        .arg(&trace)
        .arg(&spec)
        .output()
        .unwrap();
    succeeded(&out);
    let result: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let curve = result["curve"].as_array().unwrap();
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&trace)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    for (stage, point) in curve.iter().enumerate() {
        let steps: Vec<u64> = lines
            .iter()
            .filter(|l| l["stage"] == stage)
            .map(|l| l["step"].as_u64().unwrap())
            .collect();
        assert!(!steps.is_empty(), "stage {stage} missing from the trace");
        assert!(
            steps.windows(2).all(|w| w[0] <= w[1]),
            "stage {stage}: {steps:?}"
        );
        assert_eq!(
            steps.last().copied(),
            point["steps"].as_u64(),
            "stage {stage}"
        );
    }
    let stages: Vec<u64> = lines.iter().map(|l| l["stage"].as_u64().unwrap()).collect();
    assert!(stages.windows(2).all(|w| w[0] <= w[1]), "{stages:?}");
    // Each line carries the seconds of work it stands at.
    let elapsed: Vec<f64> = lines
        .iter()
        .map(|l| l["elapsed_s"].as_f64().unwrap())
        .collect();
    assert!(elapsed[0] >= 0.0, "{elapsed:?}");
    assert!(elapsed.windows(2).all(|w| w[0] <= w[1]), "{elapsed:?}");
    assert!(lines
        .iter()
        .all(|l| l["void_ratio"].as_f64().unwrap().is_finite()));
    let bad = Command::new(BIN)
        .args(["run", "--quiet", "--trace"])
        .arg(dir.path().join("no/such/dir/trace.jsonl"))
        .arg(&spec)
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--trace"));
}

/// The trace is written line by line as the run goes: a run killed in its middle leaves a trace
/// of whole JSON lines (a buffered trace would reach the file in 8 KiB pieces that end inside a
/// line, and only at those sizes).
#[test]
fn a_killed_runs_trace_holds_whole_lines() {
    let (dir, spec) = spec_file(
        r#"{"model": "dem", "mixture": {"montmorillonite_fraction": 0.5},
            "sample": {"particles": 20, "seed": 1}, "solver": {"threads": 1}}"#,
    );
    let trace = dir.path().join("trace.jsonl");
    let mut child = Command::new(BIN)
        .args(["run", "--quiet", "--trace"])
        .arg(&trace)
        .arg(&spec)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Wait for three reports (600 steps), then kill the run before it can end.
    let text = loop {
        let text = std::fs::read_to_string(&trace).unwrap_or_default();
        if text.lines().count() >= 3 {
            break text;
        }
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(text.ends_with('\n'), "{text}");
    let after = std::fs::read_to_string(&trace).unwrap();
    assert!(after.starts_with(&text) && after.ends_with('\n'), "{after}");
    for line in after.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        assert!(v["step"].as_u64().is_some_and(|s| s > 0), "{line}");
    }
}

/// Start `claydem run --checkpoint ckpt spec` and kill it as soon as it has kept a checkpoint.
fn kill_at_first_checkpoint(ckpt: &std::path::Path, spec: &std::path::Path) {
    let mut child = Command::new(BIN)
        .args(["run", "--quiet", "--checkpoint"])
        .arg(ckpt)
        .arg(spec)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    while !ckpt.exists() {
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
}

/// `claydem run --checkpoint`: a run killed after its first stage and started again with the
/// same checkpoint file prints the uninterrupted run's curve and indices, and removes the file;
/// a file that is not a checkpoint is refused by name.
#[test]
fn a_killed_run_resumes_from_its_checkpoint() {
    let (dir, spec) = spec_file(
        r#"{"model": "dem", "mixture": {"montmorillonite_fraction": 0.5},
            "sample": {"particles": 30, "seed": 2},
            "loading": {"stages_kpa": [10, 20, 50, 100], "unloading_kpa": [50, 20]},
            "solver": {"threads": 1, "max_steps_per_stage": 3000}}"#,
    );
    let spec_arg = spec.to_str().unwrap();
    let whole = claydem(&["run", "--quiet", spec_arg]);
    succeeded(&whole);
    let ckpt = dir.path().join("run.ckpt");
    kill_at_first_checkpoint(&ckpt, &spec);
    let done: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&ckpt).unwrap()).expect("a whole checkpoint");
    let stages_done = done["curve"].as_array().unwrap().len();
    assert!((1..6).contains(&stages_done), "{stages_done}");
    let resume = || {
        claydem(&[
            "run",
            "--quiet",
            "--checkpoint",
            ckpt.to_str().unwrap(),
            spec_arg,
        ])
    };
    let resumed = resume();
    succeeded(&resumed);
    let said = String::from_utf8_lossy(&resumed.stderr);
    assert!(
        said.contains(&format!("resuming after stage {stages_done} from ")),
        "{said}"
    );
    let json = |o: &std::process::Output| -> serde_json::Value {
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let (a, b) = (json(&whole), json(&resumed));
    for key in ["curve", "cc", "cs", "segment_steps", "warnings"] {
        assert_eq!(
            a[key], b[key],
            "{key} after resuming at stage {stages_done}"
        );
    }
    assert!(
        !ckpt.exists(),
        "the checkpoint is removed when the run ends"
    );
    std::fs::write(&ckpt, "{}").unwrap();
    let refused = resume();
    assert!(!refused.status.success());
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(err.contains("run.ckpt: not a claydem checkpoint"), "{err}");
}

/// `claydem run --checkpoint` in the middle of a stage: a run killed after the checkpoint at
/// step 5000 of its only stage says where it goes on from and prints the uninterrupted run's
/// result.
#[test]
fn a_run_killed_in_a_stage_resumes_from_the_middle_of_it() {
    let (dir, spec) = spec_file(
        r#"{"model": "dem", "mixture": {"montmorillonite_fraction": 0.5},
            "sample": {"particles": 12, "seed": 2},
            "loading": {"stages_kpa": [20], "unloading_kpa": []},
            "solver": {"threads": 1, "max_steps_per_stage": 6000, "tolerance": 1e-9}}"#,
    );
    let spec_arg = spec.to_str().unwrap();
    let whole = claydem(&["run", "--quiet", spec_arg]);
    succeeded(&whole);
    let ckpt = dir.path().join("run.ckpt");
    let ckpt_arg = ckpt.to_str().unwrap();
    kill_at_first_checkpoint(&ckpt, &spec);
    let resumed = claydem(&["run", "--quiet", "--checkpoint", ckpt_arg, spec_arg]);
    succeeded(&resumed);
    let said = String::from_utf8_lossy(&resumed.stderr);
    assert!(
        said.contains("resuming at step 5000 of stage 1 from "),
        "{said}"
    );
    let json = |o: &std::process::Output| -> serde_json::Value {
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let (a, b) = (json(&whole), json(&resumed));
    for key in ["curve", "cc", "cs", "segment_steps", "warnings"] {
        assert_eq!(a[key], b[key], "{key}");
    }
    assert_eq!(a["curve"][0]["steps"], 6000, "the stage ran its budget");
}

/// `claydem bench --speed-error` end to end on a toy scale: it runs every rung and the extra
/// seeds, and writes the report (a table row per rung, the reference's budget named) and its
/// SVG plot beside it.
#[test]
fn the_speed_error_ladder_writes_its_report_and_plot() {
    let dir = tempfile::tempdir().unwrap();
    let md = dir.path().join("report.md");
    let out = claydem(&[
        "bench",
        "--speed-error",
        "--base-particles",
        "2",
        "--max-steps",
        "20",
        "--reference-max-steps",
        "30",
        "--stages-kpa",
        "20,100",
        "--unloading-kpa",
        "50",
        "--seeds",
        "2",
        "--out",
        md.to_str().unwrap(),
    ]);
    succeeded(&out);
    let text = std::fs::read_to_string(&md).unwrap();
    let rows: Vec<&str> = text
        .lines()
        .filter(|l| {
            l.starts_with("| ")
                && l.split('|')
                    .nth(1)
                    .is_some_and(|c| c.trim().parse::<u32>().is_ok())
        })
        .collect();
    assert_eq!(rows.len(), 19, "{text}");
    assert!(
        rows[0].contains("reference: particles ×4 (8), tolerance 1e-5, step budget 30"),
        "{}",
        rows[0]
    );
    assert!(text.contains("a step budget of 30 a stage"), "{text}");
    assert!(text.contains("over 2 seeds"), "{text}");
    assert!(
        text.contains("so that the whole ladder finishes in ")
            && text.contains(" of it the reference)"),
        "{text}"
    );
    let svg = std::fs::read_to_string(md.with_extension("svg")).unwrap();
    assert!(svg.starts_with("<svg"), "{}", &svg[..svg.len().min(200)]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("[20/20]"),
        "every rung and the extra seed ran: {err}"
    );
}
