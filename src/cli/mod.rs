//! The `treadgauge` command line: the subcommands, logging set-up and the commands' I/O. The
//! only home of clap and anyhow; everything below it returns typed errors. One file per
//! subcommand holds its options and its `run`; this file only parses and dispatches.

pub mod calibrate;
pub mod check_config;
pub mod check_scale;
pub mod devices;
pub mod eval_denoise;
pub mod fov;
pub mod gauge_study;
pub mod generate_docs;
pub mod history;
pub mod info;
pub mod logging;
pub mod measure;
pub mod opcua_cert;
pub mod plc_status;
mod progress;
pub mod record;
pub mod run;
pub mod stats;
pub mod synth;
pub mod teach_belt;
pub mod teach_master;
mod values;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// On-line RGB-D inspection of cut rubber tread pieces.
#[derive(Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    /// What to do.
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Write a synthetic recording of an Astra Pro–like camera over a belt, with ground truth.
    Synth(Box<synth::SynthArgs>),
    /// Measure every frame of a recording: a table (or JSON lines), a summary with the errors
    /// against ground truth where the recording has it, optional PLY dumps and a PNG report.
    Measure(Box<measure::MeasureOptions>),
    /// A type-1 gauge study from a recording of a master of known size: per dimension n, mean,
    /// s, bias, Cg and Cgk against the recipe's grade-1 tolerance; piece-level too on a conveyor
    /// recording; optional JSON and PNG (run chart and histogram).
    GaugeStudy(Box<gauge_study::GaugeStudyArgs>),
    /// Run the service: acquisition, measurement, piece tracking, Modbus TCP for the PLC.
    Run(run::RunArgs),
    /// Measure gauge blocks of known thickness and derive the depth scale correction.
    CheckScale(Box<check_scale::CheckScaleOptions>),
    /// Teach the empty belt from the configured recording: its plane and a downsampled cloud,
    /// for measurement and the drift watch (`belt_reference` in the configuration).
    TeachBelt(teach_belt::TeachBeltArgs),
    /// Teach the gauge's residual systematic error from a recording of a master piece of known
    /// size at 5–10 poses; prints the terms and leave-one-pose-out residuals, writes MASTER.toml.
    TeachMaster(Box<teach_master::TeachMasterArgs>),
    /// Add the paper's noise types to a depth frame, run the statistical filter, and print PSNR
    /// before and after (against the noise-free depth when synth wrote it).
    EvalDenoise(Box<eval_denoise::EvalDenoiseArgs>),
    /// Calibrate one camera or a depth/colour pair from checkerboard images, with the paper's
    /// corner retention; writes the calibration file `measure --calibration` and `run` read.
    Calibrate(Box<calibrate::CalibrateOptions>),
    /// List the OpenNI2 devices (URI, vendor, name, USB ids, depth modes).
    Devices(devices::DevicesOptions),
    /// Record frames from an OpenNI2 device, `Dummy` or an `.oni` file into a recording.
    Record(Box<record::RecordOptions>),
    /// What the camera covers at a mounting distance (paper Eq. 11), one pixel's size on the
    /// belt and the depth step there.
    Fov(fov::FovArgs),
    /// Check a configuration file (and the recipe and recording it names) without running.
    CheckConfig(check_config::CheckConfigArgs),
    /// Read a running daemon's diagnostics and result block over Modbus TCP and print them in
    /// words (or JSON), once or with --watch.
    PlcStatus(plc_status::PlcStatusArgs),
    /// Make the OPC UA server's certificate and key in `opcua.pki_dir` now rather than at the
    /// first start (refuses to replace them without --force); prints the thumbprint.
    OpcuaCert(opcua_cert::OpcUaCertArgs),
    /// Write the man pages and shell completions (for packaging; see docs/).
    #[command(hide = true)]
    GenerateDocs(generate_docs::GenerateDocsArgs),
    /// Process capability from the results history: per dimension n, mean, s within and
    /// overall, Cp, Cpk, Pp, Ppk against the recipe's grade-1 limits, grade shares and the I-MR
    /// control chart; optional JSON and PNG charts.
    Stats(Box<stats::StatsArgs>),
    /// The results history of a store: filtered by time, recipe and verdict; a table, JSON
    /// lines or CSV.
    History(history::HistoryArgs),
    /// Summarise a recording (device, camera model, frames, depth statistics, truth) and check
    /// every frame of it.
    Info(info::InfoArgs),
}

/// Parses the command line and runs the subcommand; the binary's whole `main`.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli.command) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("treadgauge: {}", one_line(&err));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes on one line, each cause only when it adds something: many errors
/// name their cause in their own message (`store FILE: attempt to write a readonly
/// database`), and SQLite's adds its code to the same words again, which `{:#}` would print
/// three times.
fn one_line(err: &anyhow::Error) -> String {
    let mut line = err.to_string();
    for cause in err.chain().skip(1) {
        let text = cause.to_string();
        let words = text.rsplit(": ").next().unwrap_or(&text);
        if !line.contains(&text) && !line.contains(words) {
            line.push_str(": ");
            line.push_str(&text);
        }
    }
    line
}

/// Runs the command; `run` chooses its own exit status (a reload asks systemd for a restart).
fn dispatch(command: Command) -> anyhow::Result<ExitCode> {
    let done = match command {
        Command::Synth(args) => synth::run(*args),
        Command::Measure(options) => {
            measure::run(&options, &mut std::io::stdout().lock())?;
            Ok(())
        }
        Command::GaugeStudy(args) => gauge_study::run(&args),
        Command::Run(args) => return run::run(&args),
        Command::CheckScale(options) => {
            check_scale::run(&options)?;
            Ok(())
        }
        Command::TeachBelt(args) => teach_belt::run(&args),
        Command::TeachMaster(args) => teach_master::run(&args),
        Command::EvalDenoise(args) => eval_denoise::run(*args),
        Command::Calibrate(options) => calibrate::run(&options, &mut std::io::stdout().lock()),
        Command::Devices(options) => devices::run(&options),
        Command::Record(options) => record::run(&options),
        Command::Fov(args) => {
            fov::run(&args);
            Ok(())
        }
        Command::CheckConfig(args) => check_config::run(&args),
        Command::Info(args) => info::run(&args),
        Command::History(args) => history::run(&args),
        Command::PlcStatus(args) => plc_status::run(&args),
        Command::OpcuaCert(args) => opcua_cert::run(&args),
        Command::Stats(args) => stats::run(&args),
        Command::GenerateDocs(args) => {
            generate_docs::run(&args, <Cli as clap::CommandFactory>::command())
        }
    };
    done.map(|()| ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::one_line;

    #[test]
    fn a_read_only_store_is_named_once_with_its_cause_once() {
        let readonly = rusqlite::Error::SqliteFailure(
            rusqlite::ffi::Error::new(rusqlite::ffi::SQLITE_READONLY),
            Some("attempt to write a readonly database".into()),
        );
        let err = anyhow::Error::from(crate::store::StoreError::Sqlite {
            path: "/var/lib/treadgauge/treadgauge.db".into(),
            cause: readonly,
        });
        let line = one_line(&err);
        assert_eq!(line.matches("readonly database").count(), 1, "{line}");
        assert!(
            line.starts_with("store /var/lib/treadgauge/treadgauge.db"),
            "{line}"
        );
        let added = anyhow::Error::from(std::io::Error::other("disk on fire")).context("opening");
        assert_eq!(
            one_line(&added),
            "opening: disk on fire",
            "a cause that adds is kept"
        );
    }
}
