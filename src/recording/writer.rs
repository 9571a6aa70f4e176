//! Writing a recorded session. The manifest goes down first, so that even a recording cut short
//! by a crash is a readable recording of the frames written so far (the index is flushed per row).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use super::images::{PngCompression, write_depth_png, write_rgb_png};
use super::{INDEX_FILE, MANIFEST_FILE, Manifest, REQUIRED_COLUMNS, RecordingError};
use crate::frame::{ColorFrame, DepthFrame};

/// How a writer treats the target directory and its images.
#[derive(Debug, Clone, Copy, Default)]
pub struct WriterOptions {
    /// Replace an existing recording in the directory instead of refusing.
    pub overwrite: bool,
    /// Depth/colour PNG compression.
    pub compression: PngCompression,
}

/// Writes one recording, frame by frame.
pub struct RecordingWriter {
    dir: PathBuf,
    /// The manifest, kept to check every frame against it.
    manifest: Manifest,
    /// `frames.csv`.
    index: csv::Writer<BufWriter<File>>,
    /// Number of metadata values every frame must bring.
    extra_columns: usize,
    /// Index of the next frame.
    next_index: u64,
    /// Timestamp of the previous frame, to refuse time running backwards.
    last_timestamp: Option<u64>,
    /// PNG compression for images.
    compression: PngCompression,
}

impl RecordingWriter {
    /// Creates the directory layout, writes the manifest and the index header.
    pub fn create(
        dir: impl AsRef<Path>,
        manifest: &Manifest,
        extra_columns: &[&str],
        options: WriterOptions,
    ) -> Result<Self, RecordingError> {
        let dir = dir.as_ref().to_owned();
        let manifest_path = dir.join(MANIFEST_FILE);
        manifest.validate(&manifest_path)?;
        if manifest_path.exists() {
            if !options.overwrite {
                return Err(RecordingError::Write {
                    path: dir,
                    message: "a recording already exists here (use --force to replace it)"
                        .to_owned(),
                });
            }
            for sub in ["depth", "color"] {
                let path = dir.join(sub);
                if path.exists() {
                    std::fs::remove_dir_all(&path).map_err(|e| RecordingError::io(path, e))?;
                }
            }
        }
        for column in extra_columns {
            if REQUIRED_COLUMNS.contains(column) || column.contains([',', '"', '\n']) {
                return Err(RecordingError::Write {
                    path: dir.join(INDEX_FILE),
                    message: format!("`{column}` cannot be a metadata column name"),
                });
            }
        }
        std::fs::create_dir_all(dir.join("depth"))
            .map_err(|e| RecordingError::io(dir.join("depth"), e))?;
        if manifest.color.is_some() {
            std::fs::create_dir_all(dir.join("color"))
                .map_err(|e| RecordingError::io(dir.join("color"), e))?;
        }
        let text = manifest.to_toml().map_err(|err| RecordingError::Write {
            path: manifest_path.clone(),
            message: err.to_string(),
        })?;
        std::fs::write(&manifest_path, text).map_err(|e| RecordingError::io(&manifest_path, e))?;
        let index_path = dir.join(INDEX_FILE);
        let file = File::create(&index_path).map_err(|e| RecordingError::io(&index_path, e))?;
        let mut index = csv::WriterBuilder::new().from_writer(BufWriter::new(file));
        let header: Vec<&str> = REQUIRED_COLUMNS
            .iter()
            .copied()
            .chain(extra_columns.iter().copied())
            .collect();
        index
            .write_record(&header)
            .map_err(|e| csv_write_error(&index_path, e))?;
        Ok(Self {
            dir,
            manifest: manifest.clone(),
            index,
            extra_columns: extra_columns.len(),
            next_index: 0,
            last_timestamp: None,
            compression: options.compression,
        })
    }

