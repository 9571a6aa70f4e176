//! The Modbus register image, word for word: a fixed script of publishes, acknowledges, control
//! and recipe writes, commands, camera, drift and error changes, heartbeats and a restore drives
//! the register map, and after every step the whole input-register image (IR 0–139) and the
//! holding registers (HR 0–20), with the answer to the step's write, must hash to the value the
//! code gave when this test was written. A refactor of the state behind the registers must leave
//! every word as it was; a change of the contract shows here as the first step that differs.

use treadgauge::line::{
    CameraState, ControlState, ErrorCode, LineRestore as MapRestore, PieceReport, Published,
};
use treadgauge::measurand::PerMeasurand;
use treadgauge::plc::map::{MapSettings, PlcMap, WordOrder};
use treadgauge::verdict::{MeasurandVerdict, Recipe};

/// FNV-1a over 16-bit words: compact, and any changed word changes it.
fn fnv(words: impl IntoIterator<Item = u16>) -> u64 {
    words.into_iter().fold(0xcbf2_9ce4_8422_2325, |hash, word| {
        word.to_le_bytes().iter().fold(hash, |h, b| {
            (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3)
        })
    })
}

fn settings(word_order: WordOrder, holding_read_only: bool) -> MapSettings {
    MapSettings {
        fifo_depth: 3,
        holding_read_only,
        plc_heartbeat_timeout_ms: 2000,
        word_order,
        buffered: true,
        replay: false,
        version: [1, 2, 3],
    }
}

fn report(pass: bool, length_um: Option<i32>, frame_id: u32) -> PieceReport {
    let dim = |v: Option<i32>, nominal: i32, pass: bool, too_large: bool| MeasurandVerdict {
        value_um: v,
        deviation_um: v.map(|v| v - nominal),
        deviation_cpct: v.map(|v| ((v - nominal) / (nominal / 10_000)) as i16),
        grade: if v.is_some() {
            1 + u8::from(!pass) * 3
        } else {
            0
        },
        pass,
        too_small: false,
        too_large,
    };
    PieceReport {
        pass,
        valid: length_um.is_some(),
        measurands: PerMeasurand::from_array([
            dim(length_um, 150_000, pass, !pass && length_um.is_some()),
            dim(Some(37_010), 37_000, true, false),
            dim(Some(25_990), 26_000, true, false),
        ]),
        overall_grade: if pass { 1 } else { 4 },
        quality: 870 + frame_id as u16 % 100,
        quality_flags: if pass { 0 } else { 0b10 },
        recipe_id: 1,
        timestamp_us: 1_765_785_600_000_000 + u64::from(frame_id) * 100_000,
        frame_id,
        latency_ms: 11 + frame_id as u16 % 7,
        profile: None,
    }
}

/// The recipe block HR 10–20 for recipe `id` (nominals in µm, grades), applied by `apply_seq`,
/// as a PLC on a line with `order` writes it.
fn recipe_block(
    order: WordOrder,
    id: u16,
    nominal_um: [u32; 3],
    grades: [u16; 3],
    apply_seq: u16,
) -> Vec<u16> {
    let mut block = vec![id];
    for um in nominal_um {
        block.extend(order.u32_words(um));
    }
    block.extend(grades);
    block.push(apply_seq);
    block
}

/// One step's outcome: the write's answer (0 ok, else the exception's code) and both images.
fn image(map: &PlcMap, now_ms: u64, answer: u16) -> Vec<u16> {
    let mut words = vec![answer];
    let mut input = map.input_registers(now_ms);
    // Map 1.2 added the profile block (IR 40–99), which a slab's results leave 0, and so
    // changed only `map_version`: the hashes below were taken under 1.1, and every other
    // word must still be as it was.
    assert_eq!(input[0], 0x0102, "map_version 1.2");
    input[0] = 0x0101;
    words.extend(input);
    words.extend(
        map.read_holding_registers(0, 21, now_ms)
            .expect("HR 0-20 read"),
    );
    words
}

/// The answer code of a write.
fn answer(result: Result<(), treadgauge::plc::map::Exception>) -> u16 {
    use treadgauge::plc::map::Exception;
    match result {
        Ok(()) => 0,
        Err(Exception::IllegalFunction) => 1,
        Err(Exception::IllegalAddress) => 2,
        Err(Exception::IllegalValue) => 3,
    }
}

