//! The accuracy tables: every synthetic sensor at both resolutions, measured with the one
//! release configuration (see `treadgauge::eval::accuracy`).
//!
//! `cargo run --release --example accuracy -- [--scenes N] [--sensor ideal|rules|speckle]
//! [--mode 640x480|1280x1024] [--seed S] [--pieces slab,aliquot,thin] [--json]
//! [--mastered [--teach N] [--teach-seed S]] [--color hd|vga|registered [--led-length-mm MM]
//! [--blur-px PX] [--jpeg-quality Q] [--plain-rubber]]]`
//!
//! `--mastered` teaches a master per sensor and resolution as `teach-master` does, on `--teach`
//! poses of the 200 × 150 × 25 mm master block drawn from `--teach-seed`, and prints the
//! held-out scenes' tables before and after mastering. `--pieces` measures the same poses of
//! each named piece (slab 200 × 150 × 26, aliquot 150.17 × 37.00 × 25.98, thin 200 × 150 × 10;
//! the slab alone by default), with one master per sensor and resolution.
//!
//! `--color` adds the synthetic colour camera (1280 × 720 or 640 × 480 beside the IR camera,
//! or registered to depth) and measures the same frames with `[measure] edges` = depth, color
//! and auto (not with `--mastered`). `--led-length-mm`, `--blur-px`, `--jpeg-quality` and
//! `--plain-rubber` change that camera for a diagnosis of what moves the colour outline (see
//! docs/metrology.md, "What moves the colour outline outwards"); the tables use none of them.

use std::process::ExitCode;

use clap::Parser;
use treadgauge::camera::Mode;
use treadgauge::eval::accuracy::{self, Sensor};
use treadgauge::synth::colour::{ColourOptions, ColourResolution};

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
    /// Pieces to measure, comma-separated: slab, aliquot, thin.
    #[arg(long, value_delimiter = ',', default_value = "slab")]
    pieces: Vec<String>,
    /// Print the summaries as JSON instead of markdown tables.
    #[arg(long)]
    json: bool,
    /// Teach a master on other poses first and report the scenes before and after it.
    #[arg(long)]
    mastered: bool,
    /// With --mastered: poses of the master block to teach on.
    #[arg(long, default_value_t = 8)]
    teach: usize,
    /// With --mastered: seed of the teaching poses (their scenes' seeds follow from it).
    #[arg(long, default_value_t = 1001)]
    teach_seed: u64,
    /// Measure with the colour camera too: hd (1280 × 720), vga (640 × 480) or registered.
    #[arg(long)]
    color: Option<String>,
    /// With --color, to find what moves the colour outline (a diagnosis, not a release
    /// setting): the LED bars' length across the belt, mm (700 by default; short bars cast
    /// narrower penumbrae beside the walls).
    #[arg(long)]
    led_length_mm: Option<f64>,
    /// With --color: the lens blur, px (0.6 by default).
    #[arg(long)]
    blur_px: Option<f64>,
    /// With --color: JPEG quality, 0 for none (80 by default).
    #[arg(long)]
    jpeg_quality: Option<u8>,
    /// With --color: no glints and no stripes on the rubber.
    #[arg(long)]
    plain_rubber: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let sensors = match Sensor::selected(args.sensor.as_deref()) {
        Ok(sensors) => sensors,
        Err(message) => {
            eprintln!("{message}");
            return ExitCode::FAILURE;
        }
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
    let mut pieces = Vec::new();
    for name in &args.pieces {
        match accuracy::PIECES.iter().find(|(n, _)| n == name) {
            Some((_, size)) => pieces.push(*size),
            None => {
                eprintln!("--pieces: expected slab, aliquot or thin, got {name:?}");
                return ExitCode::FAILURE;
            }
        }
    }
    let poses = accuracy::draw_poses(args.scenes, args.seed);
    let config = accuracy::release_config();
    if let Some(name) = args.color.as_deref() {
        let colour = match name {
            "hd" => ColourOptions::default(),
            "vga" => ColourOptions {
                resolution: ColourResolution::Vga,
                ..ColourOptions::default()
            },
            "registered" => ColourOptions {
                registered: true,
                ..ColourOptions::default()
            },
            other => {
                eprintln!("--color: expected hd, vga or registered, got {other:?}");
                return ExitCode::FAILURE;
            }
        };
        let colour = ColourOptions {
            led_length_mm: args.led_length_mm.unwrap_or(colour.led_length_mm),
            blur_px: args.blur_px.unwrap_or(colour.blur_px),
            jpeg_quality: args.jpeg_quality.unwrap_or(colour.jpeg_quality),
            glint: if args.plain_rubber { 0.0 } else { colour.glint },
            stripes: colour.stripes && !args.plain_rubber,
            ..colour
        };
        if args.mastered {
            eprintln!("--color: not with --mastered");
            return ExitCode::FAILURE;
        }
        return with_colour(&args, &sensors, &modes, &pieces, &poses, &colour);
    }
    if args.mastered {
        let teach = accuracy::draw_poses(args.teach, args.teach_seed);
        return mastered(&args, &sensors, &modes, &pieces, &teach, &poses);
    }
    let mut summaries = Vec::new();
    for &piece_mm in &pieces {
        for &mode in &modes {
            for &sensor in &sensors {
                let mut done = 0;
                let label = format!(
                    "{} {} {}",
                    accuracy::piece_name(piece_mm),
                    sensor.name(),
                    accuracy::mode_name(mode)
                );
                let result =
                    accuracy::evaluate_piece(sensor, mode, piece_mm, &poses, &config, &mut |_| {
                        done += 1;
                        eprint!("\r{label}: {done}/{}", poses.len());
                    });
                eprintln!();
                match result {
                    Ok(s) => summaries.push(s),
                    Err(e) => {
                        eprintln!("{label}: {e}");
                        return ExitCode::FAILURE;
                    }
                }
            }
        }
    }
    if args.json || pieces == [accuracy::PIECE_MM] {
        return print_tables(args.json, &summaries, accuracy::markdown);
    }
    for piece_mm in &pieces {
        let of_piece: Vec<_> = summaries
            .iter()
            .filter(|s| s.piece_mm == *piece_mm)
            .cloned()
            .collect();
        println!("{}:\n", accuracy::piece_name(*piece_mm));
        println!("{}", accuracy::markdown(&of_piece));
    }
    ExitCode::SUCCESS
}

