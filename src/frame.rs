//! The currency of the system: owned depth and colour frames and the pinhole model that turns
//! depth pixels into millimetres. Every backend (replay, camera, synthetic) produces these types
//! and the measuring code consumes nothing else.

use serde::{Deserialize, Serialize};

/// Pinhole model of the depth camera, in pixels, with optional OpenCV-order distortion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Image width in pixels; frames of another size do not belong to this model.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length along x, in pixels.
    pub fx: f64,
    /// Focal length along y, in pixels.
    pub fy: f64,
    /// Principal point x, in pixels (pixel centres at integer coordinates).
    pub cx: f64,
    /// Principal point y, in pixels.
    pub cy: f64,
    /// `[k1, k2, p1, p2, k3]`, OpenCV order; `None` means an ideal pinhole.
    pub distortion: Option<[f64; 5]>,
}

impl Intrinsics {
    /// The model of a camera with the given horizontal field of view, square pixels and the
    /// principal point at the image centre.
    pub fn from_horizontal_fov(width: u32, height: u32, hfov_deg: f64) -> Self {
        let focal = (f64::from(width) / 2.0) / (hfov_deg.to_radians() / 2.0).tan();
        Self {
            width,
            height,
            fx: focal,
            fy: focal,
            cx: (f64::from(width) - 1.0) / 2.0,
            cy: (f64::from(height) - 1.0) / 2.0,
            distortion: None,
        }
    }

    /// Number of pixels in one frame.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }
}

/// An image buffer whose length does not match the image size it was given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("a {width}×{height} frame needs {expected} values, found {found}")]
pub struct FrameSizeError {
    /// Width the frame was to have.
    pub width: u32,
    /// Height the frame was to have.
    pub height: u32,
    /// `width × height` depth counts, or `width × height × 3` colour bytes.
    pub expected: usize,
    /// Length of the buffer handed in.
    pub found: usize,
}

/// One depth image, row-major, with its place in time.
///
/// The fields are private so that `data().len() == width × height` holds for every frame:
/// indexing by `y × width + x` can then never fall outside the buffer.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthFrame {
    width: u32,
    height: u32,
    /// Millimetres per depth count (1.0, or 0.1 for 100 µm modes).
    unit_mm: f64,
    /// Depth counts, row-major; 0 means "no data", never a point at the camera.
    data: Vec<u16>,
    /// Frame number from the source (recording index or camera frame counter).
    index: u64,
    /// Capture time in microseconds since the start of the session.
    timestamp_us: u64,
}

impl DepthFrame {
    /// A frame of `width × height` depth counts, refused when `data` has another length.
    ///
    /// `unit_mm` is taken as given: every source checks it where it is read (manifest, OpenNI
    /// pixel format, synth options), and `synth::render_frame` renders unchecked options.
    pub fn new(
        width: u32,
        height: u32,
        unit_mm: f64,
        data: Vec<u16>,
        index: u64,
        timestamp_us: u64,
    ) -> Result<Self, FrameSizeError> {
        let expected = width as usize * height as usize;
        if data.len() != expected {
            return Err(FrameSizeError {
                width,
                height,
                expected,
                found: data.len(),
            });
        }
        Ok(Self {
            width,
            height,
            unit_mm,
            data,
            index,
            timestamp_us,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Millimetres per depth count (1.0, or 0.1 for 100 µm modes).
    pub fn unit_mm(&self) -> f64 {
        self.unit_mm
    }

    /// Depth counts, row-major, exactly `width × height` of them; 0 means "no data".
    pub fn data(&self) -> &[u16] {
        &self.data
    }

    /// The depth counts for editing in place; a slice, so the length cannot change.
    pub fn data_mut(&mut self) -> &mut [u16] {
        &mut self.data
    }

    /// Gives up the frame for its depth buffer.
    pub fn into_data(self) -> Vec<u16> {
        self.data
    }

    /// Frame number from the source (recording index or camera frame counter).
    pub fn index(&self) -> u64 {
        self.index
    }

    /// Capture time in microseconds since the start of the session.
    pub fn timestamp_us(&self) -> u64 {
        self.timestamp_us
    }

    /// The same image with another frame number and capture time (a replay that loops
    /// renumbers its frames so time keeps running forward).
    pub fn with_time(mut self, index: u64, timestamp_us: u64) -> Self {
        self.index = index;
        self.timestamp_us = timestamp_us;
        self
    }

    /// The depth count at pixel (x, y); `None` outside the image.
    pub fn get(&self, x: u32, y: u32) -> Option<u16> {
        if x >= self.width || y >= self.height {
            return None;
        }
        self.data
            .get(y as usize * self.width as usize + x as usize)
            .copied()
    }

    /// Depth at pixel (x, y) in millimetres, `None` for no data or outside the image.
    pub fn depth_mm(&self, x: u32, y: u32) -> Option<f64> {
        match self.get(x, y) {
            Some(0) | None => None,
            Some(count) => Some(f64::from(count) * self.unit_mm),
        }
    }

    /// Share of pixels that carry depth, 0–1.
    pub fn valid_fraction(&self) -> f64 {
        if self.data.is_empty() {
            return 0.0;
        }
        self.data.iter().filter(|&&d| d != 0).count() as f64 / self.data.len() as f64
    }
}

/// One 8-bit RGB image, row-major, interleaved; like [`DepthFrame`], its buffer is always
/// `width × height × 3` bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct ColorFrame {
    width: u32,
    height: u32,
    /// R, G, B per pixel.
    rgb: Vec<u8>,
}

impl ColorFrame {
    /// An image of `width × height` RGB pixels, refused when `rgb` is not three bytes a pixel.
    pub fn new(width: u32, height: u32, rgb: Vec<u8>) -> Result<Self, FrameSizeError> {
        let expected = width as usize * height as usize * 3;
        if rgb.len() != expected {
            return Err(FrameSizeError {
                width,
                height,
                expected,
                found: rgb.len(),
            });
        }
        Ok(Self { width, height, rgb })
    }

    /// An all-black image, to be painted through [`ColorFrame::rgb_mut`].
    pub fn black(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            rgb: vec![0; width as usize * height as usize * 3],
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// `width × height × 3` bytes, R, G, B.
    pub fn rgb(&self) -> &[u8] {
        &self.rgb
    }

    /// The bytes for painting in place; a slice, so the length cannot change.
    pub fn rgb_mut(&mut self) -> &mut [u8] {
        &mut self.rgb
    }
}
