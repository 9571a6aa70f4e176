//! The register map (`plc-interface.md`, map version 1.2) as a view of the line state: reads
//! encode the [`Line`] into input and holding registers (through [`super::encode`]), writes
//! are checked against the contract and decoded into [`LineCommands`]. The meaning (control,
//! acknowledgements, commands, recipes, counters) is the line's; the map keeps only the words
//! the PLC reads back that mean nothing yet ([`HoldingScratch`]: the command code HR 3 and the
//! recipe block HR 10–19 until HR 4 or HR 20 changes).
//!
//! [`Registers`] is the view over a borrowed line and scratch (what the server builds per
//! request, under the line's one lock); [`PlcMap`] owns both, for tests and tools that play
//! the PLC without a server.

use super::encode::{InputWords, encode_active_recipe, encode_shown, status_word};
use super::registers::{
    INVALID_I16, INVALID_I32, MAP_VERSION, command, control, hr, ir, measurand_slots,
    profile_flags, quantity,
};
use crate::line::{Command, Control, Line, LineCommands, LineSettings};
use crate::measurand::PerMeasurand;
use crate::verdict::{MeasurandSpec, Recipe};

pub use super::encode::WordOrder;
pub use super::registers::profile_flags as profile_bits;
pub use super::registers::{diagnostic_flags, error_code, status, verdict_bits};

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

/// Static settings of a line served over Modbus: the line's and the map's word order.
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

impl MapSettings {
    /// The line's part.
    pub fn line(&self) -> LineSettings {
        LineSettings {
            fifo_depth: self.fifo_depth,
            read_only: self.holding_read_only,
            plc_heartbeat_timeout_ms: self.plc_heartbeat_timeout_ms,
            buffered: self.buffered,
            replay: self.replay,
            version: self.version,
        }
    }
}

/// Holding registers the PLC reads back as written that mean nothing until a sequence
/// register changes: the command code (HR 3, runs when HR 4 changes) and the recipe block
/// (HR 10–19, submitted when HR 20 changes).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct HoldingScratch {
    /// HR 3.
    command: u16,
    /// HR 10–19.
    recipe: [u16; RECIPE_WORDS],
}

/// HR 10–19.
const RECIPE_WORDS: usize = hr::RECIPE_APPLY_SEQ - hr::RECIPE_ID;

/// The register map over a line and its scratch.
#[derive(Debug)]
pub struct Registers<'a> {
    /// The line served.
    pub line: &'a mut Line,
    /// The words only the map keeps.
    pub scratch: &'a mut HoldingScratch,
    /// Word order of 32/64-bit values.
    pub word_order: WordOrder,
}

/// A line with its register map, owned.
#[derive(Debug, Clone)]
pub struct PlcMap {
    /// The line served.
    pub line: Line,
    /// The words only the map keeps.
    scratch: HoldingScratch,
    /// Word order of 32/64-bit values.
    word_order: WordOrder,
}

impl PlcMap {
    /// A fresh line at time `now_ms` with the configured recipe (None: no valid recipe).
    pub fn new(settings: MapSettings, recipe: Option<Recipe>, now_ms: u64) -> Self {
        Self {
            line: Line::new(settings.line(), recipe, now_ms),
            scratch: HoldingScratch::default(),
            word_order: settings.word_order,
        }
    }

