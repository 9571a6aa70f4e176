//! The status page while the daemon runs: a short conveyor replay with `[http] bind =
//! "127.0.0.1:0"`, then an HTTP client reads `/`, `/api/status`, `/api/results`, `/metrics`,
//! `/last.png` and the charts, and checks that nothing but GET and HEAD is served; once with
//! the result store, once in memory; and once in a real headless browser (Debian's
//! `chromium`), whose screenshot is kept in the target directory for a person to look at.

mod support;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use treadgauge::daemon::{Daemon, RunOptions};
use treadgauge::store::ResultRecord;
use treadgauge::synth::SynthOptions;

const PIECES: usize = 5;
/// The daemon stops after this many.
const PUBLISHED: usize = 4;

/// A conveyor of `PIECES` aliquots, every third out of tolerance.
fn conveyor(dir: &Path) -> PathBuf {
    let scene = support::depth_only(SynthOptions {
        conveyor: true,
        fps: 10.0,
        speed_mm_s: 500.0,
        gap_mm: 450.0,
        pieces: PIECES as u32,
        reject_every: 3,
        seed: 14,
        ..support::aliquot()
    });
    support::write_recording(dir, "conveyor", scene).0
}

/// A configuration replaying `recording` once, fast, with the status page on a free port and
/// (`with_store`) the result store.
fn write_config(dir: &Path, recording: &Path, with_store: bool) -> PathBuf {
    support::write_file(
        dir,
        "recipe.toml",
        "id = 3\nname = \"aliquot 150\"\n[length]\nnominal_mm = 150.17\n[width]\nnominal_mm = 37.0\n\
         [thickness]\nnominal_mm = 25.98\n",
    );
    let store = if with_store {
        "[store]\npath = \"results.db\"\n"
    } else {
        ""
    };
    support::write_file(
        dir,
        "treadgauge.toml",
        &format!(
            "recipe = \"recipe.toml\"\n[replay]\nrecording = \"{}\"\npace = \"fast\"\nloop = false\n\
             [measure.disparity]\nbaseline_mm = 75.0\nsubpixel_steps = 8\n[plc]\nbind = \"127.0.0.1:0\"\n\
             fifo_depth = 64\n[service]\ndrain_s = 0.0\n[http]\nbind = \"127.0.0.1:0\"\nrefresh_s = 0\n{store}",
            recording.display()
        ),
    )
}

/// The daemon after it published `PUBLISHED` pieces (it serves on until stopped), with the
/// records it broadcast, oldest first (the first may be missing: the worker can publish before
/// the test subscribes).
async fn replayed(config: &Path) -> (Daemon, Vec<Arc<ResultRecord>>) {
    // Stopping at a piece count (not at the recording's end, after which the worker still
    // drains the channel) leaves nothing published while the test reads.
    let options = RunOptions {
        max_pieces: Some(PUBLISHED as u64),
        ..support::replay_once()
    };
    let daemon = support::start_daemon(config, options).await;
    let mut pieces = daemon.subscribe();
    let mut stop = daemon.stop_reason();
    tokio::time::timeout(Duration::from_secs(120), stop.wait_for(|r| r.is_some()))
        .await
        .expect("the replay ends within 2 min")
        .expect("stop reason");
    let mut records = Vec::new();
    while let Ok(piece) = pieces.try_recv() {
        records.push(piece.record);
    }
    (daemon, records)
}

/// An answer: status, Content-Type, body.
struct Answer {
    status: u16,
    content_type: String,
    body: Vec<u8>,
}

impl Answer {
    fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }
}

/// `method` on `url`, off the runtime (ureq blocks); errors statuses are answers too.
async fn request(method: &'static str, url: String) -> Answer {
    tokio::task::spawn_blocking(move || {
        let agent: ureq::Agent = ureq::Agent::config_builder()
            .http_status_as_error(false)
            .timeout_global(Some(Duration::from_secs(20)))
            .build()
            .into();
        let response = match method {
            "GET" => agent.get(&url).call(),
            "HEAD" => agent.head(&url).call(),
            "POST" => agent.post(&url).send_empty(),
            "DELETE" => agent.delete(&url).call(),
            other => panic!("no such method in this test: {other}"),
        };
        let mut response = response.unwrap_or_else(|e| panic!("{method} {url}: {e}"));
        let content_type = response
            .headers()
            .get("content-type")
            .and_then(|v| v.to_str().ok())
            .unwrap_or("")
            .to_owned();
        Answer {
            status: response.status().as_u16(),
            content_type,
            body: response.body_mut().read_to_vec().expect("body"),
        }
    })
    .await
    .expect("request task")
}

