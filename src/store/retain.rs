//! What retention spares for the outward sinks: retention never prunes a result a configured
//! sink has not delivered (above its `sink_cursors` row), up to the sink's backlog cap. Past
//! the cap, the oldest undelivered results that retention prunes anyway (`keep_days`,
//! `keep_rows`) go: the sink's cursor is moved past them and a row of `losses`
//! (`cause = '<sink>_backlog'`, [`backlog_cause`]) counts them. The cursor of a sink that is no
//! longer configured is stale and holds nothing. Results a sink has read to send (its claim,
//! [`ResultStore::claim_for_sink`]) are never dropped, so a result counted as dropped is never
//! sent. The rule is pure ([`held`], [`SinkHold`],
//! [`prune_floor`], [`dropped`], [`advanced`]); [`ResultStore::prune_batch_for`] applies it to
//! one batch in one transaction.

use rusqlite::{OptionalExtension, params};

use super::{Lost, ResultStore, Retention, StoreError, StoreReader, now_us};

/// A configured (active) sink, as retention sees it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ActiveSink {
    /// Its row of `sink_cursors` (`mqtt`, …).
    pub sink: String,
    /// The most undelivered results retention spares for it; `None`: every one.
    pub max_backlog: Option<u64>,
}

/// Whose undelivered results retention spares.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Sinks {
    /// Every cursor the store holds, without a cap: for a caller that does not know which
    /// sinks are configured, so that nothing a sink may still send is pruned.
    EveryCursor,
    /// These sinks only (none: no sink is configured); any other cursor is stale.
    Active(Vec<ActiveSink>),
}

/// A row of `sink_cursors`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SinkCursor {
    /// The sink.
    pub sink: String,
    /// The newest result it delivered, every older one delivered too.
    pub delivered_id: i64,
}

/// A cursor that holds pruning back, with its sink's cap.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Held {
    /// The sink and its cursor.
    pub cursor: SinkCursor,
    /// Its cap on undelivered results spared; `None`: no cap.
    pub max_backlog: Option<u64>,
}

/// The cursors that hold pruning back and the stale ones (of sinks not configured), in
/// `cursors`' order. An active sink with no cursor holds nothing: when it starts, it starts at
/// the newest result, so nothing older is owed to it.
pub fn held(cursors: &[SinkCursor], sinks: &Sinks) -> (Vec<Held>, Vec<SinkCursor>) {
    let mut held = Vec::new();
    let mut stale = Vec::new();
    for cursor in cursors {
        let active = match sinks {
            Sinks::EveryCursor => Some(None),
            Sinks::Active(active) => active
                .iter()
                .find(|a| a.sink == cursor.sink)
                .map(|a| a.max_backlog),
        };
        match active {
            Some(max_backlog) => held.push(Held {
                cursor: cursor.clone(),
                max_backlog,
            }),
            None => stale.push(cursor.clone()),
        }
    }
    (held, stale)
}

/// One sink's hold on pruning, measured on the store.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SinkHold {
    /// The sink.
    pub sink: String,
    /// Its cursor: results above it are undelivered.
    pub delivered_id: i64,
    /// The newest undelivered result beyond the sink's cap (the cap-plus-first newest above
    /// the cursor); `None` within the cap or without one.
    pub beyond_cap: Option<i64>,
    /// The newest result the sink has read to send: those above the cursor up to it are in
    /// its hands and are never dropped (0: none).
    pub claimed: i64,
}

impl SinkHold {
    /// The newest row id retention may prune for this sink.
    pub fn floor(&self) -> i64 {
        self.beyond_cap
            .map_or(self.delivered_id, |id| id.max(self.delivered_id))
    }

    /// The rows retention must spare below [`Self::floor`] because the sink holds them to
    /// send: `(after, through)`, every id in `after < id <= through`; `None` when none.
    pub fn in_hand(&self) -> Option<(i64, i64)> {
        (self.beyond_cap.is_some() && self.claimed > self.delivered_id)
            .then_some((self.delivered_id, self.claimed))
    }
}

/// The newest row id retention may prune: the lowest floor of `holds`; `None`: no limit.
pub fn prune_floor(holds: &[SinkHold]) -> Option<i64> {
    holds.iter().map(SinkHold::floor).min()
}

/// What one batch pruned before a sink delivered it: past the sink's cap.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SinkDrop {
    /// The sink.
    pub sink: String,
    /// How many, and their row ids and seqs, first and last.
    pub lost: Lost,
    /// The sink's cursor after the drop.
    pub delivered_id: i64,
}

