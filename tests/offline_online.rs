//! Offline equals online: `measure --config` reads a daemon configuration's `[measure]` (or a
//! file holding only that) and gives, frame for frame, the dimensions of the daemon's
//! inspection core built from the same file; bad keys are refused naming the file; a pass
//! without a sensor model warns once; `record` writes the sensor facts into `[extra.sensor]`.

mod support;

use std::path::{Path, PathBuf};
use std::time::Duration;

use treadgauge::camera::live::{CameraError, Captured, Connector, DepthReader};
use treadgauge::camera::recorder::{RecordPlan, SensorFacts, record};
use treadgauge::config::DaemonConfig;
use treadgauge::frame::DepthFrame;
use treadgauge::inspect::Inspector;
use treadgauge::measure::Measurer;
use treadgauge::recording::Recording;
use treadgauge::synth::SynthOptions;

const WARNING: &str = "edges are measured without a sensor model";

fn treadgauge(args: &[&str]) -> (bool, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .args(args)
        .output()
        .expect("runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn text(path: &Path) -> &str {
    path.to_str().expect("utf-8 path")
}

/// A short static recording of the aliquot, yawed, with synth's `[extra.sensor]`.
fn recording(dir: &Path) -> PathBuf {
    let scene = support::depth_only(SynthOptions {
        frames: Some(4),
        yaw_deg: 7.0,
        seed: 5,
        ..support::aliquot()
    });
    support::write_recording(dir, "piece", scene).0
}

/// The `[measure]` the line runs: a ROI, the belt running along image y (so length and width
/// swap against the defaults) and the Astra's disparity model with the projector left.
const MEASURE: &str = "[measure]\nroi = { rect = [20, 20, 620, 460] }\nrunning_direction = [0.0, 1.0]\nheight_threshold_mm = 5.0\n\n[measure.disparity]\nbaseline_mm = 75.0\nsubpixel_steps = 8\nprojector = \"right\"\n";

fn recipe(dir: &Path) -> PathBuf {
    let source = format!("{}/config/recipe-aliquot.toml", env!("CARGO_MANIFEST_DIR"));
    let path = dir.join("recipe.toml");
    std::fs::copy(source, &path).expect("copy the recipe");
    path
}

fn daemon_config(dir: &Path, recording: &Path) -> PathBuf {
    recipe(dir);
    support::write_file(
        dir,
        "daemon.toml",
        &format!(
            "recipe = \"recipe.toml\"\n[replay]\nrecording = {:?}\npace = \"fast\"\nloop = false\n[plc]\nbind = \"127.0.0.1:0\"\n[tracker]\ngate_mm = 90.0\n\n{MEASURE}",
            text(recording)
        ),
    )
}

/// Per-frame `[length, width, thickness]` of `measure --json` (`None` where invalid).
fn measured_json(args: &[&str]) -> (Vec<Option<[f64; 3]>>, String) {
    let mut all = vec!["measure", "--json", "--no-timings"];
    all.extend_from_slice(args);
    let (ok, out, err) = treadgauge(&all);
    assert!(ok, "{err}");
    let frames = out
        .lines()
        .map(|line| {
            let v: serde_json::Value = serde_json::from_str(line).expect("JSON line");
            let dim = |k: &str| v[k].as_f64();
            match (
                v["valid"].as_bool(),
                dim("length_mm"),
                dim("width_mm"),
                dim("thickness_mm"),
            ) {
                (Some(true), Some(l), Some(w), Some(t)) => Some([l, w, t]),
                _ => None,
            }
        })
        .collect();
    (frames, err)
}

/// What the daemon measures on every frame of `recording`: its inspection core built from the
/// loaded configuration, as `Daemon::start` builds it.
fn daemon_frames(config: &Path, recording: &Path) -> Vec<Option<[f64; 3]>> {
    let loaded = DaemonConfig::load(config).expect("the daemon's configuration");
    let measurer = Measurer::new(&loaded.measure.intrinsics, loaded.measure.settings.clone())
        .expect("measurer");
    let mut inspector = Inspector::new(measurer, loaded.tracker, None);
    Recording::open(recording)
        .expect("recording")
        .frames()
        .expect("frames")
        .map(|frame| {
            let m = inspector.measure(&frame.expect("frame").depth);
            match (m.valid, m.length_mm, m.width_mm, m.thickness_mm) {
                (true, Some(l), Some(w), Some(t)) => Some([l, w, t]),
                _ => None,
            }
        })
        .collect()
}

#[test]
fn measure_with_the_daemon_configuration_gives_the_daemons_dimensions_frame_for_frame() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = recording(dir.path());
    let config = daemon_config(dir.path(), &rec);
    let (offline, err) = measured_json(&[text(&rec), "--config", text(&config)]);
    assert!(!err.contains(WARNING), "the file has a sensor model: {err}");
    let online = daemon_frames(&config, &rec);
    assert_eq!(offline.len(), 4);
    assert!(offline.iter().all(Option::is_some), "{offline:?}");
    // Equal to the last bits but for serde_json's float parsing, which is not exact without
    // its `float_roundtrip` feature (a few 1e-15 mm).
    let same = |a: &Option<[f64; 3]>, b: &Option<[f64; 3]>| match (a, b) {
        (Some(a), Some(b)) => a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9),
        (None, None) => true,
        _ => false,
    };
    assert!(
        offline.len() == online.len() && offline.iter().zip(&online).all(|(a, b)| same(a, b)),
        "measure --config and the daemon differ:\n{offline:?}\n{online:?}"
    );
    // The file is what made them agree: without it, length and width are the other way round.
    let (plain, _) = measured_json(&[text(&rec)]);
    let ([l, w, _], [pl, pw, _]) = (offline[0].expect("valid"), plain[0].expect("valid"));
    assert!(
        (l - pw).abs() < 1.0 && (w - pl).abs() < 1.0 && l < w,
        "{l} {w} / {pl} {pw}"
    );
    // The file's recipe judges the frames.
    let (ok, out, _) = treadgauge(&["measure", text(&rec), "--config", text(&config), "--json"]);
    assert!(ok && out.lines().all(|l| l.contains("\"pass\":")), "{out}");
}

