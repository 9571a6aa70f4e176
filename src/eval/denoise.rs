//! The denoising experiment behind `treadgauge eval-denoise`: scores the statistical filter by PSNR (paper Eq. 7–8, Table 5–6).
//! The paper's noise types are added to a depth frame, the filter runs (outlier removal on the
//! frame's cloud, Open3D's definition, with removed and empty pixels filled from the median of
//! their kept neighbours), and PSNR is reported before and after. Where `synth` wrote the
//! noise-free depth, the sensor's own noise is scored against it too.

use std::path::PathBuf;

use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Binomial, Distribution, Normal};

use crate::eval::psnr::psnr;
use crate::frame::{DepthFrame, Intrinsics};
use crate::measure::deproject::RayTable;
use crate::measure::{SOR_GRID_RADIUS, sor};
use crate::recording::{Recording, RecordingError};

/// Which frame of which recording to score, and the seed of the added noise.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalDenoiseOptions {
    pub recording: PathBuf,
    /// The frame to use (`eval-denoise` defaults to 0).
    pub frame: u64,
    /// Seed of the added noise (`eval-denoise` defaults to 1).
    pub seed: u64,
}

/// The paper's noise types (Table 6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Noise {
    /// Additive Gaussian, σ in counts.
    Gaussian(f64),
    /// Additive binomial: B(n, ½) − n/2 counts.
    Binomial(u64),
    /// Salt and pepper: this share of pixels set to 0 or the maximum.
    Impulse(f64),
    /// Whole rows, with this probability each, offset by a Gaussian of σ 25 counts.
    Line(f64),
}

impl Noise {
    /// A name for the table.
    pub fn name(&self) -> String {
        match self {
            Noise::Gaussian(s) => format!("Gaussian σ {s}"),
            Noise::Binomial(n) => format!("binomial {n}"),
            Noise::Impulse(p) => format!("impulse {p}"),
            Noise::Line(p) => format!("line {p}"),
        }
    }
}

/// Adds `noise` to the valid pixels of `image` (0 stays 0).
pub fn add_noise(image: &[u16], width: usize, noise: Noise, rng: &mut ChaCha8Rng) -> Vec<u16> {
    let clamp = |v: f64| v.round().clamp(0.0, f64::from(u16::MAX)) as u16;
    let mut out = image.to_vec();
    match noise {
        Noise::Gaussian(sigma) => {
            let n = Normal::new(0.0, sigma)
                .unwrap_or_else(|_| Normal::new(0.0, 1.0).expect("unit normal"));
            for v in out.iter_mut().filter(|v| **v != 0) {
                *v = clamp(f64::from(*v) + n.sample(rng));
            }
        }
        Noise::Binomial(trials) => {
            let b = Binomial::new(trials, 0.5)
                .unwrap_or_else(|_| Binomial::new(1, 0.5).expect("binomial"));
            for v in out.iter_mut().filter(|v| **v != 0) {
                *v = clamp(f64::from(*v) + b.sample(rng) as f64 - trials as f64 / 2.0);
            }
        }
        Noise::Impulse(share) => {
            for v in out.iter_mut().filter(|v| **v != 0) {
                if rng.random_bool(share.clamp(0.0, 1.0)) {
                    *v = if rng.random_bool(0.5) { 0 } else { u16::MAX };
                }
            }
        }
        Noise::Line(share) => {
            let n = Normal::new(0.0, 25.0).expect("normal");
            for row in out.chunks_mut(width.max(1)) {
                if rng.random_bool(share.clamp(0.0, 1.0)) {
                    let offset = n.sample(rng);
                    for v in row.iter_mut().filter(|v| **v != 0) {
                        *v = clamp(f64::from(*v) + offset);
                    }
                }
            }
        }
    }
    out
}

