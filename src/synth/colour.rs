//! The synthetic colour camera, made as hard as the Astra Pro's UVC camera: its own pinhole and
//! resolution (1280 × 720 or 640 × 480) with radial and tangential distortion, mounted about
//! 25 mm beside the IR camera and turned a little, a frame time that is not the depth frame's
//! (0–33 ms later), an exposure that smears a moving belt, two white LED bars with 1/r² fall-off
//! and the shadows they cast, specular glints on the black rubber, a belt texture that travels
//! with the belt, coloured identification stripes along the tread, a lens blur, shot and read
//! noise, gamma and MJPEG-like JPEG compression. The extrinsics the recording states can be
//! made wrong on purpose (`miscal_deg`, `miscal_mm`). Registered colour renders on the depth
//! camera's own pixel grid from its centre.
//!
//! Surface shading (materials, texture, light) is in `colour_shading.rs`.

use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::RngExt;
use rand_distr::{Distribution, Normal};

use super::colour_shading::{Materials, Shading, radiance};
use super::conveyor::{DebrisSpec, Layout};
use super::scene::{BeltPose, Scene};
use crate::frame::{ColorFrame, Intrinsics};
use crate::measure::deproject::undistort;
use crate::recording::ColorModel;

/// The colour image's size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ColourResolution {
    /// 1280 × 720, the Astra Pro's native colour mode.
    #[default]
    Hd,
    /// 640 × 480.
    Vga,
}

impl ColourResolution {
    /// Width, height and horizontal field of view (the 4:3 mode is a crop of the sensor).
    fn geometry(self) -> (u32, u32, f64) {
        match self {
            ColourResolution::Hd => (1280, 720, 66.1),
            ColourResolution::Vga => (640, 480, 55.0),
        }
    }
}

/// The colour camera's settings; the defaults are an Astra Pro–like camera under a LED bar.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColourOptions {
    /// Image size.
    pub resolution: ColourResolution,
    /// Render on the depth camera's pixel grid (`registered_to_depth = true`).
    pub registered: bool,
    /// The colour camera's centre in the depth camera's frame, mm.
    pub offset_mm: [f64; 3],
    /// The colour camera's turn from the depth camera about x, y, z, degrees.
    pub rotation_deg: [f64; 3],
    /// Lens distortion k1, k2, p1, p2, k3.
    pub distortion: [f64; 5],
    /// Exposure time, ms: a moving belt smears by speed × exposure.
    pub exposure_ms: f64,
    /// LED bars' height above the belt, mm.
    pub led_height_mm: f64,
    /// The two LED bars' places along the running direction, ± this from the view centre, mm.
    pub led_along_mm: f64,
    /// LED bars' length (across the belt), mm.
    pub led_length_mm: f64,
    /// Diffuse reflectance of the belt (0.3 grey; 0.06 is a belt as dark as the rubber).
    pub belt_albedo: f64,
    /// Diffuse reflectance of the black rubber.
    pub rubber_albedo: f64,
    /// Specular reflectance of the rubber's glints (0: matte; 0.04 is Fresnel's for n ≈ 1.5).
    pub glint: f64,
    /// Identification stripes along the tread's top.
    pub stripes: bool,
    /// Read noise, DN (of 255).
    pub read_noise_dn: f64,
    /// Electrons per DN: shot noise is √(electrons).
    pub electrons_per_dn: f64,
    /// Lens blur, Gaussian σ in pixels.
    pub blur_px: f64,
    /// JPEG quality 1–100 (the UVC stream's MJPEG); 0 keeps the image uncompressed.
    pub jpeg_quality: u8,
    /// Largest delay of the colour frame after the depth frame, ms (uniform 0–this).
    pub max_delay_ms: f64,
    /// Error of the recorded extrinsics' rotation, degrees (about a fixed skew axis).
    pub miscal_deg: f64,
    /// Error of the recorded extrinsics' translation, mm (along x).
    pub miscal_mm: f64,
}

impl Default for ColourOptions {
    fn default() -> Self {
        Self {
            resolution: ColourResolution::Hd,
            registered: false,
            offset_mm: [25.0, 0.4, -1.2],
            rotation_deg: [0.35, -0.25, 0.4],
            distortion: [0.11, -0.24, 0.0009, -0.0007, 0.09],
            exposure_ms: 6.0,
            led_height_mm: 620.0,
            led_along_mm: 160.0,
            led_length_mm: 700.0,
            belt_albedo: 0.30,
            rubber_albedo: 0.045,
            glint: 0.04,
            stripes: true,
            read_noise_dn: 1.8,
            electrons_per_dn: 6.0,
            blur_px: 0.6,
            jpeg_quality: 80,
            max_delay_ms: 33.0,
            miscal_deg: 0.0,
            miscal_mm: 0.0,
        }
    }
}

