//! The inspection core: measure + track + judge + drift watch. Depth frames go in; each frame
//! gives its measurement, the pieces that left the view with their verdicts, and, every few
//! frames with a taught belt, a drift reading. The daemon and the offline tool measure frames
//! through the same [`Inspector`], so both give the same measurement for the same frame; the
//! daemon also follows the pieces, `measure` reports frames ([`frame_verdict`]).
//!
//! Pure: no clock of its own (frame numbers and capture times come with the frames; only the
//! pipeline's stage stopwatch reads one), no I/O, no configuration loading, no PLC types. Whoever calls it stamps wall-clock times, publishes and
//! logs.

use nalgebra::Vector3;

use crate::belt::{BeltReference, DriftConfig, DriftReading, check_drift};
use crate::frame::DepthFrame;
use crate::measurand::PerMeasurand;
use crate::measure::plane::Plane;
use crate::measure::{Detail, Flags, Measurement, Measurer, image_direction};
use crate::track::{DirectionNews, Heading, Piece, Tracker, TrackerConfig};
use crate::verdict::{Recipe, Verdict, judge_piece};

/// Belt points the drift watch aligns, at most: enough for ICP to see a tilt, few enough to
/// check within a frame's time.
const DRIFT_POINTS: usize = 3000;

/// Every `DRIFT_POINTS`-th-or-so point, so clouds of any size cost the same to align.
fn downsample(points: Vec<Vector3<f64>>) -> Vec<Vector3<f64>> {
    let stride = (points.len() / DRIFT_POINTS).max(1);
    points.into_iter().step_by(stride).collect()
}

/// The taught belt the current one is compared with, and the limits of the alarm.
#[derive(Debug, Clone)]
pub struct DriftWatch {
    /// The taught belt cloud, downsampled.
    reference: Vec<Vector3<f64>>,
    /// The taught belt plane.
    plane: Plane,
    /// When to raise the alarm, and how often to look.
    limits: DriftConfig,
}

impl DriftWatch {
    /// A watch against a taught belt; `None` when its plane has no normal (a loaded
    /// reference never has one: [`BeltReference::load`] refuses it).
    pub fn new(reference: &BeltReference, limits: DriftConfig) -> Option<Self> {
        Some(Self {
            reference: downsample(reference.points()),
            plane: Plane::from_coefficients(reference.plane)?,
            limits,
        })
    }

    /// Whether the `count`-th measured frame (counted from 1) is one to check.
    fn due(&self, count: u64) -> bool {
        count.is_multiple_of(self.limits.every_frames.max(1))
    }

    /// Aligns the belt this frame shows to the taught one; `None` when no belt is found.
    fn check(&self, measurer: &Measurer, depth: &DepthFrame) -> Option<DriftReading> {
        let (_, points) = measurer.belt_sample(depth)?;
        let current = downsample(points);
        Some(check_drift(
            &current,
            &self.reference,
            &self.plane,
            &self.limits,
        ))
    }
}

/// A piece that has left the view, judged against the recipe in force when it appeared.
#[derive(Debug, Clone, PartialEq)]
pub struct PieceResult {
    /// The tracked piece; its context is that recipe (`None`: no recipe, no verdict).
    pub piece: Piece<Option<Recipe>>,
    /// Its fused values judged against the recipe.
    pub verdict: Option<Verdict>,
}

impl PieceResult {
    fn judge(piece: Piece<Option<Recipe>>) -> Self {
        let fused = piece.fused;
        let values_mm = PerMeasurand::from_fn(|m| fused.map(|f| f[m]));
        let verdict = piece.context.as_ref().map(|r| judge_piece(r, values_mm));
        Self { piece, verdict }
    }

    /// The recipe's number, 0 without one.
    pub fn recipe_id(&self) -> u16 {
        self.piece.context.as_ref().map_or(0, |r| r.id)
    }

    /// Measured whole and within the recipe.
    pub fn passes(&self) -> bool {
        self.verdict.is_some_and(|v| v.pass)
    }
}

/// How far a configured running direction may be off the pieces' observed motion before it is
/// reported, degrees.
pub const MAX_DIRECTION_ERROR_DEG: f64 = 15.0;

/// What the first pieces' motion said about the running direction, in image terms, for the
/// log and the PLC's diagnostics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirectionReport {
    /// The belt's observed running direction as an image direction `[dx, dy]` (unit): what
    /// `running_direction` would be configured to.
    pub observed: [f64; 2],
    /// The configured direction it was checked against; `None` when it was learnt (`"auto"`),
    /// and is measured along from now on.
    pub configured: Option<[f64; 2]>,
    /// The angle between the observed motion and the configured direction on the belt,
    /// degrees (0–180); 0 when learnt.
    pub off_by_deg: f64,
    /// Pieces it rests on.
    pub pieces: usize,
}