/// The statistical filter on a depth image: outlier removal on its cloud (k = 15, ratio 1.5),
/// then removed and empty pixels filled with the median of the kept pixels around them (5 × 5).
pub fn statistical_filter(image: &[u16], intrinsics: &Intrinsics, unit_mm: f64) -> Vec<u16> {
    let rays = RayTable::new(intrinsics);
    let (w, h) = (intrinsics.width as usize, intrinsics.height as usize);
    let mut points = Vec::new();
    let mut pixels = Vec::new();
    let mut slopes = Vec::new();
    for (i, &v) in image.iter().enumerate() {
        if v != 0 {
            let ray = rays.ray(i);
            points.push(ray * (f64::from(v) * unit_mm));
            pixels.push(((i % w) as u32, (i / w) as u32));
            slopes.push(ray.x.hypot(ray.y));
        }
    }
    let result = sor::remove_outliers_grid(
        &points,
        &pixels,
        &slopes,
        sor::min_ray_spacing(&rays, SOR_GRID_RADIUS),
        SOR_GRID_RADIUS,
        15,
        1.5,
    );
    let mut kept = vec![0u16; image.len()];
    for ((x, y), keep) in pixels.iter().zip(&result.keep) {
        if *keep {
            let i = *y as usize * w + *x as usize;
            kept[i] = image[i];
        }
    }
    let mut out = kept.clone();
    let mut around = Vec::with_capacity(25);
    for y in 0..h {
        for x in 0..w {
            if kept[y * w + x] != 0 {
                continue;
            }
            around.clear();
            for v in y.saturating_sub(2)..(y + 3).min(h) {
                for u in x.saturating_sub(2)..(x + 3).min(w) {
                    if kept[v * w + u] != 0 {
                        around.push(kept[v * w + u]);
                    }
                }
            }
            if around.len() >= 5 {
                let mid = around.len() / 2;
                out[y * w + x] = *around.select_nth_unstable(mid).1;
            }
        }
    }
    out
}

/// One row of the table.
#[derive(Debug, Clone, PartialEq)]
pub struct DenoiseRow {
    /// What was scored.
    pub label: String,
    /// PSNR of the noisy image, dB.
    pub before_db: f64,
    /// PSNR after the filter, dB.
    pub after_db: f64,
}

fn as_f64(v: &[u16]) -> Vec<f64> {
    v.iter().map(|&x| f64::from(x)).collect()
}

/// The outcome of [`evaluate`].
#[derive(Debug, Clone, PartialEq)]
pub struct DenoiseReport {
    /// Whether PSNR is taken against the noise-free depth (`synth --true-depth`) rather than
    /// the recorded depth.
    pub against_truth: bool,
    /// One row per noise, in the table's order.
    pub rows: Vec<DenoiseRow>,
}

/// Scores the filter on one frame: the sensor's own noise where the noise-free depth is
/// recorded, then each of the paper's noise types added to the reference.
pub fn evaluate(options: &EvalDenoiseOptions) -> Result<DenoiseReport, RecordingError> {
    let rec = Recording::open(&options.recording)?;
    let intrinsics = rec.intrinsics();
    let true_column = rec.column(crate::synth::TRUE_DEPTH_COLUMN);
    let frame = rec
        .frames()?
        .find(|f| f.as_ref().map_or(true, |f| f.entry.index == options.frame))
        .ok_or_else(|| RecordingError::Write {
            path: options.recording.clone(),
            message: format!("no frame {} in the recording", options.frame),
        })??;
    let depth: &DepthFrame = &frame.depth;
    let truth = match frame.entry.meta(true_column) {
        Some(path) => Some(crate::recording::read_depth_png(
            &rec.dir().join(path),
            depth.width(),
            depth.height(),
        )?),
        None => None,
    };
    let reference = truth.clone().unwrap_or_else(|| depth.data().to_vec());
    let max = f64::from(u16::MAX);
    let mut rows = Vec::new();
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let score = |image: &[u16]| psnr(&as_f64(&reference), &as_f64(image), max).unwrap_or(f64::NAN);
    if truth.is_some() {
        let filtered = statistical_filter(depth.data(), &intrinsics, depth.unit_mm());
        rows.push(DenoiseRow {
            label: "the sensor's own noise".to_owned(),
            before_db: score(depth.data()),
            after_db: score(&filtered),
        });
    }
    for noise in [
        Noise::Gaussian(25.0),
        Noise::Binomial(50),
        Noise::Impulse(0.5),
        Noise::Line(0.5),
    ] {
        let noisy = add_noise(&reference, depth.width() as usize, noise, &mut rng);
        let filtered = statistical_filter(&noisy, &intrinsics, depth.unit_mm());
        rows.push(DenoiseRow {
            label: noise.name(),
            before_db: score(&noisy),
            after_db: score(&filtered),
        });
    }
    Ok(DenoiseReport {
        against_truth: truth.is_some(),
        rows,
    })
}
