//! Stage 5, statistical outlier removal on the top points, by a k-d tree or the pixel grid.

use nalgebra::Vector3;

use super::Reject;
use super::ScanPosition;
use super::top::Top;
use crate::measure::sor::{self, GridParams, GridSearch};
use crate::measure::{Detail, Flags, Measurer, SOR_GRID_RADIUS, SorMethod};

/// Fewer cleaned top points cannot be measured.
const MIN_KEPT_POINTS: usize = 10;

/// The top points and the ones outlier removal kept, in buffers lent by the measurer's
/// [`OutlierBuffers`] for one frame ([`OutlierBuffers::reuse`] takes them back).
#[derive(Debug, Clone, Default)]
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

/// The grid search's inputs and buffers, kept from frame to frame so that steady frames
/// allocate nothing for the search.
#[derive(Debug, Clone, Default)]
pub(in crate::measure) struct OutlierBuffers {
    /// Per top point: its pixel (x, y).
    pixels: Vec<(u32, u32)>,
    /// Per top point: its ray's slope.
    slopes: Vec<f64>,
    /// The search itself.
    search: GridSearch,
    /// The last frame's clouds and flags, cleared and lent to the next frame.
    spare: Cleaned,
}

impl OutlierBuffers {
    /// Takes back the buffers a frame's [`Cleaned`] held, for the next frame.
    pub(in crate::measure) fn reuse(&mut self, cleaned: Option<Cleaned>) {
        if let Some(cleaned) = cleaned {
            self.spare = cleaned;
        }
    }
}

impl Measurer {
    /// Outlier removal on `top`'s inliers among the piece `cloud`, whose pixels are `pixels`.
    pub(in crate::measure) fn remove_outliers(
        &mut self,
        cloud: &[Vector3<f64>],
        top: &Top,
        pixels: &[usize],
    ) -> Cleaned {
        let Cleaned {
            mut top_points,
            mut keep,
            mut kept,
        } = std::mem::take(&mut self.outliers.spare);
        top_points.clear();
        top_points.extend(top.inliers.iter().map(|&k| cloud[k]));
        keep.clear();
        match self.config.sor_method {
            SorMethod::Kdtree => keep.extend_from_slice(
                &sor::remove_outliers_kdtree(
                    &top_points,
                    self.config.sor_neighbours,
                    self.config.sor_ratio,
                )
                .keep,
            ),
            SorMethod::Grid => {
                keep.extend_from_slice(self.grid_outliers(&top_points, &top.inliers, pixels))
            }
        }
        kept.clear();
        kept.extend(
            top_points
                .iter()
                .zip(&keep)
                .filter(|(_, k)| **k)
                .map(|(p, _)| *p),
        );
        Cleaned {
            top_points,
            keep,
            kept,
        }
    }

    /// The grid search: neighbours within a pixel window, bounded by each ray's slope; which
    /// top points it keeps.
    fn grid_outliers(
        &mut self,
        top_points: &[Vector3<f64>],
        inliers: &[usize],
        pixels: &[usize],
    ) -> &[bool] {
        let w = self.rays.width() as usize;
        let buffers = &mut self.outliers;
        buffers.pixels.clear();
        let mut position = ScanPosition::new(w);
        buffers.pixels.extend(inliers.iter().map(|&k| {
            let (column, row) = position.locate(pixels[k]);
            (column as u32, row as u32)
        }));
        buffers.slopes.clear();
        // The slope only scales the search's early-exit bound, whose spacing margin covers an
        // ulp either way, so a plain root does instead of libm's slower `hypot`.
        buffers.slopes.extend(inliers.iter().map(|&k| {
            let ray = self.rays.ray(pixels[k]);
            (ray.x * ray.x + ray.y * ray.y).sqrt()
        }));
        let params = GridParams {
            ray_spacing: self.sor_ray_spacing,
            radius: SOR_GRID_RADIUS,
            neighbours: self.config.sor_neighbours,
            ratio: self.config.sor_ratio,
        };
        buffers
            .search
            .keep(top_points, &buffers.pixels, &buffers.slopes, &params)
    }
}
