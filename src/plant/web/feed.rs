//! Follows the daemon while the server runs: every published piece into the results and the
//! verdict-latency histogram, and every frame's latency into the frame-latency histogram
//! (taken from the daemon's ring of recent latencies twice a second).

use std::sync::Arc;
use std::time::Duration;

use tokio::sync::broadcast::{self, error::RecvError};
use tokio_util::sync::CancellationToken;

use super::PieceSeen;
use super::shared::Shared;

/// How often the frame latencies are collected; the daemon's ring holds 10 000, minutes of
/// frames.
const FRAME_LATENCY_EVERY: Duration = Duration::from_millis(500);

/// Runs until `shutdown`.
pub(super) async fn follow<P: Clone + Send + 'static>(
    shared: Arc<Shared>,
    mut pieces: broadcast::Receiver<P>,
    view: fn(&P) -> PieceSeen,
    shutdown: CancellationToken,
) {
    let seeding = shared.clone();
    let seeded_up_to = tokio::task::spawn_blocking(move || seeding.results.seed_shift())
        .await
        .unwrap_or(0);
    let mut tick = tokio::time::interval(FRAME_LATENCY_EVERY);
    let mut open = true;
    loop {
        tokio::select! {
            () = shutdown.cancelled() => break,
            _ = tick.tick() => shared.collect_frame_latencies(),
            received = pieces.recv(), if open => match received {
                Ok(piece) => {
                    let seen = view(&piece);
                    // Rows read from the store at the start are counted already.
                    if seen.record.id == 0 || seen.record.id > seeded_up_to {
                        shared.metrics.observe_verdict_latency_ms(seen.verdict_latency_ms);
                        shared.results.add(seen.record);
                    }
                }
                Err(RecvError::Lagged(missed)) => tracing::warn!(
                    missed,
                    "status page: fell behind the results broadcast; the shift misses these pieces"
                ),
                Err(RecvError::Closed) => open = false,
            },
        }
    }
    shared.collect_frame_latencies();
}
