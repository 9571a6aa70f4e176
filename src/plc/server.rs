//! The Modbus TCP server (tokio-modbus) around the register map over the shared line state:
//! every request runs under the line's one lock, so it reads and writes one consistent
//! snapshot, and a write's answer waits (without the lock, on the blocking pool) until the
//! store has what it changed; the map's own scratch words ([`HoldingScratch`]) sit behind a second lock that is
//! only ever taken inside the line's, so it is never contended. tokio-modbus 0.17 has hazards
//! this module contains: its request decoder trusts some quantities and byte counts, so every
//! frame is checked first ([`super::request_guard`], through [`super::connection`]) and only
//! well-formed ones reach it; each connection runs in its own task, so a panic in one would still
//! cost that connection only (the daemon is never built with `panic = "abort"`); `serve()`
//! returns on any accept error and drops every client, so it is restarted at once (results wait
//! in the line state, so none is lost); and it has neither an idle timeout nor a connection
//! cap, which [`super::connection`] adds.

use std::future::{Future, ready};
use std::io;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tokio::net::{TcpListener, TcpStream};
use tokio_modbus::server::tcp::Server;
use tokio_modbus::{ExceptionCode, Request, Response, SlaveRequest};

use super::connection::Connections;
use super::map::{Exception, HoldingScratch, Registers, WordOrder};
use crate::line::SharedLine;
use crate::throttled_log::ThrottledLog;

/// Settings of the server.
#[derive(Debug, Clone)]
pub struct ServerSettings {
    /// Unit ids answered; empty answers any.
    pub unit_ids: Vec<u8>,
    /// Most simultaneous connections.
    pub max_connections: usize,
    /// A connection that sends no complete request for this long is closed.
    pub idle_timeout: Duration,
    /// Word order of 32/64-bit values.
    pub word_order: WordOrder,
}

/// One connection's service.
struct PlcService {
    shared: SharedLine,
    /// The map's scratch, shared by every connection; locked only inside the line's lock.
    scratch: Arc<Mutex<HoldingScratch>>,
    word_order: WordOrder,
    /// Allowed unit ids (empty: any).
    unit_ids: Arc<Vec<u8>>,
}

fn exception(e: Exception) -> ExceptionCode {
    match e {
        Exception::IllegalFunction => ExceptionCode::IllegalFunction,
        Exception::IllegalAddress => ExceptionCode::IllegalDataAddress,
        Exception::IllegalValue => ExceptionCode::IllegalDataValue,
    }
}

impl tokio_modbus::server::Service for PlcService {
    type Request = SlaveRequest<'static>;
    type Response = Response;
    type Exception = ExceptionCode;
    type Future = Pin<Box<dyn Future<Output = Result<Response, ExceptionCode>> + Send>>;

    fn call(&self, req: Self::Request) -> Self::Future {
        if !self.unit_ids.is_empty() && !self.unit_ids.contains(&req.slave) {
            return Box::pin(ready(Err(ExceptionCode::GatewayTargetDevice)));
        }
        let now = self.shared.now_ms();
        let (result, durable) = self.shared.with_deferred(|line| {
            let mut scratch = self
                .scratch
                .lock()
                .unwrap_or_else(|poisoned| poisoned.into_inner());
            let mut map = Registers {
                line,
                scratch: &mut scratch,
                word_order: self.word_order,
            };
            serve_request(&mut map, req.request, now)
        });
        let result = result.map_err(exception);
        match durable {
            None => Box::pin(ready(result)),
            // A write's answer goes out once what it changed is durable; the fsync is waited
            // for on the blocking pool, so this runtime's workers go on serving reads.
            Some(durable) => Box::pin(async move {
                let _ = tokio::task::spawn_blocking(move || durable.wait()).await;
                result
            }),
        }
    }
}