    /// The register view.
    pub fn registers(&mut self) -> Registers<'_> {
        Registers {
            line: &mut self.line,
            scratch: &mut self.scratch,
            word_order: self.word_order,
        }
    }

    /// Input registers 0–139 as one snapshot ([`Registers::input_registers`]).
    pub fn input_registers(&self, now_ms: u64) -> [u16; ir::COUNT] {
        input_registers(&self.line, self.word_order, now_ms)
    }

    /// Serves a read of input registers (FC04).
    pub fn read_input_registers(
        &self,
        start: u16,
        count: u16,
        now_ms: u64,
    ) -> Result<Vec<u16>, Exception> {
        check_quantity(count, quantity::MAX_READ)?;
        read_input(&self.line, self.word_order, start, count, now_ms)
    }

    /// Serves a read of holding registers (FC03).
    pub fn read_holding_registers(
        &self,
        start: u16,
        count: u16,
        now_ms: u64,
    ) -> Result<Vec<u16>, Exception> {
        read_holding(
            &self.line,
            &self.scratch,
            self.word_order,
            start,
            count,
            now_ms,
        )
    }

    /// Serves a write of holding registers (FC06 / FC16).
    pub fn write_holding_registers(
        &mut self,
        start: u16,
        values: &[u16],
        now_ms: u64,
    ) -> Result<(), Exception> {
        self.registers()
            .write_holding_registers(start, values, now_ms)
    }
}

impl std::ops::Deref for PlcMap {
    type Target = Line;

    fn deref(&self) -> &Line {
        &self.line
    }
}

impl std::ops::DerefMut for PlcMap {
    fn deref_mut(&mut self) -> &mut Line {
        &mut self.line
    }
}

impl Registers<'_> {
    /// Input registers 0–139 as one snapshot.
    pub fn input_registers(&self, now_ms: u64) -> [u16; ir::COUNT] {
        input_registers(self.line, self.word_order, now_ms)
    }

    /// Serves a read of input registers (FC04).
    pub fn read_input_registers(
        &self,
        start: u16,
        count: u16,
        now_ms: u64,
    ) -> Result<Vec<u16>, Exception> {
        check_quantity(count, quantity::MAX_READ)?;
        read_input(self.line, self.word_order, start, count, now_ms)
    }

    /// Serves a read of holding registers (FC03): HR 0–20 and the mirrors at 1000 + n.
    pub fn read_holding_registers(
        &self,
        start: u16,
        count: u16,
        now_ms: u64,
    ) -> Result<Vec<u16>, Exception> {
        read_holding(
            self.line,
            self.scratch,
            self.word_order,
            start,
            count,
            now_ms,
        )
    }

    /// Serves a write of holding registers (FC06 with one value, FC16 with several): the
    /// whole write is checked first and applied only if every value is acceptable, then
    /// decoded into the line's commands.
    pub fn write_holding_registers(
        &mut self,
        start: u16,
        values: &[u16],
        now_ms: u64,
    ) -> Result<(), Exception> {
        let written = check_write(self.line.settings().read_only, start, values)?;
        let mut words = holding_words(self.line, self.scratch, self.word_order);
        words[written.clone()].copy_from_slice(values);
        let has = |a: usize| written.contains(&a);
        self.scratch.command = words[hr::COMMAND];
        self.scratch
            .recipe
            .copy_from_slice(&words[hr::RECIPE_ID..hr::RECIPE_APPLY_SEQ]);
        let order = self.word_order;
        let commands = LineCommands {
            acknowledge: has(hr::RESULT_ACK_SEQ).then_some(words[hr::RESULT_ACK_SEQ]),
            plc_heartbeat: has(hr::PLC_HEARTBEAT).then_some(words[hr::PLC_HEARTBEAT]),
            control: has(hr::CONTROL).then(|| Control {
                measure_enabled: words[hr::CONTROL] & control::MEASURE_ENABLE != 0,
                buffered: words[hr::CONTROL] & control::BUFFERED_MODE != 0,
            }),
            next_piece_tag: (has(hr::NEXT_PIECE_TAG) || has(hr::NEXT_PIECE_TAG + 1))
                .then(|| u32_at(&words, hr::NEXT_PIECE_TAG, order)),
            command: has(hr::COMMAND_SEQ)
                .then(|| (words[hr::COMMAND_SEQ], decode_command(words[hr::COMMAND]))),
            recipe: has(hr::RECIPE_APPLY_SEQ)
                .then(|| (words[hr::RECIPE_APPLY_SEQ], decode_recipe(&words, order))),
        };
        self.line.apply(commands, now_ms);
        Ok(())
    }
}

