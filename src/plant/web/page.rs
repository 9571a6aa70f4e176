//! The status page's HTML: one server-rendered document with its style inline, no script and
//! no outside asset; it reloads itself with a `<meta http-equiv="refresh">`. maud escapes every
//! value it inserts.

use maud::{DOCTYPE, Markup, PreEscaped, html};

use super::live::{LiveState, ShiftSummary};
use crate::capability::spc::Capability;
use crate::measurand::Measurand;
use crate::store::ResultRecord;

const STYLE: &str = "
body{font:15px/1.4 system-ui,sans-serif;margin:0;background:#f3f4f6;color:#1f2933}
header{background:#1f2933;color:#fff;padding:10px 20px;display:flex;justify-content:space-between;align-items:baseline}
header h1{font-size:20px;margin:0}
main{padding:14px 20px;max-width:1400px}
.cards{display:grid;grid-template-columns:repeat(auto-fill,minmax(200px,1fr));gap:10px}
.card{background:#fff;border-radius:6px;padding:8px 12px;box-shadow:0 1px 2px #0002}
.card h3{margin:0;font-size:12px;text-transform:uppercase;color:#616e7c;letter-spacing:.04em}
.card .v{font-size:20px;font-weight:600}
.card .s{font-size:13px;color:#52606d}
.ok{color:#1b7a3d}.bad{color:#c0262d}.warn{color:#b7791f}.muted{color:#7b8794}
section{background:#fff;border-radius:6px;padding:10px 14px;margin-top:14px;box-shadow:0 1px 2px #0002}
section h2{font-size:16px;margin:0 0 8px}
.row{display:flex;gap:18px;flex-wrap:wrap;align-items:flex-start}
img{max-width:100%;border:1px solid #d9dee3;background:#eceef0}
table{border-collapse:collapse;font-size:13px;font-variant-numeric:tabular-nums}
th,td{padding:3px 8px;border-bottom:1px solid #e4e7eb;text-align:right;white-space:nowrap}
th{background:#f5f7fa;position:sticky;top:0}
td.l,th.l{text-align:left}
tr.fail td{background:#fdecec}
";

/// The whole page.
pub(super) fn render(
    live: &LiveState,
    records: &[ResultRecord],
    refresh_s: u32,
    chart_dimension: Measurand,
) -> String {
    html! {
        (DOCTYPE)
        html lang="en" {
            head {
                meta charset="utf-8";
                @if refresh_s > 0 {
                    meta http-equiv="refresh" content=(refresh_s);
                }
                title { "treadgauge — status" }
                style { (PreEscaped(STYLE)) }
            }
            body {
                header {
                    h1 { "treadgauge" }
                    span { "version " (live.software_version) " · " (live.time) }
                }
                main {
                    (cards(live))
                    div.row {
                        (last_piece(records.first()))
                        (shift(&live.shift))
                    }
                    (chart(live, chart_dimension))
                    (table(records))
                }
            }
        }
    }
    .into_string()
}

fn class(good: bool) -> &'static str {
    if good { "ok" } else { "bad" }
}

fn card(title: &str, value: Markup, detail: Markup) -> Markup {
    html! {
        div.card {
            h3 { (title) }
            div.v { (value) }
            div.s { (detail) }
        }
    }
}

fn cards(live: &LiveState) -> Markup {
    let recipe = &live.recipe;
    let fmt_nominal = |v: Option<f64>| v.map_or("–".to_owned(), |v| format!("{v:.2}"));
    let nominal = recipe.nominal_mm.map(fmt_nominal).join(" × ");
    html! {
        div.cards {
            (card("Device", html! { span class=(class(live.device_state == "ok")) { (live.device_state) } },
                html! { "error: " (live.error) " · up " (uptime(live.uptime_s)) }))
            (card("Camera", html! { span class=(class(live.camera.state == "ok")) { (live.camera.state) } },
                html! { (format!("{:.1}", live.camera.fps)) " fps · " (live.camera.frames_dropped) " frames dropped" }))
            (card("PLC link", html! { span class=(class(live.plc.link == "ok")) { (live.plc.link.replace('_', " ")) } },
                html! { "PLC heartbeat " (live.plc.plc_heartbeat) " · " (live.plc.results_unacknowledged) " unacknowledged" }))
            (card("Measuring", html! { span class=(class(live.measuring)) { (if live.measuring { "on" } else { "off" }) } },
                html! { (live.status.join(", ")) }))
            (card("Recipe", html! { (recipe.id) " " span.s { (recipe.name.as_deref().unwrap_or("")) } },
                html! { (recipe.status) " · " (nominal) " mm" }))
            (master(live))
            (card("Pieces", html! { (live.pieces_total) },
                html! { (live.pieces_failed) " failed · " (live.results_dropped) " results dropped" }))
            (card("MQTT", match (live.mqtt_backlog, live.mqtt_connected) {
                    (Some(backlog), Some(connected)) => html! {
                        span class=(class(connected)) { (if connected { "connected" } else { "broker away" }) }
                        " · " (backlog) " waiting"
                    },
                    _ => html! { span.muted { "not configured" } },
                }, html! { "results not yet acknowledged by the broker" }))
        }
    }
}

fn master(live: &LiveState) -> Markup {
    match &live.master {
        Some(m) => {
            let age = m
                .age_days
                .map_or("age unknown".to_owned(), |d| format!("{d:.1} days old"));
            let stale = m.age_days.is_none_or(|d| d > 30.0);
            card(
                "Master",
                html! { span class=(if stale { "warn" } else { "ok" }) { (age) } },
                html! { (m.file) " · " (m.taught_utc.as_deref().unwrap_or("")) },
            )
        }
        None => card(
            "Master",
            html! { span.muted { "none" } },
            html! { "no master correction applied" },
        ),
    }
}

fn uptime(seconds: u32) -> String {
    let (h, m, s) = (seconds / 3600, seconds / 60 % 60, seconds % 60);
    format!("{h}:{m:02}:{s:02}")
}

fn mm(value: Option<f64>) -> String {
    value.map_or("–".to_owned(), |v| format!("{v:.2}"))
}

fn last_piece(record: Option<&ResultRecord>) -> Markup {
    html! {
        section style="flex:0 1 520px" {
            h2 { "Last piece" }
            @match record {
                Some(r) => {
                    p {
                        b class=(class(r.pass)) { (if r.pass { "PASS" } else { "FAIL" }) }
                        " piece " (r.piece_no) " · seq " (r.seq) " · " (readable_time(&r.time))
                    }
                    p {
                        "the piece (fused over " (r.frames_used) " frames): "
                        @for (i, (m, value)) in r.values_mm.0.iter().enumerate() {
                            @if i > 0 { " · " }
                            (m.letter()) " " b { (mm(*value)) }
                        }
                        " mm · grades " (grades(r))
                        " · quality " (r.quality)
                        @if !r.failures.is_empty() { " · " span.bad { (r.failures.join(", ")) } }
                        @if !r.flags.is_empty() { " · " span.warn { (r.flags.join(", ")) } }
                    }
                }
                None => p.muted { "no piece yet" },
            }
            p.s { "The picture is the one frame the verdict rests on: its band gives the piece's \
                values (fused) and, apart, that frame's own." }
            @if let Some(r) = record { (evidence_links(r)) }
            img src={ "/last.png?seq=" (record.map_or(0, |r| r.seq)) } alt="the last piece's measurement report" width="490";
            @if let Some(r) = record.filter(|r| r.profile.is_some()) {
                p.s { "The tread's thickness at the recipe's stations (fused over its frames) \
                    against the nominal band, failed stations in red:" }
                img src={ "/profile.png?seq=" (r.seq) } alt="the last tread's profile at its stations" width="490";
            }
        }
    }
}

fn ratio(value: Option<f64>) -> String {
    value.map_or("–".to_owned(), |v| format!("{v:.2}"))
}

/// `2026-12-15T08:15:00.123456Z` as `2026-12-15 08:15:00.123 UTC`.
fn readable_time(time: &str) -> String {
    time.parse::<jiff::Timestamp>().map_or_else(
        |_| time.to_owned(),
        |t| t.strftime("%Y-%m-%d %H:%M:%S%.3f UTC").to_string(),
    )
}

/// Links to a result's evidence files (`/evidence/row<ID>_report.png`, `…_top.ply`), where the
/// daemon kept them.
fn evidence_links(r: &ResultRecord) -> Markup {
    html! {
        @if r.evidence_report.is_some() || r.evidence_cloud.is_some() {
            span.s {
                "evidence: "
                @if r.evidence_report.is_some() {
                    a href={ "/evidence/row" (r.id) "_report.png" } { "report PNG" } " "
                }
                @if r.evidence_cloud.is_some() {
                    a href={ "/evidence/row" (r.id) "_top.ply" } { "top face PLY" }
                }
            }
        }
    }
}

fn capability_row(name: &str, capability: Option<&Capability>, limits: Option<&str>) -> Markup {
    html! {
        tr {
            td.l { (name) }
            @match capability {
                Some(c) => {
                    td { (c.n) } td { (format!("{:.3}", c.mean)) } td { (format!("{:.3}", c.sd_within)) }
                    td { (ratio(c.cp)) }
                    td class=(class(c.cpk.is_some_and(|v| v >= 1.33))) { b { (ratio(c.cpk)) } }
                    td { (ratio(c.pp)) } td { (ratio(c.ppk)) }
                    td { (format!("{:.2} – {:.2}", c.lower, c.upper)) }
                    td.l { (limits.unwrap_or("")) }
                }
                None => { td.muted colspan="9" { "fewer than 2 values" } }
            }
        }
    }
}

fn shift(shift: &ShiftSummary) -> Markup {
    let rate = shift
        .pass_rate
        .map_or("–".to_owned(), |r| format!("{:.1} %", r * 100.0));
    html! {
        section style="flex:1 1 560px" {
            h2 { "Shift (last " (shift.hours) " h, since " (shift.since) ")" }
            p {
                "Pass rate " b class=(class(shift.pass_rate.is_none_or(|r| r >= 0.95))) { (rate) }
                " · " (shift.passed) " of " (shift.pieces) " pieces passed"
            }
            p.s { "Capability of recipe " (shift.recipe_id) " (" (shift.recipe_pieces)
                " valid pieces) against the limits pass/fail uses (the recipe's required grade, \
                or its absolute limits):" }
            table {
                tr { th.l { "" } th { "n" } th { "mean mm" } th { "σ within" } th { "Cp" } th { "Cpk" }
                     th { "Pp" } th { "Ppk" } th { "limits mm" } th.l { "limits are" } }
                @for (m, capability) in shift.capability.iter() {
                    (capability_row(m.name(), capability.as_ref(), shift.limits[m].as_deref()))
                }
            }
        }
    }
}

/// The grades of a result, `1/2/1`.
fn grades(r: &ResultRecord) -> String {
    let grades: Vec<String> = r.grades.measurands.values().map(u8::to_string).collect();
    grades.join("/")
}

/// The measurand whose chart the page shows: `chosen` if it names one, else the one with the
/// lowest Cpk this shift (the one to look at), else the first.
pub(super) fn chart_dimension(chosen: Option<&str>, shift: &ShiftSummary) -> Measurand {
    if let Some(named) = chosen.and_then(Measurand::from_name) {
        return named;
    }
    shift
        .capability
        .iter()
        .filter_map(|(m, cap)| Some((m, cap.as_ref()?.cpk?)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(Measurand::ALL[0], |(m, _)| m)
}

fn chart(live: &LiveState, dimension: Measurand) -> Markup {
    let stamp = live.pieces_total;
    html! {
        section {
            h2 {
                "Control chart of " (dimension.name()) " (individuals and moving range, recipe "
                (live.recipe.id) ", this shift) "
                span.s {
                    @for other in Measurand::ALL {
                        " · "
                        @if other == dimension { b { (other.name()) } } @else { a href={ "/?chart=" (other.name()) } { (other.name()) } }
                    }
                }
            }
            img src={ "/chart/" (dimension.name()) ".png?n=" (stamp) } alt={ "I-MR chart of " (dimension.name()) };
        }
    }
}

fn table(records: &[ResultRecord]) -> Markup {
    html! {
        section {
            h2 { "Last " (records.len()) " results" }
            table id="results" {
                tr {
                    th { "seq" } th { "piece" } th.l { "time (UTC)" }
                    @for m in Measurand::ALL { th { (m.name()) " mm" } }
                    th { "grades" } th.l { "verdict" } th { "quality" } th { "frames" }
                    th.l { "failures / flags" } th.l { "evidence" }
                }
                @for r in records {
                    tr class=(if r.pass { "pass" } else { "fail" }) {
                        td { (r.seq) } td { (r.piece_no) } td.l { (r.time.get(..19).unwrap_or(&r.time).replace('T', " ")) }
                        @for value in r.values_mm.0.values() { td { (mm(*value)) } }
                        td { (grades(r)) }
                        td class={ "l " (class(r.pass)) } { (if r.pass { "PASS" } else { "FAIL" }) }
                        td { (r.quality) } td { (r.frames_used) }
                        td.l { (r.failures.iter().chain(&r.flags).cloned().collect::<Vec<_>>().join(", ")) }
                        td.l { (evidence_links(r)) }
                    }
                }
            }
        }
    }
}
