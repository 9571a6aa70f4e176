//! `treadgauge history`: the results a store holds, filtered by time, recipe and verdict, as a
//! table for people, one JSON object per line (`ResultRecord`, the history's contract) or CSV
//! with a header (flat columns a spreadsheet opens); with `--losses`, the results the store
//! knows it lost (table `losses`, `LossRecord`), which the results table also counts in its
//! last line. Reads the store read-only, so it runs beside the daemon. The CSV's field
//! separator, decimal mark and time zone can follow a spreadsheet's locale (`--separator ';'
//! --decimal comma --local-time` for a German Excel). The store is named by `--db` or found
//! from the daemon's configuration (`--config`, its `[store] path`); `stats` finds it so too.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context as _, bail};

use crate::measurand::Measurand;
use crate::store::{
    HistoryError, HistoryFilter, LossRecord, ProfileRecord, ResultRecord, StoreReader,
};

/// Options of `treadgauge history`.
#[derive(Debug, Clone, clap::Args)]
pub struct HistoryArgs {
    /// The result store (`[store] path` of the daemon's configuration).
    #[arg(long, value_name = "FILE", required_unless_present = "config")]
    pub db: Option<PathBuf>,
    /// The daemon's configuration file: the store is its `[store] path`.
    #[arg(long, value_name = "FILE", conflicts_with = "db")]
    pub config: Option<PathBuf>,
    /// Results from this time on: RFC 3339 (`2026-12-15T06:00:00+01:00`, `…Z`) or a date
    /// (`2026-12-15`, from its start, UTC).
    #[arg(long, value_name = "TIME", value_parser = since_us)]
    pub since: Option<i64>,
    /// Results before this time: RFC 3339, or a date (`2026-12-15`: up to the end of that day,
    /// UTC).
    #[arg(long, value_name = "TIME", value_parser = until_us)]
    pub until: Option<i64>,
    /// Results judged against this recipe id only.
    #[arg(long, value_name = "ID")]
    pub recipe: Option<u16>,
    /// Failed pieces only.
    #[arg(long)]
    pub failed: bool,
    /// The newest N results only (printed oldest first).
    #[arg(long, value_name = "N")]
    pub limit: Option<usize>,
    /// One JSON object per line (the history's record: seq, piece_no, time, length_mm, …).
    #[arg(long, conflicts_with = "csv")]
    pub json: bool,
    /// CSV with a header row, for a spreadsheet.
    #[arg(long)]
    pub csv: bool,
    /// The CSV's field separator, one ASCII character (`;` for a spreadsheet whose decimal
    /// mark is a comma).
    #[arg(long, value_name = "CHAR", default_value = ",", value_parser = separator)]
    pub separator: u8,
    /// The CSV's decimal mark in numbers: `point` (1.5) or `comma` (1,5).
    #[arg(long, value_name = "MARK", default_value = "point")]
    pub decimal: DecimalMark,
    /// The CSV's time column in this machine's time zone (`TZ`), as `2026-12-15 07:00:00.123456`
    /// without an offset, which spreadsheets read as a date and time; the column is then
    /// named `local_time`. Without it the time is RFC 3339 in UTC.
    #[arg(long)]
    pub local_time: bool,
    /// The store's recorded losses instead of results: results numbered that a damaged store
    /// does not hold (`behind_mark`), dropped from a full spill (`spill_overflow`), or pruned
    /// before a sink delivered them (`mqtt_backlog`); `--since`/`--until` select when they
    /// were recorded, `--limit` the newest N.
    #[arg(long, conflicts_with_all = ["recipe", "failed"])]
    pub losses: bool,
}

/// The decimal mark of the CSV's numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DecimalMark {
    /// `1.5`
    Point,
    /// `1,5`
    Comma,
}

