//! `treadgauge stats` on stores with known results: the JSON figures against a hand
//! computation, the selection (`--recipe`, `--last`, `--since`), the refusal of mixed recipes,
//! the PNG charts and the errors that name the file.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;
use treadgauge::line::{PieceReport, Published};
use treadgauge::measurand::PerMeasurand;
use treadgauge::store::{Evidence, Provenance, ResultStore, StoredResult};
use treadgauge::verdict::{Recipe, judge_piece};

/// 2026-12-15T06:00:00Z in µs since the epoch.
const T0_US: u64 = 1_797_314_400_000_000;

fn recipe(id: u16) -> Recipe {
    Recipe {
        id,
        name: format!("test {id}"),
        ..Recipe::nominal(100.0, 40.0, 20.0)
    }
}

/// A result of `recipe` with the given dimensions (mm), `valid` or not, `seconds` after T0.
fn piece(
    recipe: &Recipe,
    seq: u16,
    [l, w, t]: [f64; 3],
    valid: bool,
    seconds: u64,
) -> StoredResult {
    let verdict = judge_piece(
        recipe,
        PerMeasurand::from_array([Some(l), Some(w), Some(t)]),
    );
    StoredResult {
        published: Published {
            seq,
            piece_no: u32::from(seq),
            piece_tag: 0,
            report: PieceReport {
                pass: verdict.pass && valid,
                valid,
                measurands: verdict.measurands,
                overall_grade: u16::from(verdict.overall_grade),
                quality: if valid { 900 } else { 0 },
                quality_flags: if valid { 0 } else { 1 },
                recipe_id: recipe.id,
                timestamp_us: T0_US + seconds * 1_000_000,
                frame_id: u32::from(seq),
                latency_ms: 5,
                profile: None,
            },
        },
        recipe: Some(recipe.clone()),
        buffered: false,
        frames_used: 5,
        spread_mm: PerMeasurand::from_array([None; 3]),
        provenance: Provenance::default(),
        evidence: Evidence::default(),
    }
}

fn store_with(path: &Path, results: &[StoredResult]) {
    let (mut store, _) = ResultStore::open(path, "test", 8).expect("the store opens");
    for result in results {
        store.commit_result(result).expect("commit");
    }
}

/// Five valid pieces of recipe 3 and an invalid one (4th, with a length far off that would
/// spoil every figure if it were counted), one second apart.
fn known_results() -> Vec<StoredResult> {
    let r = recipe(3);
    let rows = [
        [100.0, 40.0, 20.0],
        [100.4, 40.2, 20.0],
        [99.8, 39.9, 20.8],
        [120.0, 30.0, 10.0],
        [100.2, 40.1, 21.2],
        [100.6, 40.3, 22.0],
    ];
    rows.iter()
        .enumerate()
        .map(|(k, dims)| piece(&r, k as u16 + 1, *dims, k != 3, k as u64))
        .collect()
}

fn stats(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .arg("stats")
        .args(args)
        .output()
        .expect("treadgauge runs")
}

fn text(path: &Path) -> &str {
    path.to_str().expect("a UTF-8 path")
}

fn json(args: &[&str]) -> Value {
    let output = stats(args);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).expect("one JSON object")
}

fn db_with(dir: &tempfile::TempDir, results: &[StoredResult]) -> PathBuf {
    let db = dir.path().join("results.db");
    store_with(&db, results);
    db
}

fn assert_close(value: &Value, expected: f64, what: &str) {
    let got = value
        .as_f64()
        .unwrap_or_else(|| panic!("{what}: {value} is no number"));
    assert!((got - expected).abs() < 1e-9, "{what}: {got} != {expected}");
}

