//! The PLC register map (`plc-interface.md`, map version 1.0) as pure state: results FIFO and
//! handshake, counters, status bits, heartbeats both ways, commands and recipe writes. It holds
//! no clock: every call that depends on time is given the time in milliseconds. One lock around
//! it makes every Modbus request one consistent snapshot.

use std::collections::VecDeque;

use crate::verdict::{DimensionSpec, DimensionVerdict, Recipe};

/// `map_version`, IR 0.
pub const MAP_VERSION: u16 = 0x0100;
/// The invalid sentinel of int32 lengths.
pub const INVALID_I32: i32 = i32::MIN;
/// The invalid sentinel of int16 relative deviations.
pub const INVALID_I16: i16 = i16::MIN;

/// Status bits, IR 101.
pub mod status {
    /// Running, recipe valid, camera ok.
    pub const READY: u16 = 1 << 0;
    /// An unacknowledged result is shown (buffered mode).
    pub const RESULT_AVAILABLE: u16 = 1 << 1;
    /// A piece is being measured.
    pub const BUSY: u16 = 1 << 2;
    /// error_code ≠ 0.
    pub const FAULT: u16 = 1 << 3;
    /// The camera delivers frames.
    pub const CAMERA_OK: u16 = 1 << 4;
    /// The active recipe is valid.
    pub const RECIPE_VALID: u16 = 1 << 5;
    /// A result was dropped from the full FIFO (latched until cleared).
    pub const BUFFER_OVERFLOW: u16 = 1 << 6;
    /// The PLC's heartbeat has not changed within the timeout.
    pub const PLC_HEARTBEAT_LOST: u16 = 1 << 7;
    /// Buffered (acknowledge) mode.
    pub const BUFFERED_MODE: u16 = 1 << 8;
    /// Frames come from a recording.
    pub const REPLAY: u16 = 1 << 9;
}

/// Verdict bits, IR 107.
pub mod verdict_bits {
    /// Piece pass.
    pub const PASS: u16 = 1 << 0;
    /// Length pass.
    pub const LENGTH_PASS: u16 = 1 << 1;
    /// Width pass.
    pub const WIDTH_PASS: u16 = 1 << 2;
    /// Thickness pass.
    pub const THICKNESS_PASS: u16 = 1 << 3;
    /// Measurement valid.
    pub const VALID: u16 = 1 << 4;
    /// Too short.
    pub const TOO_SHORT: u16 = 1 << 5;
    /// Too long.
    pub const TOO_LONG: u16 = 1 << 6;
    /// Too narrow.
    pub const TOO_NARROW: u16 = 1 << 7;
    /// Too wide.
    pub const TOO_WIDE: u16 = 1 << 8;
    /// Too thin.
    pub const TOO_THIN: u16 = 1 << 9;
    /// Too thick.
    pub const TOO_THICK: u16 = 1 << 10;
    /// Length invalid.
    pub const LENGTH_INVALID: u16 = 1 << 11;
    /// Width invalid.
    pub const WIDTH_INVALID: u16 = 1 << 12;
    /// Thickness invalid.
    pub const THICKNESS_INVALID: u16 = 1 << 13;
}

/// `error_code`, IR 102 (documented in the README).
pub mod error_code {
    /// No error.
    pub const NONE: u16 = 0;
    /// The camera is disconnected.
    pub const CAMERA_DISCONNECTED: u16 = 1;
    /// The camera delivers no frames (stalled).
    pub const NO_FRAMES: u16 = 2;
    /// The recording being replayed failed or ended.
    pub const REPLAY_FAILED: u16 = 3;
    /// The configured recipe is invalid.
    pub const RECIPE_INVALID: u16 = 4;
    /// The measurement worker stopped.
    pub const WORKER_STOPPED: u16 = 5;
    /// The belt has moved against its taught reference (camera bumped or sagging).
    pub const DRIFT: u16 = 6;
}

/// A Modbus exception, for protocol errors only.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exception {
    /// 01: function not supported.
    IllegalFunction,
    /// 02: address outside the map, or a write to a read-only register.
    IllegalAddress,
    /// 03: quantity out of range or a value out of range for that register.
    IllegalValue,
}

/// Order of the 16-bit words of 32- and 64-bit values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WordOrder {
    /// High word first (the map's default).
    #[default]
    Abcd,
    /// Low word first.
    Cdab,
}

