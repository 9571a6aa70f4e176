//! The measurement thread: takes frames from the queue, hands them to the [`Inspector`], and
//! does what the line needs around it: stamps acquisition and publication times, turns each
//! piece result into the PLC's [`PieceReport`], publishes it, raises the drift alarm, logs and
//! broadcasts.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tokio::sync::{broadcast, watch};

use crate::belt::DriftReading;
use crate::inspect::{Inspector, PieceResult};
use crate::plc::map::{PieceReport, Published};
use crate::plc::server::SharedMap;
use crate::verdict::DimensionVerdict;

use super::PublishedPiece;
use super::acquisition::{Acquired, utc_us};
use super::queue::{FrameQueue, Pop};

/// Frames whose acquisition stamps are kept, to find the frame a piece's result rests on.
const CAPTURED_KEPT: usize = 512;
/// Frame latencies kept for [`super::Daemon::frame_latencies_us`].
const LATENCIES_KEPT: usize = 10_000;

/// What the worker shares with the daemon and its other tasks.
pub(super) struct Links {
    /// The register map.
    pub shared: SharedMap,
    pub results: broadcast::Sender<PublishedPiece>,
    /// Frames measured.
    pub measured: Arc<AtomicU64>,
    /// Acquisition to measurement done, µs, of recent frames.
    pub frame_latency_us: Arc<Mutex<VecDeque<u32>>>,
}

/// Starts the measurement thread. It ends when the queue closes, returning the number of
/// pieces published; after `max_pieces` it asks for a stop.
pub(super) fn spawn(
    inspector: Inspector,
    links: Links,
    queue: Arc<FrameQueue<Acquired>>,
    max_pieces: Option<u64>,
    stop_requested: watch::Sender<bool>,
) -> Result<std::thread::JoinHandle<u64>, super::DaemonError> {
    std::thread::Builder::new()
        .name("measure".into())
        .spawn(move || {
            let mut worker = Worker {
                inspector,
                links,
                captured: Default::default(),
                published: 0,
            };
            worker.run(&queue, max_pieces, &stop_requested)
        })
        .map_err(|source| super::DaemonError::Thread {
            what: "measure",
            cause: source,
        })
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
}

impl Worker {
    fn run(
        &mut self,
        queue: &FrameQueue<Acquired>,
        max: Option<u64>,
        stop_requested: &watch::Sender<bool>,
    ) -> u64 {
        loop {
            match queue.pop_timeout(Duration::from_millis(200)) {
                Pop::Item(frame) => self.frame(frame),
                Pop::Timeout => continue,
                Pop::Closed => break,
            }
            if max.is_some_and(|max| self.published >= max) {
                let _ = stop_requested.send(true);
            }
        }
        for piece in self.inspector.flush() {
            self.publish(piece);
        }
        self.published
    }

    fn frame(&mut self, frame: Acquired) {
        if !self.links.shared.with(|m| m.measure_enabled()) {
            return;
        }
        let measurement = self.inspector.measure(&frame.depth);
        self.links.measured.fetch_add(1, Ordering::SeqCst);
        // Stamped here so that the latency is acquisition to measurement, as documented.
        self.stamp(&frame);
        if let Some(reading) = self.inspector.watch_drift(&frame.depth) {
            self.drift_checked(frame.depth.index(), &reading);
        }
        let shared = &self.links.shared;
        let finished = self.inspector.follow(&frame.depth, &measurement, || {
            shared.with(|map| map.piece_boundary(true))
        });
        for piece in finished {
            self.publish(piece);
        }
        if !self.inspector.busy() {
            self.links.shared.with(|map| {
                map.piece_boundary(false);
            });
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

    fn publish(&mut self, result: PieceResult) {
        let (at, utc) = self
            .captured
            .iter()
            .find(|(id, _, _)| *id == result.piece.frame_id)
            .map_or((Instant::now(), utc_us()), |(_, at, utc)| (*at, *utc));
        let latency_ms = at.elapsed().as_millis().min(u128::from(u16::MAX)) as u16;
        let report = piece_report(&result, utc, latency_ms);
        let busy = self.inspector.busy();
        let (published, overflowed) = self.links.shared.with(|map| {
            let dropped_before = map.results_dropped();
            let p = map.publish(report);
            if !busy {
                map.piece_done();
            }
            (p, map.results_dropped() != dropped_before)
        });
        if overflowed {
            tracing::warn!(
                piece = published.piece_no,
                "results FIFO full: the oldest unacknowledged result was dropped (status b6)"
            );
        }
        self.published += 1;
        log_piece(&published, &result);
        let after_last_frame_ms = self
            .captured
            .iter()
            .find(|(id, _, _)| *id == result.piece.last_frame)
            .map_or(0.0, |(_, at, _)| at.elapsed().as_secs_f64() * 1e3);
        let _ = self.links.results.send(PublishedPiece {
            published,
            dimensions: result.piece.fused,
            samples: result.piece.samples.len(),
            after_last_frame_ms,
        });
    }
}

/// The PLC's view of a piece result: `utc_us` of the frame it rests on, `latency_ms` from that
/// frame's acquisition to now.
fn piece_report(result: &PieceResult, utc_us: u64, latency_ms: u16) -> PieceReport {
    let piece = &result.piece;
    let verdict = result.verdict;
    let dim = |v: Option<&DimensionVerdict>| v.copied().unwrap_or_default();
    PieceReport {
        pass: result.passes(),
        valid: piece.fused.is_some(),
        length: dim(verdict.as_ref().map(|v| &v.length)),
        width: dim(verdict.as_ref().map(|v| &v.width)),
        thickness: dim(verdict.as_ref().map(|v| &v.thickness)),
        overall_grade: verdict.map_or(0, |v| u16::from(v.overall_grade)),
        quality: piece.quality,
        quality_flags: piece.flags,
        recipe_id: result.recipe_id(),
        timestamp_us: utc_us,
        frame_id: piece.frame_id as u32,
        latency_ms,
    }
}

fn log_piece(published: &Published, result: &PieceResult) {
    let report = &published.report;
    match result.piece.fused {
        Some([l, w, t]) => tracing::info!(
            piece = published.piece_no,
            seq = published.seq,
            "piece {}: {l:.2} × {w:.2} × {t:.2} mm {} (grades {}/{}/{}, quality {}, {} frames)",
            published.piece_no,
            if report.pass { "PASS" } else { "FAIL" },
            report.length.grade,
            report.width.grade,
            report.thickness.grade,
            report.quality,
            result.piece.samples.len()
        ),
        None => tracing::warn!(
            piece = published.piece_no,
            seq = published.seq,
            "piece {}: not measured whole (partly out of view) FAIL",
            published.piece_no
        ),
    }
}
