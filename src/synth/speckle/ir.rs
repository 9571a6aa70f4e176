//! The IR camera's image of the projected dots: each pixel integrates the scene over its area
//! (sub-samples), a surface point returns the pattern's light only if the projector sees it
//! (so shadows emerge from occlusion), scaled by its albedo, the projector's 1/r² fall-off and
//! its incidence; then the lens blur, ambient light, shot and read noise. Also the reference
//! image: the same pattern on a plane at the reference distance, noise-free (an average of
//! many captures, as at the factory).

use nalgebra::Vector3;
use rand::Rng;
use rand_distr::{Distribution, Normal};

use super::SpeckleModel;
use super::pattern::DotPattern;
use crate::frame::Intrinsics;
use crate::synth::scene::{BlockKind, Face, Hit, Scene};

/// The direction of the ray through pixel coordinate (`u`, `v`) (z = 1).
pub fn pixel_ray(intrinsics: &Intrinsics, u: f64, v: f64) -> Vector3<f64> {
    let [x, y] = crate::measure::deproject::undistort(intrinsics, u, v);
    Vector3::new(x, y, 1.0)
}

/// The projector's position in the IR camera's frame.
pub fn projector_position(model: &SpeckleModel) -> Vector3<f64> {
    Vector3::new(model.projector_side * model.baseline_mm, 0.0, 0.0)
}

/// Where a camera-frame point falls in the projector's image plane: the projector is a pinhole
/// with the camera's focal lengths, rectified to it (same rows), `baseline` along x.
pub fn projector_coordinate(
    model: &SpeckleModel,
    intrinsics: &Intrinsics,
    point: &Vector3<f64>,
) -> [f64; 2] {
    let x = point.x - model.projector_side * model.baseline_mm;
    [
        intrinsics.fx * x / point.z + intrinsics.cx,
        intrinsics.fy * point.y / point.z + intrinsics.cy,
    ]
}

/// Whether the projector's light reaches the surface `hit` met along `dir`.
pub fn lit(scene: &Scene, model: &SpeckleModel, hit: &Hit, dir: &Vector3<f64>) -> bool {
    let point = dir * hit.t + hit.normal * 1e-6;
    let to_projector = projector_position(model) - point;
    if hit.normal.dot(&to_projector) <= 0.0 {
        return false;
    }
    !model.shadow || !scene.blocked(&point, &projector_position(model))
}

fn albedo(scene: &Scene, model: &SpeckleModel, hit: &Hit) -> f64 {
    match hit.block.map(|b| scene.blocks[b].kind) {
        None => model.albedo_belt,
        Some(BlockKind::Piece) => model.albedo_rubber,
        Some(BlockKind::Debris) => model.albedo_debris,
    }
}

/// Pattern light returned by the surface seen along `dir` (before blur and noise), DN.
fn radiance(
    scene: &Scene,
    model: &SpeckleModel,
    intrinsics: &Intrinsics,
    pattern: &DotPattern,
    dir: &Vector3<f64>,
) -> f64 {
    let Some(hit) = scene.cast(&Vector3::zeros(), dir, 0.0) else {
        return 0.0;
    };
    if hit.face == Face::Bottom || !lit(scene, model, &hit, dir) {
        return 0.0;
    }
    let point = dir * hit.t;
    let to_projector = projector_position(model) - point;
    let r = to_projector.norm();
    let incidence = (hit.normal.dot(&to_projector) / r).max(0.0);
    let falloff = (model.falloff_ref_mm / r).powi(2);
    let [up, vp] = projector_coordinate(model, intrinsics, &point);
    model.signal_dn * albedo(scene, model, &hit) * incidence * falloff * pattern.at(up, vp)
}

