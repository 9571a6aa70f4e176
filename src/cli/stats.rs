//! `treadgauge stats`: process capability and control charts from the results history. Reads
//! the store read-only (beside a running daemon), selects by recipe, by time or the newest N,
//! and per dimension prints n, mean, s within and overall, Cp, Cpk, Pp, Ppk against the
//! limits pass/fail uses (the recipe's required grade, or its absolute limits; the output says
//! which), the pieces outside them, the share of pieces per grade and the I-MR chart's limits
//! with the points beyond them and the points the Western Electric run rules flag; `--plot`
//! writes the charts as PNG and SVG, by piece or by time (`--x-axis`). The store is named
//! by `--db` or found from the daemon's configuration (`--config`). The statistics are
//! [`crate::capability::spc`], the pictures [`crate::render::spc_plot`].

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::Serialize;

use crate::capability::run_rules::RunRule;
use crate::capability::spc::{
    Capability, GradeShares, IndividualsChart, SpecLimits, capability, individuals_chart,
    out_of_spec, spec_limits_mm,
};
use crate::cli::history::{readable_time, store_path};
use crate::measurand::{Measurand, PerMeasurand};
use crate::render::spc_plot::{ControlLines, SpcSeries, TimeAxis, write_spc_plots};
use crate::store::{HistoryFilter, ResultRecord, StoreReader};
use crate::verdict::Recipe;

/// Options of `treadgauge stats`.
#[derive(Debug, Clone, clap::Args)]
pub struct StatsArgs {
    /// The store file (`[store] path` of the daemon's configuration); opened read-only.
    #[arg(long, value_name = "FILE", required_unless_present = "config")]
    pub db: Option<PathBuf>,
    /// The daemon's configuration file: the store is its `[store] path`.
    #[arg(long, value_name = "FILE", conflicts_with = "db")]
    pub config: Option<PathBuf>,
    /// Only the results of this recipe id (required when the selection holds several).
    #[arg(long, value_name = "ID")]
    pub recipe: Option<u16>,
    /// Only the newest N results (of the recipe, if given).
    #[arg(long, value_name = "N", conflicts_with = "since")]
    pub last: Option<usize>,
    /// Only the results whose frame is at or after TIME, RFC 3339 (e.g.
    /// `2026-12-15T06:00:00Z` or `2026-12-15T07:00:00+01:00`).
    #[arg(long, value_name = "TIME", value_parser = parse_time)]
    pub since: Option<jiff::Timestamp>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write each dimension's control chart and histogram as DIR/<dimension>_imr.png and
    /// DIR/<dimension>_hist.png, and the same as .svg (DIR is created if needed).
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
    /// The charts' x axis: the pieces' numbers in production order, or their times (round
    /// clock times, the date in the axis title, pauses left as gaps).
    #[arg(long, value_enum, default_value_t = XAxis::Piece, requires = "plot")]
    pub x_axis: XAxis,
    /// With `--x-axis time`: label the clock in the local time zone (`TZ`) instead of UTC.
    #[arg(long)]
    pub local_time: bool,
}

/// What the charts' x axis shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum XAxis {
    /// The piece numbers.
    Piece,
    /// The frames' times.
    Time,
}

fn parse_time(text: &str) -> Result<jiff::Timestamp, String> {
    text.parse::<jiff::Timestamp>()
        .map_err(|e| format!("`{text}` is not an RFC 3339 time such as 2026-12-15T06:00:00Z: {e}"))
}

/// A point beyond a control limit, with what finds the piece in the history.
#[derive(Debug, Clone, Serialize)]
pub struct BeyondPoint {
    /// Its position among the dimension's values (0-based, production order).
    pub index: usize,
    /// The store's row id (`history` shows it).
    pub id: i64,
    pub piece_no: u32,
    pub seq: u16,
    /// The frame's time, RFC 3339.
    pub time: String,
    /// The individual value (I chart) or the moving range ending at it (MR chart), mm.
    pub value_mm: f64,
}