/// `run` and `measure --config` resolve one `[measure]` section, with the taught belt and the
/// master it names beside the file, through the same resolver: the same settings (belt plane
/// and master's correction in), the same camera model, the same master; and a daemon
/// configuration's other sections (`[http]` among them) do not stop `measure`.
#[test]
fn run_and_measure_resolve_the_same_measure_section() {
    use treadgauge::calib::master_file::MasterFile;
    use treadgauge::cli::measure::{MeasureOptions, resolve_measuring};
    use treadgauge::config::WrittenConfig;
    use treadgauge::measure::master::{LooResidual, MasterFit, MasterModel};

    let dir = tempfile::tempdir().expect("tempdir");
    let rec = recording(dir.path());
    let recorded = Recording::open(&rec).expect("recording");
    let size = (recorded.intrinsics().width, recorded.intrinsics().height);
    let plane = [0.0, 0.0, -1.0, 700.0];
    let cloud: Vec<String> = (0..120).map(|i| format!("[{}.0, 0.0, 700.0]", i)).collect();
    support::write_file(
        dir.path(),
        "belt.toml",
        &format!(
            "version = 1\ncreated = \"2026-12-15T06:00:00Z\"\ncalibration = \"none\"\n\
             frames = 5\nplane = {plane:?}\ncloud = [{}]\n",
            cloud.join(", ")
        ),
    );
    let fit = MasterFit {
        model: MasterModel {
            common_px: 0.25,
            projector_px: -0.1,
            thickness_mm: 0.05,
            projector: treadgauge::measure::deproject::ProjectorSide::Right,
        },
        poses: 6,
        loo_per_pose_mm: Vec::new(),
        loo: treadgauge::measurand::PerMeasurand::from_array([LooResidual::default(); 3]),
        raw_error_mm: Vec::new(),
        condition: 1.0,
    };
    let sensor = treadgauge::measure::deproject::DisparityModel {
        baseline_mm: 75.0,
        subpixel_steps: 8,
        projector: treadgauge::measure::deproject::ProjectorSide::Right,
    };
    MasterFile::new(
        &fit,
        treadgauge::measurand::PerMeasurand::from_array([200.0, 150.0, 25.0]),
        Some(&sensor),
        size,
        "2026-12-15T06:00:00Z".into(),
    )
    .save(&dir.path().join("MASTER.toml"))
    .expect("save the master");
    recipe(dir.path());
    let measure = MEASURE.replacen("[measure]\n", "[measure]\nmaster = \"MASTER.toml\"\n", 1);
    let config = support::write_file(
        dir.path(),
        "daemon.toml",
        &format!(
            "recipe = \"recipe.toml\"\nbelt_reference = \"belt.toml\"\n[replay]\nrecording = {:?}\n\
             [plc]\nbind = \"127.0.0.1:0\"\n[http]\nbind = \"127.0.0.1:0\"\n\n{measure}",
            text(&rec)
        ),
    );

    let online = DaemonConfig::load(&config)
        .expect("the daemon's configuration")
        .measure;
    let options = MeasureOptions {
        config: Some(config.clone()),
        ..MeasureOptions::for_recording(&rec, None)
    };
    let file = WrittenConfig::read(&config).expect("read");
    let (offline, _) = resolve_measuring(&options, &recorded, Some(&file)).expect("measure's");
    assert_eq!(online.settings.belt_plane, Some(plane));
    assert_eq!(online.settings.master, Some(fit.model));
    assert_eq!(online.settings.disparity, Some(sensor));
    assert_eq!(offline.settings, online.settings);
    assert_eq!(offline.intrinsics, online.intrinsics);
    assert_eq!(offline.master, online.master);
    assert_eq!(
        online.master.map(|m| m.path),
        Some(dir.path().join("MASTER.toml"))
    );
    // `measure` itself reads the daemon's file, [http] and all.
    let (frames, err) = measured_json(&[text(&rec), "--config", text(&config)]);
    assert_eq!(frames.len(), 4, "{err}");
}