/// The tables of each edges setting on the same frames with the colour camera `colour`.
fn with_colour(
    args: &Args,
    sensors: &[Sensor],
    modes: &[Mode],
    pieces: &[accuracy::Size],
    poses: &[accuracy::ScenePose],
    colour: &ColourOptions,
) -> ExitCode {
    let config = accuracy::release_config();
    let mut summaries = Vec::new();
    for &piece_mm in pieces {
        for &mode in modes {
            for &sensor in sensors {
                let label = format!(
                    "{} {} {}",
                    accuracy::piece_name(piece_mm),
                    sensor.name(),
                    accuracy::mode_name(mode)
                );
                let result = accuracy::evaluate_piece_colour(
                    sensor,
                    mode,
                    piece_mm,
                    poses,
                    &config,
                    colour,
                    &mut |done| eprint!("\r{label}: {done}/{}", poses.len()),
                );
                eprintln!();
                match result {
                    Ok(s) => summaries.push(s),
                    Err(e) => {
                        eprintln!("{label}: {e}");
                        return ExitCode::FAILURE;
                    }
                }
            }
        }
    }
    print_tables(args.json, &summaries, accuracy::markdown_colour)
}

/// The before/after-mastering tables.
fn mastered(
    args: &Args,
    sensors: &[Sensor],
    modes: &[Mode],
    pieces: &[accuracy::Size],
    teach: &[accuracy::ScenePose],
    held_out: &[accuracy::ScenePose],
) -> ExitCode {
    let config = accuracy::release_config();
    let mut summaries = Vec::new();
    for &mode in modes {
        for &sensor in sensors {
            let label = format!("{} {}", sensor.name(), accuracy::mode_name(mode));
            let result = accuracy::evaluate_mastered_pieces(
                sensor,
                mode,
                teach,
                held_out,
                pieces,
                &config,
                &mut |stage, done| eprint!("\r{label}: {stage} {done}   "),
            );
            eprintln!();
            match result {
                Ok(s) => summaries.extend(s),
                Err(e) => {
                    eprintln!("{label}: {e}");
                    return ExitCode::FAILURE;
                }
            }
        }
    }
    if pieces == [accuracy::PIECE_MM] {
        return print_tables(args.json, &summaries, accuracy::markdown_mastered);
    }
    print_tables(args.json, &summaries, accuracy::markdown_pieces)
}

/// Prints `summaries` as JSON or as the markdown `tables` make of them.
fn print_tables<T: serde::Serialize>(
    json: bool,
    summaries: &[T],
    tables: fn(&[T]) -> String,
) -> ExitCode {
    if json {
        match serde_json::to_string_pretty(summaries) {
            Ok(text) => println!("{text}"),
            Err(e) => {
                eprintln!("json: {e}");
                return ExitCode::FAILURE;
            }
        }
    } else {
        print!("{}", tables(summaries));
    }
    ExitCode::SUCCESS
}
