//! The page's one background thread: store reads and PNG encoding run here, one at a time,
//! never on the runtime's threads. One long-lived thread rather than tokio's blocking pool:
//! however many requests come, the page holds one core at most (the PLC and the worker keep
//! the other), and its allocations stay in one malloc arena, so a flood of picture requests
//! leaves the resident size where one request put it (the blocking pool's many threads each
//! kept an arena: 61 → 142 MiB under 8 clients asking for pictures, issue 26).

use std::time::Duration;

use tokio::sync::{mpsc, oneshot};

type Job = Box<dyn FnOnce() + Send>;

/// Jobs that may wait for the thread; one more waits for a place up to [`PLACE_WAIT`].
const QUEUED_JOBS: usize = 8;
/// Longest wait for a place in the queue before the request is refused.
const PLACE_WAIT: Duration = Duration::from_secs(5);

/// Why a job did not run to its end.
#[derive(Debug, thiserror::Error)]
pub enum BackgroundError {
    #[error("the page's background work is full")]
    Busy,
    #[error("the page's background job failed (it panicked)")]
    Failed,
}

/// The handle to the thread; the thread ends when the last handle is dropped.
#[derive(Debug)]
pub struct Background {
    jobs: mpsc::Sender<Job>,
}

impl Background {
    /// Starts the thread. If the system refuses one, the error is logged and every job is
    /// refused as [`BackgroundError::Busy`]: the page answers 503 to what needs the thread and
    /// goes on serving the rest.
    pub fn start() -> Self {
        let (jobs, mut queue) = mpsc::channel::<Job>(QUEUED_JOBS);
        let started = std::thread::Builder::new()
            .name("page-background".to_owned())
            .spawn(move || {
                while let Some(job) = queue.blocking_recv() {
                    // A panicking job loses its answer (the request gets 500), not the thread.
                    let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(job));
                }
            });
        if let Err(err) = started {
            tracing::error!(
                error = %err,
                "status page: no background thread; pictures and history answer 503"
            );
        }
        Self { jobs }
    }

    /// Runs `work` on the thread and waits for its answer.
    pub async fn run<T: Send + 'static>(
        &self,
        work: impl FnOnce() -> T + Send + 'static,
    ) -> Result<T, BackgroundError> {
        let (answer, answered) = oneshot::channel();
        let job: Job = Box::new(move || {
            let _ = answer.send(work());
        });
        self.jobs
            .send_timeout(job, PLACE_WAIT)
            .await
            .map_err(|_| BackgroundError::Busy)?;
        answered.await.map_err(|_| BackgroundError::Failed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn jobs_run_in_order_on_one_thread_and_a_panic_costs_only_its_answer() {
        let background = Background::start();
        let first = background
            .run(|| std::thread::current().id())
            .await
            .expect("a job runs");
        assert!(matches!(
            background.run(|| -> u8 { panic!("a bad job") }).await,
            Err(BackgroundError::Failed)
        ));
        let second = background
            .run(|| std::thread::current().id())
            .await
            .expect("a job runs");
        assert_eq!(first, second);
        assert_ne!(first, std::thread::current().id());
    }
}
