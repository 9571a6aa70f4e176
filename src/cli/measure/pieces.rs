//! `measure --pieces`: the recording's frames followed as the daemon follows them, one line per
//! piece (whole in view, or longer than the view and joined by the belt's travel), instead of
//! one per frame.

use std::io::Write;

use super::{MeasureError, MeasureOptions, Session, stdout_error};
use crate::config::WrittenConfig;
use crate::config::belt::{BeltSection, Encoder, resolve_belt};
use crate::inspect::PieceResult;
use crate::measurand::Measurand;
use crate::measure::Flags;
use crate::recording::{RecordedFrame, Recording};

/// Whether the belt's travel comes from the recording's `belt_mm` column: `[belt]` of
/// `--config` resolved against the recording (by default, when it has the column).
pub(super) fn recorded_travel(
    options: &MeasureOptions,
    recording: &Recording,
) -> Result<bool, MeasureError> {
    let has = Some(recording.has_belt_travel());
    let encoder = match options.config.as_deref() {
        Some(path) => {
            let file = WrittenConfig::read(path)?;
            resolve_belt(&file.keys.belt, has, &file.origin)?
        }
        None => resolve_belt(
            &BeltSection::default(),
            has,
            &crate::config::Origin::of(recording.dir()),
        )?,
    };
    Ok(encoder == Encoder::Recording)
}

impl Session<'_> {
    /// Measures a frame and follows its pieces; writes a line for each piece that left.
    pub(super) fn follow_frame(
        &mut self,
        frame: RecordedFrame,
        out: &mut dyn Write,
    ) -> Result<(), MeasureError> {
        let m = self.inspector.measure(&frame.depth);
        let belt_mm = frame.entry.belt_mm.filter(|_| self.recorded_travel);
        let recipe = self.recipe.clone();
        let pieces = self
            .inspector
            .follow_travel(&frame.depth, belt_mm, &m, || recipe.clone());
        self.write_pieces(&pieces, out)
    }

    /// Ends the pieces in flight at the end of the recording and writes their lines.
    pub(super) fn flush_pieces(&mut self, out: &mut dyn Write) -> Result<(), MeasureError> {
        let pieces = self.inspector.flush();
        self.write_pieces(&pieces, out)
    }

    fn write_pieces(
        &self,
        pieces: &[PieceResult],
        out: &mut dyn Write,
    ) -> Result<(), MeasureError> {
        for result in pieces {
            let line = if self.options.json {
                piece_json(result).to_string()
            } else {
                piece_row(result)
            };
            writeln!(out, "{line}").map_err(stdout_error)?;
        }
        Ok(())
    }
}

/// A piece as one JSON object.
fn piece_json(result: &PieceResult) -> serde_json::Value {
    let piece = &result.piece;
    let value = |m: Measurand| piece.fused.map(|f| f[m]);
    let stitched = piece.stitched.map(|s| {
        serde_json::json!({
            "travel_estimated": s.travel_estimated,
            "encoder_suspect": s.encoder_suspect,
            "length_uncertainty_mm": s.uncertainty_mm,
            "width_min_mm": s.width_range_mm[0],
            "width_max_mm": s.width_range_mm[1],
            "thickness_min_mm": s.thickness_range_mm[0],
            "thickness_max_mm": s.thickness_range_mm[1],
            "lead_frames": s.end_frames[0],
            "trail_frames": s.end_frames[1],
            "travel_mm": s.travel_mm,
        })
    });
    serde_json::json!({
        "piece": piece.track,
        "frame": piece.frame_id,
        "timestamp_us": piece.timestamp_us,
        "valid": piece.fused.is_some(),
        "length_mm": value(Measurand::Length),
        "width_mm": value(Measurand::Width),
        "thickness_mm": value(Measurand::Thickness),
        "quality": piece.quality,
        "flags": Flags::from_bits_truncate(piece.flags).names(),
        "frames_seen": piece.frames_seen,
        "pass": result.verdict.map(|v| v.pass),
        "stitched": stitched,
    })
}

/// A piece as a table line.
fn piece_row(result: &PieceResult) -> String {
    let piece = &result.piece;
    let mm = |m: Measurand| {
        piece
            .fused
            .map_or_else(|| "-".to_owned(), |f| format!("{:.2}", f[m]))
    };
    let how = match piece.stitched {
        Some(s) if s.travel_estimated => {
            format!("joined, travel estimated ±{:.1} mm", s.uncertainty_mm)
        }
        Some(s) => format!("joined by the encoder ±{:.2} mm", s.uncertainty_mm),
        None if piece.fused.is_some() => "whole in view".to_owned(),
        None => Flags::from_bits_truncate(piece.flags).names().join(","),
    };
    let verdict = match result.verdict {
        Some(v) if v.pass => "PASS",
        Some(_) => "FAIL",
        None => "-",
    };
    format!(
        "piece {:>4}  frame {:>6}  L {:>9}  W {:>8}  T {:>7}  {verdict:<4}  {how}",
        piece.track,
        piece.frame_id,
        mm(Measurand::Length),
        mm(Measurand::Width),
        mm(Measurand::Thickness)
    )
}
