//! What every handler and the feed read: the settings, the daemon's state lent to the server,
//! the results and the metrics ([`Shared`]), and where the frame latencies were last collected.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use prometheus_client::registry::Registry;

use super::background::Background;
use super::cache::Pictures;
use super::live::{LineSnapshot, LiveState};
use super::metrics::Metrics;
use super::picture::LastPicture;
use super::results::Results;
use super::{WebSettings, WebState};
use crate::line::SharedLine;

/// What every handler reads.
pub(super) struct Shared {
    pub settings: WebSettings,
    pub line: SharedLine,
    pub results: Results,
    pub metrics: Metrics,
    pub registry: Registry,
    pub frame_latencies_us: Arc<Mutex<VecDeque<u32>>>,
    pub frames_measured: Arc<dyn Fn() -> u64 + Send + Sync>,
    pub picture: Option<Arc<dyn LastPicture>>,
    /// The pictures as last drawn.
    pub pictures: Pictures,
    frames: Mutex<FrameLatencies>,
    pub background: Background,
}

impl Shared {
    /// What the handlers read, from the settings and the daemon's state.
    pub fn new<P>(settings: &WebSettings, state: &WebState<P>) -> Self {
        Self {
            settings: settings.clone(),
            line: state.line.clone(),
            results: Results::new(settings.store.clone(), settings.shift),
            metrics: state.metrics.clone(),
            registry: state.metrics.registry(state.line.clone()),
            frame_latencies_us: state.frame_latencies_us.clone(),
            frames_measured: state.frames_measured.clone(),
            picture: state.picture.clone(),
            pictures: Pictures::default(),
            frames: Default::default(),
            background: Background::start(),
        }
    }

    /// Observes the frame latencies pushed since the last call (the feed's timer and each
    /// scrape call it, so a scrape is never behind).
    pub fn collect_frame_latencies(&self) {
        let mut frames = self.frames.lock().unwrap_or_else(|p| p.into_inner());
        frames.collect(self);
    }

    /// The live state now.
    pub fn live(&self) -> LiveState {
        let snapshot = LineSnapshot::take(&self.line);
        let shift = self.results.shift_summary(snapshot.status.active_recipe_id);
        LiveState::of(
            snapshot,
            self.settings.master.as_ref(),
            (self.metrics.mqtt_backlog(), self.metrics.mqtt_connected()),
            shift,
        )
    }
}

/// Where the last collection stopped.
#[derive(Default)]
struct FrameLatencies {
    /// Frames measured at the last collection.
    counted: u64,
}

impl FrameLatencies {
    /// Observes the latencies pushed since the last call. The worker counts a frame measured
    /// just before it pushes its latency, so a collection between the two takes the previous
    /// frame's value in its place: the count is exact, one value may be a neighbour's.
    fn collect(&mut self, shared: &Shared) {
        let ring = shared
            .frame_latencies_us
            .lock()
            .unwrap_or_else(|p| p.into_inner());
        let measured = (shared.frames_measured)();
        let new = usize::try_from(measured.saturating_sub(self.counted)).unwrap_or(usize::MAX);
        self.counted = measured;
        for &us in ring.iter().skip(ring.len().saturating_sub(new)) {
            shared.metrics.observe_frame_latency_us(us);
        }
    }
}
