//! The results queue: sequence numbers that wrap and skip 0, piece numbers, the FIFO of
//! unacknowledged results (buffered mode) and the idempotent acknowledge. Which mode is in
//! force is the line's control state, held by [`super::state::Line`] and passed in here.

use std::collections::VecDeque;

use super::result::{PieceReport, Published};

/// Results waiting for the PLC and the numbering of the next one.
#[derive(Debug, Clone)]
pub(super) struct ResultQueue {
    /// Unacknowledged results, oldest (shown) first.
    pub(super) fifo: VecDeque<Published>,
    /// What is shown when the FIFO is empty, or the newest in latest mode.
    pub(super) last: Option<Published>,
    /// The next `result_seq`.
    pub(super) next_seq: u16,
    /// Pieces since counters were cleared.
    pub(super) piece_no: u32,
}

impl ResultQueue {
    /// Empty, numbering from 1.
    pub(super) fn new() -> Self {
        Self {
            fifo: VecDeque::new(),
            last: None,
            next_seq: 1,
            piece_no: 0,
        }
    }

    /// Numbers `report` as the next result, tagged `piece_tag`, without changing anything:
    /// the same call gives the same numbers until [`Self::show`] takes them.
    pub(super) fn prepare(&self, report: PieceReport, piece_tag: u32) -> Published {
        Published {
            seq: self.next_seq,
            piece_no: self.piece_no.wrapping_add(1),
            piece_tag,
            report,
        }
    }

    /// Makes `published` the newest result and continues the numbering after it; in buffered
    /// mode it also joins the FIFO, dropping the oldest when `depth` is reached. Returns the
    /// dropped one.
    pub(super) fn show(
        &mut self,
        published: Published,
        buffered: bool,
        depth: usize,
    ) -> Option<Published> {
        self.next_seq = seq_after(published.seq);
        self.piece_no = published.piece_no;
        let mut dropped = None;
        if buffered {
            if self.fifo.len() >= depth.max(1) {
                dropped = self.fifo.pop_front();
            }
            self.fifo.push_back(published);
        }
        self.last = Some(published);
        dropped
    }

    /// The result shown now.
    pub(super) fn shown(&self, buffered: bool) -> Option<&Published> {
        if buffered {
            self.fifo.front().or(self.last.as_ref())
        } else {
            self.last.as_ref()
        }
    }

    /// Unacknowledged results (always none in latest mode).
    pub(super) fn waiting(&self, buffered: bool) -> usize {
        if buffered { self.fifo.len() } else { 0 }
    }

    /// The PLC consumed `seq`: the shown result leaves the FIFO if it is that one, so a
    /// repeated or stale acknowledge changes nothing. Returns whether one left.
    pub(super) fn acknowledge(&mut self, seq: u16, buffered: bool) -> bool {
        if buffered && self.fifo.front().is_some_and(|p| p.seq == seq) {
            self.fifo.pop_front();
            true
        } else {
            false
        }
    }

    /// The handshake mode changed: leaving buffered mode shows the newest result, entering it
    /// starts an empty FIFO.
    pub(super) fn mode_changed(&mut self) {
        self.fifo.clear();
    }
}

/// The `result_seq` after `seq`: 1…65535, wrapping to 1 (0 is never used, so a PLC's "last
/// consumed" of 0 means none).
pub(super) fn seq_after(seq: u16) -> u16 {
    if seq == u16::MAX { 1 } else { seq + 1 }
}
