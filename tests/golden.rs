//! The golden outputs: `measure --json --no-timings` on the bundled demo, with the aliquot's
//! recipe, must give exactly the committed lines. A refactor leaves them byte for byte; a change
//! that is meant to move a figure rewrites them (`TREADGAUGE_BLESS=1 cargo test --release
//! --test golden`) and says why in its commit.

use std::path::Path;
use std::process::Command;

const GOLDEN: &str = "tests/data/golden/demo-measure.jsonl";

fn measure_demo() -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .current_dir(root)
        .args([
            "measure",
            "--json",
            "--no-timings",
            "--recipe",
            "config/recipe-aliquot.toml",
            "tests/data/demo",
        ])
        .output()
        .expect("run treadgauge measure");
    assert!(
        out.status.success(),
        "measure failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("UTF-8 output")
}

#[test]
fn the_demo_measures_as_the_golden_lines_say() {
    let got = measure_demo();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(GOLDEN);
    if std::env::var_os("TREADGAUGE_BLESS").is_some() {
        std::fs::write(&path, &got).expect("write the golden lines");
        return;
    }
    let want = std::fs::read_to_string(&path).expect("the golden lines are committed");
    assert_eq!(got.lines().count(), want.lines().count(), "frames measured");
    for (k, (got, want)) in got.lines().zip(want.lines()).enumerate() {
        assert_eq!(
            got,
            want,
            "line {} of {GOLDEN} differs (if meant, bless it and say why)",
            k + 1
        );
    }
}
