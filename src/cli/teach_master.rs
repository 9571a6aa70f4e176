//! `treadgauge teach-master`: measures a recording of a master piece of known size at several
//! poses, fits the gauge's residual systematic error ([`crate::measure::master`]), prints the
//! terms and the leave-one-pose-out residuals, and writes `MASTER.toml`
//! ([`crate::calib::master_file`]).

use std::path::PathBuf;

use anyhow::Context;

use crate::calib::master_file::MasterFile;
use crate::cli::measure::{MeasureOptions, measure_config};
use crate::measurand::{Measurand, PerMeasurand};
use crate::measure::deproject::ProjectorSide;
use crate::measure::master::{self, MasterFit, MasterPose};
use crate::measure::{Measurement, Measurer};
use crate::recording::Recording;

/// Consecutive frames whose piece centres lie this close are one static pose, mm.
const SAME_POSE_MM: f64 = 2.0;
/// … and whose yaws differ by less than this, degrees.
const SAME_POSE_DEG: f64 = 0.5;

/// Options of `treadgauge teach-master`.
#[derive(Debug, Clone, clap::Args)]
pub struct TeachMasterArgs {
    /// The recording of the master: 5–10 positions and yaws covering both axes; a static run
    /// of frames at one pose counts as one pose (its median).
    pub recording: PathBuf,
    /// The master's true size, measured by hand: `LxWxT` in mm, e.g. `200x150x25`.
    #[arg(long, value_parser = parse_size)]
    pub master_mm: PerMeasurand<f64>,
    /// A daemon configuration whose `[measure]` section (sensor model, ROI, running direction,
    /// belt reference) is used [default: `measure`'s defaults with the recording's sensor].
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Where to write the master file.
    #[arg(long)]
    pub out: PathBuf,
}

/// `LxWxT`: one value per measurand, in [`Measurand::ALL`]'s order, each a positive mm.
fn parse_size(text: &str) -> Result<PerMeasurand<f64>, String> {
    let values: Vec<f64> = text
        .split(['x', 'X'])
        .map(|v| v.trim().parse::<f64>().map_err(|e| format!("`{v}`: {e}")))
        .collect::<Result<_, _>>()?;
    match <[f64; Measurand::COUNT]>::try_from(values) {
        Ok(size) if size.iter().all(|v| v.is_finite() && *v > 0.0) => {
            Ok(PerMeasurand::from_array(size))
        }
        Ok(_) => Err("every size must be a positive number of mm".into()),
        Err(v) => Err(format!(
            "{} values; the size is {} in mm, e.g. 200x150x25",
            v.len(),
            Measurand::ALL.map(Measurand::letter).join("x")
        )),
    }
}

/// One pose: the frames of a static run and their median measurement.
struct Pose {
    frames: usize,
    first_index: u64,
    pose: Option<MasterPose>,
}

