//! Reading a recorded session: the manifest up front, then the frame index and images streamed
//! row by row, so a session of any length is replayed in constant memory.

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Component, Path, PathBuf};

use super::images::{read_color_image, read_depth_png};
use super::{
    BELT_COLUMN, COLOR_TIMESTAMP_COLUMN, INDEX_FILE, MANIFEST_FILE, Manifest, REQUIRED_COLUMNS,
    RecordingError,
};
use crate::frame::{ColorFrame, DepthFrame, Intrinsics};
use crate::toml_file::{InputKind, QUOTE_CHARS, ReadError, open_regular, quote_prefix};

/// Gaps between consecutive frames longer than this are reported on the later row
/// ([`IndexEntry::long_gap_us`]): one minute, far beyond any frame rate, short of a pause
/// no one would call one recording.
pub const LONG_GAP_US: u64 = 60_000_000;

/// An opened recording: its manifest is parsed and checked, its index header read.
#[derive(Debug, Clone)]
pub struct Recording {
    /// The recording directory; frame paths are relative to it.
    dir: PathBuf,
    /// The validated manifest.
    manifest: Manifest,
    /// Names of the per-frame metadata columns after the four required ones.
    extra_columns: Vec<String>,
}

/// One row of `frames.csv`, validated, images not yet decoded.
#[derive(Debug, Clone, PartialEq)]
pub struct IndexEntry {
    /// 1-based line in `frames.csv`, for error messages further down the line.
    pub line: u64,
    /// Frame index, 0, 1, 2 …
    pub index: u64,
    /// Capture time, µs since the start of the recording.
    pub timestamp_us: u64,
    /// The gap to the previous good row when it is longer than [`LONG_GAP_US`]: a warning
    /// (the format allows any gap, so the row is kept), for a replay not to sleep through it
    /// and for a report to name it.
    pub long_gap_us: Option<u64>,
    /// Depth image path, relative to the recording.
    pub depth: PathBuf,
    /// Colour image path, relative to the recording, when this frame has one.
    pub color: Option<PathBuf>,
    /// Values of the extra columns, in the order of [`Recording::extra_columns`].
    pub metadata: Vec<String>,
    /// The belt's cumulative travel at capture time, mm, when the index has a `belt_mm`
    /// column ([`BELT_COLUMN`]) and this row fills it.
    pub belt_mm: Option<f64>,
    /// The colour frame's own capture time, µs, when the index has a `color_timestamp_us`
    /// column ([`COLOR_TIMESTAMP_COLUMN`]) and this row fills it.
    pub color_timestamp_us: Option<u64>,
}

/// A decoded frame with its index row.
#[derive(Debug, Clone)]
pub struct RecordedFrame {
    /// The index row the frame came from (timestamp, metadata).
    pub entry: IndexEntry,
    /// The depth image.
    pub depth: DepthFrame,
    /// The colour image, when the row names one.
    pub color: Option<ColorFrame>,
}

impl Recording {
    /// Opens a recording directory: reads and validates the manifest and the index header.
    pub fn open(dir: impl AsRef<Path>) -> Result<Self, RecordingError> {
        let dir = dir.as_ref().to_owned();
        let manifest_path = dir.join(MANIFEST_FILE);
        let text = read_manifest_text(&manifest_path)?;
        let manifest = Manifest::parse(&text, &manifest_path)?;
        let mut reader = open_index(&dir)?;
        let index_path = dir.join(INDEX_FILE);
        let extra_columns = read_header(&mut reader, &index_path)?;
        // A row that fails to parse is still a frame (reported when it is reached); only an
        // index with nothing after its header is refused here.
        if let Ok(false) = reader.read_record(&mut csv::StringRecord::new()) {
            return Err(RecordingError::NoFrames { path: index_path });
        }
        Ok(Self {
            dir,
            manifest,
            extra_columns,
        })
    }

    /// The recording directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The validated manifest.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// The depth camera model.
    pub fn intrinsics(&self) -> Intrinsics {
        self.manifest.depth.intrinsics
    }

    /// Names of the metadata columns that follow the required four.
    pub fn extra_columns(&self) -> &[String] {
        &self.extra_columns
    }

