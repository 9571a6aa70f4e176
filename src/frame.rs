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

/// One depth image, row-major, with its place in time.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthFrame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Millimetres per depth count (1.0, or 0.1 for 100 µm modes).
    pub unit_mm: f64,
    /// Depth counts, row-major; 0 means "no data", never a point at the camera.
    pub data: Vec<u16>,
    /// Frame number from the source (recording index or camera frame counter).
    pub index: u64,
    /// Capture time in microseconds since the start of the session.
    pub timestamp_us: u64,
}

impl DepthFrame {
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

/// One 8-bit RGB image, row-major, interleaved.
#[derive(Debug, Clone, PartialEq)]
pub struct ColorFrame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width × height × 3` bytes, R, G, B.
    pub rgb: Vec<u8>,
}
