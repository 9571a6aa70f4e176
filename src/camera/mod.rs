//! Acquisition: where frames come from. Every backend is a [`FrameSource`] the daemon's
//! acquisition thread drains into the bounded channel:
//!
//! - [`replay::ReplaySource`]: a recorded session, at its recorded pace or as fast as taken.
//! - [`live::LiveSource`]: a camera through a [`live::Connector`], with stall detection and
//!   reconnection; [`openni`] is the OpenNI2 connector (the only `unsafe` here).
//! - [`uvc`], [`pairing`]: the Astra Pro's UVC colour camera, matched to depth by timestamp.

pub mod live;
mod mode;
pub mod openni;
pub mod pairing;
pub mod recorder;
pub mod replay;
pub mod uvc;

use tokio_util::sync::CancellationToken;

pub use mode::{ASTRA_HFOV_DEG, Mode};

use crate::frame::{ColorFrame, DepthFrame};

/// What a source gave on one call.
#[derive(Debug)]
pub enum Next {
    /// A frame, numbered and timestamped in increasing order, with its colour when paired.
    Frame(Box<DepthFrame>, Option<Box<ColorFrame>>),
    /// Nothing this time (waiting, stalled, reconnecting); [`FrameSource::status`] says why.
    Idle,
    /// The source is finished for good (a replay without looping).
    End,
}

/// What a source is doing, in its own terms (the PLC side maps it to its camera registers).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SourceState {
    /// A live camera that has not been opened yet.
    Starting,
    /// Open (or reopened), but no frame has come since.
    WaitingForFrames,
    /// Frames arrive. A replay counts as streaming from the start: it has no camera to open.
    Streaming,
    /// The camera was lost; it is reopened after a backoff.
    Lost {
        /// Why.
        reason: LossReason,
    },
    /// A finite source (a replay without looping, an `.oni` file) reached its end.
    Ended,
    /// The recording being replayed cannot be read; it is retried every second.
    Unreadable,
}

/// Why a live camera was lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LossReason {
    /// Opening it failed or a read returned an error (unplugged, driver error).
    Failed,
    /// No frame came for the stall time.
    Stalled,
}

/// The state a source reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SourceStatus {
    /// What the source is doing.
    pub state: SourceState,
}

/// A backend the acquisition thread reads frames from.
pub trait FrameSource {
    /// The next frame, blocking for at most a few hundred milliseconds (a second at most) so
    /// that a cancelled `stop` is seen.
    fn next(&mut self, stop: &CancellationToken) -> Next;
    /// The source's state now.
    fn status(&self) -> SourceStatus;
    /// True when frames must never be dropped (a replay as fast as the worker takes them):
    /// the acquisition then waits for room in the channel instead of dropping the oldest.
    fn lossless(&self) -> bool {
        false
    }
    /// What it is, for logs.
    fn describe(&self) -> String;
}
