//! A warning that repeats (a failed accept while descriptors are exhausted, a refused flood, a
//! full results FIFO with no PLC to empty it) logged at most once per interval with the count
//! since the last line and how many were not logged, so that trouble an outsider can cause at
//! thousands a second, or a line left without its PLC once per piece, cannot fill the journal.
//!
//! A plain interval, not a GCRA limiter (`governor`, used for the status page's request
//! rates): a log line needs "at most one per interval, then the count", which a burst allowance
//! does not give.

use std::fmt::Display;
use std::time::{Duration, Instant};

/// One kind of trouble and when it was last logged.
#[derive(Debug)]
pub struct ThrottledLog {
    what: &'static str,
    every: Duration,
    since_last: u64,
    last: Option<Instant>,
}

impl ThrottledLog {
    /// `what` is logged at most once per `every`.
    pub fn new(what: &'static str, every: Duration) -> Self {
        Self {
            what,
            every,
            since_last: 0,
            last: None,
        }
    }

    /// Counts one occurrence and logs a warning if the first one or the interval has passed:
    /// `count` occurrences since the last line, this one included, `suppressed` of them not
    /// logged. Returns whether it logged.
    pub fn count(&mut self, error: Option<&dyn Display>) -> bool {
        self.since_last += 1;
        if self.last.is_some_and(|at| at.elapsed() < self.every) {
            return false;
        }
        let error = error.map(ToString::to_string);
        tracing::warn!(
            count = self.since_last,
            suppressed = self.since_last - 1,
            error,
            every_s = self.every.as_secs(),
            "{}",
            self.what
        );
        self.since_last = 0;
        self.last = Some(Instant::now());
        true
    }

    /// Logs the occurrences since the last line, if any (all of them suppressed), so that a
    /// stop does not hide them. Returns whether it logged.
    pub fn flush(&mut self) -> bool {
        if self.since_last == 0 {
            return false;
        }
        tracing::warn!(
            count = self.since_last,
            suppressed = self.since_last,
            every_s = self.every.as_secs(),
            "{}",
            self.what
        );
        self.since_last = 0;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn logs_the_first_then_nothing_until_the_interval_has_passed() {
        let mut log = ThrottledLog::new("trouble", Duration::from_millis(50));
        assert!(log.count(None));
        assert!((0..1000).all(|_| !log.count(None)));
        std::thread::sleep(Duration::from_millis(60));
        assert!(log.count(Some(&"again")));
        assert_eq!(log.since_last, 0);
    }

    #[test]
    fn a_flush_logs_only_what_was_suppressed() {
        let mut log = ThrottledLog::new("trouble", Duration::from_secs(60));
        assert!(!log.flush());
        assert!(log.count(None));
        assert!(!log.flush(), "the one occurrence was logged");
        assert!((0..5).all(|_| !log.count(None)));
        assert_eq!(log.since_last, 5);
        assert!(log.flush());
        assert!(!log.flush());
    }
}