/// The I-MR chart's limits and the points beyond them.
#[derive(Debug, Clone, Serialize)]
pub struct ImrReport {
    /// Centre line, mm.
    pub center: f64,
    pub ucl: f64,
    pub lcl: f64,
    /// Average moving range, mm.
    pub mr_center: f64,
    pub mr_ucl: f64,
    /// Individuals outside LCL..UCL.
    pub beyond: Vec<BeyondPoint>,
    /// Moving ranges above the MR UCL (each at the later of its two pieces).
    pub mr_beyond: Vec<BeyondPoint>,
    /// The Western Electric run rules 1–4 on the individuals (σ = MR̄ / 1.128): per rule the
    /// pieces it flags.
    pub run_rules: Vec<RunRuleReport>,
}

/// One Western Electric rule's findings.
#[derive(Debug, Clone, Serialize)]
pub struct RunRuleReport {
    /// 1–4.
    pub rule: u8,
    /// What it tests (`2 of 3 beyond 2 sigma, same side`).
    pub test: &'static str,
    /// Points flagged (each at the point that completes the pattern).
    pub count: usize,
    /// Their piece numbers, in production order.
    pub piece_no: Vec<u32>,
}

/// Grades 1–4 and invalid, as counts or shares.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PerGrade<T> {
    #[serde(rename = "1")]
    pub grade1: T,
    #[serde(rename = "2")]
    pub grade2: T,
    #[serde(rename = "3")]
    pub grade3: T,
    #[serde(rename = "4")]
    pub grade4: T,
    pub invalid: T,
}

/// One dimension's statistics, as `--json` prints them (`null` where a figure cannot be made:
/// fewer than 2 values, or σ = 0 for an index).
#[derive(Debug, Clone, Serialize)]
pub struct DimensionStats {
    /// Valid values.
    pub n: usize,
    /// Mean, mm.
    pub mean: Option<f64>,
    /// Overall (sample) standard deviation, mm.
    pub sd: Option<f64>,
    /// Within standard deviation MR̄ / 1.128, mm.
    pub sd_within: Option<f64>,
    pub cp: Option<f64>,
    pub cpk: Option<f64>,
    pub pp: Option<f64>,
    pub ppk: Option<f64>,
    pub nominal_mm: f64,
    /// What the limits are: `grade 2 (+-2.5 %)` (the recipe's required grade) or `recipe
    /// limits (absolute)` (its `lower_mm`/`upper_mm`).
    pub limits: String,
    /// Lower specification limit, mm (`null` when the recipe sets only an upper one).
    pub lsl_mm: f64,
    /// Upper specification limit, mm (`null` when the recipe sets only a lower one).
    pub usl_mm: f64,
    /// The valid pieces outside LSL..USL (the ones pass/fail rejects on this dimension).
    pub out_of_spec: Vec<BeyondPoint>,
    /// Pieces per grade (all pieces of the selection; invalid pieces count as invalid).
    pub grade_count: PerGrade<usize>,
    /// The same as shares 0–1.
    pub grade_share: PerGrade<f64>,
    pub imr: Option<ImrReport>,
}

/// The whole report, as `--json` prints it.
#[derive(Debug, Clone, Serialize)]
pub struct StatsReport {
    /// The store file.
    pub db: String,
    pub recipe_id: u16,
    pub recipe_name: String,
    /// Results in the selection.
    pub pieces: usize,
    /// Of these, invalid (or judged against no recipe): counted, not in the statistics.
    pub invalid: usize,
    /// The first and last frame times of the selection, RFC 3339.
    pub first_time: String,
    pub last_time: String,
    /// One per measurand, keyed by its name.
    #[serde(flatten)]
    pub measurands: PerMeasurand<DimensionStats>,
    /// A profiled tread's stations (absent for slabs): capability of each station's
    /// thickness against its own tolerance.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub stations: Vec<StationStats>,
}

/// One station of a profiled tread across the selection: its thickness's capability against
/// nominal ± the station's tolerance (the limits its pass/fail uses).
#[derive(Debug, Clone, Serialize)]
pub struct StationStats {
    /// Station number from 1, in the recipe's order.
    pub station: usize,
    /// Offset from the centre line, mm.
    pub offset_mm: f64,
    /// Nominal thickness there, mm (measured − deviation, as the daemon judged it).
    pub nominal_mm: f64,
    /// ± tolerance, mm.
    pub tolerance_mm: f64,
    /// Pieces with the station measured.
    pub n: usize,
    /// Of all profiled pieces, those whose station failed (not measured counts).
    pub failed: usize,
    /// Mean, s within and overall, Cp, Cpk, Pp, Ppk; `None` with fewer than 2 values.
    pub capability: Option<Capability>,
}