/// The drops of pruning `rows` (row id and seq, oldest first): per hold, the rows above its
/// cursor. `delivered_id` is left at the hold's cursor for [`advanced`] to move.
pub fn dropped(rows: &[(i64, u16)], holds: &[SinkHold]) -> Vec<SinkDrop> {
    holds
        .iter()
        .filter_map(|hold| {
            let mut above = rows.iter().filter(|(id, _)| *id > hold.delivered_id);
            let first = above.next()?;
            let last = above.clone().next_back().unwrap_or(first);
            Some(SinkDrop {
                sink: hold.sink.clone(),
                lost: Lost {
                    rows: 1 + above.count() as u64,
                    row_ids: (first.0, last.0),
                    seqs: (first.1, last.1),
                },
                delivered_id: hold.delivered_id,
            })
        })
        .collect()
}

/// A cursor at `delivered` moved past a drop that ended at row `last_dropped`: as far as the
/// drop went, but not over the oldest undelivered result still stored (`first_left`, the lowest
/// id above `delivered` after the drop), which the sink still sends. Never back.
pub fn advanced(delivered: i64, last_dropped: i64, first_left: Option<i64>) -> i64 {
    first_left
        .map_or(last_dropped, |first| last_dropped.min(first - 1))
        .max(delivered)
}

/// What one batch of pruning removed.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Pruned {
    /// Rows deleted.
    pub rows: usize,
    /// The evidence files those rows linked to (for the caller to delete).
    pub evidence: Vec<String>,
    /// Of those rows, the ones a sink had not delivered (past its backlog cap), per sink.
    pub dropped: Vec<SinkDrop>,
}

/// The `losses` cause of results pruned past `sink`'s backlog cap: `mqtt_backlog`, ….
pub fn backlog_cause(sink: &str) -> String {
    format!("{sink}_backlog")
}

impl StoreReader {
    /// How many results were pruned before `sink` delivered them (past its backlog cap), in
    /// all this store's history.
    pub fn backlog_dropped(&self, sink: &str) -> Result<u64, StoreError> {
        self.conn()
            .query_row(
                "SELECT coalesce(sum(rows), 0) FROM losses WHERE cause = ?1",
                [backlog_cause(sink)],
                |row| row.get::<_, i64>(0),
            )
            .map(|n| n.max(0) as u64)
            .map_err(|cause| StoreError::Sqlite {
                path: self.path().to_owned(),
                cause,
            })
    }
}

impl ResultStore {
    /// [`ResultStore::prune`], with the evidence files of the rows it deleted: every cursor
    /// in `sink_cursors` holds, uncapped ([`ResultStore::prune_batch_for`] names the sinks).
    pub fn prune_batch(&mut self, retention: &Retention) -> Result<Pruned, StoreError> {
        self.prune_batch_for(retention, &Sinks::EveryCursor)
    }

    /// The sink `sink` holds the results up to row `through` to send (read, in flight): until
    /// it says otherwise, retention drops none of them past its backlog cap. Say so before
    /// reading more (with `i64::MAX`: nothing above the cursor may go while the read runs),
    /// then with the newest row read; when the sink lets them go (a connection lost), with its
    /// cursor.
    pub fn claim_for_sink(&mut self, sink: &str, through: i64) {
        self.claims.insert(sink.to_owned(), through);
    }

    /// The delivery cursors the store holds, by sink name.
    pub fn sink_cursors(&self) -> Result<Vec<SinkCursor>, StoreError> {
        let read = || -> rusqlite::Result<Vec<SinkCursor>> {
            let mut stmt = self
                .conn
                .prepare("SELECT sink, delivered_id FROM sink_cursors ORDER BY sink")?;
            stmt.query_map([], |row| {
                Ok(SinkCursor {
                    sink: row.get(0)?,
                    delivered_id: row.get(1)?,
                })
            })?
            .collect()
        };
        read().map_err(|e| self.sqlite(e))
    }

