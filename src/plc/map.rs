//! The PLC register map (`plc-interface.md`, map version 1.0) as pure state: the results
//! handshake, counters, status, heartbeats both ways, commands and recipe writes. It holds no
//! clock: every call that depends on time is given the time in milliseconds. One lock around it
//! makes every Modbus request one consistent snapshot; reads encode straight from this state
//! (through [`super::encode`]) without copying the FIFO or the recipes.
//!
//! Persistence stays outside: a result is numbered by [`PlcMap::prepare`], made durable by the
//! caller, and only then shown by [`PlcMap::show`]; what the PLC changes (acknowledges, control
//! writes, applied recipes, cleared counters) is journalled as [`MapEvent`]s for the caller to
//! record ([`PlcMap::take_events`]); [`PlcMap::restore`] puts a recorded state back.

use super::encode::{InputWords, StatusInputs, encode_active_recipe, encode_shown, status_word};
use super::handshake::{ResultQueue, seq_after};
use super::registers::{
    command, command_result, control, device_state, hr, ir, quantity, recipe_status,
};
use crate::verdict::{DimensionSpec, Recipe};

pub use super::encode::{PieceReport, Published, WordOrder};
use super::registers::MAP_VERSION;
pub use super::registers::{CameraState, diagnostic_flags, error_code, status, verdict_bits};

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

/// What the PLC set that must outlive a restart: HR 2 and the recipe it applied.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlState {
    /// HR 2 b1.
    pub measure_enabled: bool,
    /// HR 2 b0.
    pub buffered: bool,
    /// The recipe in force when the PLC wrote it over Modbus (HR 10–20); `None` when the
    /// configuration's recipe is in force.
    pub plc_recipe: Option<Recipe>,
}

/// A change the caller records (in order) so that a restart resumes where the PLC left off.
#[derive(Debug, Clone, PartialEq)]
pub enum MapEvent {
    /// The PLC acknowledged this result; it left the FIFO.
    Acknowledged {
        /// Its `result_seq`.
        seq: u16,
    },
    /// The FIFO was full: this unacknowledged result was dropped to make room.
    Dropped {
        /// Its `result_seq`.
        seq: u16,
    },
    /// The handshake mode changed: every unacknowledged result left the FIFO unread.
    FifoCleared,
    /// The PLC cleared the counters (command 1): `piece_no` counts from 1 again.
    CountersCleared,
    /// The control state changed (HR 2 written, or a recipe written over Modbus applied).
    Control(ControlState),
}

/// A recorded state to resume from (what a store gives back on start).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MapRestore {
    /// Results not yet acknowledged, dropped or cleared, oldest first.
    pub waiting: Vec<Published>,
    /// The last result made durable (shown when the FIFO is empty, and in latest mode).
    pub newest: Option<Published>,
    /// The last `result_seq` used; `None` when none ever was.
    pub last_seq: Option<u16>,
    /// The last `piece_no` used (0 after a clear of the counters).
    pub last_piece_no: u32,
    /// The last `result_seq` the PLC acknowledged (IR 7 echoes it until the PLC writes HR 0).
    pub last_ack_seq: u16,
    /// The PLC's control state; `None` when it never wrote one (the configuration's holds).
    pub control: Option<ControlState>,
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