/// The per-station statistics of the selection's profiled results (none for slabs).
fn station_stats(records: &[ResultRecord]) -> Vec<StationStats> {
    let profiles: Vec<&crate::store::ProfileRecord> =
        records.iter().filter_map(|r| r.profile.as_ref()).collect();
    let count = profiles.iter().map(|p| p.stations.len()).max().unwrap_or(0);
    (0..count)
        .filter_map(|k| {
            let at: Vec<_> = profiles.iter().filter_map(|p| p.stations.get(k)).collect();
            let first = at.first()?;
            let nominal_mm = at
                .iter()
                .find_map(|s| Some(s.thickness_mm? - s.deviation_mm?))?;
            let values: Vec<f64> = at.iter().filter_map(|s| s.thickness_mm).collect();
            let (lower, upper) = (
                nominal_mm - first.tolerance_mm,
                nominal_mm + first.tolerance_mm,
            );
            Some(StationStats {
                station: k + 1,
                offset_mm: first.offset_mm,
                nominal_mm,
                tolerance_mm: first.tolerance_mm,
                n: values.len(),
                failed: at.iter().filter(|s| !s.pass).count(),
                capability: capability(&values, lower, upper),
            })
        })
        .collect()
}

/// The one recipe (by its nominals) the selection was judged against; several is an error
/// listing their ids, as is one id whose nominals changed within the selection.
fn single_recipe(records: &[ResultRecord], db: &Path) -> anyhow::Result<Recipe> {
    let mut found: BTreeMap<u16, Vec<&Recipe>> = BTreeMap::new();
    for recipe in records.iter().filter_map(|r| r.recipe.as_ref()) {
        let versions = found.entry(recipe.id).or_default();
        let nominals = |r: &Recipe| r.specs.map(|spec| spec.nominal_mm);
        if !versions.iter().any(|v| nominals(v) == nominals(recipe)) {
            versions.push(recipe);
        }
    }
    let ids: Vec<String> = found.keys().map(u16::to_string).collect();
    let mut recipes = found.into_values();
    match (recipes.next(), recipes.next()) {
        (None, _) => bail!(
            "{}: no result in the selection was judged against a recipe, so there are no limits",
            db.display()
        ),
        (Some(_), Some(_)) => bail!(
            "{}: the selection holds results of recipes {}; capability against mixed limits is \
             meaningless: choose one with --recipe ID",
            db.display(),
            ids.join(", ")
        ),
        (Some(versions), None) => match versions.as_slice() {
            [one] => Ok((*one).clone()),
            [first, ..] => bail!(
                "{}: recipe {} changed its nominal sizes within the selection; narrow it with \
                 --since or --last to one version",
                db.display(),
                first.id
            ),
            [] => bail!("{}: no recipe", db.display()),
        },
    }
}

/// A record that enters the statistics.
fn usable(record: &ResultRecord) -> bool {
    record.valid && record.recipe.is_some()
}

fn value_of(record: &ResultRecord, dimension: Measurand) -> Option<f64> {
    record.values_mm.0[dimension]
}

fn grade_of(record: &ResultRecord, dimension: Measurand) -> u8 {
    if !usable(record) {
        return 0;
    }
    record.grades.measurands[dimension]
}

/// A dimension's valid values in production order, each with the record it came from.
fn values(records: &[ResultRecord], dimension: Measurand) -> Vec<(f64, &ResultRecord)> {
    records
        .iter()
        .filter(|r| usable(r))
        .filter_map(|r| value_of(r, dimension).map(|v| (v, r)))
        .collect()
}

fn per_grade<T: Copy>(of: impl Fn(u8) -> T) -> PerGrade<T> {
    PerGrade {
        grade1: of(1),
        grade2: of(2),
        grade3: of(3),
        grade4: of(4),
        invalid: of(0),
    }
}

fn point(points: &[(f64, &ResultRecord)], index: usize, value_mm: f64) -> BeyondPoint {
    let record = points[index].1;
    BeyondPoint {
        index,
        id: record.id,
        piece_no: record.piece_no,
        seq: record.seq,
        time: record.time.clone(),
        value_mm,
    }
}

