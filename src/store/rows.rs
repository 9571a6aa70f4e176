//! A result as a row of the `results` table and back: every field of what the PLC sees, the
//! recipe in full, and the history's extras. Column names and values are listed side by side so
//! that an insert can never misorder them. Wide unsigned values (`timestamp_us`) are stored as
//! their bit pattern in SQLite's signed 64-bit integer, so every value round-trips exactly.

use std::collections::HashMap;

use rusqlite::types::{FromSql, Value};
use rusqlite::{Row, Statement};

use crate::inspect::PieceResult;
use crate::line::{PieceReport, ProfileReport, Published};
use crate::measurand::{Measurand, PerMeasurand};
use crate::track::Sample;

use super::profile::ProfileRecord;
use crate::verdict::{MeasurandSpec, MeasurandVerdict, Recipe};

/// One result to make durable.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredResult {
    /// What the PLC is shown: sequence, piece number, tag and the report.
    pub published: Published,
    /// The recipe it was judged against, in full (`None`: there was none, the verdict is
    /// invalid). Its id is the report's `recipe_id`.
    pub recipe: Option<Recipe>,
    /// The map was in buffered mode when it was numbered: the result waits for an
    /// acknowledge (in latest mode it never does).
    pub buffered: bool,
    /// Frames the verdict was fused from.
    pub frames_used: u32,
    /// Spread (max − min, mm) of each measurand across those frames.
    pub spread_mm: PerMeasurand<Option<f64>>,
    /// The master and the calibration in force when it was measured.
    pub provenance: Provenance,
    /// The pictures and clouds kept for it.
    pub evidence: Evidence,
}

/// What a result was measured with, each as a short description for people (file and when it
/// was made); `None`: none was in force.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Provenance {
    /// The master (`[measure] master`).
    pub master: Option<String>,
    /// The camera calibration (`calibration`).
    pub calibration: Option<String>,
}

/// Files kept as evidence of a result (paths as written; `None`: not kept).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Evidence {
    /// The measurement report picture (PNG) of the frame the verdict rests on.
    pub report: Option<String>,
    /// That frame's top-face point cloud (PLY).
    pub cloud: Option<String>,
}

impl StoredResult {
    /// The row for a piece the worker published: the recipe it was judged against, the frames
    /// its verdict was fused from and their spread; `buffered` is the map's mode when
    /// `published` was prepared.
    pub fn of(published: Published, result: &PieceResult, buffered: bool) -> Self {
        Self {
            published,
            recipe: result.piece.context.clone(),
            buffered,
            frames_used: result.piece.samples.len().min(u32::MAX as usize) as u32,
            spread_mm: spread_mm(&result.piece.samples),
            provenance: Provenance::default(),
            evidence: Evidence::default(),
        }
    }
}

/// Max − min of each measurand across `samples` (`None` without any).
pub fn spread_mm(samples: &[Sample]) -> PerMeasurand<Option<f64>> {
    PerMeasurand::from_fn(|m| {
        let values = samples.iter().map(|s| s.values_mm[m]);
        let (low, high) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
        (!samples.is_empty()).then_some(high - low)
    })
}

fn int(v: impl Into<i64>) -> Value {
    Value::Integer(v.into())
}

fn opt_int(v: Option<impl Into<i64>>) -> Value {
    v.map_or(Value::Null, int)
}

fn opt_real(v: Option<f64>) -> Value {
    v.map_or(Value::Null, Value::Real)
}

fn opt_text(v: &Option<String>) -> Value {
    v.clone().map_or(Value::Null, Value::Text)
}