/// A piece's result as the PLC sees it (sequence numbers are added on publishing).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PieceReport {
    /// The piece passes.
    pub pass: bool,
    /// The measurement is valid.
    pub valid: bool,
    /// Length.
    pub length: DimensionVerdict,
    /// Width.
    pub width: DimensionVerdict,
    /// Thickness.
    pub thickness: DimensionVerdict,
    /// Worst grade, 0 if any invalid.
    pub overall_grade: u16,
    /// Confidence 0–1000.
    pub quality: u16,
    /// Quality flags (PLC bits 0–5).
    pub quality_flags: u16,
    /// Recipe judged against.
    pub recipe_id: u16,
    /// UTC µs of the frame the verdict rests on.
    pub timestamp_us: u64,
    /// Camera frame number.
    pub frame_id: u32,
    /// Frame capture to publication, ms.
    pub latency_ms: u16,
}

/// A published result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Published {
    /// `result_seq`, 1…65535.
    pub seq: u16,
    /// `piece_no`.
    pub piece_no: u32,
    /// The PLC's tag latched for this piece.
    pub piece_tag: u32,
    /// The result.
    pub report: PieceReport,
}

/// Static settings of the map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapSettings {
    /// FIFO depth (buffered mode).
    pub fifo_depth: usize,
    /// Holding registers refuse writes (recipes come only from the config file).
    pub holding_read_only: bool,
    /// PLC heartbeat timeout, ms.
    pub plc_heartbeat_timeout_ms: u64,
    /// Word order of 32/64-bit values.
    pub word_order: WordOrder,
    /// Power-on handshake mode: buffered (true) or latest.
    pub buffered: bool,
    /// Frames come from a recording.
    pub replay: bool,
    /// Software version (major, minor, patch).
    pub version: [u16; 3],
}

/// Camera state, IR 2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CameraState {
    /// Frames arrive.
    #[default]
    Ok = 0,
    /// The camera is gone.
    Disconnected = 1,
    /// No frames arrive.
    NoFrames = 2,
    /// Frames arrive but carry no usable depth.
    DepthInvalid = 3,
}

const HR_COUNT: usize = 21;

/// The whole map's state.
#[derive(Debug, Clone)]
pub struct PlcMap {
    /// Fixed settings.
    settings: MapSettings,
    /// HR 0–20 as last written.
    holding: [u16; HR_COUNT],
    /// Unacknowledged results, oldest (shown) first.
    fifo: VecDeque<Published>,
    /// What the block shows when the FIFO is empty, or the newest in latest mode.
    last: Option<Published>,
    /// The next `result_seq`.
    next_seq: u16,
    /// Pieces since counters were cleared.
    piece_no: u32,
    /// `pieces_total`.
    pieces_total: u32,
    /// `pieces_failed`.
    pieces_failed: u32,
    /// `results_dropped`.
    results_dropped: u32,
    /// Frames dropped by the acquisition since counters were cleared.
    frames_dropped: u64,
    /// Frames dropped before the last clear (the acquisition's counter only grows).
    frames_dropped_base: u64,
    /// IR 100, +1 every 100 ms.
    heartbeat: u16,
    /// b6 latch.
    overflow: bool,
    /// `error_code`.
    error: u16,
    /// Camera state and fps × 10.
    camera: (CameraState, u16),
    /// Whether a piece is in flight.
    busy: bool,
    /// The recipe verdicts are judged against now.
    active: Option<Recipe>,
    /// A recipe written over Modbus, to apply at the next piece boundary.
    pending: Option<Recipe>,
    /// `recipe_status`.
    recipe_status: u16,
    /// `recipe_ack_seq`.
    recipe_ack: u16,
    /// `command_ack_seq`, `command_result`.
    command: (u16, u16),
    /// When the PLC's heartbeat last changed, ms; start time until it does.
    plc_heartbeat_at: u64,
    /// The frame at which the drift watch raised its alarm, while it stands.
    drift_frame: Option<u64>,
    /// Start time, ms, for uptime.
    started_at: u64,
    /// Last time seen, ms.
    now: u64,
}

