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

#[cfg(test)]
mod tests {
    use super::*;

    fn numbered(queue: &ResultQueue) -> Published {
        queue.prepare(PieceReport::default(), 7)
    }

    #[test]
    fn seq_wraps_to_one_and_never_uses_zero() {
        assert_eq!(seq_after(1), 2);
        assert_eq!(seq_after(u16::MAX - 1), u16::MAX);
        assert_eq!(seq_after(u16::MAX), 1);
        let mut queue = ResultQueue::new();
        queue.next_seq = u16::MAX;
        let last = numbered(&queue);
        queue.show(last, false, 4);
        assert_eq!(last.seq, u16::MAX);
        assert_eq!(numbered(&queue).seq, 1);
    }

    #[test]
    fn prepare_changes_nothing_until_the_result_is_shown() {
        let mut queue = ResultQueue::new();
        let first = numbered(&queue);
        assert_eq!(numbered(&queue), first, "the same numbers until shown");
        assert_eq!((first.seq, first.piece_no, first.piece_tag), (1, 1, 7));
        assert!(queue.shown(true).is_none());
        queue.show(first, true, 4);
        let second = numbered(&queue);
        assert_eq!((second.seq, second.piece_no), (2, 2));
        assert_eq!(queue.shown(true), Some(&first));
    }

    #[test]
    fn a_full_fifo_drops_its_oldest_and_says_which() {
        let mut queue = ResultQueue::new();
        let mut dropped = Vec::new();
        for _ in 0..5 {
            let p = numbered(&queue);
            dropped.extend(queue.show(p, true, 3));
        }
        assert_eq!(dropped.iter().map(|p| p.seq).collect::<Vec<_>>(), [1, 2]);
        assert_eq!(queue.waiting(true), 3);
        assert_eq!(
            queue.shown(true).map(|p| p.seq),
            Some(3),
            "oldest shown first"
        );
        // Depth 0 holds one, never none.
        let mut one = ResultQueue::new();
        let p = numbered(&one);
        assert!(one.show(p, true, 0).is_none());
        let p = numbered(&one);
        assert_eq!(one.show(p, true, 0).map(|d| d.seq), Some(1));
        assert_eq!(one.waiting(true), 1);
    }

    #[test]
    fn only_the_shown_result_is_acknowledged_and_only_once() {
        let mut queue = ResultQueue::new();
        for _ in 0..3 {
            let p = numbered(&queue);
            queue.show(p, true, 8);
        }
        assert!(!queue.acknowledge(2, true), "not the shown one");
        assert!(queue.acknowledge(1, true));
        assert!(
            !queue.acknowledge(1, true),
            "a repeated acknowledge changes nothing"
        );
        assert_eq!(queue.shown(true).map(|p| p.seq), Some(2));
        assert!(queue.acknowledge(2, true));
        assert!(queue.acknowledge(3, true));
        assert_eq!(queue.waiting(true), 0);
        assert_eq!(
            queue.shown(true).map(|p| p.seq),
            Some(3),
            "an empty FIFO shows the newest"
        );
    }

    #[test]
    fn latest_mode_keeps_no_fifo_and_ignores_acknowledges() {
        let mut queue = ResultQueue::new();
        for _ in 0..3 {
            let p = numbered(&queue);
            assert!(queue.show(p, false, 1).is_none());
        }
        assert_eq!(queue.waiting(false), 0);
        assert_eq!(queue.shown(false).map(|p| p.seq), Some(3));
        assert!(!queue.acknowledge(3, false));
        // Entering buffered mode starts an empty FIFO.
        let p = numbered(&queue);
        queue.show(p, true, 4);
        queue.mode_changed();
        assert_eq!(queue.waiting(true), 0);
        assert_eq!(queue.shown(true).map(|p| p.seq), Some(4));
    }
}