    /// Appends one frame; returns its index. The frame's own `index` is ignored (a recording
    /// always counts from 0) and its timestamp must not run backwards.
    pub fn write_frame(
        &mut self,
        depth: &DepthFrame,
        color: Option<&ColorFrame>,
        metadata: &[String],
    ) -> Result<u64, RecordingError> {
        self.check_frame(depth, metadata)?;
        let index = self.next_index;
        let depth_rel = format!("depth/{index:06}.png");
        write_depth_png(
            &self.dir.join(&depth_rel),
            depth.width(),
            depth.height(),
            depth.data(),
            self.compression,
        )?;
        let color_rel = self.write_color(index, color)?;
        let index_text = index.to_string();
        let timestamp_text = depth.timestamp_us().to_string();
        let row = [
            index_text.as_str(),
            timestamp_text.as_str(),
            depth_rel.as_str(),
            color_rel.as_str(),
        ]
        .into_iter()
        .chain(metadata.iter().map(String::as_str));
        let index_path = self.dir.join(INDEX_FILE);
        self.index
            .write_record(row)
            .map_err(|e| csv_write_error(&index_path, e))?;
        self.index
            .flush()
            .map_err(|e| RecordingError::io(&index_path, e))?;
        self.next_index += 1;
        self.last_timestamp = Some(depth.timestamp_us());
        Ok(index)
    }

    /// Refuses a frame the manifest does not describe, a metadata row of the wrong width and
    /// time running backwards.
    fn check_frame(&self, depth: &DepthFrame, metadata: &[String]) -> Result<(), RecordingError> {
        let refuse = |message: String| RecordingError::Write {
            path: self.dir.join(INDEX_FILE),
            message,
        };
        let model = &self.manifest.depth;
        let (width, height) = (model.intrinsics.width, model.intrinsics.height);
        if (depth.width(), depth.height()) != (width, height) || depth.unit_mm() != model.unit_mm {
            return Err(refuse(format!(
                "frame is {}×{} at {} mm/count, the manifest says {}×{} at {} mm/count",
                depth.width(),
                depth.height(),
                depth.unit_mm(),
                width,
                height,
                model.unit_mm
            )));
        }
        if metadata.len() != self.extra_columns {
            return Err(refuse(format!(
                "{} metadata values for {} columns",
                metadata.len(),
                self.extra_columns
            )));
        }
        if let Some(previous) = self.last_timestamp
            && depth.timestamp_us() < previous
        {
            return Err(refuse(format!(
                "timestamp {} µs is before the previous frame's {previous} µs",
                depth.timestamp_us()
            )));
        }
        Ok(())
    }

    /// Writes frame `index`'s colour image, if it has one; returns its path for the index
    /// (empty without colour).
    fn write_color(
        &self,
        index: u64,
        color: Option<&ColorFrame>,
    ) -> Result<String, RecordingError> {
        let refuse = |message: String| RecordingError::Write {
            path: self.dir.join(INDEX_FILE),
            message,
        };
        match (color, &self.manifest.color) {
            (Some(frame), Some(model)) => {
                if (frame.width(), frame.height()) != (model.width, model.height) {
                    return Err(refuse(format!(
                        "colour frame is {}×{}, the manifest says {}×{}",
                        frame.width(),
                        frame.height(),
                        model.width,
                        model.height
                    )));
                }
                let rel = format!("color/{index:06}.png");
                write_rgb_png(
                    &self.dir.join(&rel),
                    frame.width(),
                    frame.height(),
                    frame.rgb(),
                    self.compression,
                )?;
                Ok(rel)
            }
            (Some(_), None) => Err(refuse(
                "a colour frame was given but the manifest has no [color] section".to_owned(),
            )),
            (None, _) => Ok(String::new()),
        }
    }

    /// Number of frames written so far.
    pub fn frame_count(&self) -> u64 {
        self.next_index
    }

    /// Flushes the index and returns the recording directory.
    pub fn finish(mut self) -> Result<PathBuf, RecordingError> {
        let index_path = self.dir.join(INDEX_FILE);
        self.index
            .flush()
            .map_err(|e| RecordingError::io(&index_path, e))?;
        let file = self
            .index
            .into_inner()
            .map_err(|e| RecordingError::io(&index_path, std::io::Error::other(e.to_string())))?;
        file.into_inner()
            .map_err(|e| RecordingError::io(&index_path, e.into_error()))?
            .sync_all()
            .map_err(|e| RecordingError::io(&index_path, e))?;
        Ok(self.dir)
    }
}

fn csv_write_error(path: &Path, err: csv::Error) -> RecordingError {
    RecordingError::Write {
        path: path.to_owned(),
        message: err.to_string(),
    }
}
