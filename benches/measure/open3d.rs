//! The Open3D figures the measure bench may be given (`TREADGAUGE_OPEN3D_US`, printed by
//! `benches/open3d_paper_pipeline.py`): the paper's pipeline done with Open3D, per frame, per
//! case. The bench only prints them beside its own; it never measures Open3D itself.

/// The environment variable holding the figures: `CASE=MICROSECONDS` entries separated by
/// commas, e.g. `640x480 big=80000,1280x1024 big=293000`.
pub const OPEN3D_VAR: &str = "TREADGAUGE_OPEN3D_US";

/// One case's Open3D time per frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Open3dFigure {
    /// The case's name as [`case_key`] spells it.
    pub case: String,
    /// Median wall time per frame, µs.
    pub us: f64,
}

/// A case name in the one spelling entries are matched by: lower case, `-` and `_` read as
/// spaces (a recording directory is named `640x480-big`), runs of spaces as one.
pub fn case_key(name: &str) -> String {
    name.to_lowercase()
        .replace(['-', '_'], " ")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

/// Parses the variable's value leniently: entries separated by `,` or `;`, blanks around
/// anything, empty entries skipped, a time in µs or with a `us`, `µs` or `ms` suffix. Returns
/// the figures and, for every entry it could not read, a message naming the variable and the
/// entry (the caller prints them and goes on with the rest).
pub fn parse(value: &str) -> (Vec<Open3dFigure>, Vec<String>) {
    let mut figures = Vec::new();
    let mut problems = Vec::new();
    for entry in value.split([',', ';']).map(str::trim) {
        if entry.is_empty() {
            continue;
        }
        match parse_entry(entry) {
            Ok(figure) => figures.push(figure),
            Err(reason) => problems.push(format!(
                "{OPEN3D_VAR}: ignoring {entry:?}: {reason} (expected CASE=MICROSECONDS, \
                 e.g. \"640x480 big=80000\")"
            )),
        }
    }
    (figures, problems)
}

fn parse_entry(entry: &str) -> Result<Open3dFigure, String> {
    let (name, time) = entry.split_once('=').ok_or("no '='")?;
    let case = case_key(name);
    if case.is_empty() {
        return Err("no case name".into());
    }
    let time = time.trim();
    let (number, scale) = if let Some(ms) = time.strip_suffix("ms") {
        (ms, 1000.0)
    } else if let Some(us) = time.strip_suffix("us").or_else(|| time.strip_suffix("µs")) {
        (us, 1.0)
    } else {
        (time, 1.0)
    };
    let us = number
        .trim()
        .parse::<f64>()
        .ok()
        .map(|n| n * scale)
        .filter(|us| us.is_finite() && *us > 0.0)
        .ok_or_else(|| format!("{time:?} is not a positive time"))?;
    Ok(Open3dFigure { case, us })
}

/// The figure for the case `name`, if given (the last one when given twice).
pub fn figure_for(figures: &[Open3dFigure], name: &str) -> Option<f64> {
    let key = case_key(name);
    figures.iter().rev().find(|f| f.case == key).map(|f| f.us)
}