/// `--separator`: one ASCII character that is not a quote, a line break or a digit.
fn separator(text: &str) -> Result<u8, String> {
    let text = if text == "\\t" || text == "tab" {
        "\t"
    } else {
        text
    };
    match text.as_bytes() {
        [byte] if byte.is_ascii() && !b"\"\r\n0123456789.".contains(byte) => Ok(*byte),
        _ => Err(format!(
            "`{text}`: the separator is one ASCII character such as , or ; (not a quote, a \
             digit, a point or a line break; `tab` for a tab)"
        )),
    }
}

/// The store a command reads: `--db`, or the `[store] path` of `--config`'s file (resolved
/// against its folder as the daemon resolves it).
pub(super) fn store_path(db: Option<&Path>, config: Option<&Path>) -> anyhow::Result<PathBuf> {
    match (db, config) {
        (Some(db), _) => Ok(db.to_owned()),
        (None, Some(config)) => {
            let written = crate::config::WrittenConfig::read(config)?;
            let Some(store) = &written.keys.store else {
                bail!(
                    "{}: no [store] section: the daemon keeps no result history with this \
                     configuration",
                    config.display()
                );
            };
            Ok(crate::config::store::resolve_store(store, &written.origin)?.path)
        }
        (None, None) => {
            bail!("name the store with --db FILE or the configuration with --config FILE")
        }
    }
}

/// An RFC 3339 time stamp as people read it: `2026-12-15 06:00:00 UTC` (seconds; the text
/// itself when it does not parse).
pub(super) fn readable_time(rfc3339: &str) -> String {
    rfc3339.parse::<jiff::Timestamp>().map_or_else(
        |_| rfc3339.to_owned(),
        |t| t.strftime("%Y-%m-%d %H:%M:%S UTC").to_string(),
    )
}

/// How the CSV writes numbers and times.
#[derive(Debug, Clone)]
struct CsvStyle {
    comma: bool,
    /// The time zone of the time column; `None`: RFC 3339 in UTC.
    zone: Option<jiff::tz::TimeZone>,
}

impl CsvStyle {
    fn of(args: &HistoryArgs) -> Self {
        Self {
            comma: args.decimal == DecimalMark::Comma,
            zone: args.local_time.then(jiff::tz::TimeZone::system),
        }
    }

    /// A number as written with a point, with this style's decimal mark.
    fn number(&self, text: String) -> String {
        if self.comma {
            text.replace('.', ",")
        } else {
            text
        }
    }

    fn time(&self, r: &ResultRecord) -> String {
        let Some(zone) = &self.zone else {
            return r.time.clone();
        };
        let local = i64::try_from(r.time_us)
            .ok()
            .and_then(|us| jiff::Timestamp::from_microsecond(us).ok())
            .map(|t| {
                t.to_zoned_datetime(zone.clone())
                    .strftime("%Y-%m-%d %H:%M:%S%.6f")
                    .to_string()
            });
        self.number(local.unwrap_or_else(|| r.time.clone()))
    }

    fn time_column(&self) -> &'static str {
        if self.zone.is_some() {
            "local_time"
        } else {
            "time"
        }
    }
}

/// `--since`: the instant a time or a date starts.
fn since_us(text: &str) -> Result<i64, String> {
    parse_time(text, false)
}

/// `--until`: a time, or the end of a date.
fn until_us(text: &str) -> Result<i64, String> {
    parse_time(text, true)
}

/// RFC 3339, or a date taken in UTC (its start; with `end_of_day`, the start of the next).
fn parse_time(text: &str, end_of_day: bool) -> Result<i64, String> {
    let text = text.trim();
    if let Ok(stamp) = text.parse::<jiff::Timestamp>() {
        return Ok(stamp.as_microsecond());
    }
    let wrong = || {
        format!("`{text}`: expected an RFC 3339 time (2026-12-15T08:00:00Z) or a date (2026-12-15)")
    };
    let date: jiff::civil::Date = text.parse().map_err(|_| wrong())?;
    let day = if end_of_day {
        date.tomorrow().map_err(|_| wrong())?
    } else {
        date
    };
    format!("{day}T00:00:00Z")
        .parse::<jiff::Timestamp>()
        .map(|stamp| stamp.as_microsecond())
        .map_err(|_| wrong())
}

