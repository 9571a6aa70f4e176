//! What happens to a published piece's view after its verdict is out: it becomes the daemon's
//! last one (for the status page), and, with `[evidence]`, a failed piece (and every n-th
//! passed one) goes to the evidence writer thread, which writes the measurement report PNG and
//! the top-face PLY of the frame the verdict rests on, links them from the history row, and
//! keeps the directory under its size cap by deleting the oldest first.
//!
//! The worker never waits here: the channel to the writer is bounded and a piece offered while
//! it is full is skipped and counted. File names start with the frame's UTC time (so name order
//! is age order) and carry the run id, the seq and the row id, so they never collide across
//! restarts: `20261215T081500.123456Z_<run id>_seq00042_row1234_fail_report.png` and
//! `…_top.ply`. Only files named so are ever counted or deleted.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex, PoisonError};

use crate::config::EvidenceSettings;
use crate::store::Evidence;

use super::journal::StoreJournal;
use super::view::{DetailMeasurer, PieceView};

/// Views waiting for the writer at most; more are skipped (a burst of failures while the disk
/// is slow must not hold the worker).
const QUEUE_DEPTH: usize = 16;
/// Of the pieces skipped for a full queue, one in this many is logged.
const SKIPS_LOGGED_EVERY: u64 = 100;
/// The suffixes of the two files kept per piece.
const REPORT_SUFFIX: &str = "_report.png";
const CLOUD_SUFFIX: &str = "_top.ply";

/// The last piece's view, as the daemon hands it out.
pub(super) type LastView = Arc<Mutex<Option<Arc<PieceView>>>>;

/// The worker's end: where each view goes.
pub(super) struct Views {
    /// The daemon's last piece.
    pub last: LastView,
    /// Measures kept frames again for their pictures.
    pub measurer: DetailMeasurer,
    /// The evidence writer's queue, with `[evidence]`.
    pub evidence: Option<EvidenceQueue>,
}

impl Views {
    /// Makes `view` the last one and offers it to the evidence writer.
    pub fn publish(&mut self, view: Arc<PieceView>) {
        *self.last.lock().unwrap_or_else(PoisonError::into_inner) = Some(view.clone());
        if let Some(queue) = &mut self.evidence {
            queue.offer(view);
        }
    }
}

/// The bounded queue to the writer and the choice of what to keep.
pub(super) struct EvidenceQueue {
    sender: SyncSender<Arc<PieceView>>,
    /// Keep every n-th passed piece (0: none).
    every_nth_pass: u64,
    /// Passed pieces seen so far.
    passes: u64,
    /// Pieces skipped because the writer was behind.
    skipped: Arc<AtomicU64>,
}

impl EvidenceQueue {
    /// Hands a failed piece, or every n-th passed one, to the writer; never blocks.
    fn offer(&mut self, view: Arc<PieceView>) {
        if view.record.pass {
            self.passes += 1;
            if self.every_nth_pass == 0 || !self.passes.is_multiple_of(self.every_nth_pass) {
                return;
            }
        }
        let seq = view.record.seq;
        match self.sender.try_send(view) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => {
                let skipped = self.skipped.fetch_add(1, Ordering::Relaxed);
                if skipped.is_multiple_of(SKIPS_LOGGED_EVERY) {
                    tracing::warn!(
                        seq,
                        skipped = skipped + 1,
                        "evidence writer behind: this piece's report and cloud are not kept"
                    );
                }
            }
            Err(TrySendError::Disconnected(_)) => {}
        }
    }
}

/// The writer thread and the worker's end of its queue.
pub(super) struct EvidenceWriter {
    /// For [`Views::evidence`].
    pub queue: EvidenceQueue,
    /// Ends when the queue's sender is dropped (the worker ended) and the queue is written.
    pub thread: std::thread::JoinHandle<()>,
}

/// Files kept in the directory, oldest first, and their bytes.
#[derive(Debug, Default)]
struct Kept {
    files: VecDeque<(PathBuf, u64)>,
    bytes: u64,
}

/// Creates the directory, counts the evidence already in it and starts the writer.
pub(super) fn start(
    config: &EvidenceSettings,
    journal: Option<StoreJournal>,
) -> std::io::Result<EvidenceWriter> {
    let dir = config.dir.clone();
    std::fs::create_dir_all(&dir)?;
    let kept = scan(&dir)?;
    tracing::info!(
        dir = %dir.display(),
        files = kept.files.len(),
        mb = kept.bytes / 1_000_000,
        max_mb = config.max_mb,
        every_nth_pass = config.every_nth_pass,
        "keeping evidence of failed pieces"
    );
    let (sender, receiver) = std::sync::mpsc::sync_channel(QUEUE_DEPTH);
    let cap = config.max_mb.saturating_mul(1_000_000);
    let thread = std::thread::Builder::new()
        .name("evidence".into())
        .spawn(move || write_all(&receiver, &dir, cap, journal.as_ref(), kept))?;
    Ok(EvidenceWriter {
        queue: EvidenceQueue {
            sender,
            every_nth_pass: config.every_nth_pass,
            passes: 0,
            skipped: Arc::default(),
        },
        thread,
    })
}

