//! The history's retention (`[store] keep_days`, `keep_rows`): a timer task that prunes the
//! oldest results in small batches on the blocking pool, taking the store's lock for one batch
//! at a time so the worker's commits slip in between. Never pruned: the results the PLC still
//! waits for, and those a configured sink (`[mqtt]`) has not delivered, up to its backlog cap
//! (`[mqtt] max_backlog_rows`, `src/store/retain.rs`). Past the cap the oldest go: one ERROR
//! line per round and sink says how many and which, the store counts them in `losses`, and
//! `/metrics` in `treadgauge_mqtt_dropped`. Cursors of sinks no longer configured are ignored
//! (said once at start). The evidence files of pruned rows are deleted with them.

use std::time::Duration;

use tokio_util::sync::CancellationToken;

use crate::config::StoreSettings;
use crate::plant::mqtt::{MqttLink, MqttSettings, SINK};
use crate::store::{ActiveSink, Retention, SinkCursor, SinkDrop, Sinks};

use super::journal::StoreJournal;

/// Rows per batch: a few milliseconds of the store's lock.
const BATCH: usize = 500;
/// Pause between batches, so the worker's commits come first.
const BETWEEN_BATCHES: Duration = Duration::from_millis(50);
/// How often to look for rows to prune.
const EVERY: Duration = Duration::from_secs(600);

/// The retention `[store]` asks for, sparing `fifo_depth` waiting results; `None`: keep all.
pub(super) fn retention(store: &StoreSettings, fifo_depth: usize) -> Option<Retention> {
    (store.max_age.is_some() || store.max_rows.is_some()).then_some(Retention {
        max_age: store.max_age,
        max_rows: store.max_rows,
        batch: BATCH,
        keep_waiting: fifo_depth,
    })
}

/// The sinks whose undelivered results retention spares: the MQTT link where `[mqtt]` is
/// configured, none otherwise.
pub(super) fn sinks(mqtt: Option<&MqttSettings>) -> Sinks {
    Sinks::Active(
        mqtt.map(|mqtt| ActiveSink {
            sink: SINK.into(),
            max_backlog: mqtt.max_backlog_rows,
        })
        .into_iter()
        .collect(),
    )
}

/// What the pruner needs.
pub(super) struct Pruner {
    pub journal: StoreJournal,
    pub retention: Retention,
    pub sinks: Sinks,
    /// The MQTT link, told what was dropped for it (`/metrics`).
    pub mqtt: Option<MqttLink>,
    pub shutdown: CancellationToken,
}

impl Pruner {
    /// Says which cursors are ignored, then prunes at start and every [`EVERY`] until the
    /// shutdown.
    pub(super) async fn run(self) {
        self.say_stale().await;
        let mut tick = tokio::time::interval(EVERY);
        loop {
            tokio::select! {
                _ = self.shutdown.cancelled() => return,
                _ = tick.tick() => {}
            }
            if !self.round().await {
                return;
            }
        }
    }

    /// One INFO line per cursor of a sink no longer configured.
    async fn say_stale(&self) {
        let journal = self.journal.clone();
        let cursors = tokio::task::spawn_blocking(move || journal.sink_cursors()).await;
        match cursors {
            Ok(Ok(cursors)) => {
                for cursor in crate::store::held(&cursors, &self.sinks).1 {
                    tracing::info!(
                        sink = %cursor.sink,
                        delivered_id = cursor.delivered_id,
                        "{}",
                        stale_line(&cursor)
                    );
                }
            }
            Ok(Err(err)) => tracing::warn!("history retention: delivery cursors not read: {err}"),
            Err(_) => {}
        }
    }

    /// Prunes until a batch comes back short; false when the shutdown came meanwhile.
    async fn round(&self) -> bool {
        let mut total = 0;
        let mut drops: Vec<SinkDrop> = Vec::new();
        loop {
            let journal = self.journal.clone();
            let (retention, sinks) = (self.retention, self.sinks.clone());
            let batch = tokio::task::spawn_blocking(move || {
                let pruned = journal.prune_batch(&retention, &sinks)?;
                for file in &pruned.evidence {
                    let _ = std::fs::remove_file(file);
                }
                Ok::<_, crate::store::StoreError>(pruned)
            })
            .await;
            let stop = match batch {
                Ok(Ok(pruned)) => {
                    total += pruned.rows;
                    for drop in pruned.dropped {
                        if let Some(link) = self.mqtt.as_ref().filter(|_| drop.sink == SINK) {
                            link.count_dropped(drop.lost.rows);
                        }
                        merge(&mut drops, drop);
                    }
                    pruned.rows < self.retention.batch
                }
                Ok(Err(err)) => {
                    tracing::warn!("history not pruned: {err}");
                    true
                }
                Err(_) => true,
            };
            if stop {
                break;
            }
            tokio::select! {
                _ = self.shutdown.cancelled() => {
                    report(total, &drops);
                    return false;
                }
                _ = tokio::time::sleep(BETWEEN_BATCHES) => {}
            }
        }
        report(total, &drops);
        true
    }
}

