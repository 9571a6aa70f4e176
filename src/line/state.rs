//! The line state itself ([`Line`]): device status (camera, drift, errors, diagnostic flags,
//! frames dropped, heartbeats both ways), the results queue with `result_seq`, `piece_no` and
//! acknowledgement, the counters, the control state (measuring on/off, buffered/latest), the
//! recipe selection (active, submitted by the PLC, applied at a piece boundary) and the event
//! journal. It holds no clock: every call that depends on time is given the time in ms.
//!
//! Persistence stays outside: a result is numbered by [`Line::prepare`], made durable by the
//! caller, and only then shown by [`Line::show`]; what the PLC changes (acknowledges, control,
//! applied recipes, cleared counters) is journalled as [`LineEvent`]s for the caller to record
//! ([`Line::take_events`]); [`Line::restore`] puts a recorded state back. What the PLC asks for
//! arrives as [`LineCommands`], decoded by its transport.

use super::journal::{ControlState, LineEvent, LineRestore};
use super::queue::{ResultQueue, seq_after};
use super::result::{PieceReport, Published};
use super::status::{
    CameraState, CommandResult, DeviceState, DiagnosticFlag, ErrorCode, LineStatus, RecipeStatus,
    StatusFlags,
};
use crate::verdict::Recipe;

/// Static settings of the line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineSettings {
    /// FIFO depth (buffered mode).
    pub fifo_depth: usize,
    /// The PLC may only read: no acknowledge, control, command or recipe from it (recipes come
    /// only from the config file).
    pub read_only: bool,
    /// PLC heartbeat timeout, ms.
    pub plc_heartbeat_timeout_ms: u64,
    /// Power-on handshake mode: buffered (true) or latest.
    pub buffered: bool,
    /// Frames come from a recording.
    pub replay: bool,
    /// Software version (major, minor, patch).
    pub version: [u16; 3],
}

/// A command the PLC can run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// No command.
    None,
    /// Clear counters (`piece_no`, pieces, results and frames dropped).
    ClearCounters,
    /// Clear latched errors, overflow and the drift alarm.
    ClearLatched,
}

/// The control state the PLC sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Control {
    /// Measuring is enabled.
    pub measure_enabled: bool,
    /// Buffered (acknowledge) mode; latest result only when off.
    pub buffered: bool,
}

/// What one request of the PLC asks of the line, applied as one step in the contract's order:
/// the piece tag and control first, then the acknowledge (in the mode just set), the
/// heartbeat, the effects of a mode change, the command and the recipe.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LineCommands {
    /// The PLC consumed this `result_seq`.
    pub acknowledge: Option<u16>,
    /// The PLC's heartbeat as written now (its change is what counts).
    pub plc_heartbeat: Option<u16>,
    /// The control state.
    pub control: Option<Control>,
    /// The cutter's tag of the next piece.
    pub next_piece_tag: Option<u32>,
    /// Run this command (`None`: unknown) if this sequence number differs from the last run.
    pub command: Option<(u16, Option<Command>)>,
    /// Submit this recipe if this sequence number differs from the last processed.
    pub recipe: Option<(u16, Recipe)>,
}

/// The line's state.
#[derive(Debug, Clone)]
pub struct Line {
    /// Fixed settings.
    settings: LineSettings,
    /// Measuring on/off and buffered/latest.
    control: Control,
    /// The last `result_seq` the PLC acknowledged (written, whether it matched or not).
    last_ack_seq: u16,
    /// The PLC's heartbeat as last written.
    plc_heartbeat: u16,
    /// The tag the PLC gave for the next piece.
    next_piece_tag: u32,
    /// The results queue.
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
    /// +1 every 100 ms.
    heartbeat: u16,
    /// The buffer-overflow latch.
    overflow: bool,
    /// The error in force.
    error: ErrorCode,
    /// The camera's state.
    camera_state: CameraState,
    /// Camera frames per second × 10.
    camera_fps_x10: u16,
    /// Whether a piece is in flight.
    busy: bool,
    /// The recipe verdicts are judged against now.
    active: Option<Recipe>,
    /// The active recipe came from the PLC (not the configuration).
    active_from_plc: bool,
    /// A recipe the PLC submitted, to apply at the next piece boundary.
    pending: Option<Recipe>,
    /// What became of the last recipe submitted.
    recipe_status: RecipeStatus,
    /// The sequence number of the last recipe submission processed.
    recipe_ack: u16,
    /// The sequence number of the last command run.
    command_ack: u16,
    /// Its outcome.
    command_result: CommandResult,
    /// When the PLC's heartbeat last changed, ms; start time until it does.
    plc_heartbeat_at: u64,
    /// The frame at which the drift watch raised its alarm, while it stands.
    drift_frame: Option<u64>,
    /// The diagnostic flags, packed.
    diagnostic_flags: u16,
    /// Start time, ms, for uptime.
    started_at: u64,
    /// Last time seen, ms.
    now: u64,
    /// Changes not yet taken by the caller; `None` until a store is attached by
    /// [`Line::restore`] or [`Line::start_journal`], so a line without one does not grow.
    journal: Option<Vec<LineEvent>>,
}

