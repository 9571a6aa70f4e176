//! Piece tracking: on a moving belt a piece is seen in many frames. Regions are followed along
//! the running direction (predicted by each track's speed, matched within a gate); a track's
//! whole-in-view measurements are fused by their median when it leaves, so each physical piece
//! gives exactly one result, in the order pieces pass. A piece longer than the view, never
//! seen whole, is joined from its cut sightings (its leading end in some frames, its trailing
//! end in later ones, the belt's travel between: [`crate::measure::stitch`]). A piece neither
//! seen whole nor joinable still gives one — invalid, flagged partly out of view — rather than
//! silence. Pure: observations in, events out.

use crate::measurand::{Measurand, PerMeasurand};
use crate::measure::profile::ProfileMeasurement;
use crate::measure::stitch::{EndSighting, Stitched, join};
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
    /// Fastest a piece can move, mm/s: a region further from a track's last position than
    /// this speed carries it in the time between the frames is another piece (a still scene
    /// replaced by the next one), however near the prediction.
    #[serde(default = "default_max_speed_mm_s")]
    pub max_speed_mm_s: f64,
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
/// 3 m/s: ten times synth's default belt, 100 mm per frame at 30 fps.
fn default_max_speed_mm_s() -> f64 {
    3000.0
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            gate_mm: default_gate_mm(),
            lost_frames: default_lost_frames(),
            min_whole_frames: default_min_whole_frames(),
            belt_speed_mm_s: 0.0,
            max_speed_mm_s: default_max_speed_mm_s(),
        }
    }
}

/// Pieces whose motion the running direction is learnt (or checked) from: the median of
/// their directions, so that one piece pushed askew cannot turn it.
pub const DIRECTION_PIECES: usize = 3;
/// Whole sightings a track has room for from its start: a piece seen whole in up to this many
/// frames (2 s at 30 fps) is followed without allocating.
const SAMPLES_RESERVED: usize = 64;
/// Least travel, mm, from a piece's first to its last whole sighting for its motion to count.
pub const MIN_TRAVEL_MM: f64 = 30.0;
/// Steps between whole sightings that must agree with the step before ([`STEADY_SHARE`]) for a
/// piece's motion to count, and more than half of all its checked steps must: two, so at least
/// four whole sightings. A belt carries a piece at a steady speed; unrelated still scenes
/// 33 ms apart can chain into three sightings whose two steps agree by chance (a jump of tens
/// of mm landing within a quarter-step of the prediction), and that chance is taken twice for
/// four. A majority, not every step, so that one frame whose region lost a corner (a hole, a
/// glint) does not cost a belt's piece its motion.
pub const MIN_STEADY_STEPS: u32 = 2;
/// How far a step between whole sightings may be off the step before it (that velocity times
/// the time between the sightings), as a share of that predicted step: a quarter, about 14°
/// of turn or a quarter of the speed. A belt moves a piece steadily; the jumps between
/// unrelated still scenes (a repositioned piece, a gauge study) point and reach anywhere, so
/// a track linked across them by chance teaches no direction.
pub const STEADY_SHARE: f64 = 0.25;
/// Disagreement between consecutive steps always allowed, mm: a whole piece's centre
/// scatters by a few tenths of a millimetre, which on a slow belt (1 mm per frame) is a large
/// share of a step.
pub const STEADY_SLACK_MM: f64 = 3.0;
/// How far a piece's motion may be off the median of the pieces' motions, degrees, for it to
/// agree with them. A belt carries its pieces one way: the direction is learnt (or checked)
/// only when more than half of the motions agree, so one piece pushed askew cannot turn it
/// and motions that point every way (the jumps between unrelated still scenes) teach nothing.
pub const MAX_MOTION_SPREAD_DEG: f64 = 15.0;

/// What the tracker knows of the belt's running direction in the belt coordinates it is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Heading {
    /// The coordinates' first axis is the configured running direction; the first pieces'
    /// motion checks it ([`DirectionNews`] with `learnt = false`).
    Configured,
    /// Unknown (`running_direction = "auto"`): learnt from the first pieces' motion; then the
    /// tracker turns its coordinates to it and the caller measures along it from then on.
    Learn,
    /// Known and nothing left to learn or check.
    Settled,
}

/// What the first pieces' motion said about the running direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirectionNews {
    /// The median direction of the pieces' motion, a unit vector in the belt coordinates the
    /// tracker was given until now (`[1, 0]`: their first axis).
    pub observed: [f64; 2],
    /// Pieces it rests on.
    pub pieces: usize,
    /// Learnt ([`Heading::Learn`]): the tracker's coordinates have turned to `observed`, and
    /// the regions it is given from the next frame on must be along it. Otherwise it only
    /// checked the configured direction.
    pub learnt: bool,
}

/// One whole-in-view measurement of a piece.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Camera frame number.
    pub frame_id: u64,
    /// Capture time, µs.
    pub timestamp_us: u64,
    /// Each measurand's value, mm.
    pub values_mm: PerMeasurand<f64>,
    /// Quality 0–1000.
    pub quality: u16,
    /// PLC quality flags.
    pub flags: u16,
    /// Turn of the length axis from the belt coordinates' first axis, degrees (so that the
    /// length can be taken along the running direction once it is known).
    pub yaw_deg: f64,
}

