//! The accuracy of the profiled-piece stage on synthetic treads: seeded passenger treads
//! (base 200–240 mm, cap 120–160 mm and 12–18 mm thick, wings 3–4 mm, edges 2–3 mm, 300–450 mm
//! long, both ends skived at one angle of 20–35° as one knife cut makes them, turned up to ±4°,
//! off-centre up to ±20 mm) rendered in memory by each synthetic sensor at 640×480 and 700 mm,
//! measured with the release configuration ([`super::accuracy::release_config`]) and the
//! stage's defaults, and summarised as bias, spread and worst error against the truth the
//! generator knows exactly (the profile's own geometry).

use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use serde::Serialize;

use super::accuracy::{DISTANCE_MM, Sensor, release_config};
use crate::camera::Mode;
use crate::measure::Measurer;
use crate::measure::profile::{NominalProfile, ProfileMeasurement, ProfileParams, measure_profile};
use crate::synth::profiled::{TreadProfile, TreadTruth};
use crate::synth::{FrameRenderer, SensorKind, SynthError, SynthOptions};

/// One tread scene.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TreadScene {
    /// Synth seed.
    pub seed: u64,
    /// Base length, mm.
    pub length_mm: f64,
    /// Turn from the running direction, degrees.
    pub yaw_deg: f64,
    /// Centre along and across the belt, mm.
    pub along_mm: f64,
    pub across_mm: f64,
    /// The tread.
    #[serde(skip)]
    pub profile: TreadProfile,
}

/// Station classes of [`TreadProfile::symmetric`]'s seven stations.
pub const STATION_CLASSES: [&str; 7] =
    ["wing", "shoulder", "cap", "cap", "cap", "shoulder", "wing"];

/// `count` scenes drawn from `seed` (the same for every sensor).
pub fn draw_treads(count: usize, seed: u64) -> Vec<TreadScene> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|k| {
            let base = rng.random_range(200.0..=240.0);
            let cap = rng.random_range(120.0..=160.0);
            let cap_mm = rng.random_range(12.0..=18.0);
            let wing = rng.random_range(3.0..=4.0);
            let edge = rng.random_range(2.0..=3.0);
            // Shoulders 10–18 mm, leaving at least 8 mm of wing.
            let room = (base - cap) / 2.0 - 8.0;
            let shoulder = rng.random_range(10.0..=18.0f64).min(room);
            let crown = rng.random_range(0.0..=1.0);
            let skive = rng.random_range(20.0..=35.0);
            TreadScene {
                seed: seed.wrapping_add(k as u64),
                length_mm: rng.random_range(300.0..=450.0),
                yaw_deg: rng.random_range(-4.0..=4.0),
                along_mm: rng.random_range(-20.0..=20.0),
                across_mm: rng.random_range(-20.0..=20.0),
                profile: TreadProfile::symmetric(
                    base,
                    cap,
                    [cap_mm, wing, edge],
                    shoulder,
                    crown,
                    [skive, skive],
                ),
            }
        })
        .collect()
}

/// The synth options of one scene.
pub fn scene_options(sensor: Sensor, scene: &TreadScene) -> SynthOptions {
    SynthOptions {
        mode: Mode::Vga,
        seed: scene.seed,
        distance_mm: DISTANCE_MM,
        length_mm: scene.length_mm,
        yaw_deg: scene.yaw_deg,
        along_mm: scene.along_mm,
        across_mm: scene.across_mm,
        ideal: sensor == Sensor::Ideal,
        sensor_kind: if sensor == Sensor::Speckle {
            SensorKind::Speckle
        } else {
            SensorKind::Rules
        },
        ..SynthOptions::default()
    }
    .with_tread(scene.profile.clone())
}

/// The nominal a recipe would give for `profile`.
pub fn nominal_of(profile: &TreadProfile) -> NominalProfile {
    NominalProfile {
        points_mm: profile.points_mm.clone(),
        crown_mm: profile.crown_mm,
        stations_mm: profile.stations_mm.clone(),
    }
}

/// What one scene gave.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TreadResult {
    /// The scene.
    pub scene: TreadScene,
    /// The truth.
    pub truth: TreadTruth,
    /// The measurement, or why it was refused.
    pub measured: Result<ProfileMeasurement, String>,
}