fn imr_report(points: &[(f64, &ResultRecord)]) -> Option<ImrReport> {
    let values: Vec<f64> = points.iter().map(|p| p.0).collect();
    let chart = individuals_chart(&values)?;
    let point = |index: usize, value_mm: f64| point(points, index, value_mm);
    Some(ImrReport {
        center: chart.center,
        ucl: chart.ucl,
        lcl: chart.lcl,
        mr_center: chart.mr_center,
        mr_ucl: chart.mr_ucl,
        beyond: chart.beyond.iter().map(|&i| point(i, values[i])).collect(),
        mr_beyond: (chart.mr_beyond.iter())
            .map(|&i| point(i, (values[i] - values[i - 1]).abs()))
            .collect(),
        run_rules: RunRule::ALL
            .map(|rule| {
                let flagged = chart.run_rules.of(rule);
                RunRuleReport {
                    rule: rule.number(),
                    test: rule.describe(),
                    count: flagged.len(),
                    piece_no: flagged.iter().map(|&i| points[i].1.piece_no).collect(),
                }
            })
            .into(),
    })
}

fn dimension_stats(
    records: &[ResultRecord],
    recipe: &Recipe,
    dimension: Measurand,
) -> DimensionStats {
    let points = values(records, dimension);
    let limits = spec_limits_mm(recipe, dimension);
    let (lsl_mm, usl_mm) = (limits.lower, limits.upper);
    let just_values: Vec<f64> = points.iter().map(|p| p.0).collect();
    let c = capability(&just_values, lsl_mm, usl_mm);
    let outside = out_of_spec(&just_values, lsl_mm, usl_mm);
    let grades = GradeShares::of(records.iter().map(|r| grade_of(r, dimension)));
    DimensionStats {
        n: points.len(),
        mean: c.map(|c| c.mean),
        sd: c.map(|c| c.sd_overall),
        sd_within: c.map(|c| c.sd_within),
        cp: c.and_then(|c| c.cp),
        cpk: c.and_then(|c| c.cpk),
        pp: c.and_then(|c| c.pp),
        ppk: c.and_then(|c| c.ppk),
        nominal_mm: recipe.spec(dimension).nominal_mm,
        limits: limits.describe(),
        lsl_mm,
        usl_mm,
        out_of_spec: (outside.iter())
            .map(|&i| point(&points, i, just_values[i]))
            .collect(),
        grade_count: per_grade(|g| grades.counts[usize::from(g)]),
        grade_share: per_grade(|g| grades.share(g).unwrap_or(0.0)),
        imr: imr_report(&points),
    }
}

/// The statistics of `records` (the selection, in production order, read from `db`) against
/// the limits `recipe` passes pieces within.
pub fn report(records: &[ResultRecord], recipe: &Recipe, db: &Path) -> StatsReport {
    let measurands = PerMeasurand::from_fn(|m| dimension_stats(records, recipe, m));
    let time = |r: Option<&ResultRecord>| r.map(|r| r.time.clone()).unwrap_or_default();
    StatsReport {
        db: db.display().to_string(),
        recipe_id: recipe.id,
        recipe_name: recipe.name.clone(),
        pieces: records.len(),
        invalid: records.iter().filter(|r| !usable(r)).count(),
        first_time: time(records.first()),
        last_time: time(records.last()),
        measurands,
        stations: station_stats(records),
    }
}

/// Reads the selection from the store, read-only.
fn select(args: &StatsArgs, db: &Path) -> anyhow::Result<Vec<ResultRecord>> {
    let reader = StoreReader::open(db)?;
    let records = reader.history(&HistoryFilter {
        since_us: args.since.map(|t| t.as_microsecond()),
        recipe_id: args.recipe,
        limit: args.last,
        ..HistoryFilter::default()
    })?;
    if records.is_empty() {
        let recipe = args
            .recipe
            .map_or(String::new(), |id| format!(" of recipe {id}"));
        let since = args.since.map_or(String::new(), |t| format!(" since {t}"));
        bail!("{}: no results{recipe}{since}", db.display());
    }
    Ok(records)
}

