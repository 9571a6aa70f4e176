//! The committed man pages and shell completions under `docs/` are what the command line
//! generates today (`treadgauge generate-docs docs`), so the package never ships pages that
//! describe another version of the CLI; the pages carry their EXAMPLES, EXIT STATUS, SIGNALS,
//! FILES and SEE ALSO sections, and neither they nor the completions offer hidden commands.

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

fn committed(kind: &str, name: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("docs")
        .join(kind)
        .join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|err| panic!("{}: {err}", path.display()))
}

/// Every page says how it ends and where to read on; the main and `run` pages add the
/// signals, the environment and the files of the installed service, and 75 on SIGHUP.
#[test]
fn man_pages_have_examples_exit_status_and_see_also_and_run_has_signals_and_files() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/man");
    let mut pages = 0;
    for entry in std::fs::read_dir(&dir).expect("docs/man") {
        let path = entry.expect("entry").path();
        if path.extension().is_none_or(|e| e != "1") {
            continue;
        }
        let page = std::fs::read_to_string(&path).expect("page");
        for section in [".SH EXAMPLES", ".SH \"EXIT STATUS\"", ".SH \"SEE ALSO\""] {
            assert!(page.contains(section), "{} lacks {section}", path.display());
        }
        pages += 1;
    }
    assert!(pages > 15, "{pages} pages");
    for name in ["treadgauge.1", "treadgauge-run.1"] {
        let page = committed("man", name);
        for section in [".SH SIGNALS", ".SH FILES", ".SH ENVIRONMENT"] {
            assert!(page.contains(section), "{name} lacks {section}");
        }
        assert!(page.contains("\\fB75\\fR"), "{name}: no exit status 75");
        assert!(page.contains("SIGHUP"), "{name}: SIGHUP");
        assert!(
            page.contains("/usr/share/treadgauge/demo.toml"),
            "{name}: the demo"
        );
    }
}

/// Hidden commands and options are for packaging and tests: neither the completions nor the
/// man pages offer them.
#[test]
fn completions_and_man_pages_leave_out_hidden_commands_and_options() {
    let mut files: Vec<(String, String)> = ["treadgauge.bash", "_treadgauge", "treadgauge.fish"]
        .iter()
        .map(|name| (name.to_string(), committed("completions", name)))
        .collect();
    files.push(("treadgauge.1".into(), committed("man", "treadgauge.1")));
    files.push((
        "treadgauge-run.1".into(),
        committed("man", "treadgauge-run.1"),
    ));
    for (name, text) in &files {
        for hidden in [
            "generate-docs",
            "generate\\-docs",
            "inject-fault",
            "inject\\-fault",
        ] {
            assert!(!text.contains(hidden), "{name} offers hidden `{hidden}`");
        }
    }
    // The visible ones are still there.
    assert!(files[0].1.contains("check-config") && files[0].1.contains("--max-pieces"));
}