impl Line {
    /// A fresh line at time `now_ms` with the configured recipe (None: no valid recipe).
    pub fn new(settings: LineSettings, recipe: Option<Recipe>, now_ms: u64) -> Self {
        Self {
            settings,
            control: Control {
                measure_enabled: true,
                buffered: settings.buffered,
            },
            last_ack_seq: 0,
            plc_heartbeat: 0,
            next_piece_tag: 0,
            results: ResultQueue::new(),
            pieces_total: 0,
            pieces_failed: 0,
            results_dropped: 0,
            frames_dropped: 0,
            frames_dropped_base: 0,
            heartbeat: 0,
            overflow: false,
            error: if recipe.is_some() {
                ErrorCode::None
            } else {
                ErrorCode::RecipeInvalid
            },
            camera_state: CameraState::Ok,
            camera_fps_x10: 0,
            busy: false,
            active: recipe,
            active_from_plc: false,
            pending: None,
            recipe_status: RecipeStatus::Applied,
            recipe_ack: 0,
            command_ack: 0,
            command_result: CommandResult::Ok,
            plc_heartbeat_at: now_ms,
            drift_frame: None,
            diagnostic_flags: 0,
            started_at: now_ms,
            now: now_ms,
            journal: None,
        }
    }

    /// The fixed settings.
    pub fn settings(&self) -> &LineSettings {
        &self.settings
    }

    /// Buffered (acknowledge) mode is on.
    pub fn buffered(&self) -> bool {
        self.control.buffered
    }

    /// Measuring is enabled by the PLC.
    pub fn measure_enabled(&self) -> bool {
        self.control.measure_enabled
    }

    /// Measuring on/off and buffered/latest.
    pub fn control(&self) -> Control {
        self.control
    }

    /// The recipe in force.
    pub fn active_recipe(&self) -> Option<&Recipe> {
        self.active.as_ref()
    }

    /// The tag the PLC gave for the next piece.
    pub fn next_piece_tag(&self) -> u32 {
        self.next_piece_tag
    }

    /// The last `result_seq` the PLC acknowledged (written).
    pub fn last_ack_seq(&self) -> u16 {
        self.last_ack_seq
    }

    /// The PLC's heartbeat as last written.
    pub fn plc_heartbeat(&self) -> u16 {
        self.plc_heartbeat
    }

    /// The sequence number of the last command run.
    pub fn command_ack_seq(&self) -> u16 {
        self.command_ack
    }

    /// The sequence number of the last recipe submission processed.
    pub fn recipe_ack_seq(&self) -> u16 {
        self.recipe_ack
    }

    /// Advances the heartbeat by one (called every 100 ms).
    pub fn tick(&mut self, now_ms: u64) {
        self.heartbeat = self.heartbeat.wrapping_add(1);
        self.now = self.now.max(now_ms);
    }

    /// Reports the camera's state and frame rate. A camera error replaces any error; no error
    /// clears only a camera error, so a recipe, worker or drift error stands.
    pub fn set_camera(&mut self, state: CameraState, fps_x10: u16, error: ErrorCode) {
        self.camera_state = state;
        self.camera_fps_x10 = fps_x10;
        if error != ErrorCode::None || self.error.is_camera() {
            self.error = error;
        }
    }

