//! Piece tracking: on a moving belt a piece is seen in many frames. Regions are followed along
//! the running direction (predicted by each track's speed, matched within a gate); a track's
//! whole-in-view measurements are fused by their median when it leaves, so each physical piece
//! gives exactly one result, in the order pieces pass. A piece never seen whole still gives
//! one — invalid, flagged partly out of view — rather than silence. Pure: observations in,
//! events out.

use crate::measure::{Flags, Measurement};

/// How pieces are followed.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerConfig {
    /// Largest distance between a track's predicted and observed position, mm.
    #[serde(default = "default_gate_mm")]
    pub gate_mm: f64,
    /// Frames a track may go unseen before its piece counts as gone.
    #[serde(default = "default_lost_frames")]
    pub lost_frames: u32,
    /// Whole-in-view measurements a piece needs for a valid result.
    #[serde(default = "default_min_whole_frames")]
    pub min_whole_frames: usize,
    /// Belt speed to predict with before a track has learnt its own, mm/s (0: unknown).
    #[serde(default)]
    pub belt_speed_mm_s: f64,
}

fn default_gate_mm() -> f64 {
    80.0
}
fn default_lost_frames() -> u32 {
    2
}
fn default_min_whole_frames() -> usize {
    1
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            gate_mm: default_gate_mm(),
            lost_frames: default_lost_frames(),
            min_whole_frames: default_min_whole_frames(),
            belt_speed_mm_s: 0.0,
        }
    }
}

/// One whole-in-view measurement of a piece.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Camera frame number.
    pub frame_id: u64,
    /// Capture time, µs.
    pub timestamp_us: u64,
    /// Length, mm.
    pub length_mm: f64,
    /// Width, mm.
    pub width_mm: f64,
    /// Thickness, mm.
    pub thickness_mm: f64,
    /// Quality 0–1000.
    pub quality: u16,
    /// PLC quality flags.
    pub flags: u16,
}

/// A piece that has left the view.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece<R> {
    /// Track number, in order of arrival.
    pub track: u64,
    /// Whatever the caller attached when the piece appeared (its recipe).
    pub context: R,
    /// Fused (median) length, width, thickness, when enough whole frames were seen.
    pub fused: Option<[f64; 3]>,
    /// The whole-in-view measurements.
    pub samples: Vec<Sample>,
    /// Median quality (0 when not valid).
    pub quality: u16,
    /// PLC quality flags: those of the samples, or partly out of view when none.
    pub flags: u16,
    /// The frame the result rests on (the sample nearest the median length; else the last seen).
    pub frame_id: u64,
    /// Its capture time, µs.
    pub timestamp_us: u64,
    /// Frames the piece was seen in.
    pub frames_seen: u32,
    /// The last frame the piece was seen in.
    pub last_frame: u64,
}

#[derive(Debug, Clone)]
struct Track<R> {
    id: u64,
    context: R,
    along: f64,
    speed_mm_per_us: Option<f64>,
    last_us: u64,
    last_frame: u64,
    missed: u32,
    frames_seen: u32,
    samples: Vec<Sample>,
    done: bool,
}

/// The tracker's state.
#[derive(Debug, Clone)]
pub struct Tracker<R> {
    config: TrackerConfig,
    /// Tracks in order of arrival, finished ones kept until every older one has finished.
    tracks: Vec<Track<R>>,
    /// The next track's number.
    next_id: u64,
}

impl<R: Clone> Tracker<R> {
    /// A tracker with no piece in view.
    pub fn new(config: TrackerConfig) -> Self {
        Self {
            config,
            tracks: Vec::new(),
            next_id: 0,
        }
    }

    /// Whether a piece is being followed.
    pub fn busy(&self) -> bool {
        self.tracks.iter().any(|t| !t.done)
    }

    /// Takes one frame's measurement. `start` is called once for each piece that appears, and
    /// its value travels with the piece. Returns the pieces that left, oldest first.
    pub fn push(
        &mut self,
        frame_id: u64,
        timestamp_us: u64,
        m: &Measurement,
        mut start: impl FnMut() -> R,
    ) -> Vec<Piece<R>> {
        // Leading regions first, so the piece furthest along claims its track before the one
        // behind it can.
        let mut regions: Vec<(f64, bool)> =
            m.regions.iter().map(|r| (r.along_mm, r.whole)).collect();
        regions.sort_by(|a, b| b.0.total_cmp(&a.0));
        // Predicted before any region moves a track, and only for tracks that existed before
        // this frame: a region never matches a track another region of the same frame started.
        let predicted = self.predicted_positions(timestamp_us);
        let mut matched = vec![false; self.tracks.len()];
        for &(along, whole) in &regions {
            let k = match nearest_unmatched(&predicted, &matched, along, self.config.gate_mm) {
                Some(k) => k,
                None => {
                    self.start_track(along, frame_id, timestamp_us, start());
                    matched.push(false);
                    self.tracks.len() - 1
                }
            };
            matched[k] = true;
            let gate_mm = self.config.gate_mm;
            let t = &mut self.tracks[k];
            t.observe(along, frame_id, timestamp_us);
            if whole
                && m.valid
                && let Some(sample) = whole_sample(m, along, gate_mm, frame_id, timestamp_us)
            {
                t.samples.push(sample);
            }
        }
        self.age_unmatched(&matched);
        self.drain()
    }