/// Prints the selected results (or losses).
pub fn run(args: &HistoryArgs) -> anyhow::Result<()> {
    let db = store_path(args.db.as_deref(), args.config.as_deref())?;
    let reader = StoreReader::open(&db)?;
    if args.losses {
        return print_losses(&reader, args);
    }
    let filter = HistoryFilter {
        since_us: args.since,
        until_us: args.until,
        recipe_id: args.recipe,
        failed_only: args.failed,
        limit: args.limit,
    };
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let printed = if args.json {
        print(&reader, &filter, |record| {
            serde_json::to_writer(&mut out, &record)?;
            writeln!(out)?;
            Ok(())
        })
    } else if args.csv {
        let style = CsvStyle::of(args);
        let mut csv = csv::WriterBuilder::new()
            .delimiter(args.separator)
            .from_writer(&mut out);
        let stations = reader.profile_stations(&filter)?;
        csv.write_record(csv_header(&style, stations))?;
        let printed = print(&reader, &filter, |record| {
            csv.write_record(csv_row(&record, &style, stations))?;
            Ok(())
        });
        csv.flush()?;
        printed
    } else {
        writeln!(out, "{}", table_header())?;
        let mut rows = 0usize;
        let printed = print(&reader, &filter, |record| {
            rows += 1;
            writeln!(out, "{}", table_row(&record))?;
            Ok(())
        });
        if printed.is_ok() {
            writeln!(out, "{rows} results")?;
            // People reading the table learn of results the history lacks; the JSON and CSV
            // stay results only (their format is a contract).
            let losses = reader.losses(args.since, args.until, None)?;
            if let Some(line) = losses_note(&losses) {
                writeln!(out, "{line}")?;
            }
        }
        printed
    };
    printed?;
    out.flush().context("stdout")
}

/// `--losses`: the recorded losses, as a table, JSON lines or CSV.
fn print_losses(reader: &StoreReader, args: &HistoryArgs) -> anyhow::Result<()> {
    let losses = reader.losses(args.since, args.until, args.limit)?;
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let written = (|| -> anyhow::Result<()> {
        if args.json {
            for loss in &losses {
                serde_json::to_writer(&mut out, loss)?;
                writeln!(out)?;
            }
        } else if args.csv {
            let mut csv = csv::WriterBuilder::new()
                .delimiter(args.separator)
                .from_writer(&mut out);
            csv.write_record(LOSS_COLUMNS)?;
            for loss in &losses {
                csv.write_record(loss_row(loss))?;
            }
            csv.flush()?;
        } else {
            writeln!(
                out,
                "{:<24} {:<16} {:>8} {:>21} {:>11} {:>6}  run",
                "recorded (UTC)", "cause", "results", "row ids", "seqs", "events"
            )?;
            for loss in &losses {
                let recorded: String = loss.recorded.chars().take(23).collect();
                writeln!(
                    out,
                    "{recorded:<24} {:<16} {:>8} {:>21} {:>11} {:>6}  {}",
                    loss.cause,
                    loss.rows,
                    format!("{}–{}", loss.first_row_id, loss.last_row_id),
                    format!("{}–{}", loss.first_seq, loss.last_seq),
                    loss.events,
                    loss.run_id
                )?;
            }
            let results: u64 = losses.iter().map(|l| l.rows).sum();
            writeln!(out, "{} losses, {results} results", losses.len())?;
        }
        Ok(())
    })();
    written.context("writing the losses to stdout")?;
    out.flush().context("stdout")
}

/// The CSV columns of `--losses --csv`, in [`loss_row`]'s order.
const LOSS_COLUMNS: [&str; 10] = [
    "id",
    "run_id",
    "recorded",
    "cause",
    "rows",
    "first_row_id",
    "last_row_id",
    "first_seq",
    "last_seq",
    "events",
];

