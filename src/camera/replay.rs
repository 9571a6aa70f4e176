//! The replay backend: a recorded session as a [`FrameSource`]. At its recorded pace (a slow
//! worker then drops frames, as with a camera) or as fast as the worker takes them; looping
//! keeps frame numbers and timestamps increasing. A recording that cannot be read, or a pass
//! that yields no readable frame, is reported ([`SourceState::Unreadable`]) and retried after a
//! backoff that doubles up to [`MAX_BACKOFF`], with one log line per attempt, rather than ending
//! the daemon or spinning. A timestamp gap longer than [`MAX_PACING_WAIT`] is replayed after
//! that wait (and logged), so a recording paused for days does not stall the replay.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use tokio_util::sync::CancellationToken;

use super::{FrameSource, Next, SourceState, SourceStatus};
use crate::recording::{IndexEntries, Recording};

/// How a replay is paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Pace {
    /// At the recorded timestamps; a slow worker makes frames drop, as with a camera.
    #[default]
    Recorded,
    /// As fast as the worker takes frames; none is dropped.
    Fast,
}

/// The longest wait for a frame's recorded time; a longer gap is cut to this.
pub const MAX_PACING_WAIT: Duration = Duration::from_secs(1);
/// The longest wait before trying an unreadable recording again.
pub const MAX_BACKOFF: Duration = Duration::from_secs(30);
/// The first wait before trying an unreadable recording again.
const FIRST_BACKOFF: Duration = Duration::from_secs(1);

/// A recording being replayed.
pub struct ReplaySource {
    /// The recording directory.
    dir: PathBuf,
    /// Pacing.
    pace: Pace,
    /// Start again at the end.
    repeat: bool,
    /// When replay began, moved on by every gap cut short; recorded timestamps are due
    /// relative to it.
    started: Instant,
    /// The open recording and the rows still to read.
    open: Option<(Recording, IndexEntries)>,
    /// Added to frame numbers and timestamps on each loop.
    offsets: (u64, u64),
    /// The last frame's number and timestamp after offsets.
    last: (u64, u64),
    /// The state now.
    status: SourceStatus,
    /// Whether the end was reached without looping.
    ended: bool,
    /// Frames read and frames skipped as damaged in the pass under way.
    pass: PassCounts,
    /// The wait before the next attempt after an unreadable pass or recording.
    backoff: Duration,
}

/// What one pass over the recording gave.
#[derive(Debug, Clone, Copy, Default)]
struct PassCounts {
    read: u64,
    damaged: u64,
}

impl ReplaySource {
    /// A source over the recording in `dir`.
    pub fn new(dir: &Path, pace: Pace, repeat: bool) -> Self {
        Self {
            dir: dir.to_owned(),
            pace,
            repeat,
            started: Instant::now(),
            open: None,
            offsets: (0, 0),
            last: (0, 0),
            status: SourceStatus {
                state: SourceState::Streaming,
            },
            ended: false,
            pass: PassCounts::default(),
            backoff: FIRST_BACKOFF,
        }
    }

    /// Reports the recording unreadable and waits out the backoff, which then doubles.
    fn back_off(&mut self, stop: &CancellationToken, why: &str) -> Next {
        tracing::error!(
            recording = %self.dir.display(),
            retry_in_s = self.backoff.as_secs(),
            "replay has no readable frame: {why}"
        );
        self.status = SourceStatus {
            state: SourceState::Unreadable,
        };
        let wait = self.backoff;
        self.backoff = (self.backoff * 2).min(MAX_BACKOFF);
        sleep_unless(stop, wait);
        Next::Idle
    }