    /// Position of a metadata column, for [`IndexEntry::metadata`].
    pub fn column(&self, name: &str) -> Option<usize> {
        self.extra_columns.iter().position(|c| c == name)
    }

    /// Whether the index carries the belt's travel (a `belt_mm` column, wherever it stands).
    pub fn has_belt_travel(&self) -> bool {
        self.column(BELT_COLUMN).is_some()
    }

    /// Streams the validated index rows without decoding any image. After a bad row the
    /// iterator goes on with the next one, so a caller may skip damage and keep replaying.
    pub fn entries(&self) -> Result<IndexEntries, RecordingError> {
        let index_path = self.dir.join(INDEX_FILE);
        let mut reader = open_index(&self.dir)?;
        read_header(&mut reader, &index_path)?;
        Ok(IndexEntries {
            dir: self.dir.clone(),
            index_path,
            records: reader.into_records(),
            expected_columns: REQUIRED_COLUMNS.len() + self.extra_columns.len(),
            belt_column: self.column(BELT_COLUMN).map(|k| REQUIRED_COLUMNS.len() + k),
            color_timestamp_column: self
                .column(COLOR_TIMESTAMP_COLUMN)
                .map(|k| REQUIRED_COLUMNS.len() + k),
            has_color: self.manifest.color.is_some(),
            next_index: 0,
            last_timestamp: None,
        })
    }

    /// Streams decoded frames in index order; an error for one frame does not end the stream.
    pub fn frames(&self) -> Result<Frames<'_>, RecordingError> {
        Ok(Frames {
            recording: self,
            entries: self.entries()?,
        })
    }

    /// Decodes the images of one index row.
    pub fn load(&self, entry: IndexEntry) -> Result<RecordedFrame, RecordingError> {
        let depth_model = &self.manifest.depth;
        let depth_path = self.dir.join(&entry.depth);
        let data = read_depth_png(
            &depth_path,
            depth_model.intrinsics.width,
            depth_model.intrinsics.height,
        )?;
        let depth = DepthFrame::new(
            depth_model.intrinsics.width,
            depth_model.intrinsics.height,
            depth_model.unit_mm,
            data,
            entry.index,
            entry.timestamp_us,
        )
        .map_err(|err| RecordingError::ImageFormat {
            path: depth_path,
            expected: format!("{} depth pixels", err.expected),
            found: format!("{} pixels", err.found),
        })?;
        let color = match (&entry.color, &self.manifest.color) {
            (Some(path), Some(model)) => Some(read_color_image(
                &self.dir.join(path),
                model.width,
                model.height,
            )?),
            _ => None,
        };
        Ok(RecordedFrame {
            depth,
            color,
            entry,
        })
    }
}

/// A manifest is a few kilobytes; one larger than this is not read into memory.
const MAX_MANIFEST_BYTES: u64 = InputKind::Manifest.cap();

fn read_manifest_text(path: &Path) -> Result<String, RecordingError> {
    // Opened as every file a configuration names: a FIFO or device is refused without
    // blocking on it.
    let file = match open_regular(path, InputKind::Manifest) {
        Ok((file, _)) => file,
        Err(ReadError::Io(err)) if err.kind() == std::io::ErrorKind::NotFound => {
            return Err(RecordingError::ManifestMissing {
                path: path.to_owned(),
            });
        }
        Err(err) => return Err(not_readable(path, err)),
    };
    let mut text = String::new();
    file.take(MAX_MANIFEST_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|err| RecordingError::io(path, err))?;
    if text.len() as u64 > MAX_MANIFEST_BYTES {
        return Err(RecordingError::ManifestSyntax {
            path: path.to_owned(),
            message: format!(
                "larger than {MAX_MANIFEST_BYTES} bytes; a manifest is a few kilobytes"
            ),
        });
    }
    Ok(text)
}

/// A recording's file that could not be opened, as an I/O error naming it.
fn not_readable(path: &Path, err: ReadError) -> RecordingError {
    match err {
        ReadError::Io(err) => RecordingError::io(path, err),
        other => RecordingError::io(
            path,
            std::io::Error::new(std::io::ErrorKind::InvalidInput, other.to_string()),
        ),
    }
}