/// Runs `treadgauge stats`.
pub fn run(args: &StatsArgs) -> anyhow::Result<()> {
    let db = store_path(args.db.as_deref(), args.config.as_deref())?;
    let records = select(args, &db)?;
    let recipe = single_recipe(&records, &db)?;
    let report = report(&records, &recipe, &db);
    let mut out = std::io::stdout().lock();
    if args.json {
        serde_json::to_writer(&mut out, &report)?;
        writeln!(out)?;
    } else {
        write_table(&mut out, &report)?;
    }
    if let Some(dir) = &args.plot {
        let axis = PlotAxis::of(args);
        for path in plot(dir, &records, &recipe, &report, &axis)? {
            eprintln!("wrote {}", path.display());
        }
    }
    Ok(())
}

/// One dimension's values (2 or more) and what the charts show of them.
struct Charted {
    name: &'static str,
    values: Vec<f64>,
    piece_no: Vec<u32>,
    time_us: Vec<u64>,
    chart: IndividualsChart,
    capability: Capability,
    limits: SpecLimits,
    out_of_spec: Vec<usize>,
    figures: String,
}

fn charted(records: &[ResultRecord], recipe: &Recipe) -> Vec<Charted> {
    let mut out = Vec::new();
    for dimension in Measurand::ALL {
        let name = dimension.name();
        let points = values(records, dimension);
        let piece_no: Vec<u32> = points.iter().map(|p| p.1.piece_no).collect();
        let time_us: Vec<u64> = points.iter().map(|p| p.1.time_us).collect();
        let values: Vec<f64> = points.iter().map(|p| p.0).collect();
        let limits = spec_limits_mm(recipe, dimension);
        match (
            individuals_chart(&values),
            capability(&values, limits.lower, limits.upper),
        ) {
            (Some(chart), Some(capability)) => out.push(Charted {
                name,
                figures: capability.summary(),
                out_of_spec: out_of_spec(&values, limits.lower, limits.upper),
                values,
                piece_no,
                time_us,
                chart,
                capability,
                limits,
            }),
            _ => eprintln!(
                "treadgauge: {name}: {} valid values, no chart drawn",
                values.len()
            ),
        }
    }
    out
}

/// The charts' x axis as asked: by piece, or by time on a named clock.
struct PlotAxis {
    by_time: bool,
    /// The clock's zone (`None`: UTC).
    tz: Option<jiff::tz::TimeZone>,
}

impl PlotAxis {
    fn of(args: &StatsArgs) -> Self {
        let tz = args.local_time.then(jiff::tz::TimeZone::system);
        Self {
            by_time: args.x_axis == XAxis::Time,
            tz,
        }
    }

    /// The labels' offset from UTC at `first_us` (a shift's chart does not span a change of
    /// daylight saving time often; when it does, the labels keep the first piece's offset),
    /// and the clock's name.
    fn clock(&self, first_us: u64) -> (i32, String) {
        let Some(tz) = &self.tz else {
            return (0, "UTC".to_owned());
        };
        let at = jiff::Timestamp::from_microsecond(first_us as i64).unwrap_or_default();
        let offset = tz.to_offset(at);
        let name = tz.iana_name().map_or(String::new(), |n| format!(" {n}"));
        (offset.seconds(), format!("local time{name}, UTC{offset}"))
    }
}

/// Writes the charts of each dimension with 2 values or more; says which it could not draw.
fn plot(
    dir: &Path,
    records: &[ResultRecord],
    recipe: &Recipe,
    report: &StatsReport,
    axis: &PlotAxis,
) -> anyhow::Result<Vec<PathBuf>> {
    let (offset_s, zone) = axis.clock(records.first().map_or(0, |r| r.time_us));
    let subtitle = format!(
        "recipe {} '{}', {} valid of {} pieces, {} to {}",
        report.recipe_id,
        report.recipe_name,
        report.pieces - report.invalid,
        report.pieces,
        readable_time(&report.first_time),
        readable_time(&report.last_time)
    );
    let charted = charted(records, recipe);
    let series: Vec<SpcSeries> = charted
        .iter()
        .map(|c| SpcSeries {
            dimension: c.name,
            values: &c.values,
            piece_no: &c.piece_no,
            time_axis: axis.by_time.then_some(TimeAxis {
                time_us: &c.time_us,
                offset_s,
                zone: &zone,
            }),
            lower: c.capability.lower,
            upper: c.capability.upper,
            limits: c.limits.short(),
            out_of_spec: &c.out_of_spec,
            subtitle: &subtitle,
            lines: ControlLines::of(&c.chart),
            sd_overall: c.capability.sd_overall,
            figures: &c.figures,
        })
        .collect();
    write_spc_plots(dir, &series).with_context(|| format!("--plot {}", dir.display()))
}

