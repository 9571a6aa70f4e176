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
use crate::measure::plane::Plane;
use crate::measure::{Detail, Measurement, Measurer};
use crate::track::{Piece, Tracker, TrackerConfig};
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
    /// Its fused dimensions judged against the recipe.
    pub verdict: Option<Verdict>,
}

impl PieceResult {
    fn judge(piece: Piece<Option<Recipe>>) -> Self {
        let dims = piece.fused;
        let verdict = piece.context.as_ref().map(|r| {
            judge_piece(
                r,
                dims.map(|d| d[0]),
                dims.map(|d| d[1]),
                dims.map(|d| d[2]),
            )
        });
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

/// A frame judged on its own (as `measure` reports frames): `None` when it holds no valid
/// measurement.
pub fn frame_verdict(measurement: &Measurement, recipe: &Recipe) -> Option<Verdict> {
    let m = measurement;
    m.valid
        .then(|| judge_piece(recipe, m.length_mm, m.width_mm, m.thickness_mm))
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
}

impl Inspector {
    /// An inspector with no piece in view.
    pub fn new(measurer: Measurer, tracker: TrackerConfig, drift: Option<DriftWatch>) -> Self {
        Self {
            measurer,
            tracker: Tracker::new(tracker),
            drift,
            measured: 0,
        }
    }

    /// Measures one frame. The caller then asks for the drift reading and follows the pieces
    /// ([`Inspector::watch_drift`], [`Inspector::follow`]), so that it can stamp the
    /// measurement's time before the rest.
    pub fn measure(&mut self, depth: &DepthFrame) -> Measurement {
        self.measured += 1;
        self.measurer.measure(depth)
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
        self.tracker
            .push(
                depth.index(),
                depth.timestamp_us(),
                measurement,
                recipe_for_new_piece,
            )
            .into_iter()
            .map(PieceResult::judge)
            .collect()
    }

    /// Ends every piece in flight (shutdown, or the end of a recording) and judges them.
    pub fn flush(&mut self) -> Vec<PieceResult> {
        self.tracker
            .flush()
            .into_iter()
            .map(PieceResult::judge)
            .collect()
    }

    /// Whether a piece is being followed.
    pub fn busy(&self) -> bool {
        self.tracker.busy()
    }
}