impl PlcMap {
    /// A fresh map at time `now_ms` with the configured recipe (None: no valid recipe).
    pub fn new(settings: MapSettings, recipe: Option<Recipe>, now_ms: u64) -> Self {
        let mut holding = [0u16; HR_COUNT];
        holding[2] = if settings.buffered { 0b11 } else { 0b10 }; // measure enabled
        Self {
            settings,
            holding,
            fifo: VecDeque::new(),
            last: None,
            next_seq: 1,
            piece_no: 0,
            pieces_total: 0,
            pieces_failed: 0,
            results_dropped: 0,
            frames_dropped: 0,
            frames_dropped_base: 0,
            heartbeat: 0,
            overflow: false,
            error: if recipe.is_some() {
                error_code::NONE
            } else {
                error_code::RECIPE_INVALID
            },
            camera: (CameraState::Ok, 0),
            busy: false,
            active: recipe,
            pending: None,
            recipe_status: 0,
            recipe_ack: 0,
            command: (0, 0),
            plc_heartbeat_at: now_ms,
            drift_frame: None,
            started_at: now_ms,
            now: now_ms,
        }
    }

    /// Buffered (acknowledge) mode is on.
    pub fn buffered(&self) -> bool {
        self.holding[2] & 1 != 0
    }

    /// Measuring is enabled by the PLC (HR 2 b1).
    pub fn measure_enabled(&self) -> bool {
        self.holding[2] & 2 != 0
    }

    /// The recipe in force.
    pub fn active_recipe(&self) -> Option<&Recipe> {
        self.active.as_ref()
    }

    /// The tag the PLC gave for the next piece.
    pub fn next_piece_tag(&self) -> u32 {
        u32::from(self.holding[5]) << 16 | u32::from(self.holding[6])
    }

    /// Advances the heartbeat by one (called every 100 ms).
    pub fn tick(&mut self, now_ms: u64) {
        self.heartbeat = self.heartbeat.wrapping_add(1);
        self.now = self.now.max(now_ms);
    }

    /// Reports the camera's state and frame rate.
    pub fn set_camera(&mut self, state: CameraState, fps_x10: u16, error: u16) {
        self.camera = (state, fps_x10);
        if error != error_code::NONE
            || matches!(
                self.error,
                error_code::CAMERA_DISCONNECTED | error_code::NO_FRAMES | error_code::REPLAY_FAILED
            )
        {
            self.error = error;
        }
    }

    /// Raises the drift alarm (device_state 2, error_code 6) at `frame`; it stands until
    /// cleared by command 2 (and is raised again if the belt is still out).
    pub fn raise_drift(&mut self, frame: u64) {
        if self.drift_frame.is_none() {
            self.drift_frame = Some(frame);
        }
        self.error = error_code::DRIFT;
    }

    /// The frame the standing drift alarm was raised at.
    pub fn drift_frame(&self) -> Option<u64> {
        self.drift_frame
    }

    /// Sets or clears an error code.
    pub fn set_error(&mut self, code: u16) {
        self.error = code;
    }

    /// The acquisition's running count of dropped frames.
    pub fn set_frames_dropped(&mut self, total: u64) {
        self.frames_dropped = total;
    }

    /// A piece boundary: a new piece starts (or none is in flight). A pending recipe takes
    /// effect here. Returns the recipe the piece is to be judged against.
    pub fn piece_boundary(&mut self, piece_starts: bool) -> Option<Recipe> {
        if let Some(recipe) = self.pending.take() {
            self.active = Some(recipe);
            self.recipe_status = 0;
            if self.error == error_code::RECIPE_INVALID {
                self.error = error_code::NONE;
            }
        }
        self.busy = piece_starts;
        self.active.clone()
    }

    /// Marks the piece in flight as finished.
    pub fn piece_done(&mut self) {
        self.busy = false;
    }

    /// Publishes a piece's result: a new `result_seq` and `piece_no`, into the FIFO (buffered)
    /// or as the newest (latest). Returns what was published.
    pub fn publish(&mut self, report: PieceReport) -> Published {
        let published = Published {
            seq: self.next_seq,
            piece_no: self.piece_no.wrapping_add(1),
            piece_tag: self.next_piece_tag(),
            report,
        };
        self.next_seq = if self.next_seq == u16::MAX {
            1
        } else {
            self.next_seq + 1
        };
        self.piece_no = published.piece_no;
        self.pieces_total = self.pieces_total.wrapping_add(1);
        if !report.pass {
            self.pieces_failed = self.pieces_failed.wrapping_add(1);
        }
        if self.buffered() {
            if self.fifo.len() >= self.settings.fifo_depth.max(1) {
                self.fifo.pop_front();
                self.overflow = true;
                self.results_dropped = self.results_dropped.wrapping_add(1);
            }
            self.fifo.push_back(published);
        }
        self.last = Some(published);
        published
    }

    /// The result the block shows now.
    pub fn shown(&self) -> Option<&Published> {
        if self.buffered() {
            self.fifo.front().or(self.last.as_ref())
        } else {
            self.last.as_ref()
        }
    }

