//! The measurement thread: takes frames from the queue, hands them to the [`Inspector`], and
//! does what the line needs around it: stamps acquisition and publication times, turns each
//! piece result into the line's [`PieceReport`], publishes it, raises the drift alarm, logs and
//! broadcasts.

use std::collections::VecDeque;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tokio::sync::broadcast;

use crate::belt::DriftReading;
use crate::inspect::{Inspector, PieceResult};
use crate::line::{PieceReport, Published, SharedLine};
use crate::measurand::{Measurand, PerMeasurand};
use crate::measure::Measurement;
use crate::store::{Provenance, ResultRecord, StoredResult};
use crate::throttled_log::ThrottledLog;
use crate::verdict::MeasurandVerdict;

use super::health::Health;
use super::kept::FrameRing;
use super::profiled::{self, ProfileFrames};
use super::queue::{Acquired, FrameQueue, Pop, utc_us};
use super::supervise::{StopReason, Stopper, Supervision};
use super::view::PieceView;
use super::{InjectedFault, PublishedPiece};

/// Frames whose acquisition stamps are kept, to find the frame a piece's result rests on.
const CAPTURED_KEPT: usize = 512;
/// Frame latencies kept for [`super::Daemon::frame_latencies_us`].
const LATENCIES_KEPT: usize = 10_000;
/// Of the frames refused for overrunning the budget, one in this many is logged.
const REFUSALS_LOGGED_EVERY: u64 = 100;

/// What the worker shares with the daemon and its other tasks.
pub(super) struct Links {
    /// The line state.
    pub shared: SharedLine,
    pub results: broadcast::Sender<PublishedPiece>,
    /// Frames taken and measured, for the watchdog.
    pub health: Arc<Health>,
    /// Acquisition to measurement done, µs, of recent frames.
    pub frame_latency_us: Arc<Mutex<VecDeque<u32>>>,
    /// The result store, where one is configured.
    pub journal: Option<super::journal::StoreJournal>,
    /// This start's run id (the store's, or a fresh one without a store).
    pub run_id: Arc<str>,
    /// The master and calibration in force, stored with every result.
    pub provenance: Provenance,
    /// Where each published piece's view goes: the daemon's last one, the evidence writer.
    pub views: super::evidence::Views,
}

/// What the worker is told beyond its links.
#[derive(Debug, Clone, Copy)]
pub(super) struct WorkerSettings {
    /// Stop after publishing this many pieces.
    pub max_pieces: Option<u64>,
    /// A frame measured for longer than this is refused.
    pub frame_budget: Duration,
    /// A fault for the tests of supervision and watchdog.
    pub inject_fault: Option<InjectedFault>,
    /// The tracker's `lost_frames`: how long a piece seen last in part waits for its verdict.
    pub lost_frames: u32,
}

/// Starts the supervised measurement thread. It ends when the queue closes, after publishing
/// the pieces still in flight, and returns the number of pieces published; after
/// `max_pieces` it asks for a stop and measures no more.
pub(super) fn spawn(
    inspector: Inspector,
    links: Links,
    queue: Arc<FrameQueue<Acquired>>,
    settings: WorkerSettings,
    supervision: Supervision,
) -> Result<std::thread::JoinHandle<Option<u64>>, super::DaemonError> {
    let stopper = supervision.stopper.clone();
    super::supervise::spawn("measure", supervision, move || {
        let mut worker = Worker {
            inspector,
            links,
            captured: captured_window(),
            published: 0,
            refused: 0,
            settings,
            stopper,
            max_logged: false,
            kept: FrameRing::new(settings.lost_frames),
            last_frame_at: None,
            fifo_full: fifo_full_log(),
            profiles: ProfileFrames::default(),
        };
        worker.run(&queue);
        worker.fifo_full.flush();
        worker.published
    })
}

/// The frame latencies the worker keeps, with room for all of them from the start (no growth
/// while measuring).
pub(super) fn latency_window() -> Arc<Mutex<VecDeque<u32>>> {
    Arc::new(Mutex::new(VecDeque::with_capacity(LATENCIES_KEPT + 1)))
}

/// The acquisition stamps the worker keeps, with room for all of them from the start.
fn captured_window() -> VecDeque<(u64, Instant, u64)> {
    VecDeque::with_capacity(CAPTURED_KEPT + 1)
}

