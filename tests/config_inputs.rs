//! Hostile and mistaken configuration inputs, as `check-config` and `run` meet them (issue 26,
//! items 6 to 8): every file a configuration names is refused fast when it is a device, a
//! FIFO, a directory or too large, naming the configuration and the key; secrets (a broker
//! address's credentials, the value of a mistyped `password` key) never appear in a message;
//! `check-config` refuses what `run` refuses, in one line naming file and field.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Longer than any refusal takes: a command still running then has hung (as `/dev/zero` as a
/// recipe once did).
const FAST: Duration = Duration::from_secs(20);

/// What a finished command said.
struct Said {
    ok: bool,
    stderr: String,
    took: Duration,
}

/// Runs treadgauge with `args`, killing it when it takes longer than [`FAST`].
fn treadgauge(args: &[&std::ffi::OsStr]) -> Said {
    let started = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the treadgauge binary runs");
    loop {
        if child.try_wait().expect("wait").is_some() {
            break;
        }
        if started.elapsed() > FAST {
            let _ = child.kill();
            let _ = child.wait();
            panic!("treadgauge {args:?} still running after {FAST:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let output = child.wait_with_output().expect("output");
    Said {
        ok: output.status.success(),
        stderr: String::from_utf8_lossy(&output.stderr).into_owned(),
        took: started.elapsed(),
    }
}

/// `check-config FILE` and `run --config FILE --no-loop`: what each said.
fn both(config: &Path) -> [(&'static str, Said); 2] {
    [
        (
            "check-config",
            treadgauge(&["check-config".as_ref(), config.as_os_str()]),
        ),
        (
            "run",
            treadgauge(&[
                "run".as_ref(),
                "--config".as_ref(),
                config.as_os_str(),
                "--no-loop".as_ref(),
            ]),
        ),
    ]
}

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// A configuration over the demo recording, with the recipe `recipe` and `extra` appended.
fn config_with(dir: &Path, recipe: &Path, extra: &str) -> PathBuf {
    // Top-level keys (`belt_reference = …`) in `extra` go before the first table.
    let (top, tables) = match extra.find('[') {
        Some(table) => extra.split_at(table),
        None => (extra, ""),
    };
    let text = format!(
        "recipe = {recipe:?}\n{top}\n[replay]\nrecording = {:?}\n[plc]\nbind = \"127.0.0.1:0\"\n\
         {tables}\n",
        repo("tests/data/demo"),
    );
    let path = dir.join("treadgauge.toml");
    std::fs::write(&path, text).expect("write the configuration");
    path
}

fn config(dir: &Path, extra: &str) -> PathBuf {
    config_with(dir, &repo("config/recipe-aliquot.toml"), extra)
}

/// Both commands refuse `config` fast, in one line that holds every one of `expected`.
fn assert_refused(config: &Path, expected: &[&str]) {
    for (command, said) in both(config) {
        assert!(!said.ok, "{command} accepted {}", config.display());
        assert!(said.took < FAST, "{command} took {:?}", said.took);
        let text = said.stderr.trim_end();
        assert_eq!(text.lines().count(), 1, "{command}: not one line: {text}");
        for part in expected {
            assert!(text.contains(part), "{command}: `{part}` not in: {text}");
        }
    }
}

/// Both commands refuse `config` without `secret` anywhere in what they say.
fn assert_refused_without(config: &Path, secret: &str) -> String {
    let mut said_last = String::new();
    for (command, said) in both(config) {
        assert!(!said.ok, "{command} accepted it");
        assert!(
            !said.stderr.contains(secret),
            "{command} showed the secret: {}",
            said.stderr
        );
        assert_eq!(said.stderr.trim_end().lines().count(), 1, "{}", said.stderr);
        said_last = said.stderr;
    }
    said_last
}

#[test]
fn a_device_as_recipe_is_refused_fast_by_check_config_and_run() {
    let dir = tempfile::tempdir().expect("tempdir");
    let config = config_with(dir.path(), Path::new("/dev/zero"), "");
    let file = config.display().to_string();
    assert_refused(
        &config,
        &[
            &file,
            ": recipe: /dev/zero: a character device, not a regular file",
        ],
    );
}

#[test]
fn a_folder_fifo_or_huge_file_as_recipe_names_the_file_and_the_field() {
    let dir = tempfile::tempdir().expect("tempdir");
    let folder = dir.path().join("recipes");
    std::fs::create_dir(&folder).expect("mkdir");
    let config = config_with(dir.path(), &folder, "");
    let file = config.display().to_string();
    let folder_shown = format!("recipe: {}: a directory", folder.display());
    assert_refused(&config, &[&file, &folder_shown]);

    let huge = dir.path().join("huge.toml");
    std::fs::File::create(&huge)
        .and_then(|f| f.set_len(5 << 30))
        .expect("a sparse 5 GiB file");
    let config = config_with(dir.path(), &huge, "");
    assert_refused(
        &config,
        &[&file, "recipe: ", "5.0 GiB, more than a recipe may have"],
    );

    let fifo = dir.path().join("fifo.toml");
    if Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .is_ok_and(|s| s.success())
    {
        let config = config_with(dir.path(), &fifo, "");
        assert_refused(&config, &[&file, "recipe: ", "a FIFO, not a regular file"]);
    }
}

#[test]
fn the_configuration_itself_is_size_checked() {
    let said = treadgauge(&["check-config".as_ref(), "/dev/zero".as_ref()]);
    assert!(!said.ok);
    assert_eq!(
        said.stderr.trim_end(),
        "treadgauge: /dev/zero: a character device, not a regular file (configuration file expected)"
    );
    let dir = tempfile::tempdir().expect("tempdir");
    let big = dir.path().join("big.toml");
    std::fs::write(&big, format!("# {}\n", "x".repeat(2 << 20))).expect("write");
    let said = treadgauge(&["check-config".as_ref(), big.as_os_str()]);
    assert!(
        said.stderr
            .contains("2.0 MiB, more than a configuration file may have (1.0 MiB)"),
        "{}",
        said.stderr
    );
}

#[test]
fn every_other_file_the_configuration_names_is_refused_by_its_key() {
    let dir = tempfile::tempdir().expect("tempdir");
    let pw = dir.path().join("pw");
    std::fs::write(&pw, "hunter2\n").expect("write");
    for (extra, field) in [
        (
            "belt_reference = \"/dev/zero\"",
            "belt_reference: /dev/zero",
        ),
        ("calibration = \"/dev/zero\"", "calibration: /dev/zero"),
        (
            "[measure]\nmaster = \"/dev/zero\"",
            "measure.master: /dev/zero",
        ),
        (
            "[store]\npath = \"db\"\n[mqtt]\nbroker = \"mqtt://127.0.0.1\"\nline = \"L\"\n\
             station = \"S\"\nusername = \"u\"\npassword_file = \"/dev/zero\"",
            "mqtt.password_file /dev/zero",
        ),
        (
            "[store]\npath = \"db\"\n[mqtt]\nbroker = \"mqtts://127.0.0.1\"\nline = \"L\"\n\
             station = \"S\"\nca_file = \"/dev/zero\"",
            "mqtt.ca_file /dev/zero",
        ),
    ] {
        let config = config(dir.path(), extra);
        let file = config.display().to_string();
        assert_refused(&config, &[&file, field, "a character device"]);
    }
}

#[test]
fn broker_credentials_are_never_shown() {
    let dir = tempfile::tempdir().expect("tempdir");
    for broker in [
        "mqtt://gauge:hunter2-b7@plant:1883",
        "tcp://gauge:hunter2-b7@plant:1883",
        "mqtts://hunter2-b7@plant",
    ] {
        let config = config(
            dir.path(),
            &format!(
                "[store]\npath = \"db\"\n[mqtt]\nbroker = \"{broker}\"\nline = \"L\"\nstation = \"S\""
            ),
        );
        let said = assert_refused_without(&config, "hunter2-b7");
        assert!(said.contains("mqtt.broker"), "{said}");
    }
}

#[test]
fn toml_errors_never_quote_a_secret_value() {
    let dir = tempfile::tempdir().expect("tempdir");
    for mqtt in [
        // A mistyped key: `password` instead of `password_file`.
        "password = \"hunter2-t9\"",
        // A syntax error on the secret's line.
        "password = \"hunter2-t9",
        "token = hunter2-t9",
        // A syntax error on the broker's line, credentials in the address.
        "broker2 = \"mqtt://gauge:hunter2-t9@plant\" oops",
    ] {
        let config = config(
            dir.path(),
            &format!(
                "[store]\npath = \"db\"\n[mqtt]\nbroker = \"mqtt://plant\"\nline = \"L\"\n\
                 station = \"S\"\n{mqtt}"
            ),
        );
        let said = assert_refused_without(&config, "hunter2-t9");
        assert!(said.contains(&format!("{}:", config.display())), "{said}");
    }
}

#[test]
fn toml_errors_are_one_line_with_file_line_and_column() {
    let dir = tempfile::tempdir().expect("tempdir");
    // A key mistyped in `[plc]`, the last table.
    let config = config(dir.path(), "");
    let text = std::fs::read_to_string(&config).expect("read");
    let line = text.lines().count() + 1;
    std::fs::write(&config, format!("{text}fifo = 3\n")).expect("write");
    let said = treadgauge(&["check-config".as_ref(), config.as_os_str()]);
    let expected = format!(
        "treadgauge: {}:{line}:1: unknown field `fifo`",
        config.display()
    );
    assert!(said.stderr.starts_with(&expected), "{}", said.stderr);
    assert_eq!(said.stderr.trim_end().lines().count(), 1, "{}", said.stderr);
}

#[test]
fn check_config_refuses_what_run_refuses() {
    let dir = tempfile::tempdir().expect("tempdir");
    let long = "e".repeat(200_000);
    for (extra, expected) in [
        (
            "[store]\npath = \"/dev/null\"",
            "store.path: /dev/null is not a regular file",
        ),
        ("[store]\npath = \"/\"", "store.path: / is a directory"),
        (
            "[log]\nlevel = \"[[[\"",
            "log.level: `[[[` is not a log filter",
        ),
    ] {
        let config = config(dir.path(), extra);
        assert_refused(&config, &[expected]);
    }
    // `[plc]` is in the base configuration: the page's bind is compared with it.
    let text = std::fs::read_to_string(config(dir.path(), "")).expect("read");
    let same = dir.path().join("same.toml");
    std::fs::write(
        &same,
        text.replace("127.0.0.1:0", "127.0.0.1:5999") + "[http]\nbind = \"0.0.0.0:5999\"\n",
    )
    .expect("write");
    assert_refused(
        &same,
        &["http.bind: 0.0.0.0:5999 takes the port of plc.bind 127.0.0.1:5999"],
    );
    let config = config(dir.path(), &format!("[evidence]\ndir = \"{long}\""));
    for (command, said) in both(&config) {
        assert!(!said.ok, "{command}");
        assert!(
            said.stderr.contains("evidence.dir: `eeee"),
            "{}",
            said.stderr
        );
        assert!(
            said.stderr.len() < 1000,
            "{command}: {} bytes",
            said.stderr.len()
        );
    }
}

#[test]
fn a_store_directory_that_cannot_be_written_is_refused() {
    use std::os::unix::fs::PermissionsExt as _;
    let dir = tempfile::tempdir().expect("tempdir");
    let locked = dir.path().join("locked");
    std::fs::create_dir(&locked).expect("mkdir");
    std::fs::set_permissions(&locked, std::fs::Permissions::from_mode(0o555)).expect("chmod");
    if std::fs::write(locked.join("probe"), "").is_ok() {
        // Root writes anywhere: nothing to see here.
        return;
    }
    let config = config(dir.path(), "[store]\npath = \"locked/treadgauge.db\"");
    assert_refused(&config, &["store.path: the directory", "cannot be written"]);
}

#[test]
fn a_good_configuration_still_passes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let config = config(
        dir.path(),
        "[store]\npath = \"state/treadgauge.db\"\n[evidence]\ndir = \"state/evidence\"\n\
         [http]\nbind = \"127.0.0.1:0\"\n[log]\nlevel = \"treadgauge=debug,warn\"",
    );
    std::fs::create_dir(dir.path().join("state")).expect("mkdir");
    let said = treadgauge(&["check-config".as_ref(), config.as_os_str()]);
    assert!(said.ok, "{}", said.stderr);
}

#[test]
fn the_mqtt_backlog_cap_is_checked() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mqtt = |cap: &str| {
        config(
            dir.path(),
            &format!(
                "[store]\npath = \"treadgauge.db\"\n[mqtt]\nbroker = \"mqtt://127.0.0.1:1\"\n\
                 line = \"L1\"\nstation = \"g1\"\nmax_backlog_rows = {cap}"
            ),
        )
    };
    assert_refused(&mqtt("0"), &["mqtt.max_backlog_rows: must be at least 1"]);
    assert_refused(&mqtt("-5"), &["treadgauge.toml:13:", "expected u64"]);
    let said = treadgauge(&["check-config".as_ref(), mqtt("100000").as_os_str()]);
    assert!(said.ok, "{}", said.stderr);
}