/// The columns and values of `result`'s row, committed at `committed_us` by run `run_id`.
pub(super) fn columns(
    result: &StoredResult,
    run_id: &str,
    committed_us: i64,
) -> Vec<(String, Value)> {
    let p = &result.published;
    let r = &p.report;
    let mut out: Vec<(String, Value)> = vec![
        ("run_id".into(), Value::Text(run_id.into())),
        ("committed_us".into(), int(committed_us)),
        ("seq".into(), int(p.seq)),
        ("piece_no".into(), int(p.piece_no)),
        ("piece_tag".into(), int(p.piece_tag)),
        ("time_us".into(), int(r.timestamp_us as i64)),
        ("frame_id".into(), int(r.frame_id)),
        ("latency_ms".into(), int(r.latency_ms)),
        ("pass".into(), int(r.pass)),
        ("valid".into(), int(r.valid)),
        ("verdict_bits".into(), int(r.verdict_word())),
        ("overall_grade".into(), int(r.overall_grade)),
        ("quality".into(), int(r.quality)),
        ("quality_flags".into(), int(r.quality_flags)),
        ("recipe_id".into(), int(r.recipe_id)),
        (
            "recipe_name".into(),
            result
                .recipe
                .as_ref()
                .map_or(Value::Null, |r| Value::Text(r.name.clone())),
        ),
        ("frames_used".into(), int(result.frames_used)),
        ("master".into(), opt_text(&result.provenance.master)),
        (
            "calibration".into(),
            opt_text(&result.provenance.calibration),
        ),
        ("evidence_report".into(), opt_text(&result.evidence.report)),
        ("evidence_cloud".into(), opt_text(&result.evidence.cloud)),
        ("profile".into(), profile_json(r)),
        (
            "disposition".into(),
            if result.buffered {
                Value::Null
            } else {
                Value::Text(super::disposition::UNBUFFERED.into())
            },
        ),
    ];
    for (m, d) in r.measurands.iter() {
        let spec = result.recipe.as_ref().map(|recipe| recipe.spec(m));
        let spread = result.spread_mm[m];
        let col = |suffix: &str| measurand_column(m, suffix);
        out.extend([
            (col("um"), opt_int(d.value_um)),
            (col("dev_um"), opt_int(d.deviation_um)),
            (col("dev_cpct"), opt_int(d.deviation_cpct)),
            (col("grade"), int(d.grade)),
            (col("pass"), int(d.pass)),
            (col("too_small"), int(d.too_small)),
            (col("too_large"), int(d.too_large)),
            (col("nominal_mm"), opt_real(spec.map(|s| s.nominal_mm))),
            (col("required_grade"), opt_int(spec.map(|s| s.grade))),
            (col("lower_mm"), opt_real(spec.and_then(|s| s.lower_mm))),
            (col("upper_mm"), opt_real(spec.and_then(|s| s.upper_mm))),
            (col("spread_mm"), opt_real(spread)),
        ]);
    }
    out
}

/// The `profile` column of `report`: its [`ProfileRecord`] as JSON (NULL for a slab).
fn profile_json(report: &PieceReport) -> Value {
    report
        .profile
        .as_ref()
        .and_then(|p| serde_json::to_string(&ProfileRecord::of(p)).ok())
        .map_or(Value::Null, Value::Text)
}

/// The profile a row's `profile` column holds; a column that does not parse is an error
/// naming it (as a damaged value in any other column is).
fn profile_of(row: &Named) -> rusqlite::Result<Option<ProfileReport>> {
    let Some(text) = row.get::<Option<String>>("profile")? else {
        return Ok(None);
    };
    let bad = |reason: String| {
        rusqlite::Error::FromSqlConversionFailure(
            0,
            rusqlite::types::Type::Text,
            format!("column `profile`: {reason}").into(),
        )
    };
    let record: ProfileRecord = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
    record.report().map(Some).map_err(bad)
}

/// The `INSERT` for `columns` (placeholders in the same order).
pub(super) fn insert_sql(columns: &[(String, Value)]) -> String {
    let names: Vec<&str> = columns.iter().map(|(n, _)| n.as_str()).collect();
    let marks = vec!["?"; names.len()].join(", ");
    format!(
        "INSERT INTO results ({}) VALUES ({marks})",
        names.join(", ")
    )
}

/// The column of `m`'s `suffix` (`length_um`, `width_dev_cpct`, …): every measurand has the
/// same set, named after it (see the schema's `measurand_columns`).
pub(super) fn measurand_column(m: Measurand, suffix: &str) -> String {
    format!("{}_{suffix}", m.name())
}

fn measurand_verdict(row: &Named, m: Measurand) -> rusqlite::Result<MeasurandVerdict> {
    let col = |suffix: &str| measurand_column(m, suffix);
    Ok(MeasurandVerdict {
        value_um: row.get(col("um").as_str())?,
        deviation_um: row.get(col("dev_um").as_str())?,
        deviation_cpct: row.get(col("dev_cpct").as_str())?,
        grade: row.get(col("grade").as_str())?,
        pass: row.get(col("pass").as_str())?,
        too_small: row.get(col("too_small").as_str())?,
        too_large: row.get(col("too_large").as_str())?,
    })
}

/// The result a row holds, as the PLC saw it (selected with `SELECT *`).
pub(super) fn published(row: &Row) -> rusqlite::Result<Published> {
    published_named(&Named { row, index: None })
}

