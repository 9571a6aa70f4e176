//! `/profile.png`: the last profiled tread's measured thickness at the recipe's stations
//! against the nominal band (nominal ± each station's tolerance), drawn from the piece's history
//! record alone (what the store holds: the values fused over the piece's frames, the nominal as
//! measured − deviation); the drawing is [`crate::render::profile_plot`]. Slab lines have no
//! such piece: the route answers a placeholder.

use crate::render::profile_plot::{Station, profile_png as draw_png};
use crate::store::{ProfileRecord, ResultRecord};

/// The newest of `records` (in any order) that has a profile.
pub(super) fn newest_profiled(records: &[ResultRecord]) -> Option<&ResultRecord> {
    records
        .iter()
        .filter(|r| r.profile.is_some())
        .max_by_key(|r| r.id)
}

/// The picture of `record`'s profile as PNG; `None` when it has none, or no measured station.
pub(super) fn profile_png(record: &ResultRecord) -> Option<Vec<u8>> {
    let profile = record.profile.as_ref()?;
    let stations = points(profile);
    if stations.is_empty() {
        return None;
    }
    let verdict = if record.pass { "PASS" } else { "FAIL" };
    let failed: Vec<String> = profile
        .stations
        .iter()
        .enumerate()
        .filter(|(_, s)| !s.pass)
        .map(|(k, _)| (k + 1).to_string())
        .collect();
    let caption = format!(
        "piece {} (seq {}) {verdict}: thickness at the stations against nominal +- tolerance{}",
        record.piece_no,
        record.seq,
        if failed.is_empty() {
            String::new()
        } else {
            format!("; failed {}", failed.join(" "))
        }
    );
    let summary = format!(
        "base width {} mm  skive {} / {} deg  volume {} cm3{}",
        value(profile.base_width_mm, 2),
        value(profile.skive_deg[0], 1),
        value(profile.skive_deg[1], 1),
        value(profile.volume_cm3, 1),
        profile
            .mass_g
            .map_or(String::new(), |g| format!("  mass {g:.0} g")),
    );
    draw_png(&caption, &stations, &summary)
}

/// Per measured station, mm. A station not measured has no deviation to place its nominal
/// by, and is left out (the caption names it among the failed).
fn points(profile: &ProfileRecord) -> Vec<Station> {
    profile
        .stations
        .iter()
        .filter_map(|s| {
            let (t, d) = (s.thickness_mm?, s.deviation_mm?);
            Some(Station {
                offset_mm: s.offset_mm,
                nominal_mm: t - d,
                tolerance_mm: s.tolerance_mm,
                thickness_mm: t,
                pass: s.pass,
            })
        })
        .collect()
}

fn value(v: Option<f64>, decimals: usize) -> String {
    v.map_or_else(|| "-".to_owned(), |v| format!("{v:.decimals$}"))
}
