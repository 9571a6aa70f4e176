//! The command line as a user meets it: the binary run as a child process, its exit status,
//! stdout and stderr. Errors name their file and say each reason once, numeric options refuse
//! nonsense, `check-config` takes its file either way, and progress bars stay off captured
//! output.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn treadgauge(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the treadgauge binary runs")
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// A daemon configuration over the demo recording with `extra` appended, in `dir`.
fn demo_config(dir: &Path, extra: &str) -> PathBuf {
    let text = format!(
        "recipe = {:?}\n\n[replay]\nrecording = {:?}\n\n{extra}\n",
        repo("config/recipe-aliquot.toml"),
        repo("tests/data/demo"),
    );
    let path = dir.join("treadgauge.toml");
    std::fs::write(&path, text).expect("write the configuration");
    path
}

fn assert_said_once(output: &Output, reason: &str) {
    let text = stderr(output);
    assert!(!output.status.success(), "succeeded: {text}");
    assert_eq!(
        text.matches(reason).count(),
        1,
        "`{reason}` not said once in: {text}"
    );
}

#[test]
fn version_prints_the_package_version() {
    let output = treadgauge(&["--version"]);
    assert!(output.status.success());
    assert_eq!(
        String::from_utf8_lossy(&output.stdout),
        format!("treadgauge {}\n", env!("CARGO_PKG_VERSION"))
    );
}

#[test]
fn a_missing_config_is_reported_once() {
    let output = treadgauge(&["run", "--config", "/nonexistent/treadgauge.toml"]);
    assert_said_once(&output, "No such file or directory");
    assert!(stderr(&output).starts_with("treadgauge: /nonexistent/treadgauge.toml: "));
}

#[test]
fn an_unwritable_output_is_reported_once() {
    let report = "/nonexistent/dir/report.png";
    let output = treadgauge(&[
        "measure",
        "tests/data/demo",
        "--no-timings",
        "--report",
        report,
    ]);
    assert_said_once(&output, "No such file or directory");
}

#[test]
fn an_undecodable_calibration_image_is_reported_once() {
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(dir.path().join("broken.png"), b"not a png").expect("write");
    let pattern = format!("{}/*.png", dir.path().display());
    let output = treadgauge(&["calibrate", "--images", &pattern]);
    assert_said_once(&output, "Invalid PNG signature");
}

#[test]
fn a_measure_config_error_names_its_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let config = demo_config(dir.path(), "[measure]\nheight_threshold_mm = -1.0");
    let config = config.to_str().expect("utf-8 path");
    let expected = format!("treadgauge: {config}: measure.height_threshold_mm: ");
    for args in [
        vec!["check-config", config],
        vec!["run", "--config", config, "--no-loop"],
        vec![
            "teach-belt",
            "--config",
            config,
            "--out",
            "/nonexistent/belt.toml",
        ],
    ] {
        let output = treadgauge(&args);
        assert!(!output.status.success(), "{args:?} succeeded");
        assert!(
            stderr(&output).starts_with(&expected),
            "{args:?}: {}",
            stderr(&output)
        );
    }
}

#[test]
fn check_config_takes_the_file_positionally_or_with_config() {
    for args in [
        ["check-config", "config/demo.toml"].as_slice(),
        ["check-config", "--config", "config/demo.toml"].as_slice(),
    ] {
        let output = treadgauge(args);
        assert!(output.status.success(), "{args:?}: {}", stderr(&output));
        assert!(String::from_utf8_lossy(&output.stdout).starts_with("config/demo.toml: ok ("));
    }
}

#[test]
fn check_config_wants_exactly_one_file() {
    let both = treadgauge(&[
        "check-config",
        "config/demo.toml",
        "--config",
        "config/demo.toml",
    ]);
    assert!(!both.status.success());
    assert!(
        stderr(&both).contains("either FILE or --config FILE"),
        "{}",
        stderr(&both)
    );
    let neither = treadgauge(&["check-config"]);
    assert!(!neither.status.success());
    assert!(
        stderr(&neither).contains("give FILE or --config FILE"),
        "{}",
        stderr(&neither)
    );
}

