//! The recording format: writer → reader round trip, and every malformed input the format
//! names rejected with a message that says which file, line or field, and what was expected.

use std::fs;
use std::path::Path;

use treadgauge::frame::{ColorFrame, DepthFrame, Intrinsics};
use treadgauge::recording::{
    ColorModel, DepthModel, DeviceInfo, Manifest, Recording, RecordingError, RecordingWriter,
    WriterOptions, write_depth_png, write_rgb_png,
};

const W: u32 = 8;
const H: u32 = 6;

fn manifest(with_color: bool) -> Manifest {
    let intrinsics = Intrinsics::from_horizontal_fov(W, H, 58.4);
    let mut m = Manifest::new(
        DeviceInfo {
            model: "test rig".into(),
            serial: "A123".into(),
            created: "2026-12-13T05:34:00Z".parse().ok(),
        },
        DepthModel::from_intrinsics(&intrinsics, 1.0),
    );
    if with_color {
        m.color = Some(ColorModel {
            width: W,
            height: H,
            registered_to_depth: true,
            intrinsics: None,
            rotation: None,
            translation_mm: None,
        });
    }
    m.extra
        .insert("note".into(), toml::Value::String("free-form".into()));
    m
}

fn depth(seed: u16, timestamp_us: u64) -> DepthFrame {
    let data = (0..W * H)
        .map(|i| match i {
            0 => 0,
            1 => u16::MAX,
            _ => (i as u16)
                .wrapping_mul(2654)
                .wrapping_add(seed.wrapping_mul(40503)),
        })
        .collect();
    DepthFrame::new(W, H, 1.0, data, 99, timestamp_us).expect("W×H pixels")
}

fn color(seed: u8) -> ColorFrame {
    let rgb = (0..W * H * 3)
        .map(|i| (i as u8).wrapping_mul(7).wrapping_add(seed))
        .collect();
    ColorFrame::new(W, H, rgb).expect("W×H RGB pixels")
}

/// A valid three-frame recording with colour on frames 0 and 2 and one metadata column.
fn write_sample(dir: &Path) -> Vec<DepthFrame> {
    let frames = vec![depth(1, 0), depth(2, 33_333), depth(3, 33_333)];
    let mut writer = RecordingWriter::create(
        dir,
        &manifest(true),
        &["true_length_mm"],
        WriterOptions::default(),
    )
    .expect("create");
    writer
        .write_frame(&frames[0], Some(&color(1)), &["150.5".into()])
        .expect("frame 0");
    writer
        .write_frame(&frames[1], None, &["".into()])
        .expect("frame 1");
    writer
        .write_frame(&frames[2], Some(&color(3)), &["150.25".into()])
        .expect("frame 2");
    writer.finish().expect("finish");
    frames
}

fn first_error(dir: &Path) -> RecordingError {
    let recording = match Recording::open(dir) {
        Ok(r) => r,
        Err(err) => return err,
    };
    let frames = recording.frames().expect("frames");
    for frame in frames {
        if let Err(err) = frame {
            return err;
        }
    }
    panic!("the recording at {} was accepted", dir.display());
}

fn edit(path: &Path, from: &str, to: &str) {
    let text = fs::read_to_string(path).expect("read");
    assert!(
        text.contains(from),
        "{} lacks {from:?}:\n{text}",
        path.display()
    );
    fs::write(path, text.replacen(from, to, 1)).expect("write");
}

#[test]
fn round_trip_is_bit_exact() {
    let dir = tempfile::tempdir().expect("tempdir");
    let written = write_sample(dir.path());
    let recording = Recording::open(dir.path()).expect("open");
    assert_eq!(recording.manifest(), &manifest(true));
    assert_eq!(recording.extra_columns(), ["true_length_mm"]);
    let column = recording.column("true_length_mm");
    let frames: Vec<_> = recording
        .frames()
        .expect("frames")
        .collect::<Result<_, _>>()
        .expect("decode");
    assert_eq!(frames.len(), 3);
    for (i, (read, original)) in frames.iter().zip(&written).enumerate() {
        assert_eq!(read.depth.data(), original.data(), "depth of frame {i}");
        assert_eq!(read.depth.index(), i as u64, "index restarts at 0");
        assert_eq!(read.depth.timestamp_us(), original.timestamp_us());
    }
    assert_eq!(
        frames[0].color.as_ref().map(ColorFrame::rgb),
        Some(color(1).rgb())
    );
    assert!(frames[1].color.is_none());
    assert_eq!(
        frames[2].color.as_ref().map(ColorFrame::rgb),
        Some(color(3).rgb())
    );
    assert_eq!(frames[0].entry.meta(column), Some("150.5"));
    assert_eq!(frames[1].entry.meta(column), None);
}