/// One request on the map.
fn serve_request(
    map: &mut Registers<'_>,
    request: Request<'static>,
    now: u64,
) -> Result<Response, Exception> {
    match request {
        Request::ReadInputRegisters(addr, qty) => map
            .read_input_registers(addr, qty, now)
            .map(Response::ReadInputRegisters),
        Request::ReadHoldingRegisters(addr, qty) => map
            .read_holding_registers(addr, qty, now)
            .map(Response::ReadHoldingRegisters),
        Request::WriteSingleRegister(addr, value) => map
            .write_holding_registers(addr, &[value], now)
            .map(|()| Response::WriteSingleRegister(addr, value)),
        Request::WriteMultipleRegisters(addr, values) => map
            .write_holding_registers(addr, &values, now)
            .map(|()| Response::WriteMultipleRegisters(addr, values.len() as u16)),
        Request::ReadWriteMultipleRegisters(read_addr, qty, write_addr, values) => {
            // Checked before anything is written, so a bad read leaves the registers alone.
            map.read_holding_registers(read_addr, qty, now)?;
            map.write_holding_registers(write_addr, &values, now)?;
            map.read_holding_registers(read_addr, qty, now)
                .map(Response::ReadWriteMultipleRegisters)
        }
        _ => Err(Exception::IllegalFunction),
    }
}

/// Serves the line's register map on `listener` until `shutdown` resolves, restarting
/// tokio-modbus's accept loop whenever it gives up.
pub async fn serve(
    listener: TcpListener,
    shared: SharedLine,
    settings: ServerSettings,
    shutdown: impl std::future::Future<Output = ()>,
) {
    let server = Server::new(listener);
    let connections = Connections::new(
        settings.max_connections,
        settings.idle_timeout,
        settings.unit_ids.clone(),
    );
    let unit_ids = Arc::new(settings.unit_ids);
    let scratch = Arc::new(Mutex::new(HoldingScratch::default()));
    let on_connected = |stream: TcpStream, peer: SocketAddr| {
        let admitted = connections.admit(stream, peer).map(|stream| {
            let service = PlcService {
                shared: shared.clone(),
                scratch: scratch.clone(),
                word_order: settings.word_order,
                unit_ids: unit_ids.clone(),
            };
            (service, stream)
        });
        ready(Ok(admitted))
    };
    // The stream logs why it ended, per peer and rate-limited; this error has no peer to name.
    let on_error = |err: io::Error| tracing::debug!(error = %err, "Modbus connection ended");
    tokio::pin!(shutdown);
    let mut failed = ThrottledLog::new(
        "Modbus accept failed; restarting the server",
        ACCEPT_LOG_EVERY,
    );
    let mut backoff = Duration::ZERO;
    loop {
        let started = Instant::now();
        tokio::select! {
            result = server.serve(&on_connected, on_error) => {
                if let Err(err) = result {
                    failed.count(Some(&err as &dyn std::fmt::Display));
                    // A server that served a while had a passing failure; one that fails at
                    // once (descriptors exhausted) waits longer each time, up to a second, so
                    // that it neither spins nor stays away for long once they come back.
                    backoff = if started.elapsed() > MAX_ACCEPT_BACKOFF {
                        MIN_ACCEPT_BACKOFF
                    } else {
                        (backoff * 2).clamp(MIN_ACCEPT_BACKOFF, MAX_ACCEPT_BACKOFF)
                    };
                    tokio::select! {
                        () = tokio::time::sleep(backoff) => {}
                        () = &mut shutdown => break,
                    }
                }
            }
            () = &mut shutdown => break,
        }
    }
}

/// First pause after tokio-modbus's accept loop gave up.
const MIN_ACCEPT_BACKOFF: Duration = Duration::from_millis(10);
/// Longest pause: the PLC's reconnect must not wait long once the trouble has passed.
const MAX_ACCEPT_BACKOFF: Duration = Duration::from_secs(1);
/// Failed accepts are logged at most this often, with the count since the last line.
const ACCEPT_LOG_EVERY: Duration = Duration::from_secs(10);

