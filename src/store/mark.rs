//! The store's high-water mark: a small side file (`FILE.seq`) beside the SQLite file that
//! holds the last row id, `result_seq` and `piece_no` ever numbered, so that a lost `-wal`, a
//! truncated or damaged file, or a store removed while the mark stays can never make the
//! daemon number a result again with a seq or row id it has already shown; and the newest row
//! that left the PLC's FIFO (acknowledged, dropped or cleared) with the last acknowledged seq,
//! so that rows surviving such a loss are never shown to the PLC again once it took them.
//!
//! The file is [`FILE_LEN`] bytes, written out in full (real blocks, not a hole) when it is
//! made, and afterwards only overwritten in place (`pwrite` + `fdatasync`), so on a full disk
//! it still takes every write on file systems that overwrite in place (ext4, xfs). It holds
//! two slots [`SLOT_STRIDE`] bytes apart, written alternately with a generation count and a
//! checksum: a write torn by a power cut spoils at most the slot being written, and the other
//! still holds the mark before it.

use std::fs::{File, OpenOptions};
use std::io::Read;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

/// The file's length: two slots, each in a sector of its own.
pub const FILE_LEN: u64 = 1024;
/// Where slot 1 starts (slot 0 at 0).
const SLOT_STRIDE: u64 = 512;
/// A slot's bytes: magic, generation, row id, seq, seq-present, pad, piece_no, retired row id,
/// acknowledged row id, acknowledged seq, pad, checksum.
const SLOT_LEN: usize = 64;
/// Where the checksum starts (it covers the bytes before it).
const SUM_AT: usize = 56;
/// Identifies a slot (and the layout's version).
const MAGIC: &[u8; 8] = b"TGMARK02";
/// The first layout (no FIFO fields, checksum at 32): still read, never written.
const MAGIC_1: &[u8; 8] = b"TGMARK01";
/// Where version 1's checksum starts.
const SUM_AT_1: usize = 32;

/// What the mark holds: the newest result ever numbered.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Watermark {
    /// The highest row id given to a result (stored or not).
    pub last_row_id: i64,
    /// The last `result_seq` used; `None` before the first result.
    pub last_seq: Option<u16>,
    /// The `piece_no` of that result.
    pub last_piece_no: u32,
    /// The newest row that left the PLC's FIFO (acknowledged, dropped unread or cleared), 0
    /// when none is known: rows up to it are never waiting again (the FIFO leaves in order).
    pub retired_row_id: i64,
    /// The newest row the PLC acknowledged, 0 when none is known.
    pub acked_row_id: i64,
    /// Its `result_seq` (the acknowledge the PLC is shown back).
    pub acked_seq: u16,
}

/// What [`Mark::open`] found in the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Found {
    /// No file, or one made but never written: nothing was numbered with it.
    Nothing,
    /// The newest intact slot.
    Mark(Watermark),
    /// The file holds bytes but no intact slot (what was wrong).
    Damaged(String),
}

/// The open side file.
#[derive(Debug)]
pub struct Mark {
    file: File,
    path: PathBuf,
    generation: u64,
    last: Option<Watermark>,
}

impl Mark {
    /// The side file of the store at `store`.
    pub fn path_for(store: &Path) -> PathBuf {
        PathBuf::from(format!("{}.seq", store.display()))
    }