/// A piece that has left the view.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece<R> {
    /// Track number, in order of arrival.
    pub track: u64,
    /// Whatever the caller attached when the piece appeared (its recipe).
    pub context: R,
    /// Each measurand's fused (median) value, mm, when enough whole frames were seen; the
    /// length is the side along the running direction (before it is known: along the piece's
    /// own motion, else the side the measurements gave).
    pub fused: Option<PerMeasurand<f64>>,
    /// The whole-in-view measurements (length and width as fused).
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
    /// Travel from the first to the last whole sighting in belt coordinates, mm (`None`: seen
    /// whole fewer than twice).
    pub travel_mm: Option<[f64; 2]>,
    /// A piece longer than the view, joined from its cut sightings: how (travel estimated or
    /// an encoder's, the uncertainty, width and thickness along the piece). `None` for a
    /// piece measured whole.
    pub stitched: Option<Stitched>,
}

#[derive(Debug, Clone)]
struct Track<R> {
    id: u64,
    context: R,
    /// Position in belt coordinates (along, across), mm.
    at: [f64; 2],
    speed_mm_per_us: Option<[f64; 2]>,
    last_us: u64,
    last_frame: u64,
    missed: u32,
    frames_seen: u32,
    /// First and last whole sightings.
    first_whole: Option<[f64; 2]>,
    last_whole: Option<[f64; 2]>,
    /// Capture time of the last whole sighting, µs.
    last_whole_us: u64,
    /// Velocity of the last step between whole sightings, mm/µs.
    whole_velocity: Option<[f64; 2]>,
    /// Steps between whole sightings that agreed with the one before ([`STEADY_SHARE`]), and
    /// that did not.
    steady_steps: u32,
    unsteady_steps: u32,
    samples: Vec<Sample>,
    /// What the frames that saw it cut showed of its ends and sides.
    ends: Vec<EndSighting>,
    done: bool,
}

/// The first pieces' motion, until the direction is learnt or checked.
#[derive(Debug, Clone)]
struct DirectionLearner {
    heading: Heading,
    /// Unit motion directions of the pieces that travelled far enough.
    motions: Vec<[f64; 2]>,
    news: Option<DirectionNews>,
}

impl DirectionLearner {
    /// The median direction of the motions so far, unit; `None` without any.
    fn estimate(&self) -> Option<[f64; 2]> {
        median_direction(&self.motions)
    }
}

/// The tracker's state.
#[derive(Debug, Clone)]
pub struct Tracker<R> {
    config: TrackerConfig,
    /// Tracks in order of arrival, finished ones kept until every older one has finished.
    tracks: Vec<Track<R>>,
    /// The next track's number.
    next_id: u64,
    /// The running direction: configured, learnt, or being learnt.
    direction: DirectionLearner,
    /// Per-frame buffers of [`Tracker::push`], kept for their capacity.
    scratch: Scratch,
    /// The track number of the piece the last frame's whole sample went to, if any.
    sampled: Option<u64>,
}

/// What [`Tracker::push`] works in for one frame: the regions in order, the tracks' predicted
/// positions and which of them a region claimed. Kept between frames so that following
/// pieces allocates nothing in the steady state.
#[derive(Debug, Clone, Default)]
struct Scratch {
    /// Each region's position, whether it is whole, and its place in the measurement.
    regions: Vec<([f64; 2], bool, usize)>,
    predicted: Vec<Option<Candidate>>,
    matched: Vec<bool>,
}

/// Where a track in view may continue this frame.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    /// Its predicted position, mm: a region continues it within the gate of this.
    predicted: [f64; 2],
    /// Its last position, mm.
    last: [f64; 2],
    /// The furthest from `last` a piece can have moved since, mm (the speed limit times the
    /// time between the frames; unbounded between frames with the same timestamp).
    reach_mm: f64,
}

impl<R: Clone> Tracker<R> {
    /// A tracker with no piece in view, given regions along the configured running direction
    /// (which the first pieces' motion checks).
    pub fn new(config: TrackerConfig) -> Self {
        Self::with_heading(config, Heading::Configured)
    }

    /// A tracker with no piece in view that knows the running direction as `heading` says.
    pub fn with_heading(config: TrackerConfig, heading: Heading) -> Self {
        Self {
            config,
            tracks: Vec::new(),
            next_id: 0,
            direction: DirectionLearner {
                heading,
                motions: Vec::new(),
                news: None,
            },
            scratch: Scratch::default(),
            sampled: None,
        }
    }

    /// The piece the last frame's measurement was a whole sample of: its track number (as
    /// [`Piece::track`]) and context. A caller that measures more of that frame for the piece
    /// (a profiled tread's cross-section) keys it by this number and finds it again in the
    /// piece's samples when the piece leaves.
    pub fn sampled(&self) -> Option<(u64, &R)> {
        let id = self.sampled?;
        self.tracks
            .iter()
            .find(|t| t.id == id && !t.done)
            .map(|t| (t.id, &t.context))
    }

    /// Whether a piece is being followed.
    pub fn busy(&self) -> bool {
        self.tracks.iter().any(|t| !t.done)
    }

    /// What the tracker knows of the running direction now.
    pub fn heading(&self) -> Heading {
        self.direction.heading
    }

    /// What the first pieces' motion said, once (taken by the caller).
    pub fn take_direction_news(&mut self) -> Option<DirectionNews> {
        self.direction.news.take()
    }

    /// Takes one frame's measurement. `start` is called once for each piece that appears, and
    /// its value travels with the piece. Returns the pieces that left, oldest first.
    pub fn push(
        &mut self,
        frame_id: u64,
        timestamp_us: u64,
        m: &Measurement,
        start: impl FnMut() -> R,
    ) -> Vec<Piece<R>> {
        self.push_travel(frame_id, timestamp_us, None, m, start)
    }