/// Whether `name` is one of the files this module writes.
fn is_evidence(name: &str) -> bool {
    name.starts_with(|c: char| c.is_ascii_digit())
        && (name.ends_with(REPORT_SUFFIX) || name.ends_with(CLOUD_SUFFIX))
}

/// The evidence files in `dir`, oldest (by name) first.
fn scan(dir: &Path) -> std::io::Result<Kept> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let name = entry.file_name();
        if is_evidence(&name.to_string_lossy()) && entry.file_type()?.is_file() {
            files.push((entry.path(), entry.metadata()?.len()));
        }
    }
    files.sort();
    let bytes = files.iter().map(|(_, b)| b).sum();
    Ok(Kept {
        files: files.into(),
        bytes,
    })
}

fn write_all(
    receiver: &Receiver<Arc<PieceView>>,
    dir: &Path,
    cap: u64,
    journal: Option<&StoreJournal>,
    mut kept: Kept,
) {
    while let Ok(view) = receiver.recv() {
        match write_one(&view, dir) {
            Ok(written) => {
                let evidence = Evidence {
                    report: Some(written[0].0.display().to_string()),
                    cloud: Some(written[1].0.display().to_string()),
                };
                if let Some(journal) = journal
                    && view.record.id > 0
                {
                    journal.set_evidence(view.record.id, &evidence);
                }
                for file in written {
                    kept.bytes += file.1;
                    kept.files.push_back(file);
                }
                enforce_cap(&mut kept, cap, journal);
            }
            Err((path, err)) => tracing::error!(
                seq = view.record.seq,
                "evidence not written to {}: {err}",
                path.display()
            ),
        }
    }
}

/// The file stem of a piece's evidence.
fn stem(view: &PieceView) -> String {
    let record = &view.record;
    let time: String = record
        .time
        .chars()
        .filter(|c| *c != '-' && *c != ':')
        .collect();
    format!(
        "{time}_{}_seq{:05}_row{}_{}",
        record.run_id,
        record.seq,
        record.id,
        if record.pass { "pass" } else { "fail" }
    )
}

/// Writes the report and the cloud; their paths and sizes.
fn write_one(view: &PieceView, dir: &Path) -> Result<[(PathBuf, u64); 2], (PathBuf, String)> {
    let stem = stem(view);
    let report = dir.join(format!("{stem}{REPORT_SUFFIX}"));
    let cloud = dir.join(format!("{stem}{CLOUD_SUFFIX}"));
    let png = view
        .report_png()
        .map_err(|err| (report.clone(), err.to_string()))?;
    std::fs::write(&report, &png).map_err(|err| (report.clone(), err.to_string()))?;
    crate::formats::ply::write_ply(&cloud, view.top_face(), Some([40, 200, 40]))
        .map_err(|err| (cloud.clone(), err.to_string()))?;
    let size = |path: &Path| std::fs::metadata(path).map_or(0, |m| m.len());
    Ok([
        (report.clone(), size(&report)),
        (cloud.clone(), size(&cloud)),
    ])
}

/// Deletes the oldest files until the directory is under `cap`, and unlinks their rows.
fn enforce_cap(kept: &mut Kept, cap: u64, journal: Option<&StoreJournal>) {
    while kept.bytes > cap {
        let Some((path, bytes)) = kept.files.pop_front() else {
            break;
        };
        kept.bytes = kept.bytes.saturating_sub(bytes);
        match std::fs::remove_file(&path) {
            Ok(()) => {}
            // The retention pruner may have deleted it with its row.
            Err(err) if err.kind() == std::io::ErrorKind::NotFound => {}
            Err(err) => tracing::warn!("evidence {} not deleted: {err}", path.display()),
        }
        if let Some(journal) = journal
            && let Some(row) = row_of(&path)
        {
            journal.set_evidence(row, &Evidence::default());
        }
    }
}

/// The row id a file name carries.
fn row_of(path: &Path) -> Option<i64> {
    let name = path.file_name()?.to_str()?;
    let at = name.find("_row")? + 4;
    let digits: String = name[at..]
        .chars()
        .take_while(char::is_ascii_digit)
        .collect();
    digits.parse().ok().filter(|id| *id > 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_row_id_is_read_back_from_a_name_and_only_our_files_count() {
        let name = "20261215T081500.123456Z_0190-ab_seq00042_row1234_fail_report.png";
        assert_eq!(row_of(Path::new(name)), Some(1234));
        assert!(is_evidence(name));
        assert!(!is_evidence("notes.txt") && !is_evidence("x_report.png"));
        assert_eq!(row_of(Path::new("2026_b_seq00001_row0_pass_top.ply")), None);
    }
}