/// Logs a round: the rows pruned (INFO) and what went undelivered (ERROR, one line a sink).
fn report(total: usize, drops: &[SinkDrop]) {
    for drop in drops {
        tracing::error!(
            sink = %drop.sink,
            rows = drop.lost.rows,
            first_row_id = drop.lost.row_ids.0,
            last_row_id = drop.lost.row_ids.1,
            "{}",
            drop_line(drop)
        );
    }
    if total > 0 {
        tracing::info!(
            rows = total,
            "history pruned ([store] keep_days, keep_rows)"
        );
    }
}

/// Adds one batch's drop to the round's: per sink, the batches follow one another in id order.
fn merge(round: &mut Vec<SinkDrop>, drop: SinkDrop) {
    match round.iter_mut().find(|d| d.sink == drop.sink) {
        Some(so_far) => {
            so_far.lost.rows += drop.lost.rows;
            so_far.lost.row_ids.1 = drop.lost.row_ids.1;
            so_far.lost.seqs.1 = drop.lost.seqs.1;
            so_far.delivered_id = so_far.delivered_id.max(drop.delivered_id);
        }
        None => round.push(drop),
    }
}

/// The ERROR line of a drop.
fn drop_line(drop: &SinkDrop) -> String {
    let lost = &drop.lost;
    format!(
        "{sink}: {} result(s) pruned before they were delivered (rows {}–{}, seq {}–{}): the \
         backlog was over {sink}.max_backlog_rows and [store] keep_days / keep_rows prune \
         them; delivery goes on after row {}; recorded in table losses ({})",
        lost.rows,
        lost.row_ids.0,
        lost.row_ids.1,
        lost.seqs.0,
        lost.seqs.1,
        drop.delivered_id,
        crate::store::backlog_cause(&drop.sink),
        sink = drop.sink,
    )
}

/// The INFO line of a cursor no sink configured now holds.
fn stale_line(cursor: &SinkCursor) -> String {
    format!(
        "history retention: the delivery cursor of sink {} (row {}) belongs to no configured \
         sink and is ignored: what it has not delivered is pruned like any result (delete its \
         row of sink_cursors to forget it)",
        cursor.sink, cursor.delivered_id
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::Lost;

    fn drop(sink: &str, rows: u64, ids: (i64, i64), delivered_id: i64) -> SinkDrop {
        SinkDrop {
            sink: sink.into(),
            lost: Lost {
                rows,
                row_ids: ids,
                seqs: (ids.0 as u16, ids.1 as u16),
            },
            delivered_id,
        }
    }

    #[test]
    fn only_a_configured_mqtt_section_holds_and_with_its_cap() {
        assert_eq!(sinks(None), Sinks::Active(Vec::new()));
        let mqtt = MqttSettings {
            broker: crate::plant::mqtt::Broker {
                host: "broker".into(),
                port: 1883,
                tls: false,
            },
            line: "L1".into(),
            station: "g1".into(),
            client_id: "c".into(),
            keep_alive: Duration::from_secs(30),
            tls: None,
            credentials: None,
            drain: Duration::ZERO,
            max_backlog_rows: Some(1000),
        };
        assert_eq!(
            sinks(Some(&mqtt)),
            Sinks::Active(vec![ActiveSink {
                sink: "mqtt".into(),
                max_backlog: Some(1000)
            }])
        );
    }

    #[test]
    fn a_rounds_batches_make_one_drop_per_sink() {
        let mut round = Vec::new();
        merge(&mut round, drop("mqtt", 500, (1, 500), 500));
        merge(&mut round, drop("mqtt", 200, (501, 700), 700));
        merge(&mut round, drop("other", 3, (4, 6), 6));
        assert_eq!(
            round,
            [
                drop("mqtt", 700, (1, 700), 700),
                drop("other", 3, (4, 6), 6)
            ]
        );
        let line = drop_line(&round[0]);
        for part in [
            "mqtt: 700 result(s) pruned before they were delivered",
            "rows 1–700",
            "mqtt.max_backlog_rows",
            "after row 700",
            "(mqtt_backlog)",
        ] {
            assert!(line.contains(part), "{line}");
        }
        let stale = stale_line(&SinkCursor {
            sink: "mqtt".into(),
            delivered_id: 9,
        });
        assert!(stale.contains("sink mqtt (row 9)") && stale.contains("ignored"));
    }
}