#[test]
fn a_file_holding_only_measure_is_valid_and_the_command_line_overrides_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = recording(dir.path());
    let daemon = daemon_config(dir.path(), &rec);
    let only = support::write_file(
        dir.path(),
        "measure.toml",
        &format!("recipe = \"recipe.toml\"\n{MEASURE}"),
    );
    let (from_daemon, _) = measured_json(&[text(&rec), "--config", text(&daemon)]);
    let (from_only, err) = measured_json(&[text(&rec), "--config", text(&only)]);
    assert_eq!(from_daemon, from_only, "{err}");
    // `--roi` on the command line replaces the file's: this one leaves no piece in view.
    let (narrow, _) = measured_json(&[text(&rec), "--config", text(&only), "--roi", "0,0,40,40"]);
    assert!(narrow.iter().all(Option::is_none), "{narrow:?}");
    // `--baseline-mm` replaces the file's sensor model.
    let (other, _) = measured_json(&[text(&rec), "--config", text(&only), "--baseline-mm", "40"]);
    assert_ne!(other, from_only);
}

#[test]
fn a_bad_key_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = recording(dir.path());
    let bad = support::write_file(
        dir.path(),
        "typo.toml",
        "[measure]\nheight_treshold_mm = 5.0\n",
    );
    let (ok, _, err) = treadgauge(&["measure", text(&rec), "--config", text(&bad)]);
    assert!(
        !ok && err.contains("typo.toml") && err.contains("height_treshold_mm"),
        "{err}"
    );
    // A daemon section is checked as `run` checks it.
    let bad = support::write_file(dir.path(), "plc.toml", "[measure]\n[plc]\nfifo = 3\n");
    let (ok, _, err) = treadgauge(&["measure", text(&rec), "--config", text(&bad)]);
    assert!(
        !ok && err.contains("plc.toml") && err.contains("fifo"),
        "{err}"
    );
    // A value out of range names the file and the field.
    let bad = support::write_file(dir.path(), "range.toml", "[measure]\nsor_ratio = -1.0\n");
    let (ok, _, err) = treadgauge(&["measure", text(&rec), "--config", text(&bad)]);
    assert!(
        !ok && err.contains("range.toml") && err.contains("measure.sor_ratio"),
        "{err}"
    );
}

/// `recording` copied with the `[extra.sensor]` table taken out of its manifest.
fn without_sensor_facts(recording: &Path, dir: &Path) -> PathBuf {
    let copy = dir.join("bare");
    std::fs::create_dir_all(copy.join("depth")).expect("mkdir");
    for sub in ["", "depth"] {
        for entry in std::fs::read_dir(recording.join(sub)).expect("read dir") {
            let path = entry.expect("entry").path();
            if path.is_file() {
                let name = path.file_name().expect("a name");
                std::fs::copy(&path, copy.join(sub).join(name)).expect("copy");
            }
        }
    }
    let manifest = copy.join("session.toml");
    let mut table: toml::Table =
        toml::from_str(&std::fs::read_to_string(&manifest).expect("read")).expect("TOML");
    let extra = table
        .get_mut("extra")
        .and_then(|e| e.as_table_mut())
        .expect("[extra]");
    assert!(
        extra.remove("sensor").is_some(),
        "synth wrote [extra.sensor]"
    );
    std::fs::write(&manifest, toml::to_string(&table).expect("TOML")).expect("write");
    copy
}

#[test]
fn without_sensor_facts_measure_warns_once_and_not_when_they_are_known() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = recording(dir.path());
    let bare = without_sensor_facts(&rec, dir.path());
    let (_, err) = measured_json(&[text(&bare)]);
    assert_eq!(err.matches(WARNING).count(), 1, "{err}");
    assert_eq!(
        err.lines().filter(|l| l.contains(WARNING)).count(),
        1,
        "one line: {err}"
    );
    assert!(err.contains("bare"), "names the recording: {err}");
    for facts in [
        vec![text(&rec)],
        vec![text(&bare), "--baseline-mm", "75"],
        vec![text(&bare), "--no-snap"],
    ] {
        let (_, err) = measured_json(&facts);
        assert!(!err.contains(WARNING), "{facts:?}: {err}");
    }
    let config = daemon_config(dir.path(), &bare);
    let (_, err) = measured_json(&[text(&bare), "--config", text(&config)]);
    assert!(!err.contains(WARNING), "{err}");
}

