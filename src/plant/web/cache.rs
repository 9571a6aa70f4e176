//! The page's pictures as last rendered ([`Rendered`]), each kept with what it was drawn from
//! ([`ChartKey`] for a control chart; the bytes themselves for the last piece's picture), so
//! that a flood of requests for one picture draws it once and every answer shares one buffer.
//!
//! Why (issue 26): drawn per request, each chart took a 2 MB bitmap and its PNG, and each
//! answer its own copy of up to 0.5 MB, so the resident size under a flood rose with the
//! requests in flight. A picture is a pure function of its key, so an entry is never stale: a
//! new piece changes the chart's values and therefore its key.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};

use axum::body::Bytes;

use crate::measurand::Measurand;
use crate::verdict::Recipe;

fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Up to `capacity` pictures, each with the key it was drawn from; the oldest drawn goes
/// first when a new one needs the room.
pub(super) struct Rendered<K> {
    capacity: usize,
    /// Newest last.
    entries: Mutex<Vec<(K, Bytes)>>,
    /// Held while drawing, so requests that miss together draw once: the second finds the
    /// first one's picture once it has the lock.
    drawing: Mutex<()>,
    /// Pictures drawn (misses), for tests and logs.
    drawn: AtomicU64,
}

impl<K: PartialEq> Rendered<K> {
    /// Keeps up to `capacity` pictures (at least one).
    pub fn new(capacity: usize) -> Self {
        Self {
            capacity: capacity.max(1),
            entries: Mutex::new(Vec::new()),
            drawing: Mutex::new(()),
            drawn: AtomicU64::new(0),
        }
    }

    /// The picture drawn from `key`, if kept: quick, no drawing (call it anywhere).
    pub fn get(&self, key: &K) -> Option<Bytes> {
        lock(&self.entries)
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, bytes)| bytes.clone())
    }

    /// The picture drawn from `key`: the kept one, else `draw()` (once, however many callers
    /// ask at the same time), kept. Blocks while another caller draws: call it on the page's
    /// background thread.
    pub fn get_or_draw(&self, key: K, draw: impl FnOnce() -> Vec<u8>) -> Bytes {
        if let Some(bytes) = self.get(&key) {
            return bytes;
        }
        let _drawing = lock(&self.drawing);
        if let Some(bytes) = self.get(&key) {
            return bytes;
        }
        let bytes = Bytes::from(draw());
        self.drawn.fetch_add(1, Ordering::Relaxed);
        self.keep(key, bytes.clone());
        bytes
    }

    fn keep(&self, key: K, bytes: Bytes) {
        let mut entries = lock(&self.entries);
        entries.retain(|(k, _)| *k != key);
        if entries.len() >= self.capacity {
            entries.remove(0);
        }
        entries.push((key, bytes));
    }

    /// Pictures drawn so far.
    #[cfg(test)]
    pub fn drawn(&self) -> u64 {
        self.drawn.load(Ordering::Relaxed)
    }
}

impl Rendered<Bytes> {
    /// `bytes` as a buffer shared with every answer that gives the same bytes: the kept one
    /// when they are equal, else `bytes`, kept. For pictures made elsewhere (the daemon's
    /// report picture, an evidence file) whose source has no key: comparing costs a read of
    /// the bytes, never a stale answer.
    pub fn share(&self, bytes: Vec<u8>) -> Bytes {
        let fresh = Bytes::from(bytes);
        if let Some(kept) = self.get(&fresh) {
            return kept;
        }
        self.keep(fresh.clone(), fresh.clone());
        fresh
    }
}

/// What a control chart is drawn from: its dimension, its values (exact bits, oldest first)
/// and the recipe whose limits it shows.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct ChartKey {
    dimension: Measurand,
    values: Vec<u64>,
    recipe: Option<Recipe>,
}

impl ChartKey {
    /// The key of the chart of `values` of `dimension` against `recipe`.
    pub fn new(dimension: Measurand, values: &[f64], recipe: Option<&Recipe>) -> Self {
        Self {
            dimension,
            values: values.iter().map(|v| v.to_bits()).collect(),
            recipe: recipe.cloned(),
        }
    }
}

/// The page's pictures.
pub(super) struct Pictures {
    /// Control charts: one per dimension, and room for the one a new piece is replacing.
    pub charts: Rendered<ChartKey>,
    /// The last piece's picture (or the newest evidence file standing in for it).
    pub last: Rendered<Bytes>,
    /// The placeholder shown before the first piece, drawn once.
    pub no_picture: Rendered<()>,
}

