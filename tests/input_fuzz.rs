//! No panic on any input file: property tests that feed mutated bytes of real files (the
//! bundled demo recording, the shipped configuration and recipe, a taught belt reference, a
//! calibration, PCD clouds in all three encodings) to the readers, and checks that each answers
//! with a value or an error. A panic fails the case (proptest catches it); the case counts are
//! small so `cargo test` stays quick; `examples/fuzz_inputs.rs` runs any count.

use std::fs;
use std::path::{Path, PathBuf};

use proptest::prelude::*;
use treadgauge::belt::{BeltReference, write_reference};
use treadgauge::calib::file::{CalibrationFile, CameraSection, FORMAT, RetentionSection};
use treadgauge::formats::pcd::parse_pcd;
use treadgauge::frame::Intrinsics;
use treadgauge::measure::{MeasureConfig, Measurer};
use treadgauge::recording::{Manifest, Recording, decode_depth_bytes};

fn demo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/demo")
}

/// One edit of a byte string.
#[derive(Debug, Clone)]
enum Edit {
    Replace(usize, u8),
    Insert(usize, u8),
    Delete(usize),
    Truncate(usize),
    /// A run of one byte, e.g. a huge number or a long line.
    Repeat(usize, u8, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        4 => (any::<usize>(), any::<u8>()).prop_map(|(at, b)| Edit::Replace(at, b)),
        2 => (any::<usize>(), any::<u8>()).prop_map(|(at, b)| Edit::Insert(at, b)),
        2 => any::<usize>().prop_map(Edit::Delete),
        1 => any::<usize>().prop_map(Edit::Truncate),
        1 => (any::<usize>(), prop::sample::select(b"09e-.,\n\" [=".to_vec()), 1..400usize)
            .prop_map(|(at, b, n)| Edit::Repeat(at, b, n)),
    ]
}

fn mutate(base: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut bytes = base.to_vec();
    for e in edits {
        let at = |i: usize, len: usize| if len == 0 { 0 } else { i % len };
        match *e {
            Edit::Replace(i, b) if !bytes.is_empty() => {
                let i = at(i, bytes.len());
                bytes[i] = b;
            }
            Edit::Insert(i, b) => bytes.insert(at(i, bytes.len() + 1), b),
            Edit::Delete(i) if !bytes.is_empty() => {
                bytes.remove(at(i, bytes.len()));
            }
            Edit::Truncate(i) => bytes.truncate(at(i, bytes.len() + 1)),
            Edit::Repeat(i, b, n) => {
                let i = at(i, bytes.len() + 1);
                bytes.splice(i..i, std::iter::repeat_n(b, n));
            }
            _ => {}
        }
    }
    bytes
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    prop::collection::vec(edit(), 1..6)
}

/// A PCD of `n` points with x, y, z and a colour field, in `data` encoding.
fn pcd(data: &str, n: usize) -> Vec<u8> {
    let header = format!(
        "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\n\
         WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n"
    );
    let mut bytes = header.into_bytes();
    let point = |i: usize| [i as f32 * 0.5, -(i as f32), 700.0 + i as f32];
    match data {
        "ascii" => {
            for i in 0..n {
                let [x, y, z] = point(i);
                bytes.extend(format!("{x} {y} {z} 4278190080\n").bytes());
            }
        }
        "binary" => {
            for i in 0..n {
                for v in point(i) {
                    bytes.extend(v.to_le_bytes());
                }
                bytes.extend(0u32.to_le_bytes());
            }
        }
        _ => {
            // Field by field: all x, all y, all z, all rgb.
            let mut raw = Vec::new();
            for axis in 0..3 {
                for i in 0..n {
                    raw.extend(point(i)[axis].to_le_bytes());
                }
            }
            raw.extend(std::iter::repeat_n(0u8, 4 * n));
            let packed = lzf::compress(&raw).unwrap_or_else(|_| raw.clone());
            bytes.extend((packed.len() as u32).to_le_bytes());
            bytes.extend((raw.len() as u32).to_le_bytes());
            bytes.extend(packed);
        }
    }
    bytes
}

