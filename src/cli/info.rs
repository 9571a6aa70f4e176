//! `treadgauge info`: a readable summary of a recording — device, camera model, frames, timing,
//! depth statistics and ground truth — computed in one streaming pass.

use std::fmt;
use std::path::{Path, PathBuf};

use crate::recording::{Recording, RecordingError, TRUTH_COLUMNS};

/// Options of `treadgauge info`.
#[derive(Debug, Clone, clap::Args)]
pub struct InfoArgs {
    /// The recording directory.
    pub recording: PathBuf,
}

/// Prints the summary of the recording.
pub fn run(args: &InfoArgs) -> anyhow::Result<()> {
    print!("{}", inspect(&args.recording)?);
    Ok(())
}

/// Everything `info` reports.
#[derive(Debug, Clone)]
pub struct RecordingInfo {
    /// The recording directory.
    pub dir: String,
    /// `device.model`.
    pub device: String,
    /// `device.serial`, possibly empty.
    pub serial: String,
    /// `device.created`, when given.
    pub created: Option<String>,
    /// The depth pinhole model.
    pub intrinsics: crate::frame::Intrinsics,
    /// Millimetres per depth count.
    pub unit_mm: f64,
    /// Colour size and whether it is registered, when the recording has colour.
    pub color: Option<(u32, u32, bool)>,
    /// Frames in the index.
    pub frames: u64,
    /// Frames that carry a colour image.
    pub color_frames: u64,
    /// First and last timestamps, µs.
    pub time_span_us: Option<(u64, u64)>,
    /// Mean share of valid depth pixels per frame, and the lowest and highest share.
    pub valid_fraction: Option<(f64, f64, f64)>,
    /// Depth percentiles of all valid pixels (1 %, 50 %, 99 %), mm.
    pub depth_percentiles_mm: Option<[f64; 3]>,
    /// Nearest and farthest valid depth, mm.
    pub depth_extremes_mm: Option<(f64, f64)>,
    /// Names of the metadata columns.
    pub extra_columns: Vec<String>,
    /// Frames with ground truth, and the distinct true (length, width, thickness) triples.
    pub truth: Option<(u64, Vec<[String; 3]>)>,
    /// Top-level keys under `[extra]`, with short values where they are scalars.
    pub extra: Vec<(String, String)>,
}

/// Reads the whole recording once and summarises it. The first damaged frame ends the pass
/// with its error, so `info` doubles as a recording checker.
pub fn inspect(dir: &Path) -> Result<RecordingInfo, RecordingError> {
    let recording = Recording::open(dir)?;
    let manifest = recording.manifest();
    let truth_columns: Vec<Option<usize>> =
        TRUTH_COLUMNS.iter().map(|c| recording.column(c)).collect();
    let has_truth = truth_columns.iter().all(Option::is_some);
    let mut histogram = vec![0u64; 1 << 16];
    let mut info = RecordingInfo {
        dir: dir.display().to_string(),
        device: manifest.device.model.clone(),
        serial: manifest.device.serial.clone(),
        created: manifest.device.created.as_ref().map(ToString::to_string),
        intrinsics: recording.intrinsics(),
        unit_mm: manifest.depth.unit_mm,
        color: manifest
            .color
            .as_ref()
            .map(|c| (c.width, c.height, c.registered_to_depth)),
        frames: 0,
        color_frames: 0,
        time_span_us: None,
        valid_fraction: None,
        depth_percentiles_mm: None,
        depth_extremes_mm: None,
        extra_columns: recording.extra_columns().to_vec(),
        truth: has_truth.then(|| (0, Vec::new())),
        extra: manifest
            .extra
            .iter()
            .map(|(key, value)| {
                let shown = match value {
                    toml::Value::Array(items) => format!("{} entries", items.len()),
                    toml::Value::Table(table) => format!("{} keys", table.len()),
                    other => other.to_string(),
                };
                (key.clone(), shown)
            })
            .collect(),
    };
    let mut valid_sum = 0.0;
    let mut valid_min = f64::INFINITY;
    let mut valid_max = 0.0f64;
    let bar = crate::cli::progress::frames_bar(&recording, "info");
    for frame in recording.frames()? {
        bar.inc(1);
        let frame = frame?;
        info.frames += 1;
        info.color_frames += u64::from(frame.color.is_some());
        let ts = frame.entry.timestamp_us;
        info.time_span_us = Some(info.time_span_us.map_or((ts, ts), |(first, _)| (first, ts)));
        let valid = frame.depth.valid_fraction();
        valid_sum += valid;
        valid_min = valid_min.min(valid);
        valid_max = valid_max.max(valid);
        for &d in frame.depth.data().iter().filter(|&&d| d != 0) {
            histogram[usize::from(d)] += 1;
        }
        if let Some((count, distinct)) = &mut info.truth {
            let values: Vec<&str> = truth_columns
                .iter()
                .filter_map(|c| frame.entry.meta(*c))
                .collect();
            if let [l, w, t] = values.as_slice() {
                *count += 1;
                let triple = [l.to_string(), w.to_string(), t.to_string()];
                if !distinct.contains(&triple) {
                    distinct.push(triple);
                }
            }
        }
    }
    if info.frames > 0 {
        info.valid_fraction = Some((valid_sum / info.frames as f64, valid_min, valid_max));
    }
    let total: u64 = histogram.iter().sum();
    if total > 0 {
        let unit = info.unit_mm;
        let percentile = |q: f64| {
            let target = (q * (total - 1) as f64).round() as u64;
            let mut seen = 0;
            for (count, &n) in histogram.iter().enumerate() {
                seen += n;
                if seen > target {
                    return count as f64 * unit;
                }
            }
            0.0
        };
        info.depth_percentiles_mm = Some([percentile(0.01), percentile(0.5), percentile(0.99)]);
        let first = histogram.iter().position(|&n| n > 0).unwrap_or(0);
        let last = histogram.iter().rposition(|&n| n > 0).unwrap_or(0);
        info.depth_extremes_mm = Some((first as f64 * unit, last as f64 * unit));
    }
    Ok(info)
}

