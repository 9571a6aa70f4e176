//! `treadgauge calibrate`: image sets in, calibration file, summary and plot out. The I/O half
//! of calibration; the numbers come from the pure modules beside it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

use crate::calib::board::{Board, BoardSize, find_corners, match_labelling};
use crate::calib::camera::Pose;
use crate::calib::file::{CalibrationFile, CameraSection, FORMAT, RetentionSection, StereoSection};
use crate::calib::mono::{Correspondences, FreeParams, MonoCalibration};
use crate::calib::nsga2::Nsga2Params;
use crate::calib::retention::{
    CameraViews, Fit, Retention, RetentionPoint, RetentionReport, SearchParams, Selection,
};
use crate::calib::stereo;
use crate::calib::subpix::SubpixParams;

/// How the retention rate is found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum RetentionMode {
    /// NSGA-II over (IR, stereo) with the paper's settings, checked by a dense scan.
    Nsga,
    /// The dense scan of r alone.
    Scan,
    /// Keep every corner.
    Off,
}

/// Which figure chooses r.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SelectBy {
    /// RMS on every corner but the full calibration's gross errors (held-out corners count).
    Inliers,
    /// The paper's RMS on the kept corners, which always prefers dropping more.
    Kept,
}

/// Options of `treadgauge calibrate`.
#[derive(Debug, Clone, clap::Args)]
pub struct CalibrateOptions {
    /// Inner corners of the board, COLSxROWS.
    #[arg(long, default_value = "9x6")]
    pub board: BoardSize,
    /// Side of one square, mm.
    #[arg(long, value_parser = crate::cli::values::positive_mm, default_value_t = 36.0)]
    pub square_mm: f64,
    /// Images of one camera (a quoted glob, such as 'dir/*.png').
    #[arg(long, conflicts_with_all = ["left", "right"], required_unless_present = "left")]
    pub images: Option<String>,
    /// The depth/IR camera's images of a pair (a quoted glob); matched to --right by sorted order.
    #[arg(long, requires = "right")]
    pub left: Option<String>,
    /// The colour camera's images of a pair (a quoted glob).
    #[arg(long, requires = "left")]
    pub right: Option<String>,
    /// How the retention rate is found.
    #[arg(long, value_enum, default_value = "nsga")]
    pub retention: RetentionMode,
    /// Which figure chooses the retention rate.
    #[arg(long, value_enum, default_value = "inliers")]
    pub select: SelectBy,
    /// Grid step of the retention rate.
    #[arg(long, default_value_t = 0.01)]
    pub retention_step: f64,
    /// Distortion coefficients to estimate: a list of k1,k2,p1,p2,k3, or none.
    #[arg(long, default_value = "k1,k2,p1,p2,k3")]
    pub distortion: String,
    /// Half-size of the sub-pixel refinement window, px (the window is 2n+1 wide).
    #[arg(long, default_value_t = 5)]
    pub subpix_half_window: u32,
    /// NSGA-II seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write the error-against-r and Pareto-front plot here (PNG).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Print one JSON summary object instead of the text report.
    #[arg(long)]
    pub json: bool,
    /// Write the calibration file here (TOML), for `measure --calibration` and `run`.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

fn expand(pattern: &str) -> anyhow::Result<Vec<PathBuf>> {
    let mut paths: Vec<PathBuf> = glob::glob(pattern)
        .with_context(|| format!("`{pattern}` is not a valid glob"))?
        .collect::<Result<_, _>>()
        .with_context(|| format!("reading the matches of `{pattern}`"))?;
    paths.sort();
    if paths.is_empty() {
        bail!("`{pattern}` matches no files");
    }
    Ok(paths)
}

/// One image's corners, or why there are none.
fn detect(
    path: &Path,
    board: &Board,
    subpix: &SubpixParams,
) -> anyhow::Result<(u32, u32, Vec<[f64; 2]>)> {
    // The image crate's decoding errors repeat their source in their own message, so the
    // message alone is kept: `{:#}` would print the reason twice.
    let image = image::open(path)
        .map_err(|err| anyhow::anyhow!("{}: not a readable image: {err}", path.display()))?
        .to_luma8();
    let corners =
        find_corners(&image, board, subpix).with_context(|| path.display().to_string())?;
    Ok((image.width(), image.height(), corners))
}

/// The detected views: one camera's, or a pair's.
struct Detected {
    left: CameraViews,
    right: Option<CameraViews>,
    /// Images (or pairs) skipped and why, for the report.
    skipped: Vec<String>,
    /// Images (or pairs) offered.
    offered: usize,
}

fn collect(options: &CalibrateOptions, board: &Board) -> anyhow::Result<Detected> {
    let subpix = SubpixParams {
        half_window: options.subpix_half_window,
        ..SubpixParams::default()
    };
    let object = board.object_points();
    let mut skipped = Vec::new();
    let mut size: Option<(u32, u32)> = None;
    let mut right_size: Option<(u32, u32)> = None;
    let check_size =
        |seen: &mut Option<(u32, u32)>, path: &Path, w: u32, h: u32| -> anyhow::Result<()> {
            match seen {
                Some((sw, sh)) if (*sw, *sh) != (w, h) => bail!(
                    "{}: {w}x{h}, but the camera's first image is {sw}x{sh}",
                    path.display()
                ),
                _ => {
                    *seen = Some((w, h));
                    Ok(())
                }
            }
        };
    let view = |corners: Vec<[f64; 2]>| Correspondences {
        object: object.clone(),
        image: corners,
    };
    let (mut left, mut right) = (Vec::new(), Vec::new());
    let offered;
    match (&options.images, &options.left, &options.right) {
        (Some(pattern), _, _) => {
            let paths = expand(pattern)?;
            offered = paths.len();
            let bar = crate::cli::progress::bar(offered as u64, "detecting corners");
            for path in &paths {
                bar.inc(1);
                match detect(path, board, &subpix) {
                    Ok((w, h, corners)) => {
                        check_size(&mut size, path, w, h)?;
                        left.push(view(corners));
                    }
                    Err(err) => skipped.push(format!("{err:#}")),
                }
            }
        }
        (None, Some(l), Some(r)) => {
            let (lp, rp) = (expand(l)?, expand(r)?);
            if lp.len() != rp.len() {
                bail!(
                    "--left matches {} images and --right {}; pairs are matched by sorted order",
                    lp.len(),
                    rp.len()
                );
            }
            offered = lp.len();
            let bar = crate::cli::progress::bar(offered as u64, "detecting corners");
            for (lpath, rpath) in lp.iter().zip(&rp) {
                bar.inc(1);
                match (detect(lpath, board, &subpix), detect(rpath, board, &subpix)) {
                    (Ok((lw, lh, lc)), Ok((rw, rh, rc))) => {
                        check_size(&mut size, lpath, lw, lh)?;
                        check_size(&mut right_size, rpath, rw, rh)?;
                        let rc = match_labelling(&lc, rc, board);
                        left.push(view(lc));
                        right.push(view(rc));
                    }
                    (Err(err), _) | (_, Err(err)) => {
                        skipped.push(format!("{err:#} (pair skipped)"))
                    }
                }
            }
        }
        _ => bail!("give --images for one camera, or --left and --right for a pair"),
    }
    let (width, height) = size.unwrap_or((0, 0));
    let left = CameraViews {
        views: left,
        width,
        height,
    };
    let right = right_size.map(|(width, height)| CameraViews {
        views: right,
        width,
        height,
    });
    Ok(Detected {
        left,
        right,
        skipped,
        offered,
    })
}

fn camera_section(cal: &MonoCalibration, views: &CameraViews) -> CameraSection {
    CameraSection {
        intrinsics: cal.model.intrinsics(views.width, views.height),
        rms_px: cal.rms_px,
    }
}

fn stereo_section(pose: &Pose, rms_px: f64) -> StereoSection {
    let m = pose.rotation_matrix();
    let m = m.matrix();
    StereoSection {
        rms_px,
        rotation: std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)])),
        rotation_vector: [pose.rotation.x, pose.rotation.y, pose.rotation.z],
        translation: [pose.translation.x, pose.translation.y, pose.translation.z],
        baseline_mm: stereo::baseline(pose),
    }
}

