//! Depth pixels to 3D points: a per-pixel ray table built once per camera model (undistorted
//! with the OpenCV model when the model has distortion), and the optional depth correction
//! that snaps whole-millimetre depth back onto the sensor's disparity levels.

use nalgebra::Vector3;

use crate::frame::Intrinsics;

/// The ray through every pixel: a point at depth z lies at `z · ray`.
#[derive(Debug, Clone)]
pub struct RayTable {
    /// Image width, for indexing.
    width: u32,
    /// Image height.
    height: u32,
    /// Normalised undistorted image coordinates (x/z, y/z) per pixel, row-major.
    rays: Vec<[f64; 2]>,
    /// Without distortion a ray's x/z depends on the column alone and y/z on the row alone:
    /// the same values as `rays`, per column and per row, so whole-image passes read a few
    /// kilobytes instead of 16 bytes a pixel.
    separable: Option<(Vec<f64>, Vec<f64>)>,
    /// The model the table was built from, to undistort sub-pixel positions too.
    intrinsics: Intrinsics,
}

impl RayTable {
    /// Builds the table for a camera model.
    pub fn new(intrinsics: &Intrinsics) -> Self {
        let mut rays = Vec::with_capacity(intrinsics.pixel_count());
        for y in 0..intrinsics.height {
            for x in 0..intrinsics.width {
                rays.push(undistort(intrinsics, f64::from(x), f64::from(y)));
            }
        }
        let separable = intrinsics.distortion.is_none().then(|| {
            let columns = (0..intrinsics.width)
                .map(|x| undistort(intrinsics, f64::from(x), 0.0)[0])
                .collect();
            let rows = (0..intrinsics.height)
                .map(|y| undistort(intrinsics, 0.0, f64::from(y))[1])
                .collect();
            (columns, rows)
        });
        Self {
            width: intrinsics.width,
            height: intrinsics.height,
            rays,
            separable,
            intrinsics: *intrinsics,
        }
    }

    /// For a model without distortion, x/z per column and y/z per row (each pixel's ray is
    /// `(columns[x], rows[y], 1)`, the very values [`RayTable::normalised`] holds).
    pub fn separable(&self) -> Option<(&[f64], &[f64])> {
        self.separable
            .as_ref()
            .map(|(columns, rows)| (columns.as_slice(), rows.as_slice()))
    }

    /// Image width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Every pixel's normalised undistorted coordinates (x/z, y/z), row-major.
    pub fn normalised(&self) -> &[[f64; 2]] {
        &self.rays
    }

    /// The ray (z = 1) through pixel index `i` (row-major).
    pub fn ray(&self, i: usize) -> Vector3<f64> {
        let [x, y] = self.rays[i];
        Vector3::new(x, y, 1.0)
    }

    /// The ray (z = 1) through a sub-pixel image position.
    pub fn ray_at(&self, u: f64, v: f64) -> Vector3<f64> {
        let [x, y] = undistort(&self.intrinsics, u, v);
        Vector3::new(x, y, 1.0)
    }

    /// The 3D point of pixel `i` at depth `z_mm`.
    pub fn point(&self, i: usize, z_mm: f64) -> Vector3<f64> {
        let [x, y] = self.rays[i];
        Vector3::new(x * z_mm, y * z_mm, z_mm)
    }

    /// Projects a camera-frame point to image coordinates (with distortion, when the model
    /// has it); `None` behind the camera.
    pub fn project(&self, p: &Vector3<f64>) -> Option<(f64, f64)> {
        if p.z <= 0.0 {
            return None;
        }
        let (x, y) = distort(&self.intrinsics, p.x / p.z, p.y / p.z);
        Some((
            self.intrinsics.fx * x + self.intrinsics.cx,
            self.intrinsics.fy * y + self.intrinsics.cy,
        ))
    }
}

/// OpenCV's distortion of normalised coordinates (k1, k2, p1, p2, k3).
pub fn distort(intrinsics: &Intrinsics, x: f64, y: f64) -> (f64, f64) {
    match &intrinsics.distortion {
        Some(coefficients) => distort_with(coefficients, x, y),
        None => (x, y),
    }
}

