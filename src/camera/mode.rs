//! The Astra Pro's depth modes and field of view: what the camera can deliver, shared by the
//! live camera, the synthetic camera and the coverage figures.

use serde::Serialize;

use crate::frame::Intrinsics;

/// The Astra Pro's horizontal depth field of view (paper, Table 1).
pub const ASTRA_HFOV_DEG: f64 = 58.4;

/// Depth modes of the Astra Pro.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
pub enum Mode {
    /// 640×480 at up to 30 fps.
    #[serde(rename = "640x480")]
    Vga,
    /// 1280×1024 at up to 7 fps on the real sensor.
    #[serde(rename = "1280x1024")]
    Sxga,
}

impl Mode {
    /// Width and height in pixels.
    pub fn size(self) -> (u32, u32) {
        match self {
            Mode::Vga => (640, 480),
            Mode::Sxga => (1280, 1024),
        }
    }

    /// The ideal pinhole model of this mode.
    pub fn intrinsics(self, hfov_deg: f64) -> Intrinsics {
        let (w, h) = self.size();
        Intrinsics::from_horizontal_fov(w, h, hfov_deg)
    }
}
