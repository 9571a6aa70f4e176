//! Results to the plant over MQTT, against a real broker: Debian's `mosquitto`, started by each
//! test on a free port with a generated configuration. A replay through the daemon with
//! `[store]` and `[mqtt]` delivers every result once, in id order, with `line`, `station` and
//! `run_id`, and leaves the retained status `online` during the run and `offline` after; a
//! broker outage in the middle and a broker that is down at the start lose nothing and send
//! nothing twice; a bad password file is named by `check-config`. Over TLS (a CA and server
//! certificate made by `openssl` at test time, a TLS-only listener that wants a user name and
//! password) the `treadgauge run` binary delivers every result the same way and its log never
//! holds the password; a wrong password is refused, logged once naming the broker, and the
//! results wait in the store. The tests skip, saying why, where `mosquitto` (or `openssl`) is
//! not installed (CI installs it).
//!
//! The subscriber cannot lose messages while the broker is away: it keeps a persistent session
//! (clean session off, QoS 1) on a broker with persistence on, stopped with SIGTERM (which
//! saves the sessions) and restarted on the same port; what it receives is compared with the
//! store's rows and the delivery cursor.

use std::collections::HashMap;
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use rumqttc::{AsyncClient, Event, MqttOptions, Packet, QoS, TlsConfiguration, Transport};
use treadgauge::daemon::{Daemon, RunOptions};
use treadgauge::store::StoreReader;

mod support;

const RESULT_TOPIC: &str = "treadgauge/L1/gauge-7/result";
const STATUS_TOPIC: &str = "treadgauge/L1/gauge-7/status";

/// `mosquitto`'s path, or `None` (and the reason printed) when it is not installed.
fn mosquitto() -> Option<PathBuf> {
    let found = ["/usr/sbin/mosquitto", "/usr/bin/mosquitto"]
        .into_iter()
        .map(PathBuf::from)
        .find(|p| p.is_file());
    if found.is_none() {
        eprintln!("skipped: mosquitto is not installed (apt-get install mosquitto)");
    }
    found
}

fn free_port() -> u16 {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    listener.local_addr().expect("addr").port()
}

/// A mosquitto process on `port`; persistence on (in `dir`) when asked.
struct Broker {
    exe: PathBuf,
    dir: PathBuf,
    port: u16,
    persistent: bool,
    /// The listener's settings (security, TLS).
    listener: String,
    child: Option<Child>,
}

impl Broker {
    fn start(exe: &Path, dir: &Path, port: u16, persistent: bool) -> Self {
        Self::start_with(exe, dir, port, persistent, "allow_anonymous true\n")
    }

    fn start_with(exe: &Path, dir: &Path, port: u16, persistent: bool, listener: &str) -> Self {
        let mut broker = Self {
            exe: exe.to_owned(),
            dir: dir.to_owned(),
            port,
            persistent,
            listener: listener.to_owned(),
            child: None,
        };
        broker.restart();
        broker
    }

    fn restart(&mut self) {
        let persistence = if self.persistent {
            format!(
                "persistence true\npersistence_location {}/\n",
                self.dir.display()
            )
        } else {
            "persistence false\n".to_owned()
        };
        let conf = support::write_file(
            &self.dir,
            "mosquitto.conf",
            &format!(
                // `user root`: run as root, mosquitto would otherwise switch to its own user,
                // which cannot write the persistence file into this test's directory (as
                // another user mosquitto ignores the key).
                "user root\nlistener {} 127.0.0.1\n{}{persistence}log_dest stderr\n",
                self.port, self.listener
            ),
        );
        let child = Command::new(&self.exe)
            .arg("-c")
            .arg(&conf)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start mosquitto");
        self.child = Some(child);
        let deadline = Instant::now() + Duration::from_secs(5);
        while TcpStream::connect(("127.0.0.1", self.port)).is_err() {
            assert!(Instant::now() < deadline, "mosquitto did not listen");
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// SIGTERM (mosquitto saves its sessions), and waits for the process to end.
    fn stop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = Command::new("kill")
                .args(["-TERM", &child.id().to_string()])
                .status();
            let _ = child.wait();
        }
    }
}

