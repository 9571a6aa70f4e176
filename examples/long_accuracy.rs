//! The accuracy of pieces longer than the view (issue 29): conveyor recordings of 1.2–2.0 m
//! pieces at 640×480 from 0.7 m, the belt at 0.3–0.5 m/s rippling ±5 % (4 s) and jittering
//! 1 %, each measured with the recording's `belt_mm` and without it (`[belt] encoder =
//! "none"`); the errors of length, width and thickness against the manifest's truth, and how
//! often an estimated length lies within the uncertainty it states.
//!
//! `cargo run --release --example long_accuracy -- [--sensor ideal|rules|speckle]
//! [--recordings N] [--seed S]`

use std::path::Path;

use clap::Parser;
use treadgauge::cli::measure::{MeasureOptions, run};
use treadgauge::synth::conveyor::BeltMotion;
use treadgauge::synth::{SensorKind, SynthOptions, generate};

#[derive(Parser)]
#[command(about = "Accuracy of pieces longer than the view, with and without belt_mm")]
struct Args {
    /// Sensors, comma-separated: ideal, rules, speckle.
    #[arg(long, value_delimiter = ',', default_value = "ideal,rules")]
    sensor: Vec<String>,
    /// Recordings per sensor (two pieces each; nominal lengths 1200, 1400 … 2000 mm in turn).
    #[arg(long, default_value_t = 5)]
    recordings: u32,
    /// First seed.
    #[arg(long, default_value_t = 29)]
    seed: u64,
}

/// One piece measured against its truth.
struct Row {
    errors: [f64; 3],
    valid: bool,
    uncertainty: f64,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let dir = tempfile::tempdir()?;
    let none = dir.path().join("none.toml");
    std::fs::write(&none, "[belt]\nencoder = \"none\"\n")?;
    println!(
        "| sensor | travel | pieces | valid | L bias | L sd | L max | W bias | W sd | W max | T bias | T sd | T max | within ±U |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for sensor in &args.sensor {
        let (kind, ideal) = match sensor.as_str() {
            "ideal" => (SensorKind::Rules, true),
            "rules" => (SensorKind::Rules, false),
            "speckle" => (SensorKind::Speckle, false),
            other => return Err(format!("--sensor: unknown sensor {other}").into()),
        };
        let mut by_travel = Vec::new();
        let mut estimated = Vec::new();
        for k in 0..args.recordings {
            let out = dir.path().join(format!("{sensor}-{k}"));
            let options = SynthOptions {
                out: out.clone(),
                conveyor: true,
                sensor_kind: kind,
                ideal,
                length_mm: 1200.0 + 200.0 * f64::from(k % 5),
                width_mm: 220.0,
                thickness_mm: 12.0,
                pieces: 2,
                size_sigma: 0.003,
                yaw_jitter_deg: 1.0,
                speed_mm_s: [300.0, 400.0, 500.0][k as usize % 3],
                seed: args.seed + u64::from(k),
                no_color: true,
                compression: treadgauge::recording::PngCompression::Fast,
                belt_motion: BeltMotion {
                    ripple: 0.05,
                    ripple_period_s: 4.0,
                    jitter: 0.01,
                    record_travel: true,
                },
                ..SynthOptions::default()
            };
            generate(&options)?;
            by_travel.extend(measure(&out, None)?);
            estimated.extend(measure(&out, Some(&none))?);
            eprintln!(
                "{sensor}: recording {} of {} measured",
                k + 1,
                args.recordings
            );
        }
        println!("{}", table_row(sensor, "belt_mm", &by_travel));
        println!("{}", table_row(sensor, "estimated", &estimated));
    }
    Ok(())
}

/// `measure --pieces` over `recording`: each piece's errors against the manifest's truth.
fn measure(
    recording: &Path,
    config: Option<&Path>,
) -> Result<Vec<Row>, Box<dyn std::error::Error>> {
    let options = MeasureOptions {
        pieces: true,
        json: true,
        config: config.map(Path::to_owned),
        ..MeasureOptions::for_recording(recording, None)
    };
    let mut out = Vec::new();
    run(&options, &mut out)?;
    let rec = treadgauge::recording::Recording::open(recording)?;
    let truths = rec.manifest().extra["pieces"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    let mut rows = Vec::new();
    for (line, truth) in String::from_utf8(out)?.lines().zip(&truths) {
        let piece: serde_json::Value = serde_json::from_str(line)?;
        let error = |key: &str| {
            piece[key].as_f64().unwrap_or(f64::NAN) - truth[key].as_float().unwrap_or(f64::NAN)
        };
        rows.push(Row {
            errors: [error("length_mm"), error("width_mm"), error("thickness_mm")],
            valid: piece["valid"] == true,
            uncertainty: piece["stitched"]["length_uncertainty_mm"]
                .as_f64()
                .unwrap_or(f64::NAN),
        });
    }
    Ok(rows)
}

fn table_row(sensor: &str, travel: &str, rows: &[Row]) -> String {
    let valid: Vec<&Row> = rows.iter().filter(|r| r.valid).collect();
    let mut cells = vec![
        sensor.to_owned(),
        travel.to_owned(),
        rows.len().to_string(),
        valid.len().to_string(),
    ];
    for m in 0..3 {
        let e: Vec<f64> = valid.iter().map(|r| r.errors[m]).collect();
        let n = e.len().max(1) as f64;
        let bias = e.iter().sum::<f64>() / n;
        let sd = (e.iter().map(|x| (x - bias).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
        let max = e.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        cells.extend([
            format!("{bias:+.2}"),
            format!("{sd:.2}"),
            format!("{max:.2}"),
        ]);
    }
    let within = valid
        .iter()
        .filter(|r| r.errors[0].abs() <= r.uncertainty)
        .count();
    cells.push(format!("{within}/{}", valid.len()));
    format!("| {} |", cells.join(" | "))
}
