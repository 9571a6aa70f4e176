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
