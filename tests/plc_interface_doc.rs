//! `docs/plc-interface.md`, the document a PLC programmer codes against, against the code: every
//! address it documents is served, and every address the register map serves is documented.
//! The addresses are read from the document's tables, so a register added to the code without a
//! row (or a row without a register) fails here.

use std::collections::BTreeSet;
use std::ops::RangeInclusive;

use treadgauge::plc::map::{MapSettings, PlcMap, WordOrder};
use treadgauge::verdict::Recipe;

const DOC: &str = include_str!("../docs/plc-interface.md");

/// The input mirror's offset, as the contract's heading says ("holding registers at 1000 + n").
const MIRROR: u16 = 1000;
/// Addresses probed: past every documented range and the mirror.
const PROBED: RangeInclusive<u16> = 0..=2200;

/// The table rows under the heading that starts with `heading`, up to the next heading.
fn rows_under<'a>(heading: &str) -> Vec<Vec<&'a str>> {
    let start = DOC
        .lines()
        .position(|line| {
            line.starts_with('#') && line.trim_start_matches('#').trim().starts_with(heading)
        })
        .unwrap_or_else(|| panic!("docs/plc-interface.md has no heading {heading:?}"));
    DOC.lines()
        .skip(start + 1)
        .take_while(|line| !line.starts_with('#'))
        .filter(|line| line.starts_with('|') && !line.starts_with("|---"))
        .map(|line| line.trim_matches('|').split('|').map(str::trim).collect())
        .collect()
}

/// `"105–106"`, `"32"`, `"IR 32–39"`, `"HR 1000–1139"` → the addresses; `"IR ≥ 140"` → its first.
fn addresses(cell: &str) -> Option<RangeInclusive<u16>> {
    let numbers = cell
        .trim_start_matches("IR ")
        .trim_start_matches("HR ")
        .trim_start_matches("≥ ");
    let (first, last) = numbers.split_once('–').unwrap_or((numbers, numbers));
    let first = first.trim().parse().ok()?;
    let last = last.trim().parse().ok()?;
    Some(first..=last)
}

fn documented(heading: &str) -> BTreeSet<u16> {
    rows_under(heading)
        .iter()
        .filter_map(|row| addresses(row[0]))
        .flatten()
        .collect()
}

/// Part 2's addressing table: the rows whose behaviour matches `behaviour`, by register kind.
fn addressing(kind: &str, behaviour: &str) -> BTreeSet<u16> {
    rows_under("Reserved space and addressing")
        .iter()
        .filter(|row| row[0].starts_with(kind) && row[2].starts_with(behaviour))
        .filter_map(|row| addresses(row[0]))
        .flatten()
        .collect()
}

fn map() -> PlcMap {
    let settings = MapSettings {
        fifo_depth: 32,
        holding_read_only: false,
        plc_heartbeat_timeout_ms: 2000,
        word_order: WordOrder::Abcd,
        buffered: true,
        replay: true,
        version: [0, 1, 0],
    };
    PlcMap::new(settings, Some(Recipe::nominal(200.0, 150.0, 26.0)), 0)
}

fn input_registers() -> BTreeSet<u16> {
    let mut ir = documented("Result block");
    ir.extend(documented("Diagnostics"));
    ir.extend(documented("Extension: profile block"));
    ir
}

#[test]
fn the_document_holds_the_contract_tables_and_the_decisions() {
    let ir = input_registers();
    assert_eq!(
        ir.len(),
        140,
        "IR 0–39, 40–99 (map 1.2) and 100–139: {ir:?}"
    );
    let hr = documented("Holding registers");
    assert_eq!(hr.len(), 18, "HR 0–6 and 10–20: {hr:?}");
    assert!(addressing("IR", "reserved").contains(&35));
    assert!(addressing("HR", "reserved").contains(&8));
    for code in 0..=6 {
        assert!(
            rows_under("Error codes")
                .iter()
                .any(|row| row[0] == code.to_string()),
            "error code {code} is documented"
        );
    }
}

#[test]
fn every_input_register_served_is_documented_and_every_documented_one_is_served() {
    let map = map();
    let documented = input_registers();
    for address in PROBED {
        let served = map.read_input_registers(address, 1, 0).is_ok();
        assert_eq!(
            served,
            documented.contains(&address),
            "IR {address}: served {served}, documented {}",
            documented.contains(&address)
        );
    }
    let outside = addressing("IR", "outside the map");
    assert!(outside.contains(&140) && !outside.contains(&40) && !outside.contains(&99));
    assert!(
        outside
            .iter()
            .all(|a| map.read_input_registers(*a, 1, 0).is_err())
    );
}

#[test]
fn every_holding_register_served_is_documented_and_every_documented_one_is_served() {
    let map = map();
    let writable = documented("Holding registers");
    let reserved = addressing("HR", "reserved");
    let mirror: BTreeSet<u16> = input_registers().iter().map(|a| a + MIRROR).collect();
    assert_eq!(
        addressing("HR", "the input registers' mirror"),
        (MIRROR..=MIRROR + 139).collect(),
        "the mirror row spans the whole of IR 0–139"
    );
    for address in PROBED {
        let readable =
            writable.contains(&address) || reserved.contains(&address) || mirror.contains(&address);
        assert_eq!(
            map.read_holding_registers(address, 1, 0).is_ok(),
            readable,
            "FC03 at {address}"
        );
    }
}

#[test]
fn exactly_the_documented_holding_registers_take_writes() {
    let writable = documented("Holding registers");
    for address in PROBED {
        let mut map = map();
        // Writing back what is there is a valid value wherever a write is allowed at all.
        let value = map
            .read_holding_registers(address, 1, 0)
            .map(|v| v[0])
            .unwrap_or(0);
        let accepted = map.write_holding_registers(address, &[value], 0).is_ok();
        assert_eq!(accepted, writable.contains(&address), "FC06 at {address}");
    }
}