/// The whole map's state.
#[derive(Debug, Clone)]
pub struct PlcMap {
    /// Fixed settings.
    settings: MapSettings,
    /// HR 0–20 as last written.
    holding: [u16; hr::COUNT],
    /// The results handshake.
    results: ResultQueue,
    /// `pieces_total`.
    pieces_total: u32,
    /// `pieces_failed`.
    pieces_failed: u32,
    /// `results_dropped`.
    results_dropped: u32,
    /// Frames dropped by the acquisition since it started.
    frames_dropped: u64,
    /// Frames dropped before the last clear (the acquisition's counter only grows).
    frames_dropped_base: u64,
    /// IR 100, +1 every 100 ms.
    heartbeat: u16,
    /// The buffer-overflow latch (status b6).
    overflow: bool,
    /// `error_code`.
    error: u16,
    /// `camera_state`.
    camera_state: CameraState,
    /// `camera_fps_x10`.
    camera_fps_x10: u16,
    /// Whether a piece is in flight.
    busy: bool,
    /// The recipe verdicts are judged against now.
    active: Option<Recipe>,
    /// The active recipe was written over Modbus (not the configuration's).
    active_from_plc: bool,
    /// A recipe written over Modbus, to apply at the next piece boundary.
    pending: Option<Recipe>,
    /// `recipe_status`.
    recipe_status: u16,
    /// `recipe_ack_seq`.
    recipe_ack: u16,
    /// `command_ack_seq`.
    command_ack: u16,
    /// `command_result`.
    command_result: u16,
    /// When the PLC's heartbeat last changed, ms; start time until it does.
    plc_heartbeat_at: u64,
    /// The frame at which the drift watch raised its alarm, while it stands.
    drift_frame: Option<u64>,
    /// IR 32, [`diagnostic_flags`].
    diagnostic_flags: u16,
    /// Start time, ms, for uptime.
    started_at: u64,
    /// Last time seen, ms.
    now: u64,
    /// Changes not yet taken by the caller; `None` until a store is attached by
    /// [`PlcMap::restore`] or [`PlcMap::start_journal`], so a map without one does not grow.
    journal: Option<Vec<MapEvent>>,
}

impl PlcMap {
    /// A fresh map at time `now_ms` with the configured recipe (None: no valid recipe).
    pub fn new(settings: MapSettings, recipe: Option<Recipe>, now_ms: u64) -> Self {
        let mut holding = [0u16; hr::COUNT];
        holding[hr::CONTROL] = control_word(true, settings.buffered);
        Self {
            settings,
            holding,
            results: ResultQueue::new(),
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
            camera_state: CameraState::Ok,
            camera_fps_x10: 0,
            busy: false,
            active: recipe,
            active_from_plc: false,
            pending: None,
            recipe_status: recipe_status::APPLIED,
            recipe_ack: 0,
            command_ack: 0,
            command_result: command_result::OK,
            plc_heartbeat_at: now_ms,
            drift_frame: None,
            diagnostic_flags: 0,
            started_at: now_ms,
            now: now_ms,
            journal: None,
        }
    }

    /// Buffered (acknowledge) mode is on (HR 2 b0).
    pub fn buffered(&self) -> bool {
        self.holding[hr::CONTROL] & control::BUFFERED_MODE != 0
    }

    /// Measuring is enabled by the PLC (HR 2 b1).
    pub fn measure_enabled(&self) -> bool {
        self.holding[hr::CONTROL] & control::MEASURE_ENABLE != 0
    }

    /// The recipe in force.
    pub fn active_recipe(&self) -> Option<&Recipe> {
        self.active.as_ref()
    }

    /// The tag the PLC gave for the next piece.
    pub fn next_piece_tag(&self) -> u32 {
        self.holding_u32(hr::NEXT_PIECE_TAG)
    }

    /// A 32-bit value the PLC wrote at `at`, `at + 1`, high word first.
    fn holding_u32(&self, at: usize) -> u32 {
        u32::from(self.holding[at]) << 16 | u32::from(self.holding[at + 1])
    }

    /// Advances the heartbeat by one (called every 100 ms).
    pub fn tick(&mut self, now_ms: u64) {
        self.heartbeat = self.heartbeat.wrapping_add(1);
        self.now = self.now.max(now_ms);
    }

    /// Reports the camera's state and frame rate. A camera error replaces any error; no error
    /// clears only a camera error, so a recipe, worker or drift error stands.
    pub fn set_camera(&mut self, state: CameraState, fps_x10: u16, error: u16) {
        self.camera_state = state;
        self.camera_fps_x10 = fps_x10;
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

    /// Sets or clears the running-direction mismatch (IR 32 b0): the configured direction is
    /// more than 15° off the pieces' observed motion. Not a latched error: it says what the
    /// motion showed, and command 2 leaves it.
    pub fn set_running_direction_mismatch(&mut self, mismatch: bool) {
        let bit = diagnostic_flags::RUNNING_DIRECTION_MISMATCH;
        self.diagnostic_flags = if mismatch {
            self.diagnostic_flags | bit
        } else {
            self.diagnostic_flags & !bit
        };
    }

    /// IR 32, the diagnostic flags.
    pub fn diagnostic_flags(&self) -> u16 {
        self.diagnostic_flags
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
            self.active_from_plc = true;
            self.recipe_status = recipe_status::APPLIED;
            if self.error == error_code::RECIPE_INVALID {
                self.error = error_code::NONE;
            }
            self.journal_control();
        }
        self.busy = piece_starts;
        self.active.clone()
    }

