//! End-to-end test of the web page in a real headless Chromium driven through chromedriver
//! (WebDriver, via fantoccini).
//!
//! The test starts the built `claydem serve` binary on a free loopback port with a temporary
//! database and a token, starts `chromedriver` on another free port, and then works the page as
//! a person would: enters the token, submits a theory job and a small DEM job and watches their
//! progress bars reach 100 %, checks that the plot has one drawn point per stage, cancels a
//! running DEM job, and submits a bad fraction to see the server's error beside the field.
//! Screenshots land in `target/screenshots/`.
//!
//! Without Chromium or chromedriver the test prints a notice and passes, except when the
//! environment variable `CI` is set: then it fails (`.ci/run` installs both).

use std::net::TcpListener;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use fantoccini::key::Key;
use fantoccini::{Client, ClientBuilder, Locator};
use futures::FutureExt;
use serde_json::{json, Value};

const TOKEN: &str = "browser-test-token";

/// A child process killed when dropped.
struct Guard(Child);

impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .expect("bind a free port")
        .local_addr()
        .expect("local addr")
        .port()
}

fn in_ci() -> bool {
    std::env::var("CI")
        .map(|v| !v.is_empty() && v != "0" && !v.eq_ignore_ascii_case("false"))
        .unwrap_or(false)
}

/// The first of `names` that is an executable file on `PATH` (or the path in `env_var`).
fn find_tool(env_var: &str, names: &[&str]) -> Option<PathBuf> {
    if let Some(p) = std::env::var_os(env_var) {
        let p = PathBuf::from(p);
        return p.is_file().then_some(p);
    }
    let path = std::env::var_os("PATH")?;
    for dir in std::env::split_paths(&path) {
        for name in names {
            let candidate = dir.join(name);
            if candidate.is_file() {
                return Some(candidate);
            }
        }
    }
    None
}

fn screenshot_dir() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("target"));
    let dir = target.join("screenshots");
    std::fs::create_dir_all(&dir).expect("create target/screenshots");
    dir
}