#[test]
fn writer_refuses_to_overwrite_unless_asked() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    let err = RecordingWriter::create(dir.path(), &manifest(false), &[], WriterOptions::default())
        .err()
        .expect("refused");
    assert!(err.to_string().contains("already exists"), "{err}");
    let options = WriterOptions {
        overwrite: true,
        ..WriterOptions::default()
    };
    let mut writer =
        RecordingWriter::create(dir.path(), &manifest(false), &[], options).expect("overwrite");
    writer.write_frame(&depth(9, 5), None, &[]).expect("frame");
    writer.finish().expect("finish");
    let recording = Recording::open(dir.path()).expect("open");
    assert_eq!(recording.entries().expect("entries").count(), 1);
    assert!(
        !dir.path().join("color").exists(),
        "stale colour images removed"
    );
}

#[test]
fn writer_rejects_time_running_backwards_and_wrong_sizes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut writer =
        RecordingWriter::create(dir.path(), &manifest(false), &[], WriterOptions::default())
            .expect("create");
    writer
        .write_frame(&depth(1, 100), None, &[])
        .expect("frame");
    let err = writer
        .write_frame(&depth(1, 99), None, &[])
        .expect_err("backwards");
    assert!(
        err.to_string().contains("before the previous frame"),
        "{err}"
    );
    let small = DepthFrame::new(4, H, 1.0, vec![700; 4 * H as usize], 99, 200).expect("4×H pixels");
    let err = writer.write_frame(&small, None, &[]).expect_err("size");
    assert!(err.to_string().contains("the manifest says 8×6"), "{err}");
}

#[test]
fn missing_manifest() {
    let dir = tempfile::tempdir().expect("tempdir");
    let err = first_error(dir.path());
    assert!(
        matches!(err, RecordingError::ManifestMissing { .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("session.toml"), "{err}");
}

#[test]
fn wrong_format_name() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    edit(
        &dir.path().join("session.toml"),
        "\"treadgauge-recording\"",
        "\"tum-rgbd\"",
    );
    let msg = first_error(dir.path()).to_string();
    assert!(
        msg.contains("session.toml") && msg.contains("`format`") && msg.contains("tum-rgbd"),
        "{msg}"
    );
}

#[test]
fn wrong_version() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    edit(
        &dir.path().join("session.toml"),
        "version = 1",
        "version = 2",
    );
    let msg = first_error(dir.path()).to_string();
    assert!(
        msg.contains("`version`") && msg.contains("found 2"),
        "{msg}"
    );
}

#[test]
fn unknown_manifest_key_names_key_and_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    let path = dir.path().join("session.toml");
    edit(&path, "[depth]\n", "[depth]\nfocal = 3.0\n");
    let line = fs::read_to_string(&path)
        .expect("read")
        .lines()
        .position(|l| l.starts_with("focal"))
        .expect("line")
        + 1;
    let msg = first_error(dir.path()).to_string();
    assert!(
        msg.contains("session.toml") && msg.contains("focal"),
        "{msg}"
    );
    assert!(
        msg.contains(&format!("line {line}")),
        "no line {line} in: {msg}"
    );
}

#[test]
fn unknown_keys_under_extra_are_kept() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    let path = dir.path().join("session.toml");
    let text = fs::read_to_string(&path).expect("read") + "anything_goes = [1, 2]\n";
    fs::write(&path, text).expect("write");
    let recording = Recording::open(dir.path()).expect("extra keys are free-form");
    assert!(recording.manifest().extra.contains_key("anything_goes"));
}