/// The measurement thread's state.
struct Worker {
    /// Measurement, tracking, judging and the drift watch.
    inspector: Inspector,
    /// The map, the subscribers, the counters.
    links: Links,
    /// Acquisition times of recent frames (frame number, instant, UTC µs), for latency and UTC
    /// stamps.
    captured: VecDeque<(u64, Instant, u64)>,
    published: u64,
    /// Frames refused for overrunning the budget.
    refused: u64,
    settings: WorkerSettings,
    /// Where `max_pieces` asks for the stop.
    stopper: Stopper,
    /// Whether reaching `max_pieces` was reported.
    max_logged: bool,
    /// The recent frames a verdict may rest on.
    kept: FrameRing,
    /// When the last frame taken was acquired.
    last_frame_at: Option<Instant>,
    /// The results-FIFO-full warning, at most once per [`FIFO_FULL_LOG_EVERY`].
    fifo_full: ThrottledLog,
    /// The cross-sections of the profiled pieces in view, per frame.
    profiles: ProfileFrames,
}

/// How often a results FIFO that keeps overflowing (no PLC acknowledging) is logged: once a
/// minute with the count, instead of once per piece.
pub(super) const FIFO_FULL_LOG_EVERY: Duration = Duration::from_secs(60);

fn fifo_full_log() -> ThrottledLog {
    ThrottledLog::new(
        "results FIFO full: the oldest unacknowledged results were dropped (status b6)",
        FIFO_FULL_LOG_EVERY,
    )
}

/// With pieces in view, a source silent this long is taken as lost: they are published
/// invalid (quality flag `interrupted`) at once rather than judged when frames come back, when
/// a PLC pairing verdicts with pieces in order would give theirs to later pieces. Five frames
/// at 5 fps; frames are polled every [`POLL`], so the verdicts go out within 1.2 s of the last
/// frame.
pub(super) const SOURCE_LOST_AFTER: Duration = Duration::from_millis(1000);
/// How long the worker waits for a frame before it looks at the time again.
const POLL: Duration = Duration::from_millis(200);

impl Worker {
    /// Takes frames until the queue is closed and empty, then publishes the pieces in flight
    /// (not after `max_pieces`: those would go beyond it).
    fn run(&mut self, queue: &FrameQueue<Acquired>) {
        loop {
            match queue.pop_timeout(POLL) {
                Pop::Item(frame) => {
                    self.links.health.taken.fetch_add(1, Ordering::SeqCst);
                    self.last_frame_at = Some(frame.at);
                    if !self.reached_max() {
                        self.frame(frame, queue);
                    }
                }
                Pop::Timeout => self.source_quiet(),
                Pop::Closed => break,
            }
            self.check_max();
        }
        if !self.reached_max() {
            let finished = self.inspector.flush();
            if let Some(report) = self.inspector.take_direction_report() {
                direction_reported(&report, &self.links.shared);
            }
            for piece in finished {
                self.publish(piece, None);
            }
            self.check_max();
        }
    }

    /// No frame within [`POLL`]: pieces in view of a source quiet for [`SOURCE_LOST_AFTER`]
    /// are interrupted.
    fn source_quiet(&mut self) {
        let lost = self
            .last_frame_at
            .is_some_and(|at| at.elapsed() >= SOURCE_LOST_AFTER);
        if lost && self.inspector.busy() {
            self.interrupt("no frame from the source with pieces in view");
        }
    }

    /// Publishes every piece in view now, invalid with the quality flag `interrupted`
    /// ([`Inspector::interrupt`]), and ends the piece boundary (a pending recipe applies).
    fn interrupt(&mut self, why: &'static str) {
        let pieces = self.inspector.interrupt();
        if let Some(report) = self.inspector.take_direction_report() {
            direction_reported(&report, &self.links.shared);
        }
        tracing::warn!(
            pieces = pieces.len(),
            why,
            "pieces in view published invalid at once (quality flag interrupted)"
        );
        for piece in pieces {
            if self.reached_max() {
                break;
            }
            self.publish(piece, None);
            self.check_max();
        }
        self.links.shared.with(|map| {
            map.piece_boundary(false);
        });
    }

    /// Once `max_pieces` are published, asks for the stop (once).
    fn check_max(&mut self) {
        if self.reached_max() && !self.max_logged {
            self.max_logged = true;
            tracing::info!(pieces = self.published, "--max-pieces reached: stopping");
            self.stopper.request(StopReason::MaxPieces);
        }
    }

