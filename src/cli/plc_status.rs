//! `treadgauge plc-status`: reads a running daemon's diagnostics and result block over Modbus
//! TCP, as the PLC would, and prints them in words (or as JSON), once or refreshing.

use std::net::SocketAddr;
use std::time::Duration;

use anyhow::Context as _;
use tokio_modbus::client::{Context, Reader as _};
use tokio_modbus::prelude::Slave;

use crate::plc::map::WordOrder;
use crate::plc::readout::{self, MeasurandReadout, Readout};
use crate::plc::registers::ir;

/// Options of `treadgauge plc-status`.
#[derive(Debug, Clone, clap::Args)]
pub struct PlcStatusArgs {
    /// The daemon's Modbus TCP address, e.g. 127.0.0.1:5020 or gauge-3:502.
    #[arg(value_name = "HOST:PORT")]
    pub address: String,
    /// Modbus unit id to address.
    #[arg(long, default_value_t = 1)]
    pub unit: u8,
    /// Word order of 32/64-bit values, as the daemon's `plc.word_order`.
    #[arg(long, value_parser = ["abcd", "cdab"], default_value = "abcd")]
    pub word_order: String,
    /// Print one JSON object (`{"diagnostics": …, "result": …}`) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Read again every `--interval` until interrupted.
    #[arg(long)]
    pub watch: bool,
    /// Seconds between reads with `--watch`.
    #[arg(long, default_value_t = 1.0, value_parser = interval_seconds)]
    pub interval: f64,
}

/// A refresh interval: 0.05 s to an hour (faster would only load the PLC's server).
fn interval_seconds(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(s) if (0.05..=3600.0).contains(&s) => Ok(s),
        _ => Err("must be a number of seconds from 0.05 to 3600".to_owned()),
    }
}

/// How long connecting and each read may take.
const TIMEOUT: Duration = Duration::from_secs(3);

/// Reads and prints until done.
pub fn run(args: &PlcStatusArgs) -> anyhow::Result<()> {
    let order = if args.word_order == "cdab" {
        WordOrder::Cdab
    } else {
        WordOrder::Abcd
    };
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let peer = resolve(&args.address).await?;
        let mut ctx = connect(peer, args.unit).await?;
        loop {
            let readout = read(&mut ctx, order)
                .await
                .with_context(|| format!("reading {peer}"))?;
            if args.json {
                println!("{}", serde_json::to_string(&readout)?);
            } else {
                print!("{}", describe(&readout, peer, args.unit));
            }
            if !args.watch {
                return Ok(());
            }
            tokio::select! {
                _ = tokio::time::sleep(Duration::from_secs_f64(args.interval)) => {}
                _ = tokio::signal::ctrl_c() => return Ok(()),
            }
            if !args.json {
                println!();
            }
        }
    })
}

async fn resolve(address: &str) -> anyhow::Result<SocketAddr> {
    tokio::net::lookup_host(address)
        .await
        .with_context(|| format!("{address}: not a HOST:PORT that resolves"))?
        .next()
        .with_context(|| format!("{address}: resolves to no address"))
}

async fn connect(peer: SocketAddr, unit: u8) -> anyhow::Result<Context> {
    tokio::time::timeout(
        TIMEOUT,
        tokio_modbus::client::tcp::connect_slave(peer, Slave(unit)),
    )
    .await
    .map_err(|_| anyhow::anyhow!("{peer}: no answer within {} s", TIMEOUT.as_secs()))?
    .with_context(|| format!("cannot connect to {peer}"))
}

async fn read_block(ctx: &mut Context, block: std::ops::Range<usize>) -> anyhow::Result<Vec<u16>> {
    let (start, count) = (block.start as u16, block.len() as u16);
    let answer = tokio::time::timeout(TIMEOUT, ctx.read_input_registers(start, count))
        .await
        .map_err(|_| anyhow::anyhow!("IR {start}: no answer within {} s", TIMEOUT.as_secs()))?
        .with_context(|| format!("IR {start}–{}", block.end - 1))?;
    answer.map_err(|exception| anyhow::anyhow!("IR {start}: exception {exception}"))
}