#[test]
fn the_json_figures_match_a_hand_computation() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = db_with(&dir, &known_results());
    let report = json(&["--db", text(&db), "--json"]);
    assert_eq!(report["recipe_id"], 3);
    assert_eq!(report["pieces"], 6);
    assert_eq!(report["invalid"], 1);
    assert_eq!(report["first_time"], "2026-12-15T06:00:00.000000Z");

    // The recipe requires grade 2 (Recipe::nominal), so capability is against the limits that
    // pass pieces: SW2 ±2.5 %, ST2 ±5.0 % (until issue 30 it was grade 1's, ±2 %/±3.5 %).
    // Length 100.0, 100.4, 99.8, 100.2, 100.6 against grade 2 = 100 ± 2.5 % = 97.5..102.5:
    // mean 501 / 5 = 100.2; squares of the deviations 0.04 + 0.04 + 0.16 + 0 + 0.16 = 0.40,
    // s = √(0.40 / 4) = √0.1; moving ranges 0.4, 0.6, 0.4, 0.4: MR̄ = 0.45, s within =
    // 0.45 / 1.128. Cp = 5 / (6 × 0.45 / 1.128) = 2.088…; Cpk = min(2.3, 2.7) / (3 × 0.45 /
    // 1.128) = 1.9218…; Pp = 5 / (6√0.1); Ppk = 2.3 / (3√0.1). I chart 100.2 ± 2.66 × 0.45 = 99.003 ..
    // 101.397, MR UCL 3.267 × 0.45 = 1.47015. Grades: five grade 1, the invalid piece invalid.
    let length = &report["length"];
    assert_eq!(length["n"], 5);
    let s = 0.1f64.sqrt();
    for (field, expected) in [
        ("mean", 100.2),
        ("sd", s),
        ("sd_within", 0.45 / 1.128),
        ("cp", 5.0 * 1.128 / 2.7),
        ("cpk", 2.3 * 1.128 / 1.35),
        ("pp", 5.0 / (6.0 * s)),
        ("ppk", 2.3 / (3.0 * s)),
        ("lsl_mm", 97.5),
        ("usl_mm", 102.5),
    ] {
        assert_close(&length[field], expected, &format!("length.{field}"));
    }
    for (field, expected) in [
        ("center", 100.2),
        ("ucl", 101.397),
        ("lcl", 99.003),
        ("mr_center", 0.45),
        ("mr_ucl", 1.47015),
    ] {
        assert_close(
            &length["imr"][field],
            expected,
            &format!("length.imr.{field}"),
        );
    }
    assert_eq!(length["imr"]["beyond"], serde_json::json!([]));
    assert_eq!(length["limits"], "grade 2 (+-2.5 %)");
    assert_eq!(length["out_of_spec"], serde_json::json!([]));
    assert_close(&length["grade_share"]["1"], 5.0 / 6.0, "length grade 1");
    assert_close(
        &length["grade_share"]["invalid"],
        1.0 / 6.0,
        "length invalid",
    );

    // Width 40.0, 40.2, 39.9, 40.1, 40.3 against 40 ± 1.0 (2.5 %): mean 40.1; squares 0.01 +
    // 0.01 + 0.04 + 0 + 0.04 = 0.10, s = √0.025; MR 0.2, 0.3, 0.2, 0.2: MR̄ 0.225.
    // Cp = 2 × 1.128 / 1.35; Cpk = min(0.9, 1.1) × 1.128 / 0.675; Pp = 2 / (6√0.025);
    // Ppk = 0.9 / (3√0.025).
    let width = &report["width"];
    let s = 0.025f64.sqrt();
    for (field, expected) in [
        ("mean", 40.1),
        ("sd", s),
        ("cp", 2.0 * 1.128 / 1.35),
        ("cpk", 0.9 * 1.128 / 0.675),
        ("pp", 2.0 / (6.0 * s)),
        ("ppk", 0.9 / (3.0 * s)),
    ] {
        assert_close(&width[field], expected, &format!("width.{field}"));
    }

    // Thickness 20.0, 20.0, 20.8, 21.2, 22.0 against 20 ± 5.0 % = 19..21: mean 20.8;
    // squares 0.64 + 0.64 + 0 + 0.16 + 1.44 = 2.88, s = √0.72; MR 0, 0.8, 0.4, 0.8: MR̄ 0.5.
    // Cp = 2 × 1.128 / 3; Cpk = (21 − 20.8) × 1.128 / 1.5; Pp = 2 / (6√0.72); Ppk = 0.2 /
    // (3√0.72). 21.2 and 22.0 (pieces 5 and 6) are outside 19..21: out of spec. Grades (ST 3.5/5/7 %): 20.0 ×2
    // grade 1, 20.8 (+4 %) grade 2, 21.2 (+6 %) grade 3, 22.0 (+10 %) grade 4, one invalid.
    let thickness = &report["thickness"];
    let s = 0.72f64.sqrt();
    for (field, expected) in [
        ("mean", 20.8),
        ("sd", s),
        ("sd_within", 0.5 / 1.128),
        ("cp", 2.0 * 1.128 / 3.0),
        ("cpk", 0.2 * 1.128 / 1.5),
        ("pp", 2.0 / (6.0 * s)),
        ("ppk", 0.2 / (3.0 * s)),
    ] {
        assert_close(&thickness[field], expected, &format!("thickness.{field}"));
    }
    assert_eq!(
        thickness["grade_count"],
        serde_json::json!({"1": 2, "2": 1, "3": 1, "4": 1, "invalid": 1})
    );
    assert_close(
        &thickness["grade_share"]["4"],
        1.0 / 6.0,
        "thickness grade 4",
    );
    let outside: Vec<(u64, f64)> = thickness["out_of_spec"]
        .as_array()
        .expect("a list")
        .iter()
        .map(|p| {
            (
                p["piece_no"].as_u64().unwrap_or(0),
                p["value_mm"].as_f64().unwrap_or(0.0),
            )
        })
        .collect();
    assert_eq!(outside, [(5, 21.2), (6, 22.0)]);

    let table = stats(&["--db", text(&db)]);
    let table = String::from_utf8_lossy(&table.stdout);
    assert!(
        table.contains("recipe 3 'test 3', 6 pieces (1 invalid"),
        "{table}"
    );
    let cpk = table
        .lines()
        .find(|l| l.starts_with("Cpk"))
        .unwrap_or_default();
    assert_eq!(
        cpk.split_whitespace().collect::<Vec<_>>(),
        ["Cpk", "1.92", "1.50", "0.15"],
        "{table}"
    );
    let out = table
        .lines()
        .find(|l| l.starts_with("out of spec"))
        .unwrap_or_default();
    assert_eq!(
        out.split_whitespace().collect::<Vec<_>>(),
        ["out", "of", "spec", "0", "0", "2"],
        "{table}"
    );
    assert!(
        table.contains(
            "capability against the limits pass/fail uses: length grade 2 (+-2.5 %), width \
             grade 2 (+-2.5 %), thickness grade 2 (+-5.0 %)"
        ),
        "{table}"
    );
    assert!(
        table.contains("thickness out of spec: piece 6 (row 6, seq 6, 2026-12-15T06:00:05.000000Z) 22.000 mm above USL"),
        "{table}"
    );
}