    /// Marks the piece in flight as finished.
    pub fn piece_done(&mut self) {
        self.busy = false;
    }

    /// Publishes a piece's result: a new `result_seq` and `piece_no`, into the FIFO (buffered)
    /// or as the newest (latest). Returns what was published. Without a store this is the
    /// whole job; with one, use [`Self::prepare`], commit, then [`Self::show`].
    pub fn publish(&mut self, report: PieceReport) -> Published {
        let published = self.prepare(report);
        self.show(published);
        published
    }

    /// Numbers `report` as the next result (`result_seq`, `piece_no`, the PLC's tag latched
    /// now) without making it visible or changing anything, so that the caller can make it
    /// durable first; a failed commit leaves the map as it was and the numbers unused. There
    /// is one publisher (the worker): two prepares before a show would get the same numbers.
    pub fn prepare(&self, report: PieceReport) -> Published {
        self.results.prepare(report, self.next_piece_tag())
    }

    /// Makes a prepared result visible to the PLC, in the mode in force now, and continues the
    /// numbering after it. A clear of the counters that landed between prepare and show takes
    /// effect from the next piece (this one keeps the `piece_no` it was committed with).
    pub fn show(&mut self, published: Published) {
        let dropped = self
            .results
            .show(published, self.buffered(), self.settings.fifo_depth);
        self.pieces_total = self.pieces_total.wrapping_add(1);
        if !published.report.pass {
            self.pieces_failed = self.pieces_failed.wrapping_add(1);
        }
        if let Some(dropped) = dropped {
            self.overflow = true;
            self.results_dropped = self.results_dropped.wrapping_add(1);
            self.journal(MapEvent::Dropped { seq: dropped.seq });
        }
    }

    /// [`Self::prepare`], `commit`, [`Self::show`] under one borrow (so under the caller's one
    /// lock): nothing becomes visible, and no number is used, unless `commit` succeeds.
    pub fn publish_with<E>(
        &mut self,
        report: PieceReport,
        commit: impl FnOnce(&Published) -> Result<(), E>,
    ) -> Result<Published, E> {
        let published = self.prepare(report);
        commit(&published)?;
        self.show(published);
        Ok(published)
    }

    /// Starts journalling [`MapEvent`]s for [`Self::take_events`] ([`Self::restore`] does it
    /// too). Without it no event is kept, so a map with no store attached never grows.
    pub fn start_journal(&mut self) {
        self.journal.get_or_insert_with(Vec::new);
    }