    /// Raises the drift alarm (device state out of spec, error drift) at `frame`; it stands
    /// until latched errors are cleared (and is raised again if the belt is still out).
    pub fn raise_drift(&mut self, frame: u64) {
        if self.drift_frame.is_none() {
            self.drift_frame = Some(frame);
        }
        self.error = ErrorCode::Drift;
    }

    /// The frame the standing drift alarm was raised at.
    pub fn drift_frame(&self) -> Option<u64> {
        self.drift_frame
    }

    /// Sets or clears the running-direction mismatch: the configured direction is more than
    /// 15° off the pieces' observed motion. Not a latched error: it says what the motion
    /// showed, and clearing latched errors leaves it.
    pub fn set_running_direction_mismatch(&mut self, mismatch: bool) {
        self.set_diagnostic(DiagnosticFlag::RunningDirectionMismatch, mismatch);
    }

    /// Sets or clears the store-failing flag: the store cannot write (results wait in memory).
    pub fn set_store_failing(&mut self, failing: bool) {
        self.set_diagnostic(DiagnosticFlag::StoreFailing, failing);
    }

    /// Raises the store-loss flag: results were lost from the store. It stands until latched
    /// errors are cleared.
    pub fn raise_store_loss(&mut self) {
        self.set_diagnostic(DiagnosticFlag::StoreLoss, true);
    }

    fn set_diagnostic(&mut self, flag: DiagnosticFlag, on: bool) {
        self.diagnostic_flags = if on {
            self.diagnostic_flags | flag.bit()
        } else {
            self.diagnostic_flags & !flag.bit()
        };
    }

    /// Whether a diagnostic flag is on.
    pub fn has_diagnostic(&self, flag: DiagnosticFlag) -> bool {
        self.diagnostic_flags & flag.bit() != 0
    }

    /// Sets or clears the error.
    pub fn set_error(&mut self, code: ErrorCode) {
        self.error = code;
    }