/// The colour camera of one session: its model, true pose and recorded pose, made once.
#[derive(Debug, Clone)]
pub struct ColourCamera {
    options: ColourOptions,
    intrinsics: Intrinsics,
    /// True depth→colour rotation.
    rotation: Matrix3<f64>,
    /// The camera's centre in the depth frame, mm.
    centre: Vector3<f64>,
    /// Per pixel, the ray in the depth frame (row-major).
    rays: Vec<Vector3<f64>>,
    /// Session seed, for the belt's and the rubber's texture.
    seed: u64,
}

impl ColourCamera {
    /// The colour camera beside a depth camera of model `depth`; `seed` fixes the textures.
    pub fn new(options: ColourOptions, depth: &Intrinsics, seed: u64) -> Self {
        let (intrinsics, rotation, centre) = if options.registered {
            (*depth, Matrix3::identity(), Vector3::zeros())
        } else {
            let (w, h, hfov) = options.resolution.geometry();
            let mut k = Intrinsics::from_horizontal_fov(w, h, hfov);
            // A real lens: a little anisotropic, principal point off centre.
            k.fy *= 1.0012;
            k.cx += 0.011 * f64::from(w);
            k.cy -= 0.008 * f64::from(h);
            k.distortion = Some(options.distortion);
            let [rx, ry, rz] = options.rotation_deg.map(f64::to_radians);
            let r = Rotation3::from_euler_angles(rx, ry, rz).into_inner();
            (k, r, Vector3::from(options.offset_mm))
        };
        let rt = rotation.transpose();
        let rays = (0..intrinsics.height)
            .flat_map(|y| (0..intrinsics.width).map(move |x| (x, y)))
            .map(|(x, y)| {
                let [nx, ny] = undistort(&intrinsics, f64::from(x), f64::from(y));
                rt * Vector3::new(nx, ny, 1.0)
            })
            .collect();
        Self {
            options,
            intrinsics,
            rotation,
            centre,
            rays,
            seed,
        }
    }

    /// The colour camera's true pinhole model.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// The true depth→colour pose: x_colour = R·x_depth + t.
    pub fn true_pose(&self) -> (Matrix3<f64>, Vector3<f64>) {
        (self.rotation, -self.rotation * self.centre)
    }

    /// The pose the recording states: the true one, made wrong by `miscal_deg` and `miscal_mm`.
    pub fn recorded_pose(&self) -> (Matrix3<f64>, Vector3<f64>) {
        let axis = nalgebra::Unit::new_normalize(Vector3::new(0.6, -0.8, 0.0));
        let error = Rotation3::from_axis_angle(&axis, self.options.miscal_deg.to_radians());
        let rotation = error.into_inner() * self.rotation;
        let centre = self.centre + Vector3::new(self.options.miscal_mm, 0.0, 0.0);
        (rotation, -rotation * centre)
    }

    /// The manifest's `[color]` for this camera.
    pub fn model(&self) -> ColorModel {
        if self.options.registered {
            return ColorModel {
                width: self.intrinsics.width,
                height: self.intrinsics.height,
                registered_to_depth: true,
                intrinsics: None,
                rotation: None,
                translation_mm: None,
            };
        }
        let (r, t) = self.recorded_pose();
        ColorModel {
            width: self.intrinsics.width,
            height: self.intrinsics.height,
            registered_to_depth: false,
            intrinsics: Some(self.intrinsics),
            rotation: Some(std::array::from_fn(|i| r[(i / 3, i % 3)])),
            translation_mm: Some([t.x, t.y, t.z]),
        }
    }