    /// Opens (or makes, at its full length) the side file of the store at `store`.
    pub fn open(store: &Path) -> std::io::Result<(Self, Found)> {
        let path = Self::path_for(store);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)?;
        let mut bytes = Vec::with_capacity(FILE_LEN as usize);
        (&mut file).take(FILE_LEN).read_to_end(&mut bytes)?;
        let found_len = bytes.len();
        let slots = [0, SLOT_STRIDE as usize].map(|at| parse(bytes.get(at..at + SLOT_LEN)));
        let newest = slots
            .iter()
            .flatten()
            .max_by_key(|(generation, _)| *generation);
        let found = match newest {
            Some(&(_, mark)) => Found::Mark(mark),
            None if bytes.iter().all(|b| *b == 0) => Found::Nothing,
            None => Found::Damaged(format!(
                "{} bytes, no intact slot (checksums fail)",
                found_len
            )),
        };
        if (found_len as u64) < FILE_LEN {
            // Real zeros, not `set_len`'s hole: the blocks are allocated now, while there is
            // room, so that later overwrites need none.
            let zeros = vec![0u8; FILE_LEN as usize - found_len];
            file.write_all_at(&zeros, found_len as u64)?;
            file.sync_all()?;
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                // The new name durable too (a power cut right after must not lose the file).
                File::open(dir)?.sync_all()?;
            }
        }
        let generation = newest.map_or(0, |(generation, _)| *generation);
        let last = match found {
            Found::Mark(mark) => Some(mark),
            _ => None,
        };
        Ok((
            Self {
                file,
                path,
                generation,
                last,
            },
            found,
        ))
    }

    /// The side file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The mark as last read or written (`None`: the file holds none).
    pub fn last(&self) -> Option<Watermark> {
        self.last
    }

    /// Overwrites the older slot with `mark` and waits for it to reach the disk. Writing the
    /// mark it already holds does nothing.
    pub fn write(&mut self, mark: Watermark) -> std::io::Result<()> {
        if self.last == Some(mark) {
            return Ok(());
        }
        let generation = self.generation + 1;
        let slot = encode(generation, &mark);
        self.file
            .write_all_at(&slot, (generation % 2) * SLOT_STRIDE)?;
        self.file.sync_data()?;
        self.generation = generation;
        self.last = Some(mark);
        Ok(())
    }
}

fn encode(generation: u64, mark: &Watermark) -> [u8; SLOT_LEN] {
    let mut slot = [0u8; SLOT_LEN];
    slot[0..8].copy_from_slice(MAGIC);
    slot[8..16].copy_from_slice(&generation.to_le_bytes());
    slot[16..24].copy_from_slice(&mark.last_row_id.to_le_bytes());
    slot[24..26].copy_from_slice(&mark.last_seq.unwrap_or(0).to_le_bytes());
    slot[26] = u8::from(mark.last_seq.is_some());
    slot[28..32].copy_from_slice(&mark.last_piece_no.to_le_bytes());
    slot[32..40].copy_from_slice(&mark.retired_row_id.to_le_bytes());
    slot[40..48].copy_from_slice(&mark.acked_row_id.to_le_bytes());
    slot[48..50].copy_from_slice(&mark.acked_seq.to_le_bytes());
    let sum = checksum(&slot[..SUM_AT]);
    slot[SUM_AT..SLOT_LEN].copy_from_slice(&sum.to_le_bytes());
    slot
}

/// An intact slot's generation and mark (either layout; version 1 knows no FIFO fields).
fn parse(slot: Option<&[u8]>) -> Option<(u64, Watermark)> {
    let slot = slot?;
    let word =
        |range: std::ops::Range<usize>| -> Option<[u8; 8]> { slot.get(range)?.try_into().ok() };
    let sum_at = match slot.get(0..8)? {
        m if m == MAGIC => SUM_AT,
        m if m == MAGIC_1 => SUM_AT_1,
        _ => return None,
    };
    if u64::from_le_bytes(word(sum_at..sum_at + 8)?) != checksum(slot.get(..sum_at)?) {
        return None;
    }
    let generation = u64::from_le_bytes(word(8..16)?);
    let last_row_id = i64::from_le_bytes(word(16..24)?);
    let seq = u16::from_le_bytes(slot.get(24..26)?.try_into().ok()?);
    let piece_no = u32::from_le_bytes(slot.get(28..32)?.try_into().ok()?);
    let mut mark = Watermark {
        last_row_id,
        last_seq: (*slot.get(26)? != 0).then_some(seq),
        last_piece_no: piece_no,
        ..Watermark::default()
    };
    if sum_at == SUM_AT {
        mark.retired_row_id = i64::from_le_bytes(word(32..40)?);
        mark.acked_row_id = i64::from_le_bytes(word(40..48)?);
        mark.acked_seq = u16::from_le_bytes(slot.get(48..50)?.try_into().ok()?);
    }
    Some((generation, mark))
}