#[test]
fn missing_and_invalid_manifest_fields() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    let path = dir.path().join("session.toml");
    let original = fs::read_to_string(&path).expect("read");
    let without_fx: String = original
        .lines()
        .filter(|l| !l.starts_with("fx"))
        .map(|l| format!("{l}\n"))
        .collect();
    fs::write(&path, without_fx).expect("write");
    let msg = first_error(dir.path()).to_string();
    assert!(msg.contains("missing field `fx`"), "{msg}");

    fs::write(&path, original.replace("unit_mm = 1.0", "unit_mm = -1.0")).expect("write");
    let msg = first_error(dir.path()).to_string();
    assert!(
        msg.contains("`depth.unit_mm`") && msg.contains("-1"),
        "{msg}"
    );
}

#[test]
fn depth_png_that_is_not_16_bit() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    let frame = dir.path().join("depth/000001.png");
    write_rgb_png(&frame, W, H, color(0).rgb(), Default::default()).expect("overwrite with RGB");
    let msg = first_error(dir.path()).to_string();
    assert!(
        msg.contains("depth/000001.png") && msg.contains("16-bit single-channel"),
        "{msg}"
    );
    assert!(msg.contains("8-bit Rgb"), "{msg}");
}

#[test]
fn depth_png_of_the_wrong_size() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    write_depth_png(
        &dir.path().join("depth/000002.png"),
        4,
        3,
        &[7; 12],
        Default::default(),
    )
    .expect("small");
    let msg = first_error(dir.path()).to_string();
    assert!(
        msg.contains("depth/000002.png") && msg.contains("4×3") && msg.contains("8×6"),
        "{msg}"
    );
}

#[test]
fn truncated_png() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    let path = dir.path().join("depth/000000.png");
    let bytes = fs::read(&path).expect("read");
    fs::write(&path, &bytes[..bytes.len() / 2]).expect("truncate");
    let err = first_error(dir.path());
    assert!(matches!(err, RecordingError::ImageDecode { .. }), "{err:?}");
    assert!(err.to_string().contains("depth/000000.png"), "{err}");
}

#[test]
fn corrupt_colour_image() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    fs::write(dir.path().join("color/000002.png"), b"not an image at all").expect("corrupt");
    let msg = first_error(dir.path()).to_string();
    assert!(msg.contains("color/000002.png"), "{msg}");
}

#[test]
fn bad_csv_rows_name_line_and_column() {
    let cases = [
        ("1,33333,", "x,33333,", "index", "line 3"),
        ("2,33333,", "2,soon,", "timestamp_us", "line 4"),
        ("1,33333,depth/000001.png,", "1,33333,,", "depth", "line 3"),
        (
            "1,33333,depth/000001.png,",
            "1,33333,../depth/000001.png,",
            "depth",
            "line 3",
        ),
        ("2,33333,", "3,33333,", "index", "line 4"),
    ];
    for (from, to, column, line) in cases {
        let dir = tempfile::tempdir().expect("tempdir");
        write_sample(dir.path());
        edit(&dir.path().join("frames.csv"), from, to);
        let msg = first_error(dir.path()).to_string();
        assert!(
            msg.contains("frames.csv")
                && msg.contains(&format!("column `{column}`"))
                && msg.contains(line),
            "{from} → {to}: {msg}"
        );
    }
}

#[test]
fn row_with_wrong_column_count() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    edit(&dir.path().join("frames.csv"), ",150.5", ",150.5,surplus");
    let msg = first_error(dir.path()).to_string();
    assert!(
        msg.contains("line 2") && msg.contains("5 columns as in the header"),
        "{msg}"
    );
}

#[test]
fn timestamps_must_not_decrease() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    edit(&dir.path().join("frames.csv"), "2,33333,", "2,33332,");
    let msg = first_error(dir.path()).to_string();
    assert!(
        msg.contains("line 4") && msg.contains("timestamp_us") && msg.contains("33333"),
        "{msg}"
    );
}