#[cfg(test)]
mod tests {
    use tokio_modbus::client::{Context, Reader, Writer};

    use super::*;
    use crate::line::{Line, PieceReport};
    use crate::measurand::{Measurand, PerMeasurand};
    use crate::plc::map::MapSettings;
    use crate::verdict::{MeasurandVerdict, Recipe};

    /// A server on a loopback port over a fresh line with recipe 1, in `order`.
    async fn start(order: WordOrder) -> (SocketAddr, SharedLine, tokio::task::JoinHandle<()>) {
        let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind");
        let addr = listener.local_addr().expect("address");
        let (shared, task) = serve_on(listener, order);
        (addr, shared, task)
    }

    /// The server on `listener` (cap 4, idle timeout 30 s) over a fresh line with recipe 1.
    fn serve_on(
        listener: TcpListener,
        order: WordOrder,
    ) -> (SharedLine, tokio::task::JoinHandle<()>) {
        let settings = MapSettings {
            fifo_depth: 8,
            holding_read_only: false,
            plc_heartbeat_timeout_ms: 2000,
            word_order: order,
            buffered: true,
            replay: true,
            version: [0, 1, 0],
        };
        let line = Line::new(settings.line(), Some(Recipe::nominal(150.0, 37.0, 26.0)), 0);
        let shared = SharedLine {
            line: Arc::new(Mutex::new(line)),
            epoch: Instant::now(),
            journal: None,
        };
        let server = ServerSettings {
            unit_ids: Vec::new(),
            max_connections: 4,
            idle_timeout: Duration::from_secs(30),
            word_order: order,
        };
        let task = tokio::spawn(serve(
            listener,
            shared.clone(),
            server,
            std::future::pending(),
        ));
        (shared, task)
    }

    fn report(length_um: i32) -> PieceReport {
        let dim = |v: i32| MeasurandVerdict {
            value_um: Some(v),
            deviation_um: Some(0),
            deviation_cpct: Some(0),
            grade: 1,
            pass: true,
            too_small: false,
            too_large: false,
        };
        PieceReport {
            pass: true,
            valid: true,
            measurands: PerMeasurand::from_array([dim(length_um), dim(37_000), dim(26_000)]),
            overall_grade: 1,
            quality: 900,
            quality_flags: 0,
            recipe_id: 7,
            timestamp_us: 0x0102_0304_0506_0708,
            frame_id: 0x0009_000a,
            latency_ms: 12,
            profile: None,
        }
    }

    /// HR 10–20: recipe `id`, nominals in µm written in `order`, grades 1, 2, 3, `apply`.
    fn recipe_block(id: u16, nominal_um: [u32; 3], order: WordOrder, apply: u16) -> Vec<u16> {
        let mut block = vec![id];
        for um in nominal_um {
            block.extend(order.u32_words(um));
        }
        block.extend([1, 2, 3, apply]);
        block
    }

    async fn read_ir(plc: &mut Context, at: u16, count: u16) -> Vec<u16> {
        plc.read_input_registers(at, count)
            .await
            .expect("io")
            .expect("read")
    }

    /// IR 20–25 as the PLC decodes them in `order`.
    async fn active_nominals(plc: &mut Context, order: WordOrder) -> [i32; 3] {
        let w = read_ir(plc, 20, 6).await;
        [0, 2, 4].map(|k| order.u32_from([w[k], w[k + 1]]) as i32)
    }