    fn reached_max(&self) -> bool {
        self.settings
            .max_pieces
            .is_some_and(|max| self.published >= max)
    }

    fn frame(&mut self, frame: Acquired, queue: &FrameQueue<Acquired>) {
        self.injected_fault();
        if !self.links.shared.with(|m| m.measure_enabled()) {
            if self.inspector.busy() {
                self.interrupt("measuring switched off (HR 2 b1) with pieces in view");
            }
            return;
        }
        let started = Instant::now();
        let measurement = self.inspector.measure(&frame.depth);
        if started.elapsed() > self.settings.frame_budget {
            self.refuse(&frame, started.elapsed(), queue);
            return;
        }
        self.measured(frame, measurement);
    }

    /// A frame measured within the budget: stamped, followed, kept, and the pieces it
    /// completes published. Allocates nothing in the steady state unless it publishes.
    fn measured(&mut self, frame: Acquired, measurement: Measurement) {
        self.links.health.measured.fetch_add(1, Ordering::SeqCst);
        // Stamped here so that the latency is acquisition to measurement, as documented.
        self.stamp(&frame);
        if let Some(reading) = self.inspector.watch_drift(&frame.depth) {
            self.drift_checked(frame.depth.index(), &reading);
        }
        let shared = &self.links.shared;
        let finished = self.inspector.follow(&frame.depth, &measurement, || {
            shared.with(|map| map.piece_boundary(true))
        });
        if let Some(report) = self.inspector.take_direction_report() {
            direction_reported(&report, &self.links.shared);
        }
        // Outside the frame budget, which is the slab pipeline's: only a profiled recipe
        // pays for it, on the frames that sample a piece whole.
        self.profiles
            .measure(&self.inspector, &frame.depth, &measurement);
        let completing_frame_at = frame.at;
        self.kept.keep(frame.depth, measurement);
        for piece in finished {
            self.publish(piece, Some(completing_frame_at));
        }
        if !self.inspector.busy() {
            self.links.shared.with(|map| {
                map.piece_boundary(false);
            });
        }
    }

    /// A frame measured past the budget: not given to the tracker (a piece seen only in it is
    /// missed, as with a dropped frame) and counted in `frames_dropped`.
    fn refuse(&mut self, frame: &Acquired, took: Duration, queue: &FrameQueue<Acquired>) {
        queue.count_refused();
        self.links
            .shared
            .with(|m| m.set_frames_dropped(queue.dropped()));
        if self.refused.is_multiple_of(REFUSALS_LOGGED_EVERY) {
            tracing::warn!(
                frame = frame.depth.index(),
                took_ms = took.as_millis() as u64,
                budget_ms = self.settings.frame_budget.as_millis() as u64,
                refused = self.refused + 1,
                "measuring overran the frame budget: frame refused (counted as dropped)"
            );
        }
        self.refused += 1;
    }

    /// The fault a test asked for, after the given number of frames taken.
    fn injected_fault(&self) {
        let taken = self.links.health.taken.load(Ordering::SeqCst);
        match self.settings.inject_fault {
            Some(InjectedFault::WorkerPanicAfter(n)) if taken > n => {
                panic!("injected fault: the worker panics after {n} frames")
            }
            Some(InjectedFault::WorkerStallAfter(n)) if taken > n => {
                tracing::warn!("injected fault: the worker stalls for good after {n} frames");
                loop {
                    std::thread::sleep(Duration::from_secs(3600));
                }
            }
            _ => {}
        }
    }

    /// Records the frame's latency and keeps its acquisition stamps for its piece's result.
    fn stamp(&mut self, frame: &Acquired) {
        {
            let mut latencies = self
                .links
                .frame_latency_us
                .lock()
                .unwrap_or_else(|p| p.into_inner());
            latencies.push_back(frame.at.elapsed().as_micros().min(u128::from(u32::MAX)) as u32);
            if latencies.len() > LATENCIES_KEPT {
                latencies.pop_front();
            }
        }
        self.captured
            .push_back((frame.depth.index(), frame.at, frame.utc_us));
        while self.captured.len() > CAPTURED_KEPT {
            self.captured.pop_front();
        }
    }