    /// Where each track in view should be at `timestamp_us`, by its own speed or, before it has
    /// one, the configured belt speed; `None` for finished tracks.
    fn predicted_positions(&self, timestamp_us: u64) -> Vec<Option<f64>> {
        self.tracks
            .iter()
            .map(|t| {
                (!t.done).then(|| {
                    let speed = t
                        .speed_mm_per_us
                        .unwrap_or(self.config.belt_speed_mm_s / 1e6);
                    t.along + speed * timestamp_us.saturating_sub(t.last_us) as f64
                })
            })
            .collect()
    }

    fn start_track(&mut self, along: f64, frame_id: u64, timestamp_us: u64, context: R) {
        self.tracks.push(Track {
            id: self.next_id,
            context,
            along,
            speed_mm_per_us: None,
            last_us: timestamp_us,
            last_frame: frame_id,
            missed: 0,
            frames_seen: 0,
            samples: Vec::new(),
            done: false,
        });
        self.next_id += 1;
    }

    /// Tracks not seen this frame miss one more; after `lost_frames` their piece has gone.
    fn age_unmatched(&mut self, matched: &[bool]) {
        for (k, t) in self.tracks.iter_mut().enumerate() {
            if !t.done && !matched[k] {
                t.missed += 1;
                if t.missed >= self.config.lost_frames {
                    t.done = true;
                }
            }
        }
    }

    /// Ends every track (shutdown, or the end of a recording) and returns their pieces.
    pub fn flush(&mut self) -> Vec<Piece<R>> {
        for t in &mut self.tracks {
            t.done = true;
        }
        self.drain()
    }

    /// Finished tracks, oldest first, up to the first one still in view.
    fn drain(&mut self) -> Vec<Piece<R>> {
        let ready = self.tracks.iter().take_while(|t| t.done).count();
        let min_whole = self.config.min_whole_frames.max(1);
        self.tracks
            .drain(..ready)
            .map(|t| finish(t, min_whole))
            .collect()
    }
}

impl<R> Track<R> {
    /// The track seen at `along`: its speed is learnt (smoothed) from the move since it was
    /// last seen.
    fn observe(&mut self, along: f64, frame_id: u64, timestamp_us: u64) {
        let dt = timestamp_us.saturating_sub(self.last_us);
        if self.frames_seen > 0 && dt > 0 {
            let observed = (along - self.along) / dt as f64;
            self.speed_mm_per_us = Some(
                self.speed_mm_per_us
                    .map_or(observed, |s| 0.5 * s + 0.5 * observed),
            );
        }
        self.along = along;
        self.last_us = timestamp_us;
        self.last_frame = frame_id;
        self.missed = 0;
        self.frames_seen += 1;
    }
}

/// The unmatched track whose prediction is nearest `along`, within the gate.
fn nearest_unmatched(
    predicted: &[Option<f64>],
    matched: &[bool],
    along: f64,
    gate_mm: f64,
) -> Option<usize> {
    predicted
        .iter()
        .enumerate()
        .filter(|(k, p)| !matched[*k] && p.is_some_and(|p| (p - along).abs() <= gate_mm))
        .min_by(|a, b| {
            (a.1.unwrap_or(0.0) - along)
                .abs()
                .total_cmp(&(b.1.unwrap_or(0.0) - along).abs())
        })
        .map(|(k, _)| k)
}