async fn read(ctx: &mut Context, order: WordOrder) -> anyhow::Result<Readout> {
    let diagnostics = read_block(ctx, ir::DIAGNOSTICS).await?;
    let result = read_block(ctx, ir::RESULT_BLOCK).await?;
    Ok(Readout {
        diagnostics: readout::diagnostics(&diagnostics, order)?,
        result: readout::result_block(&result, order)?,
    })
}

fn mm(value: Option<f64>) -> String {
    value.map_or_else(|| "invalid".to_owned(), |v| format!("{v:.3}"))
}

fn signed_mm(value: Option<f64>) -> String {
    value.map_or_else(|| "invalid".to_owned(), |v| format!("{v:+.3}"))
}

fn dimension_line(name: &str, d: &MeasurandReadout) -> String {
    let percent = d
        .deviation_percent
        .map_or_else(|| "invalid".to_owned(), |p| format!("{p:+.2} %"));
    format!(
        "  {name:<9} {:>9} mm  ({} mm, {percent}, grade {})\n",
        mm(d.mm),
        signed_mm(d.deviation_mm),
        d.grade
    )
}

fn names(list: &[String]) -> String {
    if list.is_empty() {
        "none".to_owned()
    } else {
        list.join(", ")
    }
}

/// The readout in words, one block per paragraph.
fn describe(r: &Readout, peer: SocketAddr, unit: u8) -> String {
    let d = &r.diagnostics;
    let b = &r.result;
    let nominals = d.nominal_mm.map(mm);
    let grades = d.required_grades.map(|g| g.to_string());
    let mut text = format!(
        "treadgauge {} at {peer} (unit {unit}), map version {}, up {} s\n\
         device {}, camera {} at {:.1} fps, error {} ({})\n\
         status: {}\n\
         recipe {} ({}): {} mm, required grades {}\n\
         pieces {} (failed {}), results dropped {}, frames dropped {}, heartbeat {}, PLC heartbeat echo {}\n",
        d.software_version,
        d.map_version,
        d.uptime_s,
        d.device_state.name,
        d.camera_state.name,
        d.camera_fps,
        b.error.code,
        b.error.name,
        names(&b.status),
        d.active_recipe_id,
        d.recipe_status.name,
        nominals.join(" × "),
        grades.join("/"),
        d.pieces_total,
        d.pieces_failed,
        d.results_dropped,
        d.frames_dropped,
        b.heartbeat,
        d.plc_heartbeat_echo,
    );
    if !d.diagnostic_flags.is_empty() {
        text.push_str(&format!("diagnostics: {}\n", names(&d.diagnostic_flags)));
    }
    if b.result_seq == 0 {
        text.push_str("no result published yet\n");
        return text;
    }
    let torn = if b.result_seq == b.result_seq_tail {
        ""
    } else {
        " (torn read: tail differs)"
    };
    text.push_str(&format!(
        "result seq {}{torn}, piece {}, tag {}, {} buffered, last acknowledged {}\n\
         \x20 verdict: {} (overall grade {})\n",
        b.result_seq,
        b.piece_no,
        b.piece_tag,
        b.results_buffered,
        d.result_ack_echo,
        names(&b.verdict),
        b.overall_grade,
    ));
    for (m, readout) in b.measurands.iter() {
        text.push_str(&dimension_line(m.name(), readout));
    }
    let time = jiff::Timestamp::from_microsecond(b.timestamp_us as i64)
        .map_or_else(|_| format!("{} µs", b.timestamp_us), |t| t.to_string());
    text.push_str(&format!(
        "  quality {} ‰, flags {}; recipe {}; frame {} at {time}; latency {} ms\n",
        b.quality_permille,
        names(&b.quality_flags),
        b.recipe_id,
        b.frame_id,
        b.latency_ms,
    ));
    text
}