fn loss_row(l: &LossRecord) -> [String; 10] {
    [
        l.id.to_string(),
        l.run_id.clone(),
        l.recorded.clone(),
        l.cause.clone(),
        l.rows.to_string(),
        l.first_row_id.to_string(),
        l.last_row_id.to_string(),
        l.first_seq.to_string(),
        l.last_seq.to_string(),
        l.events.to_string(),
    ]
}

/// The table's last line when losses were recorded in the period: how many results, by cause.
fn losses_note(losses: &[LossRecord]) -> Option<String> {
    if losses.is_empty() {
        return None;
    }
    let mut by_cause: Vec<(&str, u64)> = Vec::new();
    for loss in losses {
        match by_cause.iter_mut().find(|(cause, _)| *cause == loss.cause) {
            Some((_, rows)) => *rows += loss.rows,
            None => by_cause.push((&loss.cause, loss.rows)),
        }
    }
    let total: u64 = by_cause.iter().map(|(_, rows)| rows).sum();
    let causes: Vec<String> = by_cause
        .iter()
        .map(|(cause, rows)| format!("{rows} {cause}"))
        .collect();
    Some(format!(
        "and {total} results lost, recorded in this period ({}): see `treadgauge history --losses`",
        causes.join(", ")
    ))
}

/// Calls `each` with every selected record; the store's errors name the file.
fn print(
    reader: &StoreReader,
    filter: &HistoryFilter,
    each: impl FnMut(ResultRecord) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    match reader.for_each_record(filter, each) {
        Ok(()) => Ok(()),
        Err(HistoryError::Store(err)) => Err(err.into()),
        Err(HistoryError::Each(err)) => Err(err.context("writing the history to stdout")),
    }
}

/// The CSV columns in order, each with its value in `r` (empty without a record: the
/// header), so that the header and the rows can never disagree. Each measurand has the same
/// group of columns, named after it (`length_mm`, `width_grade`, …). With profiled results in
/// the selection (`stations` > 0) the profile's columns follow, one thickness per station
/// (`station_1_mm` … in the recipe's order); a slab-only selection has none, as before.
fn csv_columns(
    r: Option<&ResultRecord>,
    style: &CsvStyle,
    stations: usize,
) -> Vec<(String, String)> {
    let mut columns = CsvColumns {
        record: r,
        style,
        out: Vec::new(),
    };
    columns.put("id", &|r| r.id.to_string());
    columns.put("run_id", &|r| r.run_id.clone());
    columns.put("seq", &|r| r.seq.to_string());
    columns.put("piece_no", &|r| r.piece_no.to_string());
    columns.put("piece_tag", &|r| r.piece_tag.to_string());
    columns.put(style.time_column(), &|r| style.time(r));
    columns.per_measurand_number("mm", |r, m| opt(r.values_mm.0[m]));
    columns.put("pass", &|r| r.pass.to_string());
    columns.put("valid", &|r| r.valid.to_string());
    columns.put("grades", &|r| {
        let grades: Vec<String> = r.grades.measurands.values().map(u8::to_string).collect();
        grades.join("/")
    });
    columns.per_measurand("grade", |r, m| r.grades.measurands[m].to_string());
    columns.put("overall_grade", &|r| r.grades.overall.to_string());
    columns.per_measurand_number("dev_mm", |r, m| opt(r.deviation_mm[m]));
    columns.put("failures", &|r| r.failures.join(" "));
    columns.put("quality", &|r| r.quality.to_string());
    columns.put("flags", &|r| r.flags.join(" "));
    columns.put("frames_used", &|r| r.frames_used.to_string());
    columns.per_measurand_number("spread_mm", |r, m| um(r.spread_mm[m]));
    columns.put("recipe_id", &|r| r.recipe_id.to_string());
    columns.put("recipe_name", &|r| {
        opt(r.recipe.as_ref().map(|recipe| recipe.name.clone()))
    });
    columns.per_measurand_number("nominal_mm", |r, m| {
        opt(r.recipe.as_ref().map(|recipe| recipe.spec(m).nominal_mm))
    });
    columns.put("master", &|r| opt(r.master.clone()));
    columns.put("calibration", &|r| opt(r.calibration.clone()));
    columns.put("evidence_report", &|r| opt(r.evidence_report.clone()));
    columns.put("evidence_cloud", &|r| opt(r.evidence_cloud.clone()));
    if stations > 0 {
        profile_columns(&mut columns, stations);
    }
    columns.out
}