impl Default for Pictures {
    fn default() -> Self {
        Self {
            charts: Rendered::new(Measurand::COUNT + 1),
            last: Rendered::new(1),
            no_picture: Rendered::new(1),
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;
    use std::time::Duration;

    use super::*;
    use crate::plant::web::results::Results;
    use crate::store::ResultRecord;

    /// A record of recipe 1 with a length of `length_mm`, made now, row `id`.
    fn record(id: i64, length_mm: f64) -> Arc<ResultRecord> {
        let now_us = u64::try_from(jiff::Timestamp::now().as_microsecond()).unwrap_or(0);
        let dims = serde_json::json!({"length": null, "width": null, "thickness": null});
        let passes = serde_json::json!({"length": true, "width": true, "thickness": true});
        let grades = serde_json::json!({"length": 1, "width": 1, "thickness": 1, "overall": 1});
        let mut record: ResultRecord = serde_json::from_value(serde_json::json!({
            "id": id, "run_id": "b", "seq": id, "piece_no": id, "piece_tag": 0,
            "time": "2026-12-25T00:00:00Z", "time_us": now_us, "frame_id": id, "latency_ms": 1,
            "pass": true, "valid": true,
            "length_mm": length_mm, "width_mm": 150.0, "thickness_mm": 26.0,
            "deviation_mm": dims, "deviation_pct": dims, "grades": grades,
            "dimension_pass": passes, "verdict_bits": 0, "failures": [], "quality": 900,
            "quality_flags": 0, "flags": [], "frames_used": 5, "spread_mm": dims,
            "recipe_id": 1,
        }))
        .expect("a record");
        record.recipe = Some(Recipe::nominal(200.0, 150.0, 26.0));
        Arc::new(record)
    }

    /// The chart of length as the route draws it, through the cache.
    fn length_chart(results: &Results, charts: &Rendered<ChartKey>) -> Bytes {
        let (values, recipe) = results.chart_values(1, Measurand::Length);
        let key = ChartKey::new(Measurand::Length, &values, recipe.as_ref());
        charts.get_or_draw(key, || {
            crate::plant::web::picture::chart_png(Measurand::Length, &values, recipe.as_ref())
        })
    }

    #[test]
    fn a_new_piece_draws_the_chart_again_and_asking_again_does_not() {
        let results = Results::new(None, Duration::from_secs(3600));
        let charts = Rendered::new(4);
        for (id, length) in [(1, 200.1), (2, 199.9), (3, 200.2)] {
            results.add(record(id, length));
        }
        let first = length_chart(&results, &charts);
        let again = length_chart(&results, &charts);
        assert_eq!(
            charts.drawn(),
            1,
            "asked twice with no new piece: drawn once"
        );
        assert_eq!(
            first.as_ptr(),
            again.as_ptr(),
            "both answers share one buffer"
        );

        results.add(record(4, 201.5));
        let after = length_chart(&results, &charts);
        assert_eq!(charts.drawn(), 2, "a new piece changes the chart's key");
        assert_ne!(
            after, first,
            "the chart after a new piece is not the stale one"
        );
        let fresh = crate::plant::web::picture::chart_png(
            Measurand::Length,
            &results.chart_values(1, Measurand::Length).0,
            Some(&Recipe::nominal(200.0, 150.0, 26.0)),
        );
        assert_eq!(after, Bytes::from(fresh), "it is the chart drawn afresh");
    }

    #[test]
    fn requests_that_miss_together_draw_once() {
        let charts = Arc::new(Rendered::new(2));
        let draws = Arc::new(AtomicU64::new(0));
        let askers: Vec<_> = (0..8)
            .map(|_| {
                let (charts, draws) = (charts.clone(), draws.clone());
                std::thread::spawn(move || {
                    charts.get_or_draw(ChartKey::new(Measurand::Width, &[1.0, 2.0], None), || {
                        draws.fetch_add(1, Ordering::SeqCst);
                        // Long enough that every asker arrives while it draws.
                        std::thread::sleep(Duration::from_millis(100));
                        vec![7; 1000]
                    })
                })
            })
            .collect();
        let answers: Vec<Bytes> = askers
            .into_iter()
            .map(|a| a.join().expect("an asker"))
            .collect();
        assert_eq!(draws.load(Ordering::SeqCst), 1, "8 at once: drawn once");
        assert_eq!(charts.drawn(), 1);
        assert!(answers.iter().all(|a| a.as_ptr() == answers[0].as_ptr()));
    }

    #[test]
    fn the_oldest_chart_makes_room_and_equal_bytes_are_shared() {
        let charts = Rendered::new(2);
        let key = |v: f64| ChartKey::new(Measurand::Length, &[v], None);
        for v in [1.0, 2.0, 3.0] {
            charts.get_or_draw(key(v), || vec![v as u8]);
        }
        assert!(charts.get(&key(1.0)).is_none(), "the oldest went");
        assert!(charts.get(&key(2.0)).is_some() && charts.get(&key(3.0)).is_some());

        let last = Rendered::new(1);
        let a = last.share(vec![1, 2, 3]);
        let b = last.share(vec![1, 2, 3]);
        assert_eq!(a.as_ptr(), b.as_ptr(), "the same picture twice: one buffer");
        let c = last.share(vec![4, 5, 6]);
        assert_eq!(c, Bytes::from(vec![4, 5, 6]), "a new picture replaces it");
        assert!(last.get(&a).is_none());
    }
}
