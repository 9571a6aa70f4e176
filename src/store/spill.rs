//! The writes the store could not make yet ([`Spill`]): results (with the row id, seq and
//! commit time they were given) and line events, in the order they came, kept in memory while
//! the file cannot be written (a full disk, an I/O error) and written in one transaction, in
//! that order, by the next write that succeeds. Bounded: past [`Spill::new`]'s cap the oldest
//! go, and what went is counted ([`Lost`]) so that the store can record it once it writes again.

use std::collections::VecDeque;

use super::StoredResult;
use crate::line::LineEvent;

/// Results kept at most while the store cannot write, by default (about 4 MiB).
pub const DEFAULT_ROWS: usize = 4096;
/// Events kept at most per result kept (acknowledgements and control writes keep coming while
/// the disk is full; past this the oldest events go, which a restart shows as a result shown
/// again, never as one lost).
const EVENTS_PER_ROW: usize = 4;

/// One write to make.
#[derive(Debug, Clone)]
pub(super) enum Pending {
    /// A result, with the row id reserved for it and when it was committed.
    Row {
        id: i64,
        result: Box<StoredResult>,
        committed_us: i64,
    },
    /// The line's events, with when they happened.
    Events { events: Vec<LineEvent>, at_us: i64 },
}

/// Results dropped from a full spill, unrecorded yet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lost {
    /// How many.
    pub rows: u64,
    /// The first and last row id dropped (the ids between were reserved for them).
    pub row_ids: (i64, i64),
    /// The first and last seq dropped.
    pub seqs: (u16, u16),
}

impl Lost {
    fn add(&mut self, id: i64, seq: u16) {
        self.rows += 1;
        self.row_ids.1 = id;
        self.seqs.1 = seq;
    }
}

/// The pending writes, oldest first.
#[derive(Debug)]
pub(super) struct Spill {
    queue: VecDeque<Pending>,
    rows: usize,
    events: usize,
    cap: usize,
    /// Dropped since the last successful write.
    pub lost: Option<Lost>,
    /// Events dropped since the last successful write.
    pub events_lost: u64,
}

impl Spill {
    /// A spill holding at most `cap` results (at least one).
    pub fn new(cap: usize) -> Self {
        Self {
            queue: VecDeque::new(),
            rows: 0,
            events: 0,
            cap: cap.max(1),
            lost: None,
            events_lost: 0,
        }
    }

    /// Results waiting.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Nothing waits and nothing was lost.
    pub fn is_clear(&self) -> bool {
        self.queue.is_empty() && self.lost.is_none() && self.events_lost == 0
    }

    /// The writes, oldest first.
    pub fn iter(&self) -> impl DoubleEndedIterator<Item = &Pending> {
        self.queue.iter()
    }

    /// Adds a write at the end; returns the results this dropped from the front (0 or 1).
    pub fn push(&mut self, pending: Pending) -> u64 {
        match &pending {
            Pending::Row { .. } => self.rows += 1,
            Pending::Events { events, .. } => self.events += events.len(),
        }
        self.queue.push_back(pending);
        let mut dropped = 0;
        while self.rows > self.cap || self.events > self.cap * EVENTS_PER_ROW {
            match self.queue.pop_front() {
                Some(Pending::Row { id, result, .. }) => {
                    self.rows -= 1;
                    dropped += 1;
                    let seq = result.published.seq;
                    match &mut self.lost {
                        Some(lost) => lost.add(id, seq),
                        None => {
                            self.lost = Some(Lost {
                                rows: 1,
                                row_ids: (id, id),
                                seqs: (seq, seq),
                            })
                        }
                    }
                }
                Some(Pending::Events { events, .. }) => {
                    self.events -= events.len();
                    self.events_lost += events.len() as u64;
                }
                None => break,
            }
        }
        dropped
    }

    /// Everything was written (and the loss recorded).
    pub fn clear(&mut self) {
        self.queue.clear();
        self.rows = 0;
        self.events = 0;
        self.lost = None;
        self.events_lost = 0;
    }
}
