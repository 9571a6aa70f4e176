//! `treadgauge check-scale`: measures gauge blocks of known thickness and derives the depth
//! scale (and, given the true belt distance, the offset) that corrects the sensor. A depth
//! scale error scales the whole cloud about the camera — thickness, length and width alike — so
//! a 1 % error alone would eat most of the ST1 band on a 26 mm tread.

use std::path::PathBuf;

use crate::cli::measure::MeasureError;
pub use crate::eval::scale::{BlockReading, ScaleCorrection};
use crate::eval::scale::{fit_correction, median};
use crate::measure::{MeasureConfig, Measurer};
use crate::recording::Recording;

/// Options of `treadgauge check-scale`.
#[derive(Debug, Clone, clap::Args)]
pub struct CheckScaleOptions {
    /// A recording of the belt with one gauge block in view.
    pub recording: PathBuf,
    /// The block's true thickness, mm.
    #[arg(long, value_parser = crate::cli::values::positive_mm)]
    pub block_mm: f64,
    /// A recording of a second block, to check that the error is a scale.
    #[arg(long, requires = "block2_mm")]
    pub block2: Option<PathBuf>,
    /// The second block's true thickness, mm.
    #[arg(long, value_parser = crate::cli::values::positive_mm)]
    pub block2_mm: Option<f64>,
    /// The true perpendicular distance from the camera to the belt, mm, to derive an offset.
    #[arg(long, value_parser = crate::cli::values::positive_mm)]
    pub belt_distance_mm: Option<f64>,
    /// Write the correction as a `[measure]` TOML fragment here.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Measures one block recording: from the raw depth (`scale = None`), or with depth snapped
/// onto disparity levels at `scale` and corrected by it (the reading is then multiplied by the
/// scale again, so that readings of both kinds compare). Whole-millimetre depth leaves a
/// rounding bias in the raw thickness of up to ~0.3 %: record the blocks in the 100 µm mode.
pub fn read_block(
    recording: &std::path::Path,
    true_mm: f64,
    scale: Option<f64>,
) -> Result<BlockReading, MeasureError> {
    let rec = Recording::open(recording)?;
    let options = crate::cli::measure::MeasureOptions {
        // Snapping onto disparity levels needs the scale: a wrong one snaps to wrong levels.
        no_snap: scale.is_none(),
        depth_scale: Some(scale.unwrap_or(1.0)),
        ..crate::cli::measure::MeasureOptions::for_recording(recording, None)
    };
    let config: MeasureConfig = crate::cli::measure::measure_config(&rec, &options);
    if scale.is_some() && config.disparity.is_none() {
        return Err(MeasureError::DamagedFrames {
            failed: 0,
            total: 0,
            first: format!(
                "{}: no sensor model to snap with (give --baseline-mm)",
                recording.display()
            ),
        });
    }
    let mut measurer = Measurer::new(&rec.intrinsics(), config)?;
    let (mut thickness, mut belt) = (Vec::new(), Vec::new());
    let bar = crate::cli::progress::frames_bar(&rec, "check-scale");
    for frame in rec.frames()? {
        bar.inc(1);
        let m = measurer.measure(&frame?.depth);
        if let (true, Some(t), Some(plane)) = (m.valid, m.thickness_mm, m.belt_plane) {
            let undo = scale.unwrap_or(1.0);
            thickness.push(t * undo);
            belt.push(plane[3] * undo);
        }
    }
    let frames = thickness.len();
    match (median(thickness), median(belt)) {
        (Some(measured_mm), Some(belt_mm)) => Ok(BlockReading {
            true_mm,
            measured_mm,
            frames,
            belt_mm,
        }),
        _ => Err(MeasureError::DamagedFrames {
            failed: 0,
            total: 0,
            first: format!(
                "{}: no frame with a whole block measured",
                recording.display()
            ),
        }),
    }
}

/// Runs `check-scale`: reads the blocks, fits the scale (through the origin, least squares
/// over the blocks) and the offset, prints the result and writes the fragment.
pub fn run(options: &CheckScaleOptions) -> Result<ScaleCorrection, MeasureError> {
    let sources: Vec<(&std::path::Path, f64)> =
        std::iter::once((options.recording.as_path(), options.block_mm))
            .chain(options.block2.as_deref().zip(options.block2_mm))
            .collect();
    let read_all = |scale: Option<f64>| -> Result<Vec<BlockReading>, MeasureError> {
        sources
            .iter()
            .map(|(path, mm)| read_block(path, *mm, scale))
            .collect()
    };
    let correction = fit_correction(read_all(None)?, options.belt_distance_mm);
    for b in &correction.blocks {
        println!(
            "block {:.3} mm: measured {:.3} mm over {} frames (scale {:.5}), belt at {:.2} mm",
            b.true_mm,
            b.measured_mm,
            b.frames,
            b.measured_mm / b.true_mm,
            b.belt_mm
        );
    }
    println!(
        "depth correction: depth_scale = {:.6}, depth_offset_mm = {:.3} (depth is {:+.3} % off)",
        correction.depth_scale,
        correction.depth_offset_mm,
        (correction.depth_scale - 1.0) * 100.0
    );
    if let Some(path) = &options.out {
        let text = format!(
            "# From treadgauge check-scale on {}: paste into [measure].\n[measure]\ndepth_scale = {:.6}\ndepth_offset_mm = {:.3}\n",
            options.recording.display(),
            correction.depth_scale,
            correction.depth_offset_mm
        );
        std::fs::write(path, text).map_err(|source| MeasureError::Output {
            path: path.clone(),
            cause: source,
        })?;
        println!("written to {}", path.display());
    }
    Ok(correction)
}