    /// Logs a drift check; out of spec, raises the alarm, logged the first time only (it
    /// stands until the belt is taught again).
    fn drift_checked(&self, frame: u64, reading: &DriftReading) {
        tracing::debug!(
            frame,
            angle_deg = reading.angle_deg,
            shift_mm = reading.shift_mm,
            "drift check"
        );
        if !reading.out_of_spec {
            return;
        }
        let first = self.links.shared.with(|m| {
            let first = m.drift_frame().is_none();
            m.raise_drift(frame);
            first
        });
        if first {
            tracing::warn!(
                frame,
                angle_deg = reading.angle_deg,
                shift_mm = reading.shift_mm,
                rmse_mm = reading.rmse_mm,
                "the belt moved against its taught reference: device out of spec until re-taught"
            );
        }
    }

    /// Publishes a piece's verdict; `completed_by` is the acquisition instant of the frame after
    /// which the tracker let it go (`None` at the source's end, when no frame did).
    fn publish(&mut self, result: PieceResult, completed_by: Option<Instant>) {
        let (at, utc) = self
            .captured
            .iter()
            .find(|(id, _, _)| *id == result.piece.frame_id)
            .map_or((Instant::now(), utc_us()), |(_, at, utc)| (*at, *utc));
        let latency_ms = at.elapsed().as_millis().min(u128::from(u16::MAX)) as u16;
        let frames = self.profiles.take(result.piece.track);
        let profiled = result.piece.context.as_ref().and_then(|recipe| {
            let spec = recipe.profile.as_deref()?;
            Some(profiled::judge(
                recipe,
                spec,
                &frames,
                result.piece.fused.is_some(),
            ))
        });
        let report = piece_report(&result, profiled.as_ref(), utc, latency_ms);
        let busy = self.inspector.busy();
        // Numbered under the lock, made durable outside it (an fsync must not stall the PLC's
        // reads), then shown: the PLC never sees a result a restart could lose.
        let (prepared, buffered) = self
            .links
            .shared
            .with(|map| (map.prepare(report), map.buffered()));
        let mut stored = StoredResult::of(prepared, &result, buffered);
        stored.provenance = self.links.provenance.clone();
        // The row id is given even when the store cannot write: the result waits in the
        // store's spill under it.
        let journal = self.links.journal.as_ref();
        let id = journal.map_or(0, |journal| journal.commit(&stored));
        let record = Arc::new(ResultRecord::of(id, &self.links.run_id, &stored));
        let (published, overflowed) = self.links.shared.with(|map| {
            let dropped_before = map.results_dropped();
            if let Some(journal) = journal {
                journal.show_health(map);
            }
            map.show(prepared);
            if !busy {
                map.piece_done();
            }
            (prepared, map.results_dropped() != dropped_before)
        });
        let shown = Instant::now();
        if overflowed {
            // Once per piece while no PLC acknowledges: the warning is rate-limited (with the
            // count), the piece named at debug level.
            tracing::debug!(
                piece = published.piece_no,
                "results FIFO full: the oldest unacknowledged result was dropped"
            );
            self.fifo_full.count(None);
        }
        self.published += 1;
        log_piece(&published, &result);
        let since_ms = |at: Instant| shown.duration_since(at).as_secs_f64() * 1e3;
        let after_last_frame_ms = self
            .captured
            .iter()
            .find(|(id, _, _)| *id == result.piece.last_frame)
            .map_or(0.0, |(_, at, _)| since_ms(*at));
        let _ = self.links.results.send(PublishedPiece {
            published,
            dimensions: result.piece.fused,
            samples: result.piece.samples.len(),
            after_last_frame_ms,
            after_completing_frame_ms: completed_by.map(since_ms),
            record: record.clone(),
        });
        self.hand_out_view(&result, record);
    }

    /// After the verdict is out: the piece's view, with the frame it rests on, becomes the
    /// daemon's last one and goes to the evidence writer (which never blocks this thread). A
    /// piece whose frame is no longer kept has no view.
    fn hand_out_view(&mut self, result: &PieceResult, record: Arc<ResultRecord>) {
        let Some(kept) = self.kept.find(result.piece.frame_id) else {
            tracing::debug!(
                frame = result.piece.frame_id,
                "the frame of the piece's verdict is no longer kept: no view"
            );
            return;
        };
        let view = Arc::new(PieceView::new(
            record,
            kept.frame.clone(),
            kept.measurement.clone(),
            result.verdict,
            self.links.views.measurer.clone(),
        ));
        self.links.views.publish(view);
    }
}

