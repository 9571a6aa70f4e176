//! The live state (`/api/status` and the page's head): one snapshot of the line state, read
//! under its lock by name (never through the PLC's registers), with the master and the
//! shift's figures.

use serde::Serialize;

use super::MasterInfo;
use crate::capability::spc::Capability;
use crate::line::{LineStatus, SharedLine};
use crate::measurand::{Measurand, PerMeasurand};

/// The line as read at one instant.
#[derive(Debug, Clone)]
pub(super) struct LineSnapshot {
    pub status: LineStatus,
    pub recipe_name: Option<String>,
    /// The active recipe's nominals, mm, in [`Measurand::ALL`]'s order.
    pub nominal_mm: Option<[f64; Measurand::COUNT]>,
}

impl LineSnapshot {
    /// Reads the line (a few µs under its lock, as a Modbus read does).
    pub fn take(shared: &SharedLine) -> Self {
        let now = shared.now_ms();
        shared.with(|line| {
            let recipe = line.active_recipe();
            Self {
                status: line.status(now),
                recipe_name: recipe.map(|r| r.name.clone()),
                nominal_mm: recipe.map(|r| Measurand::ALL.map(|m| r.spec(m).nominal_mm)),
            }
        })
    }
}

/// The camera, as the page shows it.
#[derive(Debug, Clone, Serialize)]
pub struct CameraLive {
    /// `ok`, `disconnected`, `no_frames`, `depth_invalid`.
    pub state: String,
    pub fps: f64,
    /// Frames dropped since counters were cleared, up to 65 535 (as IR 17 shows them).
    pub frames_dropped: u16,
}

/// The PLC link as the daemon sees it: the PLC's heartbeat must change within the configured
/// timeout.
#[derive(Debug, Clone, Serialize)]
pub struct PlcLive {
    /// `ok` or `heartbeat_lost`.
    pub link: String,
    /// The PLC's heartbeat as last written.
    pub plc_heartbeat: u16,
    /// The daemon's own heartbeat (+1 every 100 ms).
    pub heartbeat: u16,
    /// Results waiting for the PLC's acknowledgement.
    pub results_unacknowledged: usize,
}

/// The recipe judged against now.
#[derive(Debug, Clone, Serialize)]
pub struct RecipeLive {
    /// 0: none valid.
    pub id: u16,
    pub name: Option<String>,
    /// `applied`, `pending`, `rejected`.
    pub status: String,
    /// In [`Measurand::ALL`]'s order, mm.
    pub nominal_mm: [Option<f64>; Measurand::COUNT],
}

/// The master in force.
#[derive(Debug, Clone, Serialize)]
pub struct MasterLive {
    pub file: String,
    pub taught_utc: Option<String>,
    /// Since it was taught, days (`None`: unknown).
    pub age_days: Option<f64>,
}

/// Pass rate and capability over the shift.
#[derive(Debug, Clone, Serialize)]
pub struct ShiftSummary {
    /// The shift is the last this many hours.
    pub hours: f64,
    /// Its start, UTC RFC 3339.
    pub since: String,
    pub pieces: usize,
    pub passed: usize,
    /// passed / pieces; `None` without pieces.
    pub pass_rate: Option<f64>,
    /// The recipe the capability is of (the active one).
    pub recipe_id: u16,
    /// Its valid pieces in the shift.
    pub recipe_pieces: usize,
    /// Cp, Cpk, Pp, Ppk against the limits the recipe passes pieces within (`None`: fewer
    /// than 2 values).
    pub capability: PerMeasurand<Option<Capability>>,
    /// What those limits are (`grade 2 (+-2.5 %)`, `recipe limits`); `None` without the
    /// recipe.
    pub limits: PerMeasurand<Option<String>>,
}