impl fmt::Display for RecordingInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let k = &self.intrinsics;
        writeln!(f, "recording   {}", self.dir)?;
        write!(f, "device      {}", self.device)?;
        if !self.serial.is_empty() {
            write!(f, " (serial {})", self.serial)?;
        }
        if let Some(created) = &self.created {
            write!(f, ", created {created}")?;
        }
        writeln!(f)?;
        writeln!(
            f,
            "depth       {}×{}, fx {:.2} fy {:.2} cx {:.2} cy {:.2} px, {} mm per count, {}",
            k.width,
            k.height,
            k.fx,
            k.fy,
            k.cx,
            k.cy,
            self.unit_mm,
            match k.distortion {
                Some(d) => format!("distortion {d:?}"),
                None => "no distortion".to_owned(),
            }
        )?;
        match self.color {
            Some((w, h, registered)) => writeln!(
                f,
                "colour      {w}×{h}, {}, in {} of {} frames",
                if registered {
                    "registered to depth"
                } else {
                    "separate camera model"
                },
                self.color_frames,
                self.frames
            )?,
            None => writeln!(f, "colour      none")?,
        }
        match self.time_span_us {
            Some((first, last)) => {
                let duration = (last - first) as f64 / 1e6;
                let fps = if self.frames > 1 && duration > 0.0 {
                    format!(", {:.2} fps", (self.frames - 1) as f64 / duration)
                } else {
                    String::new()
                };
                writeln!(f, "frames      {} over {duration:.3} s{fps}", self.frames)?;
            }
            None => writeln!(f, "frames      0")?,
        }
        if let Some((mean, min, max)) = self.valid_fraction {
            writeln!(
                f,
                "valid depth {:.1} % of pixels per frame (min {:.1} %, max {:.1} %)",
                mean * 100.0,
                min * 100.0,
                max * 100.0
            )?;
        }
        if let (Some([p1, p50, p99]), Some((near, far))) =
            (self.depth_percentiles_mm, self.depth_extremes_mm)
        {
            writeln!(
                f,
                "depth (mm)  1 % {p1:.1}, median {p50:.1}, 99 % {p99:.1}; nearest {near:.1}, farthest {far:.1}"
            )?;
        }
        if !self.extra_columns.is_empty() {
            writeln!(f, "metadata    {}", self.extra_columns.join(", "))?;
        }
        match &self.truth {
            Some((count, distinct)) => {
                writeln!(
                    f,
                    "truth       {count} frames with a whole piece in view, {} distinct sizes",
                    distinct.len()
                )?;
                for [l, w, t] in distinct.iter().take(8) {
                    writeln!(f, "            {l} × {w} × {t} mm")?;
                }
                if distinct.len() > 8 {
                    writeln!(f, "            … {} more", distinct.len() - 8)?;
                }
            }
            None => writeln!(f, "truth       none")?,
        }
        if !self.extra.is_empty() {
            let shown: Vec<String> = self
                .extra
                .iter()
                .map(|(k, v)| format!("{k} = {v}"))
                .collect();
            writeln!(f, "extra       {}", shown.join("; "))?;
        }
        Ok(())
    }
}