#[test]
fn a_point_beyond_the_limits_is_named_by_its_piece() {
    // Nine pieces at 100.0 then one at 101.5: mean 100.15, MR̄ = 1.5 / 9, UCL = 100.15 +
    // 2.66 × 1.5 / 9 = 100.593…: piece 10 (row 10) is beyond, and so is its moving range
    // (1.5 > 3.267 × 1.5 / 9 = 0.5445).
    let r = recipe(3);
    let mut results: Vec<StoredResult> = (1..=9)
        .map(|k| piece(&r, k, [100.0, 40.0, 20.0], true, u64::from(k)))
        .collect();
    results.push(piece(&r, 10, [101.5, 40.0, 20.0], true, 10));
    let dir = tempfile::tempdir().expect("tempdir");
    let db = db_with(&dir, &results);
    let report = json(&["--db", text(&db), "--json"]);
    let imr = &report["length"]["imr"];
    assert_close(&imr["ucl"], 100.15 + 2.66 * 1.5 / 9.0, "ucl");
    assert_eq!(imr["beyond"].as_array().map(Vec::len), Some(1), "{imr}");
    assert_eq!(imr["beyond"][0]["piece_no"], 10);
    assert_eq!(imr["beyond"][0]["id"], 10);
    assert_close(&imr["beyond"][0]["value_mm"], 101.5, "beyond value");
    assert_eq!(imr["mr_beyond"][0]["piece_no"], 10);
    // Constant width and thickness: no sigma, so no index.
    assert_eq!(report["width"]["cp"], Value::Null);
    assert_eq!(report["thickness"]["ppk"], Value::Null);
    let table = stats(&["--db", text(&db)]);
    let table = String::from_utf8_lossy(&table.stdout);
    assert!(
        table.contains("length beyond: piece 10 (row 10, seq 10"),
        "{table}"
    );
}