#[test]
fn sample_clouds_parse() {
    for data in ["ascii", "binary", "binary_compressed"] {
        let cloud = parse_pcd(&pcd(data, 50), Path::new("t.pcd")).expect(data);
        assert_eq!(cloud.points.len(), 50, "{data}");
        assert_eq!(cloud.points[3].z, 703.0, "{data}");
    }
}

#[test]
fn a_compressed_payload_shorter_than_promised_is_an_error() {
    // The header promises 100 points, the payload decompresses to half of them: indexing
    // the short buffer used to panic.
    let n = 100;
    let raw: Vec<u8> = (0..n * 16 / 2).map(|i| (i % 251) as u8).collect();
    let packed = lzf::compress(&raw).unwrap_or_else(|_| raw.clone());
    let mut bytes = format!(
        "VERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\nWIDTH {n}\n\
         HEIGHT 1\nPOINTS {n}\nDATA binary_compressed\n"
    )
    .into_bytes();
    bytes.extend((packed.len() as u32).to_le_bytes());
    bytes.extend(((n * 16) as u32).to_le_bytes());
    bytes.extend(packed);
    let err = parse_pcd(&bytes, Path::new("short.pcd")).expect_err("refused");
    assert!(err.to_string().contains("short.pcd"), "{err}");
}

#[test]
fn a_huge_width_times_height_is_refused_before_allocating() {
    for (width, height) in [("100000", "100000"), ("4294967296", "4294967296")] {
        let bytes = format!(
            "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH {width}\nHEIGHT {height}\n\
             DATA ascii\n"
        );
        let err = parse_pcd(bytes.as_bytes(), Path::new("big.pcd")).expect_err("refused");
        assert!(err.to_string().contains("WIDTH"), "{err}");
    }
    let bytes = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 16000000\n\
                 HEIGHT 1\nDATA ascii\n1 2 3\n";
    let err = parse_pcd(bytes.as_bytes(), Path::new("claims.pcd")).expect_err("refused");
    assert!(err.to_string().contains("cannot hold"), "{err}");
}

/// A throw-away recording copied from the demo (manifest, index, the first `frames` images).
fn demo_copy(frames: usize) -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("tempdir");
    fs::create_dir(dir.path().join("depth")).expect("mkdir");
    fs::copy(demo().join("session.toml"), dir.path().join("session.toml")).expect("copy");
    let index = fs::read_to_string(demo().join("frames.csv")).expect("index");
    let kept: Vec<&str> = index.lines().take(frames + 1).collect();
    fs::write(dir.path().join("frames.csv"), kept.join("\n") + "\n").expect("write");
    for i in 0..frames {
        let name = format!("depth/{i:06}.png");
        fs::copy(demo().join(&name), dir.path().join(&name)).expect("copy");
    }
    dir
}

/// Reads every row and frame of a recording, measuring the first frame that decodes.
fn read_all(dir: &Path) {
    let Ok(recording) = Recording::open(dir) else {
        return;
    };
    let Ok(frames) = recording.frames() else {
        return;
    };
    let mut measured = false;
    for frame in frames.take(8) {
        if let (Ok(frame), false) = (frame, measured) {
            measured = true;
            if let Ok(mut measurer) =
                Measurer::new(&recording.intrinsics(), MeasureConfig::default())
            {
                let _ = measurer.measure(&frame.depth);
            }
        }
    }
}

/// A loader's answer, the error as text.
type Load = fn(&Path) -> Result<(), String>;