/// Runs the script on a fresh map with the configuration's recipe, returning each step's label
/// and image.
fn script(word_order: WordOrder) -> Vec<(&'static str, Vec<u16>)> {
    let mut m = PlcMap::new(
        settings(word_order, false),
        Some(Recipe::nominal(150.0, 37.0, 26.0)),
        0,
    );
    let mut steps = Vec::new();
    let mut now: u64;
    macro_rules! step {
        ($label:expr, $now:expr, $answer:expr) => {{
            now = $now;
            let answer = $answer;
            steps.push(($label, image(&m, now, answer)));
        }};
    }
    step!("fresh", 0, 0);
    step!("ticks", 300, {
        for t in [100, 200, 300] {
            m.tick(t);
        }
        0
    });
    step!("camera stalled", 400, {
        m.set_camera(CameraState::NoFrames, 0, ErrorCode::NoFrames);
        0
    });
    step!("camera back", 500, {
        m.set_camera(CameraState::Ok, 298, ErrorCode::None);
        0
    });
    step!("frames dropped", 600, {
        m.set_frames_dropped(7);
        0
    });
    step!("piece starts", 700, {
        m.piece_boundary(true);
        0
    });
    step!("publish pass", 800, {
        m.publish(report(true, Some(150_100), 10));
        0
    });
    step!("piece done", 900, {
        m.piece_done();
        0
    });
    step!("publish fail", 1000, {
        m.publish(report(false, Some(156_000), 20));
        0
    });
    step!(
        "piece tag",
        1100,
        answer(m.write_holding_registers(5, &word_order.u32_words(0x0001_0002), now))
    );
    step!("publish tagged", 1200, {
        m.publish(report(true, Some(149_950), 30));
        0
    });
    step!("publish invalid, overflow", 1300, {
        m.publish(report(false, None, 40));
        0
    });
    step!(
        "stale ack",
        1400,
        answer(m.write_holding_registers(0, &[9], now))
    );
    step!(
        "ack 2",
        1500,
        answer(m.write_holding_registers(0, &[2], now))
    );
    step!(
        "ack 3",
        1600,
        answer(m.write_holding_registers(0, &[3], now))
    );
    step!(
        "ack 3 again",
        1700,
        answer(m.write_holding_registers(0, &[3], now))
    );
    step!(
        "plc heartbeat",
        1800,
        answer(m.write_holding_registers(1, &[5], now))
    );
    step!("plc heartbeat lost", 3900, 0);
    step!(
        "plc heartbeat back",
        4000,
        answer(m.write_holding_registers(1, &[6], now))
    );
    step!("drift", 4100, {
        m.raise_drift(1234);
        m.raise_drift(1300);
        0
    });
    step!("direction mismatch", 4200, {
        m.set_running_direction_mismatch(true);
        0
    });
    step!(
        "clear latched",
        4300,
        answer(m.write_holding_registers(3, &[2, 1], now))
    );
    step!(
        "clear counters",
        4400,
        answer(m.write_holding_registers(3, &[1, 2], now))
    );
    step!(
        "same command seq",
        4500,
        answer(m.write_holding_registers(3, &[2, 2], now))
    );
    step!(
        "unknown command",
        4600,
        answer(m.write_holding_registers(3, &[9, 3], now))
    );
    step!("piece in flight", 4700, {
        m.piece_boundary(true);
        0
    });
    step!(
        "recipe written",
        4800,
        answer(m.write_holding_registers(
            10,
            &recipe_block(word_order, 7, [160_000, 40_000, 10_000], [1, 2, 3], 1),
            now
        ))
    );
    step!("recipe applied at boundary", 4900, {
        m.piece_boundary(true);
        0
    });
    step!("publish under recipe 7", 5000, {
        let mut r = report(true, Some(160_000), 50);
        r.recipe_id = 7;
        m.publish(r);
        0
    });
    step!(
        "recipe rejected",
        5100,
        answer(m.write_holding_registers(
            10,
            &recipe_block(word_order, 8, [160_000, 40_000, 10_000], [5, 2, 3], 2),
            now
        ))
    );
    step!(
        "recipe block without apply",
        5200,
        answer(m.write_holding_registers(10, &[9, 0, 1], now))
    );
    step!(
        "latest mode",
        5300,
        answer(m.write_holding_registers(2, &[0b10], now))
    );
    step!("publish latest", 5400, {
        m.piece_done();
        m.publish(report(true, Some(150_010), 60));
        m.publish(report(false, Some(143_000), 70));
        0
    });
    step!(
        "measuring off",
        5500,
        answer(m.write_holding_registers(2, &[0b00], now))
    );
    step!(
        "bad control bit",
        5600,
        answer(m.write_holding_registers(2, &[0b100], now))
    );
    step!(
        "buffered again",
        5700,
        answer(m.write_holding_registers(2, &[0b11], now))
    );
    step!("worker stopped, camera lost", 5800, {
        m.set_error(ErrorCode::WorkerStopped);
        m.set_camera(CameraState::Disconnected, 0, ErrorCode::CameraDisconnected);
        0
    });
    step!("camera back again", 5900, {
        m.set_camera(CameraState::Ok, 301, ErrorCode::None);
        m.set_running_direction_mismatch(false);
        m.set_frames_dropped(19);
        0
    });
    step!("publish buffered", 6000, {
        m.publish(report(true, Some(150_020), 80));
        m.publish(report(true, Some(150_030), 90));
        0
    });
    step!(
        "one FC16 over HR 0-6",
        6100,
        answer(m.write_holding_registers(0, &[0, 7, 0b11, 0, 2, 0, 9], now))
    );
    step!(
        "write into the unmapped HR 7-9",
        6200,
        answer(m.write_holding_registers(6, &[1, 2], now))
    );
    step!("latency of a late read", 99_000, {
        m.tick(98_000);
        0
    });
    steps
}