fn fixed(value: Option<f64>, decimals: usize) -> String {
    value.map_or("-".to_owned(), |v| format!("{v:.decimals$}"))
}

/// The table's rows: a label and one cell per measurand.
fn rows(report: &StatsReport) -> Vec<(&'static str, PerMeasurand<String>)> {
    let cells = |f: &dyn Fn(&DimensionStats) -> String| report.measurands.as_ref().map(f);
    let share = |of: fn(&PerGrade<f64>) -> f64| {
        move |s: &DimensionStats| format!("{:.1} %", 100.0 * of(&s.grade_share))
    };
    let imr =
        |of: fn(&ImrReport) -> f64| move |s: &DimensionStats| fixed(s.imr.as_ref().map(of), 3);
    vec![
        ("nominal / mm", cells(&|s| format!("{:.3}", s.nominal_mm))),
        ("limits", cells(&|s| limits_cell(&s.limits))),
        ("LSL / mm", cells(&|s| limit(s.lsl_mm))),
        ("USL / mm", cells(&|s| limit(s.usl_mm))),
        ("n", cells(&|s| s.n.to_string())),
        ("mean / mm", cells(&|s| fixed(s.mean, 3))),
        ("s within / mm", cells(&|s| fixed(s.sd_within, 4))),
        ("s overall / mm", cells(&|s| fixed(s.sd, 4))),
        ("Cp", cells(&|s| fixed(s.cp, 2))),
        ("Cpk", cells(&|s| fixed(s.cpk, 2))),
        ("Pp", cells(&|s| fixed(s.pp, 2))),
        ("Ppk", cells(&|s| fixed(s.ppk, 2))),
        ("grade 1", cells(&share(|g| g.grade1))),
        ("grade 2", cells(&share(|g| g.grade2))),
        ("grade 3", cells(&share(|g| g.grade3))),
        ("grade 4", cells(&share(|g| g.grade4))),
        ("invalid", cells(&share(|g| g.invalid))),
        ("out of spec", cells(&|s| s.out_of_spec.len().to_string())),
        ("I chart LCL / mm", cells(&imr(|c| c.lcl))),
        ("I chart CL / mm", cells(&imr(|c| c.center))),
        ("I chart UCL / mm", cells(&imr(|c| c.ucl))),
        ("MR-bar / mm", cells(&imr(|c| c.mr_center))),
        ("MR UCL / mm", cells(&imr(|c| c.mr_ucl))),
        (
            "beyond I limits",
            cells(&|s| fixed_count(s.imr.as_ref().map(|c| c.beyond.len()))),
        ),
        (
            "beyond MR UCL",
            cells(&|s| fixed_count(s.imr.as_ref().map(|c| c.mr_beyond.len()))),
        ),
        ("WE rule 1", cells(&rule_count(0))),
        ("WE rule 2", cells(&rule_count(1))),
        ("WE rule 3", cells(&rule_count(2))),
        ("WE rule 4", cells(&rule_count(3))),
    ]
}

/// A limit in the table: `-` for an open side.
fn limit(value: f64) -> String {
    if value.is_finite() {
        format!("{value:.3}")
    } else {
        "-".to_owned()
    }
}

/// The basis in a 12-wide cell: `grade 2` or `absolute`.
fn limits_cell(limits: &str) -> String {
    match limits.split(" (").next() {
        Some("recipe limits") => "absolute".to_owned(),
        Some(grade) => grade.to_owned(),
        None => limits.to_owned(),
    }
}

/// The count of the Western Electric rule at `index` (0 for rule 1), `-` without a chart.
fn rule_count(index: usize) -> impl Fn(&DimensionStats) -> String {
    move |s: &DimensionStats| {
        let imr = s.imr.as_ref();
        fixed_count(imr.and_then(|c| c.run_rules.get(index)).map(|r| r.count))
    }
}