/// The frame's measurement as a sample of the whole region at `along`, when the measured piece
/// is that region (its centre within the gate).
fn whole_sample(
    m: &Measurement,
    along: f64,
    gate_mm: f64,
    frame_id: u64,
    timestamp_us: u64,
) -> Option<Sample> {
    let centre = m.center_mm.map_or(f64::NAN, |c| c[0]);
    if let (Some(l), Some(w), Some(th)) = (m.length_mm, m.width_mm, m.thickness_mm)
        && (centre - along).abs() <= gate_mm
    {
        return Some(Sample {
            frame_id,
            timestamp_us,
            length_mm: l,
            width_mm: w,
            thickness_mm: th,
            quality: m.quality,
            flags: m.flags.plc_bits(),
        });
    }
    None
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

fn finish<R>(t: Track<R>, min_whole: usize) -> Piece<R> {
    if t.samples.len() < min_whole {
        return Piece {
            track: t.id,
            context: t.context,
            fused: None,
            quality: 0,
            flags: Flags::PARTLY_OUT_OF_VIEW.bits(),
            frame_id: t.samples.last().map_or(t.last_frame, |s| s.frame_id),
            timestamp_us: t.samples.last().map_or(t.last_us, |s| s.timestamp_us),
            samples: t.samples,
            frames_seen: t.frames_seen,
            last_frame: t.last_frame,
        };
    }
    let fused = [
        median(t.samples.iter().map(|s| s.length_mm).collect()),
        median(t.samples.iter().map(|s| s.width_mm).collect()),
        median(t.samples.iter().map(|s| s.thickness_mm).collect()),
    ];
    let representative = t
        .samples
        .iter()
        .min_by(|a, b| {
            (a.length_mm - fused[0])
                .abs()
                .total_cmp(&(b.length_mm - fused[0]).abs())
        })
        .copied()
        .unwrap_or(t.samples[0]);
    let quality = median(t.samples.iter().map(|s| f64::from(s.quality)).collect()).round() as u16;
    Piece {
        track: t.id,
        context: t.context,
        fused: Some(fused),
        quality,
        flags: t.samples.iter().fold(0, |f, s| f | s.flags),
        frame_id: representative.frame_id,
        timestamp_us: representative.timestamp_us,
        frames_seen: t.frames_seen,
        last_frame: t.last_frame,
        samples: t.samples,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::{Flags, RegionSummary};

    /// A frame with regions at the given positions; the one marked measured is valid.
    fn frame(regions: &[(f64, bool)], measured: Option<(f64, f64)>) -> Measurement {
        let mut m = Measurement {
            valid: measured.is_some(),
            length_mm: measured.map(|(_, l)| l),
            width_mm: measured.map(|_| 37.0),
            thickness_mm: measured.map(|_| 26.0),
            thickness_plane_offset_mm: None,
            min_area_rect_mm: None,
            pca_box_mm: None,
            top_tilt_deg: None,
            yaw_deg: None,
            center_mm: measured.map(|(a, _)| [a, 0.0]),
            quality: 900,
            flags: Flags::default(),
            pieces_in_view: regions.len(),
            regions: regions
                .iter()
                .map(|&(along_mm, whole)| RegionSummary {
                    along_mm,
                    across_mm: 0.0,
                    whole,
                    pixels: 1000,
                })
                .collect(),
            counts: Default::default(),
            belt_plane: None,
            image_pose: None,
            uncorrected_mm: None,
            times: Default::default(),
        };
        if !m.valid && regions.len() > 1 {
            m.flags |= Flags::SEVERAL_PIECES;
        }
        m
    }

    #[test]
    fn one_result_per_piece_in_order_with_median_fusion() {
        let mut tracker: Tracker<u32> = Tracker::new(TrackerConfig::default());
        let mut started = 0;
        let mut out = Vec::new();
        // Piece A enters (cut), is whole for three frames, shares the view with B, leaves.
        let frames: Vec<Measurement> = vec![
            frame(&[], None),
            frame(&[(-380.0, false)], None),
            frame(&[(-330.0, true)], Some((-330.0, 150.0))),
            frame(&[(-280.0, true)], Some((-280.0, 150.4))),
            frame(&[(-230.0, true)], Some((-230.0, 149.9))),
            frame(&[(-180.0, true), (-390.0, false)], Some((-180.0, 155.0))),
            frame(&[(-130.0, true), (-340.0, true)], None),
            frame(&[(-290.0, true)], Some((-290.0, 160.0))),
            frame(&[(-240.0, true)], Some((-240.0, 160.2))),
            frame(&[], None),
            frame(&[], None),
        ];
        for (k, m) in frames.iter().enumerate() {
            out.extend(tracker.push(k as u64, k as u64 * 100_000, m, || {
                started += 1;
                started
            }));
        }
        assert_eq!(out.len(), 2, "{out:#?}");
        assert_eq!(
            (out[0].track, out[0].context, out[1].track, out[1].context),
            (0, 1, 1, 2)
        );
        let a = out[0].fused.expect("valid");
        assert!(
            (a[0] - 150.2).abs() < 1e-9,
            "median of 150, 150.4, 149.9, 155: {}",
            a[0]
        );
        assert_eq!(out[0].samples.len(), 4);
        assert_eq!(out[1].fused.map(|f| f[0]), Some(160.1));
        assert!(!tracker.busy());
    }

    #[test]
    fn a_piece_never_whole_is_reported_invalid() {
        let mut tracker: Tracker<()> = Tracker::new(TrackerConfig::default());
        let mut out = Vec::new();
        for (k, along) in [-400.0, -350.0].iter().enumerate() {
            out.extend(tracker.push(
                k as u64,
                k as u64 * 100_000,
                &frame(&[(*along, false)], None),
                || (),
            ));
        }
        out.extend(tracker.push(2, 200_000, &frame(&[], None), || ()));
        out.extend(tracker.push(3, 300_000, &frame(&[], None), || ()));
        assert_eq!(out.len(), 1);
        assert!(out[0].fused.is_none());
        assert_eq!(out[0].flags, Flags::PARTLY_OUT_OF_VIEW.bits());
        assert_eq!(out[0].frames_seen, 2);
    }

    #[test]
    fn flush_finishes_the_piece_in_flight() {
        let mut tracker: Tracker<()> = Tracker::new(TrackerConfig::default());
        assert!(
            tracker
                .push(0, 0, &frame(&[(0.0, true)], Some((0.0, 150.0))), || ())
                .is_empty()
        );
        assert!(tracker.busy());
        let out = tracker.flush();
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].fused.map(|f| f[0]), Some(150.0));
    }
}