async fn get(base: &str, path: &str) -> Answer {
    request("GET", format!("{base}{path}")).await
}

fn base_url(daemon: &Daemon) -> String {
    format!("http://{}", daemon.http_addr().expect("[http] is on"))
}

/// Every line of the exposition is a comment or `name{labels} value`; returns the samples.
fn parse_metrics(text: &str) -> Vec<(String, f64)> {
    text.lines()
        .filter(|line| !line.starts_with('#') && !line.is_empty())
        .map(|line| {
            let (name, value) = line.rsplit_once(' ').unwrap_or_else(|| panic!("{line}"));
            let bare = name.split('{').next().unwrap_or("");
            assert!(
                !bare.is_empty()
                    && bare
                        .chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == ':'),
                "metric name in `{line}`"
            );
            if let Some(labels) = name.strip_prefix(bare) {
                assert!(
                    labels.is_empty() || (labels.starts_with('{') && labels.ends_with('}')),
                    "labels in `{line}`"
                );
            }
            let value: f64 = value
                .parse()
                .unwrap_or_else(|_| panic!("value in `{line}`"));
            (name.to_owned(), value)
        })
        .collect()
}

fn sample(samples: &[(String, f64)], name: &str) -> f64 {
    samples
        .iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("{name} in {samples:?}"))
        .1
}

/// Equal, but for the last bits of the spreads: serde_json's default float parser may miss the
/// shortest representation's value by an ulp.
fn assert_same(served: &ResultRecord, expected: &ResultRecord) {
    let close = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) => (a - b).abs() <= 1e-12 * b.abs().max(1.0),
        (a, b) => a == b,
    };
    let (s, e) = (&served.spread_mm, &expected.spread_mm);
    assert!(
        s.iter().zip(e.values()).all(|((_, s), e)| close(*s, *e)),
        "{s:?} vs {e:?}"
    );
    let mut served = served.clone();
    served.spread_mm = expected.spread_mm;
    assert_eq!(&served, expected);
}

fn is_png(body: &[u8]) -> bool {
    body.starts_with(b"\x89PNG\r\n\x1a\n") && image::load_from_memory(body).is_ok()
}

async fn check_the_page(base: &str, records: &[Arc<ResultRecord>], published: usize) {
    let page = get(base, "/").await;
    assert_eq!(page.status, 200);
    assert!(
        page.content_type.starts_with("text/html"),
        "{}",
        page.content_type
    );
    let html = page.text();
    for needle in [
        "<table id=\"results\"",
        "Camera",
        "PLC link",
        "Measuring",
        "aliquot 150",
        "MQTT",
        "not configured",
        "Cpk",
        "/last.png",
        "/chart/",
    ] {
        assert!(html.contains(needle), "`{needle}` on the page:\n{html}");
    }
    let rows =
        html.matches("<tr class=\"pass\"").count() + html.matches("<tr class=\"fail\"").count();
    assert_eq!(rows, published, "one table row per piece");
    let last = records.last().expect("a piece");
    assert!(html.contains(&format!("piece {} · seq {}", last.piece_no, last.seq)));
    assert!(!html.contains("<script"), "no JavaScript");
}