/// HR 0–20 as the PLC reads them back: the line's values where they have a meaning (HR 5–6 in
/// the word order the PLC writes them in), the scratch elsewhere, 0 in the unmapped HR 7–9.
fn holding_words(line: &Line, scratch: &HoldingScratch, order: WordOrder) -> [u16; hr::COUNT] {
    let mut words = [0u16; hr::COUNT];
    let control = line.control();
    words[hr::RESULT_ACK_SEQ] = line.last_ack_seq();
    words[hr::PLC_HEARTBEAT] = line.plc_heartbeat();
    words[hr::CONTROL] = control_word(control.measure_enabled, control.buffered);
    words[hr::COMMAND] = scratch.command;
    words[hr::COMMAND_SEQ] = line.command_ack_seq();
    let tag = hr::NEXT_PIECE_TAG..hr::NEXT_PIECE_TAG + 2;
    words[tag].copy_from_slice(&order.u32_words(line.next_piece_tag()));
    words[hr::RECIPE_ID..hr::RECIPE_APPLY_SEQ].copy_from_slice(&scratch.recipe);
    words[hr::RECIPE_APPLY_SEQ] = line.recipe_ack_seq();
    words
}

/// The command HR 3 names (`None`: unknown).
fn decode_command(code: u16) -> Option<Command> {
    match code {
        command::NONE => Some(Command::None),
        command::CLEAR_COUNTERS => Some(Command::ClearCounters),
        command::CLEAR_LATCHED => Some(Command::ClearLatched),
        _ => None,
    }
}

/// The u32 at HR `at`, `at + 1` in the configured word order: the PLC writes wide values in the
/// same order as it reads them, so a CDAB line is CDAB both ways.
fn u32_at(words: &[u16; hr::COUNT], at: usize, order: WordOrder) -> u32 {
    order.u32_from([words[at], words[at + 1]])
}

/// The recipe the block HR 10–19 describes in `order` (validated by the line as a whole).
fn decode_recipe(words: &[u16; hr::COUNT], order: WordOrder) -> Recipe {
    Recipe {
        id: words[hr::RECIPE_ID],
        name: String::new(),
        profile: None,
        specs: PerMeasurand::from_fn(|m| {
            let at = measurand_slots(m);
            MeasurandSpec {
                nominal_mm: f64::from(u32_at(words, at.recipe_nominal_um, order) as i32) / 1000.0,
                grade: words[at.recipe_required_grade].min(255) as u8,
                lower_mm: None,
                upper_mm: None,
            }
        }),
    }
}

/// Input registers 0–139 of `line` at `now_ms` (they need no scratch: a PLC reads them only).
pub fn input_registers(line: &Line, order: WordOrder, now_ms: u64) -> [u16; ir::COUNT] {
    let s = line.status(now_ms);
    let mut out = InputWords::new(order);
    let w = &mut out.words;
    w[ir::MAP_VERSION] = MAP_VERSION;
    w[ir::DEVICE_STATE] = s.device_state as u16;
    w[ir::CAMERA_STATE] = s.camera_state as u16;
    w[ir::CAMERA_FPS_X10] = s.camera_fps_x10;
    w[ir::ACTIVE_RECIPE_ID] = s.active_recipe_id;
    w[ir::RECIPE_STATUS] = s.recipe_status as u16;
    w[ir::RECIPE_ACK_SEQ] = s.recipe_ack_seq;
    w[ir::RESULT_ACK_ECHO] = s.last_ack_seq;
    w[ir::PLC_HEARTBEAT_ECHO] = s.plc_heartbeat;
    w[ir::COMMAND_ACK_SEQ] = s.command_ack_seq;
    w[ir::COMMAND_RESULT] = s.command_result as u16;
    w[ir::DIAGNOSTIC_FLAGS] = s.diagnostic_flags;
    w[ir::FRAMES_DROPPED] = s.frames_dropped.min(u64::from(u16::MAX)) as u16;
    let version = ir::SOFTWARE_VERSION..ir::SOFTWARE_VERSION + s.version.len();
    w[version].copy_from_slice(&s.version);
    w[ir::HEARTBEAT] = s.heartbeat;
    w[ir::STATUS] = status_word(&s.flags);
    w[ir::ERROR_CODE] = s.error as u16;
    w[ir::RESULTS_BUFFERED] = s.results_waiting.min(usize::from(u16::MAX)) as u16;
    out.put_u32(ir::PIECES_TOTAL, s.pieces_total);
    out.put_u32(ir::PIECES_FAILED, s.pieces_failed);
    out.put_u32(ir::RESULTS_DROPPED, s.results_dropped);
    out.put_u32(ir::UPTIME_S, s.uptime_s);
    encode_active_recipe(&mut out, line.active_recipe());
    encode_shown(&mut out, line.shown());
    encode_profile(&mut out, line.shown());
    out.words
}