    /// Results dropped from the full FIFO since counters were cleared.
    pub fn results_dropped(&self) -> u32 {
        self.results_dropped
    }

    /// Unacknowledged results (buffered mode).
    pub fn buffered_count(&self) -> usize {
        if self.buffered() { self.fifo.len() } else { 0 }
    }

    fn status(&self) -> u16 {
        let recipe_valid = self.active.is_some();
        let camera_ok = self.camera.0 == CameraState::Ok;
        let mut bits = 0;
        let mut set = |bit: u16, on: bool| {
            if on {
                bits |= bit;
            }
        };
        set(
            status::READY,
            recipe_valid && camera_ok && self.measure_enabled(),
        );
        set(
            status::RESULT_AVAILABLE,
            self.buffered() && !self.fifo.is_empty(),
        );
        set(status::BUSY, self.busy);
        set(status::FAULT, self.error != 0);
        set(status::CAMERA_OK, camera_ok);
        set(status::RECIPE_VALID, recipe_valid);
        set(status::BUFFER_OVERFLOW, self.overflow);
        set(
            status::PLC_HEARTBEAT_LOST,
            self.now.saturating_sub(self.plc_heartbeat_at) > self.settings.plc_heartbeat_timeout_ms,
        );
        set(status::BUFFERED_MODE, self.buffered());
        set(status::REPLAY, self.settings.replay);
        bits
    }

    fn put32(&self, out: &mut [u16], at: usize, value: u32) {
        let (hi, lo) = ((value >> 16) as u16, value as u16);
        (out[at], out[at + 1]) = match self.settings.word_order {
            WordOrder::Abcd => (hi, lo),
            WordOrder::Cdab => (lo, hi),
        };
    }

    fn put64(&self, out: &mut [u16], at: usize, value: u64) {
        let words = [
            (value >> 48) as u16,
            (value >> 32) as u16,
            (value >> 16) as u16,
            value as u16,
        ];
        let ordered = match self.settings.word_order {
            WordOrder::Abcd => words,
            WordOrder::Cdab => [words[3], words[2], words[1], words[0]],
        };
        out[at..at + 4].copy_from_slice(&ordered);
    }

