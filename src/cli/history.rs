//! `treadgauge history`: the results a store holds, filtered by time, recipe and verdict, as a
//! table for people, one JSON object per line (`ResultRecord`, the history's contract) or CSV
//! with a header (flat columns a spreadsheet opens). Reads the store read-only, so it runs
//! beside the daemon.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context as _;

use crate::store::{HistoryError, HistoryFilter, ResultRecord, StoreReader};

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

/// Prints the selected results.
pub fn run(args: &HistoryArgs) -> anyhow::Result<()> {
    let reader = StoreReader::open(&args.db)?;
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
        csv.write_record(CSV_HEADER)?;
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
        }
        printed
    };
    printed?;
    out.flush().context("stdout")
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

/// The CSV columns, in order.
const CSV_HEADER: [&str; 35] = [
    "id",
    "boot_id",
    "seq",
    "piece_no",
    "piece_tag",
    "time",
    "length_mm",
    "width_mm",
    "thickness_mm",
    "pass",
    "valid",
    "grades",
    "length_grade",
    "width_grade",
    "thickness_grade",
    "overall_grade",
    "length_dev_mm",
    "width_dev_mm",
    "thickness_dev_mm",
    "failures",
    "quality",
    "flags",
    "frames_used",
    "length_spread_mm",
    "width_spread_mm",
    "thickness_spread_mm",
    "recipe_id",
    "recipe_name",
    "length_nominal_mm",
    "width_nominal_mm",
    "thickness_nominal_mm",
    "master",
    "calibration",
    "evidence_report",
    "evidence_cloud",
];

fn opt<T: ToString>(value: Option<T>) -> String {
    value.map_or_else(String::new, |v| v.to_string())
}

/// mm to the µm, as the PLC gives the dimensions.
fn um(value: Option<f64>) -> String {
    value.map_or_else(String::new, |v| format!("{v:.3}"))
}

/// A record's CSV row: numbers as numbers, lists space-separated, absent values empty.
fn csv_row(r: &ResultRecord) -> [String; 35] {
    let g = &r.grades;
    let nominal = |f: fn(&crate::verdict::Recipe) -> f64| opt(r.recipe.as_ref().map(f));
    [
        r.id.to_string(),
        r.boot_id.clone(),
        r.seq.to_string(),
        r.piece_no.to_string(),
        r.piece_tag.to_string(),
        r.time.clone(),
        opt(r.length_mm),
        opt(r.width_mm),
        opt(r.thickness_mm),
        r.pass.to_string(),
        r.valid.to_string(),
        format!("{}/{}/{}", g.length, g.width, g.thickness),
        g.length.to_string(),
        g.width.to_string(),
        g.thickness.to_string(),
        g.overall.to_string(),
        opt(r.deviation_mm.length),
        opt(r.deviation_mm.width),
        opt(r.deviation_mm.thickness),
        r.failures.join(" "),
        r.quality.to_string(),
        r.flags.join(" "),
        r.frames_used.to_string(),
        um(r.spread_mm.length),
        um(r.spread_mm.width),
        um(r.spread_mm.thickness),
        r.recipe_id.to_string(),
        opt(r.recipe.as_ref().map(|recipe| recipe.name.clone())),
        nominal(|recipe| recipe.length.nominal_mm),
        nominal(|recipe| recipe.width.nominal_mm),
        nominal(|recipe| recipe.thickness.nominal_mm),
        opt(r.master.clone()),
        opt(r.calibration.clone()),
        opt(r.evidence_report.clone()),
        opt(r.evidence_cloud.clone()),
    ]
}

fn table_header() -> String {
    format!(
        "{:<24} {:>5} {:>7} {:>8} {:>7} {:>6} {:<4} {:<5} {:>4} {:>6}  failures / flags",
        "time (UTC)", "seq", "piece", "length", "width", "thick", "pass", "grade", "q", "recipe"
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
    format!(
        "{time:<24} {:>5} {:>7} {} {} {} {:<4} {}{}{}   {:>4} {:>6}  {}",
        r.seq,
        r.piece_no,
        mm(r.length_mm, 8),
        mm(r.width_mm, 7),
        mm(r.thickness_mm, 6),
        if r.pass { "PASS" } else { "FAIL" },
        r.grades.length,
        r.grades.width,
        r.grades.thickness,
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
}