/// Everything `calibrate` produces.
pub struct Outcome {
    /// The calibration file's contents.
    pub file: CalibrationFile,
    /// The retention search (None with `--retention off`).
    pub report: Option<RetentionReport>,
    /// Images or pairs skipped, with the reason.
    pub skipped: Vec<String>,
    /// Images or pairs offered.
    pub offered: usize,
}

/// Detects, calibrates, searches the retention and assembles the file.
pub fn calibrate(options: &CalibrateOptions) -> anyhow::Result<Outcome> {
    if !(0.0..=0.5).contains(&options.retention_step) || options.retention_step == 0.0 {
        bail!("--retention-step must be in (0, 0.5]");
    }
    let free = FreeParams::with_distortion(&options.distortion).map_err(anyhow::Error::msg)?;
    let board = Board {
        cols: options.board.cols,
        rows: options.board.rows,
        square_mm: options.square_mm,
    };
    let detected = collect(options, &board)?;
    if detected.left.views.len() < 3 {
        bail!(
            "the {} board was found in {} of {} images; at least 3 views are needed{}",
            options.board,
            detected.left.views.len(),
            detected.offered,
            if detected.skipped.is_empty() {
                String::new()
            } else {
                format!(":\n  {}", detected.skipped.join("\n  "))
            }
        );
    }
    let retention = Retention::new(&detected.left, detected.right.as_ref(), free)?;
    let (report, point, fitted): (Option<RetentionReport>, RetentionPoint, Fit) =
        match options.retention {
            RetentionMode::Off => (None, retention.evaluate(1.0)?, retention.full.clone()),
            mode => {
                let report = retention.search(&SearchParams {
                    selection: match options.select {
                        SelectBy::Inliers => Selection::Inliers,
                        SelectBy::Kept => Selection::Kept,
                    },
                    step: options.retention_step,
                    nsga: mode == RetentionMode::Nsga,
                    nsga_params: Nsga2Params {
                        seed: options.seed,
                        ..Nsga2Params::default()
                    },
                    ..SearchParams::default()
                })?;
                let point = report.chosen.clone();
                let fitted = retention.fit_at(point.r)?;
                (Some(report), point, fitted)
            }
        };
    let file = CalibrationFile {
        format: FORMAT.to_owned(),
        version: 1,
        board: options.board.to_string(),
        square_mm: options.square_mm,
        views: detected.left.views.len(),
        corners: retention.corner_count(),
        left: camera_section(&fitted.left, &detected.left),
        right: fitted
            .right
            .as_ref()
            .zip(detected.right.as_ref())
            .map(|(cal, views)| camera_section(cal, views)),
        stereo: fitted
            .stereo
            .as_ref()
            .map(|s| stereo_section(&s.left_to_right, s.rms_px)),
        retention: RetentionSection {
            mode: format!("{:?}", options.retention).to_lowercase(),
            selection: format!("{:?}", options.select).to_lowercase(),
            r: point.r,
            dropped: point.dropped,
            gross_errors: retention.gross_errors,
            rms_kept_px: point.left.kept_px,
            rms_all_px: point.left.all_px,
            rms_inliers_px: point.left.inliers_px,
            stereo_rms_kept_px: point.stereo.map(|s| s.kept_px),
            stereo_rms_all_px: point.stereo.map(|s| s.all_px),
            stereo_rms_inliers_px: point.stereo.map(|s| s.inliers_px),
        },
    };
    Ok(Outcome {
        file,
        report,
        skipped: detected.skipped,
        offered: detected.offered,
    })
}

