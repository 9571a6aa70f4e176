//! The replay backend: a recorded session as a [`FrameSource`]. At its recorded pace (a slow
//! worker then drops frames, as with a camera) or as fast as the worker takes them; looping
//! keeps frame numbers and timestamps increasing; a recording that cannot be read is reported
//! and retried every second rather than ending the daemon.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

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

/// A recording being replayed.
pub struct ReplaySource {
    /// The recording directory.
    dir: PathBuf,
    /// Pacing.
    pace: Pace,
    /// Start again at the end.
    repeat: bool,
    /// When replay began; recorded timestamps are due relative to it.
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
        }
    }
}

/// Sleeps up to `total`, waking early when asked to stop; true when stopping.
pub(crate) fn sleep_unless(stop: &AtomicBool, total: Duration) -> bool {
    let end = Instant::now() + total;
    while Instant::now() < end {
        if stop.load(Ordering::SeqCst) {
            return true;
        }
        std::thread::sleep((end - Instant::now()).min(Duration::from_millis(20)));
    }
    stop.load(Ordering::SeqCst)
}

impl FrameSource for ReplaySource {
    fn next(&mut self, stop: &AtomicBool) -> Next {
        if self.ended {
            return Next::End;
        }
        if self.open.is_none() {
            // Opening can fail (a disk unmounted, a file replaced): report it, wait, retry.
            match Recording::open(&self.dir)
                .and_then(|recording| recording.entries().map(|entries| (recording, entries)))
            {
                Ok(open) => self.open = Some(open),
                Err(err) => {
                    tracing::error!(error = %err, "replay cannot read its recording");
                    self.status = SourceStatus {
                        state: SourceState::Unreadable,
                    };
                    sleep_unless(stop, Duration::from_secs(1));
                    return Next::Idle;
                }
            }
        }
        let Some((recording, entries)) = self.open.as_mut() else {
            return Next::Idle;
        };
        let Some(entry) = entries.next() else {
            self.open = None;
            if !self.repeat {
                tracing::info!("replay reached the end of the recording");
                self.status = SourceStatus {
                    state: SourceState::Ended,
                };
                self.ended = true;
                return Next::End;
            }
            self.offsets = (self.last.0 + 1, self.last.1 + 100_000);
            return Next::Idle;
        };
        let frame = match entry.and_then(|entry| recording.load(entry)) {
            Ok(frame) => frame,
            Err(err) => {
                tracing::warn!(error = %err, "replay skips a damaged frame");
                return Next::Idle;
            }
        };
        let (index, timestamp_us) = (frame.depth.index(), frame.depth.timestamp_us());
        let depth = frame
            .depth
            .with_time(index + self.offsets.0, timestamp_us + self.offsets.1);
        self.last = (depth.index(), depth.timestamp_us());
        if self.pace == Pace::Recorded {
            let due = self.started + Duration::from_micros(depth.timestamp_us());
            if let Some(wait) = due.checked_duration_since(Instant::now())
                && sleep_unless(stop, wait)
            {
                return Next::Idle;
            }
        }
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