#[test]
fn fov_refuses_a_distance_that_is_not_a_positive_length() {
    for bad in ["0", "-5", "NaN", "inf", "1e12", "far"] {
        let output = treadgauge(&["fov", "--distance", bad]);
        let text = stderr(&output);
        assert!(!output.status.success(), "--distance {bad} accepted");
        assert!(text.contains("--distance"), "{bad}: {text}");
        assert!(
            text.contains("must be a positive distance in mm"),
            "{bad}: {text}"
        );
    }
    assert!(treadgauge(&["fov", "--distance", "1000"]).status.success());
}

#[test]
fn numeric_options_refuse_nonsense() {
    for args in [
        ["fov", "--distance", "1000", "--hfov-deg", "0"].as_slice(),
        ["fov", "--distance", "1000", "--hfov-deg", "180"].as_slice(),
        ["fov", "--distance", "1000", "--baseline-mm", "0"].as_slice(),
        ["fov", "--distance", "1000", "--subpixel", "0"].as_slice(),
        ["synth", "--fps", "0", "/nonexistent/synth"].as_slice(),
        ["synth", "--distance-mm", "0", "/nonexistent/synth"].as_slice(),
        ["synth", "--frames", "0", "/nonexistent/synth"].as_slice(),
        ["calibrate", "--square-mm", "0", "--images", "*.png"].as_slice(),
        ["check-scale", "tests/data/demo", "--block-mm", "0"].as_slice(),
        [
            "teach-belt",
            "--config",
            "config/demo.toml",
            "--frames",
            "0",
            "--out",
            "x",
        ]
        .as_slice(),
    ] {
        let output = treadgauge(args);
        let option = args
            .iter()
            .find(|a| a.starts_with("--"))
            .expect("an option");
        assert_eq!(
            output.status.code(),
            Some(2),
            "{args:?}: {}",
            stderr(&output)
        );
        assert!(
            stderr(&output).contains("invalid value"),
            "{args:?}: {}",
            stderr(&output)
        );
        let named = args
            .iter()
            .filter(|a| a.starts_with("--"))
            .any(|a| stderr(&output).contains(a));
        assert!(
            named,
            "{args:?} (first option {option}): {}",
            stderr(&output)
        );
    }
}

#[test]
fn synth_still_takes_subpixel_zero_for_no_quantisation() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("unquantised");
    let out = out.to_str().expect("a UTF-8 path");
    let output = treadgauge(&[
        "synth",
        out,
        "--subpixel",
        "0",
        "--frames",
        "1",
        "--no-color",
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
}

#[test]
fn progress_stays_off_a_captured_stderr() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("synth");
    let out = out.to_str().expect("utf-8 path");
    let synth = treadgauge(&["synth", "--frames", "4", out]);
    assert!(synth.status.success(), "{}", stderr(&synth));
    assert_eq!(stderr(&synth), "", "synth wrote to a captured stderr");
    let measure = treadgauge(&["measure", out, "--no-timings"]);
    assert!(measure.status.success(), "{}", stderr(&measure));
    assert_eq!(stderr(&measure), "", "measure wrote to a captured stderr");
}

#[test]
fn synth_reports_every_frame_to_its_progress_hook() {
    let dir = tempfile::tempdir().expect("tempdir");
    let options = treadgauge::synth::SynthOptions {
        out: dir.path().join("synth"),
        frames: Some(3),
        ..Default::default()
    };
    let mut seen = Vec::new();
    treadgauge::synth::generate_with_progress(&options, &mut |done, total| {
        seen.push((done, total))
    })
    .expect("synth");
    assert_eq!(seen, [(1, 3), (2, 3), (3, 3)]);
}