/// CRC-32 of the slot's bytes (in a 64-bit field): enough to tell a torn or foreign slot from
/// a written one.
fn checksum(bytes: &[u8]) -> u64 {
    u64::from(crc32fast::hash(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mark(row: i64, seq: u16) -> Watermark {
        Watermark {
            last_row_id: row,
            last_seq: Some(seq),
            last_piece_no: row as u32,
            retired_row_id: row - 1,
            acked_row_id: row - 2,
            acked_seq: seq.wrapping_sub(2),
        }
    }

    #[test]
    fn the_mark_is_made_full_length_and_reads_back_the_newest_slot() {
        let dir = tempfile::tempdir().expect("tempdir");
        let store = dir.path().join("t.db");
        let (mut m, found) = Mark::open(&store).expect("open");
        assert_eq!(found, Found::Nothing);
        assert_eq!(
            std::fs::metadata(m.path()).expect("meta").len(),
            FILE_LEN,
            "allocated at open"
        );
        for k in 1..=5 {
            m.write(mark(k, k as u16)).expect("write");
        }
        drop(m);
        let (_, found) = Mark::open(&store).expect("open");
        assert_eq!(found, Found::Mark(mark(5, 5)));
    }

    #[test]
    fn a_torn_slot_leaves_the_other_and_garbage_is_damage() {
        let dir = tempfile::tempdir().expect("tempdir");
        let store = dir.path().join("t.db");
        let (mut m, _) = Mark::open(&store).expect("open");
        m.write(mark(1, 1)).expect("write"); // slot 1
        m.write(mark(2, 2)).expect("write"); // slot 0
        let path = m.path().to_owned();
        drop(m);
        // Tear slot 0 (the newest): the older one stands.
        let mut bytes = std::fs::read(&path).expect("read");
        bytes[20] ^= 0xff;
        std::fs::write(&path, &bytes).expect("write");
        assert_eq!(Mark::open(&store).expect("open").1, Found::Mark(mark(1, 1)));
        // Both spoilt: damage, not nothing.
        bytes[SLOT_STRIDE as usize + 20] ^= 0xff;
        std::fs::write(&path, &bytes).expect("write");
        assert!(matches!(
            Mark::open(&store).expect("open").1,
            Found::Damaged(_)
        ));
    }

    #[test]
    fn a_mark_of_the_first_layout_is_still_read() {
        let dir = tempfile::tempdir().expect("tempdir");
        let store = dir.path().join("t.db");
        // Version 1's slot, as the previous release wrote it: no FIFO fields.
        let mut slot = [0u8; 40];
        slot[0..8].copy_from_slice(MAGIC_1);
        slot[8..16].copy_from_slice(&3u64.to_le_bytes());
        slot[16..24].copy_from_slice(&9i64.to_le_bytes());
        slot[24..26].copy_from_slice(&9u16.to_le_bytes());
        slot[26] = 1;
        slot[28..32].copy_from_slice(&9u32.to_le_bytes());
        let sum = checksum(&slot[..32]);
        slot[32..40].copy_from_slice(&sum.to_le_bytes());
        let mut bytes = vec![0u8; FILE_LEN as usize];
        bytes[SLOT_STRIDE as usize..SLOT_STRIDE as usize + 40].copy_from_slice(&slot);
        std::fs::write(Mark::path_for(&store), &bytes).expect("write");
        let (mut m, found) = Mark::open(&store).expect("open");
        let old = Watermark {
            last_row_id: 9,
            last_seq: Some(9),
            last_piece_no: 9,
            ..Watermark::default()
        };
        assert_eq!(found, Found::Mark(old));
        // The next write goes to the other slot in the new layout, and wins.
        m.write(mark(10, 10)).expect("write");
        drop(m);
        assert_eq!(
            Mark::open(&store).expect("open").1,
            Found::Mark(mark(10, 10))
        );
    }
}