/// Renders and measures one scene (its first frame).
pub fn run_scene(sensor: Sensor, scene: &TreadScene) -> Result<TreadResult, SynthError> {
    let options = scene_options(sensor, scene);
    let (layout, debris) = options.layout()?;
    let renderer = FrameRenderer::new(&options);
    let (_, _, depth) = renderer.render(&layout, &debris, 0)?;
    let intrinsics = options.intrinsics();
    let mut measurer =
        Measurer::new(&intrinsics, release_config()).map_err(|e| SynthError::InvalidOption {
            option: "measure",
            reason: e.to_string(),
        })?;
    let m = measurer.measure(&depth);
    let tread = options
        .tread
        .clone()
        .unwrap_or_else(TreadProfile::passenger);
    let truth = tread.truth(scene.length_mm);
    let measured = match measurer.profile_input(&depth, &m) {
        None => Err("no_belt".to_owned()),
        Some(input) => measure_profile(&input, &nominal_of(&tread), &ProfileParams::default())
            .map_err(|e| e.name().to_owned()),
    };
    Ok(TreadResult {
        scene: scene.clone(),
        truth,
        measured,
    })
}

/// Bias, spread and worst error of one quantity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stat {
    /// Values.
    pub n: usize,
    /// Mean error.
    pub bias: f64,
    /// Sample standard deviation of the error.
    pub sd: f64,
    /// Largest |error|.
    pub max: f64,
}

impl Stat {
    /// The statistics of `errors`.
    pub fn of(errors: &[f64]) -> Self {
        let n = errors.len();
        let bias = errors.iter().sum::<f64>() / n.max(1) as f64;
        let sd = if n > 1 {
            (errors.iter().map(|e| (e - bias).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        let max = errors.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        Self { n, bias, sd, max }
    }
}

/// A sensor's table: rows of (quantity, unit, statistics), and the refused count.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Table {
    /// The sensor.
    pub sensor: Sensor,
    /// Scenes.
    pub scenes: usize,
    /// Refusals by reason.
    pub refused: Vec<String>,
    /// (quantity, unit, stat).
    pub rows: Vec<(String, String, Stat)>,
}

/// Summarises one sensor's results.
pub fn summarise(sensor: Sensor, results: &[TreadResult]) -> Table {
    let mut rows: Vec<(String, String, Vec<f64>)> = [
        ("base width", "mm"),
        ("cap width", "mm"),
        ("thickness, cap stations", "mm"),
        ("thickness, shoulder stations", "mm"),
        ("thickness, wing stations", "mm"),
        ("skive angle, ramp end (measured)", "°"),
        ("skive angle, step end (inferred)", "°"),
        ("area", "%"),
        ("base length", "mm"),
        ("volume", "%"),
    ]
    .into_iter()
    .map(|(q, u)| (q.to_owned(), u.to_owned(), Vec::new()))
    .collect();
    let mut refused = Vec::new();
    for r in results {
        let m = match &r.measured {
            Ok(m) => m,
            Err(reason) => {
                refused.push(reason.clone());
                continue;
            }
        };
        let t = &r.truth;
        rows[0].2.push(m.base_width_mm - t.base_width_mm);
        rows[1].2.push(m.cap_width_mm - t.cap_width_mm);
        for (k, (s, st)) in m.stations.iter().zip(&t.stations).enumerate() {
            let row = match STATION_CLASSES.get(k) {
                Some(&"cap") => 2,
                Some(&"shoulder") => 3,
                _ => 4,
            };
            rows[row].2.push(s.thickness_mm - st.thickness_mm);
        }
        for (end, truth) in m.ends.iter().zip(t.skive_deg) {
            let row = if end.angle_measured { 5 } else { 6 };
            rows[row].2.push(end.angle_deg - truth);
        }
        rows[7].2.push(100.0 * (m.area_mm2 / t.area_mm2 - 1.0));
        rows[8].2.push(m.length_base_mm - t.length_base_mm);
        rows[9].2.push(100.0 * (m.volume_cm3 / t.volume_cm3 - 1.0));
    }
    Table {
        sensor,
        scenes: results.len(),
        refused,
        rows: rows
            .into_iter()
            .map(|(q, u, e)| (q, u, Stat::of(&e)))
            .collect(),
    }
}

/// The table in markdown.
pub fn markdown(table: &Table) -> String {
    let mut out = format!(
        "**{}**, {} scenes, {} refused{}\n\n| quantity | n | bias | sd | max |\n|---|---:|---:|---:|---:|\n",
        table.sensor.name(),
        table.scenes,
        table.refused.len(),
        if table.refused.is_empty() {
            String::new()
        } else {
            format!(" ({})", table.refused.join(", "))
        }
    );
    for (q, u, s) in &table.rows {
        out.push_str(&format!(
            "| {q} ({u}) | {} | {:+.3} | {:.3} | {:.3} |\n",
            s.n, s.bias, s.sd, s.max
        ));
    }
    out
}
