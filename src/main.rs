//! The `treadgauge` binary: everything is in the library's [`treadgauge::cli`].

fn main() -> std::process::ExitCode {
    treadgauge::cli::main()
}
