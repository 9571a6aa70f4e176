//! Recorded sessions (`../shared/docs/recording-format.md`, version 1): 16-bit depth PNGs,
//! optional colour, a TOML manifest and a CSV index. This module owns the on-disk format — the
//! streaming reader the replay backend stands on, and the writer `synth` and `record` use.

mod error;
mod images;
mod manifest;
mod reader;
mod writer;

pub use error::RecordingError;
pub use images::{
    PngCompression, decode_depth_bytes, read_color_image, read_depth_png, write_depth_png,
    write_rgb_png,
};
pub use manifest::{
    ColorModel, DepthModel, DeviceInfo, FORMAT_NAME, FORMAT_VERSION, MAX_FRAME_PIXELS,
    MAX_IMAGE_SIDE, Manifest, UNIT_MM_RANGE, intrinsics_problem,
};
pub use reader::{Frames, IndexEntries, IndexEntry, LONG_GAP_US, RecordedFrame, Recording};
pub use writer::{RecordingWriter, WriterOptions};

/// The manifest's file name inside a recording.
pub const MANIFEST_FILE: &str = "session.toml";
/// The frame index's file name inside a recording.
pub const INDEX_FILE: &str = "frames.csv";
/// The columns every index starts with, in this order.
pub const REQUIRED_COLUMNS: [&str; 4] = ["index", "timestamp_us", "depth", "color"];
/// The optional index column of the belt's cumulative travel at the frame's capture time, mm
/// (an encoder's reading; `synth` writes it with `--belt-mm`). Found by name among the extra
/// columns, wherever it stands.
pub const BELT_COLUMN: &str = "belt_mm";
/// The optional index column of a colour frame's own capture time, µs on the clock of
/// `timestamp_us` (a UVC colour camera is not triggered with depth). Found by name.
pub const COLOR_TIMESTAMP_COLUMN: &str = "color_timestamp_us";
/// Ground-truth columns written by `synth` (empty when no whole piece is in view).
pub const TRUTH_COLUMNS: [&str; 3] = ["true_length_mm", "true_width_mm", "true_thickness_mm"];
