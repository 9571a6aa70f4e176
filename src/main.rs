//! The `treadgauge` command line: argument parsing only; every subcommand calls one library
//! function.

use std::path::PathBuf;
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
    Synth(Box<treadgauge::synth::SynthOptions>),
    /// Measure every frame of a recording: a table (or JSON lines), a summary with the errors
    /// against ground truth where the recording has it, optional PLY dumps and a PNG report.
    Measure(Box<treadgauge::offline::MeasureOptions>),
    /// Summarise a recording (device, camera model, frames, depth statistics, truth) and check
    /// every frame of it.
    Info {
        /// The recording directory.
        recording: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("treadgauge: {err:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Synth(options) => {
            let summary = treadgauge::synth::generate(&options)?;
            println!("{summary}");
        }
        Command::Measure(options) => {
            let stdout = std::io::stdout();
            treadgauge::offline::run(&options, &mut stdout.lock())?;
        }
        Command::Info { recording } => {
            print!("{}", treadgauge::info::inspect(&recording)?);
        }
    }
    Ok(())
}