    /// Renders the colour frame that follows the depth frame taken at `depth_time_s`, with all
    /// noise from `rng`; returns it with its delay after the depth frame, µs.
    pub fn render(
        &self,
        layout: &Layout,
        debris: &[DebrisSpec],
        belt: &BeltPose,
        depth_time_s: f64,
        rng: &mut impl rand::Rng,
    ) -> (ColorFrame, u64) {
        let o = &self.options;
        let delay_s = if o.max_delay_ms > 0.0 {
            rng.random_range(0.0..o.max_delay_ms) / 1e3
        } else {
            0.0
        };
        let start = depth_time_s + delay_s;
        let (w, h) = (
            self.intrinsics.width as usize,
            self.intrinsics.height as usize,
        );
        // As many time samples as pixels the belt moves during the exposure (at least one).
        let exposure_s = o.exposure_ms.max(0.0) / 1e3;
        let smear_mm = layout.belt_travel_mm(start + exposure_s) - layout.belt_travel_mm(start);
        let px_mm = self.intrinsics.fx / belt.distance_mm();
        let steps = ((smear_mm.abs() * px_mm).ceil() as usize + 1).clamp(1, 12);
        let materials = Materials {
            led_height_mm: o.led_height_mm,
            led_along_mm: o.led_along_mm,
            led_length_mm: o.led_length_mm,
            belt_albedo: o.belt_albedo,
            rubber_albedo: o.rubber_albedo,
            glint: o.glint,
            stripes: o.stripes,
        };
        let shading = Shading::new(&materials, belt, self.seed);
        let mut linear = vec![[0.0f32; 3]; w * h];
        for step in 0..steps {
            let t = start + exposure_s * (step as f64 + 0.5) / steps as f64;
            let scene = layout.scene_at(belt, debris, t);
            let travel = layout.belt_travel_mm(t);
            self.accumulate(&scene, &shading, travel, 1.0 / steps as f32, &mut linear);
        }
        gaussian_blur(&mut linear, w, h, o.blur_px);
        let rgb = self.expose(&linear, rng);
        let rgb = compress(
            rgb,
            self.intrinsics.width,
            self.intrinsics.height,
            o.jpeg_quality,
        );
        let frame = ColorFrame::new(self.intrinsics.width, self.intrinsics.height, rgb)
            .unwrap_or_else(|_| ColorFrame::black(self.intrinsics.width, self.intrinsics.height));
        (frame, (delay_s * 1e6).round() as u64)
    }

    /// Adds `weight` × the scene's radiance at every pixel: one ray where a pixel's four corner
    /// rays see the same surface, a 4 × 4 grid of rays where they do not (an edge crosses it).
    fn accumulate(
        &self,
        scene: &Scene,
        shading: &Shading,
        travel: f64,
        weight: f32,
        linear: &mut [[f32; 3]],
    ) {
        let (w, h) = (
            self.intrinsics.width as usize,
            self.intrinsics.height as usize,
        );
        let k = &self.intrinsics;
        let rt = self.rotation.transpose();
        let ray = |u: f64, v: f64| {
            let [nx, ny] = undistort(k, u, v);
            rt * Vector3::new(nx, ny, 1.0)
        };
        let key = |dir: &Vector3<f64>| {
            scene
                .cast(&self.centre, dir, 0.0)
                .map_or(u32::MAX, |hit| hit.surface_key())
        };
        let mut corners_above: Vec<u32> =
            (0..=w).map(|x| key(&ray(x as f64 - 0.5, -0.5))).collect();
        let mut corners_below = vec![0u32; w + 1];
        for y in 0..h {
            for (x, c) in corners_below.iter_mut().enumerate() {
                *c = key(&ray(x as f64 - 0.5, y as f64 + 0.5));
            }
            for x in 0..w {
                let i = y * w + x;
                let centre_ray = &self.rays[i];
                let same = corners_above[x] == corners_above[x + 1]
                    && corners_above[x] == corners_below[x]
                    && corners_above[x] == corners_below[x + 1];
                let value = if same {
                    self.shade_ray(scene, shading, travel, centre_ray)
                } else {
                    let mut sum = [0.0f64; 3];
                    for sy in 0..4 {
                        for sx in 0..4 {
                            let u = x as f64 - 0.5 + (f64::from(sx) + 0.5) / 4.0;
                            let v = y as f64 - 0.5 + (f64::from(sy) + 0.5) / 4.0;
                            let s = self.shade_ray(scene, shading, travel, &ray(u, v));
                            for c in 0..3 {
                                sum[c] += s[c] / 16.0;
                            }
                        }
                    }
                    sum
                };
                for c in 0..3 {
                    linear[i][c] += weight * value[c] as f32;
                }
            }
            std::mem::swap(&mut corners_above, &mut corners_below);
        }
    }

    fn shade_ray(
        &self,
        scene: &Scene,
        shading: &Shading,
        travel: f64,
        dir: &Vector3<f64>,
    ) -> [f64; 3] {
        match scene.cast(&self.centre, dir, 0.0) {
            Some(hit) => radiance(scene, shading, &hit, &self.centre, dir, travel),
            None => [0.0; 3],
        }
    }