    /// `held` measured: whether each sink's backlog is over its cap, and where the cap ends.
    fn holds(&self, held: &[Held]) -> Result<Vec<SinkHold>, StoreError> {
        let read = |held: &Held| -> rusqlite::Result<SinkHold> {
            let delivered = held.cursor.delivered_id;
            let beyond_cap = match held.max_backlog {
                None => None,
                Some(cap) => {
                    let cap = cap.min(i64::MAX as u64) as i64;
                    let newest: i64 = self.conn.query_row(
                        "SELECT coalesce(max(id), 0) FROM results",
                        [],
                        |r| r.get(0),
                    )?;
                    // Row ids are unique: at most `newest - delivered` rows lie above the
                    // cursor, so within that the (costlier) offset walk is not needed.
                    if newest.saturating_sub(delivered) <= cap {
                        None
                    } else {
                        self.conn
                            .query_row(
                                "SELECT id FROM results WHERE id > ?1
                                 ORDER BY id DESC LIMIT 1 OFFSET ?2",
                                params![delivered, cap],
                                |r| r.get(0),
                            )
                            .optional()?
                    }
                }
            };
            Ok(SinkHold {
                sink: held.cursor.sink.clone(),
                delivered_id: delivered,
                beyond_cap,
                claimed: self.claims.get(&held.cursor.sink).copied().unwrap_or(0),
            })
        };
        held.iter()
            .map(read)
            .collect::<rusqlite::Result<_>>()
            .map_err(|e| self.sqlite(e))
    }

    /// [`Self::prune_batch`] with the sinks named: the undelivered results of `sinks` are
    /// spared up to each one's cap; past it, those this batch prunes are recorded in `losses`
    /// and the sink's cursor is moved past them, in the same transaction ([`Pruned::dropped`]
    /// says what, for the caller to log).
    pub fn prune_batch_for(
        &mut self,
        retention: &Retention,
        sinks: &Sinks,
    ) -> Result<Pruned, StoreError> {
        let (held, _stale) = held(&self.sink_cursors()?, sinks);
        let holds = self.holds(&held)?;
        let in_hand: Vec<(i64, i64)> = holds.iter().filter_map(SinkHold::in_hand).collect();
        let rows = self.prunable(retention, prune_floor(&holds), &in_hand)?;
        if rows.is_empty() {
            return Ok(Pruned::default());
        }
        let mut drops = dropped(&rows, &holds);
        let list = rows
            .iter()
            .map(|(id, _)| id.to_string())
            .collect::<Vec<_>>()
            .join(",");
        let run_id = self.run.id.clone();
        let conn = &mut self.conn;
        let done = (|| {
            let tx = conn.transaction()?;
            let evidence = {
                let mut stmt = tx.prepare(&format!(
                    "SELECT evidence_report, evidence_cloud FROM results WHERE id IN ({list})"
                ))?;
                let pairs = stmt.query_map([], |row| {
                    Ok([
                        row.get::<_, Option<String>>(0)?,
                        row.get::<_, Option<String>>(1)?,
                    ])
                })?;
                let mut files = Vec::new();
                for pair in pairs {
                    files.extend(pair?.into_iter().flatten());
                }
                files
            };
            let deleted = tx.execute(&format!("DELETE FROM results WHERE id IN ({list})"), [])?;
            for drop in &mut drops {
                let first_left: Option<i64> = tx.query_row(
                    "SELECT min(id) FROM results WHERE id > ?1",
                    [drop.delivered_id],
                    |r| r.get(0),
                )?;
                let before = drop.delivered_id;
                drop.delivered_id = advanced(before, drop.lost.row_ids.1, first_left);
                tx.execute(
                    "UPDATE sink_cursors SET delivered_id = ?2, updated_us = ?3
                     WHERE sink = ?1 AND delivered_id < ?2",
                    params![drop.sink, drop.delivered_id, now_us()],
                )?;
                record_drop(&tx, &run_id, drop, before)?;
            }
            tx.commit()?;
            Ok(Pruned {
                rows: deleted,
                evidence,
                dropped: drops,
            })
        })();
        done.map_err(|e| self.sqlite(e))
    }
}