/// What results are measured with: the master (`[measure] master`, with the time it records
/// it was taught) and the calibration (with its file's modification time, the calibration file
/// records none), each as `FILE (taught TIME)`, for the history and the start's log.
pub(super) fn provenance(config: &crate::config::DaemonConfig) -> Provenance {
    let name = |path: &std::path::Path| {
        path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    };
    let master = config
        .measure
        .master
        .as_ref()
        .map(|master| format!("{} (taught {})", name(&master.path), master.taught_utc));
    let calibration = config.measure.calibration.as_ref().map(|path| {
        let modified = std::fs::metadata(path)
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| jiff::Timestamp::try_from(t).ok());
        match modified {
            Some(t) => format!(
                "{} (made {})",
                name(path),
                t.round(jiff::Unit::Second).unwrap_or(t)
            ),
            None => name(path),
        }
    });
    Provenance {
        master,
        calibration,
    }
}

/// Logs what the first pieces' motion said of the running direction; a configured direction
/// off the motion also sets the PLC's diagnostic bit (IR 32 b0).
fn direction_reported(report: &crate::inspect::DirectionReport, shared: &SharedLine) {
    let [dx, dy] = report.observed;
    let observed = format!("[{dx:.3}, {dy:.3}]");
    match report.configured {
        None => tracing::info!(
            pieces = report.pieces,
            running_direction = %observed,
            "running direction learnt from the belt: {observed} (image x right, y down); lengths are taken along it"
        ),
        Some([cx, cy]) if report.disagrees() => {
            shared.with(|m| m.set_running_direction_mismatch(true));
            tracing::warn!(
                pieces = report.pieces,
                off_by_deg = report.off_by_deg,
                "the configured running_direction [{cx}, {cy}] is {:.0}° off the belt's motion {observed}: lengths and widths may be swapped (diagnostics IR 32 b0); set running_direction = \"auto\" or {observed}",
                report.off_by_deg
            );
        }
        Some(_) => tracing::info!(
            pieces = report.pieces,
            off_by_deg = report.off_by_deg,
            "the configured running direction agrees with the belt's motion {observed}"
        ),
    }
}

/// The PLC's view of a piece result: `utc_us` of the frame it rests on, `latency_ms` from that
/// frame's acquisition to now. A profiled piece (`profiled`) is judged on its profile.
fn piece_report(
    result: &PieceResult,
    profiled: Option<&profiled::Judged>,
    utc_us: u64,
    latency_ms: u16,
) -> PieceReport {
    let piece = &result.piece;
    let verdict = match profiled {
        Some(judged) => Some(judged.verdict),
        None => result.verdict,
    };
    let dim = |v: Option<&MeasurandVerdict>| v.copied().unwrap_or_default();
    PieceReport {
        pass: verdict.is_some_and(|v| v.pass),
        valid: match profiled {
            Some(judged) => judged.report.valid,
            None => piece.fused.is_some(),
        },
        measurands: PerMeasurand::from_fn(|m| dim(verdict.as_ref().map(|v| &v.measurands[m]))),
        overall_grade: verdict.map_or(0, |v| u16::from(v.overall_grade)),
        quality: piece.quality,
        quality_flags: piece.flags,
        recipe_id: result.recipe_id(),
        timestamp_us: utc_us,
        frame_id: piece.frame_id as u32,
        latency_ms,
        profile: profiled.map(|judged| judged.report),
    }
}

