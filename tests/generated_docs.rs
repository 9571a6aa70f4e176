//! The committed man pages and shell completions under `docs/` are what the command line
//! generates today (`treadgauge generate-docs docs`), so the package never ships pages that
//! describe another version of the CLI.

use std::path::Path;
use std::process::Command;

#[test]
fn committed_man_pages_and_completions_match_the_cli() {
    let fresh = tempfile::tempdir().expect("tempdir");
    let status = Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .arg("generate-docs")
        .arg(fresh.path())
        .status()
        .expect("run generate-docs");
    assert!(status.success());
    let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs");
    let mut compared = 0;
    for kind in ["man", "completions"] {
        for entry in std::fs::read_dir(fresh.path().join(kind)).expect("generated") {
            let generated = entry.expect("entry").path();
            let name = generated.file_name().expect("name");
            let ours = committed.join(kind).join(name);
            let stale = std::fs::read(&ours).ok() != std::fs::read(&generated).ok();
            assert!(
                !stale,
                "{} is missing or stale: run `cargo run --release -- generate-docs docs` and commit",
                ours.display()
            );
            compared += 1;
        }
    }
    assert!(compared > 15, "{compared} files generated");
    // And no page for a command that no longer exists.
    for entry in std::fs::read_dir(committed.join("man")).expect("docs/man") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "1") {
            let name = path.file_name().expect("name");
            assert!(
                fresh.path().join("man").join(name).exists(),
                "{} is not generated any more: delete it",
                path.display()
            );
        }
    }
}
