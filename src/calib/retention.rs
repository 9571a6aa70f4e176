//! Corner retention, as the paper does it and honestly. For a retention rate r, the (1 − r)
//! share of corners with the largest residuals in the full calibration is dropped (ranked
//! across all views, never leaving a view with fewer than [`MIN_CORNERS_PER_VIEW`]), the
//! cameras are recalibrated on the rest, and three figures are taken with the new model:
//!
//! - `kept_px`: RMS on the kept corners, the paper's figure. It falls as corners are dropped
//!   whatever they were, so it cannot choose r.
//! - `all_px`: RMS on every corner. The full calibration is the least-squares optimum of exactly
//!   this sum, so `all_px` is lowest at r = 1 on any data, however bad some corners are: it
//!   cannot choose r either; it shows what dropping costs.
//! - `inliers_px`: RMS on every corner except the gross errors of the full calibration (a
//!   residual over [`GROSS_ERROR_FACTOR`] × its robust RMS). Corners retention drops that are
//!   not gross errors are still scored, held out of the fit: dropping good corners costs, and
//!   dropping bad ones helps. On data without gross errors it is `all_px` and so best at r = 1;
//!   with some, it is best at the r that drops just them. This is the score r is chosen by,
//!   unless the user asks for the paper's.
//!
//! NSGA-II minimises (IR mono, stereo) over r as the paper does; because r has one dimension,
//! a dense scan of r gives the exact front and checks it. Both use the same grid of r (step
//! 0.01 by default): a retention is a whole number of corners and every evaluation is a set of
//! calibrations, so points are memoised by the number of corners dropped.

use std::cell::RefCell;
use std::collections::HashMap;

use super::camera::{CameraModel, Pose};
use super::mono::{self, CalibError, Correspondences, FreeParams, MonoCalibration};
use super::nsga2::{Nsga2Params, dominates, nsga2};
use super::stereo::{self, StereoCalibration};

/// A view keeps at least this many corners: six for its pose, and spare for a stable fit.
pub const MIN_CORNERS_PER_VIEW: usize = 8;

/// √2 / √(2 ln 2): the median length of a 2-D Gaussian residual times this is its RMS.
const MEDIAN_TO_RMS: f64 = 1.201_122_408_786_449;

/// A corner whose full-calibration residual exceeds this many robust RMS is a gross error. For
/// Gaussian residuals, P(|r| > k·RMS) = exp(−k²): 1e-7 at k = 4, so no good corner of a
/// thousand is one, while a corner shifted by a pixel or more at a 0.2 px noise level is.
pub const GROSS_ERROR_FACTOR: f64 = 4.0;

/// One camera's views and image size.
#[derive(Clone, Debug)]
pub struct CameraViews {
    /// The views' corners, all of the board, in the board's order.
    pub views: Vec<Correspondences>,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

/// Which figure chooses r.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Selection {
    /// `inliers_px` (the default).
    Inliers,
    /// The paper's `kept_px`, which always prefers dropping more.
    Kept,
}

/// The three figures of one camera or of the pair at one retention rate.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Scores {
    /// RMS on the kept corners (the paper's figure), px.
    pub kept_px: f64,
    /// RMS on all corners, same model, px.
    pub all_px: f64,
    /// RMS on all corners but the full calibration's gross errors, same model, px.
    pub inliers_px: f64,
}

impl Scores {
    fn selected(&self, selection: Selection) -> f64 {
        match selection {
            Selection::Inliers => self.inliers_px,
            Selection::Kept => self.kept_px,
        }
    }
}

/// Everything measured at one retention rate.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RetentionPoint {
    /// The retention rate on the grid.
    pub r: f64,
    /// Corners (or pairs of corners) dropped.
    pub dropped: usize,
    /// The left (depth/IR) camera alone.
    pub left: Scores,
    /// The right (colour) camera alone, for pairs.
    pub right: Option<Scores>,
    /// The pair, with both cameras' intrinsics fixed.
    pub stereo: Option<Scores>,
}

/// A full calibration of one camera or a pair on a subset of the corners.
#[derive(Clone, Debug)]
pub struct Fit {
    /// The left camera.
    pub left: MonoCalibration,
    /// The right camera.
    pub right: Option<MonoCalibration>,
    /// The pair.
    pub stereo: Option<StereoCalibration>,
}

