//! The live state (`/api/status` and the page's head): one snapshot of the register map, read
//! under its lock and decoded as a PLC would read it, with the master and the shift's figures.

use serde::Serialize;

use super::MasterInfo;
use crate::capability::spc::Capability;
use crate::plc::encode::WordOrder;
use crate::plc::readout::{self, Diagnostics, ResultBlock};
use crate::plc::registers::ir;
use crate::plc::server::SharedMap;
use crate::store::PerDimension;

/// The map as read at one instant.
#[derive(Debug, Clone)]
pub(super) struct MapSnapshot {
    pub diagnostics: Diagnostics,
    pub block: ResultBlock,
    pub measuring: bool,
    pub recipe_name: Option<String>,
    pub unacknowledged: usize,
}

impl MapSnapshot {
    /// Reads the map (a few µs under its lock, as a Modbus read does).
    pub fn take(shared: &SharedMap, order: WordOrder) -> Self {
        let now = shared.now_ms();
        let (words, measuring, recipe_name, unacknowledged) = shared.with(|m| {
            (
                m.input_registers(now),
                m.measure_enabled(),
                m.active_recipe().map(|r| r.name.clone()),
                m.buffered_count(),
            )
        });
        // The slices are the blocks' own ranges, so their lengths are right by construction.
        let diagnostics = readout::diagnostics(&words[ir::DIAGNOSTICS], order)
            .expect("IR 0-39 is the diagnostics block");
        let block = readout::result_block(&words[ir::RESULT_BLOCK], order)
            .expect("IR 100-139 is the result block");
        Self {
            diagnostics,
            block,
            measuring,
            recipe_name,
            unacknowledged,
        }
    }

    /// The camera delivers frames (status b4).
    pub fn camera_ok(&self) -> bool {
        self.has_status("camera_ok")
    }

    /// The PLC's heartbeat is lost (status b7).
    pub fn plc_heartbeat_lost(&self) -> bool {
        self.has_status("plc_heartbeat_lost")
    }

    fn has_status(&self, name: &str) -> bool {
        self.block.status.iter().any(|s| s == name)
    }
}

/// The camera, as the page shows it.
#[derive(Debug, Clone, Serialize)]
pub struct CameraLive {
    /// `ok`, `disconnected`, `no_frames`, `depth_invalid`.
    pub state: String,
    pub fps: f64,
    /// Frames dropped since counters were cleared.
    pub frames_dropped: u16,
}

/// The PLC link as the daemon sees it: the PLC's heartbeat (HR 0) must change within the
/// configured timeout.
#[derive(Debug, Clone, Serialize)]
pub struct PlcLive {
    /// `ok` or `heartbeat_lost`.
    pub link: String,
    /// The PLC's heartbeat as last written (IR 8).
    pub plc_heartbeat: u16,
    /// The daemon's own heartbeat (IR 100).
    pub heartbeat: u16,
    /// Results waiting for the PLC's acknowledgement (IR 103).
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
    /// Length, width, thickness, mm.
    pub nominal_mm: [Option<f64>; 3],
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
    /// Cp, Cpk, Pp, Ppk against the recipe's grade-1 limits (`None`: fewer than 2 values).
    pub capability: PerDimension<Option<Capability>>,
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
    /// Status bits set (IR 101), by name.
    pub status: Vec<String>,
    pub camera: CameraLive,
    pub plc: PlcLive,
    /// Measuring enabled by the PLC (HR 2 b0).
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
    /// The state from a map snapshot, the master, the MQTT backlog and the shift.
    pub(super) fn of(
        snapshot: MapSnapshot,
        master: Option<&MasterInfo>,
        (mqtt_backlog, mqtt_connected): (Option<u64>, Option<bool>),
        shift: ShiftSummary,
    ) -> Self {
        let now = jiff::Timestamp::now();
        let link = if snapshot.plc_heartbeat_lost() {
            "heartbeat_lost"
        } else {
            "ok"
        };
        let d = snapshot.diagnostics;
        let b = &snapshot.block;
        Self {
            time: format!("{now:.0}"),
            software_version: d.software_version,
            uptime_s: d.uptime_s,
            device_state: d.device_state.name.to_owned(),
            error: b.error.name.to_owned(),
            status: b.status.clone(),
            camera: CameraLive {
                state: d.camera_state.name.to_owned(),
                fps: d.camera_fps,
                frames_dropped: d.frames_dropped,
            },
            plc: PlcLive {
                link: link.to_owned(),
                plc_heartbeat: d.plc_heartbeat_echo,
                heartbeat: b.heartbeat,
                results_unacknowledged: snapshot.unacknowledged,
            },
            measuring: snapshot.measuring,
            recipe: RecipeLive {
                id: d.active_recipe_id,
                name: snapshot.recipe_name,
                status: d.recipe_status.name.to_owned(),
                nominal_mm: d.nominal_mm,
            },
            master: master.map(|m| MasterLive {
                file: m.file.clone(),
                taught_utc: m.taught_utc.clone(),
                age_days: m.taught_utc.as_deref().and_then(|t| age_days(t, now)),
            }),
            pieces_total: d.pieces_total,
            pieces_failed: d.pieces_failed,
            results_dropped: d.results_dropped,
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