/// The profile's CSV columns (empty in a slab's row).
fn profile_columns(columns: &mut CsvColumns<'_>, stations: usize) {
    let style = columns.style;
    let number = |value: fn(&ProfileRecord) -> Option<f64>| {
        move |r: &ResultRecord| style.number(opt(r.profile.as_ref().and_then(value)))
    };
    columns.put("profile_pass", &|r| opt(r.profile.as_ref().map(|p| p.pass)));
    columns.put("base_width_mm", &number(|p| p.base_width_mm));
    columns.put("cap_width_mm", &number(|p| p.cap_width_mm));
    columns.put("area_mm2", &number(|p| p.area_mm2));
    columns.put("rms_to_nominal_mm", &number(|p| p.rms_to_nominal_mm));
    columns.put("skive_lead_deg", &number(|p| p.skive_deg[0]));
    columns.put("skive_trail_deg", &number(|p| p.skive_deg[1]));
    columns.put("length_base_mm", &number(|p| p.length_base_mm));
    columns.put("volume_cm3", &number(|p| p.volume_cm3));
    columns.put("mass_g", &number(|p| p.mass_g));
    // Station numbers from 1, as people count them on a drawing.
    columns.put("stations_failed", &|r| {
        let failed: Vec<String> = r
            .profile
            .iter()
            .flat_map(|p| {
                p.stations
                    .iter()
                    .enumerate()
                    .filter(|(_, s)| !s.pass)
                    .map(|(k, _)| (k + 1).to_string())
            })
            .collect();
        failed.join(" ")
    });
    for k in 0..stations {
        columns.put(&format!("station_{}_mm", k + 1), &|r| {
            style.number(opt(r
                .profile
                .as_ref()
                .and_then(|p| p.stations.get(k))
                .and_then(|s| s.thickness_mm)))
        });
    }
}

/// The CSV columns as they are listed: their names, and their values when there is a record.
struct CsvColumns<'a> {
    record: Option<&'a ResultRecord>,
    style: &'a CsvStyle,
    out: Vec<(String, String)>,
}

impl CsvColumns<'_> {
    fn put(&mut self, name: &str, value: &dyn Fn(&ResultRecord) -> String) {
        let value = self.record.map(value).unwrap_or_default();
        self.out.push((name.to_owned(), value));
    }

    /// One column per measurand, `<name>_<suffix>`.
    fn per_measurand(&mut self, suffix: &str, value: fn(&ResultRecord, Measurand) -> String) {
        for m in Measurand::ALL {
            self.put(&format!("{}_{suffix}", m.name()), &|r| value(r, m));
        }
    }

    /// As [`Self::per_measurand`], for numbers with a fraction (the decimal mark applies).
    fn per_measurand_number(
        &mut self,
        suffix: &str,
        value: fn(&ResultRecord, Measurand) -> String,
    ) {
        let style = self.style;
        for m in Measurand::ALL {
            self.put(&format!("{}_{suffix}", m.name()), &|r| {
                style.number(value(r, m))
            });
        }
    }
}

fn opt<T: ToString>(value: Option<T>) -> String {
    value.map_or_else(String::new, |v| v.to_string())
}

/// mm to the µm, as the PLC gives the dimensions.
fn um(value: Option<f64>) -> String {
    value.map_or_else(String::new, |v| format!("{v:.3}"))
}