    /// The error in force.
    pub fn error(&self) -> ErrorCode {
        self.error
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
            self.recipe_status = RecipeStatus::Applied;
            if self.error == ErrorCode::RecipeInvalid {
                self.error = ErrorCode::None;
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
    /// durable first; a failed commit leaves the line as it was and the numbers unused. There
    /// is one publisher (the worker): two prepares before a show would get the same numbers.
    pub fn prepare(&self, report: PieceReport) -> Published {
        self.results.prepare(report, self.next_piece_tag)
    }

    /// Makes a prepared result visible, in the mode in force now, and continues the numbering
    /// after it. A clear of the counters that landed between prepare and show takes effect
    /// from the next piece (this one keeps the `piece_no` it was committed with).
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
            self.journal(LineEvent::Dropped { seq: dropped.seq });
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

    /// Starts journalling [`LineEvent`]s for [`Self::take_events`] ([`Self::restore`] does it
    /// too). Without it no event is kept, so a line with no store attached never grows.
    pub fn start_journal(&mut self) {
        self.journal.get_or_insert_with(Vec::new);
    }

    /// The events since the last call, in the order they happened. Call it after every
    /// [`Self::apply`] (to record an acknowledge before answering the PLC) and after
    /// [`Self::show`] and [`Self::piece_boundary`].
    pub fn take_events(&mut self) -> Vec<LineEvent> {
        self.journal
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    fn journal(&mut self, event: LineEvent) {
        if let Some(journal) = &mut self.journal {
            journal.push(event);
        }
    }

    fn journal_control(&mut self) {
        if self.journal.is_some() {
            let state = self.control_state();
            self.journal(LineEvent::Control(state));
        }
    }

    /// The control state to record: measuring, mode and a recipe the PLC applied.
    pub fn control_state(&self) -> ControlState {
        ControlState {
            measure_enabled: self.measure_enabled(),
            buffered: self.buffered(),
            plc_recipe: self.active.clone().filter(|_| self.active_from_plc),
        }
    }

    /// Resumes from a recorded state, on a line fresh from [`Self::new`] with the
    /// configuration's recipe, and starts the journal. The control state replaces the power-on
    /// mode; a recipe the PLC had applied comes back as it was submitted, unless the
    /// configuration has a recipe with its id (then the configuration's, which may have been
    /// edited) or the PLC may only read now. Numbering continues after `last_seq` and
    /// `last_piece_no`; in buffered mode the newest `fifo_depth` waiting results are back in
    /// the FIFO in order, so the PLC is shown what it was shown before the restart.
    pub fn restore(&mut self, state: LineRestore) {
        self.start_journal();
        if let Some(control) = &state.control {
            self.control = Control {
                measure_enabled: control.measure_enabled,
                buffered: control.buffered,
            };
            self.restore_recipe(control.plc_recipe.as_ref());
        }
        if let Some(seq) = state.last_seq {
            self.results.next_seq = seq_after(seq);
        }
        self.results.piece_no = state.last_piece_no;
        self.results.last = state.newest;
        self.last_ack_seq = state.last_ack_seq;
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
        if in_config || self.settings.read_only || recipe.validate().is_err() {
            return;
        }
        self.active = Some(recipe.clone());
        self.active_from_plc = true;
        if self.error == ErrorCode::RecipeInvalid {
            self.error = ErrorCode::None;
        }
    }

    /// The result shown now.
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

    /// Failure while the camera, the replay or the worker is down, out of spec while the
    /// drift alarm stands, maintenance while the store fails or its loss flag stands.
    fn device_state(&self) -> DeviceState {
        if self.error.is_camera() || self.error == ErrorCode::WorkerStopped {
            DeviceState::Failure
        } else if self.drift_frame.is_some() {
            DeviceState::OutOfSpec
        } else if self.has_diagnostic(DiagnosticFlag::StoreFailing)
            || self.has_diagnostic(DiagnosticFlag::StoreLoss)
        {
            DeviceState::Maintenance
        } else {
            DeviceState::Ok
        }
    }

    fn flags(&self, now: u64) -> StatusFlags {
        let recipe_valid = self.active.is_some();
        let camera_ok = self.camera_state == CameraState::Ok;
        StatusFlags {
            ready: recipe_valid && camera_ok && self.measure_enabled(),
            result_available: self.buffered() && !self.results.fifo.is_empty(),
            busy: self.busy,
            fault: self.error != ErrorCode::None,
            camera_ok,
            recipe_valid,
            buffer_overflow: self.overflow,
            plc_heartbeat_lost: now.saturating_sub(self.plc_heartbeat_at)
                > self.settings.plc_heartbeat_timeout_ms,
            buffered_mode: self.buffered(),
            replay: self.settings.replay,
        }
    }

    /// The status at `now_ms` (never before the last time seen), as one snapshot.
    pub fn status(&self, now_ms: u64) -> LineStatus {
        let now = self.now.max(now_ms);
        LineStatus {
            device_state: self.device_state(),
            camera_state: self.camera_state,
            camera_fps_x10: self.camera_fps_x10,
            error: self.error,
            flags: self.flags(now),
            diagnostic_flags: self.diagnostic_flags,
            heartbeat: self.heartbeat,
            plc_heartbeat: self.plc_heartbeat,
            last_ack_seq: self.last_ack_seq,
            command_ack_seq: self.command_ack,
            command_result: self.command_result,
            active_recipe_id: self.active.as_ref().map_or(0, |r| r.id),
            recipe_status: self.recipe_status,
            recipe_ack_seq: self.recipe_ack,
            pieces_total: self.pieces_total,
            pieces_failed: self.pieces_failed,
            results_dropped: self.results_dropped,
            frames_dropped: self.frames_dropped - self.frames_dropped_base.min(self.frames_dropped),
            uptime_s: (now.saturating_sub(self.started_at) / 1000) as u32,
            results_waiting: self.buffered_count(),
            measure_enabled: self.measure_enabled(),
            buffered: self.buffered(),
            version: self.settings.version,
        }
    }

    /// Applies what one request of the PLC asks, at `now_ms`, in the contract's order (see
    /// [`LineCommands`]). The transport refuses requests when [`LineSettings::read_only`].
    pub fn apply(&mut self, commands: LineCommands, now_ms: u64) {
        self.now = self.now.max(now_ms);
        if let Some(tag) = commands.next_piece_tag {
            self.next_piece_tag = tag;
        }
        let before = self.control;
        if let Some(control) = commands.control {
            self.control = control;
        }
        if let Some(seq) = commands.acknowledge {
            self.last_ack_seq = seq;
            if self.results.acknowledge(seq, self.buffered()) {
                self.journal(LineEvent::Acknowledged { seq });
            }
        }
        if let Some(heartbeat) = commands.plc_heartbeat {
            if heartbeat != self.plc_heartbeat {
                self.plc_heartbeat_at = self.now;
            }
            self.plc_heartbeat = heartbeat;
        }
        if self.control.buffered != before.buffered {
            self.results.mode_changed();
            self.journal(LineEvent::FifoCleared);
        }
        if self.control != before {
            self.journal_control();
        }
        if let Some((seq, command)) = commands.command
            && seq != self.command_ack
        {
            self.run_command(command);
            self.command_ack = seq;
        }
        if let Some((seq, recipe)) = commands.recipe
            && seq != self.recipe_ack
        {
            self.submit_recipe(recipe);
            self.recipe_ack = seq;
        }
    }

    fn run_command(&mut self, command: Option<Command>) {
        self.command_result = match command {
            Some(Command::None) => CommandResult::Ok,
            Some(Command::ClearCounters) => {
                self.results.piece_no = 0;
                self.journal(LineEvent::CountersCleared);
                self.pieces_total = 0;
                self.pieces_failed = 0;
                self.results_dropped = 0;
                self.frames_dropped_base = self.frames_dropped;
                CommandResult::Ok
            }
            Some(Command::ClearLatched) => {
                self.overflow = false;
                self.set_diagnostic(DiagnosticFlag::StoreLoss, false);
                self.drift_frame = None;
                if self.error != ErrorCode::RecipeInvalid {
                    self.error = ErrorCode::None;
                }
                CommandResult::Ok
            }
            None => CommandResult::Failed,
        };
    }

    /// Validates a submitted recipe as a whole: a valid one waits for the next piece boundary
    /// (at once when no piece is in flight), an invalid one is rejected. Modbus submits through
    /// [`Self::apply`] (its sequence register decides when); a transport without one (OPC UA)
    /// calls this directly.
    pub fn submit_recipe(&mut self, recipe: Recipe) {
        if recipe.validate().is_ok() {
            self.pending = Some(recipe);
            self.recipe_status = RecipeStatus::Pending;
            if !self.busy {
                self.piece_boundary(false);
            }
        } else {
            self.pending = None;
            self.recipe_status = RecipeStatus::Rejected;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::line::status::StatusFlag;

    const SETTINGS: LineSettings = LineSettings {
        fifo_depth: 3,
        read_only: false,
        plc_heartbeat_timeout_ms: 2000,
        buffered: true,
        replay: false,
        version: [1, 2, 3],
    };

    fn recipe(id: u16, length_mm: f64) -> Recipe {
        Recipe {
            id,
            ..Recipe::nominal(length_mm, 150.0, 26.0)
        }
    }

    fn line() -> Line {
        let mut line = Line::new(SETTINGS, Some(recipe(1, 200.0)), 0);
        line.start_journal();
        line
    }

    fn report(pass: bool) -> PieceReport {
        PieceReport {
            pass,
            valid: true,
            ..PieceReport::default()
        }
    }

    fn ack(seq: u16) -> LineCommands {
        LineCommands {
            acknowledge: Some(seq),
            ..LineCommands::default()
        }
    }

    fn command(seq: u16, command: Option<Command>) -> LineCommands {
        LineCommands {
            command: Some((seq, command)),
            ..LineCommands::default()
        }
    }

    fn submit(seq: u16, recipe: Recipe) -> LineCommands {
        LineCommands {
            recipe: Some((seq, recipe)),
            ..LineCommands::default()
        }
    }

    #[test]
    fn a_fresh_line_is_ready_only_with_a_recipe() {
        let status = line().status(0);
        assert!(status.flags.ready && status.flags.recipe_valid && status.flags.camera_ok);
        assert!(status.flags.buffered_mode && !status.flags.fault);
        assert_eq!(status.error, ErrorCode::None);
        assert_eq!(status.device_state, DeviceState::Ok);
        assert_eq!(status.version, [1, 2, 3]);
        let none = Line::new(SETTINGS, None, 0).status(0);
        assert!(!none.flags.ready && !none.flags.recipe_valid && none.flags.fault);
        assert_eq!(none.error, ErrorCode::RecipeInvalid);
        assert_eq!(none.active_recipe_id, 0);
    }

    #[test]
    fn camera_errors_fail_the_device_and_clear_without_touching_others() {
        let mut line = line();
        line.set_camera(CameraState::Disconnected, 0, ErrorCode::CameraDisconnected);
        let status = line.status(0);
        assert_eq!(status.device_state, DeviceState::Failure);
        assert!(!status.flags.camera_ok && !status.flags.ready && status.flags.fault);
        line.set_camera(CameraState::Ok, 300, ErrorCode::None);
        let status = line.status(0);
        assert_eq!(
            (status.error, status.device_state),
            (ErrorCode::None, DeviceState::Ok)
        );
        assert_eq!(status.camera_fps_x10, 300);
        // A drift error is not the camera's: a camera reporting no error leaves it.
        line.raise_drift(42);
        line.set_camera(CameraState::Ok, 300, ErrorCode::None);
        let status = line.status(0);
        assert_eq!(status.error, ErrorCode::Drift);
        assert_eq!(status.device_state, DeviceState::OutOfSpec);
        assert_eq!(line.drift_frame(), Some(42));
        line.raise_drift(99);
        assert_eq!(line.drift_frame(), Some(42), "the first frame stands");
    }

    #[test]
    fn store_trouble_is_maintenance_and_its_loss_is_latched_until_cleared() {
        let mut line = line();
        line.set_store_failing(true);
        assert_eq!(line.status(0).device_state, DeviceState::Maintenance);
        line.set_store_failing(false);
        assert_eq!(line.status(0).device_state, DeviceState::Ok);
        line.raise_store_loss();
        line.set_store_failing(false);
        let status = line.status(0);
        assert_eq!(status.device_state, DeviceState::Maintenance);
        assert_eq!(status.diagnostic_flags, DiagnosticFlag::StoreLoss.bit());
        line.set_running_direction_mismatch(true);
        line.apply(command(1, Some(Command::ClearLatched)), 0);
        assert!(!line.has_diagnostic(DiagnosticFlag::StoreLoss));
        assert!(
            line.has_diagnostic(DiagnosticFlag::RunningDirectionMismatch),
            "not a latched error"
        );
        assert_eq!(line.status(0).device_state, DeviceState::Ok);
    }

    #[test]
    fn the_plcs_heartbeat_is_lost_only_when_it_stops_changing() {
        let mut line = line();
        assert!(!line.status(2000).flags.plc_heartbeat_lost);
        assert!(line.status(2001).flags.plc_heartbeat_lost);
        let beat = |n| LineCommands {
            plc_heartbeat: Some(n),
            ..LineCommands::default()
        };
        line.apply(beat(1), 1500);
        assert!(!line.status(3500).flags.plc_heartbeat_lost);
        line.apply(beat(1), 3000); // the same value is no beat
        assert!(line.status(3501).flags.plc_heartbeat_lost);
        line.apply(beat(2), 3600);
        assert!(!line.status(3601).flags.plc_heartbeat_lost);
        assert_eq!(line.plc_heartbeat(), 2);
        // The status never goes back before the last time seen.
        assert_eq!(line.status(0).uptime_s, 3);
    }

    #[test]
    fn buffered_results_wait_for_their_acknowledge_and_overflow_is_latched() {
        let mut line = line();
        for k in 0..4 {
            line.publish(report(k % 2 == 0));
        }
        assert_eq!(
            line.take_events(),
            [LineEvent::Dropped { seq: 1 }],
            "the fourth result made room"
        );
        let status = line.status(0);
        assert!(status.flags.buffer_overflow && status.flags.result_available);
        assert_eq!((status.pieces_total, status.pieces_failed), (4, 2));
        assert_eq!((status.results_dropped, status.results_waiting), (1, 3));
        assert_eq!(line.shown().map(|p| p.seq), Some(2));
        line.apply(ack(3), 0);
        assert!(
            line.take_events().is_empty(),
            "a stale acknowledge changes nothing"
        );
        assert_eq!(line.last_ack_seq(), 3, "but is echoed");
        line.apply(ack(2), 0);
        assert_eq!(line.take_events(), [LineEvent::Acknowledged { seq: 2 }]);
        assert_eq!(line.shown().map(|p| p.seq), Some(3));
        line.apply(command(5, Some(Command::ClearLatched)), 0);
        assert!(!line.status(0).flags.buffer_overflow);
    }

    #[test]
    fn a_mode_change_clears_the_fifo_and_is_journalled_with_the_control() {
        let mut line = line();
        line.publish(report(true));
        line.apply(
            LineCommands {
                control: Some(Control {
                    measure_enabled: false,
                    buffered: false,
                }),
                ..LineCommands::default()
            },
            0,
        );
        assert_eq!(
            line.take_events(),
            [
                LineEvent::FifoCleared,
                LineEvent::Control(ControlState {
                    measure_enabled: false,
                    buffered: false,
                    plc_recipe: None,
                })
            ]
        );
        let status = line.status(0);
        assert!(!status.flags.ready && !status.flags.buffered_mode);
        assert_eq!(status.results_waiting, 0);
        assert_eq!(
            line.shown().map(|p| p.seq),
            Some(1),
            "latest shows the newest"
        );
        // Acknowledges mean nothing in latest mode.
        line.apply(ack(1), 0);
        assert!(line.take_events().is_empty());
    }

    #[test]
    fn commands_run_once_per_sequence_number() {
        let mut line = line();
        line.publish(report(false));
        line.set_frames_dropped(10);
        line.take_events();
        line.apply(command(1, Some(Command::ClearCounters)), 0);
        assert_eq!(line.take_events(), [LineEvent::CountersCleared]);
        let status = line.status(0);
        assert_eq!(
            (
                status.pieces_total,
                status.pieces_failed,
                status.frames_dropped
            ),
            (0, 0, 0)
        );
        assert_eq!(
            line.prepare(report(true)).piece_no,
            1,
            "piece_no counts from 1"
        );
        assert_eq!(line.prepare(report(true)).seq, 2, "result_seq goes on");
        line.publish(report(true));
        line.set_frames_dropped(12);
        line.apply(command(1, Some(Command::ClearCounters)), 0);
        assert!(
            line.take_events().is_empty(),
            "the same seq does not run it again"
        );
        assert_eq!(line.status(0).pieces_total, 1);
        assert_eq!(line.status(0).frames_dropped, 2);
        line.apply(command(2, None), 0);
        assert_eq!(line.status(0).command_result, CommandResult::Failed);
        assert_eq!(line.command_ack_seq(), 2);
        line.apply(command(3, Some(Command::None)), 0);
        assert_eq!(line.status(0).command_result, CommandResult::Ok);
    }

    #[test]
    fn a_submitted_recipe_waits_for_the_piece_boundary_and_a_bad_one_is_rejected() {
        let mut line = line();
        assert!(line.piece_boundary(true).is_some(), "a piece in flight");
        line.apply(submit(1, recipe(7, 180.0)), 0);
        let status = line.status(0);
        assert_eq!(status.recipe_status, RecipeStatus::Pending);
        assert_eq!((status.active_recipe_id, status.recipe_ack_seq), (1, 1));
        assert!(line.take_events().is_empty(), "nothing applied yet");
        let judged = line.piece_boundary(false).expect("a recipe");
        assert_eq!(judged.id, 7);
        assert_eq!(line.status(0).recipe_status, RecipeStatus::Applied);
        assert_eq!(
            line.take_events(),
            [LineEvent::Control(ControlState {
                measure_enabled: true,
                buffered: true,
                plc_recipe: Some(recipe(7, 180.0)),
            })]
        );
        // Invalid: rejected as a whole, the active one stays. The same seq again is ignored.
        line.apply(submit(2, recipe(8, -1.0)), 0);
        assert_eq!(line.status(0).recipe_status, RecipeStatus::Rejected);
        assert_eq!(line.active_recipe().map(|r| r.id), Some(7));
        line.apply(submit(2, recipe(9, 190.0)), 0);
        assert_eq!(line.active_recipe().map(|r| r.id), Some(7));
        // With no piece in flight a valid one applies at once, and clears a recipe error.
        let mut bare = Line::new(SETTINGS, None, 0);
        bare.apply(submit(1, recipe(4, 210.0)), 0);
        assert_eq!(bare.active_recipe().map(|r| r.id), Some(4));
        assert_eq!(bare.error(), ErrorCode::None);
        assert!(bare.status(0).flags.ready);
    }

    fn published(seq: u16, piece_no: u32) -> Published {
        Published {
            seq,
            piece_no,
            piece_tag: 0,
            report: report(true),
        }
    }

    #[test]
    fn restore_resumes_numbering_fifo_acknowledge_and_control() {
        let waiting: Vec<Published> = (10..15).map(|s| published(s, u32::from(s))).collect();
        let mut line = Line::new(SETTINGS, Some(recipe(1, 200.0)), 0);
        line.restore(LineRestore {
            waiting: waiting.clone(),
            newest: waiting.last().copied(),
            last_seq: Some(14),
            last_piece_no: 14,
            last_ack_seq: 9,
            control: Some(ControlState {
                measure_enabled: false,
                buffered: true,
                plc_recipe: Some(recipe(5, 190.0)),
            }),
        });
        let status = line.status(0);
        assert_eq!(status.results_waiting, 3, "the newest fifo_depth come back");
        assert_eq!(line.shown().map(|p| p.seq), Some(12));
        assert_eq!(status.last_ack_seq, 9);
        assert!(!status.measure_enabled);
        assert_eq!(status.active_recipe_id, 5, "the PLC's recipe is back");
        let next = line.prepare(report(true));
        assert_eq!((next.seq, next.piece_no), (15, 15));
        line.apply(ack(12), 0);
        assert_eq!(
            line.take_events(),
            [LineEvent::Acknowledged { seq: 12 }],
            "the journal runs after a restore"
        );
    }

    #[test]
    fn restore_keeps_the_configurations_recipe_of_the_same_id_and_a_read_only_line_none() {
        let control = ControlState {
            measure_enabled: true,
            buffered: false,
            plc_recipe: Some(recipe(1, 190.0)),
        };
        let mut line = Line::new(SETTINGS, Some(recipe(1, 200.0)), 0);
        line.restore(LineRestore {
            control: Some(control.clone()),
            ..LineRestore::default()
        });
        assert_eq!(
            line.active_recipe()
                .map(|r| r.spec(crate::measurand::Measurand::Length).nominal_mm),
            Some(200.0),
            "the configuration's (it may have been edited)"
        );
        let read_only = LineSettings {
            read_only: true,
            ..SETTINGS
        };
        let mut line = Line::new(read_only, None, 0);
        line.restore(LineRestore {
            control: Some(ControlState {
                plc_recipe: Some(recipe(6, 190.0)),
                ..control
            }),
            waiting: vec![published(3, 3)],
            newest: Some(published(3, 3)),
            last_seq: Some(u16::MAX),
            ..LineRestore::default()
        });
        assert!(line.active_recipe().is_none());
        assert_eq!(line.error(), ErrorCode::RecipeInvalid);
        assert_eq!(line.buffered_count(), 0, "latest mode: no FIFO");
        assert_eq!(line.shown().map(|p| p.seq), Some(3));
        assert_eq!(
            line.prepare(report(true)).seq,
            1,
            "seq wraps past 65535 to 1"
        );
    }

    #[test]
    fn a_line_without_a_journal_keeps_no_events() {
        let mut line = Line::new(SETTINGS, Some(recipe(1, 200.0)), 0);
        for _ in 0..5 {
            line.publish(report(true));
        }
        line.apply(ack(2), 0);
        assert!(line.take_events().is_empty());
        assert!(line.status(0).flags.is_on(StatusFlag::BufferOverflow));
    }

    #[test]
    fn publish_with_a_failed_commit_uses_no_number() {
        let mut line = line();
        let failed: Result<Published, &str> = line.publish_with(report(true), |_| Err("disk"));
        assert_eq!(failed, Err("disk"));
        assert!(line.shown().is_none());
        assert_eq!(line.status(0).pieces_total, 0);
        let ok: Result<Published, &str> = line.publish_with(report(true), |_| Ok(()));
        assert_eq!(ok.map(|p| p.seq), Ok(1));
    }
}
