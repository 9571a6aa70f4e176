//! The daemon's file-descriptor budget: the status page and the Modbus server may each hold up
//! to their connection caps, and what is left must still open the store, the recording's
//! frames or the camera, the evidence files and the broker's socket. Checked once at start,
//! so that a cap the process limit cannot honour is a start error naming both rather than a
//! PLC that is refused under a flood (issue 26).

use rustix::process::{Resource, Rlimit, getrlimit, setrlimit};

/// Descriptors kept for everything but the two servers' connections: the store and its WAL
/// and journal, frame files, the camera's device nodes, evidence, MQTT, the log and the
/// runtime's own (epoll, eventfds, the page's thread). A replaying daemon with store and
/// page holds 19 to 23 when idle (`/proc/PID/fd`); this leaves five times that.
pub const RESERVE: u64 = 128;

/// What the connection caps need and what the process may open.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Budget {
    /// Both servers' caps and [`RESERVE`].
    pub needed: u64,
    /// The soft limit in force after [`ensure`] (`None`: unlimited).
    pub limit: Option<u64>,
    /// The soft limit was raised towards the hard one to make room.
    pub raised_from: Option<u64>,
}

#[derive(Debug, thiserror::Error)]
#[error(
    "plc.max_connections ({plc}) and http.max_connections ({http}) need {needed} file \
     descriptors with {RESERVE} kept for files, but the process may open only {limit} \
     (hard limit {hard}): lower the caps or raise LimitNOFILE"
)]
/// A budget the process limit cannot meet.
pub struct BudgetError {
    plc: usize,
    http: usize,
    needed: u64,
    limit: u64,
    hard: String,
}

/// Checks that `plc` and `http` connections and [`RESERVE`] fit under `RLIMIT_NOFILE`,
/// raising the soft limit (never beyond the hard one) where they do not.
pub fn ensure(plc: usize, http: usize) -> Result<Budget, BudgetError> {
    let needed = (plc as u64)
        .saturating_add(http as u64)
        .saturating_add(RESERVE);
    let now = getrlimit(Resource::Nofile);
    let Some(current) = now.current else {
        return Ok(Budget {
            needed,
            limit: None,
            raised_from: None,
        });
    };
    if current >= needed {
        return Ok(Budget {
            needed,
            limit: Some(current),
            raised_from: None,
        });
    }
    let target = now.maximum.map_or(needed, |hard| hard.min(needed));
    let raised = target > current
        && setrlimit(
            Resource::Nofile,
            Rlimit {
                current: Some(target),
                maximum: now.maximum,
            },
        )
        .is_ok();
    let limit = if raised { target } else { current };
    if limit < needed {
        return Err(BudgetError {
            plc,
            http,
            needed,
            limit,
            hard: now
                .maximum
                .map_or_else(|| "unlimited".to_owned(), |hard| hard.to_string()),
        });
    }
    Ok(Budget {
        needed,
        limit: Some(limit),
        raised_from: raised.then_some(current),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_budget_counts_both_caps_and_the_reserve() {
        let budget = ensure(16, 64).expect("a test process may open 208 files");
        assert_eq!(budget.needed, 16 + 64 + RESERVE);
        assert!(budget.limit.is_none_or(|limit| limit >= budget.needed));
    }

    #[test]
    fn a_budget_over_the_hard_limit_is_an_error_naming_both_keys() {
        let Some(hard) = getrlimit(Resource::Nofile).maximum else {
            return; // unlimited: nothing is over it
        };
        let over = usize::try_from(hard).unwrap_or(usize::MAX - 1);
        let err = ensure(over, 1).expect_err("more than the hard limit");
        let message = err.to_string();
        assert!(message.contains("plc.max_connections"), "{message}");
        assert!(message.contains("http.max_connections (1)"), "{message}");
        assert!(message.contains("LimitNOFILE"), "{message}");
    }
}