/// A camera of a few 640×480 frames of a flat belt at 700 mm.
struct FlatCamera {
    frames: u64,
}

struct FlatReader {
    left: u64,
    index: u64,
}

impl DepthReader for FlatReader {
    fn read(&mut self, _timeout: Duration) -> Result<Option<Captured>, CameraError> {
        if self.left == 0 {
            return Ok(None);
        }
        self.left -= 1;
        self.index += 1;
        let depth = DepthFrame::new(
            640,
            480,
            1.0,
            vec![700; 640 * 480],
            self.index,
            self.index * 33_333,
        )
        .expect("a 640×480 frame");
        Ok(Some(Captured { depth, color: None }))
    }
}

impl Connector for FlatCamera {
    fn connect(&mut self) -> Result<Box<dyn DepthReader>, CameraError> {
        Ok(Box::new(FlatReader {
            left: self.frames,
            index: 0,
        }))
    }
    fn describe(&self) -> String {
        "flat test camera".into()
    }
    fn finite(&self) -> bool {
        true
    }
}

fn record_flat(out: &Path, sensor: SensorFacts) -> Recording {
    let plan = RecordPlan {
        out: out.to_owned(),
        model: "test".into(),
        hfov_deg: treadgauge::camera::ASTRA_HFOV_DEG,
        frames: Some(3),
        seconds: None,
        overwrite: false,
        sensor,
    };
    record(&mut FlatCamera { frames: 3 }, &plan).expect("record");
    Recording::open(out).expect("a recording")
}

#[test]
fn record_writes_the_sensor_facts_from_the_configuration_or_the_astra_defaults() {
    let dir = tempfile::tempdir().expect("tempdir");
    let config = support::write_file(
        dir.path(),
        "camera.toml",
        "recipe = \"r.toml\"\n[camera]\nuri = \"Dummy\"\n[measure.disparity]\nbaseline_mm = 80.0\nsubpixel_steps = 16\nprojector = \"left\"\n",
    );
    support::write_file(
        dir.path(),
        "r.toml",
        "[length]\nnominal_mm = 150\n[width]\nnominal_mm = 37\n[thickness]\nnominal_mm = 26\n",
    );
    let facts = treadgauge::cli::record::sensor_facts(Some(&config)).expect("facts");
    let rec = record_flat(&dir.path().join("configured"), facts);
    let sensor = rec.manifest().extra["sensor"]
        .as_table()
        .expect("[extra.sensor]")
        .clone();
    assert_eq!(sensor["baseline_mm"].as_float(), Some(80.0));
    assert_eq!(sensor["subpixel_steps"].as_integer(), Some(16));
    assert_eq!(sensor["projector_side"].as_str(), Some("left"));
    assert!(
        sensor["source"]
            .as_str()
            .is_some_and(|s| s.contains("camera.toml")),
        "{sensor:?}"
    );

    let defaults = treadgauge::cli::record::sensor_facts(None).expect("defaults");
    assert_eq!(defaults, treadgauge::cli::record::astra_default_facts());
    let rec = record_flat(&dir.path().join("astra"), defaults);
    let sensor = rec.manifest().extra["sensor"]
        .as_table()
        .expect("[extra.sensor]")
        .clone();
    assert_eq!(sensor["baseline_mm"].as_float(), Some(75.0));
    assert_eq!(sensor["subpixel_steps"].as_integer(), Some(8));
    assert_eq!(sensor["projector_side"].as_str(), Some("right"));
    assert_eq!(sensor["source"].as_str(), Some("astra default"));
    // `measure` reads them: no warning about a missing sensor model.
    let (_, err) = measured_json(&[text(&dir.path().join("astra"))]);
    assert!(!err.contains(WARNING), "{err}");
}

#[test]
#[ignore = "needs Debian's libopenni2-0 (OpenNI2); CI runs them with --ignored"]
fn record_from_the_dummy_device_writes_extra_sensor() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("dummy");
    let (ok, _, err) = treadgauge(&["record", "--device", "Dummy", "--frames", "3", text(&out)]);
    assert!(ok, "{err}");
    let rec = Recording::open(&out).expect("a recording");
    let sensor = rec.manifest().extra["sensor"]
        .as_table()
        .expect("[extra.sensor]")
        .clone();
    assert_eq!(sensor["baseline_mm"].as_float(), Some(75.0));
    assert_eq!(sensor["source"].as_str(), Some("astra default"));
}