/// The profile block, IR 40–99 (map 1.2): the shown result's profile, all 0 when it has none
/// (a slab recipe's results leave the block as a 1.1 map had it).
fn encode_profile(out: &mut InputWords, shown: Option<&crate::line::Published>) {
    let Some((seq, p)) = shown.and_then(|s| s.report.profile.as_ref().map(|p| (s.seq, p))) else {
        return;
    };
    let bit = |on: bool, b: u16| if on { b } else { 0 };
    out.words[ir::PROFILE_SEQ] = seq;
    out.words[ir::PROFILE_FLAGS] = bit(p.valid, profile_flags::VALID)
        | bit(p.pass, profile_flags::PASS)
        | bit(p.skive_pass[0], profile_flags::SKIVE_LEAD_PASS)
        | bit(p.skive_pass[1], profile_flags::SKIVE_TRAIL_PASS)
        | bit(p.skive_measured[0], profile_flags::SKIVE_LEAD_MEASURED)
        | bit(p.skive_measured[1], profile_flags::SKIVE_TRAIL_MEASURED);
    let stations = p.stations();
    out.words[ir::STATION_COUNT] = stations.len() as u16;
    out.words[ir::STATION_PASS] = stations
        .iter()
        .enumerate()
        .fold(0, |w, (k, s)| w | bit(s.pass, 1 << k));
    let i32_or = |v: Option<i32>| v.unwrap_or(INVALID_I32);
    out.put_i32(ir::BASE_WIDTH_UM, i32_or(p.base_width_um));
    out.put_i32(ir::CAP_WIDTH_UM, i32_or(p.cap_width_um));
    out.put_i32(ir::AREA_MM2_X100, i32_or(p.area_mm2_x100));
    out.put_i32(ir::RMS_TO_NOMINAL_UM, i32_or(p.rms_to_nominal_um));
    out.words[ir::SKIVE_LEAD_CDEG] = p.skive_cdeg[0].unwrap_or(INVALID_I16) as u16;
    out.words[ir::SKIVE_TRAIL_CDEG] = p.skive_cdeg[1].unwrap_or(INVALID_I16) as u16;
    out.put_i32(ir::LENGTH_BASE_UM, i32_or(p.length_base_um));
    out.put_i32(ir::VOLUME_MM3, i32_or(p.volume_mm3));
    out.put_i32(ir::MASS_MG, i32_or(p.mass_mg));
    for k in 0..crate::line::PROFILE_STATIONS {
        let s = stations.get(k);
        out.put_i32(
            ir::STATION_THICKNESS_UM + 2 * k,
            i32_or(s.and_then(|s| s.thickness_um)),
        );
        // Saturating, away from the sentinel: a tread's deviations are millimetres.
        let dev = s.and_then(|s| s.deviation_um).map_or(INVALID_I16, |d| {
            d.clamp(-i32::from(i16::MAX), i32::from(i16::MAX)) as i16
        });
        out.words[ir::STATION_DEV_UM + k] = dev as u16;
    }
    out.words[ir::PROFILE_SEQ_TAIL] = seq;
}

