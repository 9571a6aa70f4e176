//! `treadgauge gauge-study` end to end on short synthetic recordings of a master: the JSON
//! object and its keys, the PNG, the refusal below 25 measurements naming the count, and the
//! piece-level study of a conveyor recording. The formulas are tested on hand-worked values in
//! `src/capability/gauge.rs`.

mod support;

use std::path::Path;

use treadgauge::synth::SynthOptions;

fn gauge_study(args: &[&str]) -> (bool, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .arg("gauge-study")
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

const RECIPE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/config/recipe-aliquot.toml");
const MASTER: &str = "150.17x37x25.98";

fn static_master(dir: &Path, name: &str, frames: u32) -> std::path::PathBuf {
    let scene = support::depth_only(SynthOptions {
        frames: Some(frames),
        seed: 3,
        yaw_deg: 4.0,
        ..support::aliquot()
    });
    support::write_recording(dir, name, scene).0
}

#[test]
fn a_static_master_gives_a_type1_study_per_dimension_and_a_plot() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = static_master(dir.path(), "master", 25);
    let plot = dir.path().join("study.png");
    let (ok, out, err) = gauge_study(&[
        text(&rec),
        "--master-mm",
        MASTER,
        "--recipe",
        RECIPE,
        "--json",
        "--plot",
        text(&plot),
    ]);
    assert!(ok, "{err}");
    let study: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON object");
    for (name, nominal, pct) in [
        ("length", 150.17, 2.0),
        ("width", 37.0, 2.0),
        ("thickness", 25.98, 3.5),
    ] {
        let d = &study[name];
        for key in ["n", "mean", "s", "bias", "cg", "cgk", "capable"] {
            assert!(d.get(key).is_some(), "{name}.{key} missing: {d}");
        }
        assert_eq!(d["n"], 25, "every frame of the static master is measured");
        let f = |k: &str| d[k].as_f64().expect("a number");
        // T is twice the grade-1 band of the recipe's nominal; the indices follow from it.
        let t = 2.0 * pct / 100.0 * nominal;
        assert!((f("tolerance_mm") - t).abs() < 1e-9, "{d}");
        assert!((f("cg") - 0.2 * t / (6.0 * f("s"))).abs() < 1e-9, "{d}");
        assert!(
            (f("cgk") - (0.1 * t - f("bias").abs()) / (3.0 * f("s"))).abs() < 1e-9,
            "{d}"
        );
        assert!(f("bias").abs() < 0.5 && f("s") < 0.3, "{name}: {d}");
        assert_eq!(d["capable"], f("cg") >= 1.33 && f("cgk") >= 1.33);
    }
    assert!(
        study.get("pieces").is_none(),
        "one static piece: no piece-level study"
    );
    let image = image::open(&plot).expect("the plot decodes");
    assert_eq!((image.width(), image.height()), (1200, 1020));
    // The same picture as SVG beside it: XML of the same size, the titles as text.
    let svg = std::fs::read_to_string(dir.path().join("study.svg")).expect("the SVG");
    let doc = roxmltree::Document::parse(&svg).expect("the SVG is XML");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    assert_eq!(doc.root_element().attribute("height"), Some("1020"));
    let titles = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text())
        .filter(|t| t.trim().starts_with("thickness: n 25"))
        .count();
    assert_eq!(titles, 1, "the thickness run chart's title");

    let (ok, table, err) = gauge_study(&[text(&rec), "--master-mm", MASTER, "--recipe", RECIPE]);
    assert!(ok, "{err}");
    assert!(
        table.contains("Cgk") && table.lines().any(|l| l.starts_with("thickness")),
        "{table}"
    );
    assert!(
        table.contains("T = 2 x the grade-1 band: length grade 1 (+-2.0 %)"),
        "{table}"
    );

    // Against the recipe's own limits: it requires grade 2 (SW2 ±2.5 %, ST2 ±5.0 %), so T is
    // 5 % and 10 % of nominal and the same measurements give Cg 1.25 and 10/7 times larger.
    let (ok, out, err) = gauge_study(&[
        text(&rec),
        "--master-mm",
        MASTER,
        "--recipe",
        RECIPE,
        "--json",
        "--tolerance",
        "recipe",
    ]);
    assert!(ok, "{err}");
    let recipe_study: serde_json::Value = serde_json::from_str(out.trim()).expect("JSON");
    for (name, nominal, pct, grade1_pct) in [
        ("length", 150.17, 2.5, 2.0),
        ("width", 37.0, 2.5, 2.0),
        ("thickness", 25.98, 5.0, 3.5),
    ] {
        let (d, g1) = (&recipe_study[name], &study[name]);
        let f = |v: &serde_json::Value, k: &str| v[k].as_f64().expect("a number");
        let t = 2.0 * pct / 100.0 * nominal;
        assert!((f(d, "tolerance_mm") - t).abs() < 1e-9, "{d}");
        assert!(
            (f(d, "cg") / f(g1, "cg") - pct / grade1_pct).abs() < 1e-9,
            "{name}: {d} vs {g1}"
        );
        assert_eq!(d["n"], g1["n"]);
    }
    assert_eq!(recipe_study["width"]["tolerance_from"], "grade 2 (+-2.5 %)");
    assert_eq!(study["width"]["tolerance_from"], "grade 1 (+-2.0 %)");

    // A one-sided absolute limit has no width: refused naming the recipe file and the field.
    let one_sided = dir.path().join("one-sided.toml");
    let recipe_text = std::fs::read_to_string(RECIPE).expect("the recipe");
    std::fs::write(
        &one_sided,
        recipe_text.replace("# upper_mm = 1.2", "upper_mm = 1.2"),
    )
    .expect("write");
    let (ok, _, err) = gauge_study(&[
        text(&rec),
        "--master-mm",
        MASTER,
        "--recipe",
        text(&one_sided),
        "--tolerance",
        "recipe",
    ]);
    assert!(
        !ok && err.contains("one-sided.toml") && err.contains("[thickness]"),
        "{err}"
    );
}

#[test]
fn fewer_than_25_measurements_are_refused_naming_the_count() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = static_master(dir.path(), "short", 24);
    let (ok, _, err) = gauge_study(&[text(&rec), "--master-mm", MASTER, "--recipe", RECIPE]);
    assert!(
        !ok && err.contains("24 measurements") && err.contains("25"),
        "{err}"
    );
    let (ok, _, err) = gauge_study(&[text(&rec), "--master-mm", "150x37", "--recipe", RECIPE]);
    assert!(!ok && err.contains("--master-mm"), "{err}");
}

#[test]
fn a_conveyor_recording_adds_the_piece_level_study() {
    let dir = tempfile::tempdir().expect("tempdir");
    // One master passing again and again: no size spread, no rejects.
    let scene = support::depth_only(SynthOptions {
        conveyor: true,
        fps: 30.0,
        speed_mm_s: 500.0,
        gap_mm: 300.0,
        pieces: 3,
        size_sigma: 0.0,
        reject_every: 0,
        seed: 8,
        ..support::aliquot()
    });
    let (rec, _) = support::write_recording(dir.path(), "conveyor", scene);
    let (ok, out, err) = gauge_study(&[
        text(&rec),
        "--master-mm",
        MASTER,
        "--recipe",
        RECIPE,
        "--json",
    ]);
    assert!(ok, "{err}");
    let study: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON object");
    let pieces = &study["pieces"];
    assert_eq!(pieces["count"], 3, "{study}");
    assert!(
        pieces["refused"]
            .as_str()
            .is_some_and(|r| r.contains("3 pieces")),
        "three passes are too few for a study: {pieces}"
    );
}
