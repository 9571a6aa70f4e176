//! Where the page's results come from: the result store, read-only, when one is configured
//! (so the table and `/api/results` show earlier runs too), else a ring of the last
//! [`MAX_LIMIT`] records seen on the broadcast. The shift's figures are kept in memory in
//! either case, fed from the broadcast and, with a store, seeded from it at the start.
//!
//! The store reader offers "records after id X" only; the newest id is found by a galloping
//! search on the primary key starting from the newest id seen, one lookup in the usual case.

use std::collections::{HashMap, VecDeque};
use std::path::PathBuf;
use std::sync::atomic::{AtomicI64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use super::{MAX_LIMIT, ShiftSummary};
use crate::capability::spc;
use crate::measurand::Measurand;
use crate::measurand::PerMeasurand;
use crate::store::{ResultRecord, StoreError, StoreReader};
use crate::verdict::Recipe;

/// Most pieces the shift keeps (the newest); more than a shift makes at one piece a second.
const SHIFT_KEPT: usize = 100_000;
/// Rows read at once while seeding the shift from the store.
const SEED_BATCH: usize = 1000;
/// Points on a control chart: the shift's last this many of the recipe.
pub(super) const CHART_POINTS: usize = 100;

/// The results the server shows.
pub(super) struct Results {
    store: Option<StoreSource>,
    /// Newest last.
    recent: Mutex<VecDeque<Arc<ResultRecord>>>,
    shift: Mutex<Shift>,
}

struct StoreSource {
    path: PathBuf,
    /// Opened on first use; dropped after an error, to be opened again.
    reader: Mutex<Option<StoreReader>>,
    /// The newest row id seen: where the search for the newest row starts.
    newest_seen: AtomicI64,
}

fn lock<T>(mutex: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    mutex
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl Results {
    /// Results from the store at `store` (None: in memory), over a shift of `shift`.
    pub fn new(store: Option<PathBuf>, shift: Duration) -> Self {
        Self {
            store: store.map(|path| StoreSource {
                path,
                reader: Mutex::new(None),
                newest_seen: AtomicI64::new(0),
            }),
            recent: Mutex::new(VecDeque::new()),
            shift: Mutex::new(Shift::new(shift)),
        }
    }

    /// A piece just published.
    pub fn add(&self, record: Arc<ResultRecord>) {
        if let Some(store) = &self.store {
            store.newest_seen.fetch_max(record.id, Ordering::Relaxed);
        }
        lock(&self.shift).add(&record);
        let mut recent = lock(&self.recent);
        recent.push_back(record);
        while recent.len() > MAX_LIMIT {
            recent.pop_front();
        }
    }

    /// With a store, fills the shift from it (blocking: call on the blocking pool). Returns
    /// the newest row id read (0: none), so the feed skips broadcast pieces already counted.
    pub fn seed_shift(&self) -> i64 {
        let Some(store) = &self.store else { return 0 };
        let cutoff = lock(&self.shift).cutoff_us(now_us());
        match store.with_reader(|reader| shift_rows(reader, cutoff)) {
            Ok(records) => {
                let newest = records.last().map_or(0, |r| r.id);
                let mut shift = lock(&self.shift);
                for record in &records {
                    shift.add(record);
                }
                store.newest_seen.fetch_max(newest, Ordering::Relaxed);
                newest
            }
            Err(err) => {
                tracing::warn!(error = %err, "status page: cannot read the shift from the store");
                0
            }
        }
    }

    /// The newest `limit` records, newest first (blocking with a store: call on the blocking
    /// pool). An error names the store file.
    pub fn newest(&self, limit: usize) -> Result<Vec<ResultRecord>, StoreError> {
        match &self.store {
            Some(store) => store.newest(limit),
            None => Ok(lock(&self.recent)
                .iter()
                .rev()
                .take(limit)
                .map(|r| (**r).clone())
                .collect()),
        }
    }

    /// The shift's pass rate and capability for the recipe `recipe_id`.
    pub fn shift_summary(&self, recipe_id: u16) -> ShiftSummary {
        lock(&self.shift).summary(now_us(), recipe_id)
    }

    /// The shift's last [`CHART_POINTS`] values of `dimension` of recipe `recipe_id`, oldest
    /// first, with that recipe.
    pub fn chart_values(&self, recipe_id: u16, dimension: Measurand) -> (Vec<f64>, Option<Recipe>) {
        let shift = lock(&self.shift);
        let mut values = shift.values(recipe_id, dimension);
        let skip = values.len().saturating_sub(CHART_POINTS);
        values.drain(..skip);
        (values, shift.recipes.get(&recipe_id).cloned())
    }
}

impl StoreSource {
    fn with_reader<T>(
        &self,
        read: impl FnOnce(&StoreReader) -> Result<T, StoreError>,
    ) -> Result<T, StoreError> {
        let mut slot = lock(&self.reader);
        let reader = match slot.take() {
            Some(reader) => reader,
            None => StoreReader::open(&self.path)?,
        };
        let result = read(&reader);
        // After an error the connection is dropped and opened again next time.
        if result.is_ok() {
            *slot = Some(reader);
        }
        result
    }

    fn newest(&self, limit: usize) -> Result<Vec<ResultRecord>, StoreError> {
        let hint = self.newest_seen.load(Ordering::Relaxed);
        let mut records = self.with_reader(|reader| {
            let newest = newest_id(reader, hint)?;
            let span = i64::try_from(limit).unwrap_or(i64::MAX);
            reader.records_after(newest.saturating_sub(span).max(0), limit)
        })?;
        if let Some(last) = records.last() {
            self.newest_seen.fetch_max(last.id, Ordering::Relaxed);
        }
        records.reverse();
        Ok(records)
    }
}

/// Some row has an id above `id`.
fn any_after(reader: &StoreReader, id: i64) -> Result<bool, StoreError> {
    Ok(!reader.records_after(id, 1)?.is_empty())
}

/// The largest row id (0: no rows), searched from `hint`, an id known to have existed (ids
/// only grow, and pruning removes the oldest rows, never the newest).
fn newest_id(reader: &StoreReader, hint: i64) -> Result<i64, StoreError> {
    // Invariant: newest ≥ low. Gallop until a step overshoots, then halve the gap.
    let mut low = hint.max(0);
    let mut step = 1i64;
    while any_after(reader, low.saturating_add(step - 1))? {
        low = low.saturating_add(step);
        step = step.saturating_mul(2);
    }
    let mut high = low.saturating_add(step - 1);
    while low < high {
        let mid = low + (high - low + 1) / 2;
        if any_after(reader, mid - 1)? {
            low = mid;
        } else {
            high = mid - 1;
        }
    }
    Ok(low)
}

/// The rows whose piece time is at or after `cutoff_us`, oldest first (the newest
/// [`SHIFT_KEPT`] at most). Ids grow with time, so the first such row is found by bisection.
fn shift_rows(reader: &StoreReader, cutoff_us: u64) -> Result<Vec<ResultRecord>, StoreError> {
    let newest = newest_id(reader, 0)?;
    let in_shift = |after: i64| -> Result<bool, StoreError> {
        Ok(reader
            .records_after(after, 1)?
            .first()
            .is_none_or(|r| r.time_us >= cutoff_us))
    };
    let (mut low, mut high) = (0i64, newest);
    while low < high {
        let mid = low + (high - low) / 2;
        if in_shift(mid)? {
            high = mid;
        } else {
            low = mid + 1;
        }
    }
    let mut rows = VecDeque::new();
    let mut after = low;
    loop {
        let batch = reader.records_after(after, SEED_BATCH)?;
        let Some(last) = batch.last() else { break };
        after = last.id;
        let full = batch.len() == SEED_BATCH;
        rows.extend(batch);
        while rows.len() > SHIFT_KEPT {
            rows.pop_front();
        }
        if !full {
            break;
        }
    }
    Ok(rows.into())
}

fn now_us() -> u64 {
    u64::try_from(jiff::Timestamp::now().as_microsecond()).unwrap_or(0)
}

/// One piece of the shift, as much as its figures need.
#[derive(Debug, Clone, Copy)]
struct Sample {
    time_us: u64,
    recipe_id: u16,
    pass: bool,
    values: PerMeasurand<Option<f64>>,
}

/// The pieces of the last `window`.
struct Shift {
    window: Duration,
    /// Oldest first.
    samples: VecDeque<Sample>,
    /// The recipes met, by id, as last seen.
    recipes: HashMap<u16, Recipe>,
}

impl Shift {
    fn new(window: Duration) -> Self {
        Self {
            window,
            samples: VecDeque::new(),
            recipes: HashMap::new(),
        }
    }

    fn cutoff_us(&self, now_us: u64) -> u64 {
        let window = u64::try_from(self.window.as_micros()).unwrap_or(u64::MAX);
        now_us.saturating_sub(window)
    }

    fn add(&mut self, record: &ResultRecord) {
        if let Some(recipe) = &record.recipe {
            self.recipes.insert(record.recipe_id, recipe.clone());
        }
        self.samples.push_back(Sample {
            time_us: record.time_us,
            recipe_id: record.recipe_id,
            pass: record.pass,
            values: record.values_mm.0,
        });
        while self.samples.len() > SHIFT_KEPT {
            self.samples.pop_front();
        }
    }

    fn in_window(&self, now_us: u64) -> impl Iterator<Item = &Sample> {
        let cutoff = self.cutoff_us(now_us);
        self.samples.iter().filter(move |s| s.time_us >= cutoff)
    }

    /// Values of `dimension` of the valid pieces of `recipe_id` in the shift, oldest first.
    fn values(&self, recipe_id: u16, dimension: Measurand) -> Vec<f64> {
        self.in_window(now_us())
            .filter(|s| s.recipe_id == recipe_id)
            .filter_map(|s| s.values[dimension])
            .collect()
    }

    fn summary(&self, now_us: u64, recipe_id: u16) -> ShiftSummary {
        let (pieces, passed) = self
            .in_window(now_us)
            .fold((0, 0), |(n, p), s| (n + 1, p + usize::from(s.pass)));
        let capability = |dimension| {
            let recipe = self.recipes.get(&recipe_id)?;
            let limits = spc::spec_limits_mm(recipe, dimension);
            spc::capability(
                &self.values(recipe_id, dimension),
                limits.lower,
                limits.upper,
            )
        };
        let since = i64::try_from(self.cutoff_us(now_us))
            .ok()
            .and_then(|us| jiff::Timestamp::from_microsecond(us).ok())
            .unwrap_or(jiff::Timestamp::UNIX_EPOCH);
        ShiftSummary {
            hours: self.window.as_secs_f64() / 3600.0,
            since: format!("{since:.0}"),
            pieces,
            passed,
            pass_rate: (pieces > 0).then(|| passed as f64 / pieces as f64),
            recipe_id,
            recipe_pieces: self.values(recipe_id, Measurand::Length).len(),
            capability: PerMeasurand::from_fn(capability),
            limits: PerMeasurand::from_fn(|dimension| {
                let recipe = self.recipes.get(&recipe_id)?;
                Some(spc::spec_limits_mm(recipe, dimension).describe())
            }),
        }
    }
}