    /// Over Modbus TCP, in both word orders and both directions: the tag and a recipe written in
    /// the line's order are taken as written and read back the same in IR 20–28, HR 5–6 and the
    /// result block; every wide result value decodes in that order.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn wide_values_follow_the_word_order_both_ways_over_modbus() {
        for order in [WordOrder::Abcd, WordOrder::Cdab] {
            let (addr, shared, task) = start(order).await;
            let mut plc = tokio_modbus::client::tcp::connect(addr)
                .await
                .expect("connect");
            plc.write_multiple_registers(5, &order.u32_words(0x0001_0002))
                .await
                .expect("io")
                .expect("tag");
            let block = recipe_block(7, [160_000, 40_000, 10_000], order, 1);
            plc.write_multiple_registers(10, &block)
                .await
                .expect("io")
                .expect("recipe");
            assert_eq!(
                read_ir(&mut plc, 4, 3).await,
                [7, 0, 1],
                "{order:?}: applied"
            );
            assert_eq!(
                active_nominals(&mut plc, order).await,
                [160_000, 40_000, 10_000],
                "{order:?}"
            );
            assert_eq!(read_ir(&mut plc, 26, 3).await, [1, 2, 3]);
            let hr = plc
                .read_holding_registers(5, 2)
                .await
                .expect("io")
                .expect("read");
            assert_eq!(
                hr,
                order.u32_words(0x0001_0002),
                "{order:?}: HR 5-6 as written"
            );
            let readback = plc
                .read_holding_registers(10, 11)
                .await
                .expect("io")
                .expect("read");
            assert_eq!(readback, block, "{order:?}: HR 10-20 as written");
            shared.line.lock().expect("line").publish(report(150_100));
            let r = read_ir(&mut plc, 100, 40).await;
            let u32_at = |k: usize| order.u32_from([r[k], r[k + 1]]);
            assert_eq!(u32_at(5), 1, "{order:?}: piece_no");
            assert_eq!(u32_at(12) as i32, 150_100, "{order:?}: length_um");
            assert_eq!(u32_at(30), 0x0001_0002, "{order:?}: piece_tag");
            assert_eq!(&r[32..36], &order.u64_words(0x0102_0304_0506_0708));
            let timestamp = match order {
                WordOrder::Abcd => [r[32], r[33], r[34], r[35]],
                WordOrder::Cdab => [r[35], r[34], r[33], r[32]],
            };
            assert_eq!(
                timestamp.iter().fold(0u64, |v, w| v << 16 | u64::from(*w)),
                0x0102_0304_0506_0708,
                "{order:?}: timestamp_us, IR 132 the lowest word under cdab"
            );
            assert_eq!(u32_at(36), 0x0009_000a, "{order:?}: frame_id");
            let active = shared.line.lock().expect("line").active_recipe().cloned();
            let nominal = active.map(|r| r.spec(Measurand::Length).nominal_mm);
            assert_eq!(nominal, Some(160.0), "{order:?}");
            task.abort();
        }
    }

    /// A recipe written high word first to a cdab line is read as cdab, never quietly as some
    /// other recipe: where the swapped words still make positive lengths it is applied with
    /// exactly those lengths, which IR 20–25 show; where they do not, it is rejected.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_high_word_first_recipe_on_a_cdab_line_is_taken_as_cdab() {
        let (addr, shared, task) = start(WordOrder::Cdab).await;
        let mut plc = tokio_modbus::client::tcp::connect(addr)
            .await
            .expect("connect");
        // 160 000 = 0x0002_7100 → 0x7100_0002; 65 538 = 0x0001_0002 → 0x0002_0001;
        // 10 000 = 0x0000_2710 → 0x2710_0000: all positive and below the 2 000 m bound.
        let block = recipe_block(7, [160_000, 65_538, 10_000], WordOrder::Abcd, 1);
        plc.write_multiple_registers(10, &block)
            .await
            .expect("io")
            .expect("recipe");
        assert_eq!(read_ir(&mut plc, 4, 3).await, [7, 0, 1]);
        let taken = [0x7100_0002, 0x0002_0001, 0x2710_0000];
        assert_eq!(active_nominals(&mut plc, WordOrder::Cdab).await, taken);
        assert_eq!(
            active_nominals(&mut plc, WordOrder::Abcd).await,
            [160_000, 65_538, 10_000],
            "the same words as written, so a PLC reading back sees its mistake"
        );
        let active = shared.line.lock().expect("line").active_recipe().cloned();
        let nominal = active.map(|r| r.spec(Measurand::Width).nominal_mm);
        assert_eq!(nominal, Some(131.073));
        // 40 000 = 0x0000_9c40 → 0x9c40_0000, negative: the block is rejected, 7 stays.
        let block = recipe_block(8, [160_000, 40_000, 10_000], WordOrder::Abcd, 2);
        plc.write_multiple_registers(10, &block)
            .await
            .expect("io")
            .expect("write");
        assert_eq!(read_ir(&mut plc, 4, 3).await, [7, 2, 2]);
        assert_eq!(active_nominals(&mut plc, WordOrder::Cdab).await, taken);
        task.abort();
    }

    /// A PLC that connects and reads IR 100–139 once: whether it was answered within 300 ms.
    async fn served_once(addr: SocketAddr) -> bool {
        let bound = Duration::from_millis(300);
        let Ok(Ok(mut plc)) =
            tokio::time::timeout(bound, tokio_modbus::client::tcp::connect(addr)).await
        else {
            return false;
        };
        matches!(
            tokio::time::timeout(bound, plc.read_input_registers(100, 40)).await,
            Ok(Ok(Ok(_)))
        )
    }

    /// After a stop (SIGSTOP, a debugger, a VM paused) the kernel's listen backlog holds the
    /// connections made meanwhile; on resume they are accepted in one burst and fill the cap.
    /// Here 4 + 12 connections that never send a byte are queued before the server accepts,
    /// then a PLC's. A PLC that retries every 100 ms must be served within 2 s (before: every
    /// retry was refused until the silent ones had been idle for the eviction grace, 5 s), and
    /// a PLC that polls is never closed for silent newcomers, however many come.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_burst_of_silent_connections_at_the_cap_does_not_lock_the_plc_out() {
        let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind");
        let addr = listener.local_addr().expect("address");
        let mut silent = Vec::new();
        for _ in 0..16 {
            silent.push(
                TcpStream::connect(addr)
                    .await
                    .expect("queued in the backlog"),
            );
        }
        let queued_plc = tokio::spawn(served_once(addr));
        tokio::time::sleep(Duration::from_millis(50)).await;
        let resumed = Instant::now();
        let (_shared, task) = serve_on(listener, WordOrder::Abcd);
        let mut served = queued_plc.await.expect("task");
        let bound = Duration::from_secs(2);
        while !served && resumed.elapsed() < bound + Duration::from_secs(1) {
            tokio::time::sleep(Duration::from_millis(100)).await;
            served = served_once(addr).await;
        }
        let took = resumed.elapsed();
        assert!(
            served && took <= bound,
            "PLC served: {served}, after {took:?} (bound {bound:?})"
        );

        // A PLC polling every 20 ms while three waves of 8 silent connections come, 600 ms
        // apart (past the grace, so they close each other): every read is answered on the
        // one connection.
        let mut plc = tokio_modbus::client::tcp::connect(addr)
            .await
            .expect("connect");
        let (mut reads, mut failed) = (0, 0);
        for wave in 0..3 {
            for _ in 0..8 {
                silent.push(TcpStream::connect(addr).await.expect("connect"));
            }
            let until = Instant::now() + Duration::from_millis(600);
            while Instant::now() < until {
                let read = tokio::time::timeout(
                    Duration::from_millis(300),
                    plc.read_input_registers(100, 40),
                )
                .await;
                if matches!(read, Ok(Ok(Ok(_)))) {
                    reads += 1;
                } else {
                    failed += 1;
                }
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
            assert_eq!(failed, 0, "wave {wave}: {reads} reads answered");
        }
        assert!(reads > 30, "{reads} reads");
        task.abort();
    }
}