fn published(seq: u16, piece_no: u32, r: PieceReport) -> Published {
    Published {
        seq,
        piece_no,
        piece_tag: 44,
        report: r,
    }
}

/// A map resumed from a recorded state, with and without the configuration's recipe, then
/// one publish and one acknowledge; and a map whose holding registers are read-only.
fn restored(word_order: WordOrder) -> Vec<(&'static str, Vec<u16>)> {
    let mut plc_recipe = Recipe::nominal(160.0, 40.0, 10.0);
    plc_recipe.id = 7;
    let state = MapRestore {
        waiting: vec![
            published(65_534, 90, report(true, Some(150_100), 1)),
            published(65_535, 91, report(false, Some(140_000), 2)),
            published(1, 92, report(true, Some(150_000), 3)),
            published(2, 93, report(false, None, 4)),
        ],
        newest: Some(published(2, 93, report(false, None, 4))),
        last_seq: Some(2),
        last_piece_no: 93,
        last_ack_seq: 65_533,
        control: Some(ControlState {
            measure_enabled: true,
            buffered: true,
            plc_recipe: Some(plc_recipe),
        }),
    };
    let mut steps = Vec::new();
    for (label, recipe, read_only) in [
        ("restored", Some(Recipe::nominal(150.0, 37.0, 26.0)), false),
        ("restored without a recipe", None, false),
        ("restored read-only", None, true),
    ] {
        let mut m = PlcMap::new(settings(word_order, read_only), recipe, 50);
        m.restore(state.clone());
        steps.push((label, image(&m, 60, 0)));
        m.publish(report(true, Some(150_200), 5));
        let ack = answer(m.write_holding_registers(0, &[65_535], 70));
        steps.push((label, image(&m, 80, ack)));
    }
    steps
}

/// Checks `steps` against `expected` (label, hash), printing every step's hash and the words of
/// the first that differs.
fn check(name: &str, steps: &[(&str, Vec<u16>)], expected: &[u64]) {
    let got: Vec<u64> = steps
        .iter()
        .map(|(_, words)| fnv(words.iter().copied()))
        .collect();
    if got != expected {
        let listing: String = got
            .iter()
            .map(|h| format!("        {h:#018x},\n"))
            .collect();
        let first = got
            .iter()
            .zip(expected.iter().map(Some).chain(std::iter::repeat(None)))
            .position(|(g, e)| Some(g) != e)
            .unwrap_or(0);
        panic!(
            "{name}: the register image changed first at step {first} ({:?}): words {:?}\n\
             all hashes now:\n{listing}",
            steps[first].0, steps[first].1
        );
    }
}

