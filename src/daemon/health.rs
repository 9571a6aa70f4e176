//! Whether the daemon is alive, as the systemd watchdog needs to know it: every task either
//! makes progress or is legitimately idle. The worker progresses when it takes frames off the
//! channel (measured, skipped because measuring is disabled, or refused); it is idle when no
//! frame waits (camera reconnecting, replay finished). It is stuck when frames wait and it has
//! taken none for `stuck_after`; a task that ended by a panic is dead. Only stuck or dead stops
//! the pings.

use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use tokio_util::sync::CancellationToken;

use super::queue::{Acquired, FrameQueue};

/// Counters and marks the tasks keep for the watchdog.
#[derive(Debug, Default)]
pub(super) struct Health {
    /// Frames the worker took off the channel.
    pub taken: AtomicU64,
    /// Frames measured.
    pub measured: AtomicU64,
    /// The first task that died, and why.
    dead: Mutex<Option<String>>,
}

impl Health {
    /// Marks `task` dead (it panicked or failed).
    pub fn mark_dead(&self, task: &str, message: &str) {
        let mut dead = self.dead.lock().unwrap_or_else(|p| p.into_inner());
        dead.get_or_insert_with(|| format!("{task}: {message}"));
    }

    /// The first dead task and why, if any.
    pub fn dead(&self) -> Option<String> {
        self.dead.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }
}

/// The daemon's state as the watchdog judges it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) enum Verdict {
    /// Making progress or legitimately idle: ping.
    Alive,
    /// Frames wait and the worker has taken none for the stuck time.
    Stuck,
    /// A task died.
    Dead(String),
}

/// Tracks the worker's progress between checks.
pub(super) struct Judge {
    health: Arc<Health>,
    queue: Arc<FrameQueue<Acquired>>,
    stuck_after: Duration,
    last_taken: u64,
    progress_at: Instant,
}

impl Judge {
    /// A judge of `health` and `queue`, starting now.
    pub fn new(
        health: Arc<Health>,
        queue: Arc<FrameQueue<Acquired>>,
        stuck_after: Duration,
    ) -> Self {
        Self {
            health,
            queue,
            stuck_after,
            last_taken: 0,
            progress_at: Instant::now(),
        }
    }

    /// The verdict at `now`.
    pub fn judge(&mut self, now: Instant) -> Verdict {
        if let Some(why) = self.health.dead() {
            return Verdict::Dead(why);
        }
        let taken = self.health.taken.load(Ordering::SeqCst);
        if taken != self.last_taken || self.queue.is_empty() {
            self.last_taken = taken;
            self.progress_at = now;
        }
        if now.duration_since(self.progress_at) > self.stuck_after {
            Verdict::Stuck
        } else {
            Verdict::Alive
        }
    }
}

/// The systemd watchdog task: every half `WATCHDOG_USEC`, pings while the daemon is alive;
/// logs once when it turns stuck or dead (and once when it recovers). Without a watchdog
/// (no `WATCHDOG_USEC` for this process) it returns at once.
pub(super) async fn watchdog(mut judge: Judge, shutdown: CancellationToken) {
    let mut usec = 0;
    if !sd_notify::watchdog_enabled(false, &mut usec) || usec == 0 {
        return;
    }
    let mut tick = tokio::time::interval(Duration::from_micros(usec / 2));
    let mut last = Verdict::Alive;
    loop {
        tokio::select! {
            _ = shutdown.cancelled() => return,
            _ = tick.tick() => {}
        }
        let verdict = judge.judge(Instant::now());
        if verdict == Verdict::Alive {
            let _ = sd_notify::notify(false, &[sd_notify::NotifyState::Watchdog]);
        }
        if verdict != last {
            match &verdict {
                Verdict::Alive => tracing::info!("the pipeline moves again: watchdog pings resume"),
                Verdict::Stuck => tracing::error!(
                    waiting = judge.queue.len(),
                    "the worker has taken no frame while frames wait: watchdog pings stop"
                ),
                Verdict::Dead(why) => {
                    tracing::error!(task = %why, "a task died: watchdog pings stop")
                }
            }
            last = verdict;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame() -> Acquired {
        Acquired {
            depth: crate::frame::DepthFrame::new(2, 2, 1.0, vec![0; 4], 0, 0).expect("frame"),
            at: Instant::now(),
            utc_us: 0,
        }
    }

    #[test]
    fn idle_is_alive_waiting_frames_untaken_are_stuck_and_a_death_is_final() {
        let health = Arc::new(Health::default());
        let queue = Arc::new(FrameQueue::new(4));
        let t0 = Instant::now();
        let mut judge = Judge::new(health.clone(), queue.clone(), Duration::from_secs(5));
        assert_eq!(judge.judge(t0 + Duration::from_secs(60)), Verdict::Alive);
        queue.push_drop_oldest(frame());
        let waiting_since = t0 + Duration::from_secs(61);
        assert_eq!(judge.judge(waiting_since), Verdict::Alive);
        assert_eq!(
            judge.judge(waiting_since + Duration::from_secs(4)),
            Verdict::Alive
        );
        assert_eq!(
            judge.judge(waiting_since + Duration::from_secs(6)),
            Verdict::Stuck
        );
        health.taken.fetch_add(1, Ordering::SeqCst);
        assert_eq!(
            judge.judge(waiting_since + Duration::from_secs(7)),
            Verdict::Alive
        );
        health.mark_dead("measure", "boom");
        health.mark_dead("acquisition", "later");
        assert_eq!(
            judge.judge(waiting_since + Duration::from_secs(8)),
            Verdict::Dead("measure: boom".into())
        );
    }
}
