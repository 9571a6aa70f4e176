//! Supervision of the daemon's threads: every task's end is observed. A panic in acquisition
//! or the worker is caught at the thread's top, logged with its message, sets the error
//! [`ErrorCode::WorkerStopped`] (device state failure follows from it), marks the task dead
//! for the watchdog and asks the daemon to stop with [`StopReason::Failed`], so that `run` ends
//! non-zero and systemd restarts it. The reasons to stop are collected here, first one kept
//! (a failure overrides a clean reason).

use std::sync::Arc;

use tokio::sync::watch;

use crate::line::{ErrorCode, SharedLine};

use super::DaemonError;
use super::health::Health;

/// Why the daemon stops by itself.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StopReason {
    /// `--max-pieces` pieces were published.
    MaxPieces,
    /// The frame source finished (a replay with `loop = false`, an `.oni` file).
    SourceEnded,
    /// A task panicked or failed: the process must end non-zero.
    Failed {
        /// Which task.
        task: &'static str,
        /// Its panic or error message.
        message: String,
    },
}

/// Where tasks ask the daemon to stop.
#[derive(Debug, Clone)]
pub(super) struct Stopper(pub Arc<watch::Sender<Option<StopReason>>>);

impl Stopper {
    /// Records `reason` unless one is already there; a failure replaces a clean reason.
    pub fn request(&self, reason: StopReason) {
        self.0.send_if_modified(|current| {
            let replace = match current {
                None => true,
                Some(StopReason::Failed { .. }) => false,
                Some(_) => matches!(reason, StopReason::Failed { .. }),
            };
            if replace {
                *current = Some(reason);
            }
            replace
        });
    }

    /// The reason recorded, if any.
    pub fn reason(&self) -> Option<StopReason> {
        self.0.borrow().clone()
    }
}

/// What a supervised thread shares with its supervisor.
#[derive(Clone)]
pub(super) struct Supervision {
    pub stopper: Stopper,
    pub health: Arc<Health>,
    pub shared: SharedLine,
}

/// Starts `body` on a thread named `task`; a panic there is turned into a failure (see the
/// module doc) and the handle then yields `None`.
pub(super) fn spawn<T: Send + 'static>(
    task: &'static str,
    supervision: Supervision,
    body: impl FnOnce() -> T + Send + 'static,
) -> Result<std::thread::JoinHandle<Option<T>>, DaemonError> {
    std::thread::Builder::new()
        .name(task.into())
        .spawn(
            move || match std::panic::catch_unwind(std::panic::AssertUnwindSafe(body)) {
                Ok(value) => Some(value),
                Err(payload) => {
                    fail(&supervision, task, panic_message(payload.as_ref()));
                    None
                }
            },
        )
        .map_err(|cause| DaemonError::Thread { what: task, cause })
}

/// Records a failed task: log, error code, watchdog, stop request.
pub(super) fn fail(supervision: &Supervision, task: &'static str, message: String) {
    tracing::error!(
        task,
        error = %message,
        "the {task} task failed: error_code {} (worker stopped), the daemon stops",
        ErrorCode::WorkerStopped as u16
    );
    supervision
        .shared
        .with(|m| m.set_error(ErrorCode::WorkerStopped));
    supervision.health.mark_dead(task, &message);
    supervision
        .stopper
        .request(StopReason::Failed { task, message });
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(text) = payload.downcast_ref::<&str>() {
        (*text).to_owned()
    } else if let Some(text) = payload.downcast_ref::<String>() {
        text.clone()
    } else {
        "a panic without a message".to_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_reason_stands_and_a_failure_overrides_a_clean_one() {
        let (tx, _) = watch::channel(None);
        let stopper = Stopper(Arc::new(tx));
        stopper.request(StopReason::SourceEnded);
        stopper.request(StopReason::MaxPieces);
        assert_eq!(stopper.reason(), Some(StopReason::SourceEnded));
        let failed = StopReason::Failed {
            task: "measure",
            message: "boom".into(),
        };
        stopper.request(failed.clone());
        stopper.request(StopReason::Failed {
            task: "acquisition",
            message: "later".into(),
        });
        assert_eq!(stopper.reason(), Some(failed));
    }
}