    /// [`Tracker::push`] with the belt's travel at the frame's capture time, mm (an encoder's;
    /// `None`: none), which joins the ends of pieces longer than the view.
    pub fn push_travel(
        &mut self,
        frame_id: u64,
        timestamp_us: u64,
        belt_mm: Option<f64>,
        m: &Measurement,
        mut start: impl FnMut() -> R,
    ) -> Vec<Piece<R>> {
        // The buffers are taken for the frame and put back, so following allocates nothing
        // once they have grown to the scene's number of pieces.
        let mut scratch = std::mem::take(&mut self.scratch);
        // Leading regions first, so the piece furthest along claims its track before the one
        // behind it can.
        let heading = self.heading_estimate();
        let regions = &mut scratch.regions;
        regions.clear();
        regions.extend(
            m.regions
                .iter()
                .enumerate()
                .map(|(k, r)| ([r.along_mm, r.across_mm], r.whole, k)),
        );
        regions.sort_by(|a, b| dot(b.0, heading).total_cmp(&dot(a.0, heading)));
        // Predicted before any region moves a track, and only for tracks that existed before
        // this frame: a region never matches a track another region of the same frame started.
        self.predict_positions(timestamp_us, &mut scratch.predicted);
        let matched = &mut scratch.matched;
        matched.clear();
        matched.resize(self.tracks.len(), false);
        let mut sampled = None;
        for &(at, whole, region) in regions.iter() {
            let k = match nearest_unmatched(&scratch.predicted, matched, at, self.config.gate_mm) {
                Some(k) => k,
                None => {
                    self.start_track(at, frame_id, timestamp_us, start());
                    matched.push(false);
                    self.tracks.len() - 1
                }
            };
            matched[k] = true;
            let gate_mm = self.config.gate_mm;
            let t = &mut self.tracks[k];
            t.observe(at, whole, frame_id, timestamp_us);
            if whole
                && m.valid
                && let Some(sample) = whole_sample(m, at, gate_mm, frame_id, timestamp_us)
            {
                t.samples.push(sample);
                sampled = Some(t.id);
            }
            if let Some(ends) = m.regions[region].ends.filter(|_| !whole) {
                t.ends.push(EndSighting {
                    timestamp_us,
                    belt_mm,
                    ends,
                });
            }
        }
        self.age_unmatched(matched);
        self.scratch = scratch;
        self.sampled = sampled;
        self.drain()
    }

    /// Which way "ahead" is: the running direction when known, else the pieces' motion so far.
    fn heading_estimate(&self) -> [f64; 2] {
        if self.direction.heading != Heading::Learn {
            return [1.0, 0.0];
        }
        let moving: Vec<[f64; 2]> = self
            .tracks
            .iter()
            .filter(|t| !t.done)
            .filter_map(|t| t.speed_mm_per_us)
            .collect();
        self.direction
            .estimate()
            .or_else(|| median_direction(&moving))
            .unwrap_or([1.0, 0.0])
    }

    /// Fills `predicted` with where each track in view should be at `timestamp_us`, by its own speed or, before it has
    /// one, the configured belt speed along the running direction (none while it is being
    /// learnt); `None` for finished tracks.
    fn predict_positions(&self, timestamp_us: u64, predicted: &mut Vec<Option<Candidate>>) {
        let belt_speed = match self.direction.heading {
            Heading::Learn => 0.0,
            _ => self.config.belt_speed_mm_s / 1e6,
        };
        predicted.clear();
        predicted.extend(self.tracks.iter().map(|t| {
            (!t.done).then(|| {
                let speed = t.speed_mm_per_us.unwrap_or([belt_speed, 0.0]);
                let dt = timestamp_us.saturating_sub(t.last_us) as f64;
                Candidate {
                    predicted: [t.at[0] + speed[0] * dt, t.at[1] + speed[1] * dt],
                    last: t.at,
                    reach_mm: if dt > 0.0 {
                        self.config.max_speed_mm_s * dt / 1e6
                    } else {
                        f64::INFINITY
                    },
                }
            })
        }));
    }

