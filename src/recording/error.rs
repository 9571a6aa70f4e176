//! The one error type of the recording boundary. Every variant names the file it is about and,
//! where it applies, the line or field and what was expected, so a line engineer can fix the
//! recording without reading code.

use std::path::PathBuf;

use crate::toml_file::quote_prefix;

/// Everything that can be wrong with a recorded session, on reading or writing.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The file system refused an operation.
    #[error("{}: {cause}", path.display())]
    Io {
        /// The file or directory the operation was on.
        path: PathBuf,
        /// What the operating system said.
        cause: std::io::Error,
    },
    /// The directory has no `session.toml`.
    #[error("{}: no manifest found (a recording is a directory with session.toml and frames.csv)", path.display())]
    ManifestMissing {
        /// The manifest path that was looked for.
        path: PathBuf,
    },
    /// `session.toml` is not valid TOML or does not fit the schema (missing or unknown key,
    /// wrong type). The message from the TOML parser carries line and column.
    #[error("{}: {message}", path.display())]
    ManifestSyntax {
        /// The manifest.
        path: PathBuf,
        /// The parser's description, with line, column and the offending key.
        message: String,
    },
    /// A manifest field has a value outside what the format allows.
    #[error("{}: field `{field}`: {expected}, found {found}", path.display())]
    ManifestField {
        /// The manifest.
        path: PathBuf,
        /// Dotted key, e.g. `depth.unit_mm`.
        field: String,
        /// What the format requires.
        expected: String,
        /// What the file holds.
        found: String,
    },
    /// `frames.csv` is missing or its header does not start with the required columns.
    #[error("{}: line 1: header must start with `index,timestamp_us,depth,color`, found `{found}`", path.display())]
    IndexHeader {
        /// The index file.
        path: PathBuf,
        /// The header as found.
        found: String,
    },
    /// A row of `frames.csv` is malformed.
    #[error("{}: line {line}: column `{column}`: {expected}, found `{found}`", path.display())]
    IndexRow {
        /// The index file.
        path: PathBuf,
        /// 1-based line number in the file.
        line: u64,
        /// The column at fault.
        column: String,
        /// What the format requires.
        expected: String,
        /// What the row holds.
        found: String,
    },
    /// The CSV layer itself failed (unterminated quote, wrong field count, invalid UTF-8).
    #[error("{}: line {line}: {message}", path.display())]
    IndexCsv {
        /// The index file.
        path: PathBuf,
        /// 1-based line number, 0 when unknown.
        line: u64,
        /// The CSV reader's description.
        message: String,
    },
    /// A frame file named by the index does not exist.
    #[error("{}: line {line}: frame file {} does not exist", index.display(), shown(frame))]
    FrameMissing {
        /// The index file.
        index: PathBuf,
        /// 1-based line in the index that names the frame.
        line: u64,
        /// The missing file.
        frame: PathBuf,
    },
    /// What the index names as a frame file exists but is no file, or cannot be looked at.
    #[error("{}: line {line}: frame file {} {problem}", index.display(), shown(frame))]
    FrameUnusable {
        /// The index file.
        index: PathBuf,
        /// 1-based line in the index that names the frame.
        line: u64,
        /// The path named.
        frame: PathBuf,
        /// What it is instead, e.g. "is a directory, not a file".
        problem: String,
    },
    /// The index has its header but no frame row.
    #[error("{}: the index lists no frame (a recording holds at least one)", path.display())]
    NoFrames {
        /// The index file.
        path: PathBuf,
    },
    /// An image could not be decoded (truncated, corrupt, not a PNG/JPEG).
    #[error("{}: cannot decode image: {message}", path.display())]
    ImageDecode {
        /// The image file.
        path: PathBuf,
        /// The decoder's description.
        message: String,
    },
    /// An image decoded, but is not the pixel format the format requires.
    #[error("{}: expected {expected}, found {found}", path.display())]
    ImageFormat {
        /// The image file.
        path: PathBuf,
        /// The required format, e.g. "16-bit single-channel PNG".
        expected: String,
        /// The format found.
        found: String,
    },
    /// An image's size disagrees with the manifest.
    #[error("{}: image is {found_width}×{found_height}, but the manifest says {expected_width}×{expected_height}", path.display())]
    ImageSize {
        /// The image file.
        path: PathBuf,
        /// Width from the manifest.
        expected_width: u32,
        /// Height from the manifest.
        expected_height: u32,
        /// Width of the image.
        found_width: u32,
        /// Height of the image.
        found_height: u32,
    },
    /// The writer was handed something it cannot store.
    #[error("{}: {message}", path.display())]
    Write {
        /// Where it was to be written.
        path: PathBuf,
        /// Why it cannot be.
        message: String,
    },
}

/// Most characters of a path from the index an error shows; the rest is the index's content,
/// which may be anything.
const PATH_CHARS: usize = 256;

/// A frame path as an error shows it: cut to [`PATH_CHARS`].
fn shown(path: &std::path::Path) -> String {
    quote_prefix(&path.display().to_string(), PATH_CHARS).into_owned()
}

impl RecordingError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            cause: source,
        }
    }
}