/// `/api/status`.
#[derive(Debug, Clone, Serialize)]
pub struct LiveState {
    /// When it was read, UTC RFC 3339.
    pub time: String,
    pub software_version: String,
    pub uptime_s: u32,
    /// `ok`, `maintenance`, `out_of_spec`, `function_check`, `failure`.
    pub device_state: String,
    /// The error code's name (`none` when all is well).
    pub error: String,
    /// Status flags set, by name (`crate::line::StatusFlag`).
    pub status: Vec<String>,
    pub camera: CameraLive,
    pub plc: PlcLive,
    /// Measuring enabled by the PLC (HR 2 b1 `measure_enable`).
    pub measuring: bool,
    pub recipe: RecipeLive,
    pub master: Option<MasterLive>,
    pub pieces_total: u32,
    pub pieces_failed: u32,
    pub results_dropped: u32,
    /// Results waiting for the MQTT broker; `None`: no MQTT link configured.
    pub mqtt_backlog: Option<u64>,
    /// Connected to the MQTT broker; `None`: no MQTT link configured.
    pub mqtt_connected: Option<bool>,
    pub shift: ShiftSummary,
}

impl LiveState {
    /// The state from a line snapshot, the master, the MQTT backlog and the shift.
    pub(super) fn of(
        snapshot: LineSnapshot,
        master: Option<&MasterInfo>,
        (mqtt_backlog, mqtt_connected): (Option<u64>, Option<bool>),
        shift: ShiftSummary,
    ) -> Self {
        let now = jiff::Timestamp::now();
        let s = &snapshot.status;
        let link = if s.flags.plc_heartbeat_lost {
            "heartbeat_lost"
        } else {
            "ok"
        };
        let [major, minor, patch] = s.version;
        // The nominals as the PLC is shown them (IR 20–25): whole µm in an i32, whose least
        // value is the contract's "invalid"; 0 without a recipe.
        let to_um = |mm: f64| {
            let um = (mm * 1000.0).round() as i32;
            (um != i32::MIN).then(|| f64::from(um) / 1000.0)
        };
        let nominal_mm = snapshot
            .nominal_mm
            .map_or([Some(0.0); Measurand::COUNT], |nominals| {
                nominals.map(to_um)
            });
        Self {
            time: format!("{now:.0}"),
            software_version: format!("{major}.{minor}.{patch}"),
            uptime_s: s.uptime_s,
            device_state: s.device_state.name().to_owned(),
            error: s.error.name().to_owned(),
            status: s.flags.names(),
            camera: CameraLive {
                state: s.camera_state.name().to_owned(),
                fps: f64::from(s.camera_fps_x10) / 10.0,
                frames_dropped: saturated_u16(s.frames_dropped),
            },
            plc: PlcLive {
                link: link.to_owned(),
                plc_heartbeat: s.plc_heartbeat,
                heartbeat: s.heartbeat,
                results_unacknowledged: s.results_waiting,
            },
            measuring: s.measure_enabled,
            recipe: RecipeLive {
                id: s.active_recipe_id,
                name: snapshot.recipe_name,
                status: s.recipe_status.name().to_owned(),
                nominal_mm,
            },
            master: master.map(|m| MasterLive {
                file: m.file.clone(),
                taught_utc: m.taught_utc.clone(),
                age_days: m.taught_utc.as_deref().and_then(|t| age_days(t, now)),
            }),
            pieces_total: s.pieces_total,
            pieces_failed: s.pieces_failed,
            results_dropped: s.results_dropped,
            mqtt_backlog,
            mqtt_connected,
            shift,
        }
    }
}

/// Days from `taught` (RFC 3339) to `now`; `None` when it does not parse.
fn age_days(taught: &str, now: jiff::Timestamp) -> Option<f64> {
    let taught: jiff::Timestamp = taught.parse().ok()?;
    let seconds = now.duration_since(taught).as_secs_f64();
    Some(seconds / 86_400.0)
}

/// A count as the PLC's 16-bit counters show it: it stops at 65 535. The page and `/metrics`
/// have always given what the PLC reads; a full count would be a change of their contract.
pub(super) fn saturated_u16(count: u64) -> u16 {
    u16::try_from(count).unwrap_or(u16::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_master_taught_a_day_and_a_half_ago_is_1_5_days_old() {
        let now: jiff::Timestamp = "2026-12-15T12:00:00Z".parse().expect("time");
        let age = age_days("2026-12-14T00:00:00Z", now).expect("age");
        assert!((age - 1.5).abs() < 1e-9, "{age}");
        assert_eq!(age_days("yesterday", now), None);
    }
}