    /// Input registers 0–139 as one snapshot (40–99 are outside the map and read as 0 here;
    /// the server refuses to serve them).
    pub fn input_registers(&self, now_ms: u64) -> [u16; 140] {
        let now = self.now.max(now_ms);
        let mut ir = [0u16; 140];
        ir[0] = MAP_VERSION;
        let failure = matches!(
            self.error,
            error_code::CAMERA_DISCONNECTED
                | error_code::NO_FRAMES
                | error_code::REPLAY_FAILED
                | error_code::WORKER_STOPPED
        );
        ir[1] = if failure {
            4
        } else if self.drift_frame.is_some() {
            2
        } else {
            0
        };
        ir[2] = self.camera.0 as u16;
        ir[3] = self.camera.1;
        ir[4] = self.active.as_ref().map_or(0, |r| r.id);
        ir[5] = self.recipe_status;
        ir[6] = self.recipe_ack;
        ir[7] = self.holding[0];
        ir[8] = self.holding[1];
        ir[9] = self.command.0;
        ir[10] = self.command.1;
        self.put32(&mut ir, 11, self.pieces_total);
        self.put32(&mut ir, 13, self.pieces_failed);
        self.put32(&mut ir, 15, self.results_dropped);
        ir[17] = (self.frames_dropped - self.frames_dropped_base.min(self.frames_dropped))
            .min(u64::from(u16::MAX)) as u16;
        self.put32(
            &mut ir,
            18,
            (now.saturating_sub(self.started_at) / 1000) as u32,
        );
        if let Some(r) = &self.active {
            for (k, spec) in [&r.length, &r.width, &r.thickness].iter().enumerate() {
                self.put32(&mut ir, 20 + 2 * k, um(spec.nominal_mm) as u32);
                ir[26 + k] = u16::from(spec.grade);
            }
        }
        ir[29..32].copy_from_slice(&self.settings.version);
        // The result block.
        ir[100] = self.heartbeat;
        let mut snapshot = self.clone();
        snapshot.now = now;
        ir[101] = snapshot.status();
        ir[102] = self.error;
        ir[103] = self.buffered_count().min(usize::from(u16::MAX)) as u16;
        let dims = |p: &Published| [p.report.length, p.report.width, p.report.thickness];
        match self.shown() {
            None => {
                for k in 0..3 {
                    self.put32(&mut ir, 112 + 2 * k, INVALID_I32 as u32);
                    self.put32(&mut ir, 118 + 2 * k, INVALID_I32 as u32);
                    ir[124 + k] = INVALID_I16 as u16;
                }
            }
            Some(p) => {
                ir[104] = p.seq;
                self.put32(&mut ir, 105, p.piece_no);
                let r = &p.report;
                let d = dims(p);
                let mut v = 0;
                let mut set = |bit: u16, on: bool| {
                    if on {
                        v |= bit;
                    }
                };
                set(verdict_bits::PASS, r.pass);
                set(verdict_bits::LENGTH_PASS, d[0].pass);
                set(verdict_bits::WIDTH_PASS, d[1].pass);
                set(verdict_bits::THICKNESS_PASS, d[2].pass);
                set(verdict_bits::VALID, r.valid);
                set(verdict_bits::TOO_SHORT, d[0].too_small);
                set(verdict_bits::TOO_LONG, d[0].too_large);
                set(verdict_bits::TOO_NARROW, d[1].too_small);
                set(verdict_bits::TOO_WIDE, d[1].too_large);
                set(verdict_bits::TOO_THIN, d[2].too_small);
                set(verdict_bits::TOO_THICK, d[2].too_large);
                set(verdict_bits::LENGTH_INVALID, d[0].value_um.is_none());
                set(verdict_bits::WIDTH_INVALID, d[1].value_um.is_none());
                set(verdict_bits::THICKNESS_INVALID, d[2].value_um.is_none());
                ir[107] = v;
                ir[108] = r.overall_grade;
                for k in 0..3 {
                    ir[109 + k] = u16::from(d[k].grade);
                    self.put32(
                        &mut ir,
                        112 + 2 * k,
                        d[k].value_um.unwrap_or(INVALID_I32) as u32,
                    );
                    self.put32(
                        &mut ir,
                        118 + 2 * k,
                        d[k].deviation_um.unwrap_or(INVALID_I32) as u32,
                    );
                    ir[124 + k] = d[k].deviation_cpct.unwrap_or(INVALID_I16) as u16;
                }
                ir[127] = r.quality;
                ir[128] = r.quality_flags;
                ir[129] = r.recipe_id;
                self.put32(&mut ir, 130, p.piece_tag);
                self.put64(&mut ir, 132, r.timestamp_us);
                self.put32(&mut ir, 136, r.frame_id);
                ir[138] = r.latency_ms;
                ir[139] = p.seq;
            }
        }
        ir
    }

    /// FC04 (`mirror = false`) or FC03 on the mirrors at 1000 + n.
    fn read_input(&self, start: u16, count: u16, now_ms: u64) -> Result<Vec<u16>, Exception> {
        let (start, end) = (usize::from(start), usize::from(start) + usize::from(count));
        let in_block = |lo: usize, hi: usize| start >= lo && end <= hi;
        if !(in_block(0, 40) || in_block(100, 140)) {
            return Err(Exception::IllegalAddress);
        }
        Ok(self.input_registers(now_ms)[start..end].to_vec())
    }

    /// Serves a read of input registers (FC04).
    pub fn read_input_registers(
        &self,
        start: u16,
        count: u16,
        now_ms: u64,
    ) -> Result<Vec<u16>, Exception> {
        check_quantity(count, 125)?;
        self.read_input(start, count, now_ms)
    }

    /// Serves a read of holding registers (FC03): HR 0–20 and the mirrors at 1000 + n.
    pub fn read_holding_registers(
        &self,
        start: u16,
        count: u16,
        now_ms: u64,
    ) -> Result<Vec<u16>, Exception> {
        check_quantity(count, 125)?;
        let end = u32::from(start) + u32::from(count);
        if end <= HR_COUNT as u32 {
            return Ok(self.holding[usize::from(start)..end as usize].to_vec());
        }
        if start >= 1000 {
            return self.read_input(start - 1000, count, now_ms);
        }
        Err(Exception::IllegalAddress)
    }