/// The IR image of `scene`, DN, row-major at the camera's size; noise from `rng`.
pub fn render_ir(
    scene: &Scene,
    model: &SpeckleModel,
    intrinsics: &Intrinsics,
    pattern: &DotPattern,
    rng: &mut impl Rng,
) -> Vec<f32> {
    let (width, height) = (intrinsics.width as usize, intrinsics.height as usize);
    let mut image = integrate(width, height, model.pixel_samples, |u, v| {
        radiance(
            scene,
            model,
            intrinsics,
            pattern,
            &pixel_ray(intrinsics, u, v),
        )
    });
    blur(&mut image, width, height, model.blur_sigma_px);
    let read = Normal::new(0.0, model.read_noise_dn.max(0.0)).ok();
    let max_dn = model.max_dn;
    for value in &mut image {
        let mean = f64::from(*value) + model.ambient_dn;
        let mut dn = mean;
        if model.electrons_per_dn > 0.0
            && let Ok(shot) = Normal::new(0.0, (mean.max(0.0) / model.electrons_per_dn).sqrt())
        {
            dn += shot.sample(rng);
        }
        if let Some(read) = &read {
            dn += read.sample(rng);
        }
        *value = dn.round().clamp(0.0, max_dn) as f32;
    }
    image
}

/// The reference image: the pattern on a plane perpendicular to the optical axis at
/// `reference_mm`, `margin` extra columns on either side (column `c` is pixel `c − margin`).
pub fn render_reference(
    model: &SpeckleModel,
    intrinsics: &Intrinsics,
    pattern: &DotPattern,
    margin: usize,
) -> Vec<f32> {
    let (width, height) = (
        intrinsics.width as usize + 2 * margin,
        intrinsics.height as usize,
    );
    let mut image = integrate(width, height, model.pixel_samples, |u, v| {
        let point = pixel_ray(intrinsics, u - margin as f64, v) * model.reference_mm;
        let [up, vp] = projector_coordinate(model, intrinsics, &point);
        pattern.at(up, vp)
    });
    blur(&mut image, width, height, model.blur_sigma_px);
    image
}

/// Each pixel's mean of `sample(u, v)` over `n` × `n` points spread over its area.
fn integrate(width: usize, height: usize, n: u32, sample: impl Fn(f64, f64) -> f64) -> Vec<f32> {
    let n = n.max(1) as usize;
    let mut image = vec![0.0f32; width * height];
    for y in 0..height {
        for x in 0..width {
            let mut sum = 0.0;
            for sy in 0..n {
                for sx in 0..n {
                    let u = x as f64 - 0.5 + (sx as f64 + 0.5) / n as f64;
                    let v = y as f64 - 0.5 + (sy as f64 + 0.5) / n as f64;
                    sum += sample(u, v);
                }
            }
            image[y * width + x] = (sum / (n * n) as f64) as f32;
        }
    }
    image
}

/// Separable Gaussian blur of standard deviation `sigma` pixels, edges clamped.
fn blur(image: &mut [f32], width: usize, height: usize, sigma: f64) {
    if sigma <= 0.0 || width == 0 || height == 0 {
        return;
    }
    let radius = (3.0 * sigma).ceil() as isize;
    let mut kernel: Vec<f32> = (-radius..=radius)
        .map(|k| (-(k * k) as f64 / (2.0 * sigma * sigma)).exp() as f32)
        .collect();
    let total: f32 = kernel.iter().sum();
    kernel.iter_mut().for_each(|k| *k /= total);
    let mut scratch = vec![0.0f32; image.len()];
    let pass = |src: &[f32], dst: &mut [f32], horizontal: bool| {
        for y in 0..height {
            for x in 0..width {
                let mut acc = 0.0;
                for (k, weight) in kernel.iter().enumerate() {
                    let offset = k as isize - radius;
                    let (sx, sy) = if horizontal {
                        (
                            (x as isize + offset).clamp(0, width as isize - 1) as usize,
                            y,
                        )
                    } else {
                        (
                            x,
                            (y as isize + offset).clamp(0, height as isize - 1) as usize,
                        )
                    };
                    acc += weight * src[sy * width + sx];
                }
                dst[y * width + x] = acc;
            }
        }
    };
    pass(image, &mut scratch, true);
    pass(&scratch, image, false);
}