async fn check_the_api(base: &str, records: &[Arc<ResultRecord>], published: usize) {
    let results = get(base, "/api/results?limit=3").await;
    assert_eq!(results.status, 200);
    assert!(results.content_type.starts_with("application/json"));
    let served: Vec<ResultRecord> = serde_json::from_slice(&results.body).expect("records");
    let newest_first: Vec<&ResultRecord> = records.iter().rev().take(3).map(|r| &**r).collect();
    assert_eq!(served.len(), 3);
    for (served, expected) in served.iter().zip(newest_first) {
        assert_same(served, expected);
    }
    let all: Vec<ResultRecord> =
        serde_json::from_slice(&get(base, "/api/results").await.body).expect("records");
    assert_eq!(all.len(), published);
    let passed = all.iter().filter(|r| r.pass).count();
    for bad in ["limit=abc", "limit=0", "limit=100000", "colour=red"] {
        let answer = get(base, &format!("/api/results?{bad}")).await;
        assert_eq!(answer.status, 400, "{bad}");
        assert!(!answer.text().is_empty(), "a 400 says why");
    }
    let status: serde_json::Value =
        serde_json::from_slice(&get(base, "/api/status").await.body).expect("status");
    assert_eq!(status["recipe"]["id"], 3);
    assert_eq!(status["recipe"]["name"], "aliquot 150");
    assert_eq!(status["pieces_total"], published);
    assert_eq!(status["shift"]["pieces"], published);
    // `no_frames` once the replay has reached its end, as a stalled camera would.
    let camera = status["camera"]["state"].as_str().unwrap_or("");
    assert!(["ok", "no_frames"].contains(&camera), "{camera}");
    assert_eq!(status["measuring"], true);
    assert!(status["mqtt_backlog"].is_null());
    assert_eq!(status["shift"]["passed"], passed);
}

/// The pieces published and failed, from `/api/results` (the store's or memory's).
async fn counted(base: &str) -> (usize, usize) {
    let all: Vec<ResultRecord> =
        serde_json::from_slice(&get(base, "/api/results?limit=1000").await.body).expect("records");
    (all.len(), all.iter().filter(|r| !r.pass).count())
}

async fn check_metrics_and_methods(base: &str, pieces: usize, failed: usize) {
    let metrics = get(base, "/metrics").await;
    assert_eq!(metrics.status, 200);
    let samples = parse_metrics(&metrics.text());
    assert_eq!(sample(&samples, "treadgauge_pieces_total"), pieces as f64);
    assert_eq!(
        sample(&samples, "treadgauge_pieces_failed_total"),
        failed as f64
    );
    assert_eq!(
        sample(&samples, "treadgauge_verdict_latency_seconds_count"),
        pieces as f64
    );
    assert!(sample(&samples, "treadgauge_frame_latency_seconds_count") > 0.0);
    for name in [
        "treadgauge_camera_fps",
        "treadgauge_frames_dropped_total",
        "treadgauge_results_dropped_total",
        "treadgauge_store_backlog",
    ] {
        sample(&samples, name);
    }
    for path in ["/", "/api/results", "/metrics", "/last.png"] {
        for method in ["POST", "DELETE"] {
            let answer = request(method, format!("{base}{path}")).await;
            assert_eq!(answer.status, 405, "{method} {path}");
        }
        let head = request("HEAD", format!("{base}{path}")).await;
        assert_eq!(head.status, 200, "HEAD {path}");
        assert!(head.body.is_empty());
    }
    assert_eq!(get(base, "/nothing-here").await.status, 404);
    assert_eq!(get(base, "/chart/depth.png").await.status, 404);
}

