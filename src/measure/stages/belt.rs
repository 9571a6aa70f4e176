//! Stage 2, the belt: the taught plane when configured, else the farthest large plane facing
//! the camera, found by RANSAC on the belt sample and refitted on all its inliers.

use nalgebra::Vector3;

use super::Reject;
use crate::measure::plane::Plane;
use crate::measure::ransac::{self, RansacBuffers, RansacParams};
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

/// Scratch space of the belt search, reused frame after frame.
#[derive(Debug, Clone, Default)]
pub(in crate::measure) struct BeltBuffers {
    /// Depths of a thin subsample, for their median.
    depths: Vec<f64>,
    /// Points not yet explained by a rejected plane.
    candidates: Vec<Vector3<f64>>,
    /// A RANSAC plane's inliers among the candidates.
    inliers: Vec<usize>,
    /// Which candidates survive a rejected plane.
    keep: Vec<bool>,
    /// The candidates left after a rejected plane, before they take the candidates' place.
    kept: Vec<Vector3<f64>>,
    ransac: RansacBuffers,
}

impl Measurer {
    /// The belt of this frame, from its sparse `sample`.
    pub(in crate::measure) fn belt(
        &self,
        sample: &[Vector3<f64>],
        buffers: &mut BeltBuffers,
    ) -> Result<Belt, Reject> {
        let plane = self
            .find_belt(sample, buffers)
            .ok_or(Reject::new(Flags::NO_BELT))?;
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

    fn find_belt(&self, points: &[Vector3<f64>], buffers: &mut BeltBuffers) -> Option<Plane> {
        match self.config.belt_plane {
            Some(taught) => Plane::from_coefficients(taught).map(|p| p.facing(&Vector3::zeros())),
            None => self.search_belt(points, buffers),
        }
    }

    /// The farthest large plane facing the camera, by RANSAC on `points`, refitted.
    pub(in crate::measure) fn search_belt(
        &self,
        points: &[Vector3<f64>],
        buffers: &mut BeltBuffers,
    ) -> Option<Plane> {
        if points.len() < MIN_BELT_POINTS {
            return None;
        }
        let median_depth = {
            let z = &mut buffers.depths;
            z.clear();
            z.extend(points.iter().step_by(97).map(|p| p.z));
            let mid = z.len() / 2;
            *z.select_nth_unstable_by(mid, f64::total_cmp).1
        };
        let threshold = self
            .config
            .belt_threshold_mm
            .unwrap_or_else(|| default_threshold_mm(median_depth));
        let max_tilt = self.config.max_belt_tilt_deg.to_radians().cos();
        // The first attempt searches all points; only a rejected plane makes a copy to cut.
        let mut candidates: &[Vector3<f64>] = points;
        for attempt in 0..BELT_ATTEMPTS {
            let params = RansacParams {
                max_iterations: self.config.ransac_iterations,
                threshold,
                seed: self.config.ransac_seed.wrapping_add(attempt),
                ..RansacParams::default()
            };
            let found = ransac::fit_plane_into(
                candidates,
                &params,
                |p| p.normal.z.abs() >= max_tilt,
                &mut buffers.ransac,
                &mut buffers.inliers,
            )?;
            let plane = found.plane.facing(&Vector3::zeros());
            // Something large lies beyond this plane: it is not the belt.
            let beyond = candidates
                .iter()
                .filter(|p| plane.signed_distance(p) < -3.0 * threshold)
                .count();
            if beyond * 20 < candidates.len() || attempt == BELT_ATTEMPTS - 1 {
                // On the first attempt the candidates are all the points, and the plane's
                // inliers among them (its side does not change a distance's size) are known.
                if attempt > 0 {
                    ransac::inliers_of(points, &plane, threshold, &mut buffers.inliers);
                }
                return Some(refit(points, plane, &buffers.inliers));
            }
            remove_indices(
                candidates,
                &buffers.inliers,
                &mut buffers.keep,
                &mut buffers.kept,
            );
            std::mem::swap(&mut buffers.candidates, &mut buffers.kept);
            candidates = &buffers.candidates;
            if candidates.len() < MIN_BELT_POINTS {
                return None;
            }
        }
        None
    }
}

/// `plane` refitted on its `inliers` among `points` (itself if the fit fails).
fn refit(points: &[Vector3<f64>], plane: Plane, inliers: &[usize]) -> Plane {
    Plane::fit(inliers.iter().map(|&i| points[i]))
        .map(|f| f.plane.facing(&Vector3::zeros()))
        .unwrap_or(plane)
}

/// `points` without those at `indices`, in their order, into `kept`; `keep` is scratch.
fn remove_indices(
    points: &[Vector3<f64>],
    indices: &[usize],
    keep: &mut Vec<bool>,
    kept: &mut Vec<Vector3<f64>>,
) {
    keep.clear();
    keep.resize(points.len(), true);
    for &i in indices {
        keep[i] = false;
    }
    kept.clear();
    kept.extend(
        points
            .iter()
            .zip(keep.iter())
            .filter(|(_, k)| **k)
            .map(|(p, _)| *p),
    );
}
