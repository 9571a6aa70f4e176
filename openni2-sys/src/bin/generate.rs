//! Writes `src/bindings.rs` from the installed OpenNI2 headers, or with `--check` fails when the
//! committed file differs from a fresh generation (CI runs that).
//!
//! `cargo run -p openni2-sys --features generate --bin openni2-sys-generate [-- --check]`.
//! The include directory is `$OPENNI2_INCLUDE`, else `/usr/include/openni2` (Debian's
//! `libopenni2-dev`).

use std::path::Path;
use std::process::ExitCode;

fn main() -> ExitCode {
    let check = std::env::args().any(|a| a == "--check");
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let include =
        std::env::var("OPENNI2_INCLUDE").unwrap_or_else(|_| "/usr/include/openni2".into());
    if !Path::new(&include).join("OniCAPI.h").is_file() {
        eprintln!(
            "openni2-sys-generate: {include}/OniCAPI.h not found; install libopenni2-dev or set OPENNI2_INCLUDE"
        );
        return ExitCode::FAILURE;
    }
    let generated = bindgen::Builder::default()
        .header(crate_dir.join("wrapper.h").to_string_lossy())
        .clang_arg(format!("-I{include}"))
        .allowlist_function("oni.*")
        .allowlist_type("Oni.*")
        .allowlist_var("ONI_.*")
        .clang_macro_fallback()
        .dynamic_library_name("OpenNI2")
        .dynamic_link_require_all(true)
        .derive_default(true)
        .prepend_enum_name(false)
        .generate();
    let text = match generated {
        Ok(bindings) => bindings.to_string(),
        Err(err) => {
            eprintln!("openni2-sys-generate: bindgen failed: {err}");
            return ExitCode::FAILURE;
        }
    };
    let target = crate_dir.join("src/bindings.rs");
    if check {
        let committed = std::fs::read_to_string(&target).unwrap_or_default();
        if committed == text {
            println!("{} matches the headers in {include}", target.display());
            ExitCode::SUCCESS
        } else {
            let differing = committed
                .lines()
                .zip(text.lines())
                .position(|(a, b)| a != b)
                .map_or(
                    committed.lines().count().min(text.lines().count()) + 1,
                    |n| n + 1,
                );
            eprintln!(
                "{} differs from a fresh generation against {include} (first at line {differing}); \
                 run openni2-sys/regenerate.sh and commit the result",
                target.display()
            );
            ExitCode::FAILURE
        }
    } else {
        match std::fs::write(&target, text) {
            Ok(()) => {
                println!("wrote {}", target.display());
                ExitCode::SUCCESS
            }
            Err(err) => {
                eprintln!("openni2-sys-generate: {}: {err}", target.display());
                ExitCode::FAILURE
            }
        }
    }
}