impl Drop for Broker {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// A message the subscriber got.
#[derive(Debug, Clone)]
struct Got {
    topic: String,
    json: serde_json::Value,
    retain: bool,
    at: Instant,
}

/// A subscriber to `treadgauge/#` at QoS 1 with a persistent session, reconnecting by itself.
struct Subscriber {
    got: Arc<Mutex<Vec<Got>>>,
    /// `session_present` of each CONNACK: true after a broker restart shows that the
    /// persistent session (and what was queued for it) survived.
    sessions: Arc<Mutex<Vec<bool>>>,
    task: tokio::task::JoinHandle<()>,
}

impl Subscriber {
    /// Connects and returns once the subscription is acknowledged.
    async fn start(port: u16, id: &str) -> Self {
        Self::start_with(MqttOptions::new(id, "127.0.0.1", port)).await
    }

    /// [`Subscriber::start`] with `options` (TLS, credentials).
    async fn start_with(mut options: MqttOptions) -> Self {
        options
            .set_clean_session(false)
            .set_keep_alive(Duration::from_secs(5));
        let (client, mut events) = AsyncClient::new(options, 16);
        let got: Arc<Mutex<Vec<Got>>> = Default::default();
        let sink = got.clone();
        let sessions: Arc<Mutex<Vec<bool>>> = Default::default();
        let session_sink = sessions.clone();
        let (subscribed_tx, subscribed) = tokio::sync::oneshot::channel();
        let task = tokio::spawn(async move {
            let mut subscribed_tx = Some(subscribed_tx);
            loop {
                match events.poll().await {
                    Ok(Event::Incoming(Packet::ConnAck(ack))) => {
                        session_sink.lock().expect("lock").push(ack.session_present);
                        let _ = client.subscribe("treadgauge/#", QoS::AtLeastOnce).await;
                    }
                    Ok(Event::Incoming(Packet::SubAck(_))) => {
                        if let Some(tx) = subscribed_tx.take() {
                            let _ = tx.send(());
                        }
                    }
                    Ok(Event::Incoming(Packet::Publish(p))) => {
                        let json = serde_json::from_slice(&p.payload).expect("JSON payload");
                        sink.lock().expect("lock").push(Got {
                            topic: p.topic.clone(),
                            json,
                            retain: p.retain,
                            at: Instant::now(),
                        });
                    }
                    Ok(_) => {}
                    Err(_) => tokio::time::sleep(Duration::from_millis(100)).await,
                }
            }
        });
        tokio::time::timeout(Duration::from_secs(5), subscribed)
            .await
            .expect("subscribed in time")
            .expect("subscribed");
        Self {
            got,
            sessions,
            task,
        }
    }

    /// The broker kept this subscriber's session across its restart.
    fn assert_session_survived(&self) {
        let sessions = self.sessions.lock().expect("lock");
        assert!(
            sessions.len() >= 2 && sessions[1..].iter().all(|present| *present),
            "the subscriber's session must survive the broker's restart: {sessions:?}"
        );
    }

    fn results(&self) -> Vec<Got> {
        let got = self.got.lock().expect("lock");
        got.iter()
            .filter(|g| g.topic == RESULT_TOPIC)
            .cloned()
            .collect()
    }

    fn statuses(&self) -> Vec<Got> {
        let got = self.got.lock().expect("lock");
        got.iter()
            .filter(|g| g.topic == STATUS_TOPIC)
            .cloned()
            .collect()
    }