/// The calibration problem with its full solution and the corner ranking.
pub struct Retention<'a> {
    left: &'a CameraViews,
    right: Option<&'a CameraViews>,
    free: FreeParams,
    /// The calibration on every corner.
    pub full: Fit,
    /// Corners, (view, index), from the largest full-calibration residual down.
    ranking: Vec<(usize, usize)>,
    /// Per view, which corners are not gross errors of the full calibration.
    inliers: Vec<Vec<bool>>,
    /// Gross errors found in the full calibration.
    pub gross_errors: usize,
    memo: RefCell<HashMap<usize, (RetentionPoint, Fit)>>,
}

fn norm(r: [f64; 2]) -> f64 {
    (r[0] * r[0] + r[1] * r[1]).sqrt()
}

fn subset(views: &[Correspondences], keep: &[Vec<bool>]) -> Vec<Correspondences> {
    views.iter().zip(keep).map(|(v, k)| v.subset(k)).collect()
}

fn robust_rms(errors: &mut [f64]) -> f64 {
    if errors.is_empty() {
        return 0.0;
    }
    errors.sort_by(f64::total_cmp);
    let n = errors.len();
    let median = if n % 2 == 1 {
        errors[n / 2]
    } else {
        (errors[n / 2 - 1] + errors[n / 2]) / 2.0
    };
    median * MEDIAN_TO_RMS
}

impl<'a> Retention<'a> {
    /// Calibrates on every corner and ranks them. A pair's views are matched by index, and a
    /// corner is ranked by the larger of its two residuals; dropping it drops it from both
    /// images.
    pub fn new(
        left: &'a CameraViews,
        right: Option<&'a CameraViews>,
        free: FreeParams,
    ) -> Result<Self, CalibError> {
        let keep_all: Vec<Vec<bool>> = left
            .views
            .iter()
            .map(|v| vec![true; v.image.len()])
            .collect();
        let full = fit(left, right, free, &keep_all, None)?;
        let mut ranked: Vec<((usize, usize), f64)> = Vec::new();
        let mut left_errors = Vec::new();
        let mut right_errors = Vec::new();
        let mut per_corner = Vec::new();
        for (v, view) in left.views.iter().enumerate() {
            let l = mono::residuals(&full.left.model, &full.left.poses[v], view);
            let r = match (right, &full.right) {
                (Some(cam), Some(cal)) => mono::residuals(&cal.model, &cal.poses[v], &cam.views[v]),
                _ => Vec::new(),
            };
            for (k, res) in l.iter().enumerate() {
                let (el, er) = (norm(*res), r.get(k).map_or(0.0, |x| norm(*x)));
                left_errors.push(el);
                right_errors.extend(r.get(k).map(|_| er));
                per_corner.push(((v, k), el, er));
                ranked.push(((v, k), el.max(er)));
            }
        }
        ranked.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        let left_limit = GROSS_ERROR_FACTOR * robust_rms(&mut left_errors);
        let right_limit = GROSS_ERROR_FACTOR * robust_rms(&mut right_errors);
        let mut inliers: Vec<Vec<bool>> = left
            .views
            .iter()
            .map(|v| vec![true; v.image.len()])
            .collect();
        let mut gross_errors = 0;
        for ((v, k), el, er) in per_corner {
            if el > left_limit || (right.is_some() && er > right_limit) {
                inliers[v][k] = false;
                gross_errors += 1;
            }
        }
        Ok(Self {
            left,
            right,
            free,
            full,
            ranking: ranked.into_iter().map(|(c, _)| c).collect(),
            inliers,
            gross_errors,
            memo: RefCell::new(HashMap::new()),
        })
    }

    /// Corners (per camera) in the problem.
    pub fn corner_count(&self) -> usize {
        self.ranking.len()
    }

    /// Which corners are kept at `dropped` drops.
    pub fn keep_mask(&self, dropped: usize) -> Vec<Vec<bool>> {
        let mut keep: Vec<Vec<bool>> = self
            .left
            .views
            .iter()
            .map(|v| vec![true; v.image.len()])
            .collect();
        let mut remaining: Vec<usize> = keep.iter().map(Vec::len).collect();
        let mut done = 0;
        for &(v, k) in &self.ranking {
            if done == dropped {
                break;
            }
            if remaining[v] > MIN_CORNERS_PER_VIEW {
                keep[v][k] = false;
                remaining[v] -= 1;
                done += 1;
            }
        }
        keep
    }