/// Relative paths in a configuration file follow the file, not the current directory: the
/// demo checks from any directory, and a configuration moved together with the files it names
/// keeps working wherever it is started from.
#[test]
fn relative_paths_in_a_configuration_follow_the_file_not_the_current_directory() {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    let elsewhere = tempfile::tempdir().expect("tempdir");
    let check = |config: &Path| {
        let output = Command::new(env!("CARGO_BIN_EXE_treadgauge"))
            .arg("check-config")
            .arg(config)
            .current_dir(elsewhere.path())
            .output()
            .expect("run treadgauge");
        assert!(output.status.success(), "{}", stderr(&output));
        String::from_utf8_lossy(&output.stdout).into_owned()
    };
    let demo = check(&manifest.join("config/demo.toml"));
    let recording = manifest.join("config/../tests/data/demo");
    assert!(
        demo.contains(&format!("replay {}", recording.display())),
        "{demo}"
    );

    let moved = tempfile::tempdir().expect("tempdir");
    let root = moved.path();
    std::fs::create_dir_all(root.join("etc/recipes")).expect("etc");
    std::fs::create_dir_all(root.join("state")).expect("state");
    std::fs::copy(
        manifest.join("config/recipe-aliquot.toml"),
        root.join("etc/recipes/aliquot.toml"),
    )
    .expect("recipe");
    std::os::unix::fs::symlink(manifest.join("tests/data/demo"), root.join("recording"))
        .expect("recording");
    let config = root.join("etc/treadgauge.toml");
    std::fs::write(
        &config,
        "recipe = \"recipes/aliquot.toml\"\n[replay]\nrecording = \"../recording\"\n\
         [plc]\nbind = \"127.0.0.1:0\"\n[store]\npath = \"../state/treadgauge.db\"\n\
         [evidence]\ndir = \"../state/evidence\"\n",
    )
    .expect("write");
    let moved_out = check(&config);
    assert!(
        moved_out.contains(&format!(
            "store {}",
            root.join("etc/../state/treadgauge.db").display()
        )),
        "{moved_out}"
    );
    assert!(
        moved_out.contains(&format!(
            "replay {}",
            root.join("etc/../recording").display()
        )),
        "{moved_out}"
    );
}

#[test]
fn synth_writes_a_false_colour_preview_and_says_so() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (out, preview) = (dir.path().join("rec"), dir.path().join("preview.png"));
    let path = |p: &Path| p.to_str().expect("a UTF-8 path").to_owned();
    let synth = treadgauge(&[
        "synth",
        &path(&out),
        "--frames",
        "1",
        "--no-color",
        "--preview",
        &path(&preview),
    ]);
    assert!(synth.status.success(), "{}", stderr(&synth));
    let stdout = String::from_utf8_lossy(&synth.stdout);
    assert!(
        stdout.ends_with(&format!(
            " ms/frame rendering)\npreview of frame 0 written to {}\n",
            preview.display()
        )),
        "{stdout}"
    );
    let decoded = image::open(&preview).expect("decodes").into_rgb8();
    assert_eq!(decoded.dimensions(), (640, 480));
    let rec = treadgauge::recording::Recording::open(&out).expect("open");
    let depth = rec
        .frames()
        .expect("frames")
        .next()
        .expect("one")
        .expect("frame")
        .depth;
    for (pixel, &d) in decoded.pixels().zip(depth.data()) {
        assert_eq!(
            pixel.0 == [0, 0, 0],
            d == 0,
            "black exactly where there is no depth"
        );
    }
    // The piece (nearer) and the belt get different colours.
    let centre = decoded.get_pixel(320, 240).0;
    let corner = decoded.get_pixel(20, 20).0;
    assert_ne!(centre, corner);
}

#[test]
fn synth_names_a_preview_frame_it_did_not_write() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (out, preview) = (dir.path().join("rec"), dir.path().join("preview.png"));
    let output = treadgauge(&[
        "synth",
        out.to_str().expect("UTF-8"),
        "--frames",
        "2",
        "--no-color",
        "--preview",
        preview.to_str().expect("UTF-8"),
        "--preview-frame",
        "5",
    ]);
    assert_said_once(
        &output,
        &format!(
            "--preview-frame: frame 5 was not written (only 2 frames); no preview at {}",
            preview.display()
        ),
    );
    assert!(!preview.exists());
}

/// `run` on the demo with a results FIFO of one and no PLC to acknowledge: stderr is a pipe,
/// so the log has no colour codes, and the FIFO that overflows at every piece after the first
/// is warned about once, with the rest counted in one line at the stop.
#[test]
fn a_piped_log_has_no_colour_and_a_full_fifo_is_warned_once_with_a_count() {
    let dir = tempfile::tempdir().expect("tempdir");
    let config = demo_config(
        dir.path(),
        "pace = \"fast\"\n[plc]\nbind = \"127.0.0.1:0\"\nfifo_depth = 1\n[service]\ndrain_s = 0",
    );
    let output = Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .args(["run", "--max-pieces", "12", "--config"])
        .arg(&config)
        .env_remove("JOURNAL_STREAM")
        .env_remove("RUST_LOG")
        .env_remove("NO_COLOR")
        .output()
        .expect("run treadgauge");
    let text = stderr(&output);
    assert!(output.status.success(), "{text}");
    assert!(
        !text.contains('\u{1b}'),
        "escape codes in a piped log: {text}"
    );
    let full: Vec<&str> = text
        .lines()
        .filter(|line| line.contains("results FIFO full"))
        .collect();
    assert_eq!(full.len(), 2, "{text}");
    assert!(full[0].contains("count=1 suppressed=0"), "{}", full[0]);
    // 12 pieces into a FIFO of one: 11 dropped, 1 logged at once, 10 counted at the stop.
    assert!(full[1].contains("count=10 suppressed=10"), "{}", full[1]);
}