#[test]
fn missing_frame_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    fs::remove_file(dir.path().join("depth/000001.png")).expect("remove");
    let err = first_error(dir.path());
    assert!(
        matches!(err, RecordingError::FrameMissing { line: 3, .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("depth/000001.png"), "{err}");
}

#[test]
fn wrong_header() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    edit(
        &dir.path().join("frames.csv"),
        "index,timestamp_us",
        "frame,timestamp_us",
    );
    let msg = first_error(dir.path()).to_string();
    assert!(
        msg.contains("frames.csv") && msg.contains("line 1") && msg.contains("frame,timestamp_us"),
        "{msg}"
    );
    fs::remove_file(dir.path().join("frames.csv")).expect("remove");
    let msg = first_error(dir.path()).to_string();
    assert!(
        msg.contains("frames.csv") && msg.contains("no such file"),
        "{msg}"
    );
}

#[test]
fn colour_path_without_colour_section() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    let path = dir.path().join("session.toml");
    let text = fs::read_to_string(&path).expect("read");
    let start = text.find("[color]").expect("color section");
    let end = text[start..]
        .find("\n\n")
        .map_or(text.len(), |e| start + e + 1);
    fs::write(&path, format!("{}{}", &text[..start], &text[end..])).expect("write");
    let msg = first_error(dir.path()).to_string();
    assert!(
        msg.contains("column `color`") && msg.contains("no [color] section"),
        "{msg}"
    );
}

#[test]
fn a_bad_frame_does_not_end_the_stream() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    fs::write(dir.path().join("depth/000001.png"), b"garbage").expect("corrupt");
    let recording = Recording::open(dir.path()).expect("open");
    let results: Vec<_> = recording.frames().expect("frames").collect();
    assert_eq!(results.len(), 3);
    assert!(results[0].is_ok() && results[1].is_err() && results[2].is_ok());
}

#[test]
fn info_command_reports_and_rejects() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    let bin = env!("CARGO_BIN_EXE_treadgauge");
    let out = std::process::Command::new(bin)
        .arg("info")
        .arg(dir.path())
        .output()
        .expect("run info");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(
        stdout.contains("test rig (serial A123)") && stdout.contains("frames      3"),
        "{stdout}"
    );
    assert!(
        stdout.contains("colour      8×6, registered to depth, in 2 of 3 frames"),
        "{stdout}"
    );

    edit(&dir.path().join("frames.csv"), "2,33333,", "2,1,");
    let out = std::process::Command::new(bin)
        .arg("info")
        .arg(dir.path())
        .output()
        .expect("run info");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("frames.csv: line 4: column `timestamp_us`"),
        "{stderr}"
    );
}

