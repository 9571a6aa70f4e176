//! The Modbus server against hostile clients, on loopback: the frame that panicked inside
//! tokio-modbus, clients that send a byte at a time (against the idle timeout and the connection
//! cap), the log's rate limit per peer, and bounded property runs of random and mutated request
//! frames through the real server and straight through the register map. A panic hook counts
//! every panic in the process, caught or not: each test ends with none.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Duration;

use proptest::prelude::*;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};

use treadgauge::line::{Line, PieceReport, SharedLine};
use treadgauge::plc::map::{Exception, MapSettings, PlcMap, WordOrder};
use treadgauge::plc::server::{ServerSettings, serve};
use treadgauge::verdict::Recipe;

/// Panics anywhere in this test binary since it started.
fn panics() -> usize {
    static COUNT: OnceLock<Arc<AtomicUsize>> = OnceLock::new();
    COUNT
        .get_or_init(|| {
            let count = Arc::new(AtomicUsize::new(0));
            let seen = count.clone();
            let default = std::panic::take_hook();
            std::panic::set_hook(Box::new(move |info| {
                seen.fetch_add(1, Ordering::SeqCst);
                default(info);
            }));
            count
        })
        .load(Ordering::SeqCst)
}

fn map_settings() -> MapSettings {
    MapSettings {
        fifo_depth: 4,
        holding_read_only: false,
        plc_heartbeat_timeout_ms: 2000,
        word_order: WordOrder::Abcd,
        buffered: true,
        replay: true,
        version: [0, 1, 0],
    }
}

fn shared_line() -> SharedLine {
    let line = Line::new(
        map_settings().line(),
        Some(Recipe::nominal(150.0, 37.0, 26.0)),
        0,
    );
    SharedLine {
        line: Arc::new(Mutex::new(line)),
        epoch: std::time::Instant::now(),
        journal: None,
    }
}

/// Starts the server on a loopback port; it runs until the runtime ends.
async fn start_server(max_connections: usize, idle_timeout: Duration) -> SocketAddr {
    panics();
    let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind");
    let addr = listener.local_addr().expect("addr");
    let settings = ServerSettings {
        unit_ids: Vec::new(),
        max_connections,
        idle_timeout,
        word_order: WordOrder::Abcd,
    };
    tokio::spawn(serve(
        listener,
        shared_line(),
        settings,
        std::future::pending(),
    ));
    addr
}

fn mbap(tid: u16, pdu: &[u8]) -> Vec<u8> {
    let mut frame = tid.to_be_bytes().to_vec();
    frame.extend_from_slice(&[0, 0]);
    frame.extend_from_slice(&((pdu.len() + 1) as u16).to_be_bytes());
    frame.push(1);
    frame.extend_from_slice(pdu);
    frame
}

const READ_IR0: [u8; 5] = [0x04, 0, 0, 0, 1];