#[test]
fn the_register_image_is_unchanged_word_for_word_abcd() {
    check(
        "abcd",
        &script(WordOrder::Abcd),
        &[
            0x4fef70c8e285319b,
            0x36ed5126b9913870,
            0x29a24021fe259105,
            0xcfaaed40eb7ca311,
            0x5f0ae81b7761374e,
            0xbfdd744e0cec83d2,
            0x83935fb13d7f5488,
            0x59c6faafbe0fce94,
            0xae9a67e77007f47c,
            0xa1bcf3af2758a02f,
            0xa8b362741c2fcab3,
            0xf0117ec163b1f9b1,
            0xd0516fa27f2dc13d,
            0x36a086a730ee04df,
            0x52118a3b44113fcc,
            0x52118a3b44113fcc,
            0x841b9f4232e4c65c,
            0x47fcb48697a4bc4a,
            0x4f3e1acda6b24e65,
            0xb4158ecf9d202351,
            0x65d0ff43b4a400a0,
            0x8063eaba6287fca6,
            0x2551019931eec9b1,
            0xe0278913becf0fa2,
            0x9efc4f7fa189396d,
            0xb9112a9ffb36202e,
            0xc19bdd5bcce1a4e0,
            0x576e0e9fdbe881d3,
            0xc6b6d18c7f8b3070,
            0xb8f3b60b80ad838d,
            0xb29e13a4f0106dd0,
            0xc3c85e81e2670ef3,
            0x7a46bb659832435e,
            0x40d00188840d74d1,
            0x24121adc4c61a12e,
            0xf56181f0b09a1628,
            0x8e839ba66cbbb0ac,
            0x33a492745892aec2,
            0xba9a7f7c157eeac4,
            0x45621ea289bd3fac,
            0xc11ff0cc2225eb4a,
            0xc4436d9fe2ae9376,
        ],
    );
}

/// Under cdab the PLC writes HR 5–6 and the recipe's nominals low word first, as it reads
/// them; the script writes them so, and every input register stays what it was before the
/// holding registers followed the word order.
#[test]
fn the_register_image_is_unchanged_word_for_word_cdab() {
    check(
        "cdab",
        &script(WordOrder::Cdab),
        &[
            0x1dfdceb3360ad967,
            0x1f75ce8521b4c95c,
            0x4cdb48209985f8f9,
            0xbbfadcc9b9fc3e2d,
            0xfa735a401b8ceaa2,
            0x9e835548897a041e,
            0x128c1a779cb53df0,
            0x3f6d0e9196c9c284,
            0x3094e0399aba0aac,
            0x322b32776ad3c147,
            0xad8dac9c4bde6073,
            0x31bf475b0ca319e5,
            0x210857b3c5ee0e21,
            0x7d8cbaaab0152337,
            0x46177328ea71716c,
            0x46177328ea71716c,
            0x87c0afa9fe7f2a24,
            0x9529e77d362d2552,
            0x06d90c72a045dc75,
            0x10a332cf51375021,
            0xfc7669a908c3a648,
            0x1627396cb9bab2d6,
            0x6e88d259e43aa0b1,
            0x8016009905d12812,
            0xaaf55670e7cad8a5,
            0x0d116adc338f35f6,
            0x62a1834a92a69f04,
            0xc221dffcc23dfc3f,
            0x708c54169b957f44,
            0x14a57efd4b16b549,
            0xa31d37af2fc5e998,
            0xe789e697807df0df,
            0x3a98402b552696e6,
            0x52d96f1a63121da9,
            0x7e51459012c72056,
            0x8e92955d86e3de68,
            0xb8b363e3d19503fc,
            0x335d3915aacf4982,
            0x0a30e1c61381b49c,
            0x758ee2e22b330c2c,
            0x66656a17ea2a94ea,
            0x4a82cbce4073d94e,
        ],
    );
}

#[test]
fn a_restored_register_image_is_unchanged_word_for_word() {
    check(
        "restored abcd",
        &restored(WordOrder::Abcd),
        &[
            0xf8e9bf096cf5023e,
            0x2fab0f6831f3c7c8,
            0xf8e9bf096cf5023e,
            0x2fab0f6831f3c7c8,
            0x9ec8cd0a8026e266,
            0x3ad393150f623f5a,
        ],
    );
    check(
        "restored cdab",
        &restored(WordOrder::Cdab),
        &[
            0x0732546479abea26,
            0x4661e81b8204836c,
            0x0732546479abea26,
            0x4661e81b8204836c,
            0x94848d3e1fce6d42,
            0x556bc9606f6ce0a2,
        ],
    );
}