/// Input registers for FC04, or for FC03 on their mirrors: a request must lie inside the
/// diagnostics block or inside IR 40–139 (the profile block, the result block, or both in one
/// snapshot).
fn read_input(
    line: &Line,
    order: WordOrder,
    start: u16,
    count: u16,
    now_ms: u64,
) -> Result<Vec<u16>, Exception> {
    let (start, end) = (usize::from(start), usize::from(start) + usize::from(count));
    let in_block = |block: std::ops::Range<usize>| start >= block.start && end <= block.end;
    let profile_and_result = ir::PROFILE_BLOCK.start..ir::RESULT_BLOCK.end;
    if !(in_block(ir::DIAGNOSTICS) || in_block(profile_and_result)) {
        return Err(Exception::IllegalAddress);
    }
    Ok(input_registers(line, order, now_ms)[start..end].to_vec())
}

/// FC03: HR 0–20 and the mirrors at 1000 + n.
fn read_holding(
    line: &Line,
    scratch: &HoldingScratch,
    order: WordOrder,
    start: u16,
    count: u16,
    now_ms: u64,
) -> Result<Vec<u16>, Exception> {
    check_quantity(count, quantity::MAX_READ)?;
    let (first, end) = (usize::from(start), usize::from(start) + usize::from(count));
    if end <= hr::COUNT {
        return Ok(holding_words(line, scratch, order)[first..end].to_vec());
    }
    if first >= hr::INPUT_MIRROR {
        return read_input(
            line,
            order,
            (first - hr::INPUT_MIRROR) as u16,
            count,
            now_ms,
        );
    }
    Err(Exception::IllegalAddress)
}