/// OpenCV's distortion model with the coefficients k1, k2, p1, p2, k3 given directly.
pub fn distort_with(coefficients: &[f64; 5], x: f64, y: f64) -> (f64, f64) {
    let [k1, k2, p1, p2, k3] = *coefficients;
    let r2 = x * x + y * y;
    let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    (
        x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
        y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
    )
}

/// Inverts [`distort`] for a pixel by fixed-point iteration (as OpenCV's undistortPoints):
/// the normalised coordinates of the ray through pixel (u, v).
pub fn undistort(intrinsics: &Intrinsics, u: f64, v: f64) -> [f64; 2] {
    let xd = (u - intrinsics.cx) / intrinsics.fx;
    let yd = (v - intrinsics.cy) / intrinsics.fy;
    let Some([k1, k2, p1, p2, k3]) = intrinsics.distortion else {
        return [xd, yd];
    };
    let (mut x, mut y) = (xd, yd);
    for _ in 0..20 {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        let (nx, ny) = ((xd - dx) / radial, (yd - dy) / radial);
        let converged = (nx - x).abs() < 1e-12 && (ny - y).abs() < 1e-12;
        (x, y) = (nx, ny);
        if converged {
            break;
        }
    }
    [x, y]
}

/// The structured-light sensor's depth formation, when known: lets whole-millimetre depth be
/// mapped back to the disparity level it came from, which removes the rounding bias.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisparityModel {
    /// IR projector to IR camera distance, mm.
    pub baseline_mm: f64,
    /// Disparity steps per pixel (8 for 1/8-pixel sub-pixel matching).
    pub subpixel_steps: u32,
    /// Which side of the IR camera the projector is on: "right" (+x, the default) or "left".
    #[serde(default)]
    pub projector: ProjectorSide,
}

/// The projector's side of the IR camera, which decides where its shadow falls.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ProjectorSide {
    /// At +x (image right) of the IR camera.
    #[default]
    Right,
    /// At −x.
    Left,
}

impl DisparityModel {
    /// +1 for a projector at +x, −1 at −x.
    pub fn projector_side(&self) -> f64 {
        match self.projector {
            ProjectorSide::Right => 1.0,
            ProjectorSide::Left => -1.0,
        }
    }
}

/// Most disparity levels one depth count is snapped over; counts spanning more keep their
/// plain depth (at 1 mm units only depths under about 18 mm do, none a belt camera sees).
const MAX_LEVELS_PER_COUNT: i64 = 1024;

/// Depth count → millimetres, with the disparity snap applied when a model is given.
#[derive(Debug, Clone)]
pub struct DepthLut {
    /// Millimetres for every possible count (index = count); 0 stays 0 ("no data").
    table: Vec<f64>,
    /// The same with NaN for count 0, for passes that let "no data" fall out of comparisons.
    gaps_nan: Vec<f64>,
}

impl DepthLut {
    /// The plain conversion `count × unit_mm`, or the snapped one for `model` and focal
    /// length `focal_px`; then the depth correction (reported − offset) / scale. The sensor's
    /// levels lie at scale × f·b·steps / k, since a scale error comes from its own conversion.
    pub fn new(
        unit_mm: f64,
        snap: Option<(DisparityModel, f64)>,
        scale: f64,
        offset_mm: f64,
    ) -> Self {
        let mut table: Vec<f64> = (0..=u16::MAX).map(|c| f64::from(c) * unit_mm).collect();
        if let Some((model, focal_px)) = snap {
            let fb = focal_px * model.baseline_mm * scale;
            let steps = f64::from(model.subpixel_steps.max(1));
            for (count, value) in table.iter_mut().enumerate().skip(1) {
                // Every disparity level k/steps whose depth rounds to this count.
                let z = count as f64 * unit_mm;
                let (near, far) = (z - unit_mm / 2.0, z + unit_mm / 2.0);
                let first = (steps * fb / far).ceil() as i64;
                let last = (steps * fb / near).floor() as i64;
                // Where a count spans this many levels the snap moves it by nothing that
                // matters (the mean of dense levels is the count's own depth), and an extreme
                // unit or focal length would make the loop endless: the plain value stays.
                if last.saturating_sub(first) > MAX_LEVELS_PER_COUNT {
                    continue;
                }
                let (mut sum, mut levels) = (0.0, 0u32);
                for k in first.max(1)..=last {
                    let d = fb * steps / k as f64;
                    if (d - z).abs() <= unit_mm / 2.0 {
                        sum += d;
                        levels += 1;
                    }
                }
                if levels > 0 {
                    *value = sum / f64::from(levels);
                }
            }
        }
        if scale != 1.0 || offset_mm != 0.0 {
            for value in table.iter_mut().skip(1) {
                *value = (*value - offset_mm) / scale;
            }
        }
        let mut gaps_nan = table.clone();
        gaps_nan[0] = f64::NAN;
        Self { table, gaps_nan }
    }

