//! The results handshake of `plc-interface.md`: sequence numbers that wrap and skip 0, piece
//! numbers, the FIFO of unacknowledged results (buffered mode) and the idempotent acknowledge.
//! Which mode is in force is the PLC's control bit, held by the map and passed in here.

use std::collections::VecDeque;

use super::encode::{PieceReport, Published};

/// Results waiting for the PLC and the numbering of the next one.
#[derive(Debug, Clone)]
pub(super) struct ResultQueue {
    /// Unacknowledged results, oldest (shown) first.
    pub(super) fifo: VecDeque<Published>,
    /// What the block shows when the FIFO is empty, or the newest in latest mode.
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

    /// Numbers `report` as the next result, tagged `piece_tag`, and makes it the newest; in
    /// buffered mode it also joins the FIFO, dropping the oldest when `depth` is reached.
    /// Returns it and whether one was dropped.
    pub(super) fn publish(
        &mut self,
        report: PieceReport,
        piece_tag: u32,
        buffered: bool,
        depth: usize,
    ) -> (Published, bool) {
        let published = Published {
            seq: self.next_seq,
            piece_no: self.piece_no.wrapping_add(1),
            piece_tag,
            report,
        };
        self.next_seq = if self.next_seq == u16::MAX {
            1
        } else {
            self.next_seq + 1
        };
        self.piece_no = published.piece_no;
        let mut dropped = false;
        if buffered {
            if self.fifo.len() >= depth.max(1) {
                self.fifo.pop_front();
                dropped = true;
            }
            self.fifo.push_back(published);
        }
        self.last = Some(published);
        (published, dropped)
    }

    /// The result the block shows now.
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
    /// repeated or stale acknowledge changes nothing.
    pub(super) fn acknowledge(&mut self, seq: u16, buffered: bool) {
        if buffered && self.fifo.front().is_some_and(|p| p.seq == seq) {
            self.fifo.pop_front();
        }
    }

    /// The handshake mode changed: leaving buffered mode shows the newest result, entering it
    /// starts an empty FIFO.
    pub(super) fn mode_changed(&mut self) {
        self.fifo.clear();
    }
}