fn fixed_count(count: Option<usize>) -> String {
    count.map_or("-".to_owned(), |c| c.to_string())
}

/// The profiled tread's stations, one line each, against each station's own tolerance.
fn write_stations(out: &mut impl Write, stations: &[StationStats]) -> std::io::Result<()> {
    if stations.is_empty() {
        return Ok(());
    }
    writeln!(
        out,
        "{:<8}{:>10}{:>16}{:>5}{:>7}{:>10}{:>10}{:>7}{:>7}",
        "station", "offset", "nominal +- tol", "n", "failed", "mean", "s within", "Cp", "Cpk"
    )?;
    for s in stations {
        let c = s.capability.as_ref();
        writeln!(
            out,
            "{:<8}{:>10.1}{:>16}{:>5}{:>7}{:>10}{:>10}{:>7}{:>7}",
            s.station,
            s.offset_mm,
            format!("{:.2} +- {:.2}", s.nominal_mm, s.tolerance_mm),
            s.n,
            s.failed,
            fixed(c.map(|c| c.mean), 3),
            fixed(c.map(|c| c.sd_within), 4),
            fixed(c.and_then(|c| c.cp), 2),
            fixed(c.and_then(|c| c.cpk), 2),
        )?;
    }
    writeln!(
        out,
        "stations: capability of each station's thickness against nominal +- its tolerance"
    )
}

/// The table for people: a heading, one row per figure, one column per dimension, then the
/// pieces beyond the I chart's limits.
pub fn write_table(out: &mut impl Write, report: &StatsReport) -> std::io::Result<()> {
    writeln!(
        out,
        "{}: recipe {} '{}', {} pieces ({} invalid, not in the statistics), {} .. {}",
        report.db,
        report.recipe_id,
        report.recipe_name,
        report.pieces,
        report.invalid,
        report.first_time,
        report.last_time
    )?;
    let heading: String = Measurand::ALL.map(|m| format!("{:>12}", m.name())).concat();
    writeln!(out, "{:<18}{heading}", "")?;
    for (label, cells) in rows(report) {
        let cells: String = cells.values().map(|c| format!("{c:>12}")).collect();
        writeln!(out, "{label:<18}{cells}")?;
    }
    let limits: Vec<String> = (report.measurands.iter())
        .map(|(m, s)| format!("{} {}", m.name(), s.limits))
        .collect();
    writeln!(
        out,
        "capability against the limits pass/fail uses: {}",
        limits.join(", ")
    )?;
    writeln!(
        out,
        "s within = MR-bar / 1.128; I chart CL +- 2.66 MR-bar; out of spec = outside LSL..USL"
    )?;
    writeln!(
        out,
        "WE = Western Electric run rules, sigma = MR-bar / 1.128: 1 point beyond 3 sigma; 2 of 3 \
         beyond 2 sigma, same side; 4 of 5 beyond 1 sigma, same side; 8 in a row on one side"
    )?;
    write_stations(out, &report.stations)?;
    for (m, s) in report.measurands.iter() {
        let name = m.name();
        for p in &s.out_of_spec {
            let side = if p.value_mm > s.usl_mm {
                "above USL"
            } else {
                "below LSL"
            };
            writeln!(
                out,
                "{name} out of spec: piece {} (row {}, seq {}, {}) {:.3} mm {side}",
                p.piece_no, p.id, p.seq, p.time, p.value_mm
            )?;
        }
        let Some(imr) = &s.imr else { continue };
        for p in &imr.beyond {
            let side = if p.value_mm > imr.ucl {
                "above UCL"
            } else {
                "below LCL"
            };
            writeln!(
                out,
                "{name} beyond: piece {} (row {}, seq {}, {}) {:.3} mm {side}",
                p.piece_no, p.id, p.seq, p.time, p.value_mm
            )?;
        }
        for rule in imr.run_rules.iter().filter(|r| r.count > 0) {
            let pieces: Vec<String> = rule.piece_no.iter().map(u32::to_string).collect();
            writeln!(
                out,
                "{name} WE rule {} ({}): pieces {}",
                rule.rule,
                rule.test,
                pieces.join(", ")
            )?;
        }
    }
    Ok(())
}
