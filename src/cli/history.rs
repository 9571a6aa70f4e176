//! `treadgauge history`: the results a store holds, filtered by time, recipe and verdict, as a
//! table for people, one JSON object per line (`ResultRecord`, the history's contract) or CSV
//! with a header (flat columns a spreadsheet opens); with `--losses`, the results the store
//! knows it lost (table `losses`, `LossRecord`), which the results table also counts in its
//! last line. Reads the store read-only, so it runs beside the daemon.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context as _;

use crate::measurand::Measurand;
use crate::store::{HistoryError, HistoryFilter, LossRecord, ResultRecord, StoreReader};

/// Options of `treadgauge history`.
#[derive(Debug, Clone, clap::Args)]
pub struct HistoryArgs {
    /// The result store (`[store] path` of the daemon's configuration).
    #[arg(long, value_name = "FILE")]
    pub db: PathBuf,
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
    /// The store's recorded losses instead of results: results numbered that a damaged store
    /// does not hold (`behind_mark`), dropped from a full spill (`spill_overflow`), or pruned
    /// before a sink delivered them (`mqtt_backlog`); `--since`/`--until` select when they
    /// were recorded, `--limit` the newest N.
    #[arg(long, conflicts_with_all = ["recipe", "failed"])]
    pub losses: bool,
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
    let reader = StoreReader::open(&args.db)?;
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
        let mut csv = csv::Writer::from_writer(&mut out);
        csv.write_record(csv_header())?;
        let printed = print(&reader, &filter, |record| {
            csv.write_record(csv_row(&record))?;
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
            let mut csv = csv::Writer::from_writer(&mut out);
            csv.write_record(LOSS_COLUMNS)?;
            for loss in &losses {
                csv.write_record(loss_row(loss))?;
            }
            csv.flush()?;
        } else {
            writeln!(
                out,
                "{:<24} {:<16} {:>8} {:>21} {:>11} {:>6}  boot",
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
                    loss.boot_id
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
    "boot_id",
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
        l.boot_id.clone(),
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
/// group of columns, named after it (`length_mm`, `width_grade`, …).
fn csv_columns(r: Option<&ResultRecord>) -> Vec<(String, String)> {
    let mut columns = CsvColumns {
        record: r,
        out: Vec::new(),
    };
    columns.put("id", &|r| r.id.to_string());
    columns.put("boot_id", &|r| r.boot_id.clone());
    columns.put("seq", &|r| r.seq.to_string());
    columns.put("piece_no", &|r| r.piece_no.to_string());
    columns.put("piece_tag", &|r| r.piece_tag.to_string());
    columns.put("time", &|r| r.time.clone());
    columns.per_measurand("mm", |r, m| opt(r.values_mm.0[m]));
    columns.put("pass", &|r| r.pass.to_string());
    columns.put("valid", &|r| r.valid.to_string());
    columns.put("grades", &|r| {
        let grades: Vec<String> = r.grades.measurands.values().map(u8::to_string).collect();
        grades.join("/")
    });
    columns.per_measurand("grade", |r, m| r.grades.measurands[m].to_string());
    columns.put("overall_grade", &|r| r.grades.overall.to_string());
    columns.per_measurand("dev_mm", |r, m| opt(r.deviation_mm[m]));
    columns.put("failures", &|r| r.failures.join(" "));
    columns.put("quality", &|r| r.quality.to_string());
    columns.put("flags", &|r| r.flags.join(" "));
    columns.put("frames_used", &|r| r.frames_used.to_string());
    columns.per_measurand("spread_mm", |r, m| um(r.spread_mm[m]));
    columns.put("recipe_id", &|r| r.recipe_id.to_string());
    columns.put("recipe_name", &|r| {
        opt(r.recipe.as_ref().map(|recipe| recipe.name.clone()))
    });
    columns.per_measurand("nominal_mm", |r, m| {
        opt(r.recipe.as_ref().map(|recipe| recipe.spec(m).nominal_mm))
    });
    columns.put("master", &|r| opt(r.master.clone()));
    columns.put("calibration", &|r| opt(r.calibration.clone()));
    columns.put("evidence_report", &|r| opt(r.evidence_report.clone()));
    columns.put("evidence_cloud", &|r| opt(r.evidence_cloud.clone()));
    columns.out
}

/// The CSV columns as they are listed: their names, and their values when there is a record.
struct CsvColumns<'a> {
    record: Option<&'a ResultRecord>,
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
}

fn opt<T: ToString>(value: Option<T>) -> String {
    value.map_or_else(String::new, |v| v.to_string())
}

/// mm to the µm, as the PLC gives the dimensions.
fn um(value: Option<f64>) -> String {
    value.map_or_else(String::new, |v| format!("{v:.3}"))
}

/// The CSV header.
fn csv_header() -> Vec<String> {
    csv_columns(None)
        .into_iter()
        .map(|(name, _)| name)
        .collect()
}

/// A record's CSV row: numbers as numbers, lists space-separated, absent values empty.
fn csv_row(r: &ResultRecord) -> Vec<String> {
    csv_columns(Some(r))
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
            boot_id: "b".into(),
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