impl DirectionReport {
    /// A configured direction more than [`MAX_DIRECTION_ERROR_DEG`] off the observed motion.
    pub fn disagrees(&self) -> bool {
        self.configured.is_some() && self.off_by_deg > MAX_DIRECTION_ERROR_DEG
    }
}

/// A frame judged on its own (as `measure` reports frames): `None` when it holds no valid
/// measurement.
pub fn frame_verdict(measurement: &Measurement, recipe: &Recipe) -> Option<Verdict> {
    let m = measurement;
    m.valid.then(|| judge_piece(recipe, m.values_mm()))
}

/// Frames in, measurements and piece results out.
pub struct Inspector {
    /// The per-frame pipeline.
    measurer: Measurer,
    /// Pieces followed along the belt, each with the recipe in force when it appeared.
    tracker: Tracker<Option<Recipe>>,
    /// The drift watch, with a taught belt.
    drift: Option<DriftWatch>,
    /// Frames measured so far; the drift watch runs on every n-th.
    measured: u64,
    /// How pieces are followed, for the survey's own tracker.
    tracker_config: TrackerConfig,
    /// The newest belt plane seen, to turn a direction on the belt into an image direction.
    belt_plane: Option<[f64; 4]>,
    /// What the pieces' motion said, until the caller takes it.
    direction_report: Option<DirectionReport>,
    /// The tracker of [`Inspector::survey`], while one runs.
    survey: Option<Tracker<()>>,
}

impl Inspector {
    /// An inspector with no piece in view.
    /// With `running_direction = "auto"` the tracker learns the belt's direction from the first
    /// pieces and the measurer measures along it from then on; a configured one is checked.
    pub fn new(measurer: Measurer, tracker: TrackerConfig, drift: Option<DriftWatch>) -> Self {
        Self {
            tracker: Tracker::with_heading(tracker, heading_of(&measurer)),
            measurer,
            drift,
            measured: 0,
            tracker_config: tracker,
            belt_plane: None,
            direction_report: None,
            survey: None,
        }
    }

    /// The measurer, for what it was configured with and has learnt.
    pub fn measurer(&self) -> &Measurer {
        &self.measurer
    }

    /// What the first pieces' motion said about the running direction, once: learnt (with
    /// `"auto"`) or the configured one checked. Ask after [`Inspector::follow`].
    pub fn take_direction_report(&mut self) -> Option<DirectionReport> {
        self.direction_report.take()
    }

    /// Follows the pieces of a frame only to learn (or check) the running direction before
    /// measuring: for a recording read twice, so that `measure` measures every frame along the
    /// belt's direction as the line does once it has learnt it. Only the first stages run
    /// ([`Measurer::locate`]). Returns true once the direction is settled; then, or at the
    /// recording's end, call [`Inspector::end_survey`].
    pub fn survey(&mut self, depth: &DepthFrame) -> bool {
        let located = self.measurer.locate(depth);
        self.belt_plane = located.belt_plane.or(self.belt_plane);
        let heading = heading_of(&self.measurer);
        let tracker = self
            .survey
            .get_or_insert_with(|| Tracker::with_heading(self.tracker_config, heading));
        tracker.push(depth.index(), depth.timestamp_us(), &located, || ());
        self.survey_news()
    }

    /// Ends the survey: the pieces still in view count (a recording that ends with one), and
    /// fewer than [`crate::track::DIRECTION_PIECES`] moving pieces settle the direction too
    /// (the line would judge each of them along its own motion); the main tracker then knows
    /// the direction as the survey left it.
    pub fn end_survey(&mut self) {
        let Some(mut tracker) = self.survey.take() else {
            return;
        };
        tracker.flush();
        tracker.settle_direction();
        let settled = tracker.heading() == Heading::Settled;
        if let Some(news) = tracker.take_direction_news() {
            self.hear(news);
        }
        if settled {
            self.tracker = Tracker::with_heading(self.tracker_config, Heading::Settled);
        }
    }

    /// Takes the survey tracker's news; true when the direction is settled.
    fn survey_news(&mut self) -> bool {
        let Some(tracker) = &mut self.survey else {
            return false;
        };
        let news = tracker.take_direction_news();
        let settled = tracker.heading() == Heading::Settled;
        if let Some(news) = news {
            self.hear(news);
        }
        settled
    }

    /// Turns the tracker's news into image terms; a learnt direction is measured along from
    /// the next frame on.
    fn hear(&mut self, news: DirectionNews) {
        let measuring = self.measurer.measuring_direction();
        let observed = self
            .belt_plane
            .and_then(|plane| image_direction(plane, measuring, news.observed))
            .unwrap_or(news.observed);
        let off_by_deg = news.observed[1].atan2(news.observed[0]).to_degrees().abs();
        let configured = (!news.learnt).then_some(measuring);
        if news.learnt {
            self.measurer.learn_running_direction(observed);
        }
        self.direction_report = Some(DirectionReport {
            observed,
            configured,
            off_by_deg: if news.learnt { 0.0 } else { off_by_deg },
            pieces: news.pieces,
        });
    }