    /// The end of a pass: stop, back off when it gave no frame, or loop.
    fn pass_ended(&mut self, stop: &CancellationToken) -> Next {
        self.open = None;
        let pass = std::mem::take(&mut self.pass);
        if pass.damaged > 0 {
            tracing::warn!(
                damaged = pass.damaged,
                read = pass.read,
                "replay skipped damaged frames in this pass"
            );
        }
        if !self.repeat {
            tracing::info!("replay reached the end of the recording");
            self.status = SourceStatus {
                state: SourceState::Ended,
            };
            self.ended = true;
            return Next::End;
        }
        self.offsets = (self.last.0 + 1, self.last.1 + 100_000);
        if pass.read == 0 {
            let why = format!("a whole pass gave {} damaged frames", pass.damaged);
            return self.back_off(stop, &why);
        }
        Next::Idle
    }

    /// Waits until the frame stamped `timestamp_us` is due, at most [`MAX_PACING_WAIT`]; a
    /// longer gap moves the replay's clock on. True when stopping.
    fn pace(&mut self, stop: &CancellationToken, timestamp_us: u64) -> bool {
        let due = self.started + Duration::from_micros(timestamp_us);
        let Some(mut wait) = due.checked_duration_since(Instant::now()) else {
            return false;
        };
        if wait > MAX_PACING_WAIT {
            tracing::warn!(
                gap_s = wait.as_secs_f64(),
                frame = self.last.0,
                "the recording has a timestamp gap: replaying on after {} s",
                MAX_PACING_WAIT.as_secs()
            );
            self.started -= wait - MAX_PACING_WAIT;
            wait = MAX_PACING_WAIT;
        }
        sleep_unless(stop, wait)
    }
}

/// Sleeps up to `total`, waking early when asked to stop; true when stopping.
pub(crate) fn sleep_unless(stop: &CancellationToken, total: Duration) -> bool {
    let end = Instant::now() + total;
    while Instant::now() < end {
        if stop.is_cancelled() {
            return true;
        }
        std::thread::sleep((end - Instant::now()).min(Duration::from_millis(20)));
    }
    stop.is_cancelled()
}

impl FrameSource for ReplaySource {
    fn next(&mut self, stop: &CancellationToken) -> Next {
        if self.ended {
            return Next::End;
        }
        if self.open.is_none() {
            // Opening can fail (a disk unmounted, a file replaced): report it, wait, retry.
            match Recording::open(&self.dir)
                .and_then(|recording| recording.entries().map(|entries| (recording, entries)))
            {
                Ok(open) => self.open = Some(open),
                Err(err) => return self.back_off(stop, &err.to_string()),
            }
        }
        let Some((recording, entries)) = self.open.as_mut() else {
            return Next::Idle;
        };
        let Some(entry) = entries.next() else {
            return self.pass_ended(stop);
        };
        let frame = match entry.and_then(|entry| recording.load(entry)) {
            Ok(frame) => frame,
            Err(err) => {
                // One line per pass at warn (the pass summary), the others at debug.
                if self.pass.damaged == 0 {
                    tracing::warn!(error = %err, "replay skips a damaged frame");
                } else {
                    tracing::debug!(error = %err, "replay skips a damaged frame");
                }
                self.pass.damaged += 1;
                return Next::Idle;
            }
        };
        let (index, timestamp_us) = (frame.depth.index(), frame.depth.timestamp_us());
        let depth = frame
            .depth
            .with_time(index + self.offsets.0, timestamp_us + self.offsets.1);
        self.last = (depth.index(), depth.timestamp_us());
        if self.pace == Pace::Recorded && self.pace(stop, depth.timestamp_us()) {
            return Next::Idle;
        }
        self.pass.read += 1;
        self.backoff = FIRST_BACKOFF;
        self.status = SourceStatus {
            state: SourceState::Streaming,
        };
        Next::Frame(Box::new(depth), frame.color.map(Box::new))
    }

    fn status(&self) -> SourceStatus {
        self.status
    }

    fn lossless(&self) -> bool {
        self.pace == Pace::Fast
    }

    fn describe(&self) -> String {
        format!("replay of {}", self.dir.display())
    }
}
