//! The object model OPC UA clients browse, as a view of the line state: which variables exist
//! under `Treadgauge` (`Device`, `Recipe`, `LastResult`, `Results`), their types, and their
//! values at one instant of the line ([`LineView`] → [`values`]). Pure: no server, no I/O,
//! so the mapping is tested on its own.

use opcua::types::{DataTypeId, DateTime, Variant};

use crate::line::{LineStatus, Published, StatusFlag};
use crate::measurand::Measurand;
use crate::verdict::Recipe;

/// The objects under `Treadgauge`, in browse order.
pub const OBJECTS: [&str; 4] = ["Device", "Recipe", "LastResult", "Results"];

/// A variable's OPC UA type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Boolean,
    Byte,
    UInt16,
    UInt32,
    UInt64,
    Double,
    Text,
    Time,
}

impl Kind {
    /// The node id of its data type in namespace 0.
    pub fn data_type(self) -> DataTypeId {
        match self {
            Self::Boolean => DataTypeId::Boolean,
            Self::Byte => DataTypeId::Byte,
            Self::UInt16 => DataTypeId::UInt16,
            Self::UInt32 => DataTypeId::UInt32,
            Self::UInt64 => DataTypeId::UInt64,
            Self::Double => DataTypeId::Double,
            Self::Text => DataTypeId::String,
            Self::Time => DataTypeId::DateTime,
        }
    }
}

/// A variable of the model: `object` is one of [`OBJECTS`], `name` its browse name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Variable {
    pub object: &'static str,
    pub name: String,
    pub kind: Kind,
}

impl Variable {
    /// Its node id's string, `Object.Name`.
    pub fn key(&self) -> String {
        format!("{}.{}", self.object, self.name)
    }
}

/// `length` → `Length`: a measurand's part of a browse name.
pub fn pascal(m: Measurand) -> String {
    let name = m.name();
    let mut chars = name.chars();
    chars
        .next()
        .map(|first| first.to_ascii_uppercase().to_string() + chars.as_str())
        .unwrap_or_default()
}

/// What one look at the line gives the model.
#[derive(Debug, Clone)]
pub struct LineView {
    pub status: LineStatus,
    /// The result the line offers now (the FIFO's head in buffered mode), as Modbus shows it.
    pub shown: Option<Published>,
    pub recipe: Option<Recipe>,
}

/// Every variable of the model, object by object.
pub fn variables() -> Vec<Variable> {
    let mut out = Vec::new();
    let mut add = |object: &'static str, name: &str, kind: Kind| {
        out.push(Variable {
            object,
            name: name.to_owned(),
            kind,
        })
    };
    for (name, kind) in DEVICE {
        add("Device", name, kind);
    }
    add("Recipe", "Id", Kind::UInt16);
    add("Recipe", "Name", Kind::Text);
    add("Recipe", "Status", Kind::Text);
    for m in Measurand::ALL {
        add("Recipe", &format!("{}NominalMm", pascal(m)), Kind::Double);
        add("Recipe", &format!("{}Grade", pascal(m)), Kind::Byte);
    }
    for (name, kind) in LAST_RESULT {
        add("LastResult", name, kind);
    }
    for m in Measurand::ALL {
        add("LastResult", &format!("{}Mm", pascal(m)), Kind::Double);
        add(
            "LastResult",
            &format!("{}DeviationMm", pascal(m)),
            Kind::Double,
        );
        add("LastResult", &format!("{}Grade", pascal(m)), Kind::Byte);
        add("LastResult", &format!("{}Pass", pascal(m)), Kind::Boolean);
    }
    for (name, kind) in RESULTS {
        add("Results", name, kind);
    }
    out
}

const DEVICE: [(&str, Kind); 19] = [
    ("State", Kind::Text),
    ("StateCode", Kind::UInt16),
    ("Camera", Kind::Text),
    ("CameraFps", Kind::Double),
    ("Error", Kind::Text),
    ("ErrorCode", Kind::UInt16),
    ("Drift", Kind::Boolean),
    ("Ready", Kind::Boolean),
    ("Busy", Kind::Boolean),
    ("Fault", Kind::Boolean),
    ("StatusFlags", Kind::UInt16),
    ("DiagnosticFlags", Kind::UInt16),
    ("Heartbeat", Kind::UInt16),
    ("UptimeS", Kind::UInt32),
    ("Measuring", Kind::Boolean),
    ("PiecesTotal", Kind::UInt32),
    ("PiecesFailed", Kind::UInt32),
    ("FramesDropped", Kind::UInt64),
    ("Version", Kind::Text),
];