    /// Serves a write of holding registers (FC06 with one value, FC16 with several): the
    /// whole write is checked first and applied only if every value is acceptable.
    pub fn write_holding_registers(
        &mut self,
        start: u16,
        values: &[u16],
        now_ms: u64,
    ) -> Result<(), Exception> {
        check_quantity(values.len().min(usize::from(u16::MAX)) as u16, 123)?;
        let end = usize::from(start) + values.len();
        if end > HR_COUNT || (usize::from(start)..end).any(|a| (7..=9).contains(&a)) {
            return Err(Exception::IllegalAddress);
        }
        if self.settings.holding_read_only {
            return Err(Exception::IllegalAddress);
        }
        for (k, &value) in values.iter().enumerate() {
            let valid = match usize::from(start) + k {
                2 => value & !0b11 == 0,
                3 => value <= 2,
                _ => true,
            };
            if !valid {
                return Err(Exception::IllegalValue);
            }
        }
        self.now = self.now.max(now_ms);
        let before = self.holding;
        self.holding[usize::from(start)..end].copy_from_slice(values);
        let wrote = |a: usize| (usize::from(start)..end).contains(&a);
        if wrote(0) {
            self.acknowledge(self.holding[0]);
        }
        if wrote(1) && self.holding[1] != before[1] {
            self.plc_heartbeat_at = self.now;
        }
        if wrote(2) && (self.holding[2] & 1) != (before[2] & 1) {
            // Leaving buffered mode shows the newest result; entering it starts an empty FIFO.
            self.fifo.clear();
        }
        if wrote(4) && self.holding[4] != before[4] {
            self.run_command(self.holding[3]);
            self.command.0 = self.holding[4];
        }
        if wrote(20) && self.holding[20] != before[20] {
            self.take_recipe();
            self.recipe_ack = self.holding[20];
        }
        Ok(())
    }

    fn acknowledge(&mut self, seq: u16) {
        if self.buffered() && self.fifo.front().is_some_and(|p| p.seq == seq) {
            self.fifo.pop_front();
        }
    }

    fn run_command(&mut self, command: u16) {
        self.command.1 = match command {
            0 => 0,
            1 => {
                self.piece_no = 0;
                self.pieces_total = 0;
                self.pieces_failed = 0;
                self.results_dropped = 0;
                self.frames_dropped_base = self.frames_dropped;
                0
            }
            2 => {
                self.overflow = false;
                self.drift_frame = None;
                if self.error != error_code::RECIPE_INVALID {
                    self.error = error_code::NONE;
                }
                0
            }
            _ => 1,
        };
    }

    fn take_recipe(&mut self) {
        let h = &self.holding;
        let i32_at = |a: usize| (u32::from(h[a]) << 16 | u32::from(h[a + 1])) as i32;
        let spec = |nominal_um: i32, grade: u16| DimensionSpec {
            nominal_mm: f64::from(nominal_um) / 1000.0,
            grade: grade.min(255) as u8,
            lower_mm: None,
            upper_mm: None,
        };
        let recipe = Recipe {
            id: h[10],
            name: String::new(),
            length: spec(i32_at(11), h[17]),
            width: spec(i32_at(13), h[18]),
            thickness: spec(i32_at(15), h[19]),
        };
        if recipe.validate().is_ok() {
            self.pending = Some(recipe);
            self.recipe_status = 1;
            if !self.busy {
                self.piece_boundary(false);
            }
        } else {
            self.pending = None;
            self.recipe_status = 2;
        }
    }
}

fn check_quantity(count: u16, max: u16) -> Result<(), Exception> {
    if count == 0 || count > max {
        Err(Exception::IllegalValue)
    } else {
        Ok(())
    }
}