fn open_index(dir: &Path) -> Result<csv::Reader<BufReader<File>>, RecordingError> {
    let path = dir.join(INDEX_FILE);
    let file = match open_regular(&path, InputKind::FrameIndex) {
        Ok((file, _)) => file,
        Err(ReadError::Io(err)) if err.kind() == std::io::ErrorKind::NotFound => {
            return Err(RecordingError::IndexHeader {
                path,
                found: "no such file".to_owned(),
            });
        }
        Err(err) => return Err(not_readable(&path, err)),
    };
    Ok(csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(BufReader::new(file)))
}

fn read_header(
    reader: &mut csv::Reader<BufReader<File>>,
    path: &Path,
) -> Result<Vec<String>, RecordingError> {
    let mut header = csv::StringRecord::new();
    let found = reader
        .read_record(&mut header)
        .map_err(|err| csv_error(path, &err))?;
    let fields: Vec<String> = header.iter().map(|f| f.trim().to_owned()).collect();
    if !found
        || fields.len() < REQUIRED_COLUMNS.len()
        || fields[..REQUIRED_COLUMNS.len()] != REQUIRED_COLUMNS
    {
        return Err(RecordingError::IndexHeader {
            path: path.to_owned(),
            found: if found {
                quote_prefix(&fields.join(","), QUOTE_CHARS).into_owned()
            } else {
                "an empty file".to_owned()
            },
        });
    }
    Ok(fields[REQUIRED_COLUMNS.len()..].to_vec())
}

fn csv_error(path: &Path, err: &csv::Error) -> RecordingError {
    RecordingError::IndexCsv {
        path: path.to_owned(),
        line: err.position().map_or(0, |p| p.line()),
        message: err.to_string(),
    }
}

/// Iterator over validated index rows; see [`Recording::entries`].
pub struct IndexEntries {
    /// Recording directory, to check that frame files exist.
    dir: PathBuf,
    /// `frames.csv`, for error messages.
    index_path: PathBuf,
    /// The CSV rows after the header.
    records: csv::StringRecordsIntoIter<BufReader<File>>,
    /// Column count every row must have.
    expected_columns: usize,
    /// Position of `belt_mm` in a row, when the header has it.
    belt_column: Option<usize>,
    /// Position of `color_timestamp_us` in a row, when the header has it.
    color_timestamp_column: Option<usize>,
    /// Whether the manifest declares colour, without which a colour path is an error.
    has_color: bool,
    /// The index the next row must carry.
    next_index: u64,
    /// Timestamp of the previous good row, for the non-decreasing check.
    last_timestamp: Option<u64>,
}

impl Iterator for IndexEntries {
    type Item = Result<IndexEntry, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        let record = match self.records.next()? {
            Ok(record) => record,
            Err(err) => return Some(Err(csv_error(&self.index_path, &err))),
        };
        let line = record.position().map_or(0, |p| p.line());
        Some(self.validate(&record, line))
    }
}

