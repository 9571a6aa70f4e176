//! The daemon's binary run as systemd runs it: `treadgauge run` with its log collected as it
//! comes, and the watchdog's datagrams received on a `NOTIFY_SOCKET` the test binds.

use std::net::SocketAddr;
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The datagrams systemd would get, with their arrival times.
pub struct Notifications {
    path: PathBuf,
    got: Arc<Mutex<Vec<(Instant, String)>>>,
}

impl Notifications {
    pub fn bind(dir: &Path) -> Self {
        let path = dir.join("notify.sock");
        let socket = UnixDatagram::bind(&path).expect("bind notify socket");
        socket
            .set_read_timeout(Some(Duration::from_millis(100)))
            .expect("timeout");
        let got: Arc<Mutex<Vec<(Instant, String)>>> = Default::default();
        let sink = got.clone();
        std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            // Ends when the test process does.
            loop {
                if let Ok(n) = socket.recv(&mut buf) {
                    let text = String::from_utf8_lossy(&buf[..n]).into_owned();
                    sink.lock().expect("lock").push((Instant::now(), text));
                }
            }
        });
        Self { path, got }
    }

    /// `WATCHDOG=1` pings received in `[from, to)`.
    pub fn pings_between(&self, from: Instant, to: Instant) -> usize {
        self.got
            .lock()
            .expect("lock")
            .iter()
            .filter(|(at, text)| *at >= from && *at < to && text.contains("WATCHDOG=1"))
            .count()
    }
}

/// The binary running `run`, its log collected as it comes.
pub struct Service {
    pub child: Child,
    log: Arc<Mutex<String>>,
}

/// The watchdog interval the tests give: pings every 200 ms.
pub const WATCHDOG_USEC: &str = "400000";

impl Service {
    /// Starts `treadgauge run --config CONFIG ARGS`, with a watchdog on `notify` if given
    /// (`WATCHDOG_PID` must be the service's own pid: the shell sets it and execs).
    pub fn start(config: &Path, args: &[&str], notify: Option<&Notifications>) -> Self {
        Self::start_under(&[], config, args, notify)
    }

    /// As [`Service::start`], the binary run by `prefix` (`prlimit --nofile=…`, say), which
    /// must exec it so that the pid stays the service's.
    pub fn start_under(
        prefix: &[&str],
        config: &Path,
        args: &[&str],
        notify: Option<&Notifications>,
    ) -> Self {
        let mut command = Command::new("sh");
        command
            .args(["-c", "WATCHDOG_PID=$$ exec \"$@\"", "sh"])
            .args(prefix)
            .arg(env!("CARGO_BIN_EXE_treadgauge"))
            .args(["run", "--config"])
            .arg(config)
            .args(args)
            .env("NO_COLOR", "1")
            .env_remove("RUST_LOG")
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        if let Some(notify) = notify {
            command
                .env("NOTIFY_SOCKET", &notify.path)
                .env("WATCHDOG_USEC", WATCHDOG_USEC);
        }
        let mut child = command.spawn().expect("spawn");
        let stderr = child.stderr.take().expect("stderr");
        let log: Arc<Mutex<String>> = Default::default();
        let sink = log.clone();
        std::thread::spawn(move || {
            use std::io::BufRead;
            for line in std::io::BufReader::new(stderr).lines() {
                let Ok(line) = line else { break };
                let mut all = sink.lock().expect("lock");
                all.push_str(&line);
                all.push('\n');
            }
        });
        Self { child, log }
    }

    pub fn log(&self) -> String {
        self.log.lock().expect("lock").clone()
    }

    /// Waits until the log contains `needle`; the instant it was seen.
    pub fn wait_log(&self, needle: &str, timeout: Duration) -> Instant {
        let deadline = Instant::now() + timeout;
        while !self.log().contains(needle) {
            assert!(
                Instant::now() < deadline,
                "no `{needle}` in the log: {}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
        Instant::now()
    }

    /// The Modbus address from the start-up line.
    pub fn modbus_addr(&self) -> SocketAddr {
        self.address("modbus")
    }

    /// The status page's address from the start-up line.
    pub fn http_addr(&self) -> SocketAddr {
        self.address("http")
    }

    fn address(&self, field: &str) -> SocketAddr {
        self.wait_log("treadgauge running", Duration::from_secs(20));
        let log = self.log();
        let key = format!(" {field}=");
        let at = log
            .find(&key)
            .unwrap_or_else(|| panic!("{key} in the log: {log}"))
            + key.len();
        let addr: String = log[at..]
            .chars()
            .take_while(|c| !c.is_whitespace())
            .filter(|c| *c != '"')
            .collect();
        addr.parse().expect("address")
    }

    pub fn signal(&self, name: &str) {
        let status = Command::new("kill")
            .arg(format!("-{name}"))
            .arg(self.child.id().to_string())
            .status()
            .expect("kill");
        assert!(status.success());
    }

    /// Waits for the exit (killing it after `timeout`, which fails the test).
    pub fn wait(mut self, timeout: Duration) -> (ExitStatus, String) {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.child.try_wait().expect("try_wait") {
                std::thread::sleep(Duration::from_millis(50));
                return (status, self.log());
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                panic!("did not exit within {timeout:?}: {}", self.log());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}