    /// Millimetres of a depth count (0 for no data).
    pub fn mm(&self, count: u16) -> f64 {
        self.table[usize::from(count)]
    }

    /// Millimetres for every count (index = count, all 65 536 of them), NaN for 0 ("no data"):
    /// a NaN depth gives a NaN height, which no comparison takes for belt or piece.
    pub fn mm_table_gaps_nan(&self) -> &[f64] {
        &self.gaps_nan
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undistort_inverts_distort() {
        let mut k = Intrinsics::from_horizontal_fov(640, 480, 58.4);
        k.distortion = Some([-0.12, 0.05, 0.001, -0.0008, 0.01]);
        let table = RayTable::new(&k);
        for (u, v) in [(0.0, 0.0), (639.0, 479.0), (320.3, 17.9), (100.0, 400.0)] {
            let ray = table.ray_at(u, v);
            let (pu, pv) = table.project(&(ray * 700.0)).expect("in front");
            assert!(
                (pu - u).abs() < 1e-6 && (pv - v).abs() < 1e-6,
                "({u},{v}) → ({pu},{pv})"
            );
        }
    }

    #[test]
    fn separable_rays_are_the_table_s_rays() {
        let mut k = Intrinsics::from_horizontal_fov(64, 48, 58.4);
        k.cx = 31.7;
        let table = RayTable::new(&k);
        let (columns, rows) = table.separable().expect("no distortion");
        for (i, ray) in table.normalised().iter().enumerate() {
            assert_eq!(*ray, [columns[i % 64], rows[i / 64]]);
        }
        k.distortion = Some([-0.12, 0.05, 0.001, -0.0008, 0.01]);
        assert!(RayTable::new(&k).separable().is_none());
    }

    #[test]
    fn snap_table_is_built_in_bounded_time_for_any_unit() {
        // A nanometre unit puts billions of disparity levels in one count; the table used to
        // collect every one of them.
        let model = DisparityModel {
            baseline_mm: 75.0,
            subpixel_steps: 8,
            projector: ProjectorSide::Right,
        };
        let (done, result) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let lut = DepthLut::new(1e-9, Some((model, 572.6)), 1.0, 0.0);
            let _ = done.send(lut.mm(1));
        });
        let mm = result
            .recv_timeout(std::time::Duration::from_secs(60))
            .expect("the table is built");
        assert_eq!(
            mm, 1e-9,
            "a count spanning many levels keeps its plain depth"
        );
    }

    #[test]
    fn snap_returns_the_disparity_level() {
        let model = DisparityModel {
            baseline_mm: 75.0,
            subpixel_steps: 8,
            projector: ProjectorSide::Right,
        };
        let f = 572.5725820812426;
        let lut = DepthLut::new(1.0, Some((model, f)), 1.0, 0.0);
        // Level k = 491 (disparity 61.375 px) lies at 699.656… mm, which rounds to 700.
        let level = f * 75.0 * 8.0 / 491.0;
        assert_eq!(level.round(), 700.0);
        assert!((lut.mm(700) - level).abs() < 1e-9);
        assert_eq!(lut.mm(0), 0.0);
        let plain = DepthLut::new(0.1, None, 1.0, 0.0);
        let corrected = DepthLut::new(1.0, None, 1.01, 2.0);
        assert!((corrected.mm(709) - 700.0).abs() < 1e-9);
        assert!((plain.mm(7000) - 700.0).abs() < 1e-9);
    }
}