    /// Corners dropped at retention `r`.
    pub fn dropped_at(&self, r: f64) -> usize {
        ((1.0 - r.clamp(0.0, 1.0)) * self.corner_count() as f64).round() as usize
    }

    /// The calibration on the corners kept at `r` (the one [`Self::evaluate`] scored).
    pub fn fit_at(&self, r: f64) -> Result<Fit, CalibError> {
        self.evaluate_with_fit(r).map(|(_, fit)| fit)
    }

    /// Every figure at retention `r` (memoised by the number dropped).
    pub fn evaluate(&self, r: f64) -> Result<RetentionPoint, CalibError> {
        self.evaluate_with_fit(r).map(|(point, _)| point)
    }

    fn evaluate_with_fit(&self, r: f64) -> Result<(RetentionPoint, Fit), CalibError> {
        let dropped = self.dropped_at(r);
        if let Some(memo) = self.memo.borrow().get(&dropped) {
            return Ok(memo.clone());
        }
        let keep = self.keep_mask(dropped);
        let fitted = fit(self.left, self.right, self.free, &keep, Some(&self.full))?;
        let inlier_left = subset(&self.left.views, &self.inliers);
        let scores = |kept_px: f64,
                      model: &CameraModel,
                      poses: &[Pose],
                      views: &[Correspondences],
                      inliers: &[Correspondences]| Scores {
            kept_px,
            all_px: mono::summarise(*model, poses.to_vec(), views).rms_px,
            inliers_px: mono::summarise(*model, poses.to_vec(), inliers).rms_px,
        };
        let mut point = RetentionPoint {
            r,
            dropped,
            left: scores(
                fitted.left.rms_px,
                &fitted.left.model,
                &fitted.left.poses,
                &self.left.views,
                &inlier_left,
            ),
            right: None,
            stereo: None,
        };
        if let (Some(cam), Some(cal), Some(pair)) = (self.right, &fitted.right, &fitted.stereo) {
            let inlier_right = subset(&cam.views, &self.inliers);
            point.right = Some(scores(
                cal.rms_px,
                &cal.model,
                &cal.poses,
                &cam.views,
                &inlier_right,
            ));
            let on = |l: &[Correspondences], r: &[Correspondences]| {
                stereo::summarise(
                    pair.left_to_right,
                    pair.left_poses.clone(),
                    l,
                    r,
                    &fitted.left.model,
                    &cal.model,
                )
                .rms_px
            };
            point.stereo = Some(Scores {
                kept_px: pair.rms_px,
                all_px: on(&self.left.views, &cam.views),
                inliers_px: on(&inlier_left, &inlier_right),
            });
        }
        self.memo
            .borrow_mut()
            .insert(dropped, (point.clone(), fitted.clone()));
        Ok((point, fitted))
    }
}

/// Calibrates the left camera, the right camera and the pair on the kept corners; `start`
/// warm-starts every fit from an earlier solution.
fn fit(
    left: &CameraViews,
    right: Option<&CameraViews>,
    free: FreeParams,
    keep: &[Vec<bool>],
    start: Option<&Fit>,
) -> Result<Fit, CalibError> {
    let kept_left = subset(&left.views, keep);
    let left_cal = mono::calibrate(
        &kept_left,
        left.width,
        left.height,
        free,
        start.map(|s| (&s.left.model, s.left.poses.as_slice())),
    )?;
    let Some(cam) = right else {
        return Ok(Fit {
            left: left_cal,
            right: None,
            stereo: None,
        });
    };
    let kept_right = subset(&cam.views, keep);
    let right_start = start.and_then(|s| s.right.as_ref());
    let right_cal = mono::calibrate(
        &kept_right,
        cam.width,
        cam.height,
        free,
        right_start.map(|s| (&s.model, s.poses.as_slice())),
    )?;
    let pair = stereo::calibrate(
        &kept_left,
        &kept_right,
        &left_cal.model,
        &right_cal.model,
        &left_cal.poses,
        &right_cal.poses,
    );
    Ok(Fit {
        left: left_cal,
        right: Some(right_cal),
        stereo: Some(pair),
    })
}