/// Teaches the master, prints the fit and writes the file.
pub fn run(args: &TeachMasterArgs) -> anyhow::Result<()> {
    let recording = Recording::open(&args.recording)?;
    // Measured as `measure --config` and the daemon measure: the file's [measure], taught belt
    // and calibration (a daemon configuration or a [measure]-only file).
    let (mut config, intrinsics) = match &args.config {
        Some(path) => {
            // Never with the file's own master: it is taught on uncorrected measurements.
            let without_master = crate::config::MeasureOverrides {
                master: crate::config::MasterChoice::Without,
                ..Default::default()
            };
            let measuring = crate::config::WrittenConfig::read(path)?
                .measuring(recording.intrinsics(), &without_master)?;
            (measuring.settings, measuring.intrinsics)
        }
        None => (
            measure_config(
                &recording,
                &MeasureOptions::for_recording(&args.recording, None),
            ),
            recording.intrinsics(),
        ),
    };
    // The master is taught on what the pipeline measures, never on a corrected measurement.
    config.master = None;
    let sensor = config.disparity;
    let projector = sensor.map(|d| d.projector).unwrap_or_default();
    let mut measurer = Measurer::new(&intrinsics, config)?;
    let mut measured: Vec<(u64, Measurement)> = Vec::new();
    let bar = crate::cli::progress::frames_bar(&recording, "teach-master");
    for item in recording.frames()? {
        bar.inc(1);
        let frame = item?;
        measured.push((frame.entry.index, measurer.measure(&frame.depth)));
    }
    drop(bar);
    let poses = group_poses(&measured, projector);
    let fit = master::fit(
        &poses.iter().map(|p| p.pose).collect::<Vec<_>>(),
        args.master_mm,
        projector,
    )
    .with_context(|| format!("{}: cannot teach the master", args.recording.display()))?;
    print_fit(&fit, &poses);
    let mut file = MasterFile::new(
        &fit,
        args.master_mm,
        sensor.as_ref(),
        (intrinsics.width, intrinsics.height),
        jiff::Timestamp::now().to_string(),
    );
    file.recording = Some(args.recording.display().to_string());
    file.save(&args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    println!("-> {}", args.out.display());
    Ok(())
}

/// Groups consecutive frames at one place into poses; a pose is valid when its frames
/// measured the whole master.
fn group_poses(measured: &[(u64, Measurement)], projector: ProjectorSide) -> Vec<Pose> {
    let mut runs: Vec<Vec<(u64, MasterPose, [f64; 2])>> = Vec::new();
    let mut invalid: Vec<u64> = Vec::new();
    for (index, m) in measured {
        let (Some(pose), Some(centre), Some(yaw)) = (
            MasterPose::from_measurement(m, projector),
            m.center_mm,
            m.yaw_deg,
        ) else {
            invalid.push(*index);
            continue;
        };
        let same = runs
            .last()
            .and_then(|run| run.last())
            .is_some_and(|(_, last, c)| {
                (c[0] - centre[0]).hypot(c[1] - centre[1]) < SAME_POSE_MM
                    && (last.axis_to_projector_deg - pose.axis_to_projector_deg).abs()
                        < SAME_POSE_DEG
                    && yaw.is_finite()
            });
        if same && let Some(run) = runs.last_mut() {
            run.push((*index, pose, centre));
        } else {
            runs.push(vec![(*index, pose, centre)]);
        }
    }
    let mut poses: Vec<Pose> = runs
        .iter()
        .map(|run| Pose {
            frames: run.len(),
            first_index: run[0].0,
            pose: Some(median_pose(run.iter().map(|r| r.1).collect())),
        })
        .collect();
    poses.extend(invalid.into_iter().map(|index| Pose {
        frames: 1,
        first_index: index,
        pose: None,
    }));
    poses
}

/// The per-value median of a static run's poses.
fn median_pose(run: Vec<MasterPose>) -> MasterPose {
    let median = |mut values: Vec<f64>| {
        values.sort_by(f64::total_cmp);
        let n = values.len();
        if n % 2 == 1 {
            values[n / 2]
        } else {
            0.5 * (values[n / 2 - 1] + values[n / 2])
        }
    };
    MasterPose {
        measured_mm: PerMeasurand::from_fn(|m| {
            median(run.iter().map(|p| p.measured_mm[m]).collect())
        }),
        mm_per_px: median(run.iter().map(|p| p.mm_per_px).collect()),
        axis_to_projector_deg: median(run.iter().map(|p| p.axis_to_projector_deg).collect()),
    }
}

fn print_fit(fit: &MasterFit, poses: &[Pose]) {
    let m = &fit.model;
    println!(
        "master fitted on {} poses (condition {:.1}): every side {:+.3} px, sides along the \
         projector {:+.3} px per pair, thickness {:+.3} mm",
        fit.poses, fit.condition, m.common_px, m.projector_px, m.thickness_mm
    );
    let columns = |suffix: &str| {
        Measurand::ALL
            .map(|m| format!(" {:>8}", format!("{} {suffix}", m.letter())))
            .concat()
    };
    println!(
        "{:>6} {:>6} {:>7} |{} |{}",
        "frame",
        "frames",
        "angle°",
        columns("raw"),
        columns("loo")
    );
    let cells = |errors: &PerMeasurand<f64>| {
        errors
            .values()
            .map(|e| format!(" {e:>+8.3}"))
            .collect::<String>()
    };
    let valid = poses.iter().filter_map(|p| p.pose.map(|pose| (p, pose)));
    for ((p, pose), (raw, loo)) in valid.zip(fit.raw_error_mm.iter().zip(&fit.loo_per_pose_mm)) {
        println!(
            "{:>6} {:>6} {:>7.1} |{} |{}",
            p.first_index,
            p.frames,
            pose.axis_to_projector_deg,
            cells(raw),
            cells(loo)
        );
    }
    for p in poses.iter().filter(|p| p.pose.is_none()) {
        println!(
            "{:>6} {:>6}   (no whole master measured)",
            p.first_index, p.frames
        );
    }
    println!("leave-one-pose-out residuals (corrected − true), mm:");
    for (m, r) in fit.loo.iter() {
        println!(
            "  {:<9} mean {:+.3}  rms {:.3}  max {:.3}",
            m.name(),
            r.mean_mm,
            r.rms_mm,
            r.max_abs_mm
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_and_bad_ones_are_named() {
        assert_eq!(
            parse_size("200x150x25"),
            Ok(PerMeasurand::from_array([200.0, 150.0, 25.0]))
        );
        assert_eq!(
            parse_size("200x150x25").map(|s| s[Measurand::Thickness]),
            Ok(25.0)
        );
        assert!(
            parse_size("200x150")
                .expect_err("refused")
                .contains("LxWxT")
        );
        assert!(parse_size("200x-1x25").is_err());
    }
}
