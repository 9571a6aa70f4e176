//! `treadgauge plc-status` against a running daemon: the binary reads the registers over Modbus
//! TCP and prints what the daemon published, in words and as JSON; an unreachable daemon is an
//! error naming the peer.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

mod support;

use treadgauge::daemon::RunOptions;

const BIN: &str = env!("CARGO_BIN_EXE_treadgauge");

fn demo_config(dir: &Path) -> std::path::PathBuf {
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/demo");
    support::write_file(
        dir,
        "recipe.toml",
        "id = 7\n[length]\nnominal_mm = 150.17\n[width]\nnominal_mm = 37.0\n[thickness]\nnominal_mm = 25.98\n",
    );
    support::write_file(
        dir,
        "treadgauge.toml",
        &format!(
            "recipe = \"recipe.toml\"\n[replay]\nrecording = \"{}\"\npace = \"recorded\"\nloop = true\n\
             [measure.disparity]\nbaseline_mm = 75.0\nsubpixel_steps = 8\n[plc]\nbind = \"127.0.0.1:0\"\n",
            demo.display()
        ),
    )
}

fn plc_status(args: &[&str]) -> std::process::Output {
    Command::new(BIN)
        .arg("plc-status")
        .args(args)
        .output()
        .expect("run treadgauge plc-status")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn plc_status_prints_what_the_daemon_published() {
    let dir = tempfile::tempdir().expect("tempdir");
    let config = demo_config(dir.path());
    let daemon = support::start_daemon(&config, RunOptions::default()).await;
    let mut pieces = daemon.subscribe();
    let first = tokio::time::timeout(Duration::from_secs(20), pieces.recv())
        .await
        .expect("a piece within 20 s")
        .expect("published");
    let address = daemon.modbus_addr().to_string();

    // Nobody acknowledges, so the first result stays shown (buffered mode).
    let json = tokio::task::spawn_blocking({
        let address = address.clone();
        move || plc_status(&[&address, "--json"])
    })
    .await
    .expect("join");
    assert!(
        json.status.success(),
        "{}",
        String::from_utf8_lossy(&json.stderr)
    );
    let read: serde_json::Value = serde_json::from_slice(&json.stdout).expect("one JSON object");
    let result = &read["result"];
    assert_eq!(result["result_seq"], u64::from(first.published.seq));
    assert_eq!(result["result_seq_tail"], u64::from(first.published.seq));
    assert_eq!(result["piece_no"], u64::from(first.published.piece_no));
    assert_eq!(result["recipe_id"], 7);
    let length_mm = first.dimensions.expect("valid piece").into_array()[0];
    let shown = result["length"]["mm"].as_f64().expect("length mm");
    assert!((shown - length_mm).abs() < 0.001, "{shown} vs {length_mm}");
    assert_eq!(read["diagnostics"]["map_version"], "1.2");
    assert_eq!(
        read["diagnostics"]["software_version"],
        env!("CARGO_PKG_VERSION")
    );
    assert_eq!(read["diagnostics"]["active_recipe_id"], 7);
    assert!(
        result["status"]
            .as_array()
            .expect("status names")
            .iter()
            .any(|name| name == "result_available")
    );

    let text = tokio::task::spawn_blocking(move || plc_status(&[&address]))
        .await
        .expect("join");
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains(&format!("result seq {}", first.published.seq)),
        "{text}"
    );
    assert!(text.contains("recipe 7 (applied)"), "{text}");
    assert!(text.contains(&format!("{length_mm:.3} mm")), "{text}");
    daemon.shutdown().await;
}

#[test]
fn an_unreachable_daemon_is_an_error_naming_it() {
    // A port nothing listens on: bind one, learn it, close it.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("free port")
        .port();
    let address = format!("127.0.0.1:{port}");
    let out = plc_status(&[&address]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(&address), "{stderr}");
    let out = plc_status(&["not-an-address"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("not-an-address"));
}