/// The outcome of the retention search.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RetentionReport {
    /// What chose r.
    pub selection: Selection,
    /// The grid step of r.
    pub step: f64,
    /// Every grid point from 0.5 to 1, ascending r.
    pub scan: Vec<RetentionPoint>,
    /// The scan's non-dominated points (the exact front), ascending r.
    pub scan_front: Vec<f64>,
    /// NSGA-II's final front (r values on the grid), ascending r; empty when not run.
    pub nsga_front: Vec<f64>,
    pub chosen: RetentionPoint,
}

/// How the search runs.
#[derive(Clone, Copy, Debug)]
pub struct SearchParams {
    /// Which figure chooses r.
    pub selection: Selection,
    /// Grid step of r.
    pub step: f64,
    /// Lowest r considered (the paper's 0.5).
    pub r_min: f64,
    /// Run NSGA-II (otherwise choose from the scan alone).
    pub nsga: bool,
    /// NSGA-II's settings.
    pub nsga_params: Nsga2Params,
}

impl Default for SearchParams {
    fn default() -> Self {
        Self {
            selection: Selection::Inliers,
            step: 0.01,
            r_min: 0.5,
            nsga: true,
            nsga_params: Nsga2Params::default(),
        }
    }
}

impl Retention<'_> {
    fn objectives(&self, point: &RetentionPoint, selection: Selection) -> Vec<f64> {
        match &point.stereo {
            Some(pair) => vec![point.left.selected(selection), pair.selected(selection)],
            None => vec![point.left.selected(selection)],
        }
    }

    fn snap(&self, r: f64, params: &SearchParams) -> f64 {
        let steps = ((r - params.r_min) / params.step).round();
        (params.r_min + steps * params.step).clamp(params.r_min, 1.0)
    }

    /// Scans r over the grid, runs NSGA-II on the same grid, and chooses: the NSGA-II front's
    /// point with the lowest stereo (for one camera: mono) figure.
    pub fn search(&self, params: &SearchParams) -> Result<RetentionReport, CalibError> {
        let steps = ((1.0 - params.r_min) / params.step).round() as usize;
        let mut scan = Vec::with_capacity(steps + 1);
        for i in 0..=steps {
            let r = (params.r_min + i as f64 * params.step).min(1.0);
            scan.push(self.evaluate(r)?);
        }
        let objectives: Vec<Vec<f64>> = scan
            .iter()
            .map(|p| self.objectives(p, params.selection))
            .collect();
        let scan_front: Vec<f64> = scan
            .iter()
            .zip(&objectives)
            .filter(|(_, f)| !objectives.iter().any(|g| dominates(g, f)))
            .map(|(p, _)| p.r)
            .collect();
        let last = |f: &[f64]| f.last().copied().unwrap_or(f64::INFINITY);
        let best_of = |rs: &[f64]| -> Option<RetentionPoint> {
            rs.iter()
                .filter_map(|r| scan.iter().find(|p| (p.r - r).abs() < params.step / 2.0))
                .min_by(|a, b| {
                    last(&self.objectives(a, params.selection))
                        .total_cmp(&last(&self.objectives(b, params.selection)))
                        .then(b.r.total_cmp(&a.r))
                })
                .cloned()
        };
        let mut nsga_front = Vec::new();
        if params.nsga {
            let front = nsga2(
                &[(params.r_min, 1.0)],
                |x| {
                    let r = self.snap(x[0], params);
                    self.evaluate(r)
                        .map(|p| self.objectives(&p, params.selection))
                        .unwrap_or_else(|_| {
                            vec![f64::INFINITY; if self.right.is_some() { 2 } else { 1 }]
                        })
                },
                &params.nsga_params,
            );
            nsga_front = front.iter().map(|s| self.snap(s.x[0], params)).collect();
            nsga_front.dedup_by(|a, b| (*a - *b).abs() < params.step / 2.0);
        }
        let chosen = best_of(if params.nsga {
            &nsga_front
        } else {
            &scan_front
        })
        .or_else(|| scan.last().cloned())
        .ok_or(CalibError::TooFewViews(0))?;
        Ok(RetentionReport {
            selection: params.selection,
            step: params.step,
            scan,
            scan_front,
            nsga_front,
            chosen,
        })
    }
}