fn camera_line(name: &str, c: &CameraSection) -> String {
    let k = &c.intrinsics;
    let [k1, k2, p1, p2, k3] = k.distortion.unwrap_or_default();
    format!(
        "{name}: rms {:.4} px  fx {:.2} fy {:.2} cx {:.2} cy {:.2}  k1 {k1:.4} k2 {k2:.4} p1 {p1:.5} p2 {p2:.5} k3 {k3:.4}",
        c.rms_px, k.fx, k.fy, k.cx, k.cy
    )
}

/// The text report.
pub fn summary(outcome: &Outcome) -> String {
    let f = &outcome.file;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "board {}, {} mm squares: found in {} of {} {} ({} corners per camera)",
        f.board,
        f.square_mm,
        f.views,
        outcome.offered,
        if f.right.is_some() { "pairs" } else { "images" },
        f.corners
    );
    for skipped in &outcome.skipped {
        let _ = writeln!(out, "  skipped {skipped}");
    }
    let _ = writeln!(out, "{}", camera_line("left (depth/IR)", &f.left));
    if let Some(right) = &f.right {
        let _ = writeln!(out, "{}", camera_line("right (colour) ", right));
    }
    if let Some(s) = &f.stereo {
        let angle = s
            .rotation_vector
            .iter()
            .map(|v| v * v)
            .sum::<f64>()
            .sqrt()
            .to_degrees();
        let _ = writeln!(
            out,
            "stereo: rms {:.4} px  T [{:.3}, {:.3}, {:.3}] mm  baseline {:.3} mm  rotation {angle:.3}°",
            s.rms_px, s.translation[0], s.translation[1], s.translation[2], s.baseline_mm
        );
    }
    let r = &f.retention;
    let _ = writeln!(
        out,
        "retention ({}, chosen by {} RMS): r = {:.2}, {} corners dropped, {} gross errors in the full calibration",
        r.mode, r.selection, r.r, r.dropped, r.gross_errors
    );
    if let Some(report) = &outcome.report {
        let pair = f.stereo.is_some();
        let _ = writeln!(
            out,
            "     r   IR kept   IR all  IR inliers{}",
            if pair {
                "  stereo kept  stereo all  stereo inliers"
            } else {
                ""
            }
        );
        let every = ((0.05 / report.step).round() as usize).max(1);
        for (i, p) in report.scan.iter().enumerate().rev() {
            let chosen = (p.r - report.chosen.r).abs() < report.step / 2.0;
            if i % every != 0 && !chosen && i + 1 != report.scan.len() {
                continue;
            }
            let _ = write!(
                out,
                "  {:.2}  {:8.4} {:8.4}  {:10.4}",
                p.r, p.left.kept_px, p.left.all_px, p.left.inliers_px
            );
            if let Some(s) = p.stereo {
                let _ = write!(
                    out,
                    "  {:11.4} {:11.4} {:15.4}",
                    s.kept_px, s.all_px, s.inliers_px
                );
            }
            let _ = writeln!(out, "{}", if chosen { "  <- chosen" } else { "" });
        }
        let span = |rs: &[f64]| match (rs.first(), rs.last()) {
            (Some(a), Some(b)) => format!("r {a:.2} … {b:.2} ({} points)", rs.len()),
            _ => "empty".to_owned(),
        };
        if !report.nsga_front.is_empty() {
            let _ = writeln!(out, "NSGA-II front: {}", span(&report.nsga_front));
        }
        let _ = writeln!(
            out,
            "dense-scan front (exact): {}",
            span(&report.scan_front)
        );
    }
    let _ = writeln!(
        out,
        "note: the kept-corner RMS (the paper's figure) always falls as corners are dropped, and the\n\
         all-corner RMS is always lowest at r = 1. {}",
        if r.selection == "kept" {
            "r was chosen by the kept-corner RMS as asked (--select kept),\n\
             which always prefers dropping more."
        } else {
            "r is chosen by the RMS over every corner except the full\n\
             calibration's gross errors, so dropping good corners costs and dropping bad ones helps."
        }
    );
    out
}

/// Runs the command: report to stdout, file and plot where asked.
pub fn run(options: &CalibrateOptions, out: &mut impl std::io::Write) -> anyhow::Result<()> {
    if options.plot.is_some() && options.retention == RetentionMode::Off {
        bail!("--plot needs a retention search (--retention nsga or scan)");
    }
    let outcome = calibrate(options)?;
    if let Some(path) = &options.out {
        outcome
            .file
            .save(path)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if let (Some(path), Some(report)) = (&options.plot, &outcome.report) {
        crate::render::retention_plot::write_plot(path, report)?;
    }
    if options.json {
        writeln!(out, "{}", serde_json::to_string(&outcome.file)?)?;
    } else {
        write!(out, "{}", summary(&outcome))?;
        if let Some(path) = &options.out {
            writeln!(out, "wrote {}", path.display())?;
        }
    }
    Ok(())
}