/// The sample with one `key = value` line of `[depth]` replaced; the error opening it.
fn with_depth_value(dir: &Path, key: &str, value: &str) -> String {
    write_sample(dir);
    let path = dir.join("session.toml");
    let text = fs::read_to_string(&path).expect("read");
    let edited: String = text
        .lines()
        .map(|l| {
            if l.starts_with(&format!("{key} =")) {
                format!("{key} = {value}\n")
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    assert_ne!(edited, text, "{key} not in the manifest");
    fs::write(&path, edited).expect("write");
    match Recording::open(dir) {
        Ok(_) => panic!("{key} = {value} was accepted"),
        Err(err) => err.to_string(),
    }
}

#[test]
fn implausible_manifest_values_are_refused_by_name_with_their_range() {
    for (key, value, field, range) in [
        ("unit_mm", "1e300", "`depth.unit_mm`", "0.001…10"),
        ("unit_mm", "1e-9", "`depth.unit_mm`", "0.001…10"),
        ("fx", "1e-300", "`depth.fx`", "field of view"),
        ("fy", "1e12", "`depth.fy`", "field of view"),
        ("cx", "1e12", "`depth.cx`", "0…8 pixels"),
        ("cy", "-3", "`depth.cy`", "0…6 pixels"),
    ] {
        let dir = tempfile::tempdir().expect("tempdir");
        let msg = with_depth_value(dir.path(), key, value);
        assert!(
            msg.contains("session.toml") && msg.contains(field) && msg.contains(range),
            "{key} = {value}: {msg}"
        );
        assert!(msg.len() < 300, "{msg}");
    }
    // Extreme but finite distortion: the coefficients' limits.
    let dir = tempfile::tempdir().expect("tempdir");
    let msg = with_depth_value(
        dir.path(),
        "unit_mm",
        "1.0\ndistortion = [1e12, 0, 0, 0, 0]",
    );
    assert!(
        msg.contains("`depth.distortion`") && msg.contains("|k| ≤ 100"),
        "{msg}"
    );
}

#[test]
fn a_frame_size_beyond_the_memory_budget_is_refused_before_any_frame_is_read() {
    // 16384 × 16384 was accepted and made `measure` allocate 6.5 GB for its tables.
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    let path = dir.path().join("session.toml");
    let text = fs::read_to_string(&path).expect("read");
    let big = text
        .replacen(&format!("width = {W}\n"), "width = 16384\n", 1)
        .replacen(&format!("height = {H}\n"), "height = 16384\n", 1)
        .replace("cx = 3.5", "cx = 8191.5")
        .replace("cy = 2.5", "cy = 8191.5");
    fs::write(&path, big).expect("write");
    let msg = Recording::open(dir.path())
        .expect_err("refused")
        .to_string();
    assert!(
        msg.contains("depth.width × depth.height") && msg.contains("16777216"),
        "{msg}"
    );
}

#[test]
fn a_recording_without_frames_is_refused_clearly() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    let index = dir.path().join("frames.csv");
    let header = fs::read_to_string(&index)
        .expect("read")
        .lines()
        .next()
        .expect("header")
        .to_owned();
    fs::write(&index, format!("{header}\n")).expect("write");
    let err = Recording::open(dir.path()).expect_err("refused");
    assert!(matches!(err, RecordingError::NoFrames { .. }), "{err:?}");
    assert!(err.to_string().contains("lists no frame"), "{err}");
}

#[test]
fn a_long_timestamp_gap_is_reported_on_its_row() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    let eleven_days_us = 11 * 86_400 * 1_000_000u64;
    edit(
        &dir.path().join("frames.csv"),
        "2,33333,",
        &format!("2,{},", 33_333 + eleven_days_us),
    );
    let recording = Recording::open(dir.path()).expect("open");
    let gaps: Vec<Option<u64>> = recording
        .entries()
        .expect("entries")
        .map(|e| e.expect("row").long_gap_us)
        .collect();
    assert_eq!(gaps, [None, None, Some(eleven_days_us)]);
}

#[test]
fn errors_quote_only_a_prefix_of_a_huge_value() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    let huge = "9".repeat(10_000_000);
    edit(
        &dir.path().join("frames.csv"),
        "1,33333,",
        &format!("1,x{huge},"),
    );
    let msg = first_error(dir.path()).to_string();
    assert!(
        msg.contains("timestamp_us") && msg.contains("x999"),
        "{msg:.300}"
    );
    assert!(msg.len() < 400, "a {} byte message", msg.len());

    // A huge path in the depth column, and a huge value in the manifest.
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    edit(
        &dir.path().join("frames.csv"),
        "depth/000001.png",
        &format!("depth/{huge}.png"),
    );
    let msg = first_error(dir.path()).to_string();
    assert!(msg.contains("line 3"), "{msg:.300}");
    assert!(msg.len() < 600, "a {} byte message", msg.len());
    let dir = tempfile::tempdir().expect("tempdir");
    let msg = with_depth_value(dir.path(), "unit_mm", &format!("\"{huge}\""));
    assert!(msg.len() < 1000, "a {} byte message", msg.len());
}

#[test]
fn a_directory_where_a_frame_should_be_is_named_as_one() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_sample(dir.path());
    let frame = dir.path().join("depth/000001.png");
    fs::remove_file(&frame).expect("remove");
    fs::create_dir(&frame).expect("mkdir");
    let msg = first_error(dir.path()).to_string();
    assert!(
        msg.contains("line 3") && msg.contains("is a directory, not a file"),
        "{msg}"
    );
}
