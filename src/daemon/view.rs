//! A published piece as a person looks at it: the frame its verdict rests on, that frame's
//! measurement, the piece's verdict and its history record, with the report picture and the
//! top-face cloud made from them on demand: the daemon's evidence of a verdict (the drawing
//! itself is `render`'s). The daemon hands out the last one for the status page and gives each
//! kept one to the evidence writer.
//!
//! The worker measures without the intermediate clouds (they cost time on every frame), so the
//! picture and the cloud are made by measuring the kept frame again with a [`DetailMeasurer`],
//! off the worker's path. A measurement depends only on the frame and the configuration (no
//! state is carried from frame to frame), so it is the worker's own.

use std::sync::{Arc, Mutex, OnceLock, PoisonError};

use nalgebra::Vector3;

use crate::frame::{DepthFrame, Intrinsics};
use crate::measure::{Detail, MeasureConfig, MeasureConfigError, Measurement, Measurer};
use crate::store::ResultRecord;
use crate::verdict::Verdict;

/// A measurer for the intermediate clouds of kept frames, shared by every [`PieceView`] of a
/// run. Built on first use (its tables cost as much memory as the worker's, 25 bytes a pixel),
/// behind one lock (its buffers are reused call to call).
#[derive(Clone)]
pub struct DetailMeasurer(Arc<LazyMeasurer>);

/// The camera model and configuration, and the measurer once built.
struct LazyMeasurer {
    intrinsics: Intrinsics,
    config: MeasureConfig,
    measurer: OnceLock<Option<Mutex<Measurer>>>,
}

impl std::fmt::Debug for DetailMeasurer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("DetailMeasurer")
    }
}

impl DetailMeasurer {
    /// A measurer like the worker's: the same camera model and configuration (checked here,
    /// so that the one built later cannot fail).
    pub fn new(intrinsics: &Intrinsics, config: MeasureConfig) -> Result<Self, MeasureConfigError> {
        config.check(intrinsics)?;
        Ok(Self(Arc::new(LazyMeasurer {
            intrinsics: *intrinsics,
            config,
            measurer: OnceLock::new(),
        })))
    }

    /// Measures `frame` again, keeping the intermediate clouds (no clouds if the measurer
    /// cannot be built). Blocking (a frame's measuring time): call it from a thread or
    /// `spawn_blocking`.
    pub fn detail(&self, frame: &DepthFrame) -> Detail {
        let lazy = &self.0;
        let measurer = lazy.measurer.get_or_init(|| {
            Measurer::new(&lazy.intrinsics, lazy.config.clone())
                .ok()
                .map(Mutex::new)
        });
        match measurer {
            Some(measurer) => {
                let mut measurer = measurer.lock().unwrap_or_else(PoisonError::into_inner);
                measurer.measure_detailed(frame).1
            }
            None => Detail::default(),
        }
    }
}

/// What went wrong making a picture of a piece.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// Encoding the PNG failed.
    #[error("report picture of piece {piece_no}: {message}")]
    Encode {
        /// The piece.
        piece_no: u32,
        /// The encoder's message.
        message: String,
    },
}

/// A published piece with the frame its verdict rests on.
#[derive(Debug)]
pub struct PieceView {
    /// The piece's history record (what the PLC saw, in mm and names).
    pub record: Arc<ResultRecord>,
    /// The frame the verdict rests on (`record.frame_id`).
    pub frame: Arc<DepthFrame>,
    /// That frame's measurement, as the worker made it.
    pub measurement: Measurement,
    /// The piece's verdict (from the dimensions fused over its frames); `None`: no recipe.
    pub verdict: Option<Verdict>,
    /// Measures the frame again for the pictures.
    measurer: DetailMeasurer,
    /// The frame measured again, once.
    detail: OnceLock<Detail>,
    /// The report PNG, encoded once.
    png: OnceLock<Vec<u8>>,
}

impl PieceView {
    /// A view of the piece `record` whose verdict rests on `frame` (measured as `measurement`).
    pub fn new(
        record: Arc<ResultRecord>,
        frame: Arc<DepthFrame>,
        measurement: Measurement,
        verdict: Option<Verdict>,
        measurer: DetailMeasurer,
    ) -> Self {
        Self {
            record,
            frame,
            measurement,
            verdict,
            measurer,
            detail: OnceLock::new(),
            png: OnceLock::new(),
        }
    }

    /// The frame's intermediate clouds (measured again the first time; blocking).
    pub fn detail(&self) -> &Detail {
        self.detail
            .get_or_init(|| self.measurer.detail(&self.frame))
    }

    /// The measurement report picture (`render::report`) as RGB: width, height, pixels. It
    /// carries the piece's record (its number, time, recipe, limits, verdict values and
    /// failure reason) as well as the shown frame's values.
    pub fn report_rgb(&self) -> (u32, u32, Vec<u8>) {
        let r = &self.record;
        let values: Vec<(&str, Option<f64>)> = r
            .values_mm
            .0
            .iter()
            .map(|(m, v)| (m.letter(), *v))
            .collect();
        let caption = crate::render::report::PieceCaption {
            piece_no: r.piece_no,
            seq: r.seq,
            time: &r.time,
            recipe: r.recipe.as_ref(),
            values_mm: &values,
            frames_used: r.frames_used,
            pass: r.pass,
            valid: r.valid,
            failures: &r.failures,
            flags: &r.flags,
        };
        crate::render::report::render_piece(&self.frame, &self.measurement, self.detail(), &caption)
    }

    /// The report picture as PNG bytes, made once and kept (blocking the first time: call it
    /// from `spawn_blocking`).
    pub fn report_png(&self) -> Result<Vec<u8>, ViewError> {
        if let Some(png) = self.png.get() {
            return Ok(png.clone());
        }
        let (width, height, rgb) = self.report_rgb();
        let png = encode_png(width, height, &rgb).map_err(|message| ViewError::Encode {
            piece_no: self.record.piece_no,
            message,
        })?;
        Ok(self.png.get_or_init(|| png).clone())
    }

    /// The top face's points after outlier removal (mm, camera frame), for a PLY.
    pub fn top_face(&self) -> &[Vector3<f64>] {
        &self.detail().top_kept
    }
}

/// RGB pixels as PNG bytes.
fn encode_png(width: u32, height: u32, rgb: &[u8]) -> Result<Vec<u8>, String> {
    use image::ImageEncoder;
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(rgb, width, height, image::ExtendedColorType::Rgb8)
        .map_err(|err| err.to_string())?;
    Ok(out)
}