/// Sends `frame` and reads one answer (empty when the server closed instead).
async fn exchange(stream: &mut TcpStream, frame: &[u8]) -> Vec<u8> {
    stream.write_all(frame).await.expect("write");
    let mut reply = [0u8; 300];
    let n = tokio::time::timeout(Duration::from_secs(3), stream.read(&mut reply))
        .await
        .expect("an answer or a close in time")
        .unwrap_or(0);
    reply[..n].to_vec()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn fc15_with_more_coils_than_bytes_is_answered_and_the_connection_lives_on() {
    let addr = start_server(4, Duration::from_secs(10)).await;
    let mut stream = TcpStream::connect(addr).await.expect("connect");
    // Quantity 256 coils in a byte count of 1: tokio-modbus 0.17 indexed past its data here.
    let reply = exchange(&mut stream, &mbap(7, &[0x0F, 0, 0, 0x01, 0x00, 0x01, 0xFF])).await;
    assert_eq!(reply, [0, 7, 0, 0, 0, 3, 1, 0x8F, 0x01], "exception 01");
    let reply = exchange(&mut stream, &mbap(8, &READ_IR0)).await;
    assert_eq!(
        reply,
        [0, 8, 0, 0, 0, 5, 1, 0x04, 2, 0x01, 0x02],
        "same connection"
    );
    // FC16 with quantity 0x8000 and byte count 0 (0x8000 × 2 overflows a u16).
    let reply = exchange(&mut stream, &mbap(9, &[0x10, 0, 0, 0x80, 0x00, 0x00])).await;
    assert_eq!(reply, [0, 9, 0, 0, 0, 3, 1, 0x90, 0x03], "exception 03");
    assert_eq!(panics(), 0, "no panic, caught or not");
}

/// The longest request there is (FC16, 123 registers): 260 bytes, so a byte at a time takes
/// longer than any test to complete it.
fn long_request() -> Vec<u8> {
    let mut pdu = vec![0x10, 0, 0, 0, 123, 246];
    pdu.resize(253, 0);
    mbap(1, &pdu)
}

/// Writes one byte of [`long_request`] every `every`, until the peer closes.
fn dribble(mut stream: TcpStream, every: Duration) -> tokio::task::JoinHandle<TcpStream> {
    tokio::spawn(async move {
        for byte in long_request() {
            if stream.write_all(&[byte]).await.is_err() {
                break;
            }
            tokio::time::sleep(every).await;
        }
        stream
    })
}

/// Whether the server closes `stream` within `within`.
async fn closed_within(stream: &mut TcpStream, within: Duration) -> bool {
    let mut buf = [0u8; 64];
    matches!(
        tokio::time::timeout(within, stream.read(&mut buf)).await,
        Ok(Ok(0) | Err(_))
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_byte_at_a_time_does_not_outlast_the_idle_timeout() {
    let addr = start_server(4, Duration::from_secs(1)).await;
    let mut stream = TcpStream::connect(addr).await.expect("connect");
    let reply = exchange(&mut stream, &mbap(1, &READ_IR0)).await;
    assert_eq!(reply.len(), 11, "served");
    let (reader, writer) = stream.into_split();
    let writer = tokio::spawn(async move {
        let mut writer = writer;
        for byte in long_request() {
            if writer.write_all(&[byte]).await.is_err() {
                break;
            }
            tokio::time::sleep(Duration::from_millis(250)).await;
        }
    });
    let mut reader = reader;
    let mut buf = [0u8; 64];
    // Closed about a second after the last complete request, bytes or not; before the fix
    // every byte restarted the timeout and the connection stayed open.
    let read = tokio::time::timeout(Duration::from_secs(4), reader.read(&mut buf)).await;
    assert!(matches!(read, Ok(Ok(0) | Err(_))), "closed: {read:?}");
    writer.abort();
    assert_eq!(panics(), 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn slow_clients_at_the_cap_do_not_keep_the_plc_out() {
    // Two slots, 4 s idle timeout: a connection idle for 1 s may be closed for a newcomer.
    let addr = start_server(2, Duration::from_secs(4)).await;
    let mut slow = Vec::new();
    for _ in 0..2 {
        let stream = TcpStream::connect(addr).await.expect("connect");
        slow.push(dribble(stream, Duration::from_millis(200)));
    }
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let mut plc = TcpStream::connect(addr).await.expect("connect");
    let reply = exchange(&mut plc, &mbap(3, &READ_IR0)).await;
    assert_eq!(reply.len(), 11, "the PLC is served, not refused: {reply:?}");
    // A second newcomer takes the other slow client's place; the PLC, active, keeps its own.
    tokio::time::sleep(Duration::from_millis(100)).await;
    let mut hmi = TcpStream::connect(addr).await.expect("connect");
    assert_eq!(exchange(&mut hmi, &mbap(4, &READ_IR0)).await.len(), 11);
    assert_eq!(exchange(&mut plc, &mbap(5, &READ_IR0)).await.len(), 11);
    for handle in slow {
        let mut stream = tokio::time::timeout(Duration::from_secs(5), handle)
            .await
            .expect("the slow clients are closed")
            .expect("join");
        assert!(closed_within(&mut stream, Duration::from_secs(1)).await);
    }
    assert_eq!(panics(), 0);
}

/// Log lines written while the guard lives, on this thread (a current-thread runtime keeps
/// the server's tasks on it).
fn capture_log() -> (Arc<Mutex<Vec<u8>>>, tracing::subscriber::DefaultGuard) {
    let buffer = Arc::new(Mutex::new(Vec::new()));
    let sink = buffer.clone();
    let subscriber = tracing_subscriber::fmt()
        .with_ansi(false)
        .with_max_level(tracing::Level::INFO)
        .with_writer(move || LogSink(sink.clone()))
        .finish();
    (buffer, tracing::subscriber::set_default(subscriber))
}

struct LogSink(Arc<Mutex<Vec<u8>>>);

impl std::io::Write for LogSink {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[tokio::test]
async fn refusals_closes_and_malformed_frames_are_logged_once_per_peer() {
    let (log, _guard) = capture_log();
    // One slot, held by an active client (inside the 2 s grace, so newcomers are refused).
    let addr = start_server(1, Duration::from_secs(8)).await;
    let mut holder = TcpStream::connect(addr).await.expect("connect");
    assert_eq!(exchange(&mut holder, &mbap(1, &READ_IR0)).await.len(), 11);
    for _ in 0..20 {
        let mut refused = TcpStream::connect(addr).await.expect("connect");
        let _ = refused.write_all(&mbap(1, &READ_IR0)).await;
        assert!(closed_within(&mut refused, Duration::from_secs(3)).await);
    }
    // Twenty malformed requests on the open connection, each answered 03.
    for tid in 0..20 {
        let reply = exchange(&mut holder, &mbap(tid, &[0x10, 0, 0, 0, 2, 4, 0, 1])).await;
        assert_eq!(reply[7..], [0x90, 0x03]);
    }
    // Twenty connections that break the framing (protocol id 1), each closed by the server.
    drop(holder);
    tokio::time::sleep(Duration::from_millis(100)).await;
    for _ in 0..20 {
        let mut stream = TcpStream::connect(addr).await.expect("connect");
        let mut frame = mbap(1, &READ_IR0);
        frame[3] = 1;
        assert!(exchange(&mut stream, &frame).await.is_empty(), "closed");
        tokio::task::yield_now().await;
    }
    tokio::time::sleep(Duration::from_millis(200)).await;
    let text = String::from_utf8_lossy(&log.lock().expect("log")).to_string();
    let lines = |what: &str| text.lines().filter(|l| l.contains(what)).count();
    assert_eq!(lines("Modbus connection refused"), 1, "{text}");
    assert_eq!(lines("Modbus request malformed"), 1, "{text}");
    assert_eq!(lines("Modbus connection closed"), 1, "{text}");
    assert!(text.contains("held_back=0"), "{text}");
    assert_eq!(panics(), 0);
}

/// A well-formed request of a function the server knows or refuses.
fn valid_request() -> impl Strategy<Value = Vec<u8>> {
    let address = prop_oneof![0u16..40, 100u16..140, 990u16..1140, any::<u16>()];
    let read = (
        prop_oneof![Just(3u8), Just(4u8)],
        address.clone(),
        1u16..=125,
    )
        .prop_map(|(fc, a, q)| {
            [vec![fc], a.to_be_bytes().to_vec(), q.to_be_bytes().to_vec()].concat()
        });
    let write = (
        address.clone(),
        prop::collection::vec(any::<u16>(), 1..=123),
    )
        .prop_map(|(a, v)| {
            let mut pdu = vec![0x10];
            pdu.extend_from_slice(&a.to_be_bytes());
            pdu.extend_from_slice(&(v.len() as u16).to_be_bytes());
            pdu.push((2 * v.len()) as u8);
            v.iter()
                .for_each(|w| pdu.extend_from_slice(&w.to_be_bytes()));
            pdu
        });
    let single = (address.clone(), any::<u16>()).prop_map(|(a, v)| {
        [
            vec![0x06],
            a.to_be_bytes().to_vec(),
            v.to_be_bytes().to_vec(),
        ]
        .concat()
    });
    let coils = (
        address,
        any::<u16>(),
        prop::collection::vec(any::<u8>(), 0..8),
    )
        .prop_map(|(a, q, bytes)| {
            let mut pdu = vec![0x0F];
            pdu.extend_from_slice(&a.to_be_bytes());
            pdu.extend_from_slice(&q.to_be_bytes());
            pdu.push(bytes.len() as u8);
            pdu.extend_from_slice(&bytes);
            pdu
        });
    (any::<u16>(), prop_oneof![read, write, single, coils]).prop_map(|(tid, pdu)| mbap(tid, &pdu))
}

/// A change to a frame's bytes.
#[derive(Debug, Clone)]
enum Mutation {
    Set(usize, u8),
    Truncate(usize),
    Append(Vec<u8>),
}

fn mutated_request() -> impl Strategy<Value = Vec<u8>> {
    let mutation = prop_oneof![
        (0usize..300, any::<u8>()).prop_map(|(at, b)| Mutation::Set(at, b)),
        (0usize..300).prop_map(Mutation::Truncate),
        prop::collection::vec(any::<u8>(), 1..20).prop_map(Mutation::Append),
    ];
    (valid_request(), prop::collection::vec(mutation, 1..4)).prop_map(|(mut frame, mutations)| {
        for mutation in mutations {
            match mutation {
                Mutation::Set(at, b) => {
                    let at = at % frame.len().max(1);
                    if let Some(slot) = frame.get_mut(at) {
                        *slot = b;
                    }
                }
                Mutation::Truncate(len) => frame.truncate(len),
                Mutation::Append(bytes) => frame.extend_from_slice(&bytes),
            }
        }
        frame
    })
}

/// A connection's input: a few frames, valid, mutated or random bytes, back to back.
fn stream_input() -> impl Strategy<Value = Vec<u8>> {
    let piece = prop_oneof![
        valid_request(),
        mutated_request(),
        prop::collection::vec(any::<u8>(), 0..300),
    ];
    prop::collection::vec(piece, 1..4).prop_map(|pieces| pieces.concat())
}

/// The fuzz tests' server, started once in its own runtime.
fn fuzz_server() -> &'static (tokio::runtime::Runtime, SocketAddr) {
    static SERVER: OnceLock<(tokio::runtime::Runtime, SocketAddr)> = OnceLock::new();
    SERVER.get_or_init(|| {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .expect("runtime");
        let addr = runtime.block_on(start_server(64, Duration::from_secs(5)));
        (runtime, addr)
    })
}

/// Sends `input` on a fresh connection, half-closes it and reads every answer until the server
/// closes; the answers must be whole, well-formed Modbus TCP frames.
fn run_through_server(input: &[u8]) -> Result<(), TestCaseError> {
    let (runtime, addr) = fuzz_server();
    let answers = runtime.block_on(async {
        let mut stream = TcpStream::connect(addr).await.expect("connect");
        let _ = stream.write_all(input).await;
        let _ = stream.shutdown().await;
        let mut answers = Vec::new();
        let read = tokio::time::timeout(Duration::from_secs(3), stream.read_to_end(&mut answers));
        read.await.map(|_| answers)
    });
    let answers = answers.map_err(|_| TestCaseError::fail("no close within 3 s: a hang"))?;
    let mut rest = &answers[..];
    while !rest.is_empty() {
        prop_assert!(rest.len() >= 9, "short answer {answers:02X?}");
        prop_assert_eq!(&rest[2..4], &[0, 0]);
        let len = 6 + usize::from(u16::from_be_bytes([rest[4], rest[5]]));
        prop_assert!(rest.len() >= len, "cut answer {:02X?}", answers);
        rest = &rest[len..];
    }
    prop_assert_eq!(panics(), 0, "a panic in the server");
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn any_frames_through_the_server_get_well_formed_answers(input in stream_input()) {
        run_through_server(&input)?;
    }

    #[test]
    fn the_map_answers_any_request_within_its_contract(ops in prop::collection::vec(map_op(), 1..40)) {
        let mut map = PlcMap::new(map_settings(), Some(Recipe::nominal(150.0, 37.0, 26.0)), 0);
        for (now, op) in (0u64..).map(|k| k * 37).zip(ops) {
            match op {
                MapOp::ReadInput(start, count) => check_read(map.read_input_registers(start, count, now), count)?,
                MapOp::ReadHolding(start, count) => check_read(map.read_holding_registers(start, count, now), count)?,
                MapOp::Write(start, values) => {
                    let result = map.write_holding_registers(start, &values, now);
                    if values.is_empty() || values.len() > 123 {
                        prop_assert_eq!(result, Err(Exception::IllegalValue));
                    }
                }
                MapOp::Publish(pass) => { map.publish(PieceReport { pass, valid: true, ..PieceReport::default() }); }
                MapOp::Tick => map.tick(now),
            }
            let ir = map.input_registers(now);
            prop_assert_eq!(ir[0], 0x0102, "map_version");
            prop_assert_eq!(ir[104], ir[139], "one consistent result block");
            prop_assert!(map.buffered_count() <= 4, "the FIFO holds its depth");
        }
    }
}

#[test]
fn fuzzing_left_no_panic() {
    let (runtime, addr) = fuzz_server();
    let served = runtime.block_on(async {
        let mut stream = TcpStream::connect(addr).await.expect("connect");
        exchange(&mut stream, &mbap(1, &READ_IR0)).await
    });
    assert_eq!(served.len(), 11, "the server still serves");
    assert_eq!(panics(), 0);
}

/// One call on the map.
#[derive(Debug, Clone)]
enum MapOp {
    ReadInput(u16, u16),
    ReadHolding(u16, u16),
    Write(u16, Vec<u16>),
    Publish(bool),
    Tick,
}

fn map_op() -> impl Strategy<Value = MapOp> {
    let address = prop_oneof![0u16..40, 95u16..145, 990u16..1145, any::<u16>()];
    let count = prop_oneof![0u16..=130, any::<u16>()];
    prop_oneof![
        (address.clone(), count.clone()).prop_map(|(a, c)| MapOp::ReadInput(a, c)),
        (address.clone(), count).prop_map(|(a, c)| MapOp::ReadHolding(a, c)),
        (address, prop::collection::vec(any::<u16>(), 0..130))
            .prop_map(|(a, v)| MapOp::Write(a, v)),
        any::<bool>().prop_map(MapOp::Publish),
        Just(MapOp::Tick),
    ]
}

/// A read answers exactly `count` words, or refuses a count outside 1–125 with 03.
fn check_read(result: Result<Vec<u16>, Exception>, count: u16) -> Result<(), TestCaseError> {
    match result {
        Ok(words) => prop_assert_eq!(words.len(), usize::from(count)),
        Err(e) if count == 0 || count > 125 => prop_assert_eq!(e, Exception::IllegalValue),
        Err(e) => prop_assert_eq!(e, Exception::IllegalAddress),
    }
    Ok(())
}