/// The CSV header.
fn csv_header(style: &CsvStyle, stations: usize) -> Vec<String> {
    csv_columns(None, style, stations)
        .into_iter()
        .map(|(name, _)| name)
        .collect()
}

/// A record's CSV row: numbers as numbers, lists space-separated, absent values empty.
fn csv_row(r: &ResultRecord, style: &CsvStyle, stations: usize) -> Vec<String> {
    csv_columns(Some(r), style, stations)
        .into_iter()
        .map(|(_, value)| value)
        .collect()
}

/// The table's column per measurand, in [`Measurand::ALL`]'s order: width and heading.
const TABLE_COLUMNS: [(usize, &str); Measurand::COUNT] =
    [(8, "length"), (7, "width"), (6, "thick")];

fn table_header() -> String {
    let names: Vec<String> = TABLE_COLUMNS
        .iter()
        .map(|(width, name)| format!("{name:>width$}"))
        .collect();
    format!(
        "{:<24} {:>5} {:>7} {} {:<4} {:<5} {:>4} {:>6}  failures / flags",
        "time (UTC)",
        "seq",
        "piece",
        names.join(" "),
        "pass",
        "grade",
        "q",
        "recipe"
    )
}

fn table_row(r: &ResultRecord) -> String {
    let mm = |v: Option<f64>, width: usize| {
        v.map_or(format!("{:>width$}", "-"), |v| format!("{v:>width$.2}"))
    };
    // Milliseconds are enough for people; the full stamp is in --json and --csv.
    let time: String = r.time.chars().take(23).collect();
    let notes: Vec<&str> = r
        .failures
        .iter()
        .chain(&r.flags)
        .map(String::as_str)
        .collect();
    let values: Vec<String> = Measurand::ALL
        .into_iter()
        .zip(TABLE_COLUMNS)
        .map(|(m, (width, _))| mm(r.values_mm.0[m], width))
        .collect();
    let grades: String = r.grades.measurands.values().map(u8::to_string).collect();
    format!(
        "{time:<24} {:>5} {:>7} {} {:<4} {grades:<5} {:>4} {:>6}  {}",
        r.seq,
        r.piece_no,
        values.join(" "),
        if r.pass { "PASS" } else { "FAIL" },
        r.quality,
        r.recipe_id,
        notes.join(" ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_and_dates_parse_and_a_date_spans_its_day() {
        let day = since_us("2026-12-15").expect("date");
        assert_eq!(day, since_us("2026-12-15T00:00:00Z").expect("rfc 3339"));
        assert_eq!(until_us("2026-12-15").expect("date") - day, 86_400_000_000);
        assert_eq!(
            since_us("2026-12-15T01:00:00+01:00").expect("offset"),
            day,
            "an offset is honoured"
        );
        let err = since_us("yesterday").expect_err("not a time");
        assert!(err.contains("`yesterday`"), "{err}");
    }

    #[test]
    fn the_tables_last_line_counts_the_losses_by_cause() {
        let loss = |cause: &str, rows: u64| LossRecord {
            id: 1,
            run_id: "b".into(),
            recorded: "2026-12-25T06:00:00.000000Z".into(),
            recorded_us: 0,
            cause: cause.into(),
            rows,
            first_row_id: 1,
            last_row_id: rows as i64,
            first_seq: 1,
            last_seq: rows as u16,
            events: 0,
        };
        assert_eq!(losses_note(&[]), None);
        let note = losses_note(&[
            loss("mqtt_backlog", 500),
            loss("behind_mark", 7),
            loss("mqtt_backlog", 200),
        ])
        .expect("a note");
        assert_eq!(
            note,
            "and 707 results lost, recorded in this period (700 mqtt_backlog, 7 behind_mark): \
             see `treadgauge history --losses`"
        );
        assert_eq!(loss_row(&loss("x", 2)).len(), LOSS_COLUMNS.len());
    }
}