fn sample_toml_files(dir: &Path) -> Vec<(PathBuf, Load)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let belt = dir.join("belt.toml");
    let reference = BeltReference {
        version: 1,
        created: "2026-12-15T05:00:00Z".into(),
        calibration: "none".into(),
        frames: 10,
        plane: [0.0, 0.0, -1.0, 700.0],
        cloud: (0..120).map(|i| [f64::from(i), 0.0, 700.0]).collect(),
    };
    write_reference(&belt, &reference).expect("belt reference");
    let calibration = dir.join("calibration.toml");
    calibration_sample()
        .save(&calibration)
        .expect("calibration");
    let config = dir.join("config.toml");
    // The demo configuration with its relative paths made absolute, so it loads from here.
    let text = fs::read_to_string(root.join("config/demo.toml")).expect("config");
    let text = text.replace("\"../tests/data/demo\"", &format!("{:?}", demo()));
    let text = text.replace(
        "\"../target/treadgauge-demo.db\"",
        &format!("{:?}", dir.join("demo.db")),
    );
    fs::write(&config, text).expect("config");
    let recipe = dir.join("recipe-aliquot.toml");
    fs::copy(root.join("config/recipe-aliquot.toml"), &recipe).expect("recipe");
    vec![
        (belt, |p| {
            BeltReference::load(p).map(drop).map_err(|e| e.to_string())
        }),
        (calibration, |p| {
            CalibrationFile::load(p)
                .map(drop)
                .map_err(|e| e.to_string())
        }),
        (config, |p| {
            treadgauge::config::DaemonConfig::load(p)
                .map(drop)
                .map_err(|e| e.to_string())
        }),
        (recipe, |p| {
            treadgauge::config::load_recipe(p)
                .map(drop)
                .map_err(|e| e.to_string())
        }),
    ]
}

fn calibration_sample() -> CalibrationFile {
    CalibrationFile {
        format: FORMAT.to_owned(),
        version: 1,
        board: "9x6".to_owned(),
        square_mm: 36.0,
        views: 0,
        corners: 0,
        left: CameraSection {
            intrinsics: Intrinsics::from_horizontal_fov(640, 480, 58.4),
            rms_px: 0.0,
        },
        right: None,
        stereo: None,
        retention: RetentionSection {
            mode: "off".to_owned(),
            selection: "inliers".to_owned(),
            r: 1.0,
            dropped: 0,
            gross_errors: 0,
            rms_kept_px: 0.0,
            rms_all_px: 0.0,
            rms_inliers_px: 0.0,
            stereo_rms_kept_px: None,
            stereo_rms_all_px: None,
            stereo_rms_inliers_px: None,
        },
    }
}

#[test]
fn the_toml_samples_load_unmutated() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (path, loads) in sample_toml_files(dir.path()) {
        if let Err(err) = loads(&path) {
            panic!("{}: {err}", path.display());
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn mutated_pcd_files_never_panic(kind in 0..3usize, n in 1..40usize, e in edits()) {
        let base = pcd(["ascii", "binary", "binary_compressed"][kind], n);
        let _ = parse_pcd(&mutate(&base, &e), Path::new("fuzz.pcd"));
    }

    #[test]
    fn mutated_manifests_never_panic(e in edits()) {
        let base = fs::read(demo().join("session.toml")).expect("manifest");
        let text = String::from_utf8_lossy(&mutate(&base, &e)).into_owned();
        if let Ok(manifest) = Manifest::parse(&text, Path::new("session.toml")) {
            prop_assert!(manifest.validate(Path::new("session.toml")).is_ok());
        }
    }

    #[test]
    fn mutated_depth_pngs_never_panic(e in prop::collection::vec(edit(), 1..4)) {
        let base = fs::read(demo().join("depth/000010.png")).expect("png");
        let _ = decode_depth_bytes(&mutate(&base, &e), Path::new("fuzz.png"), 640, 480);
    }

    #[test]
    fn mutated_toml_files_never_panic(which in 0..4usize, e in edits()) {
        let dir = tempfile::tempdir().expect("tempdir");
        let files = sample_toml_files(dir.path());
        let (path, loads) = &files[which];
        let base = fs::read(path).expect("sample");
        fs::write(path, mutate(&base, &e)).expect("write");
        let _ = loads(path);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn mutated_recordings_never_panic(manifest in edits(), index in edits(), which in 0..3usize) {
        let dir = demo_copy(3);
        let target = ["session.toml", "frames.csv", "depth/000001.png"][which];
        let path = dir.path().join(target);
        let base = fs::read(&path).expect("file");
        fs::write(&path, mutate(&base, if which == 0 { &manifest } else { &index })).expect("write");
        read_all(dir.path());
    }
}