/// Under systemd, stderr is the journal's stream and `JOURNAL_STREAM` names its device and
/// inode: `log.format = "auto"` (the default) then writes native journal entries (or, where no
/// journal is reachable, says so on stderr). A `JOURNAL_STREAM` inherited by a process whose
/// stderr went elsewhere is ignored: lines as usual.
#[test]
fn the_journal_is_chosen_only_when_journal_stream_names_stderr() {
    use std::os::unix::fs::MetadataExt as _;
    let dir = tempfile::tempdir().expect("tempdir");
    let config = demo_config(
        dir.path(),
        "[plc]\nbind = \"127.0.0.1:0\"\n[service]\ndrain_s = 0",
    );
    let run = |journal_stream: &dyn Fn(&std::fs::Metadata) -> String| {
        let path = dir.path().join("stderr.txt");
        let file = std::fs::File::create(&path).expect("stderr file");
        let meta = file.metadata().expect("stat");
        let status = Command::new(env!("CARGO_BIN_EXE_treadgauge"))
            .args(["run", "--max-pieces", "1", "--config"])
            .arg(&config)
            .env("JOURNAL_STREAM", journal_stream(&meta))
            .env_remove("RUST_LOG")
            .stderr(file)
            .status()
            .expect("run treadgauge");
        let text = std::fs::read_to_string(&path).expect("stderr");
        assert!(status.success(), "{text}");
        text
    };
    let elsewhere = run(&|meta| format!("{}:{}", meta.dev(), meta.ino() + 1));
    assert!(elsewhere.contains("treadgauge running"), "{elsewhere}");
    assert!(
        !elsewhere.contains("journald is not reachable"),
        "{elsewhere}"
    );
    let journal = run(&|meta| format!("{}:{}", meta.dev(), meta.ino()));
    assert!(
        journal.contains("journald is not reachable") || !journal.contains("treadgauge running"),
        "the journal's stream got text lines: {journal}"
    );
}