/// One event per piece, its values as fields (journald and the JSON log keep them as such) and
/// in the message for people.
fn log_piece(published: &Published, result: &PieceResult) {
    let report = &published.report;
    let mm = |d: &MeasurandVerdict| d.value_um.map(|um| f64::from(um) / 1000.0);
    let flags = crate::measure::Flags::from_bits_truncate(report.quality_flags)
        .names()
        .join(",");
    let grades: Vec<String> = report
        .measurands
        .values()
        .map(|d| d.grade.to_string())
        .collect();
    let grades = grades.join("/");
    let frames = result.piece.samples.len();
    macro_rules! piece_event {
        ($level:ident, $($message:tt)+) => {
            tracing::$level!(
                piece = published.piece_no,
                seq = published.seq,
                piece_no = published.piece_no,
                // journald and JSON logs keep one field per measurand (`docs/operations.md`);
                // tracing's field names are fixed at compile time, so a measurand added
                // later gets its field here.
                length_mm = mm(report.verdict(Measurand::Length)),
                width_mm = mm(report.verdict(Measurand::Width)),
                thickness_mm = mm(report.verdict(Measurand::Thickness)),
                pass = report.pass,
                valid = report.valid,
                grades = %grades,
                quality = report.quality,
                flags = %flags,
                frames,
                recipe_id = report.recipe_id,
                $($message)+
            )
        };
    }
    match result.piece.fused {
        Some(fused) => piece_event!(
            info,
            "piece {}: {} mm {} (grades {grades}, quality {}, {frames} frames)",
            published.piece_no,
            fused
                .values()
                .map(|v| format!("{v:.2}"))
                .collect::<Vec<_>>()
                .join(" × "),
            if report.pass { "PASS" } else { "FAIL" },
            report.quality,
        ),
        None => piece_event!(
            warn,
            "piece {}: not measured whole (partly out of view) FAIL",
            published.piece_no
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::DepthFrame;
    use crate::line::{Line, LineSettings};
    use crate::measure::RegionSummary;

    /// Frames between two pieces' arrivals; the belt moves 10 mm a frame, so pieces 150 mm
    /// long arrive 400 mm apart and cross the 600 mm view in 60 frames, two in view at times.
    const ARRIVAL_EVERY: u64 = 40;

    fn worker(measurer: crate::measure::Measurer) -> Worker {
        let intrinsics = crate::camera::Mode::Vga.intrinsics(58.4);
        let line = Line::new(
            LineSettings {
                fifo_depth: 64,
                read_only: false,
                plc_heartbeat_timeout_ms: 2000,
                buffered: false,
                replay: true,
                version: [0, 1, 0],
            },
            Some(crate::verdict::Recipe::nominal(150.0, 37.0, 26.0)),
            0,
        );
        let shared = SharedLine {
            line: Arc::new(Mutex::new(line)),
            epoch: Instant::now(),
            journal: None,
        };
        let detail = crate::daemon::view::DetailMeasurer::new(&intrinsics, Default::default())
            .expect("detail measurer");
        let settings = WorkerSettings {
            max_pieces: None,
            frame_budget: Duration::from_secs(2),
            inject_fault: None,
            lost_frames: 2,
        };
        Worker {
            inspector: Inspector::new(measurer, Default::default(), None),
            links: Links {
                shared,
                results: broadcast::channel(4).0,
                health: Arc::default(),
                frame_latency_us: latency_window(),
                journal: None,
                run_id: "test".into(),
                provenance: Provenance::default(),
                views: super::super::evidence::Views {
                    last: Default::default(),
                    measurer: detail,
                    evidence: None,
                },
            },
            captured: captured_window(),
            published: 0,
            refused: 0,
            settings,
            stopper: Stopper(Arc::new(tokio::sync::watch::channel(None).0)),
            max_logged: false,
            kept: FrameRing::new(settings.lost_frames),
            last_frame_at: None,
            fifo_full: fifo_full_log(),
            profiles: ProfileFrames::default(),
        }
    }

    /// Frame `k` of pieces crossing the view: what the measurer would have said of it.
    fn scene(k: u64, empty: &Measurement) -> (Acquired, Measurement) {
        let regions: Vec<RegionSummary> = (0..=k / ARRIVAL_EVERY)
            .map(|piece| -300.0 + 10.0 * (k - piece * ARRIVAL_EVERY) as f64)
            .filter(|along| *along <= 300.0)
            .map(|along_mm| RegionSummary {
                along_mm,
                across_mm: 0.0,
                whole: along_mm.abs() < 225.0,
                pixels: 5000,
                ends: None,
            })
            .collect();
        let alone = (regions.len() == 1 && regions[0].whole).then(|| regions[0].along_mm);
        let measurement = Measurement {
            valid: alone.is_some(),
            length_mm: alone.map(|_| 150.0),
            width_mm: alone.map(|_| 37.0),
            thickness_mm: alone.map(|_| 26.0),
            center_mm: alone.map(|along| [along, 0.0]),
            quality: 900,
            pieces_in_view: regions.len(),
            regions,
            ..empty.clone()
        };
        let depth = DepthFrame::new(64, 48, 1.0, vec![700; 64 * 48], k, k * 33_333).expect("frame");
        let acquired = Acquired {
            depth,
            at: Instant::now(),
            utc_us: 0,
        };
        (acquired, measurement)
    }

    #[test]
    fn following_a_frame_allocates_nothing_in_the_steady_state_unless_a_piece_comes_or_goes() {
        let intrinsics = crate::camera::Mode::Vga.intrinsics(58.4);
        let mut measurer =
            crate::measure::Measurer::new(&intrinsics, Default::default()).expect("measurer");
        let empty = measurer
            .measure(&DepthFrame::new(640, 480, 1.0, vec![0; 640 * 480], 0, 0).expect("frame"));
        let mut worker = worker(measurer);
        let (mut steady_frames, mut allocations) = (0, 0);
        for k in 0..800 {
            let (frame, measurement) = scene(k, &empty);
            let published = worker.published;
            let info = allocation_counter::measure(|| worker.measured(frame, measurement));
            let piece_came_or_went = k % ARRIVAL_EVERY == 0 || worker.published != published;
            if k >= 400 && !piece_came_or_went {
                steady_frames += 1;
                allocations += info.count_total;
            }
        }
        assert!(worker.published >= 15, "{} pieces", worker.published);
        assert_eq!(
            allocations, 0,
            "{allocations} allocations in {steady_frames} steady frames"
        );
    }

    /// Frames of the scene until a piece is in view; the measurer of the first frame's scene.
    fn worker_with_a_piece_in_view() -> Worker {
        let intrinsics = crate::camera::Mode::Vga.intrinsics(58.4);
        let mut measurer =
            crate::measure::Measurer::new(&intrinsics, Default::default()).expect("measurer");
        let empty = measurer
            .measure(&DepthFrame::new(640, 480, 1.0, vec![0; 640 * 480], 0, 0).expect("frame"));
        let mut worker = worker(measurer);
        let mut k = 0;
        while !(worker.inspector.busy() && worker.published == 0) || k < 5 {
            let (frame, measurement) = scene(k, &empty);
            worker.last_frame_at = Some(frame.at);
            worker.measured(frame, measurement);
            k += 1;
            assert!(k < 200, "a piece comes into view");
        }
        assert_eq!(worker.published, 0, "none has left yet");
        worker
    }

    /// The shown result's validity and quality flags.
    fn shown(worker: &Worker) -> Option<(bool, u16)> {
        worker
            .links
            .shared
            .with(|m| m.shown().map(|p| (p.report.valid, p.report.quality_flags)))
    }

    #[test]
    fn a_quiet_source_publishes_the_piece_in_view_invalid_at_once() {
        let mut worker = worker_with_a_piece_in_view();
        worker.source_quiet();
        assert_eq!(worker.published, 0, "a frame came just now");
        worker.last_frame_at = Instant::now().checked_sub(SOURCE_LOST_AFTER);
        worker.source_quiet();
        assert_eq!(worker.published, 1);
        assert!(!worker.inspector.busy());
        assert_eq!(
            shown(&worker),
            Some((false, crate::measure::Flags::INTERRUPTED.bits()))
        );
        assert!(!worker.links.shared.with(|m| m.status(0).flags.busy));
    }

    #[test]
    fn switching_measuring_off_publishes_the_piece_in_view_as_interrupted() {
        let mut worker = worker_with_a_piece_in_view();
        worker.links.shared.with(|m| {
            m.apply(
                crate::line::LineCommands {
                    control: Some(crate::line::Control {
                        measure_enabled: false,
                        buffered: true,
                    }),
                    ..Default::default()
                },
                0,
            )
        });
        let queue = FrameQueue::new(4);
        let intrinsics = crate::camera::Mode::Vga.intrinsics(58.4);
        let mut measurer =
            crate::measure::Measurer::new(&intrinsics, Default::default()).expect("measurer");
        let empty = measurer
            .measure(&DepthFrame::new(640, 480, 1.0, vec![0; 640 * 480], 0, 0).expect("frame"));
        let (frame, _) = scene(1000, &empty);
        worker.frame(frame, &queue);
        assert_eq!(worker.published, 1);
        assert_eq!(
            shown(&worker),
            Some((false, crate::measure::Flags::INTERRUPTED.bits()))
        );
    }
}