    /// Measures one frame. The caller then asks for the drift reading and follows the pieces
    /// ([`Inspector::watch_drift`], [`Inspector::follow`]), so that it can stamp the
    /// measurement's time before the rest.
    pub fn measure(&mut self, depth: &DepthFrame) -> Measurement {
        self.measured += 1;
        self.measurer.measure(depth)
    }

    /// [`Inspector::measure`] with the colour frame taken beside the depth frame (see
    /// [`Measurer::measure_with_colour`]); also what the colour stage did.
    pub fn measure_with_colour(
        &mut self,
        depth: &DepthFrame,
        colour: Option<&crate::measure::colour_edges::ColourView<'_>>,
    ) -> (
        Measurement,
        Option<crate::measure::colour_edges::ColourOutcome>,
    ) {
        self.measured += 1;
        self.measurer.measure_with_colour(depth, colour)
    }

    /// [`Inspector::measure`], keeping every stage's intermediate clouds.
    pub fn measure_detailed(&mut self, depth: &DepthFrame) -> (Measurement, Detail) {
        self.measured += 1;
        self.measurer.measure_detailed(depth)
    }

    /// The belt in the frame just measured against its taught reference, when that frame is
    /// one to check (every `every_frames`-th measured frame with a taught belt).
    pub fn watch_drift(&self, depth: &DepthFrame) -> Option<DriftReading> {
        self.drift
            .as_ref()
            .filter(|watch| watch.due(self.measured))
            .and_then(|watch| watch.check(&self.measurer, depth))
    }

    /// Follows the pieces of the frame just measured; the pieces that left the view with it,
    /// judged, oldest first. `recipe_for_new_piece` is called once for each piece that
    /// appears: the recipe it will be judged against.
    pub fn follow(
        &mut self,
        depth: &DepthFrame,
        measurement: &Measurement,
        recipe_for_new_piece: impl FnMut() -> Option<Recipe>,
    ) -> Vec<PieceResult> {
        self.follow_travel(depth, None, measurement, recipe_for_new_piece)
    }

    /// [`Inspector::follow`] with the belt's travel at the frame's capture time, mm (an
    /// encoder's; `None`: none, the travel of a piece longer than the view is estimated).
    pub fn follow_travel(
        &mut self,
        depth: &DepthFrame,
        belt_mm: Option<f64>,
        measurement: &Measurement,
        recipe_for_new_piece: impl FnMut() -> Option<Recipe>,
    ) -> Vec<PieceResult> {
        self.belt_plane = measurement.belt_plane.or(self.belt_plane);
        let pieces = self.tracker.push_travel(
            depth.index(),
            depth.timestamp_us(),
            belt_mm,
            measurement,
            recipe_for_new_piece,
        );
        if let Some(news) = self.tracker.take_direction_news() {
            self.hear(news);
        }
        pieces.into_iter().map(PieceResult::judge).collect()
    }

    /// Ends every piece in flight (shutdown, or the end of a recording) and judges them.
    pub fn flush(&mut self) -> Vec<PieceResult> {
        let pieces = self.tracker.flush();
        if let Some(news) = self.tracker.take_direction_news() {
            self.hear(news);
        }
        pieces.into_iter().map(PieceResult::judge).collect()
    }

    /// Ends every piece in flight because its frames stopped (the source was lost, or
    /// measuring was switched off): each is judged invalid with [`Flags::INTERRUPTED`] alone,
    /// whatever it had seen, so that its verdict can go out at once and never as a late PASS.
    pub fn interrupt(&mut self) -> Vec<PieceResult> {
        let mut pieces = self.tracker.flush();
        if let Some(news) = self.tracker.take_direction_news() {
            self.hear(news);
        }
        for piece in &mut pieces {
            piece.fused = None;
            piece.quality = 0;
            piece.flags = Flags::INTERRUPTED.bits();
        }
        pieces.into_iter().map(PieceResult::judge).collect()
    }

    /// The piece the frame just followed was a whole sample of: its track number (as the
    /// finished piece's `track`) and recipe. Ask after [`Inspector::follow`].
    pub fn sampled(&self) -> Option<(u64, Option<&Recipe>)> {
        self.tracker
            .sampled()
            .map(|(id, recipe)| (id, recipe.as_ref()))
    }

    /// Whether a piece is being followed.
    pub fn busy(&self) -> bool {
        self.tracker.busy()
    }
}

/// What the tracker knows of the running direction for a measurer: configured, or to learn.
fn heading_of(measurer: &Measurer) -> Heading {
    match measurer.running_direction() {
        Some(_) => Heading::Configured,
        None => Heading::Learn,
    }
}