fn um(mm: f64) -> i32 {
    (mm * 1000.0).round() as i32
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> MapSettings {
        MapSettings {
            fifo_depth: 3,
            holding_read_only: false,
            plc_heartbeat_timeout_ms: 2000,
            word_order: WordOrder::Abcd,
            buffered: true,
            replay: true,
            version: [0, 1, 0],
        }
    }

    fn report(pass: bool, length_um: i32) -> PieceReport {
        let dim = |v: i32| DimensionVerdict {
            value_um: Some(v),
            deviation_um: Some(v - 150_000),
            deviation_cpct: Some(((v - 150_000) / 15) as i16),
            grade: 1,
            pass,
            too_small: false,
            too_large: !pass,
        };
        PieceReport {
            pass,
            valid: true,
            length: dim(length_um),
            width: dim(37_000),
            thickness: dim(26_000),
            overall_grade: 1,
            quality: 900,
            quality_flags: 0,
            recipe_id: 1,
            timestamp_us: 0x0102_0304_0506_0708,
            frame_id: 70_000,
            latency_ms: 12,
        }
    }

    fn map() -> PlcMap {
        PlcMap::new(settings(), Some(Recipe::nominal(150.0, 37.0, 26.0)), 0)
    }

    fn i32_at(ir: &[u16], a: usize) -> i32 {
        (u32::from(ir[a]) << 16 | u32::from(ir[a + 1])) as i32
    }

    #[test]
    fn empty_block_reads_invalid_sentinels() {
        let m = map();
        let ir = m.input_registers(0);
        assert_eq!(ir[0], 0x0100);
        assert_eq!(ir[104], 0, "no result yet");
        assert_eq!(i32_at(&ir, 112), i32::MIN);
        assert_eq!(ir[124], 0x8000);
        assert_eq!(ir[101] & status::READY, status::READY);
        assert_eq!(ir[101] & status::RESULT_AVAILABLE, 0);
        assert_ne!(ir[101] & status::BUFFERED_MODE, 0);
        assert_ne!(ir[101] & status::REPLAY, 0);
        assert_eq!(i32_at(&ir, 20), 150_000);
        assert_eq!(&ir[26..29], &[2, 2, 2]);
    }

    #[test]
    fn buffered_handshake_shows_oldest_and_acks_idempotently() {
        let mut m = map();
        m.publish(report(true, 150_100));
        m.publish(report(false, 156_000));
        let ir = m.input_registers(0);
        assert_eq!((ir[104], ir[139], ir[103]), (1, 1, 2));
        assert_eq!(i32_at(&ir, 105), 1);
        assert_eq!(i32_at(&ir, 112), 150_100);
        assert_ne!(ir[101] & status::RESULT_AVAILABLE, 0);
        assert_eq!(
            ir[107] & (verdict_bits::PASS | verdict_bits::VALID),
            verdict_bits::PASS | verdict_bits::VALID
        );
        // A wrong ack does nothing; the right one shows the next result at once.
        m.write_holding_registers(0, &[2], 0).expect("write");
        assert_eq!(m.input_registers(0)[104], 1);
        m.write_holding_registers(0, &[1], 0).expect("write");
        let ir = m.input_registers(0);
        assert_eq!((ir[104], ir[103]), (2, 1));
        assert_ne!(ir[107] & verdict_bits::TOO_LONG, 0);
        // Acknowledging again changes nothing; the last data stays visible after the FIFO empties.
        m.write_holding_registers(0, &[1], 0).expect("write");
        m.write_holding_registers(0, &[2], 0).expect("write");
        let ir = m.input_registers(0);
        assert_eq!((ir[104], ir[103]), (2, 0));
        assert_eq!(ir[101] & status::RESULT_AVAILABLE, 0);
        assert_eq!(i32_at(&ir, 11), 2);
        assert_eq!(i32_at(&ir, 13), 1);
    }

    #[test]
    fn overflow_drops_oldest_latches_and_counts() {
        let mut m = map();
        for k in 0..5 {
            m.publish(report(true, 150_000 + k));
        }
        let ir = m.input_registers(0);
        assert_ne!(ir[101] & status::BUFFER_OVERFLOW, 0);
        assert_eq!(i32_at(&ir, 15), 2, "results_dropped");
        assert_eq!(ir[104], 3, "the oldest kept is shown");
        assert_eq!(ir[103], 3);
        // Clear latched errors and overflow: command 2, sequence changes.
        m.write_holding_registers(3, &[2, 1], 0).expect("command");
        let ir = m.input_registers(0);
        assert_eq!(ir[101] & status::BUFFER_OVERFLOW, 0);
        assert_eq!((ir[9], ir[10]), (1, 0));
        // Clear counters.
        m.write_holding_registers(3, &[1, 2], 0).expect("command");
        let ir = m.input_registers(0);
        assert_eq!((i32_at(&ir, 11), i32_at(&ir, 15)), (0, 0));
        let next = m.publish(report(true, 150_000));
        assert_eq!(next.piece_no, 1, "piece_no counts from the clear");
        // An unknown command is refused as a value out of range.
        assert_eq!(
            m.write_holding_registers(3, &[9, 3], 0),
            Err(Exception::IllegalValue)
        );
    }

    #[test]
    fn latest_mode_shows_newest_without_ack() {
        let mut m = map();
        m.write_holding_registers(2, &[0b10], 0)
            .expect("latest mode");
        m.publish(report(true, 150_001));
        m.publish(report(true, 150_002));
        let ir = m.input_registers(0);
        assert_eq!((ir[104], ir[103]), (2, 0));
        assert_eq!(
            ir[101] & (status::BUFFERED_MODE | status::RESULT_AVAILABLE),
            0
        );
        assert_eq!(i32_at(&ir, 112), 150_002);
    }

    #[test]
    fn sequence_wraps_and_skips_zero() {
        let mut m = map();
        m.next_seq = u16::MAX;
        assert_eq!(m.publish(report(true, 1)).seq, u16::MAX);
        assert_eq!(m.publish(report(true, 1)).seq, 1);
    }

    #[test]
    fn plc_heartbeat_timeout_sets_b7() {
        let mut m = map();
        m.write_holding_registers(1, &[1], 500).expect("hb");
        assert_eq!(m.input_registers(2400)[101] & status::PLC_HEARTBEAT_LOST, 0);
        assert_ne!(m.input_registers(2600)[101] & status::PLC_HEARTBEAT_LOST, 0);
        m.write_holding_registers(1, &[2], 2700).expect("hb");
        let ir = m.input_registers(2700);
        assert_eq!(ir[101] & status::PLC_HEARTBEAT_LOST, 0);
        assert_eq!(ir[8], 2);
    }

    #[test]
    fn recipe_write_is_validated_as_a_block_and_applied_at_a_boundary() {
        let mut m = map();
        m.piece_boundary(true); // a piece is in flight
        let mut block = [7u16, 0, 40_000, 0, 10_000, 0, 5_000, 1, 1, 3, 1];
        block[1] = (160_000u32 >> 16) as u16;
        block[2] = 160_000u32 as u16;
        m.write_holding_registers(10, &block, 0).expect("recipe");
        let ir = m.input_registers(0);
        assert_eq!(
            (ir[4], ir[5], ir[6]),
            (1, 1, 1),
            "pending until the next piece"
        );
        let recipe = m.piece_boundary(true).expect("recipe");
        assert_eq!(recipe.id, 7);
        assert_eq!(recipe.length.nominal_mm, 160.0);
        assert_eq!(recipe.thickness.grade, 3);
        let ir = m.input_registers(0);
        assert_eq!((ir[4], ir[5]), (7, 0));
        // A grade of 5 rejects the whole block; the active recipe stays.
        block[7] = 5;
        block[10] = 2;
        m.write_holding_registers(10, &block, 0)
            .expect("write accepted");
        let ir = m.input_registers(0);
        assert_eq!((ir[4], ir[5], ir[6]), (7, 2, 2));
    }

    #[test]
    fn protocol_errors_are_exceptions() {
        let mut m = map();
        assert_eq!(
            m.read_input_registers(30, 20, 0),
            Err(Exception::IllegalAddress)
        );
        assert_eq!(
            m.read_input_registers(100, 126, 0),
            Err(Exception::IllegalValue)
        );
        assert_eq!(
            m.read_input_registers(100, 0, 0),
            Err(Exception::IllegalValue)
        );
        assert!(m.read_input_registers(100, 40, 0).is_ok());
        assert!(m.read_holding_registers(1100, 40, 0).is_ok(), "mirror");
        assert_eq!(
            m.read_holding_registers(1100, 40, 0),
            m.read_input_registers(100, 40, 0)
        );
        assert_eq!(
            m.read_holding_registers(15, 10, 0),
            Err(Exception::IllegalAddress)
        );
        assert_eq!(
            m.write_holding_registers(1000, &[1], 0),
            Err(Exception::IllegalAddress)
        );
        assert_eq!(
            m.write_holding_registers(8, &[1], 0),
            Err(Exception::IllegalAddress)
        );
        assert_eq!(
            m.write_holding_registers(2, &[0b100], 0),
            Err(Exception::IllegalValue)
        );
        let mut ro = PlcMap::new(
            MapSettings {
                holding_read_only: true,
                ..settings()
            },
            None,
            0,
        );
        assert_eq!(
            ro.write_holding_registers(0, &[1], 0),
            Err(Exception::IllegalAddress)
        );
        assert_ne!(
            ro.input_registers(0)[101] & status::FAULT,
            0,
            "no recipe: fault"
        );
    }

    #[test]
    fn cdab_word_order() {
        let mut m = PlcMap::new(
            MapSettings {
                word_order: WordOrder::Cdab,
                ..settings()
            },
            None,
            0,
        );
        m.publish(report(true, 0x0001_0002));
        let ir = m.input_registers(0);
        assert_eq!((ir[112], ir[113]), (2, 1));
        assert_eq!(&ir[132..136], &[0x0708, 0x0506, 0x0304, 0x0102]);
    }
}
