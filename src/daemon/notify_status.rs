//! The daemon's one-line state for systemd (`STATUS=` over sd_notify), which `systemctl status
//! treadgauge` prints under the unit: the device state, measuring or not, pieces and failures,
//! the last verdict, the error in force and the results the full FIFO dropped. Sent only when
//! it changes, checked every [`EVERY`]; nothing is sent outside systemd (no `NOTIFY_SOCKET`).

use std::time::Duration;

use tokio_util::sync::CancellationToken;

use crate::line::{ErrorCode, LineStatus, Published, SharedLine};

/// How often the state is looked at.
pub(super) const EVERY: Duration = Duration::from_secs(2);

/// The status line for `status` with `last` the result shown to the PLC, e.g.
/// `ok, measuring; 12 pieces, 1 failed; last #12 PASS; error none`.
pub(super) fn status_text(status: &LineStatus, last: Option<&Published>) -> String {
    let measuring = if status.measure_enabled {
        "measuring"
    } else {
        "not measuring (PLC HR 2 b1 off)"
    };
    let mut text = format!(
        "{}, {measuring}; {} pieces, {} failed",
        status.device_state.name(),
        status.pieces_total,
        status.pieces_failed
    );
    match last {
        Some(last) => {
            let verdict = match (last.report.valid, last.report.pass) {
                (false, _) => "INVALID",
                (true, true) => "PASS",
                (true, false) => "FAIL",
            };
            text.push_str(&format!("; last #{} {verdict}", last.piece_no));
        }
        None => text.push_str("; no piece yet"),
    }
    text.push_str(&format!("; error {}", status.error.name()));
    if status.error != ErrorCode::None {
        text.push_str(&format!(" (IR 102 = {})", status.error as u16));
    }
    if status.results_dropped > 0 {
        text.push_str(&format!(
            "; {} results dropped, FIFO full (no PLC acknowledging?)",
            status.results_dropped
        ));
    }
    text
}

/// Sends the status line whenever it changes, until `shutdown`; returns at once outside
/// systemd.
pub(super) async fn report(shared: SharedLine, shutdown: CancellationToken) {
    if std::env::var_os("NOTIFY_SOCKET").is_none() {
        return;
    }
    let mut tick = tokio::time::interval(EVERY);
    let mut sent = String::new();
    loop {
        tokio::select! {
            _ = shutdown.cancelled() => return,
            _ = tick.tick() => {}
        }
        let now = shared.now_ms();
        let text = shared.with(|line| status_text(&line.status(now), line.shown()));
        if text != sent {
            let _ = sd_notify::notify(false, &[sd_notify::NotifyState::Status(&text)]);
            sent = text;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::line::{Line, LineSettings, PieceReport};

    fn line() -> Line {
        Line::new(
            LineSettings {
                fifo_depth: 2,
                read_only: false,
                plc_heartbeat_timeout_ms: 2000,
                buffered: true,
                replay: true,
                version: [0, 1, 0],
            },
            Some(crate::verdict::Recipe::nominal(150.0, 37.0, 26.0)),
            0,
        )
    }

    #[test]
    fn before_the_first_piece() {
        let line = line();
        assert_eq!(
            status_text(&line.status(0), line.shown()),
            "ok, measuring; 0 pieces, 0 failed; no piece yet; error none"
        );
    }

    #[test]
    fn pieces_the_last_verdict_and_a_full_fifo() {
        let mut line = line();
        let pass = PieceReport {
            valid: true,
            pass: true,
            ..Default::default()
        };
        let fail = PieceReport {
            valid: true,
            pass: false,
            ..Default::default()
        };
        line.publish(pass);
        line.publish(fail);
        line.publish(pass);
        let text = status_text(&line.status(0), line.shown());
        assert!(
            text.starts_with("ok, measuring; 3 pieces, 1 failed; last #"),
            "{text}"
        );
        assert!(text.contains("; error none; 1 results dropped"), "{text}");
        // The FIFO shows its oldest result first: the PLC has acknowledged nothing.
        let shown = line.shown().expect("a result is shown");
        assert!(
            text.contains(&format!("last #{} ", shown.piece_no)),
            "{text}"
        );
    }

    #[test]
    fn an_invalid_piece_and_an_error_in_force() {
        let mut line = line();
        line.publish(PieceReport::default());
        line.set_error(ErrorCode::NoFrames);
        let text = status_text(&line.status(0), line.shown());
        assert!(text.contains("last #1 INVALID"), "{text}");
        assert!(text.contains("error no_frames (IR 102 = 2)"), "{text}");
        assert!(text.starts_with("failure, "), "{text}");
    }
}