fn published_named(row: &Named) -> rusqlite::Result<Published> {
    let timestamp: i64 = row.get("time_us")?;
    Ok(Published {
        seq: row.get("seq")?,
        piece_no: row.get("piece_no")?,
        piece_tag: row.get("piece_tag")?,
        report: PieceReport {
            pass: row.get("pass")?,
            valid: row.get("valid")?,
            measurands: per_measurand(|m| measurand_verdict(row, m))?,
            overall_grade: row.get("overall_grade")?,
            quality: row.get("quality")?,
            quality_flags: row.get("quality_flags")?,
            recipe_id: row.get("recipe_id")?,
            timestamp_us: timestamp as u64,
            frame_id: row.get("frame_id")?,
            latency_ms: row.get("latency_ms")?,
            profile: profile_of(row)?,
        },
    })
}

/// Each measurand's value from `read`, or its first error.
fn per_measurand<T>(
    mut read: impl FnMut(Measurand) -> rusqlite::Result<T>,
) -> rusqlite::Result<PerMeasurand<T>> {
    let mut values = PerMeasurand::from_fn(|_| None);
    for m in Measurand::ALL {
        values[m] = Some(read(m)?);
    }
    Ok(values.all().expect("every measurand was read"))
}

/// One measurand's requirement; `None` when the row has no recipe.
fn spec(row: &Named, m: Measurand) -> rusqlite::Result<Option<MeasurandSpec>> {
    let col = |suffix: &str| measurand_column(m, suffix);
    let nominal: Option<f64> = row.get(col("nominal_mm").as_str())?;
    let grade: Option<u8> = row.get(col("required_grade").as_str())?;
    let Some((nominal_mm, grade)) = nominal.zip(grade) else {
        return Ok(None);
    };
    Ok(Some(MeasurandSpec {
        nominal_mm,
        grade,
        lower_mm: row.get(col("lower_mm").as_str())?,
        upper_mm: row.get(col("upper_mm").as_str())?,
    }))
}

/// The recipe a row holds, if it has one.
fn recipe(row: &Named) -> rusqlite::Result<Option<Recipe>> {
    let name: Option<String> = row.get("recipe_name")?;
    let specs = per_measurand(|m| spec(row, m))?;
    let (Some(name), Some(specs)) = (name, specs.all()) else {
        return Ok(None);
    };
    Ok(Some(Recipe {
        id: row.get("recipe_id")?,
        name,
        specs,
        profile: None,
    }))
}

/// The whole stored result a row holds (selected with `SELECT *`).
pub(super) fn stored(row: &Row) -> rusqlite::Result<StoredResult> {
    stored_named(&Named { row, index: None })
}

fn stored_named(row: &Named) -> rusqlite::Result<StoredResult> {
    let disposition: Option<String> = row.get("disposition")?;
    let frames_used: Option<u32> = row.get("frames_used")?;
    Ok(StoredResult {
        published: published_named(row)?,
        recipe: recipe(row)?,
        buffered: disposition.as_deref() != Some(super::disposition::UNBUFFERED),
        frames_used: frames_used.unwrap_or(0),
        spread_mm: per_measurand(|m| row.get(measurand_column(m, "spread_mm").as_str()))?,
        provenance: Provenance {
            master: row.get("master")?,
            calibration: row.get("calibration")?,
        },
        evidence: Evidence {
            report: row.get("evidence_report")?,
            cloud: row.get("evidence_cloud")?,
        },
    })
}

/// What the history's record of a row (selected with `SELECT *`) is made of: its id, its run
/// and the stored result. The columns are found through `index` where one was built (once per
/// statement: a lookup by name scans every column, which is most of the time of a long read
/// otherwise).
pub(super) fn record_parts(
    row: &Row,
    index: Option<&ColumnIndex>,
) -> rusqlite::Result<(i64, String, StoredResult)> {
    let row = Named { row, index };
    Ok((row.get("id")?, row.get("run_id")?, stored_named(&row)?))
}

/// A statement's column positions by name.
pub(super) struct ColumnIndex(HashMap<String, usize>);

impl ColumnIndex {
    /// The columns of `stmt`.
    pub(super) fn of(stmt: &Statement) -> Self {
        Self(
            stmt.column_names()
                .enumerate()
                .map(|(k, name)| (name.to_owned(), k))
                .collect(),
        )
    }
}

/// A row whose columns are read by name, through an index where one was built.
struct Named<'a, 'r> {
    row: &'a Row<'r>,
    index: Option<&'a ColumnIndex>,
}

impl Named<'_, '_> {
    fn get<T: FromSql>(&self, name: &str) -> rusqlite::Result<T> {
        match self.index.and_then(|index| index.0.get(name)) {
            Some(&at) => self.row.get(at),
            None => self.row.get(name),
        }
    }
}