/// The addresses a write would cover, if it is allowed and every value is acceptable.
fn check_write(
    read_only: bool,
    start: u16,
    values: &[u16],
) -> Result<std::ops::Range<usize>, Exception> {
    check_quantity(
        values.len().min(usize::from(u16::MAX)) as u16,
        quantity::MAX_WRITE,
    )?;
    let written = usize::from(start)..usize::from(start) + values.len();
    if written.end > hr::COUNT || written.clone().any(|a| hr::UNMAPPED.contains(&a)) {
        return Err(Exception::IllegalAddress);
    }
    if read_only {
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
    use crate::line::{ControlState, LineEvent, LineRestore, PieceReport, Published};
    use crate::measurand::Measurand;
    use crate::verdict::MeasurandVerdict;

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
        let dim = |v: i32| MeasurandVerdict {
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
            measurands: PerMeasurand::from_fn(|m| dim([length_um, 37_000, 26_000][m.index()])),
            overall_grade: 1,
            quality: 900,
            quality_flags: 0,
            recipe_id: 1,
            timestamp_us: 0x0102_0304_0506_0708,
            frame_id: 70_000,
            latency_ms: 12,
            profile: None,
        }
    }

    fn map() -> PlcMap {
        PlcMap::new(settings(), Some(Recipe::nominal(150.0, 37.0, 26.0)), 0)
    }

    fn i32_at(ir: &[u16], a: usize) -> i32 {
        (u32::from(ir[a]) << 16 | u32::from(ir[a + 1])) as i32
    }

    /// The profile block (IR 40–99) carries the shown result's profile word for word, one
    /// snapshot with the result block; a slab's result leaves it 0.
    #[test]
    fn the_profile_block_shows_the_shown_result_s_profile_and_a_slab_leaves_it_zero() {
        use crate::line::{ProfileReport, StationReport};
        let mut m = map();
        m.publish(report(true, 150_000));
        let slab = m.input_registers(0);
        assert!(
            slab[40..100].iter().all(|w| *w == 0),
            "{:?}",
            &slab[40..100]
        );
        let mut profile = ProfileReport {
            valid: true,
            pass: false,
            frames: 4,
            base_width_um: Some(219_400),
            cap_width_um: Some(139_600),
            area_mm2_x100: Some(275_122),
            rms_to_nominal_um: Some(180),
            skive_cdeg: [Some(2_498), None],
            skive_measured: [true, false],
            skive_pass: [true, false],
            length_base_um: Some(300_200),
            volume_mm3: Some(550_755),
            mass_mg: None,
            station_count: 2,
            ..ProfileReport::default()
        };
        profile.stations[0] = StationReport {
            offset_um: -35_000,
            thickness_um: Some(16_610),
            deviation_um: Some(-190),
            tolerance_um: 500,
            pass: true,
        };
        profile.stations[1] = StationReport {
            offset_um: 0,
            thickness_um: Some(15_100),
            deviation_um: Some(-50_000),
            tolerance_um: 500,
            pass: false,
        };
        m.write_holding_registers(0, &[1], 0).expect("ack");
        let published = m.publish(PieceReport {
            profile: Some(profile),
            ..report(false, 150_000)
        });
        let ir = m
            .read_input_registers(40, 100, 0)
            .expect("IR 40-139 in one read");
        let at = |a: usize| ir[a - 40];
        let i32_of = |a: usize| (u32::from(at(a)) << 16 | u32::from(at(a + 1))) as i32;
        assert_eq!(
            (at(40), at(99), at(104)),
            (published.seq, published.seq, published.seq)
        );
        assert_eq!(
            at(41),
            profile_flags::VALID
                | profile_flags::SKIVE_LEAD_PASS
                | profile_flags::SKIVE_LEAD_MEASURED
        );
        assert_eq!((at(42), at(43)), (2, 0b01));
        assert_eq!(
            [44, 46, 48, 50, 54, 56, 58].map(i32_of),
            [219_400, 139_600, 275_122, 180, 300_200, 550_755, i32::MIN]
        );
        assert_eq!((at(52), at(53)), (2_498, 0x8000));
        assert_eq!(
            (i32_of(60), i32_of(62), i32_of(64)),
            (16_610, 15_100, i32::MIN)
        );
        assert_eq!(
            (at(84) as i16, at(85) as i16, at(86)),
            (-190, -32_767, 0x8000)
        );
        assert_eq!(&ir[96 - 40..99 - 40], &[0, 0, 0]);
        assert!(
            m.read_input_registers(39, 2, 0).is_err(),
            "no read across blocks 0-39 and 40-"
        );
        assert_eq!(
            m.read_holding_registers(1040, 100, 0).expect("the mirror"),
            ir,
            "FC03 mirror"
        );
    }

    #[test]
    fn empty_block_reads_invalid_sentinels() {
        let m = map();
        let ir = m.input_registers(0);
        assert_eq!(
            ir[0], 0x0102,
            "map 1.2: the contract's 1.0, IR 32 and the profile block"
        );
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
        m.restore(LineRestore {
            last_seq: Some(u16::MAX - 1),
            ..LineRestore::default()
        });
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
        assert_eq!(recipe.spec(Measurand::Length).nominal_mm, 160.0);
        assert_eq!(recipe.spec(Measurand::Thickness).grade, 3);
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

    /// What a store keeps from a line's journal: enough to build a [`LineRestore`].
    #[derive(Default)]
    struct Recorder {
        rows: Vec<(Published, bool)>,
        state: LineRestore,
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
                    LineEvent::Acknowledged { seq } => {
                        retire(&mut self.rows, seq);
                        self.state.last_ack_seq = seq;
                    }
                    LineEvent::Dropped { seq } => retire(&mut self.rows, seq),
                    LineEvent::FifoCleared => self.rows.iter_mut().for_each(|r| r.1 = false),
                    LineEvent::CountersCleared => self.state.last_piece_no = 0,
                    LineEvent::Control(control) => self.state.control = Some(control),
                }
            }
        }

        fn restored(&self) -> LineRestore {
            LineRestore {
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
        assert_eq!(m.take_events(), vec![LineEvent::Acknowledged { seq: 1 }]);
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
                LineEvent::FifoCleared,
                LineEvent::Control(control),
                LineEvent::CountersCleared
            ]
        );
        let mut block = [7u16, 0, 40_000, 0, 10_000, 0, 5_000, 1, 1, 3, 1];
        block[1] = (160_000u32 >> 16) as u16;
        block[2] = 160_000u32 as u16;
        m.write_holding_registers(10, &block, 0).expect("recipe");
        let events = m.take_events();
        let [LineEvent::Control(control)] = events.as_slice() else {
            panic!("one control event: {events:?}");
        };
        assert_eq!(control.plc_recipe.as_ref().map(|r| r.id), Some(7));
        for k in 0..4 {
            m.write_holding_registers(2, &[0b11], 0).expect("buffered");
            store.publish(&mut m, report(true, 150_000 + k));
        }
        assert_eq!(m.take_events(), vec![]);
        store.publish(&mut m, report(true, 150_000));
        assert_eq!(m.buffered_count(), 3, "depth 3: the oldest went");
    }

    #[test]
    fn a_map_without_a_journal_keeps_no_events() {
        let mut m = map();
        m.publish(report(true, 150_000));
        m.write_holding_registers(0, &[1], 0).expect("ack");
        assert_eq!(m.take_events(), vec![]);
    }

    #[test]
    fn a_restored_plc_recipe_yields_to_the_configuration_s_own_id() {
        let mut plc_recipe = Recipe::nominal(160.0, 40.0, 10.0);
        plc_recipe.id = 7;
        let state = |recipe: &Recipe| LineRestore {
            control: Some(ControlState {
                measure_enabled: false,
                buffered: false,
                plc_recipe: Some(recipe.clone()),
            }),
            ..LineRestore::default()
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
        assert_eq!(
            m.active_recipe()
                .map(|r| r.spec(Measurand::Length).nominal_mm),
            Some(150.0)
        );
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
        // The PLC writes in the same order: the tag and the recipe block low word first.
        m.write_holding_registers(5, &[0x0002, 0x0001], 0)
            .expect("tag");
        assert_eq!(m.next_piece_tag(), 0x0001_0002);
        assert_eq!(m.read_holding_registers(5, 2, 0), Ok(vec![2, 1]));
        // 160 000 = 0x0002_7100, 40 000 = 0x0000_9c40, 10 000 = 0x0000_2710.
        let block = [7u16, 0x7100, 2, 0x9c40, 0, 0x2710, 0, 1, 2, 3, 1];
        m.write_holding_registers(10, &block, 0).expect("recipe");
        let ir = m.input_registers(0);
        assert_eq!((ir[4], ir[5], ir[6]), (7, 0, 1), "applied at once");
        assert_eq!(&ir[20..29], &block[1..10], "IR 20-28 as written");
        let recipe = m.active_recipe().expect("recipe");
        assert_eq!(recipe.spec(Measurand::Length).nominal_mm, 160.0);
        assert_eq!(recipe.spec(Measurand::Width).nominal_mm, 40.0);
        // High word first under cdab is read as cdab: 40 000 becomes 0x9c40_0000, negative,
        // and the block is rejected rather than taken as some other length.
        let high_first = [8u16, 2, 0x7100, 0, 0x9c40, 0, 0x2710, 1, 2, 3, 2];
        m.write_holding_registers(10, &high_first, 0)
            .expect("write");
        let ir = m.input_registers(0);
        assert_eq!((ir[4], ir[5], ir[6]), (7, 2, 2), "rejected, 7 stays");
    }

    #[test]
    fn abcd_holding_registers_are_high_word_first() {
        let mut m = map();
        m.write_holding_registers(5, &[0x0001, 0x0002], 0)
            .expect("tag");
        assert_eq!(m.next_piece_tag(), 0x0001_0002);
        assert_eq!(m.read_holding_registers(5, 2, 0), Ok(vec![1, 2]));
        let block = [7u16, 2, 0x7100, 0, 0x9c40, 0, 0x2710, 1, 2, 3, 1];
        m.write_holding_registers(10, &block, 0).expect("recipe");
        let ir = m.input_registers(0);
        assert_eq!((ir[4], ir[5]), (7, 0));
        assert_eq!(&ir[20..29], &block[1..10]);
    }
}