    fn start_track(&mut self, at: [f64; 2], frame_id: u64, timestamp_us: u64, context: R) {
        self.tracks.push(Track {
            id: self.next_id,
            context,
            at,
            speed_mm_per_us: None,
            last_us: timestamp_us,
            last_frame: frame_id,
            missed: 0,
            frames_seen: 0,
            first_whole: None,
            last_whole: None,
            last_whole_us: timestamp_us,
            whole_velocity: None,
            steady_steps: 0,
            unsteady_steps: 0,
            samples: Vec::with_capacity(SAMPLES_RESERVED),
            ends: Vec::new(),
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

    /// Finished tracks, oldest first, up to the first one still in view. Each one's motion
    /// goes to the direction learner before its samples are fused, so that a piece finishing
    /// before the direction is known is judged along its own motion.
    fn drain(&mut self) -> Vec<Piece<R>> {
        let ready = self.tracks.iter().take_while(|t| t.done).count();
        let min_whole = self.config.min_whole_frames.max(1);
        let mut finished: std::collections::VecDeque<Track<R>> =
            self.tracks.drain(..ready).collect();
        let mut pieces = Vec::with_capacity(finished.len());
        while let Some(mut track) = finished.pop_front() {
            let travel = track.travel();
            let motion = travel.filter(|d| track.moved_steadily(*d));
            if let Some(turn) = self.learn_from(motion.map(unit)) {
                // The coordinates turn to the learnt direction: every track still held, the
                // finishing one included, is re-expressed in them.
                track.turn(turn);
                finished.iter_mut().for_each(|t| t.turn(turn));
                self.tracks.iter_mut().for_each(|t| t.turn(turn));
            }
            // While learning, the motions so far include this piece's own.
            let along = match self.direction.heading {
                Heading::Learn => self.direction.estimate(),
                _ => Some([1.0, 0.0]),
            };
            let travel = track.travel();
            pieces.push(finish(track, min_whole, along, travel));
        }
        pieces
    }

    /// Settles the direction on the motions seen so far, however few (a recording that ends
    /// before [`DIRECTION_PIECES`] pieces have crossed the view); nothing without any. Call
    /// with no piece in flight (after [`Tracker::flush`]).
    pub fn settle_direction(&mut self) {
        if let Some(turn) = self.settle(usize::from(!self.direction.motions.is_empty())) {
            self.tracks.iter_mut().for_each(|t| t.turn(turn));
        }
    }

    /// Counts a finished piece's motion; returns the learnt direction when it completes the
    /// learning (the coordinates must turn to it).
    fn learn_from(&mut self, motion: Option<[f64; 2]>) -> Option<[f64; 2]> {
        if self.direction.heading == Heading::Settled {
            return None;
        }
        self.direction.motions.extend(motion);
        self.settle(DIRECTION_PIECES)
    }

    /// Settles the direction once `needed` (≥ 1) motions are in and more than half of them
    /// agree with their median ([`MAX_MOTION_SPREAD_DEG`]); the learnt one when learnt. Motions
    /// that do not agree teach nothing: the oldest is dropped once [`DIRECTION_PIECES`] are in,
    /// so that the direction rests on the latest pieces.
    fn settle(&mut self, needed: usize) -> Option<[f64; 2]> {
        let learner = &mut self.direction;
        if learner.heading == Heading::Settled || needed == 0 || learner.motions.len() < needed {
            return None;
        }
        let observed = median_direction(&learner.motions)?;
        let agreeing = learner
            .motions
            .iter()
            .filter(|m| dot(**m, observed) >= MAX_MOTION_SPREAD_DEG.to_radians().cos())
            .count();
        if 2 * agreeing <= learner.motions.len() {
            if learner.motions.len() >= DIRECTION_PIECES {
                learner.motions.remove(0);
            }
            return None;
        }
        let learnt = learner.heading == Heading::Learn;
        learner.news = Some(DirectionNews {
            observed,
            pieces: learner.motions.len(),
            learnt,
        });
        learner.heading = Heading::Settled;
        learner.motions.clear();
        learnt.then_some(observed)
    }
}

impl<R> Track<R> {
    /// The track seen at `at` (whole or cut by the border): its speed is learnt (smoothed) from
    /// the move since it was last seen.
    fn observe(&mut self, at: [f64; 2], whole: bool, frame_id: u64, timestamp_us: u64) {
        let dt = timestamp_us.saturating_sub(self.last_us);
        if self.frames_seen > 0 && dt > 0 {
            let observed = [
                (at[0] - self.at[0]) / dt as f64,
                (at[1] - self.at[1]) / dt as f64,
            ];
            self.speed_mm_per_us = Some(self.speed_mm_per_us.map_or(observed, |s| {
                [
                    0.5 * s[0] + 0.5 * observed[0],
                    0.5 * s[1] + 0.5 * observed[1],
                ]
            }));
        }
        if whole {
            self.follow_whole(at, timestamp_us);
        }
        self.at = at;
        self.last_us = timestamp_us;
        self.last_frame = frame_id;
        self.missed = 0;
        self.frames_seen += 1;
    }

    /// A whole sighting at `at`: the step from the last one is checked against the step before
    /// it (the velocity then, over the time since).
    fn follow_whole(&mut self, at: [f64; 2], timestamp_us: u64) {
        let dt = timestamp_us.saturating_sub(self.last_whole_us) as f64;
        if let Some(last) = self.last_whole
            && dt > 0.0
        {
            let step = [at[0] - last[0], at[1] - last[1]];
            if let Some(v) = self.whole_velocity {
                let predicted = [v[0] * dt, v[1] * dt];
                let off = (step[0] - predicted[0]).hypot(step[1] - predicted[1]);
                let allowed =
                    (STEADY_SHARE * predicted[0].hypot(predicted[1])).max(STEADY_SLACK_MM);
                if off > allowed {
                    self.unsteady_steps += 1;
                } else {
                    self.steady_steps += 1;
                }
            }
            self.whole_velocity = Some([step[0] / dt, step[1] / dt]);
        }
        self.first_whole.get_or_insert(at);
        self.last_whole = Some(at);
        self.last_whole_us = timestamp_us;
    }

    /// Whether the piece's `travel` is a belt's motion, to learn (or check) the running
    /// direction from: far enough ([`MIN_TRAVEL_MM`]), and steady: at least
    /// [`MIN_STEADY_STEPS`] steps like the one before ([`STEADY_SHARE`]), and more such steps
    /// than others.
    fn moved_steadily(&self, travel: [f64; 2]) -> bool {
        travel[0].hypot(travel[1]) >= MIN_TRAVEL_MM
            && self.steady_steps >= MIN_STEADY_STEPS
            && self.steady_steps > self.unsteady_steps
    }

    /// From the first to the last whole sighting, mm.
    fn travel(&self) -> Option<[f64; 2]> {
        match (self.first_whole, self.last_whole) {
            (Some(a), Some(b)) if a != b => Some([b[0] - a[0], b[1] - a[1]]),
            _ => None,
        }
    }

    /// Re-expresses the track in belt coordinates whose first axis is `axis` (a unit vector in
    /// the current ones).
    fn turn(&mut self, axis: [f64; 2]) {
        self.at = turned(self.at, axis);
        self.speed_mm_per_us = self.speed_mm_per_us.map(|v| turned(v, axis));
        self.first_whole = self.first_whole.map(|p| turned(p, axis));
        self.last_whole = self.last_whole.map(|p| turned(p, axis));
        self.whole_velocity = self.whole_velocity.map(|v| turned(v, axis));
        let by = axis[1].atan2(axis[0]).to_degrees();
        for s in &mut self.samples {
            s.yaw_deg = wrapped_deg(s.yaw_deg - by);
        }
    }
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

fn unit(v: [f64; 2]) -> [f64; 2] {
    let n = v[0].hypot(v[1]);
    [v[0] / n, v[1] / n]
}

/// `p` in coordinates turned so that their first axis is `axis` (unit), the second axis its
/// left normal, as the belt coordinates' second axis is the belt normal × the first.
fn turned(p: [f64; 2], axis: [f64; 2]) -> [f64; 2] {
    [
        p[0] * axis[0] + p[1] * axis[1],
        -p[0] * axis[1] + p[1] * axis[0],
    ]
}

/// An angle in (−180°, 180°].
fn wrapped_deg(a: f64) -> f64 {
    let r = a.rem_euclid(360.0);
    if r > 180.0 { r - 360.0 } else { r }
}

/// The component-wise median of unit directions, normalised: robust to one stray direction
/// out of three; `None` without any (or when they cancel).
fn median_direction(directions: &[[f64; 2]]) -> Option<[f64; 2]> {
    if directions.is_empty() {
        return None;
    }
    let m = [
        median(directions.iter().map(|d| d[0]).collect()),
        median(directions.iter().map(|d| d[1]).collect()),
    ];
    (m[0].hypot(m[1]) > 1e-9).then(|| unit(m))
}

/// The unmatched track whose prediction is nearest `at`, within the gate and within the
/// track's reach.
fn nearest_unmatched(
    predicted: &[Option<Candidate>],
    matched: &[bool],
    at: [f64; 2],
    gate_mm: f64,
) -> Option<usize> {
    let distance = |p: [f64; 2]| (p[0] - at[0]).hypot(p[1] - at[1]);
    predicted
        .iter()
        .enumerate()
        .filter_map(|(k, c)| c.filter(|_| !matched[k]).map(|c| (k, c)))
        .filter(|(_, c)| distance(c.last) <= c.reach_mm)
        .map(|(k, c)| (k, distance(c.predicted)))
        .filter(|(_, d)| *d <= gate_mm)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(k, _)| k)
}

/// The frame's measurement as a sample of the whole region at `at`, when the measured piece
/// is that region (its centre within the gate).
fn whole_sample(
    m: &Measurement,
    at: [f64; 2],
    gate_mm: f64,
    frame_id: u64,
    timestamp_us: u64,
) -> Option<Sample> {
    let centre = m.center_mm.unwrap_or([f64::NAN; 2]);
    if let Some(values_mm) = m.values_mm().all()
        && (centre[0] - at[0]).hypot(centre[1] - at[1]) <= gate_mm
    {
        return Some(Sample {
            frame_id,
            timestamp_us,
            values_mm,
            quality: m.quality,
            flags: m.flags.plc_bits(),
            yaw_deg: m.yaw_deg.unwrap_or(0.0),
        });
    }
    None
}

/// The sample with its length taken along `along` (a unit direction in belt coordinates):
/// length and width swap when its length axis lies nearer the perpendicular, as the
/// measurer's own choice of the side nearer the running direction would have made them.
fn along_direction(mut s: Sample, along: [f64; 2]) -> Sample {
    let turn = (s.yaw_deg - along[1].atan2(along[0]).to_degrees()).to_radians();
    if turn.cos().abs() < turn.sin().abs() {
        let length = s.values_mm[Measurand::Length];
        s.values_mm[Measurand::Length] = s.values_mm[Measurand::Width];
        s.values_mm[Measurand::Width] = length;
        let yaw = wrapped_deg(s.yaw_deg + 90.0);
        let turn = (yaw - along[1].atan2(along[0]).to_degrees()).to_radians();
        s.yaw_deg = if turn.cos() < 0.0 {
            wrapped_deg(yaw - 180.0)
        } else {
            yaw
        };
    }
    s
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

/// The piece of a finished track; its samples' length is taken along `along` when given.
fn finish<R>(
    mut t: Track<R>,
    min_whole: usize,
    along: Option<[f64; 2]>,
    travel_mm: Option<[f64; 2]>,
) -> Piece<R> {
    if let Some(along) = along {
        for s in &mut t.samples {
            *s = along_direction(*s, along);
        }
    }
    if t.samples.is_empty()
        && let Ok(stitched) = join(&t.ends)
    {
        return Piece {
            track: t.id,
            context: t.context,
            fused: Some(PerMeasurand::from_fn(|m| match m {
                Measurand::Length => stitched.length_mm,
                Measurand::Width => stitched.width_mm,
                Measurand::Thickness => stitched.thickness_mm,
            })),
            quality: stitched_quality(&stitched),
            flags: 0,
            // The trailing end's last frame: the one the result waited for.
            frame_id: t.last_frame,
            timestamp_us: t.last_us,
            samples: t.samples,
            frames_seen: t.frames_seen,
            last_frame: t.last_frame,
            travel_mm,
            stitched: Some(stitched),
        };
    }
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
            travel_mm,
            stitched: None,
        };
    }
    let fused =
        PerMeasurand::from_fn(|m| median(t.samples.iter().map(|s| s.values_mm[m]).collect()));
    let length = |s: &Sample| s.values_mm[Measurand::Length];
    let representative = t
        .samples
        .iter()
        .min_by(|a, b| {
            (length(a) - fused[Measurand::Length])
                .abs()
                .total_cmp(&(length(b) - fused[Measurand::Length]).abs())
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
        travel_mm,
        stitched: None,
    }
}

/// A joined piece's quality, 0–1000: 1000 / (1 + its length's uncertainty in mm), so that a
/// joint by an encoder (tenths of a millimetre) scores high and an estimated travel (tens of
/// millimetres) low, on the same scale as a whole piece's score is read.
fn stitched_quality(s: &Stitched) -> u16 {
    (1000.0 / (1.0 + s.uncertainty_mm.max(0.0)))
        .round()
        .clamp(1.0, 1000.0) as u16
}

/// A profiled piece's cross-section fused over the frames it was measured whole in: every
/// value the median of the frames' (per station, per end), as [`Piece::fused`] is for length,
/// width and thickness, so that one frame's bad fit (a glint on a wing, an end half in shadow)
/// moves nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct FusedProfile {
    /// Frames fused.
    pub frames: usize,
    /// Width at belt level, mm.
    pub base_width_mm: f64,
    /// Width of the cap, mm.
    pub cap_width_mm: f64,
    /// Cross-section area, mm².
    pub area_mm2: f64,
    /// Largest thickness, mm.
    pub max_thickness_mm: f64,
    /// Per station, in the recipe's order: (offset from the centre line, thickness,
    /// thickness − nominal), mm.
    pub stations: Vec<(f64, f64, Option<f64>)>,
    /// RMS against the nominal profile, mm.
    pub rms_to_nominal_mm: Option<f64>,
    /// End angles from the belt, [leading, trailing], degrees.
    pub skive_deg: [f64; 2],
    /// Per end: the angle was fitted to the face seen in most of the frames (else inferred).
    pub skive_measured: [bool; 2],
    /// Length at the base along the centre line, mm.
    pub length_base_mm: f64,
    /// Volume, cm³.
    pub volume_cm3: f64,
    /// The measured thickness profile of the frame whose base width is nearest the fused one
    /// (offset, thickness per bin, mm): a curve to draw, one frame's, never fused.
    pub profile_mm: Vec<[f64; 2]>,
}

/// Fuses a piece's per-frame profiles ([`FusedProfile`]); `None` without any. Frames whose
/// station count differs from the first's (another recipe's) are left out.
pub fn fuse_profiles(profiles: &[ProfileMeasurement]) -> Option<FusedProfile> {
    let first = profiles.first()?;
    let used: Vec<&ProfileMeasurement> = profiles
        .iter()
        .filter(|p| p.stations.len() == first.stations.len())
        .collect();
    let med = |f: &dyn Fn(&ProfileMeasurement) -> f64| median(used.iter().map(|p| f(p)).collect());
    let med_opt = |f: &dyn Fn(&ProfileMeasurement) -> Option<f64>| {
        let v: Vec<f64> = used.iter().filter_map(|p| f(p)).collect();
        (!v.is_empty()).then(|| median(v))
    };
    let stations = (0..first.stations.len())
        .map(|k| {
            (
                first.stations[k].offset_mm,
                med(&|p| p.stations[k].thickness_mm),
                med_opt(&|p| p.stations[k].deviation_mm),
            )
        })
        .collect();
    let base_width_mm = med(&|p| p.base_width_mm);
    let nearest = used
        .iter()
        .min_by(|a, b| {
            (a.base_width_mm - base_width_mm)
                .abs()
                .total_cmp(&(b.base_width_mm - base_width_mm).abs())
        })
        .map_or_else(Vec::new, |p| p.profile_mm.clone());
    let end = |e: usize| {
        let measured = used.iter().filter(|p| p.ends[e].angle_measured).count();
        (med(&|p| p.ends[e].angle_deg), 2 * measured > used.len())
    };
    let (lead, trail) = (end(0), end(1));
    Some(FusedProfile {
        frames: used.len(),
        base_width_mm,
        cap_width_mm: med(&|p| p.cap_width_mm),
        area_mm2: med(&|p| p.area_mm2),
        max_thickness_mm: med(&|p| p.max_thickness_mm),
        stations,
        rms_to_nominal_mm: med_opt(&|p| p.rms_to_nominal_mm),
        skive_deg: [lead.0, trail.0],
        skive_measured: [lead.1, trail.1],
        length_base_mm: med(&|p| p.length_base_mm),
        volume_cm3: med(&|p| p.volume_cm3),
        profile_mm: nearest,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::{Flags, RegionSummary};
    use Measurand::{Length, Width};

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
                    ends: None,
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
            (a[Length] - 150.2).abs() < 1e-9,
            "median of 150, 150.4, 149.9, 155: {}",
            a[Length]
        );
        assert_eq!(out[0].samples.len(), 4);
        assert_eq!(out[1].fused.map(|f| f[Length]), Some(160.1));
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
        assert_eq!(out[0].fused.map(|f| f[Length]), Some(150.0));
    }

    /// A frame with one whole region at `at` (along, across), measured with length `l`,
    /// width `w` and the length axis at `yaw_deg` from the first axis.
    fn seen_at(at: [f64; 2], l: f64, w: f64, yaw_deg: f64) -> Measurement {
        let mut m = frame(&[(at[0], true)], Some((at[0], l)));
        m.regions[0].across_mm = at[1];
        m.center_mm = Some(at);
        m.width_mm = Some(w);
        m.yaw_deg = Some(yaw_deg);
        m
    }

    /// Pieces carried along the coordinates' second axis, 120 mm along the belt and 160 mm
    /// across it, measured (as a measurer that does not know the direction does) with the
    /// longer side as the length; `count` of them, each seen whole in 8 frames 20 mm apart.
    fn across_belt(tracker: &mut Tracker<u32>, count: u32) -> Vec<Piece<u32>> {
        let mut out = Vec::new();
        let mut frame_id = 0u64;
        for piece in 0..count {
            for k in 0..8 {
                let m = seen_at([5.0, -200.0 + 20.0 * f64::from(k)], 160.0, 120.0, 0.0);
                out.extend(tracker.push(frame_id, frame_id * 33_000, &m, || piece));
                frame_id += 1;
            }
            for _ in 0..3 {
                out.extend(tracker.push(frame_id, frame_id * 33_000, &frame(&[], None), || piece));
                frame_id += 1;
            }
        }
        out
    }

    #[test]
    fn auto_learns_the_direction_and_judges_the_first_pieces_along_their_own_motion() {
        let mut tracker: Tracker<u32> =
            Tracker::with_heading(TrackerConfig::default(), Heading::Learn);
        let out = across_belt(&mut tracker, 2);
        assert_eq!(out.len(), 2);
        for piece in &out {
            let fused = piece.fused.expect("valid");
            assert_eq!(
                (fused[Length], fused[Width]),
                (120.0, 160.0),
                "before the direction is learnt, the length is the side along the motion"
            );
            assert!(piece.travel_mm.is_some_and(|t| (t[1] - 140.0).abs() < 1e-9));
        }
        assert_eq!(tracker.heading(), Heading::Learn);
        assert!(tracker.take_direction_news().is_none());
        let third = across_belt(&mut tracker, 1);
        let news = tracker
            .take_direction_news()
            .expect("learnt after three pieces");
        assert!(news.learnt && news.pieces == DIRECTION_PIECES);
        assert!(news.observed[0].abs() < 1e-9 && (news.observed[1] - 1.0).abs() < 1e-9);
        assert_eq!(tracker.heading(), Heading::Settled);
        assert_eq!(
            third[0].fused.map(|f| [f[Length], f[Width]]),
            Some([120.0, 160.0])
        );
    }

    #[test]
    fn a_configured_direction_is_checked_against_the_motion_and_kept() {
        let mut tracker: Tracker<u32> = Tracker::new(TrackerConfig::default());
        let out = across_belt(&mut tracker, 3);
        let news = tracker
            .take_direction_news()
            .expect("checked after three pieces");
        assert!(!news.learnt);
        assert!((news.observed[1] - 1.0).abs() < 1e-9, "{news:?}");
        // The configuration rules: the side nearer its direction stays the length.
        assert_eq!(out[0].fused.map(|f| f[Length]), Some(160.0));
    }

    #[test]
    fn pieces_are_followed_whichever_way_the_belt_runs() {
        // Two pieces side by side in "along" but apart across: two tracks, not one.
        let mut tracker: Tracker<u32> =
            Tracker::with_heading(TrackerConfig::default(), Heading::Learn);
        let mut started = 0;
        let mut out = Vec::new();
        for k in 0..6 {
            let y = f64::from(k) * 20.0;
            let mut m = frame(&[(0.0, true), (0.0, true)], None);
            m.regions[0].across_mm = y;
            m.regions[1].across_mm = y - 450.0;
            out.extend(tracker.push(k as u64, k as u64 * 33_000, &m, || {
                started += 1;
                started
            }));
        }
        out.extend(tracker.flush());
        assert_eq!(out.len(), 2, "{out:#?}");
        assert!(out.iter().all(|p| p.frames_seen == 6));
    }

    #[test]
    fn a_jump_no_belt_makes_starts_another_piece() {
        // A wide gate, so that only the speed limit (3 m/s: 99 mm in 33 ms) tells them apart.
        let config = TrackerConfig {
            gate_mm: 200.0,
            ..TrackerConfig::default()
        };
        let mut tracker: Tracker<u32> = Tracker::with_heading(config, Heading::Learn);
        let mut started = 0;
        let mut out = Vec::new();
        for (k, at) in [0.0, 10.0, 20.0, 170.0, 180.0].iter().enumerate() {
            let m = seen_at([*at, 0.0], 200.0, 150.0, 0.0);
            out.extend(tracker.push(k as u64, k as u64 * 33_000, &m, || {
                started += 1;
                started
            }));
        }
        out.extend(tracker.flush());
        assert_eq!(out.len(), 2, "{out:#?}");
        assert_eq!(
            out.iter().map(|p| p.frames_seen).collect::<Vec<_>>(),
            [3, 2]
        );
        // The same jump over a second is a belt's (150 mm/s): one piece.
        let mut tracker: Tracker<u32> = Tracker::with_heading(config, Heading::Learn);
        let mut out = Vec::new();
        for (k, at) in [0.0, 10.0, 20.0, 170.0].iter().enumerate() {
            let t = if k < 3 { k as u64 * 66_000 } else { 1_132_000 };
            out.extend(tracker.push(k as u64, t, &seen_at([*at, 0.0], 200.0, 150.0, 0.0), || 0));
        }
        out.extend(tracker.flush());
        assert_eq!(out.len(), 1, "{out:#?}");
    }

    /// Unrelated still scenes 33 ms apart, one pose each (a piece repositioned by hand, a
    /// gauge study), seen by a tracker that is to learn the direction: `frames` of them, the
    /// piece 200 × 150 measured with its longer side as the length, turned anywhere.
    fn still_scenes(tracker: &mut Tracker<u32>, frames: u64, seed: u64) -> Vec<Piece<u32>> {
        use rand::rngs::ChaCha8Rng;
        use rand::{RngExt, SeedableRng};
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::new();
        for k in 0..frames {
            let at = [
                rng.random_range(-140.0..140.0),
                rng.random_range(-90.0..90.0),
            ];
            let yaw = rng.random_range(-90.0..90.0);
            let m = seen_at(at, 200.0, 150.0, yaw);
            out.extend(tracker.push(k, k * 33_000, &m, || k as u32));
        }
        out.extend(tracker.flush());
        tracker.settle_direction();
        out
    }

    #[test]
    fn unrelated_still_scenes_teach_no_direction() {
        for seed in 0..20 {
            let mut tracker: Tracker<u32> =
                Tracker::with_heading(TrackerConfig::default(), Heading::Learn);
            let out = still_scenes(&mut tracker, 300, seed);
            assert!(
                tracker.take_direction_news().is_none(),
                "seed {seed}: a direction learnt from still scenes"
            );
            assert_eq!(tracker.heading(), Heading::Learn);
            for piece in &out {
                let fused = piece.fused.expect("valid");
                assert!(
                    fused[Length] >= fused[Width],
                    "seed {seed}: the longer side is the length: {fused:?}"
                );
            }
        }
    }

    #[test]
    fn a_belt_still_teaches_its_direction_fast_and_slow() {
        // 2.1 m/s at 30 fps (70 mm a frame, within the 80 mm gate that a first step, not yet
        // predicted, must meet) and 30 mm/s (1 mm a frame, the centre scattering by a few
        // tenths): both steady, both learnt along +y.
        for (step, scatter) in [(70.0, 0.3), (1.0, 0.3)] {
            let mut tracker: Tracker<u32> =
                Tracker::with_heading(TrackerConfig::default(), Heading::Learn);
            let mut frame_id = 0u64;
            let frames = if step > 50.0 { 6 } else { 60 };
            for piece in 0..3u32 {
                for k in 0..frames {
                    let wobble = if k % 2 == 0 { scatter } else { -scatter };
                    let at = [wobble, -200.0 + step * f64::from(k) - wobble];
                    let m = seen_at(at, 160.0, 120.0, 0.0);
                    tracker.push(frame_id, frame_id * 33_333, &m, || piece);
                    frame_id += 1;
                }
                for _ in 0..3 {
                    tracker.push(frame_id, frame_id * 33_333, &frame(&[], None), || piece);
                    frame_id += 1;
                }
            }
            let news = tracker.take_direction_news().expect("learnt");
            assert!(
                news.learnt && (news.observed[1] - 1.0).abs() < 1e-3,
                "{news:?}"
            );
        }
    }

    #[test]
    fn samples_turn_to_the_side_nearer_a_direction() {
        let s = Sample {
            frame_id: 0,
            timestamp_us: 0,
            values_mm: PerMeasurand::from_fn(|m| [160.0, 120.0, 26.0][m.index()]),
            quality: 900,
            flags: 0,
            yaw_deg: 10.0,
        };
        let kept = along_direction(s, [1.0, 0.0]);
        assert_eq!((kept.values_mm[Length], kept.yaw_deg), (160.0, 10.0));
        let turned = along_direction(s, [0.0, 1.0]);
        assert_eq!(
            (turned.values_mm[Length], turned.values_mm[Width]),
            (120.0, 160.0)
        );
        assert!((turned.yaw_deg - 100.0).abs() < 1e-9, "{}", turned.yaw_deg);
        let back = along_direction(s, [0.0, -1.0]);
        assert!((back.yaw_deg + 80.0).abs() < 1e-9, "{}", back.yaw_deg);
    }

    fn profile(base: f64, station: f64, skive: f64, measured: bool) -> ProfileMeasurement {
        use crate::measure::profile::{EndValue, StationValue};
        let end = EndValue {
            angle_deg: skive,
            angle_measured: measured,
            ramp: measured,
            foot_mm: 0.0,
            top_mm: 0.0,
        };
        ProfileMeasurement {
            base_width_mm: base,
            cap_width_mm: base - 80.0,
            area_mm2: base * 12.0,
            max_thickness_mm: station + 0.5,
            stations: vec![StationValue {
                offset_mm: 0.0,
                thickness_mm: station,
                deviation_mm: Some(station - 16.0),
                samples: 10,
            }],
            rms_to_nominal_mm: Some(0.1),
            profile_mm: vec![[0.0, station]],
            ends: [end, end],
            length_base_mm: 300.0,
            volume_cm3: base,
            belt_local_mm: [0.0, 0.2],
            yaw_deg: 0.0,
            leading_foot_mm: [0.0; 2],
            trailing_foot_mm: [0.0; 2],
        }
    }

    /// The median per value: one frame's wild fit (a wing lost, an end in shadow) moves
    /// nothing; the drawn curve is the frame nearest the fused base width; an end counts as
    /// measured when most frames measured it.
    #[test]
    fn profiles_fuse_by_their_median_per_value() {
        let frames = [
            profile(220.0, 16.1, 25.0, true),
            profile(221.0, 16.3, 26.0, true),
            profile(150.0, 9.0, 60.0, false),
            profile(219.5, 16.2, 24.0, false),
            profile(220.5, 16.0, 25.5, true),
        ];
        let fused = fuse_profiles(&frames).expect("fused");
        assert_eq!(fused.frames, 5);
        assert_eq!(fused.base_width_mm, 220.0);
        assert_eq!(fused.stations, vec![(0.0, 16.1, Some(16.1 - 16.0))]);
        assert_eq!(fused.skive_deg, [25.5, 25.5]);
        assert_eq!(fused.skive_measured, [true, true]);
        assert_eq!(fused.profile_mm, vec![[0.0, 16.1]]);
        assert!(fuse_profiles(&[]).is_none());
    }
}