#[test]
fn last_and_since_select_the_newest_results() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = db_with(&dir, &known_results());
    let last = json(&["--db", text(&db), "--json", "--last", "3"]);
    // The newest three: the invalid 4th, then 100.2 and 100.6.
    assert_eq!(
        (last["pieces"].as_u64(), last["invalid"].as_u64()),
        (Some(3), Some(1))
    );
    assert_close(&last["length"]["mean"], 100.4, "mean of the last 3");
    // At or after T0 + 4 s: the 5th and 6th.
    let since = json(&[
        "--db",
        text(&db),
        "--json",
        "--since",
        "2026-12-15T07:00:04+01:00",
    ]);
    assert_eq!(since["pieces"], 2);
    assert_eq!(since["first_time"], "2026-12-15T06:00:04.000000Z");
    let bad = stats(&["--db", text(&db), "--since", "yesterday"]);
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(
        !bad.status.success() && stderr.contains("RFC 3339"),
        "{stderr}"
    );
    let none = stats(&["--db", text(&db), "--since", "2027-01-01T00:00:00Z"]);
    let stderr = String::from_utf8_lossy(&none.stderr);
    assert!(
        !none.status.success() && stderr.contains("results.db: no results since"),
        "{stderr}"
    );
}

#[test]
fn mixed_recipes_are_refused_listing_their_ids() {
    let mut results = known_results();
    let other = recipe(7);
    results.push(piece(&other, 7, [100.1, 40.0, 20.0], true, 7));
    results.push(piece(&other, 8, [100.3, 40.0, 20.0], true, 8));
    let dir = tempfile::tempdir().expect("tempdir");
    let db = db_with(&dir, &results);
    let refused = stats(&["--db", text(&db)]);
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success(), "{stderr}");
    assert!(
        stderr.contains("results.db")
            && stderr.contains("recipes 3, 7")
            && stderr.contains("--recipe"),
        "{stderr}"
    );
    let seven = json(&["--db", text(&db), "--json", "--recipe", "7"]);
    assert_eq!(
        (seven["recipe_id"].as_u64(), seven["pieces"].as_u64()),
        (Some(7), Some(2))
    );
    assert_close(&seven["length"]["mean"], 100.2, "recipe 7 mean");
    let three = json(&["--db", text(&db), "--json", "--recipe", "3"]);
    assert_eq!(three["length"]["n"], 5);
    let missing = stats(&["--db", text(&db), "--recipe", "9"]);
    let stderr = String::from_utf8_lossy(&missing.stderr);
    assert!(stderr.contains("no results of recipe 9"), "{stderr}");
}

#[test]
fn plot_writes_the_charts_as_pngs_of_their_sizes_and_svgs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = db_with(&dir, &known_results());
    let plots = dir.path().join("charts");
    let output = stats(&["--db", text(&db), "--json", "--plot", text(&plots)]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice::<Value>(&output.stdout).expect("stdout stays one JSON object");
    for dimension in ["length", "width", "thickness"] {
        for (kind, size) in [("imr", (1200, 800)), ("hist", (1000, 600))] {
            let path = plots.join(format!("{dimension}_{kind}.png"));
            let image = image::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert_eq!((image.width(), image.height()), size, "{}", path.display());
            let rgb = image.to_rgb8();
            let first = rgb.get_pixel(0, 0);
            assert!(
                rgb.pixels().any(|p| p != first),
                "{} is not blank",
                path.display()
            );
            // The SVG beside it is XML: a root <svg> of the same size, its title as text.
            let svg_path = plots.join(format!("{dimension}_{kind}.svg"));
            let svg = std::fs::read_to_string(&svg_path).expect("the SVG");
            let doc = roxmltree::Document::parse(&svg)
                .unwrap_or_else(|e| panic!("{}: {e}", svg_path.display()));
            let root = doc.root_element();
            assert_eq!(root.tag_name().name(), "svg", "{}", svg_path.display());
            assert_eq!(root.attribute("width"), Some(size.0.to_string().as_str()));
            assert_eq!(root.attribute("height"), Some(size.1.to_string().as_str()));
            let texts: Vec<&str> = doc
                .descendants()
                .filter(|n| n.has_tag_name("text"))
                .filter_map(|n| n.text())
                .map(str::trim)
                .collect();
            let title = texts
                .iter()
                .find(|t| t.starts_with(&format!("{dimension}: ")));
            assert!(
                title.is_some_and(|t| t.ends_with("limits grade 2")),
                "{}: {texts:?}",
                svg_path.display()
            );
        }
    }
}