    /// Linear radiance to 8-bit: gain, shot and read noise, clipping, gamma 1/2.2.
    fn expose(&self, linear: &[[f32; 3]], rng: &mut impl rand::Rng) -> Vec<u8> {
        let o = &self.options;
        let read = Normal::new(0.0, o.read_noise_dn.max(0.0)).ok();
        let unit = Normal::new(0.0, 1.0).ok();
        let e_per_dn = o.electrons_per_dn.max(0.01);
        let mut out = Vec::with_capacity(linear.len() * 3);
        for px in linear {
            for &value in px {
                // A white surface below the camera fills the scale.
                let mut dn = 255.0 * f64::from(value);
                if let Some(unit) = &unit {
                    dn += unit.sample(rng) * (dn.max(0.0) / e_per_dn).sqrt();
                }
                if let Some(read) = &read {
                    dn += read.sample(rng);
                }
                let lin = (dn / 255.0).clamp(0.0, 1.0);
                out.push((255.0 * lin.powf(1.0 / 2.2)).round() as u8);
            }
        }
        out
    }
}

/// Separable Gaussian blur of σ `sigma` pixels in place (none below 0.05 px).
fn gaussian_blur(image: &mut [[f32; 3]], w: usize, h: usize, sigma: f64) {
    if sigma < 0.05 {
        return;
    }
    let radius = (3.0 * sigma).ceil() as i64;
    let kernel: Vec<f32> = (-radius..=radius)
        .map(|d| (-(d as f64).powi(2) / (2.0 * sigma * sigma)).exp() as f32)
        .collect();
    let total: f32 = kernel.iter().sum();
    let kernel: Vec<f32> = kernel.iter().map(|k| k / total).collect();
    let mut tmp = vec![[0.0f32; 3]; image.len()];
    let pass = |src: &[[f32; 3]], dst: &mut [[f32; 3]], horizontal: bool| {
        for y in 0..h as i64 {
            for x in 0..w as i64 {
                let mut acc = [0.0f32; 3];
                for (j, kv) in kernel.iter().enumerate() {
                    let d = j as i64 - radius;
                    let (sx, sy) = if horizontal {
                        ((x + d).clamp(0, w as i64 - 1), y)
                    } else {
                        (x, (y + d).clamp(0, h as i64 - 1))
                    };
                    let s = src[sy as usize * w + sx as usize];
                    for c in 0..3 {
                        acc[c] += kv * s[c];
                    }
                }
                dst[y as usize * w + x as usize] = acc;
            }
        }
    };
    pass(image, &mut tmp, true);
    pass(&tmp, image, false);
}

/// The image as the UVC stream delivers it: JPEG-encoded at `quality` and decoded again
/// (unchanged for quality 0 or when the codec fails, which it does not for RGB8).
fn compress(rgb: Vec<u8>, width: u32, height: u32, quality: u8) -> Vec<u8> {
    if quality == 0 {
        return rgb;
    }
    let mut bytes = Vec::new();
    let encoder = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality.min(100));
    if image::ImageEncoder::write_image(
        encoder,
        &rgb,
        width,
        height,
        image::ExtendedColorType::Rgb8,
    )
    .is_err()
    {
        return rgb;
    }
    match image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg) {
        Ok(decoded) => {
            let decoded = decoded.into_rgb8();
            if decoded.dimensions() == (width, height) {
                decoded.into_raw()
            } else {
                rgb
            }
        }
        Err(_) => rgb,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{SynthOptions, frame_rng};

    fn render_once(seed: u64, registered: bool) -> ColorFrame {
        let options = SynthOptions::default();
        let (layout, debris) = options.layout().expect("default layout");
        let camera = ColourCamera::new(
            ColourOptions {
                resolution: ColourResolution::Vga,
                registered,
                ..ColourOptions::default()
            },
            &options.intrinsics(),
            seed,
        );
        camera
            .render(
                &layout,
                &debris,
                &options.belt(),
                0.0,
                &mut frame_rng(seed, 3),
            )
            .0
    }

    #[test]
    fn one_seed_gives_one_image_and_another_seed_another() {
        let a = render_once(7, false);
        assert_eq!(a, render_once(7, false));
        assert_ne!(a, render_once(8, false));
        assert_eq!((a.width(), a.height()), (640, 480));
    }

    #[test]
    fn the_rubber_is_darker_than_the_belt() {
        let frame = render_once(1, true);
        let (w, h) = (frame.width() as usize, frame.height() as usize);
        let grey = |x: usize, y: usize| {
            let i = (y * w + x) * 3;
            frame.rgb()[i..i + 3]
                .iter()
                .map(|&v| f64::from(v))
                .sum::<f64>()
                / 3.0
        };
        // The default piece is centred; the image corner is belt.
        assert!(
            grey(w / 2, h / 2) + 30.0 < grey(20, 20),
            "{} vs {}",
            grey(w / 2, h / 2),
            grey(20, 20)
        );
    }
}
