//! Stage 2, the belt: the taught plane when configured, else the farthest large plane facing
//! the camera, found by RANSAC on the belt sample and refitted on all its inliers.

use nalgebra::Vector3;

use crate::measure::pipeline::Reject;
use crate::measure::plane::Plane;
use crate::measure::ransac::{self, RansacParams};
use crate::measure::{Flags, Measurer, default_threshold_mm};

/// Fewest candidate points a belt search goes on with.
const MIN_BELT_POINTS: usize = 50;
/// Planes tried before the last one is taken whatever lies beyond it.
const BELT_ATTEMPTS: u64 = 3;

/// The belt plane and what follows from it for the later stages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(in crate::measure) struct Belt {
    /// The plane, normal towards the camera.
    pub plane: Plane,
    /// Depth of the belt on the optical axis, mm.
    pub depth: f64,
    /// Distance from the plane within which a pixel counts as belt, mm.
    pub threshold: f64,
}

impl Measurer {
    /// The belt of this frame, from its sparse `sample`.
    pub(in crate::measure) fn belt(&self, sample: &[Vector3<f64>]) -> Result<Belt, Reject> {
        let plane = self.find_belt(sample).ok_or(Reject::new(Flags::NO_BELT))?;
        let depth = -plane.offset / plane.normal.z.abs().max(1e-6);
        let threshold = self
            .config
            .belt_threshold_mm
            .unwrap_or_else(|| default_threshold_mm(depth));
        Ok(Belt {
            plane,
            depth,
            threshold,
        })
    }

    fn find_belt(&self, points: &[Vector3<f64>]) -> Option<Plane> {
        match self.config.belt_plane {
            Some(taught) => Plane::from_coefficients(taught).map(|p| p.facing(&Vector3::zeros())),
            None => self.search_belt(points),
        }
    }

    /// The farthest large plane facing the camera, by RANSAC on `points`, refitted.
    pub(in crate::measure) fn search_belt(&self, points: &[Vector3<f64>]) -> Option<Plane> {
        if points.len() < MIN_BELT_POINTS {
            return None;
        }
        let median_depth = {
            let mut z: Vec<f64> = points.iter().step_by(97).map(|p| p.z).collect();
            let mid = z.len() / 2;
            *z.select_nth_unstable_by(mid, f64::total_cmp).1
        };
        let threshold = self
            .config
            .belt_threshold_mm
            .unwrap_or_else(|| default_threshold_mm(median_depth));
        let max_tilt = self.config.max_belt_tilt_deg.to_radians().cos();
        let mut candidates: Vec<Vector3<f64>> = points.to_vec();
        for attempt in 0..BELT_ATTEMPTS {
            let params = RansacParams {
                max_iterations: self.config.ransac_iterations,
                threshold,
                seed: self.config.ransac_seed.wrapping_add(attempt),
                ..RansacParams::default()
            };
            let found =
                ransac::fit_plane_where(&candidates, &params, |p| p.normal.z.abs() >= max_tilt)?;
            let plane = found.plane.facing(&Vector3::zeros());
            // Something large lies beyond this plane: it is not the belt.
            let beyond = candidates
                .iter()
                .filter(|p| plane.signed_distance(p) < -3.0 * threshold)
                .count();
            if beyond * 20 < candidates.len() || attempt == BELT_ATTEMPTS - 1 {
                return Some(refit(points, plane, threshold));
            }
            remove_indices(&mut candidates, &found.inliers);
            if candidates.len() < MIN_BELT_POINTS {
                return None;
            }
        }
        None
    }
}

/// `plane` refitted on all of `points` within `threshold` of it (itself if the fit fails).
fn refit(points: &[Vector3<f64>], plane: Plane, threshold: f64) -> Plane {
    let inliers = points
        .iter()
        .filter(|p| plane.signed_distance(p).abs() <= threshold)
        .copied();
    Plane::fit(inliers)
        .map(|f| f.plane.facing(&Vector3::zeros()))
        .unwrap_or(plane)
}

/// Drops the points at `indices`, keeping the others' order.
fn remove_indices(points: &mut Vec<Vector3<f64>>, indices: &[usize]) {
    let mut keep = vec![true; points.len()];
    for &i in indices {
        keep[i] = false;
    }
    let mut k = 0;
    points.retain(|_| {
        k += 1;
        keep[k - 1]
    });
}