    /// The events since the last call, in the order they happened. Call it after every write
    /// of holding registers (to record an acknowledge before answering the PLC) and after
    /// [`Self::show`] and [`Self::piece_boundary`].
    pub fn take_events(&mut self) -> Vec<MapEvent> {
        self.journal
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    fn journal(&mut self, event: MapEvent) {
        if let Some(journal) = &mut self.journal {
            journal.push(event);
        }
    }

    fn journal_control(&mut self) {
        if self.journal.is_some() {
            let state = self.control_state();
            self.journal(MapEvent::Control(state));
        }
    }

    /// The control state to record: HR 2 and a recipe the PLC applied.
    pub fn control_state(&self) -> ControlState {
        ControlState {
            measure_enabled: self.measure_enabled(),
            buffered: self.buffered(),
            plc_recipe: self.active.clone().filter(|_| self.active_from_plc),
        }
    }

    /// Resumes from a recorded state, on a map fresh from [`Self::new`] with the configuration's
    /// recipe, and starts the journal. The control state replaces the power-on mode; a recipe
    /// the PLC had applied comes back as it was written, unless the configuration has a recipe
    /// with its id (then the configuration's, which may have been edited) or holding registers
    /// are read-only now. Numbering continues after `last_seq` and `last_piece_no`; in buffered
    /// mode the newest `fifo_depth` waiting results are back in the FIFO in order, so the
    /// block shows what it showed before the restart.
    pub fn restore(&mut self, state: MapRestore) {
        self.start_journal();
        if let Some(control) = &state.control {
            self.holding[hr::CONTROL] = control_word(control.measure_enabled, control.buffered);
            self.restore_recipe(control.plc_recipe.as_ref());
        }
        if let Some(seq) = state.last_seq {
            self.results.next_seq = seq_after(seq);
        }
        self.results.piece_no = state.last_piece_no;
        self.results.last = state.newest;
        self.holding[hr::RESULT_ACK_SEQ] = state.last_ack_seq;
        self.results.fifo.clear();
        if self.buffered() {
            let skip = state
                .waiting
                .len()
                .saturating_sub(self.settings.fifo_depth.max(1));
            self.results
                .fifo
                .extend(state.waiting.into_iter().skip(skip));
        }
    }

    fn restore_recipe(&mut self, plc_recipe: Option<&Recipe>) {
        let Some(recipe) = plc_recipe else { return };
        let in_config = self.active.as_ref().is_some_and(|r| r.id == recipe.id);
        if in_config || self.settings.holding_read_only || recipe.validate().is_err() {
            return;
        }
        self.active = Some(recipe.clone());
        self.active_from_plc = true;
        if self.error == error_code::RECIPE_INVALID {
            self.error = error_code::NONE;
        }
    }

    /// The result the block shows now.
    pub fn shown(&self) -> Option<&Published> {
        self.results.shown(self.buffered())
    }

    /// Results dropped from the full FIFO since counters were cleared.
    pub fn results_dropped(&self) -> u32 {
        self.results_dropped
    }

    /// Unacknowledged results (buffered mode).
    pub fn buffered_count(&self) -> usize {
        self.results.waiting(self.buffered())
    }

    /// `device_state`: failure while the camera, the replay or the worker is down, out of
    /// spec while the drift alarm stands.
    fn device_state(&self) -> u16 {
        let failure = matches!(
            self.error,
            error_code::CAMERA_DISCONNECTED
                | error_code::NO_FRAMES
                | error_code::REPLAY_FAILED
                | error_code::WORKER_STOPPED
        );
        if failure {
            device_state::FAILURE
        } else if self.drift_frame.is_some() {
            device_state::OUT_OF_SPEC
        } else {
            device_state::OK
        }
    }

    fn status_inputs(&self, now: u64) -> StatusInputs {
        StatusInputs {
            recipe_valid: self.active.is_some(),
            camera_ok: self.camera_state == CameraState::Ok,
            measure_enabled: self.measure_enabled(),
            buffered: self.buffered(),
            result_waiting: !self.results.fifo.is_empty(),
            busy: self.busy,
            fault: self.error != error_code::NONE,
            overflow: self.overflow,
            plc_heartbeat_lost: now.saturating_sub(self.plc_heartbeat_at)
                > self.settings.plc_heartbeat_timeout_ms,
            replay: self.settings.replay,
        }
    }

    /// Input registers 0–139 as one snapshot (40–99 are outside the map and read as 0 here;
    /// the server refuses to serve them).
    pub fn input_registers(&self, now_ms: u64) -> [u16; ir::COUNT] {
        let now = self.now.max(now_ms);
        let mut out = InputWords::new(self.settings.word_order);
        self.encode_diagnostics(&mut out, now);
        out.words[ir::HEARTBEAT] = self.heartbeat;
        out.words[ir::STATUS] = status_word(&self.status_inputs(now));
        out.words[ir::ERROR_CODE] = self.error;
        out.words[ir::RESULTS_BUFFERED] = self.buffered_count().min(usize::from(u16::MAX)) as u16;
        encode_shown(&mut out, self.shown());
        out.words
    }

    /// IR 0–32.
    fn encode_diagnostics(&self, out: &mut InputWords, now: u64) {
        let w = &mut out.words;
        w[ir::MAP_VERSION] = MAP_VERSION;
        w[ir::DEVICE_STATE] = self.device_state();
        w[ir::CAMERA_STATE] = self.camera_state as u16;
        w[ir::CAMERA_FPS_X10] = self.camera_fps_x10;
        w[ir::ACTIVE_RECIPE_ID] = self.active.as_ref().map_or(0, |r| r.id);
        w[ir::RECIPE_STATUS] = self.recipe_status;
        w[ir::RECIPE_ACK_SEQ] = self.recipe_ack;
        w[ir::RESULT_ACK_ECHO] = self.holding[hr::RESULT_ACK_SEQ];
        w[ir::PLC_HEARTBEAT_ECHO] = self.holding[hr::PLC_HEARTBEAT];
        w[ir::COMMAND_ACK_SEQ] = self.command_ack;
        w[ir::COMMAND_RESULT] = self.command_result;
        w[ir::DIAGNOSTIC_FLAGS] = self.diagnostic_flags;
        let since_clear = self.frames_dropped - self.frames_dropped_base.min(self.frames_dropped);
        w[ir::FRAMES_DROPPED] = since_clear.min(u64::from(u16::MAX)) as u16;
        let version = ir::SOFTWARE_VERSION..ir::SOFTWARE_VERSION + self.settings.version.len();
        w[version].copy_from_slice(&self.settings.version);
        out.put_u32(ir::PIECES_TOTAL, self.pieces_total);
        out.put_u32(ir::PIECES_FAILED, self.pieces_failed);
        out.put_u32(ir::RESULTS_DROPPED, self.results_dropped);
        out.put_u32(
            ir::UPTIME_S,
            (now.saturating_sub(self.started_at) / 1000) as u32,
        );
        encode_active_recipe(out, self.active.as_ref());
    }

    /// Input registers for FC04, or for FC03 on their mirrors: a request must lie inside one
    /// block (diagnostics or result block).
    fn read_input(&self, start: u16, count: u16, now_ms: u64) -> Result<Vec<u16>, Exception> {
        let (start, end) = (usize::from(start), usize::from(start) + usize::from(count));
        let in_block = |block: std::ops::Range<usize>| start >= block.start && end <= block.end;
        if !(in_block(ir::DIAGNOSTICS) || in_block(ir::RESULT_BLOCK)) {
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
        check_quantity(count, quantity::MAX_READ)?;
        self.read_input(start, count, now_ms)
    }

    /// Serves a read of holding registers (FC03): HR 0–20 and the mirrors at 1000 + n.
    pub fn read_holding_registers(
        &self,
        start: u16,
        count: u16,
        now_ms: u64,
    ) -> Result<Vec<u16>, Exception> {
        check_quantity(count, quantity::MAX_READ)?;
        let (start, end) = (usize::from(start), usize::from(start) + usize::from(count));
        if end <= hr::COUNT {
            return Ok(self.holding[start..end].to_vec());
        }
        if start >= hr::INPUT_MIRROR {
            return self.read_input((start - hr::INPUT_MIRROR) as u16, count, now_ms);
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
        let written = self.check_write(start, values)?;
        self.now = self.now.max(now_ms);
        let before = self.holding;
        self.holding[written.clone()].copy_from_slice(values);
        let changed = |a: usize| written.contains(&a) && self.holding[a] != before[a];
        let (ack, heartbeat, command_due, recipe_due, control_changed) = (
            written.contains(&hr::RESULT_ACK_SEQ),
            changed(hr::PLC_HEARTBEAT),
            changed(hr::COMMAND_SEQ),
            changed(hr::RECIPE_APPLY_SEQ),
            changed(hr::CONTROL),
        );
        let mode_changed = written.contains(&hr::CONTROL)
            && (self.holding[hr::CONTROL] ^ before[hr::CONTROL]) & control::BUFFERED_MODE != 0;
        if ack {
            let (seq, buffered) = (self.holding[hr::RESULT_ACK_SEQ], self.buffered());
            if self.results.acknowledge(seq, buffered) {
                self.journal(MapEvent::Acknowledged { seq });
            }
        }
        if heartbeat {
            self.plc_heartbeat_at = self.now;
        }
        if mode_changed {
            self.results.mode_changed();
            self.journal(MapEvent::FifoCleared);
        }
        if control_changed {
            self.journal_control();
        }
        if command_due {
            self.run_command(self.holding[hr::COMMAND]);
            self.command_ack = self.holding[hr::COMMAND_SEQ];
        }
        if recipe_due {
            self.take_recipe();
            self.recipe_ack = self.holding[hr::RECIPE_APPLY_SEQ];
        }
        Ok(())
    }

    /// The addresses a write would cover, if it is allowed and every value is acceptable.
    fn check_write(&self, start: u16, values: &[u16]) -> Result<std::ops::Range<usize>, Exception> {
        check_quantity(
            values.len().min(usize::from(u16::MAX)) as u16,
            quantity::MAX_WRITE,
        )?;
        let written = usize::from(start)..usize::from(start) + values.len();
        if written.end > hr::COUNT || written.clone().any(|a| hr::UNMAPPED.contains(&a)) {
            return Err(Exception::IllegalAddress);
        }
        if self.settings.holding_read_only {
            return Err(Exception::IllegalAddress);
        }
        let acceptable = |(address, value): (usize, &u16)| match address {
            hr::CONTROL => value & !control::ALL == 0,
            hr::COMMAND => *value <= command::LAST,
            _ => true,
        };
        if !written.clone().zip(values).all(acceptable) {
            return Err(Exception::IllegalValue);
        }
        Ok(written)
    }

    fn run_command(&mut self, code: u16) {
        self.command_result = match code {
            command::NONE => command_result::OK,
            command::CLEAR_COUNTERS => {
                self.results.piece_no = 0;
                self.journal(MapEvent::CountersCleared);
                self.pieces_total = 0;
                self.pieces_failed = 0;
                self.results_dropped = 0;
                self.frames_dropped_base = self.frames_dropped;
                command_result::OK
            }
            command::CLEAR_LATCHED => {
                self.overflow = false;
                self.drift_frame = None;
                if self.error != error_code::RECIPE_INVALID {
                    self.error = error_code::NONE;
                }
                command_result::OK
            }
            _ => command_result::FAILED,
        };
    }

    /// Validates the recipe block HR 10–19 as a whole: a valid one waits for the next piece
    /// boundary (at once when no piece is in flight), an invalid one is rejected.
    fn take_recipe(&mut self) {
        let spec = |nominal_at: usize, grade_at: usize| DimensionSpec {
            nominal_mm: f64::from(self.holding_u32(nominal_at) as i32) / 1000.0,
            grade: self.holding[grade_at].min(255) as u8,
            lower_mm: None,
            upper_mm: None,
        };
        let recipe = Recipe {
            id: self.holding[hr::RECIPE_ID],
            name: String::new(),
            length: spec(hr::NOMINAL_LENGTH_UM, hr::REQUIRED_LENGTH_GRADE),
            width: spec(hr::NOMINAL_WIDTH_UM, hr::REQUIRED_WIDTH_GRADE),
            thickness: spec(hr::NOMINAL_THICKNESS_UM, hr::REQUIRED_THICKNESS_GRADE),
        };
        if recipe.validate().is_ok() {
            self.pending = Some(recipe);
            self.recipe_status = recipe_status::PENDING;
            if !self.busy {
                self.piece_boundary(false);
            }
        } else {
            self.pending = None;
            self.recipe_status = recipe_status::REJECTED;
        }
    }
}

/// HR 2 with these bits.
fn control_word(measure_enabled: bool, buffered: bool) -> u16 {
    let bit = |on: bool, bit: u16| if on { bit } else { 0 };
    bit(measure_enabled, control::MEASURE_ENABLE) | bit(buffered, control::BUFFERED_MODE)
}

fn check_quantity(count: u16, max: u16) -> Result<(), Exception> {
    if count == 0 || count > max {
        Err(Exception::IllegalValue)
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::verdict::DimensionVerdict;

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
        assert_eq!(ir[0], 0x0101, "map 1.1: the contract's 1.0 and IR 32");
        assert_eq!(ir[32], 0, "no diagnostic flag on a fresh map");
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
        m.results.next_seq = u16::MAX;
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

    /// What a store keeps from a map's journal: enough to build a [`MapRestore`].
    #[derive(Default)]
    struct Recorder {
        rows: Vec<(Published, bool)>,
        state: MapRestore,
    }

    impl Recorder {
        fn publish(&mut self, m: &mut PlcMap, report: PieceReport) -> Published {
            let p = m.prepare(report);
            self.rows.push((p, true));
            self.state.last_seq = Some(p.seq);
            self.state.last_piece_no = p.piece_no;
            self.state.newest = Some(p);
            m.show(p);
            self.take(m);
            p
        }

        fn take(&mut self, m: &mut PlcMap) {
            for event in m.take_events() {
                let retire = |rows: &mut Vec<(Published, bool)>, seq: u16| {
                    if let Some(row) = rows.iter_mut().rev().find(|(p, w)| *w && p.seq == seq) {
                        row.1 = false;
                    }
                };
                match event {
                    MapEvent::Acknowledged { seq } => {
                        retire(&mut self.rows, seq);
                        self.state.last_ack_seq = seq;
                    }
                    MapEvent::Dropped { seq } => retire(&mut self.rows, seq),
                    MapEvent::FifoCleared => self.rows.iter_mut().for_each(|r| r.1 = false),
                    MapEvent::CountersCleared => self.state.last_piece_no = 0,
                    MapEvent::Control(control) => self.state.control = Some(control),
                }
            }
        }

        fn restored(&self) -> MapRestore {
            MapRestore {
                waiting: self.rows.iter().filter(|r| r.1).map(|r| r.0).collect(),
                ..self.state.clone()
            }
        }
    }

    /// IR 4–7 and 103–139: what a restart must not change.
    fn plc_view(m: &PlcMap) -> Vec<u16> {
        let ir = m.input_registers(0);
        ir[4..8].iter().chain(&ir[103..140]).copied().collect()
    }

    fn journalled() -> PlcMap {
        let mut m = map();
        m.start_journal();
        m
    }

    #[test]
    fn prepare_changes_nothing_until_show() {
        let mut m = journalled();
        let before = m.input_registers(0);
        let p = m.prepare(report(true, 150_100));
        assert_eq!(m.prepare(report(true, 150_100)), p, "same numbers again");
        assert_eq!(m.input_registers(0), before, "nothing visible yet");
        let failed: Result<Published, &str> = m.publish_with(report(true, 1), |_| Err("disk"));
        assert_eq!(failed, Err("disk"));
        assert_eq!(
            m.input_registers(0),
            before,
            "a failed commit shows nothing"
        );
        let shown = m.publish_with(report(true, 150_100), |_| Ok::<_, ()>(()));
        assert_eq!(shown, Ok(p), "the failed commit used no number");
        assert_eq!(m.input_registers(0)[104], p.seq);
    }

    #[test]
    fn a_restored_map_shows_the_same_words_and_numbers_on() {
        let mut m = journalled();
        let mut store = Recorder::default();
        for k in 0..5 {
            store.publish(&mut m, report(k != 2, 150_000 + k));
        }
        // Depth 3: 1 and 2 were dropped; 3, the oldest kept, is acknowledged.
        m.write_holding_registers(0, &[3], 0).expect("ack 3");
        store.take(&mut m);
        let before = plc_view(&m);
        let mut again = map();
        again.restore(store.restored());
        assert_eq!(plc_view(&again), before);
        assert_eq!(again.input_registers(0)[7], 3, "the ack echo");
        assert_eq!(again.input_registers(0)[103], 2, "4 and 5 wait");
        let next = again.prepare(report(true, 150_000));
        assert_eq!((next.seq, next.piece_no), (6, 6));
        // Beyond the FIFO depth only the newest come back, as the full FIFO had kept them.
        let mut small = PlcMap::new(
            MapSettings {
                fifo_depth: 1,
                ..settings()
            },
            None,
            0,
        );
        small.restore(store.restored());
        assert_eq!(small.input_registers(0)[104], 5);
    }

    #[test]
    fn acknowledges_and_plc_writes_are_journalled() {
        let mut m = journalled();
        let mut store = Recorder::default();
        store.publish(&mut m, report(true, 150_000));
        store.publish(&mut m, report(true, 150_000));
        m.write_holding_registers(0, &[2], 0).expect("stale ack");
        assert_eq!(m.take_events(), vec![], "a stale ack changes nothing");
        m.write_holding_registers(0, &[1], 0).expect("ack");
        m.write_holding_registers(0, &[1], 0).expect("repeated ack");
        assert_eq!(m.take_events(), vec![MapEvent::Acknowledged { seq: 1 }]);
        m.write_holding_registers(1, &[5], 0).expect("heartbeat");
        assert_eq!(m.take_events(), vec![], "heartbeats are not recorded");
        m.write_holding_registers(2, &[0b10], 0)
            .expect("latest mode");
        m.write_holding_registers(3, &[1, 1], 0)
            .expect("clear counters");
        let control = ControlState {
            measure_enabled: true,
            buffered: false,
            plc_recipe: None,
        };
        assert_eq!(
            m.take_events(),
            vec![
                MapEvent::FifoCleared,
                MapEvent::Control(control),
                MapEvent::CountersCleared
            ]
        );
        let mut block = [7u16, 0, 40_000, 0, 10_000, 0, 5_000, 1, 1, 3, 1];
        block[1] = (160_000u32 >> 16) as u16;
        block[2] = 160_000u32 as u16;
        m.write_holding_registers(10, &block, 0).expect("recipe");
        let events = m.take_events();
        let [MapEvent::Control(control)] = events.as_slice() else {
            panic!("one control event: {events:?}");
        };
        assert_eq!(control.plc_recipe.as_ref().map(|r| r.id), Some(7));
        for k in 0..4 {
            m.write_holding_registers(2, &[0b11], 0).expect("buffered");
            store.publish(&mut m, report(true, 150_000 + k));
        }
        assert_eq!(m.take_events(), vec![]);
        store.publish(&mut m, report(true, 150_000));
        assert!(m.results.fifo.len() == 3, "depth 3: the oldest went");
    }

    #[test]
    fn a_map_without_a_journal_keeps_no_events() {
        let mut m = map();
        m.publish(report(true, 150_000));
        m.write_holding_registers(0, &[1], 0).expect("ack");
        assert_eq!(m.take_events(), vec![]);
        assert!(m.journal.is_none());
    }

    #[test]
    fn a_restored_plc_recipe_yields_to_the_configuration_s_own_id() {
        let mut plc_recipe = Recipe::nominal(160.0, 40.0, 10.0);
        plc_recipe.id = 7;
        let state = |recipe: &Recipe| MapRestore {
            control: Some(ControlState {
                measure_enabled: false,
                buffered: false,
                plc_recipe: Some(recipe.clone()),
            }),
            ..MapRestore::default()
        };
        let mut m = map();
        m.restore(state(&plc_recipe));
        assert_eq!(m.active_recipe().map(|r| r.id), Some(7));
        assert!(!m.measure_enabled() && !m.buffered());
        assert_eq!(m.control_state().plc_recipe, Some(plc_recipe.clone()));
        // The configuration has recipe 1; a saved recipe 1 gives way to it.
        plc_recipe.id = 1;
        let mut m = map();
        m.restore(state(&plc_recipe));
        assert_eq!(m.active_recipe().map(|r| r.length.nominal_mm), Some(150.0));
        // Read-only holding registers: the configuration's recipe.
        plc_recipe.id = 7;
        let mut ro = PlcMap::new(
            MapSettings {
                holding_read_only: true,
                ..settings()
            },
            Some(Recipe::nominal(150.0, 37.0, 26.0)),
            0,
        );
        ro.restore(state(&plc_recipe));
        assert_eq!(ro.active_recipe().map(|r| r.id), Some(1));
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