const LAST_RESULT: [(&str, Kind); 13] = [
    ("Seq", Kind::UInt16),
    ("PieceNo", Kind::UInt32),
    ("PieceTag", Kind::UInt32),
    ("Time", Kind::Time),
    ("Valid", Kind::Boolean),
    ("Pass", Kind::Boolean),
    ("OverallGrade", Kind::UInt16),
    ("Verdict", Kind::UInt16),
    ("Failures", Kind::Text),
    ("Quality", Kind::UInt16),
    ("QualityFlags", Kind::UInt16),
    ("RecipeId", Kind::UInt16),
    ("LatencyMs", Kind::UInt16),
];

const RESULTS: [(&str, Kind); 5] = [
    ("Waiting", Kind::UInt32),
    ("LastAckSeq", Kind::UInt16),
    ("Dropped", Kind::UInt32),
    ("Overflow", Kind::Boolean),
    ("Buffered", Kind::Boolean),
];

/// Seconds from OPC UA's epoch (1601-01-01) to the Unix epoch.
const UNIX_EPOCH_S: i64 = 11_644_473_600;

/// UTC µs since the Unix epoch as an OPC UA time (100 ns ticks since 1601).
pub fn time_of_us(timestamp_us: u64) -> DateTime {
    let micros = i64::try_from(timestamp_us).unwrap_or(i64::MAX / 20);
    DateTime::from(UNIX_EPOCH_S * 10_000_000 + micros.min(i64::MAX / 20) * 10)
}

fn mm(um: Option<i32>) -> Variant {
    um.map_or(Variant::Empty, |um| Variant::Double(f64::from(um) / 1000.0))
}

/// The `LastResult` variables of `shown` (browse name → value): the values of a result, for
/// the variables and for each piece's event alike.
pub fn last_result_values(shown: Option<&Published>) -> Vec<(String, Variant)> {
    let mut out: Vec<(String, Variant)> = Vec::new();
    let mut put = |name: &str, value: Variant| out.push((name.to_owned(), value));
    let report = shown.map(|p| &p.report);
    put("Seq", shown.map_or(0, |p| p.seq).into());
    put("PieceNo", shown.map_or(0, |p| p.piece_no).into());
    put("PieceTag", shown.map_or(0, |p| p.piece_tag).into());
    put(
        "Time",
        report.map_or(Variant::Empty, |r| time_of_us(r.timestamp_us).into()),
    );
    put("Valid", report.is_some_and(|r| r.valid).into());
    put("Pass", report.is_some_and(|r| r.pass).into());
    put("OverallGrade", report.map_or(0, |r| r.overall_grade).into());
    put("Verdict", report.map_or(0, |r| r.verdict_word()).into());
    put(
        "Failures",
        report
            .map_or(String::new(), |r| r.failures().join(","))
            .into(),
    );
    put("Quality", report.map_or(0, |r| r.quality).into());
    put("QualityFlags", report.map_or(0, |r| r.quality_flags).into());
    put("RecipeId", report.map_or(0, |r| r.recipe_id).into());
    put("LatencyMs", report.map_or(0, |r| r.latency_ms).into());
    for m in Measurand::ALL {
        let verdict = report.map(|r| r.verdict(m));
        put(
            &format!("{}Mm", pascal(m)),
            mm(verdict.and_then(|v| v.value_um)),
        );
        put(
            &format!("{}DeviationMm", pascal(m)),
            mm(verdict.and_then(|v| v.deviation_um)),
        );
        put(
            &format!("{}Grade", pascal(m)),
            verdict.map_or(0, |v| v.grade).into(),
        );
        put(
            &format!("{}Pass", pascal(m)),
            verdict.is_some_and(|v| v.pass).into(),
        );
    }
    out
}

