//! The projector's fixed dot pattern, as a diffractive element makes it: pseudo-random dots
//! in the projector's image plane, drawn once from a seed, and the pattern's brightness at any
//! projector coordinate.

use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

/// Samples per projector pixel of the rasterised pattern; looked up bilinearly in between.
const OVERSAMPLE: f64 = 2.0;

/// A pseudo-random dot pattern over a rectangle of projector pixels, rasterised once.
#[derive(Debug, Clone)]
pub struct DotPattern {
    /// Projector coordinate of raster sample (0, 0).
    origin: [f64; 2],
    /// Raster size in samples.
    size: [usize; 2],
    /// Brightness (a full dot's centre is 1), row-major.
    raster: Vec<f32>,
}

impl DotPattern {
    /// Dots at uniformly random positions (`density` per square projector pixel), each a
    /// Gaussian spot of `dot_sigma_px`, covering projector coordinates `u_range` × `v_range`.
    /// One seed, one pattern.
    pub fn new(
        seed: u64,
        u_range: [f64; 2],
        v_range: [f64; 2],
        density: f64,
        dot_sigma_px: f64,
    ) -> Self {
        let origin = [u_range[0], v_range[0]];
        let size = [
            ((u_range[1] - u_range[0]) * OVERSAMPLE).ceil().max(1.0) as usize + 1,
            ((v_range[1] - v_range[0]) * OVERSAMPLE).ceil().max(1.0) as usize + 1,
        ];
        let mut raster = vec![0.0f32; size[0] * size[1]];
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x05ee_dd07_u64);
        let area = (u_range[1] - u_range[0]) * (v_range[1] - v_range[0]);
        let dots = (area * density.max(0.0)).round() as usize;
        let sigma = dot_sigma_px.max(0.05);
        let reach = (3.0 * sigma * OVERSAMPLE).ceil() as isize;
        let inv_two_var = 1.0 / (2.0 * sigma * sigma);
        for _ in 0..dots {
            let u = rng.random_range(u_range[0]..u_range[1]);
            let v = rng.random_range(v_range[0]..v_range[1]);
            let (su, sv) = ((u - origin[0]) * OVERSAMPLE, (v - origin[1]) * OVERSAMPLE);
            let (cu, cv) = (su.round() as isize, sv.round() as isize);
            for j in (cv - reach).max(0)..=(cv + reach).min(size[1] as isize - 1) {
                for i in (cu - reach).max(0)..=(cu + reach).min(size[0] as isize - 1) {
                    let du = (i as f64 - su) / OVERSAMPLE;
                    let dv = (j as f64 - sv) / OVERSAMPLE;
                    let value = (-(du * du + dv * dv) * inv_two_var).exp() as f32;
                    let cell = &mut raster[j as usize * size[0] + i as usize];
                    // Overlapping spots saturate as light does on a sensor well, not beyond 1.
                    *cell = (*cell + value).min(1.0);
                }
            }
        }
        Self {
            origin,
            size,
            raster,
        }
    }

    /// The pattern's brightness at projector coordinate (`u`, `v`); 0 outside the pattern.
    pub fn at(&self, u: f64, v: f64) -> f64 {
        let x = (u - self.origin[0]) * OVERSAMPLE;
        let y = (v - self.origin[1]) * OVERSAMPLE;
        if !(x >= 0.0 && y >= 0.0) {
            return 0.0;
        }
        let (i, j) = (x.floor() as usize, y.floor() as usize);
        if i + 1 >= self.size[0] || j + 1 >= self.size[1] {
            return 0.0;
        }
        let (fx, fy) = (x - i as f64, y - j as f64);
        let row = |r: usize| {
            let a = f64::from(self.raster[r * self.size[0] + i]);
            let b = f64::from(self.raster[r * self.size[0] + i + 1]);
            a + (b - a) * fx
        };
        let (top, bottom) = (row(j), row(j + 1));
        top + (bottom - top) * fy
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_seed_one_pattern_and_dots_are_bright() {
        let a = DotPattern::new(3, [0.0, 40.0], [0.0, 30.0], 0.4, 0.7);
        let b = DotPattern::new(3, [0.0, 40.0], [0.0, 30.0], 0.4, 0.7);
        let c = DotPattern::new(4, [0.0, 40.0], [0.0, 30.0], 0.4, 0.7);
        assert_eq!(a.raster, b.raster);
        assert_ne!(a.raster, c.raster);
        let peak = a.raster.iter().copied().fold(0.0f32, f32::max);
        assert!(peak > 0.9, "peak {peak}");
        assert_eq!(a.at(-5.0, 3.0), 0.0);
    }
}