impl IndexEntries {
    fn validate(
        &mut self,
        record: &csv::StringRecord,
        line: u64,
    ) -> Result<IndexEntry, RecordingError> {
        let row_error = |column: &str, expected: &str, found: &str| RecordingError::IndexRow {
            path: self.index_path.clone(),
            line,
            column: column.to_owned(),
            expected: expected.to_owned(),
            found: quote_prefix(found, QUOTE_CHARS).into_owned(),
        };
        if record.len() != self.expected_columns {
            return Err(row_error(
                "*",
                &format!("{} columns as in the header", self.expected_columns),
                &format!(
                    "{} columns: {}",
                    record.len(),
                    record.iter().collect::<Vec<_>>().join(",")
                ),
            ));
        }
        let field = |i: usize| record.get(i).unwrap_or("").trim();
        let index: u64 = field(0)
            .parse()
            .map_err(|_| row_error("index", "a whole number", field(0)))?;
        if index != self.next_index {
            let expected = format!("{} (indices run 0, 1, 2 … without gaps)", self.next_index);
            self.next_index = index.saturating_add(1);
            return Err(row_error("index", &expected, field(0)));
        }
        self.next_index = index + 1;
        let timestamp_us: u64 = field(1)
            .parse()
            .map_err(|_| row_error("timestamp_us", "whole microseconds", field(1)))?;
        if let Some(previous) = self.last_timestamp
            && timestamp_us < previous
        {
            return Err(row_error(
                "timestamp_us",
                &format!("a value ≥ the previous row's {previous} (timestamps never decrease)"),
                field(1),
            ));
        }
        let long_gap_us = self
            .last_timestamp
            .map(|previous| timestamp_us - previous)
            .filter(|&gap| gap > LONG_GAP_US);
        self.last_timestamp = Some(timestamp_us);
        let depth = relative_path(field(2)).ok_or_else(|| {
            row_error(
                "depth",
                "a path inside the recording directory (required)",
                field(2),
            )
        })?;
        let color = match field(3) {
            "" => None,
            text if !self.has_color => {
                return Err(row_error(
                    "color",
                    "empty: the manifest has no [color] section",
                    text,
                ));
            }
            text => Some(relative_path(text).ok_or_else(|| {
                row_error(
                    "color",
                    "a path inside the recording directory or empty",
                    text,
                )
            })?),
        };
        // An empty cell is a frame without a reading (an encoder that had none yet).
        let belt_mm = match self.belt_column.map(field) {
            None | Some("") => None,
            Some(text) => Some(
                text.parse::<f64>()
                    .ok()
                    .filter(|mm| mm.is_finite())
                    .ok_or_else(|| {
                        row_error(
                            BELT_COLUMN,
                            "the belt's travel in mm (a finite number)",
                            text,
                        )
                    })?,
            ),
        };
        let color_timestamp_us = match self.color_timestamp_column.map(field) {
            None | Some("") => None,
            Some(text) => Some(text.parse::<u64>().map_err(|_| {
                row_error(
                    COLOR_TIMESTAMP_COLUMN,
                    "the colour frame's capture time in µs (a whole number)",
                    text,
                )
            })?),
        };
        for path in std::iter::once(&depth).chain(color.as_ref()) {
            self.check_frame_file(self.dir.join(path), line)?;
        }
        Ok(IndexEntry {
            line,
            index,
            timestamp_us,
            long_gap_us,
            depth,
            color,
            metadata: record
                .iter()
                .skip(REQUIRED_COLUMNS.len())
                .map(|f| f.trim().to_owned())
                .collect(),
            belt_mm,
            color_timestamp_us,
        })
    }
}

impl IndexEntries {
    /// That `frame` is a file; otherwise what it is, named.
    fn check_frame_file(&self, frame: PathBuf, line: u64) -> Result<(), RecordingError> {
        let unusable = |problem: String| RecordingError::FrameUnusable {
            index: self.index_path.clone(),
            line,
            frame: frame.clone(),
            problem,
        };
        match std::fs::metadata(&frame) {
            Ok(meta) if meta.is_file() => Ok(()),
            Ok(meta) if meta.is_dir() => Err(unusable("is a directory, not a file".to_owned())),
            Ok(_) => Err(unusable(
                "is not a regular file (a device, pipe or socket)".to_owned(),
            )),
            Err(err) if err.kind() == std::io::ErrorKind::NotFound => {
                Err(RecordingError::FrameMissing {
                    index: self.index_path.clone(),
                    line,
                    frame,
                })
            }
            Err(err) => Err(unusable(format!("cannot be read: {err}"))),
        }
    }
}

/// A path from the index, accepted only when it stays inside the recording.
fn relative_path(text: &str) -> Option<PathBuf> {
    if text.is_empty() {
        return None;
    }
    let path = PathBuf::from(text);
    path.components()
        .all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
        .then_some(path)
}

/// Iterator over decoded frames; see [`Recording::frames`].
pub struct Frames<'a> {
    /// The recording, for the manifest and directory.
    recording: &'a Recording,
    /// The index rows still to decode.
    entries: IndexEntries,
}

impl Iterator for Frames<'_> {
    type Item = Result<RecordedFrame, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        Some(
            self.entries
                .next()?
                .and_then(|entry| self.recording.load(entry)),
        )
    }
}

impl IndexEntry {
    /// The value of a metadata column, by position from [`Recording::column`]; `None` when empty.
    pub fn meta(&self, column: Option<usize>) -> Option<&str> {
        column
            .and_then(|i| self.metadata.get(i))
            .map(String::as_str)
            .filter(|v| !v.is_empty())
    }
}