/// The value of every variable in `view`, keyed as [`Variable::key`]: what a client reads.
/// A value the line does not have (no result shown, a measurand not measured) is empty.
pub fn values(view: &LineView) -> Vec<(String, Variant)> {
    let s = &view.status;
    let mut out: Vec<(String, Variant)> = Vec::new();
    let mut put = |object: &str, name: &str, value: Variant| {
        out.push((format!("{object}.{name}"), value));
    };
    put("Device", "State", s.device_state.name().into());
    put("Device", "StateCode", (s.device_state as u16).into());
    put("Device", "Camera", s.camera_state.name().into());
    put(
        "Device",
        "CameraFps",
        (f64::from(s.camera_fps_x10) / 10.0).into(),
    );
    put("Device", "Error", s.error.name().into());
    put("Device", "ErrorCode", (s.error as u16).into());
    put(
        "Device",
        "Drift",
        (s.device_state == crate::line::DeviceState::OutOfSpec).into(),
    );
    put("Device", "Ready", s.flags.is_on(StatusFlag::Ready).into());
    put("Device", "Busy", s.flags.is_on(StatusFlag::Busy).into());
    put("Device", "Fault", s.flags.is_on(StatusFlag::Fault).into());
    put("Device", "StatusFlags", s.flags.word().into());
    put("Device", "DiagnosticFlags", s.diagnostic_flags.into());
    put("Device", "Heartbeat", s.heartbeat.into());
    put("Device", "UptimeS", s.uptime_s.into());
    put("Device", "Measuring", s.measure_enabled.into());
    put("Device", "PiecesTotal", s.pieces_total.into());
    put("Device", "PiecesFailed", s.pieces_failed.into());
    put("Device", "FramesDropped", s.frames_dropped.into());
    let [major, minor, patch] = s.version;
    put(
        "Device",
        "Version",
        format!("{major}.{minor}.{patch}").into(),
    );

    put("Recipe", "Id", s.active_recipe_id.into());
    put(
        "Recipe",
        "Name",
        view.recipe
            .as_ref()
            .map_or(Variant::Empty, |r| r.name.as_str().into()),
    );
    put("Recipe", "Status", s.recipe_status.name().into());
    for m in Measurand::ALL {
        let spec = view.recipe.as_ref().map(|r| &r.specs[m]);
        put(
            "Recipe",
            &format!("{}NominalMm", pascal(m)),
            spec.map_or(Variant::Empty, |spec| spec.nominal_mm.into()),
        );
        put(
            "Recipe",
            &format!("{}Grade", pascal(m)),
            spec.map_or(Variant::Empty, |spec| spec.grade.into()),
        );
    }

    for (name, value) in last_result_values(view.shown.as_ref()) {
        put("LastResult", &name, value);
    }

    put("Results", "Waiting", (s.results_waiting as u32).into());
    put("Results", "LastAckSeq", s.last_ack_seq.into());
    put("Results", "Dropped", s.results_dropped.into());
    put(
        "Results",
        "Overflow",
        s.flags.is_on(StatusFlag::BufferOverflow).into(),
    );
    put("Results", "Buffered", s.buffered.into());
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::line::{Line, LineSettings, PieceReport};
    use crate::verdict::judge;

    fn kind_of(value: &Variant) -> Option<Kind> {
        Some(match value {
            Variant::Boolean(_) => Kind::Boolean,
            Variant::Byte(_) => Kind::Byte,
            Variant::UInt16(_) => Kind::UInt16,
            Variant::UInt32(_) => Kind::UInt32,
            Variant::UInt64(_) => Kind::UInt64,
            Variant::Double(_) => Kind::Double,
            Variant::String(_) => Kind::Text,
            Variant::DateTime(_) => Kind::Time,
            _ => return None,
        })
    }

    fn line_with_result() -> (Line, Published) {
        let recipe = Recipe {
            id: 7,
            name: "slab".into(),
            ..Recipe::nominal(200.0, 150.0, 26.0)
        };
        let mut line = Line::new(
            LineSettings {
                fifo_depth: 4,
                read_only: false,
                plc_heartbeat_timeout_ms: 2000,
                buffered: true,
                replay: true,
                version: [1, 2, 3],
            },
            Some(recipe.clone()),
            0,
        );
        let measurands = crate::measurand::PerMeasurand::from_fn(|m| {
            let value = match m {
                Measurand::Length => Some(200.412),
                Measurand::Width => Some(140.0),
                Measurand::Thickness => None,
            };
            judge(m, value, &recipe.specs[m])
        });
        let report = PieceReport {
            pass: false,
            valid: false,
            measurands,
            recipe_id: 7,
            timestamp_us: 1_766_664_000_123_456,
            quality: 812,
            ..PieceReport::default()
        };
        let published = line.publish(report);
        (line, published)
    }

    fn view_of(line: &Line) -> LineView {
        LineView {
            status: line.status(1_000),
            shown: line.shown().copied(),
            recipe: line.active_recipe().cloned(),
        }
    }

    fn value<'a>(values: &'a [(String, Variant)], key: &str) -> &'a Variant {
        &values
            .iter()
            .find(|(k, _)| k == key)
            .unwrap_or_else(|| panic!("no {key}"))
            .1
    }

    #[test]
    fn every_variable_has_one_value_of_its_type() {
        let (line, _) = line_with_result();
        let values = values(&view_of(&line));
        let variables = variables();
        assert_eq!(values.len(), variables.len());
        for variable in &variables {
            let found: Vec<_> = values
                .iter()
                .filter(|(k, _)| *k == variable.key())
                .collect();
            assert_eq!(found.len(), 1, "{}", variable.key());
            if let Some(kind) = kind_of(&found[0].1) {
                assert_eq!(kind, variable.kind, "{}", variable.key());
            }
        }
        for needed in [
            "LastResult.Seq",
            "LastResult.LengthMm",
            "LastResult.ThicknessMm",
        ] {
            assert!(variables.iter().any(|v| v.key() == needed), "{needed}");
        }
    }

    #[test]
    fn the_shown_result_is_what_the_plc_sees() {
        let (line, published) = line_with_result();
        let values = values(&view_of(&line));
        assert_eq!(
            value(&values, "LastResult.Seq"),
            &Variant::UInt16(published.seq)
        );
        assert_eq!(
            value(&values, "LastResult.PieceNo"),
            &Variant::UInt32(published.piece_no)
        );
        assert_eq!(
            value(&values, "LastResult.LengthMm"),
            &Variant::Double(200.412)
        );
        assert_eq!(
            value(&values, "LastResult.LengthDeviationMm"),
            &Variant::Double(0.412)
        );
        assert_eq!(
            value(&values, "LastResult.WidthPass"),
            &Variant::Boolean(false)
        );
        assert_eq!(value(&values, "LastResult.ThicknessMm"), &Variant::Empty);
        assert_eq!(value(&values, "LastResult.Valid"), &Variant::Boolean(false));
        assert_eq!(value(&values, "LastResult.Quality"), &Variant::UInt16(812));
        let Variant::DateTime(time) = value(&values, "LastResult.Time") else {
            panic!("no time")
        };
        assert_eq!(
            (i64::from(**time) - UNIX_EPOCH_S * 10_000_000) / 10,
            1_766_664_000_123_456,
            "the frame's time, to the microsecond"
        );
        assert_eq!(value(&values, "Recipe.Id"), &Variant::UInt16(7));
        assert_eq!(
            value(&values, "Recipe.WidthNominalMm"),
            &Variant::Double(150.0)
        );
        assert_eq!(value(&values, "Results.Waiting"), &Variant::UInt32(1));
        assert_eq!(value(&values, "Device.Version"), &Variant::from("1.2.3"));
    }

    #[test]
    fn before_any_result_seq_is_zero_and_values_empty_and_an_ack_empties_the_fifo() {
        let (mut line, published) = line_with_result();
        let fresh = Line::new(*line.settings(), line.active_recipe().cloned(), 0);
        let before = values(&view_of(&fresh));
        assert_eq!(value(&before, "LastResult.Seq"), &Variant::UInt16(0));
        assert_eq!(value(&before, "LastResult.LengthMm"), &Variant::Empty);
        assert_eq!(value(&before, "LastResult.Time"), &Variant::Empty);
        line.apply(
            crate::line::LineCommands {
                acknowledge: Some(published.seq),
                ..Default::default()
            },
            10,
        );
        let after = values(&view_of(&line));
        assert_eq!(
            value(&after, "Results.LastAckSeq"),
            &Variant::UInt16(published.seq)
        );
        assert_eq!(value(&after, "Results.Waiting"), &Variant::UInt32(0));
    }
}
