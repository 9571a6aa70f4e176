//! Stage 5, statistical outlier removal on the top points, by a k-d tree or the pixel grid.

use nalgebra::Vector3;

use super::top::Top;
use crate::measure::pipeline::Reject;
use crate::measure::sor::{self, SorResult};
use crate::measure::{Detail, Flags, Measurer, SOR_GRID_RADIUS, SorMethod};

/// Fewer cleaned top points cannot be measured.
const MIN_KEPT_POINTS: usize = 10;

/// The top points and the ones outlier removal kept.
pub(in crate::measure) struct Cleaned {
    /// The top plane's inlier points.
    pub top_points: Vec<Vector3<f64>>,
    /// Per top point: kept.
    pub keep: Vec<bool>,
    /// The kept points.
    pub kept: Vec<Vector3<f64>>,
}

impl Cleaned {
    /// Whether enough points are left to measure.
    pub(in crate::measure) fn enough(&self) -> Result<(), Reject> {
        if self.kept.len() < MIN_KEPT_POINTS {
            return Err(Reject::new(Flags::LOW_POINT_DENSITY));
        }
        Ok(())
    }

    /// Keeps both clouds for dumps and reports.
    pub(in crate::measure) fn record(&self, detail: &mut Detail) {
        detail.top = self.top_points.clone();
        detail.top_kept = self.kept.clone();
    }
}

impl Measurer {
    /// Outlier removal on `top`'s inliers among the piece `cloud`, whose pixels are `pixels`.
    pub(in crate::measure) fn remove_outliers(
        &self,
        cloud: &[Vector3<f64>],
        top: &Top,
        pixels: &[usize],
    ) -> Cleaned {
        let top_points: Vec<Vector3<f64>> = top.inliers.iter().map(|&k| cloud[k]).collect();
        let sor = match self.config.sor_method {
            SorMethod::Kdtree => sor::remove_outliers_kdtree(
                &top_points,
                self.config.sor_neighbours,
                self.config.sor_ratio,
            ),
            SorMethod::Grid => self.grid_outliers(&top_points, &top.inliers, pixels),
        };
        let kept: Vec<Vector3<f64>> = top_points
            .iter()
            .zip(&sor.keep)
            .filter(|(_, k)| **k)
            .map(|(p, _)| *p)
            .collect();
        Cleaned {
            top_points,
            keep: sor.keep,
            kept,
        }
    }

    /// The grid search: neighbours within a pixel window, bounded by each ray's slope.
    fn grid_outliers(
        &self,
        top_points: &[Vector3<f64>],
        inliers: &[usize],
        pixels: &[usize],
    ) -> SorResult {
        let w = self.rays.width() as usize;
        let grid: Vec<(u32, u32)> = inliers
            .iter()
            .map(|&k| {
                let i = pixels[k];
                ((i % w) as u32, (i / w) as u32)
            })
            .collect();
        let slopes: Vec<f64> = inliers
            .iter()
            .map(|&k| {
                let ray = self.rays.ray(pixels[k]);
                ray.x.hypot(ray.y)
            })
            .collect();
        sor::remove_outliers_grid(
            top_points,
            &grid,
            &slopes,
            self.focal_px.min(self.fy_px),
            SOR_GRID_RADIUS,
            self.config.sor_neighbours,
            self.config.sor_ratio,
        )
    }
}
