//! Mutation fuzzing of recordings, any number of cases: `cargo run --release --example
//! fuzz_inputs -- [CASES] [SEED]` (default 1000 cases, seed 1). Each case copies two frames of
//! the bundled demo recording, mutates its manifest, index or a depth PNG (byte edits, runs of
//! one byte, truncation), then opens it, reads every row and frame and measures the frames that
//! decode. Reported: cases, panics (caught per case by `catch_unwind` and counted by a panic
//! hook as well, so a caught panic still counts; must be 0), hangs (a case over its deadline;
//! must be 0), the slowest case and the peak RSS. Exits non-zero on any panic or hang.

use std::fs;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use treadgauge::frame::Intrinsics;
use treadgauge::measure::{MeasureConfig, Measurer};
use treadgauge::recording::Recording;

/// A case taking longer than this counts as a hang.
const CASE_DEADLINE: Duration = Duration::from_secs(20);
/// The files a case may mutate, relative to the recording.
const TARGETS: [&str; 4] = [
    "session.toml",
    "frames.csv",
    "depth/000000.png",
    "depth/000001.png",
];

/// Panics counted by the hook, caught or not.
static PANICS: AtomicUsize = AtomicUsize::new(0);
/// The first panic's message, for the report.
static FIRST_PANIC: std::sync::Mutex<Option<String>> = std::sync::Mutex::new(None);

fn main() {
    let mut args = std::env::args().skip(1);
    let cases: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(1000);
    let seed: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(1);
    std::panic::set_hook(Box::new(|info| {
        PANICS.fetch_add(1, Ordering::SeqCst);
        if let Ok(mut slot) = FIRST_PANIC.lock()
            && slot.is_none()
        {
            *slot = Some(info.to_string());
        }
    }));
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/demo");
    let work = tempfile::tempdir().unwrap_or_else(|e| fail(&format!("temp dir: {e}")));
    let base = base_files(&demo);
    let (report, progress) = mpsc::channel::<(u64, Duration, bool)>();
    let dir = work.path().to_owned();
    let started = Instant::now();
    std::thread::spawn(move || {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut measurers: Option<(Intrinsics, Measurer)> = None;
        for case in 0..cases {
            let begun = Instant::now();
            let caught = catch_unwind(AssertUnwindSafe(|| {
                run_case(&dir, &base, &mut rng, &mut measurers);
            }));
            if report
                .send((case, begun.elapsed(), caught.is_err()))
                .is_err()
            {
                return;
            }
        }
    });
    let (mut done, mut caught, mut slowest) = (0u64, 0u64, Duration::ZERO);
    let mut hangs = 0;
    while done < cases {
        match progress.recv_timeout(CASE_DEADLINE) {
            Ok((_, took, panicked)) => {
                done += 1;
                caught += u64::from(panicked);
                slowest = slowest.max(took);
            }
            Err(_) => {
                hangs += 1;
                eprintln!("case {done} is still running after {CASE_DEADLINE:?}: a hang");
                break;
            }
        }
    }
    let panics = PANICS.load(Ordering::SeqCst);
    println!(
        "cases {done} of {cases} (seed {seed}) in {:.1} s: panics {panics} (caught {caught}), \
         hangs {hangs}, slowest case {:.1} ms, peak RSS {} MB",
        started.elapsed().as_secs_f64(),
        slowest.as_secs_f64() * 1e3,
        peak_rss_kb() / 1024
    );
    if let Ok(slot) = FIRST_PANIC.lock()
        && let Some(message) = slot.as_ref()
    {
        println!("first panic: {message}");
    }
    if panics > 0 || hangs > 0 {
        std::process::exit(1);
    }
}

fn fail(message: &str) -> ! {
    eprintln!("fuzz_inputs: {message}");
    std::process::exit(2)
}

/// The unmutated bytes of each target.
fn base_files(demo: &Path) -> Vec<Vec<u8>> {
    TARGETS
        .iter()
        .map(|name| {
            let bytes = fs::read(demo.join(name))
                .unwrap_or_else(|e| fail(&format!("{}: {e}", demo.join(name).display())));
            if *name == "frames.csv" {
                // The header and the two frames copied.
                let text = String::from_utf8_lossy(&bytes);
                let kept: Vec<&str> = text.lines().take(3).collect();
                (kept.join("\n") + "\n").into_bytes()
            } else {
                bytes
            }
        })
        .collect()
}

/// One case: the recording written afresh with one or two targets mutated, then read and
/// measured.
fn run_case(
    dir: &Path,
    base: &[Vec<u8>],
    rng: &mut ChaCha8Rng,
    measurers: &mut Option<(Intrinsics, Measurer)>,
) {
    let mutated: Vec<usize> = (0..rng.random_range(1..=2))
        .map(|_| rng.random_range(0..TARGETS.len()))
        .collect();
    let _ = fs::create_dir_all(dir.join("depth"));
    for (k, name) in TARGETS.iter().enumerate() {
        let path: PathBuf = dir.join(name);
        if mutated.contains(&k) {
            let _ = fs::write(&path, mutate(&base[k], rng));
        } else if fs::read(&path).ok().as_deref() != Some(base[k].as_slice()) {
            let _ = fs::write(&path, &base[k]);
        }
    }
    read_and_measure(dir, measurers);
}

fn read_and_measure(dir: &Path, measurers: &mut Option<(Intrinsics, Measurer)>) {
    let Ok(recording) = Recording::open(dir) else {
        return;
    };
    let Ok(frames) = recording.frames() else {
        return;
    };
    let intrinsics = recording.intrinsics();
    for frame in frames.take(4).flatten() {
        // Building the tables costs more than measuring: kept while the model stays the same.
        if measurers.as_ref().is_none_or(|(k, _)| *k != intrinsics) {
            *measurers = Measurer::new(&intrinsics, MeasureConfig::default())
                .ok()
                .map(|m| (intrinsics, m));
        }
        if let Some((_, measurer)) = measurers.as_mut() {
            let _ = measurer.measure(&frame.depth);
        }
    }
}

/// A few random edits: byte replacements, insertions, deletions, a truncation, a run of one
/// byte (long numbers, long lines), or a number swapped for an extreme one.
fn mutate(base: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut bytes = base.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        let at = if bytes.is_empty() {
            0
        } else {
            rng.random_range(0..bytes.len())
        };
        match rng.random_range(0..10) {
            0..=3 if !bytes.is_empty() => bytes[at] = rng.random(),
            4 => bytes.insert(at, rng.random()),
            5 if !bytes.is_empty() => {
                bytes.remove(at);
            }
            6 => bytes.truncate(at),
            7 => {
                let run = [b'9', b'0', b'e', b'-', b',', b'\n', b'"', b'['];
                let b = run[rng.random_range(0..run.len())];
                let n = rng.random_range(1..2000);
                bytes.splice(at..at, std::iter::repeat_n(b, n));
            }
            _ => {
                let extreme: [&[u8]; 6] = [b"1e300", b"1e-300", b"-1e12", b"0", b"16384", b"nan"];
                let e = extreme[rng.random_range(0..extreme.len())];
                bytes.splice(at..at, e.iter().copied());
            }
        }
    }
    bytes
}

/// The process's peak resident set, kB (Linux `VmHWM`; 0 where unknown).
fn peak_rss_kb() -> u64 {
    fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1).map(str::to_owned))
        })
        .and_then(|kb| kb.parse().ok())
        .unwrap_or(0)
}