/// `check-config` on a recipe file checks it as a recipe: the shipped one is ok with its
/// limits said, and a wrong grade is named by field, not reported as a daemon configuration's
/// missing `recipe` key.
#[test]
fn check_config_checks_a_recipe_file_as_a_recipe() {
    let output = treadgauge(&["check-config", "config/recipe-aliquot.toml"]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{}", stderr(&output));
    assert!(
        stdout.starts_with(
            "config/recipe-aliquot.toml: ok (recipe 1 \"aliquot 150 x 37 x 26\": length 150.17 mm grade 2"
        ),
        "{stdout}"
    );
    let dir = tempfile::tempdir().expect("tempdir");
    let bad = dir.path().join("recipe.toml");
    let text = std::fs::read_to_string(repo("config/recipe-aliquot.toml")).expect("recipe");
    std::fs::write(&bad, text.replacen("grade = 2", "grade = 9", 1)).expect("write");
    let output = treadgauge(&["check-config", bad.to_str().expect("utf-8 path")]);
    let text = stderr(&output);
    assert!(!output.status.success(), "{text}");
    assert!(text.contains("length.grade"), "{text}");
    assert!(!text.contains("missing field `recipe`"), "{text}");
}

/// The package's demo (`debian/demo.toml`, installed as `/usr/share/treadgauge/demo.toml` with
/// the recipe and the recording beside it) checks in that layout and keeps results in memory:
/// it runs as any user and writes nothing. `.ci/run` runs the installed one.
#[test]
fn the_packaged_demo_checks_in_its_installed_layout_and_writes_nothing() {
    let share = tempfile::tempdir().expect("tempdir");
    let root = share.path();
    std::fs::copy(repo("debian/demo.toml"), root.join("demo.toml")).expect("demo.toml");
    std::fs::copy(
        repo("config/recipe-aliquot.toml"),
        root.join("recipe-aliquot.toml"),
    )
    .expect("recipe");
    std::os::unix::fs::symlink(repo("tests/data/demo"), root.join("demo")).expect("recording");
    let output = treadgauge(&[
        "check-config",
        root.join("demo.toml").to_str().expect("utf-8 path"),
    ]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{}", stderr(&output));
    assert!(
        stdout.contains("no store: results in memory only"),
        "{stdout}"
    );
    assert!(
        stdout.contains(&format!("replay {}", root.join("demo").display())),
        "{stdout}"
    );
    let text = std::fs::read_to_string(repo("debian/demo.toml")).expect("demo.toml");
    let sections: Vec<&str> = text.lines().filter(|l| l.starts_with('[')).collect();
    assert!(
        !sections.contains(&"[store]") && !sections.contains(&"[evidence]"),
        "{sections:?}"
    );
}

/// `opcua-cert` makes the OPC UA server's certificate and key where `opcua.pki_dir` says
/// (the key for its owner only), refuses to replace them without `--force`, and the daemon
/// then starts with them: it makes none of its own, and both files are unchanged after it ran.
#[test]
fn opcua_cert_makes_the_certificate_the_daemon_then_serves_with() {
    use std::os::unix::fs::PermissionsExt as _;
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(dir.path().join("users"), "mes:pw\n").expect("users file");
    let config = demo_config(
        dir.path(),
        "pace = \"fast\"\n[plc]\nbind = \"127.0.0.1:0\"\n[service]\ndrain_s = 0\n\
         [opcua]\nbind = \"127.0.0.1:0\"\nusers_file = \"users\"\npki_dir = \"pki\"",
    );
    let config_arg = config.to_str().expect("utf-8 path");
    let made = treadgauge(&["opcua-cert", "--config", config_arg]);
    let said = String::from_utf8_lossy(&made.stdout).into_owned();
    assert!(made.status.success(), "{said}{}", stderr(&made));
    let (cert, key) = (
        dir.path().join("pki/own/cert.der"),
        dir.path().join("pki/private/private.pem"),
    );
    let thumbprint = said
        .lines()
        .find_map(|line| line.strip_prefix("thumbprint:"))
        .map(str::trim)
        .unwrap_or_default();
    assert!(
        thumbprint.len() == 40 && thumbprint.chars().all(|c| c.is_ascii_hexdigit()),
        "{said}"
    );
    assert!(said.contains(&cert.display().to_string()), "{said}");
    let (cert_bytes, key_bytes) = (
        std::fs::read(&cert).expect("certificate made"),
        std::fs::read(&key).expect("key made"),
    );
    let mode = std::fs::metadata(&key).expect("key").permissions().mode();
    assert_eq!(mode & 0o077, 0, "key mode {mode:o}");

    let again = treadgauge(&["opcua-cert", "--config", config_arg]);
    let text = stderr(&again);
    assert!(!again.status.success(), "replaced without --force");
    assert!(
        text.contains("exists") && text.contains("--force"),
        "{text}"
    );
    assert_eq!(std::fs::read(&cert).expect("certificate"), cert_bytes);

    let run = Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .args(["run", "--max-pieces", "1", "--config", config_arg])
        .env("RUST_LOG", "info")
        .output()
        .expect("run treadgauge");
    let log = stderr(&run);
    assert!(run.status.success(), "{log}");
    assert!(log.contains("OPC UA server listening"), "{log}");
    assert!(
        !log.contains("Creating sample application instance certificate")
            && !log.contains("missing its application instance certificate"),
        "the daemon did not take the certificate: {log}"
    );
    assert_eq!(std::fs::read(&cert).expect("certificate"), cert_bytes);
    assert_eq!(std::fs::read(&key).expect("key"), key_bytes);

    let forced = treadgauge(&["opcua-cert", "--force", "--config", config_arg]);
    assert!(forced.status.success(), "{}", stderr(&forced));
    assert_ne!(
        std::fs::read(&cert).expect("certificate"),
        cert_bytes,
        "--force made a new one"
    );
}