async fn check_pictures(base: &str) {
    let last = get(base, "/last.png").await;
    assert_eq!(
        (last.status, last.content_type.as_str()),
        (200, "image/png")
    );
    assert!(is_png(&last.body), "/last.png is a PNG");
    for dimension in ["length", "width", "thickness"] {
        let chart = get(base, &format!("/chart/{dimension}.png")).await;
        assert_eq!(chart.status, 200);
        assert!(is_png(&chart.body), "{dimension} chart is a PNG");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_the_api_and_the_metrics_with_the_store() {
    let dir = tempfile::tempdir().expect("tempdir");
    let recording = conveyor(dir.path());
    let config = write_config(dir.path(), &recording, true);
    let (daemon, records) = replayed(&config).await;
    assert!(records.len() >= 3, "{} pieces", records.len());
    assert!(
        records.iter().all(|r| r.id > 0),
        "stored records carry their row"
    );
    let base = base_url(&daemon);
    let (published, failed) = counted(&base).await;
    assert!(
        failed > 0 && failed < published,
        "{failed} of {published} fail"
    );
    check_the_page(&base, &records, published).await;
    check_the_api(&base, &records, published).await;
    check_metrics_and_methods(&base, published, failed).await;
    check_pictures(&base).await;
    let outcome = daemon.stop().await;
    assert_eq!(
        outcome.pieces as usize, published,
        "metrics = pieces published"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_a_store_the_results_come_from_memory() {
    let dir = tempfile::tempdir().expect("tempdir");
    let recording = conveyor(dir.path());
    let config = write_config(dir.path(), &recording, false);
    let (daemon, records) = replayed(&config).await;
    assert!(records.len() >= 3 && records.iter().all(|r| r.id == 0));
    let base = base_url(&daemon);
    let (published, failed) = counted(&base).await;
    check_the_api(&base, &records, published).await;
    check_metrics_and_methods(&base, published, failed).await;
    let outcome = daemon.stop().await;
    assert_eq!(
        outcome.pieces as usize, published,
        "metrics = pieces published"
    );
}

#[test]
fn a_taken_address_is_a_start_error_naming_it() {
    let taken = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let addr = taken.local_addr().expect("addr");
    let dir = tempfile::tempdir().expect("tempdir");
    let recording = conveyor(dir.path());
    let config = write_config(dir.path(), &recording, false);
    let text = std::fs::read_to_string(&config).expect("read");
    let text = text.replace(
        "[http]\nbind = \"127.0.0.1:0\"",
        &format!("[http]\nbind = \"{addr}\""),
    );
    std::fs::write(&config, text).expect("write");
    let loaded = treadgauge::config::DaemonConfig::load(&config).expect("config");
    let runtime = tokio::runtime::Runtime::new().expect("runtime");
    let started = runtime.block_on(Daemon::start(&loaded, support::replay_once()));
    let err = started.err().expect("the start fails").to_string();
    assert!(err.starts_with(&format!("http.bind {addr}: ")), "{err}");
}

/// Debian's chromium, or `None` (then the test says so and passes: CI installs it).
fn chromium() -> Option<PathBuf> {
    ["chromium", "chromium-browser"]
        .iter()
        .map(|name| Path::new("/usr/bin").join(name))
        .find(|path| path.is_file())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_page_in_a_headless_browser() {
    let Some(browser) = chromium() else {
        println!("skipped: no chromium in /usr/bin (apt-get install chromium)");
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let recording = conveyor(dir.path());
    let config = write_config(dir.path(), &recording, true);
    let (daemon, _) = replayed(&config).await;
    let screenshot = Path::new(env!("CARGO_TARGET_TMPDIR")).join("web-status-page.png");
    let _ = std::fs::remove_file(&screenshot);
    let url = base_url(&daemon) + "/";
    // The pictures beside the screenshot, for the person who looks at it.
    for (path, file) in [
        ("/chart/length.png", "web-chart-length.png"),
        ("/last.png", "web-last.png"),
    ] {
        let body = get(&base_url(&daemon), path).await.body;
        std::fs::write(Path::new(env!("CARGO_TARGET_TMPDIR")).join(file), body).expect("write");
    }
    let profile = dir.path().join("chromium-profile");
    let mut command = std::process::Command::new(browser);
    command.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--hide-scrollbars",
        "--window-size=1280,1000",
    ]);
    command.arg(format!("--user-data-dir={}", profile.display()));
    command.arg(format!("--screenshot={}", screenshot.display()));
    command.arg(&url);
    let out = tokio::task::spawn_blocking(move || command.output())
        .await
        .expect("task")
        .expect("chromium runs");
    daemon.stop().await;
    assert!(
        screenshot.is_file(),
        "chromium wrote no screenshot: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let image = image::open(&screenshot).expect("a PNG").to_rgb8();
    assert_eq!(image.dimensions(), (1280, 1000));
    let first = *image.get_pixel(0, 0);
    let differing = image.pixels().filter(|p| **p != first).count();
    assert!(
        differing > 1280 * 1000 / 20,
        "the screenshot is nearly blank ({differing} pixels differ)"
    );
    println!("screenshot: {}", screenshot.display());
}