    /// Waits until `n` results arrived (or the time is over) and returns them.
    async fn wait_results(&self, n: usize, timeout: Duration) -> Vec<Got> {
        let deadline = Instant::now() + timeout;
        while self.results().len() < n && Instant::now() < deadline {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        self.results()
    }
}

impl Drop for Subscriber {
    fn drop(&mut self) {
        self.task.abort();
    }
}

/// The retained status, as a new subscriber sees it.
async fn retained_status(port: u16) -> Option<serde_json::Value> {
    let options = MqttOptions::new(format!("probe-{}", free_port()), "127.0.0.1", port);
    let (client, mut events) = AsyncClient::new(options, 4);
    let read = async {
        loop {
            match events.poll().await {
                Ok(Event::Incoming(Packet::ConnAck(_))) => {
                    let _ = client.subscribe(STATUS_TOPIC, QoS::AtLeastOnce).await;
                }
                Ok(Event::Incoming(Packet::Publish(p))) if p.retain => {
                    return serde_json::from_slice(&p.payload).ok();
                }
                Ok(_) => {}
                Err(_) => return None,
            }
        }
    };
    tokio::time::timeout(Duration::from_secs(2), read)
        .await
        .ok()
        .flatten()
}

/// A daemon configuration over the demo recording with `[store]` and `[mqtt]` on `port`.
fn config(dir: &Path, port: u16, replay: &str) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    support::write_file(
        dir,
        "treadgauge.toml",
        &format!(
            "recipe = \"{}\"\n[replay]\nrecording = \"{}\"\n{replay}\n\
             [measure.disparity]\nbaseline_mm = 75.0\nsubpixel_steps = 8\n\
             [plc]\nbind = \"127.0.0.1:0\"\n[service]\ndrain_s = 0.0\n\
             [store]\npath = \"treadgauge.db\"\n\
             [mqtt]\nbroker = \"mqtt://127.0.0.1:{port}\"\nline = \"L1\"\nstation = \"gauge-7\"\n\
             keep_alive_s = 5\ndrain_s = 3.0\n",
            root.join("config/recipe-aliquot.toml").display(),
            root.join("tests/data/demo").display()
        ),
    )
}

/// Waits until `done` holds, `timeout` at most; returns whether it did.
async fn wait_until(timeout: Duration, mut done: impl FnMut() -> bool) -> bool {
    let deadline = Instant::now() + timeout;
    while !done() {
        if Instant::now() >= deadline {
            return false;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    true
}

/// The store's rows (id, seq, run id) and the `mqtt` cursor.
fn stored(dir: &Path) -> (Vec<(i64, u64, String)>, Option<i64>) {
    let reader = StoreReader::open(&dir.join("treadgauge.db")).expect("reader");
    let rows = reader
        .records_after(0, 10_000)
        .expect("rows")
        .into_iter()
        .map(|r| (r.id, u64::from(r.seq), r.run_id))
        .collect();
    (rows, reader.sink_cursor("mqtt").expect("cursor"))
}

/// Every stored row arrived exactly once, in order, with line, station and run id, and the
/// cursor stands at the newest row.
fn assert_delivered_once_in_order(dir: &Path, results: &[Got]) {
    let (rows, cursor) = stored(dir);
    assert!(!rows.is_empty(), "no result was stored");
    let got: Vec<(i64, u64, String)> = results
        .iter()
        .map(|g| {
            assert_eq!(g.json["line"], "L1");
            assert_eq!(g.json["station"], "gauge-7");
            assert!(!g.retain, "a result must not be retained");
            (
                g.json["id"].as_i64().expect("id"),
                g.json["seq"].as_u64().expect("seq"),
                g.json["run_id"].as_str().expect("run_id").to_owned(),
            )
        })
        .collect();
    assert_eq!(
        got, rows,
        "the subscriber's results are the store's rows, once each, in order"
    );
    assert_eq!(
        cursor,
        rows.last().map(|r| r.0),
        "the cursor is at the newest row"
    );
}

/// Publication (the daemon's broadcast) to arrival at the subscriber, ms, printed.
fn print_latency(label: &str, published: &HashMap<i64, Instant>, results: &[Got]) {
    let mut ms: Vec<f64> = results
        .iter()
        .filter_map(|g| {
            let id = g.json["id"].as_i64()?;
            Some(
                g.at.saturating_duration_since(*published.get(&id)?)
                    .as_secs_f64()
                    * 1e3,
            )
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    if let (Some(first), Some(last)) = (ms.first(), ms.last()) {
        println!(
            "{label}: publish → subscriber latency over {} results: min {first:.2} ms, median {:.2} ms, max {last:.2} ms",
            ms.len(),
            ms[ms.len() / 2]
        );
    }
}

/// Records when each result id was published by the daemon.
fn watch_publications(daemon: &Daemon) -> Arc<Mutex<HashMap<i64, Instant>>> {
    let mut pieces = daemon.subscribe();
    let published: Arc<Mutex<HashMap<i64, Instant>>> = Default::default();
    let sink = published.clone();
    tokio::spawn(async move {
        while let Ok(piece) = pieces.recv().await {
            sink.lock()
                .expect("lock")
                .insert(piece.record.id, Instant::now());
        }
    });
    published
}

#[test]
fn a_replay_delivers_every_result_once_in_order_with_an_online_then_offline_status() {
    let Some(exe) = mosquitto() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let port = free_port();
    let _broker = Broker::start(&exe, dir.path(), port, false);
    let config = config(dir.path(), port, "pace = \"fast\"\nloop = false");
    support::runtime(2).block_on(async {
        let subscriber = Subscriber::start(port, "test-a").await;
        let daemon = support::start_daemon(&config, RunOptions::default()).await;
        let published = watch_publications(&daemon);
        let link = daemon.mqtt().expect("the MQTT link runs");
        assert!(wait_until(Duration::from_secs(5), || link.connected()).await);
        let online = retained_status(port).await.expect("a retained status");
        assert_eq!(online["online"], true, "{online}");
        let mut ended = daemon.stop_reason();
        tokio::time::timeout(Duration::from_secs(30), ended.wait_for(|r| r.is_some()))
            .await
            .expect("the replay ends")
            .expect("reason");
        assert!(wait_until(Duration::from_secs(5), || link.backlog() == 0).await);
        let pieces = daemon.stop().await.pieces;
        let results = subscriber
            .wait_results(pieces as usize, Duration::from_secs(5))
            .await;
        assert_eq!(results.len() as u64, pieces, "one message per piece");
        assert_delivered_once_in_order(dir.path(), &results);
        let run_id = &results[0].json["run_id"];
        let offline = retained_status(port).await.expect("a retained status");
        assert_eq!(offline["online"], false, "{offline}");
        assert_eq!(&offline["run_id"], run_id);
        let statuses = subscriber.statuses();
        assert_eq!(
            statuses.first().map(|s| s.json["online"].clone()),
            Some(true.into())
        );
        print_latency("replay", &published.lock().expect("lock"), &results);
    });
}

#[test]
fn a_broker_outage_in_the_middle_loses_nothing_and_sends_nothing_twice() {
    let Some(exe) = mosquitto() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let port = free_port();
    let mut broker = Broker::start(&exe, dir.path(), port, true);
    // Pieces about 1.4 s apart: the broker is stopped between two of them.
    let config = config(dir.path(), port, "pace = \"recorded\"\nloop = true");
    support::runtime(2).block_on(async {
        let subscriber = Subscriber::start(port, "test-b").await;
        let daemon = support::start_daemon(&config, RunOptions::default()).await;
        let published = watch_publications(&daemon);
        let link = daemon.mqtt().expect("the MQTT link runs");
        assert!(
            wait_until(Duration::from_secs(20), || link.delivered_id() >= 2
                && link.backlog() == 0)
            .await,
            "two results delivered before the outage"
        );
        broker.stop();
        let before = link.delivered_id();
        assert!(wait_until(Duration::from_secs(5), || !link.connected()).await);
        assert!(
            wait_until(Duration::from_secs(20), || link.backlog() >= 2).await,
            "results made while the broker is away wait"
        );
        assert_eq!(
            link.delivered_id(),
            before,
            "nothing counts as delivered while away"
        );
        broker.restart();
        assert!(
            wait_until(Duration::from_secs(15), || link.connected()
                && link.backlog() == 0)
            .await,
            "the backlog goes out when the broker is back"
        );
        let pieces = daemon.stop().await.pieces;
        let results = subscriber
            .wait_results(pieces as usize, Duration::from_secs(5))
            .await;
        assert_delivered_once_in_order(dir.path(), &results);
        subscriber.assert_session_survived();
        assert!(
            results.len() as i64 > before + 1,
            "results from both sides of the outage"
        );
        print_latency(
            "outage (includes the wait)",
            &published.lock().expect("lock"),
            &results,
        );
    });
}

#[test]
fn a_broker_down_at_the_start_gets_the_results_when_it_comes() {
    let Some(exe) = mosquitto() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let port = free_port();
    // The subscriber's session exists before the daemon can connect, so nothing the daemon
    // sends after the broker comes can pass it by.
    let mut broker = Broker::start(&exe, dir.path(), port, true);
    let config = config(dir.path(), port, "pace = \"fast\"\nloop = false");
    support::runtime(2).block_on(async {
        let subscriber = Subscriber::start(port, "test-c").await;
        broker.stop();
        let daemon = support::start_daemon(&config, RunOptions::default()).await;
        let link = daemon.mqtt().expect("the MQTT link runs");
        let mut ended = daemon.stop_reason();
        tokio::time::timeout(Duration::from_secs(30), ended.wait_for(|r| r.is_some()))
            .await
            .expect("the daemon measures with the broker away")
            .expect("reason");
        let (rows, _) = stored(dir.path());
        assert!(!rows.is_empty());
        assert!(!link.connected());
        assert!(
            wait_until(Duration::from_secs(2), || link.backlog()
                == rows.len() as u64)
            .await
        );
        broker.restart();
        assert!(
            wait_until(Duration::from_secs(15), || link.connected()
                && link.backlog() == 0)
            .await,
            "delivered once the broker comes"
        );
        let pieces = daemon.stop().await.pieces;
        let results = subscriber
            .wait_results(pieces as usize, Duration::from_secs(5))
            .await;
        assert_delivered_once_in_order(dir.path(), &results);
        subscriber.assert_session_survived();
    });
}

#[test]
fn check_config_names_a_bad_password_file_and_mqtt_without_a_store() {
    let dir = tempfile::tempdir().expect("tempdir");
    let base = config(dir.path(), 1883, "");
    let text = std::fs::read_to_string(&base).expect("read");
    let with = |extra: &str| support::write_file(dir.path(), "bad.toml", &format!("{text}{extra}"));
    let check = |file: &Path| {
        let out = Command::new(env!("CARGO_BIN_EXE_treadgauge"))
            .arg("check-config")
            .arg(file)
            .output()
            .expect("run");
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (ok, stderr) = check(&with(
        "username = \"gauge\"\npassword_file = \"no-such-pw\"\n",
    ));
    assert!(!ok);
    assert!(
        stderr.contains("mqtt.password_file") && stderr.contains("no-such-pw"),
        "{stderr}"
    );
    std::fs::create_dir(dir.path().join("pw-dir")).expect("mkdir");
    let (ok, stderr) = check(&with("username = \"gauge\"\npassword_file = \"pw-dir\"\n"));
    assert!(!ok && stderr.contains("pw-dir"), "{stderr}");
    support::write_file(dir.path(), "pw", "hunter2\n");
    let (ok, stderr) = check(&with("username = \"gauge\"\npassword_file = \"pw\"\n"));
    assert!(ok, "{stderr}");
    let (ok, stderr) = check(&with("passwrd_file = \"pw\"\n"));
    assert!(!ok && stderr.contains("passwrd_file"), "{stderr}");
    let no_store = text.replace("[store]\npath = \"treadgauge.db\"\n", "");
    let file = support::write_file(dir.path(), "nostore.toml", &no_store);
    let (ok, stderr) = check(&file);
    assert!(!ok && stderr.contains("[mqtt] needs a [store]"), "{stderr}");
    let (_, stderr) = check(&with(
        "username = \"gauge\"\npassword_file = \"pw\"\nca_file = \"pw\"\n",
    ));
    assert!(
        !stderr.contains("hunter2"),
        "the password is never shown: {stderr}"
    );
}

/// `openssl`'s path, or `None` (and the reason printed) when it is not installed.
fn openssl() -> Option<PathBuf> {
    let found = Some(PathBuf::from("/usr/bin/openssl")).filter(|p| p.is_file());
    if found.is_none() {
        eprintln!("skipped: openssl is not installed (apt-get install openssl)");
    }
    found
}

fn run_ok(command: &mut Command) {
    let out = command.output().expect("run");
    assert!(
        out.status.success(),
        "{command:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

const TLS_USER: &str = "gauge";
const TLS_PASSWORD: &str = "pw-7f2c-tls-secret";

/// A broker on `port` that speaks TLS only (a CA and a server certificate for 127.0.0.1 and
/// localhost made now, in `dir`) and lets in only [`TLS_USER`] with [`TLS_PASSWORD`]; the CA
/// is `dir/ca.pem`.
fn tls_broker(mosquitto: &Path, openssl: &Path, dir: &Path, port: u16) -> Broker {
    let ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1"];
    let ca_extensions = [
        "-addext",
        "basicConstraints=critical,CA:TRUE",
        "-addext",
        "keyUsage=critical,keyCertSign,cRLSign",
    ];
    run_ok(
        Command::new(openssl)
            .current_dir(dir)
            .args(["req", "-x509", "-nodes", "-days", "2"])
            .args(ec)
            .args(["-keyout", "ca.key", "-out", "ca.pem"])
            .args(["-subj", "/CN=treadgauge test CA"])
            .args(ca_extensions),
    );
    run_ok(
        Command::new(openssl)
            .current_dir(dir)
            .args(["req", "-nodes"])
            .args(ec)
            .args(["-keyout", "server.key", "-out", "server.csr"])
            .args(["-subj", "/CN=localhost"]),
    );
    // rustls checks the address against subjectAltName only, never the CN.
    support::write_file(
        dir,
        "san.cnf",
        "subjectAltName=IP:127.0.0.1,DNS:localhost\n",
    );
    run_ok(
        Command::new(openssl)
            .current_dir(dir)
            .args(["x509", "-req", "-in", "server.csr", "-days", "2"])
            .args(["-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial"])
            .args(["-out", "server.pem", "-extfile", "san.cnf"]),
    );
    let passwd = mosquitto.with_file_name("mosquitto_passwd");
    let passwd = if passwd.is_file() {
        passwd
    } else {
        PathBuf::from("/usr/bin/mosquitto_passwd")
    };
    run_ok(Command::new(passwd).current_dir(dir).args([
        "-b",
        "-c",
        "passwd",
        TLS_USER,
        TLS_PASSWORD,
    ]));
    let d = dir.display();
    Broker::start_with(
        mosquitto,
        dir,
        port,
        false,
        &format!(
            "cafile {d}/ca.pem\ncertfile {d}/server.pem\nkeyfile {d}/server.key\n\
             allow_anonymous false\npassword_file {d}/passwd\n"
        ),
    )
}

/// The daemon's configuration for the TLS broker on `port`, with `password` in its password
/// file.
fn tls_config(dir: &Path, port: u16, password: &str) -> PathBuf {
    support::write_file(dir, "mqtt-password", &format!("{password}\n"));
    let text = std::fs::read_to_string(config(dir, port, "pace = \"fast\"\nloop = false"))
        .expect("read")
        .replace("mqtt://", "mqtts://")
        .replace("drain_s = 3.0", "drain_s = 1.0");
    support::write_file(
        dir,
        "treadgauge.toml",
        &format!(
            "{text}ca_file = \"ca.pem\"\nusername = \"{TLS_USER}\"\n\
             password_file = \"mqtt-password\"\n"
        ),
    )
}

/// Runs `treadgauge run --no-loop` on `config` to its end (a minute at most); returns whether
/// it succeeded and its log (stdout and stderr), MQTT and TLS at debug level.
fn run_daemon(config: &Path) -> (bool, String) {
    let log = config.with_file_name("daemon.log");
    let file = std::fs::File::create(&log).expect("log file");
    let mut child = Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .args(["run", "--no-loop", "--config"])
        .arg(config)
        .env(
            "RUST_LOG",
            "info,treadgauge=debug,rumqttc=trace,rustls=debug",
        )
        .stdout(file.try_clone().expect("log file"))
        .stderr(file)
        .spawn()
        .expect("spawn the daemon");
    let deadline = Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait") {
            break status;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("the daemon did not end: {}", config.display());
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    (
        status.success(),
        std::fs::read_to_string(&log).expect("read the log"),
    )
}

#[test]
fn tls_with_credentials_delivers_every_result_and_never_logs_the_password() {
    let (Some(mosquitto), Some(openssl)) = (mosquitto(), openssl()) else {
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let port = free_port();
    let _broker = tls_broker(&mosquitto, &openssl, dir.path(), port);
    let config = tls_config(dir.path(), port, TLS_PASSWORD);
    let tls = treadgauge::plant::mqtt::tls_config(&treadgauge::plant::mqtt::TlsFiles {
        ca: dir.path().join("ca.pem"),
        client: None,
    })
    .expect("the test CA");
    let mut options = MqttOptions::new("test-tls", "127.0.0.1", port);
    options
        .set_credentials(TLS_USER, TLS_PASSWORD)
        .set_transport(Transport::tls_with_config(TlsConfiguration::Rustls(tls)));
    support::runtime(2).block_on(async {
        let subscriber = Subscriber::start_with(options).await;
        let (ok, log) = tokio::task::spawn_blocking(move || run_daemon(&config))
            .await
            .expect("join");
        assert!(ok, "{log}");
        assert!(log.contains("MQTT: connected to the broker"), "{log}");
        assert!(
            !log.contains(TLS_PASSWORD),
            "the password is never logged: {log}"
        );
        let (rows, _) = stored(dir.path());
        let results = subscriber
            .wait_results(rows.len(), Duration::from_secs(5))
            .await;
        assert_delivered_once_in_order(dir.path(), &results);
        println!("TLS with credentials: {} results delivered", results.len());
    });
}

#[test]
fn a_wrong_password_is_refused_and_the_daemon_measures_on() {
    let (Some(mosquitto), Some(openssl)) = (mosquitto(), openssl()) else {
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let port = free_port();
    let _broker = tls_broker(&mosquitto, &openssl, dir.path(), port);
    let wrong = "not-the-password-4d1e";
    let (ok, log) = run_daemon(&tls_config(dir.path(), port, wrong));
    assert!(ok, "{log}");
    assert!(!log.contains(wrong), "the password is never logged: {log}");
    assert!(!log.contains("MQTT: connected"), "{log}");
    let refused: Vec<&str> = log
        .lines()
        .filter(|l| l.contains("cannot connect to the broker"))
        .collect();
    assert_eq!(refused.len(), 1, "the refusal is logged once: {log}");
    assert!(
        refused[0].contains(&format!("mqtts://127.0.0.1:{port}"))
            && refused[0].contains("mqtt.password_file"),
        "names the broker and the settings to check: {}",
        refused[0]
    );
    assert!(
        log.contains("still cannot connect"),
        "it tried again (and said so at debug level only): {log}"
    );
    let (rows, cursor) = stored(dir.path());
    assert!(!rows.is_empty(), "the daemon measured: {log}");
    let reader = StoreReader::open(&dir.path().join("treadgauge.db")).expect("reader");
    let backlog = reader.count_after(cursor.unwrap_or(0)).expect("backlog");
    assert_eq!(
        backlog,
        rows.len() as u64,
        "every result waits in the store"
    );
    println!("refused: {}", refused[0]);
}

/// The store's recorded losses: `(cause, rows, first_row_id, last_row_id)`.
fn losses(dir: &Path) -> Vec<(String, u64, i64, i64)> {
    StoreReader::open(&dir.join("treadgauge.db"))
        .expect("reader")
        .losses(None, None, None)
        .expect("losses")
        .into_iter()
        .map(|l| (l.cause, l.rows, l.first_row_id, l.last_row_id))
        .collect()
}

#[test]
fn retention_spares_what_the_broker_has_not_taken_and_a_backlog_cap_drops_it_counted() {
    let Some(exe) = mosquitto() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    // Nobody listens on the port until the broker starts at the end.
    let port = free_port();
    let base = std::fs::read_to_string(config(dir.path(), port, "pace = \"fast\"\nloop = false"))
        .expect("read")
        .replace("drain_s = 3.0", "drain_s = 0.5")
        // Latest mode: no result waits for the PLC (which would spare it as well).
        .replace(
            "[plc]\nbind = \"127.0.0.1:0\"\n",
            "[plc]\nbind = \"127.0.0.1:0\"\nbuffered = false\n",
        )
        // Every result but the newest is beyond the row cap.
        .replace(
            "path = \"treadgauge.db\"\n",
            "path = \"treadgauge.db\"\nkeep_rows = 1\n",
        );
    let with =
        |mqtt: &str| support::write_file(dir.path(), "treadgauge.toml", &format!("{base}{mqtt}"));
    let ids = || -> Vec<i64> { stored(dir.path()).0.iter().map(|r| r.0).collect() };
    // Two runs with the broker away: the second one's pruning at start spares the first's.
    for run in 1..=2 {
        let (ok, log) = run_daemon(&with(""));
        assert!(ok, "{log}");
        assert_eq!(
            ids(),
            (1..=3 * run).collect::<Vec<i64>>(),
            "run {run}: nothing undelivered pruned"
        );
    }
    assert_eq!(stored(dir.path()).1, Some(0), "nothing delivered");
    assert!(losses(dir.path()).is_empty());
    // With a cap of 4, the oldest beyond it go (2 of 6, more if the run's first results were
    // stored before the pruning at start): counted, logged, the cursor moved past them.
    let (ok, log) = run_daemon(&with("max_backlog_rows = 4\n"));
    assert!(ok, "{log}");
    let found = losses(dir.path());
    assert_eq!(found.len(), 1, "{found:?}");
    let (cause, dropped, first, last) = found[0].clone();
    assert_eq!((cause.as_str(), first), ("mqtt_backlog", 1));
    assert!(
        (2..=5).contains(&dropped) && last == dropped as i64,
        "{found:?}"
    );
    assert!(
        log.contains(&format!(
            "mqtt: {dropped} result(s) pruned before they were delivered (rows 1–{last}"
        )),
        "{log}"
    );
    assert_eq!(ids(), (last + 1..=9).collect::<Vec<i64>>());
    assert_eq!(
        stored(dir.path()).1,
        Some(last),
        "the cursor is past the dropped rows"
    );
    let history = Command::new(env!("CARGO_BIN_EXE_treadgauge"))
        .args(["history", "--losses", "--json", "--db"])
        .arg(dir.path().join("treadgauge.db"))
        .output()
        .expect("history");
    let text = String::from_utf8_lossy(&history.stdout);
    let loss: serde_json::Value = serde_json::from_str(text.trim()).expect("one JSON line");
    assert_eq!(
        (loss["cause"].as_str(), loss["rows"].as_u64()),
        (Some("mqtt_backlog"), Some(dropped))
    );
    // The broker comes: everything left goes out once, in order, and the count stays shown.
    let _broker = Broker::start(&exe, dir.path(), port, false);
    let config = with("");
    support::runtime(2).block_on(async {
        let subscriber = Subscriber::start(port, "test-cap").await;
        let daemon = support::start_daemon(&config, RunOptions::default()).await;
        let link = daemon.mqtt().expect("the MQTT link runs");
        assert_eq!(link.dropped(), dropped, "the store's count, on /metrics");
        let mut ended = daemon.stop_reason();
        tokio::time::timeout(Duration::from_secs(30), ended.wait_for(|r| r.is_some()))
            .await
            .expect("the replay ends")
            .expect("reason");
        assert!(wait_until(Duration::from_secs(10), || link.backlog() == 0).await);
        daemon.stop().await;
        let left = 12 - last as usize;
        let results = subscriber.wait_results(left, Duration::from_secs(5)).await;
        let got: Vec<i64> = results
            .iter()
            .map(|g| g.json["id"].as_i64().expect("id"))
            .collect();
        assert_eq!(
            got,
            (last + 1..=12).collect::<Vec<i64>>(),
            "what was left, once, in order"
        );
    });
}
