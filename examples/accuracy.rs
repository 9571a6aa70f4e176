//! The accuracy tables: every synthetic sensor at both resolutions, measured with the one
//! release configuration (see `treadgauge::eval::accuracy`).
//!
//! `cargo run --release --example accuracy -- [--scenes N] [--sensor ideal|rules|speckle]
//! [--mode 640x480|1280x1024] [--seed S] [--json]`

use std::process::ExitCode;

use clap::Parser;
use treadgauge::camera::Mode;
use treadgauge::eval::accuracy::{self, Sensor};

#[derive(Parser)]
#[command(about = "Accuracy of length, width, thickness and edges on synthetic scenes")]
struct Args {
    /// Scenes per sensor and resolution.
    #[arg(long, default_value_t = 12)]
    scenes: usize,
    /// Only this sensor: ideal, rules or speckle (all three when absent).
    #[arg(long)]
    sensor: Option<String>,
    /// Only this resolution: 640x480 or 1280x1024 (both when absent).
    #[arg(long)]
    mode: Option<String>,
    /// Seed of the scene poses.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print the summaries as JSON instead of markdown tables.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let sensors: Vec<Sensor> = match args.sensor.as_deref() {
        None => Sensor::ALL.to_vec(),
        Some(name) => match Sensor::ALL.iter().find(|s| s.name() == name) {
            Some(s) => vec![*s],
            None => {
                eprintln!("--sensor: expected ideal, rules or speckle, got {name:?}");
                return ExitCode::FAILURE;
            }
        },
    };
    let modes: Vec<Mode> = match args.mode.as_deref() {
        None => vec![Mode::Vga, Mode::Sxga],
        Some("640x480") => vec![Mode::Vga],
        Some("1280x1024") => vec![Mode::Sxga],
        Some(other) => {
            eprintln!("--mode: expected 640x480 or 1280x1024, got {other:?}");
            return ExitCode::FAILURE;
        }
    };
    if args.scenes == 0 {
        eprintln!("--scenes: at least 1");
        return ExitCode::FAILURE;
    }
    let poses = accuracy::draw_poses(args.scenes, args.seed);
    let config = accuracy::release_config();
    let mut summaries = Vec::new();
    for &mode in &modes {
        for &sensor in &sensors {
            let mut done = 0;
            let result = accuracy::evaluate(sensor, mode, &poses, &config, &mut |_| {
                done += 1;
                eprint!(
                    "\r{} {}: {done}/{}",
                    sensor.name(),
                    accuracy::mode_name(mode),
                    poses.len()
                );
            });
            eprintln!();
            match result {
                Ok(s) => summaries.push(s),
                Err(e) => {
                    eprintln!("{} {}: {e}", sensor.name(), accuracy::mode_name(mode));
                    return ExitCode::FAILURE;
                }
            }
        }
    }
    if args.json {
        match serde_json::to_string_pretty(&summaries) {
            Ok(text) => println!("{text}"),
            Err(e) => {
                eprintln!("json: {e}");
                return ExitCode::FAILURE;
            }
        }
    } else {
        print!("{}", accuracy::markdown(&summaries));
    }
    ExitCode::SUCCESS
}