#[test]
fn a_missing_or_foreign_file_is_named() {
    let dir = tempfile::tempdir().expect("tempdir");
    let missing = dir.path().join("nothing-here.db");
    let output = stats(&["--db", text(&missing)]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success() && stderr.contains("nothing-here.db"),
        "{stderr}"
    );
    assert!(!missing.exists(), "a read-only open creates nothing");
    let foreign = dir.path().join("notes.db");
    std::fs::write(&foreign, "these are notes, not a store\n".repeat(100)).expect("write");
    let output = stats(&["--db", text(&foreign)]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success() && stderr.contains("notes.db"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_to_string(&foreign).expect("read"),
        "these are notes, not a store\n".repeat(100),
        "left alone"
    );
}

#[test]
fn absolute_recipe_limits_replace_the_grade() {
    // Thickness limited to −0.5 / +1.5 mm around 20: 19.5..21.5. Of 20.0, 20.0, 20.8, 21.2,
    // 22.0 only 22.0 (piece 6) is outside; Cpk = min(21.5 − 20.8, 20.8 − 19.5) / (3 × 0.5 /
    // 1.128) = 0.7 × 1.128 / 1.5.
    let mut r = recipe(3);
    r.specs[treadgauge::measurand::Measurand::Thickness].lower_mm = Some(-0.5);
    r.specs[treadgauge::measurand::Measurand::Thickness].upper_mm = Some(1.5);
    let results: Vec<StoredResult> = known_results()
        .into_iter()
        .map(|mut result| {
            result.recipe = Some(r.clone());
            result
        })
        .collect();
    let dir = tempfile::tempdir().expect("tempdir");
    let db = db_with(&dir, &results);
    let report = json(&["--db", text(&db), "--json"]);
    let thickness = &report["thickness"];
    assert_eq!(thickness["limits"], "recipe limits");
    assert_close(&thickness["lsl_mm"], 19.5, "lsl");
    assert_close(&thickness["usl_mm"], 21.5, "usl");
    assert_close(&thickness["cpk"], 0.7 * 1.128 / 1.5, "cpk");
    assert_eq!(thickness["out_of_spec"][0]["piece_no"], 6);
    assert_eq!(thickness["out_of_spec"].as_array().map(Vec::len), Some(1));
    assert_eq!(report["length"]["limits"], "grade 2 (+-2.5 %)");
}

#[test]
fn config_finds_the_store_of_the_daemons_configuration() {
    let dir = tempfile::tempdir().expect("tempdir");
    db_with(&dir, &known_results());
    let config = dir.path().join("treadgauge.toml");
    std::fs::write(&config, "[store]\npath = \"results.db\"\n").expect("write");
    // Run from elsewhere: the path is resolved against the configuration's folder.
    let report = json(&["--config", text(&config), "--json"]);
    assert_eq!(report["pieces"], 6);
    let none = dir.path().join("nostore.toml");
    std::fs::write(&none, "[plc]\nbind = \"127.0.0.1:0\"\n").expect("write");
    let output = stats(&["--config", text(&none)]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success() && stderr.contains("nostore.toml: no [store] section"),
        "{stderr}"
    );
    let neither = stats(&[]);
    assert!(!neither.status.success());
}

#[test]
fn western_electric_rules_are_counted_with_their_pieces() {
    // Twelve lengths alternating 100.0 / 100.2, then eight at 100.18 / 100.16: centre
    // 2002.56 / 20 = 100.128; pieces 12..20 (100.2 then the eight) are nine in a row above it:
    // rule 4 at pieces 19 and 20. MR̄ = (11 × 0.2 + 8 × 0.02) / 19, σ = MR̄ / 1.128 = 0.110:
    // nothing beyond 2σ or 3σ; 1σ above is 100.238 (none), 1σ below 100.018 (the 100.0s, never 4
    // of 5 as they alternate). So rules 1–3 flag nothing.
    let r = recipe(3);
    let lengths = (0..12)
        .map(|i| 100.0 + 0.2 * f64::from(i % 2))
        .chain((0..8).map(|i| 100.18 - 0.02 * f64::from(i % 2)));
    let results: Vec<StoredResult> = lengths
        .zip(1..)
        .map(|(l, k)| piece(&r, k, [l, 40.0, 20.0], true, u64::from(k)))
        .collect();
    let dir = tempfile::tempdir().expect("tempdir");
    let db = db_with(&dir, &results);
    let report = json(&["--db", text(&db), "--json"]);
    let rules = &report["length"]["imr"]["run_rules"];
    let counts: Vec<u64> = (0..4)
        .map(|k| rules[k]["count"].as_u64().unwrap_or(99))
        .collect();
    assert_eq!(counts, [0, 0, 0, 2], "{rules}");
    assert_eq!(rules[3]["rule"], 4);
    assert_eq!(rules[3]["test"], "8 in a row on one side");
    assert_eq!(rules[3]["piece_no"], serde_json::json!([19, 20]));
    let table = stats(&["--db", text(&db)]);
    let table = String::from_utf8_lossy(&table.stdout);
    let row = table
        .lines()
        .find(|l| l.starts_with("WE rule 4"))
        .unwrap_or_default();
    assert_eq!(
        row.split_whitespace().collect::<Vec<_>>(),
        ["WE", "rule", "4", "2", "0", "0"],
        "{table}"
    );
    assert!(
        table.contains("length WE rule 4 (8 in a row on one side): pieces 19, 20"),
        "{table}"
    );
}

#[test]
fn the_charts_x_axis_can_be_the_clock() {
    let dir = tempfile::tempdir().expect("tempdir");
    let db = db_with(&dir, &known_results());
    let texts = |svg: &Path| -> Vec<String> {
        let svg = std::fs::read_to_string(svg).expect("the SVG");
        let doc = roxmltree::Document::parse(&svg).expect("XML");
        doc.descendants()
            .filter(|n| n.has_tag_name("text"))
            .filter_map(|n| n.text())
            .map(|t| t.trim().to_owned())
            .collect()
    };
    let utc = dir.path().join("utc");
    let output = stats(&["--db", text(&db), "--plot", text(&utc), "--x-axis", "time"]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    // The valid pieces are at 06:00:00, :01, :02, :04, :05 UTC: one-second ticks.
    let labels = texts(&utc.join("length_imr.svg"));
    assert!(
        labels.iter().any(|t| t == "time (UTC), 2026-12-15"),
        "{labels:?}"
    );
    for tick in ["06:00:00", "06:00:03", "06:00:05"] {
        assert!(labels.iter().any(|t| t == tick), "{tick}: {labels:?}");
    }
    assert!(
        !labels
            .iter()
            .any(|t| t == "piece no. (in production order)"),
        "{labels:?}"
    );
    // On the local clock (TZ), the labels move by its offset.
    let local = dir.path().join("local");
    let output = Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .env("TZ", "Etc/GMT-2")
        .args(["stats", "--db", text(&db), "--plot", text(&local)])
        .args(["--x-axis", "time", "--local-time"])
        .output()
        .expect("runs");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let labels = texts(&local.join("width_imr.svg"));
    assert!(labels.iter().any(|t| t == "08:00:05"), "{labels:?}");
    assert!(
        labels
            .iter()
            .any(|t| t.starts_with("time (local time") && t.ends_with("UTC+02), 2026-12-15")),
        "{labels:?}"
    );
    // By piece stays the default.
    let pieces = dir.path().join("pieces");
    assert!(
        stats(&["--db", text(&db), "--plot", text(&pieces)])
            .status
            .success()
    );
    let labels = texts(&pieces.join("length_imr.svg"));
    assert!(
        labels
            .iter()
            .any(|t| t == "piece no. (in production order)"),
        "{labels:?}"
    );
    let refused = stats(&["--db", text(&db), "--x-axis", "time"]);
    assert!(!refused.status.success(), "--x-axis needs --plot");
}