/// Records `drop` in `losses`: a drop that goes on where this run's previous drop for the sink
/// ended (the cursor stood at its last row, `before`) extends that row, so a long outage is one
/// row, not one per batch.
fn record_drop(
    tx: &rusqlite::Transaction,
    run_id: &str,
    drop: &SinkDrop,
    before: i64,
) -> rusqlite::Result<()> {
    let cause = backlog_cause(&drop.sink);
    let previous: Option<(i64, i64)> = tx
        .query_row(
            "SELECT id, last_row_id FROM losses WHERE cause = ?1 AND run_id = ?2
             ORDER BY id DESC LIMIT 1",
            params![cause, run_id],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .optional()?;
    let lost = &drop.lost;
    match previous {
        Some((id, last_row_id)) if last_row_id == before => {
            tx.execute(
                "UPDATE losses SET rows = rows + ?2, last_row_id = ?3, last_seq = ?4,
                                   recorded_us = ?5
                 WHERE id = ?1",
                params![
                    id,
                    lost.rows.min(i64::MAX as u64) as i64,
                    lost.row_ids.1,
                    lost.seqs.1,
                    now_us()
                ],
            )?;
            Ok(())
        }
        _ => super::record_loss(tx, run_id, &cause, lost, 0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cursor(sink: &str, delivered_id: i64) -> SinkCursor {
        SinkCursor {
            sink: sink.into(),
            delivered_id,
        }
    }

    fn hold(sink: &str, delivered_id: i64, beyond_cap: Option<i64>) -> SinkHold {
        SinkHold {
            sink: sink.into(),
            delivered_id,
            beyond_cap,
            claimed: 0,
        }
    }

    #[test]
    fn rows_a_sink_holds_are_spared_only_when_its_cap_would_drop_them() {
        let claimed = |beyond_cap, claimed| SinkHold {
            claimed,
            ..hold("a", 7, beyond_cap)
        };
        assert_eq!(claimed(Some(20), 12).in_hand(), Some((7, 12)));
        assert_eq!(
            claimed(None, 12).in_hand(),
            None,
            "within the cap nothing is dropped"
        );
        assert_eq!(claimed(Some(20), 7).in_hand(), None, "nothing in hand");
        assert_eq!(claimed(Some(20), 3).in_hand(), None);
    }

    #[test]
    fn only_the_cursors_of_configured_sinks_hold_and_the_others_are_stale() {
        let cursors = [cursor("mqtt", 10), cursor("old", 2)];
        let mqtt = ActiveSink {
            sink: "mqtt".into(),
            max_backlog: Some(5),
        };
        let (held_by, stale) = held(&cursors, &Sinks::Active(vec![mqtt]));
        assert_eq!(
            held_by,
            [Held {
                cursor: cursor("mqtt", 10),
                max_backlog: Some(5)
            }]
        );
        assert_eq!(stale, [cursor("old", 2)]);
        let (held_by, stale) = held(&cursors, &Sinks::Active(Vec::new()));
        assert!(held_by.is_empty());
        assert_eq!(stale.len(), 2, "no sink configured: every cursor is stale");
        let (held_by, stale) = held(&cursors, &Sinks::EveryCursor);
        assert_eq!(held_by.len(), 2);
        assert!(held_by.iter().all(|h| h.max_backlog.is_none()));
        assert!(stale.is_empty());
    }

    #[test]
    fn the_floor_is_the_lowest_cursor_or_where_a_cap_ends() {
        assert_eq!(prune_floor(&[]), None, "no sink: no limit");
        assert_eq!(
            prune_floor(&[hold("a", 7, None), hold("b", 4, None)]),
            Some(4)
        );
        assert_eq!(prune_floor(&[hold("a", 7, Some(12))]), Some(12));
        assert_eq!(
            prune_floor(&[hold("a", 7, Some(12)), hold("b", 9, None)]),
            Some(9),
            "an uncapped sink still holds"
        );
        assert_eq!(hold("a", 7, Some(3)).floor(), 7, "never below the cursor");
    }

    #[test]
    fn drops_count_the_pruned_rows_above_each_cursor() {
        let rows = [(1, 1), (2, 2), (4, 4), (5, 5)];
        let drops = dropped(&rows, &[hold("a", 2, Some(5)), hold("b", 9, None)]);
        assert_eq!(
            drops,
            [SinkDrop {
                sink: "a".into(),
                lost: Lost {
                    rows: 2,
                    row_ids: (4, 5),
                    seqs: (4, 5)
                },
                delivered_id: 2,
            }]
        );
        assert_eq!(dropped(&[(3, 3)], &[hold("a", 2, Some(3))])[0].lost.rows, 1);
        assert!(dropped(&rows, &[hold("a", 5, None)]).is_empty());
    }

    #[test]
    fn a_cursor_moves_past_a_drop_but_not_over_a_result_left() {
        assert_eq!(advanced(2, 5, None), 5);
        assert_eq!(advanced(2, 5, Some(9)), 5);
        assert_eq!(advanced(2, 5, Some(4)), 3, "row 4 is still there to send");
        assert_eq!(advanced(2, 5, Some(3)), 2, "never back");
    }
}