/// Wait until `url` answers an HTTP GET (any status), or panic after `timeout`.
async fn wait_http(url: &str, timeout: Duration, what: &str, child: &mut Guard) {
    let http = reqwest::Client::new();
    let start = Instant::now();
    loop {
        if let Ok(Some(status)) = child.0.try_wait() {
            panic!("{what} exited early with {status}");
        }
        if http.get(url).send().await.is_ok() {
            return;
        }
        assert!(
            start.elapsed() < timeout,
            "{what} did not answer at {url} within {timeout:?}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Evaluate `expr` (a JavaScript expression) in the page until it is truthy; returns its value.
async fn wait_js(c: &Client, expr: &str, timeout: Duration, what: &str) -> Value {
    let script = format!("try {{ return ({expr}) || null; }} catch (e) {{ return null; }}");
    let start = Instant::now();
    loop {
        let v = c.execute(&script, vec![]).await.expect("execute script");
        if !v.is_null() && v != Value::Bool(false) {
            return v;
        }
        if start.elapsed() > timeout {
            let dump = c
                .execute(
                    "return document.querySelector('main') ? document.querySelector('main').innerText : ''",
                    vec![],
                )
                .await
                .unwrap_or(Value::Null);
            let shot = c.screenshot().await.unwrap_or_default();
            let path = screenshot_dir().join("failure.png");
            let _ = std::fs::write(&path, shot);
            panic!(
                "timed out after {timeout:?} waiting for {what} ({expr}); screenshot {}; page text:\n{}",
                path.display(),
                dump.as_str().unwrap_or("")
            );
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

async fn js(c: &Client, script: &str) -> Value {
    c.execute(script, vec![]).await.expect("execute script")
}

async fn set_value(c: &Client, css: &str, value: &str) {
    let e = c.find(Locator::Css(css)).await.expect(css);
    e.clear().await.expect("clear");
    e.send_keys(value).await.expect("type");
}

async fn choose_model(c: &Client, model: &str) {
    c.find(Locator::Css(&format!("#f-model-{model}")))
        .await
        .expect("model radio")
        .click()
        .await
        .expect("click model");
}

async fn open_advanced(c: &Client) {
    js(
        c,
        "document.querySelector('#advanced').open = true; return true",
    )
    .await;
}

async fn submit(c: &Client) {
    c.find(Locator::Css("#submit-btn"))
        .await
        .expect("submit button")
        .click()
        .await
        .expect("click submit");
}

/// Id of the job shown in the job view, once the view shows a job other than `previous`.
async fn shown_job(c: &Client, previous: Option<&str>) -> String {
    let prev = previous.unwrap_or("");
    let v = wait_js(
        c,
        &format!(
            "(() => {{ const m = location.hash.match(/^#\\/jobs\\/(.+)$/); \
             const id = m && decodeURIComponent(m[1]); \
             return id && id !== {prev:?} && !document.querySelector('#job-view').hidden \
               && document.querySelector('#jv-progress').dataset.job === id ? id : null; }})()"
        ),
        Duration::from_secs(20),
        "the job view of the submitted job",
    )
    .await;
    v.as_str().expect("job id").to_string()
}

async fn api_result(base: &str, id: &str) -> Value {
    reqwest::get(format!("{base}/api/jobs/{id}/result"))
        .await
        .expect("GET result")
        .json()
        .await
        .expect("result JSON")
}

/// Checks the shown job's plot and stage table against the API's result.
async fn check_plot(c: &Client, base: &str, id: &str) -> usize {
    let result = api_result(base, id).await;
    let stages = result["curve"].as_array().expect("curve").len();
    assert!(stages > 0, "no stages in {result}");
    let drawn = js(
        c,
        "return document.querySelectorAll('#plot svg .points .point').length",
    )
    .await
    .as_u64()
    .unwrap() as usize;
    assert_eq!(drawn, stages, "one drawn point per stage");
    let rows = js(
        c,
        "return document.querySelectorAll('#stage-rows tr').length",
    )
    .await
    .as_u64()
    .unwrap() as usize;
    assert_eq!(rows, stages, "one table row per stage");
    let loading = result["curve"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["branch"] == "loading")
        .count();
    let drawn_loading = js(
        c,
        "return document.querySelectorAll('#plot .points .point.loading').length",
    )
    .await
    .as_u64()
    .unwrap() as usize;
    assert_eq!(drawn_loading, loading, "loading points drawn as loading");
    // Decade ticks of the log stress axis.
    let decades = js(
        c,
        "return [...document.querySelectorAll('#plot .x-decade')].map(t => t.textContent)",
    )
    .await;
    let decades: Vec<String> = serde_json::from_value(decades).unwrap();
    assert!(
        decades.len() >= 2,
        "at least two decade ticks, got {decades:?}"
    );
    for d in &decades {
        let v: f64 = d
            .replace(',', "")
            .parse()
            .expect("decade label is a number");
        let l = v.log10();
        assert!(
            (l - l.round()).abs() < 1e-9,
            "decade tick {d} is a power of ten"
        );
    }
    // The download links answer with the result JSON and the curve CSV.
    let links = js(
        c,
        "return [document.querySelector('#dl-json').href, document.querySelector('#dl-csv').href]",
    )
    .await;
    let json_href = links[0].as_str().unwrap_or("");
    let csv_href = links[1].as_str().unwrap_or("");
    let downloaded: Value = reqwest::get(json_href)
        .await
        .expect("GET result link")
        .json()
        .await
        .expect("result link is JSON");
    assert_eq!(downloaded, result, "result JSON link");
    let csv = reqwest::get(csv_href)
        .await
        .expect("GET curve link")
        .text()
        .await
        .expect("curve CSV");
    assert_eq!(
        csv.trim_end().lines().count(),
        stages + 1,
        "CSV header and one row per stage"
    );
    if !result["cc"].is_null() {
        let label = js(
            c,
            "return document.querySelector('#plot .fit-label-cc').textContent",
        )
        .await;
        let want = format!("Cc = {:.3}", result["cc"]["value"].as_f64().unwrap());
        assert!(
            label.as_str().unwrap().starts_with(&want),
            "Cc label {label} shows {want}"
        );
        assert_eq!(
            js(
                c,
                "return document.querySelectorAll('#plot line.fit-cc').length"
            )
            .await,
            json!(2),
            "Cc fit line and its legend entry"
        );
    }
    if !result["cs"].is_null() {
        let label = js(
            c,
            "return document.querySelector('#plot .fit-label-cs').textContent",
        )
        .await;
        let want = format!("Cs = {:.3}", result["cs"]["value"].as_f64().unwrap());
        assert!(
            label.as_str().unwrap().starts_with(&want),
            "Cs label {label}"
        );
    }
    stages
}

/// Every form control and button has an accessible name.
async fn check_labels(c: &Client) {
    let unlabelled = js(
        c,
        "return [...document.querySelectorAll('input, select, button, progress')]
           .filter(e => !(e.labels && e.labels.length) && !e.getAttribute('aria-label')
                        && !e.getAttribute('aria-labelledby') && !e.textContent.trim())
           .map(e => e.outerHTML.slice(0, 120))",
    )
    .await;
    assert_eq!(unlabelled, json!([]), "controls without a label");
}

/// No horizontal scrolling of the page itself.
async fn check_no_overflow(c: &Client, what: &str) {
    let v = js(
        c,
        "return [document.documentElement.scrollWidth, document.documentElement.clientWidth]",
    )
    .await;
    let (sw, cw) = (v[0].as_u64().unwrap(), v[1].as_u64().unwrap());
    assert!(
        sw <= cw + 1,
        "{what}: page is {sw} px wide in a {cw} px window"
    );
}

/// Size the window so that the page's viewport is `width` × `height` CSS pixels.
async fn set_viewport(c: &Client, width: u32, height: u32) {
    c.set_window_size(width, height).await.expect("window size");
    let v = js(c, "return [window.innerWidth, window.innerHeight]").await;
    let (iw, ih) = (v[0].as_u64().unwrap() as u32, v[1].as_u64().unwrap() as u32);
    if (iw, ih) != (width, height) {
        c.set_window_size(
            width + width.saturating_sub(iw),
            height + height.saturating_sub(ih),
        )
        .await
        .expect("window size");
    }
}

async fn save_screenshot(c: &Client, name: &str) -> PathBuf {
    let png = c.screenshot().await.expect("screenshot");
    let path = screenshot_dir().join(name);
    std::fs::write(&path, png).expect("write screenshot");
    path
}

/// Screenshot of one element (the job view card), saved under target/screenshots.
async fn save_element_screenshot(c: &Client, css: &str, name: &str) -> PathBuf {
    let e = c.find(Locator::Css(css)).await.expect(css);
    let png = e.screenshot().await.expect("element screenshot");
    let path = screenshot_dir().join(name);
    std::fs::write(&path, png).expect("write screenshot");
    path
}

/// Screenshot of the whole job view card, in a window tall enough to hold it; the window is
/// 1280 × 800 again afterwards.
async fn save_card(c: &Client, name: &str) -> PathBuf {
    let tall = js(
        c,
        "return Math.ceil(document.querySelector('#job-view').getBoundingClientRect().height) + 40",
    )
    .await;
    set_viewport(
        c,
        1280,
        tall.as_u64().unwrap_or(1200).clamp(800, 4000) as u32,
    )
    .await;
    js(
        c,
        "document.querySelector('#job-view').scrollIntoView(); return true",
    )
    .await;
    let shot = save_element_screenshot(c, "#job-view", name).await;
    set_viewport(c, 1280, 800).await;
    shot
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn page_end_to_end() {
    let driver = find_tool("CHROMEDRIVER", &["chromedriver"]);
    let chrome = find_tool(
        "CHROMIUM",
        &["chromium", "chromium-browser", "google-chrome", "chrome"],
    );
    let (driver, chrome) = match (driver, chrome) {
        (Some(d), Some(c)) => (d, c),
        (d, c) => {
            let missing = format!(
                "chromedriver: {}, chromium: {}",
                d.map_or("missing".into(), |p| p.display().to_string()),
                c.map_or("missing".into(), |p| p.display().to_string())
            );
            if in_ci() {
                panic!("CI is set and the browser is missing ({missing}); .ci/run installs chromium and chromium-driver");
            }
            // Straight to stderr, past the test harness's capture, so the notice is seen.
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "notice: browser test not run: {missing} (apt-get install chromium chromium-driver)"
            );
            return;
        }
    };

    // The service: the built binary, a temporary database, a token. (CLAYDEM_TEST_URL points
    // the test at a server already running with the token below instead.)
    let tmp = tempfile::tempdir().expect("tempdir");
    let (base, server) = match std::env::var("CLAYDEM_TEST_URL") {
        Ok(url) => (url.trim_end_matches('/').to_string(), None),
        Err(_) => {
            let port = free_port();
            let base = format!("http://127.0.0.1:{port}");
            let mut server = Guard(
                Command::new(env!("CARGO_BIN_EXE_claydem"))
                    .args(["serve", "--addr", &format!("127.0.0.1:{port}")])
                    .arg("--db")
                    .arg(tmp.path().join("claydem.db"))
                    .args(["--token", TOKEN, "--workers", "2"])
                    .env("RUST_LOG", "warn")
                    .stdin(Stdio::null())
                    .spawn()
                    .expect("start claydem serve"),
            );
            wait_http(&base, Duration::from_secs(30), "claydem serve", &mut server).await;
            (base, Some(server))
        }
    };

    // chromedriver, and a headless Chromium with a fresh profile.
    let dport = free_port();
    let mut chromedriver = Guard(
        Command::new(&driver)
            .arg(format!("--port={dport}"))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start chromedriver"),
    );
    let driver_url = format!("http://127.0.0.1:{dport}");
    wait_http(
        &format!("{driver_url}/status"),
        Duration::from_secs(30),
        "chromedriver",
        &mut chromedriver,
    )
    .await;
    let profile = tmp.path().join("chromium-profile");
    let mut caps = serde_json::Map::new();
    caps.insert(
        "goog:chromeOptions".into(),
        json!({
            "binary": chrome.display().to_string(),
            "args": [
                "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--disable-dev-shm-usage", "--window-size=1280,800", "--hide-scrollbars",
                format!("--user-data-dir={}", profile.display()),
            ],
        }),
    );
    let c = ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new())
        .capabilities(caps)
        .connect(&driver_url)
        .await
        .expect("WebDriver session with headless Chromium");

    // Close the browser whatever happens, a failed assertion included, so no Chromium outlives
    // the test.
    let outcome = AssertUnwindSafe(run_page(&c, &base)).catch_unwind().await;
    let _ = c.close().await;
    drop(chromedriver);
    drop(server);
    match outcome {
        Ok(result) => result.expect("page test"),
        Err(panic) => std::panic::resume_unwind(panic),
    }
}

async fn run_page(c: &Client, base: &str) -> Result<(), String> {
    let long = Duration::from_secs(300);
    let short = Duration::from_secs(20);
    c.goto(base).await.map_err(|e| e.to_string())?;
    set_viewport(c, 1280, 800).await;
    wait_js(
        c,
        "document.documentElement.dataset.ready === 'true'",
        short,
        "the page's script",
    )
    .await;
    check_labels(c).await;

    // Without the token the server refuses the submission, and the page says so.
    set_value(c, "#f-name", "theory without token").await;
    choose_model(c, "theory").await;
    submit(c).await;
    wait_js(
        c,
        "/token/i.test(document.querySelector('#err-form').textContent)",
        short,
        "the token-needed message",
    )
    .await;
    // Enter the token; it is kept in session storage.
    set_value(c, "#token", TOKEN).await;
    c.find(Locator::Css("#token-form button[type=submit]"))
        .await
        .map_err(|e| e.to_string())?
        .click()
        .await
        .map_err(|e| e.to_string())?;
    assert_eq!(
        js(c, "return sessionStorage.getItem('claydem.token')").await,
        json!(TOKEN)
    );

    // A theory job: instant; its progress bar reaches 100 % and the plot shows every stage.
    set_value(c, "#f-name", "theory 30 % montmorillonite").await;
    set_value(c, "#f-fraction", "0.3").await;
    set_value(c, "#f-concentration", "0.01").await;
    choose_model(c, "theory").await;
    submit(c).await;
    let theory = shown_job(c, None).await;
    wait_js(
        c,
        "document.querySelector('#jv-status').textContent === 'succeeded' \
         && document.querySelector('#jv-progress').value === 1 \
         && document.querySelector('#jv-progress-text').textContent === '100 %' \
         && document.querySelectorAll('#plot svg .point').length > 0",
        short,
        "the theory job at 100 % with its plot",
    )
    .await;
    let n = check_plot(c, base, &theory).await;
    eprintln!("theory job {theory}: {n} stages drawn");
    // Its row in the job list: name, fraction, concentration, model, status, full bar.
    wait_js(
        c,
        &format!(
            "(() => {{ const r = document.querySelector('#job-rows tr[data-id=\"{theory}\"]'); \
             return r && r.dataset.status === 'succeeded' && r.querySelector('progress').value === 1 \
               && r.cells[1].textContent === '0.3' && r.cells[2].textContent === '0.01' \
               && r.cells[3].textContent === 'theory'; }})()"
        ),
        short,
        "the theory job's row in the list",
    )
    .await;
    save_screenshot(c, "theory-1280x800.png").await;
    // The whole job view card of the theory job is the README's picture.
    let shot = save_card(c, "job-view.png").await;
    if std::env::var_os("CLAYDEM_UPDATE_SCREENSHOT").is_some() {
        let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs");
        std::fs::create_dir_all(&docs).map_err(|e| e.to_string())?;
        std::fs::copy(&shot, docs.join("screenshot-job-view.png")).map_err(|e| e.to_string())?;
    }

    // A small DEM job: watch its progress bar climb to 100 % live.
    set_value(c, "#f-name", "small DEM job, 60 plates").await;
    set_value(c, "#f-fraction", "0.5").await;
    set_value(c, "#f-concentration", "0.001").await;
    set_value(c, "#f-particles", "60").await;
    // A short loading path and step budget keep it to seconds.
    open_advanced(c).await;
    set_value(c, "#f-stages", "10, 100, 1000").await;
    set_value(c, "#f-unloading", "100").await;
    set_value(c, "#f-max-steps", "1000").await;
    choose_model(c, "dem").await;
    submit(c).await;
    let dem = shown_job(c, Some(&theory)).await;
    // Record every value the bar shows until the job ends.
    js(
        c,
        "window.__seen = []; const bar = document.querySelector('#jv-progress'); \
         window.__obs = setInterval(() => window.__seen.push(bar.value), 25); return true",
    )
    .await;
    let end = wait_js(
        c,
        "['succeeded','failed','cancelled'].includes(document.querySelector('#jv-status').textContent) \
         && document.querySelector('#jv-status').textContent",
        long,
        "the DEM job to finish",
    )
    .await;
    if end != json!("succeeded") {
        let err = js(c, "return document.querySelector('#jv-error').textContent").await;
        return Err(format!("DEM job {dem} ended {end}: {err}"));
    }
    wait_js(
        c,
        "document.querySelector('#jv-progress').value === 1 \
         && document.querySelector('#jv-progress-text').textContent === '100 %' \
         && document.querySelectorAll('#plot svg .point').length > 0",
        short,
        "the DEM job's bar at 100 % and its plot",
    )
    .await;
    let seen = js(c, "clearInterval(window.__obs); return window.__seen").await;
    let seen: Vec<f64> = serde_json::from_value(seen).unwrap_or_default();
    eprintln!("DEM job {dem}: progress values seen {:?}", dedup(&seen));
    assert!(
        seen.windows(2).all(|w| w[1] >= w[0] - 1e-9),
        "the progress bar only moves forward: {seen:?}"
    );
    assert_eq!(seen.last().copied(), Some(1.0), "the bar ends at 100 %");
    let n = check_plot(c, base, &dem).await;
    eprintln!("DEM job {dem}: {n} stages drawn");
    save_card(c, "job-view-dem.png").await;
    save_screenshot(c, "dem-1280x800.png").await;

    // A bigger DEM job, cancelled while it runs.
    set_value(c, "#f-name", "DEM job to cancel, 300 plates").await;
    set_value(c, "#f-particles", "300").await;
    for f in ["#f-stages", "#f-unloading", "#f-max-steps"] {
        set_value(c, f, "").await;
    }
    choose_model(c, "dem").await;
    submit(c).await;
    let big = shown_job(c, Some(&dem)).await;
    wait_js(
        c,
        "document.querySelector('#jv-status').textContent === 'running' \
         && !document.querySelector('#cancel-btn').hidden",
        long,
        "the big DEM job to run",
    )
    .await;
    // Once it has run a few seconds, its row and its view say how long the rest may take.
    wait_js(
        c,
        &format!(
            "/^up to ~\\d.* left$/.test(document.querySelector('#job-rows tr[data-id=\"{big}\"] .wall .eta')?.textContent ?? '') \
             && /^wall time \\d.* · up to ~\\d.* left$/.test(document.querySelector('#jv-wall').textContent)"
        ),
        long,
        "the running job's estimate of the time left",
    )
    .await;
    save_screenshot(c, "running-1280x800.png").await;
    c.find(Locator::Css("#cancel-btn"))
        .await
        .map_err(|e| e.to_string())?
        .click()
        .await
        .map_err(|e| e.to_string())?;
    wait_js(
        c,
        "document.querySelector('#jv-status').textContent === 'cancelled' \
         && document.querySelector('#cancel-btn').hidden",
        Duration::from_secs(60),
        "the cancelled status",
    )
    .await;
    wait_js(
        c,
        &format!(
            "document.querySelector('#job-rows tr[data-id=\"{big}\"]')?.dataset.status === 'cancelled'"
        ),
        short,
        "the cancelled status in the list",
    )
    .await;
    eprintln!("DEM job {big}: cancelled");

    // Keyboard: a job's name in the list is a link; Enter on it opens that job's view.
    let link = c
        .find(Locator::Css(&format!(
            "#job-rows tr[data-id=\"{theory}\"] a.job-link"
        )))
        .await
        .map_err(|e| e.to_string())?;
    js(
        c,
        &format!(
            "document.querySelector('#job-rows tr[data-id=\"{theory}\"] a.job-link').focus(); return true"
        ),
    )
    .await;
    link.send_keys(&char::from(Key::Enter).to_string())
        .await
        .map_err(|e| e.to_string())?;
    wait_js(
        c,
        &format!(
            "document.querySelector('#jv-progress').dataset.job === '{theory}' \
             && document.activeElement === document.querySelector('#job-h') \
             && document.querySelectorAll('#plot svg .points .point').length > 0"
        ),
        short,
        "Enter on the theory job's link to open its view",
    )
    .await;

    // A bad fraction: the server's message appears beside the fraction field.
    set_value(c, "#f-name", "bad fraction").await;
    set_value(c, "#f-fraction", "1.5").await;
    choose_model(c, "theory").await;
    submit(c).await;
    let msg = wait_js(
        c,
        "document.querySelector('#err-fraction').textContent",
        short,
        "the fraction error",
    )
    .await;
    let msg = msg.as_str().unwrap_or("").to_string();
    assert!(msg.contains("1.5"), "server message names the value: {msg}");
    assert_eq!(
        js(
            c,
            "const i = document.querySelector('#f-fraction'), e = document.querySelector('#err-fraction'); \
             return [i.getAttribute('aria-invalid'), i.closest('.field') === e.closest('.field'), \
                     document.activeElement === i, getComputedStyle(e).display !== 'none', \
                     document.querySelector('#err-form').textContent]"
        )
        .await,
        json!(["true", true, true, true, ""]),
        "error beside the field, field marked invalid and focused"
    );
    eprintln!("bad fraction: {msg}");
    save_screenshot(c, "bad-fraction-1280x800.png").await;

    // The predict panel shows only when the server has the predict route, and then answers
    // for the slider's fraction.
    let route = reqwest::get(format!("{base}/api/predict?montmorillonite_fraction=0.3"))
        .await
        .map_err(|e| e.to_string())?;
    if route.status().is_success() {
        wait_js(
            c,
            "!document.querySelector('#predict').hidden",
            short,
            "the predict panel",
        )
        .await;
        js(
            c,
            "const s = document.querySelector('#p-fraction'); s.value = '0.6'; \
             s.dispatchEvent(new Event('input', {bubbles: true})); return true",
        )
        .await;
        let shown = wait_js(
            c,
            "document.querySelector('#p-fraction-out').textContent === '0.60' \
             && document.querySelector('.predict-out').dataset.fraction === '0.6' \
             && /^[0-9.]+/.test(document.querySelector('#p-cc').textContent) \
             && document.querySelector('#p-source').textContent !== '–' \
             && (document.querySelector('#p-source').textContent.startsWith('dem') \
                 || document.querySelector('#p-notes li') !== null) \
             && [document.querySelector('#p-cc').textContent, document.querySelector('#p-source').textContent, \
                 document.querySelector('#p-notes').textContent]",
            short,
            "a prediction for fraction 0.6, with its notes unless it rests on runs at 0.6",
        )
        .await;
        eprintln!("predict at 0.6: {shown}");
        save_element_screenshot(c, "#predict", "predict.png").await;
        // A prediction whose runs include estimates says so: the server's answer for 0.7,
        // with its estimate counts replaced on the way to the page (a live run that misses
        // stages would take minutes), must show the larger count beside the source.
        js(
            c,
            "if (!window.realFetch) { window.realFetch = window.fetch; } \
             window.fetch = async (url, opts) => { \
               const r = await window.realFetch(url, opts); \
               if (!String(url).includes('/api/predict')) return r; \
               const d = await r.json(); \
               d.source = 'dem'; d.runs = 3; d.estimates = {cc: 2, cs: 1}; \
               return new Response(JSON.stringify(d), \
                 {status: r.status, headers: {'content-type': 'application/json'}}); \
             }; \
             const s = document.querySelector('#p-fraction'); s.value = '0.7'; \
             s.dispatchEvent(new Event('input', {bubbles: true})); return true",
        )
        .await;
        let flagged = wait_js(
            c,
            "document.querySelector('.predict-out').dataset.fraction === '0.7' \
             && document.querySelector('#p-source').textContent",
            short,
            "a prediction for fraction 0.7",
        )
        .await;
        let flagged = flagged.as_str().unwrap_or("").to_string();
        assert!(
            flagged.starts_with("dem (3 DEM runs)")
                && flagged.contains("2 of them an estimate")
                && flagged.contains("did not converge"),
            "estimate counts not shown: {flagged:?}"
        );
        eprintln!("predict with estimates: {flagged}");
        js(
            c,
            "window.fetch = window.realFetch; \
             const s = document.querySelector('#p-fraction'); s.value = '0.6'; \
             s.dispatchEvent(new Event('input', {bubbles: true})); return true",
        )
        .await;
        let source = shown[1].as_str().unwrap_or("").replace('\'', "\\'");
        wait_js(
            c,
            &format!(
                "document.querySelector('.predict-out').dataset.fraction === '0.6' \
                 && document.querySelector('#p-source').textContent === '{source}'"
            ),
            short,
            "the prediction for 0.6 again, as the server gives it",
        )
        .await;
        // Refine queues a DEM run at that fraction; it shows up in the job list.
        c.find(Locator::Css("#p-refine"))
            .await
            .map_err(|e| e.to_string())?
            .click()
            .await
            .map_err(|e| e.to_string())?;
        let queued = wait_js(
            c,
            "/^Queued \\d+ DEM run/.test(document.querySelector('#p-refine-status').textContent) \
             && [...document.querySelectorAll('#job-rows tr')].find(r => r.cells[1].textContent === '0.6' \
                  && r.cells[3].textContent === 'dem')?.dataset.id",
            short,
            "the refine run in the job list",
        )
        .await;
        let queued = queued.as_str().unwrap_or("").to_string();
        let stop = reqwest::Client::new()
            .post(format!("{base}/api/jobs/{queued}/cancel"))
            .bearer_auth(TOKEN)
            .send()
            .await
            .map_err(|e| e.to_string())?;
        eprintln!("refine queued {queued}; cancelled it: {}", stop.status());
    } else {
        assert_eq!(
            js(c, "return document.querySelector('#predict').hidden").await,
            json!(true),
            "no predict route ({}), no predict panel",
            route.status()
        );
        eprintln!("predict route answers {}: panel hidden", route.status());
    }

    // Phone width: no horizontal scrolling, the job view still readable.
    c.goto(&format!("{base}/#/jobs/{dem}"))
        .await
        .map_err(|e| e.to_string())?;
    set_viewport(c, 390, 844).await;
    wait_js(
        c,
        "document.querySelectorAll('#plot svg .point').length > 0",
        short,
        "the job view at phone width",
    )
    .await;
    check_no_overflow(c, "phone width").await;
    js(
        c,
        "document.querySelector('#job-view').scrollIntoView(); return true",
    )
    .await;
    save_screenshot(c, "job-view-phone.png").await;
    Ok(())
}

fn dedup(v: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for &x in v {
        if out.last() != Some(&x) {
            out.push(x);
        }
    }
    out
}
