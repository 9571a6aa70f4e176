//! The profiled-tread accuracy tables (see `treadgauge::eval::profile_accuracy`).
//!
//! `cargo run --release --example profile_accuracy -- [--scenes N] [--sensor ideal|rules|speckle]
//! [--seed S] [--json] [--verbose]`

use std::process::ExitCode;

use clap::Parser;
use treadgauge::eval::accuracy::Sensor;
use treadgauge::eval::profile_accuracy::{draw_treads, markdown, run_scene, summarise};

#[derive(Parser)]
#[command(about = "Accuracy of the profiled-tread stage on synthetic treads")]
struct Args {
    /// Scenes per sensor.
    #[arg(long, default_value_t = 12)]
    scenes: usize,
    /// Only this sensor: ideal, rules or speckle (all three when absent).
    #[arg(long)]
    sensor: Option<String>,
    /// Seed of the scenes.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print the tables as JSON.
    #[arg(long)]
    json: bool,
    /// Print every scene's errors too.
    #[arg(long)]
    verbose: bool,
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
    let scenes = draw_treads(args.scenes, args.seed);
    for sensor in sensors {
        let mut results = Vec::new();
        for scene in &scenes {
            match run_scene(sensor, scene) {
                Ok(r) => {
                    if args.verbose {
                        match &r.measured {
                            Ok(m) => eprintln!(
                                "{} seed {}: base {:+.2} cap {:+.2} stations {:?} skive {:?} (true {:.1}) len {:+.2} area {:+.2}%",
                                sensor.name(),
                                scene.seed,
                                m.base_width_mm - r.truth.base_width_mm,
                                m.cap_width_mm - r.truth.cap_width_mm,
                                m.stations
                                    .iter()
                                    .zip(&r.truth.stations)
                                    .map(|(a, b)| format!(
                                        "{:+.2}",
                                        a.thickness_mm - b.thickness_mm
                                    ))
                                    .collect::<Vec<_>>(),
                                m.skive_deg().map(|a| format!("{a:.2}")),
                                r.truth.skive_deg[0],
                                m.length_base_mm - r.truth.length_base_mm,
                                100.0 * (m.area_mm2 / r.truth.area_mm2 - 1.0),
                            ),
                            Err(e) => {
                                eprintln!("{} seed {}: refused {e}", sensor.name(), scene.seed)
                            }
                        }
                        if let Ok(m) = &r.measured {
                            let (sin, cos) = scene.yaw_deg.to_radians().sin_cos();
                            let half = scene.length_mm / 2.0;
                            let lead = [scene.along_mm + half * cos, scene.across_mm + half * sin];
                            let trail = [scene.along_mm - half * cos, scene.across_mm - half * sin];
                            eprintln!(
                                "    lead foot {:+.2},{:+.2} trail foot {:+.2},{:+.2} ends {:?}",
                                m.leading_foot_mm[0] - lead[0],
                                m.leading_foot_mm[1] - lead[1],
                                m.trailing_foot_mm[0] - trail[0],
                                m.trailing_foot_mm[1] - trail[1],
                                m.ends
                            );
                        }
                    }
                    results.push(r);
                }
                Err(e) => {
                    eprintln!("{}: {e}", sensor.name());
                    return ExitCode::FAILURE;
                }
            }
        }
        let table = summarise(sensor, &results);
        if args.json {
            match serde_json::to_string(&table) {
                Ok(j) => println!("{j}"),
                Err(e) => {
                    eprintln!("{e}");
                    return ExitCode::FAILURE;
                }
            }
        } else {
            println!("{}", markdown(&table));
        }
    }
    ExitCode::SUCCESS
}
