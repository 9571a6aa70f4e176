//! Progress bars for the commands that run for seconds, drawn on stderr and only when stderr
//! is a terminal: tests, CI and pipes capture no progress output. The library never draws;
//! it reports its loop through a callback that these bars fill.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A bar that wipes itself from the terminal when dropped, on success or on an early error.
pub(crate) struct Progress(ProgressBar);

impl std::ops::Deref for Progress {
    type Target = ProgressBar;

    fn deref(&self) -> &ProgressBar {
        &self.0
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.0.finish_and_clear();
    }
}

/// A bar of `total` steps labelled `what`; indicatif hides it when stderr is not a terminal.
pub(crate) fn bar(total: u64, what: &str) -> Progress {
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    let style = ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} ({eta} left)")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    bar.set_style(style);
    bar.set_message(what.to_owned());
    Progress(bar)
}

/// A bar over a recording's frames (its index rows counted without decoding images). The rows
/// are counted only for a bar that will be drawn: counting reads and checks the whole index.
pub(crate) fn frames_bar(recording: &crate::recording::Recording, what: &str) -> Progress {
    let total = if std::io::stderr().is_terminal() {
        recording
            .entries()
            .map_or(0, |entries| entries.count() as u64)
    } else {
        0
    };
    bar(total, what)
}
