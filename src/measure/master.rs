//! Mastering: the residual systematic error of a gauge, fitted from frames of a master piece
//! of known size, and its correction of later measurements. Pure arithmetic; the file that
//! holds a taught model is `calib::master_file`, the command that teaches it `teach-master`.
//!
//! # The model
//! A depth sensor that block-matches a projected pattern places the top face's edges where
//! its matching windows let it, not where they are: windows straddling an edge are pulled
//! towards the brighter surface (the belt), and on the side facing the projector the shadow
//! and the pattern's shift add their own offset. These offsets are fixed in *pixels* (window
//! size, shadow geometry), so they are modelled in pixels and turned into millimetres with the
//! local scale of the top face (`mm_per_px`, ≈ z / f).
//!
//! Each rectangle side has an outward image-plane normal `n`; with `p` the projector's
//! direction in the image (+x for a projector at the camera's right), the side moves outward by
//!
//! `δ(n) = a + b·(n·p)²` px:
//!
//! a common offset `a` (window fattening, the belt's brightness winning mixed windows) and an
//! anisotropic one `b` along the projector axis, where matching slides along the epipolar
//! lines and the shadow lies: the sides facing the projector or away from it get `a + b`, the
//! walls (n ⟂ p) `a` alone. A dimension sees the sum over its two opposite sides, so with θ
//! the length axis' angle to `p`:
//!
//! - length: `L_measured − L = k·(2a + s·cos²θ)`,
//! - width:  `W_measured − W = k·(2a + s·sin²θ)`, with `s = 2b` and `k` mm/px,
//! - thickness: `T_measured − T = t` mm.
//!
//! The suggested alternative `a + b·max(n·p, 0) + c·max(−n·p, 0)` (pair sums in `|cos θ|`,
//! `|sin θ|`) separates the facing and the averted side, but a dimension only ever sees their
//! sum; on speckle scenes at yaw −30…30° the squared form fits the width's change with yaw
//! with half the residual (0.29 against 0.51 mm RMS on eight teaching poses) and predicts
//! held-out poses better, so it is the one used. `(a, s)` come from a linear least-squares fit
//! over both dimensions of every pose, `t` is the mean thickness error.
//!
//! # What the master must cover
//! At one yaw only, `s` is indistinguishable from a constant difference between the length's
//! and the width's error, and the correction would hold only at that yaw: [`fit`] therefore
//! asks for poses whose projector share on the width axis (`sin²θ`) spans at least
//! [`MIN_AXIS_SPREAD`] (yaws at least about 13° apart around the running direction), and for
//! a well-conditioned design. Leave-one-pose-out residuals show whether the model generalises.
//!
//! # Limits
//! The taught offsets hold for pieces of the master's compound and belt (they depend on the
//! albedo contrast), at heights near the master's: the shadow's width grows with the height,
//! and a single master cannot separate that growth from the rest. The file records the
//! master's size so that a report can say what the model was taught on.

use serde::{Deserialize, Serialize};

use super::Measurement;
use super::deproject::ProjectorSide;
use crate::measurand::{Measurand, PerMeasurand};

/// Fewest valid poses a master must give (the model has three terms; leave-one-out needs
/// more than that to say anything).
pub const MIN_POSES: usize = 5;

/// Least spread of `sin²θ` (the projector's share on the width axis) over the poses.
pub const MIN_AXIS_SPREAD: f64 = 0.05;

/// Largest condition number of the (column-normalised) design the fit accepts.
pub const MAX_CONDITION: f64 = 1e3;

/// A fitted correction: per-side edge offsets in pixels and a thickness offset.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MasterModel {
    /// `a`: outward offset of every side, px.
    pub common_px: f64,
    /// `s = 2b`: extra outward offset of a pair of opposite sides, px, weighted by the squared
    /// cosine of their normal to the projector direction.
    pub projector_px: f64,
    /// `t`: thickness error, mm.
    pub thickness_mm: f64,
    /// The projector side the terms were taught under (it decides which sides face it).
    pub projector: ProjectorSide,
}

/// One pose of the master as the pipeline measured it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MasterPose {
    /// Measured value of each measurand, mm (uncorrected).
    pub measured_mm: PerMeasurand<f64>,
    /// Local scale of the top face, mm per pixel.
    pub mm_per_px: f64,
    /// Angle of the length axis in the image from the projector's direction, degrees.
    pub axis_to_projector_deg: f64,
}

impl MasterPose {
    /// The pose of a measurement, when it has every measurand and its image geometry.
    pub fn from_measurement(m: &Measurement, projector: ProjectorSide) -> Option<Self> {
        let measured_mm = m.values_mm().all()?;
        let pose = m.image_pose?;
        let pose = Self {
            measured_mm,
            mm_per_px: pose.mm_per_px,
            axis_to_projector_deg: pose.length_axis_deg - projector_angle_deg(projector),
        };
        pose.is_finite().then_some(pose)
    }

    fn is_finite(&self) -> bool {
        self.measured_mm.values().all(|v| v.is_finite())
            && self.mm_per_px.is_finite()
            && self.mm_per_px > 0.0
            && self.axis_to_projector_deg.is_finite()
    }

    /// `(cos²θ, sin²θ)`: the projector's share on the length and the width axis.
    fn shares(&self) -> (f64, f64) {
        let (sin, cos) = self.axis_to_projector_deg.to_radians().sin_cos();
        (cos * cos, sin * sin)
    }
}

/// The image angle of the projector's direction `p` from +x, degrees (y down): 0° for a
/// projector at the IR camera's +x, 180° at −x.
pub fn projector_angle_deg(side: ProjectorSide) -> f64 {
    match side {
        ProjectorSide::Right => 0.0,
        ProjectorSide::Left => 180.0,
    }
}

/// How well the model predicts a pose it was not fitted on, per dimension.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LooResidual {
    /// Mean residual (corrected − true), mm.
    pub mean_mm: f64,
    /// RMS residual, mm.
    pub rms_mm: f64,
    /// Largest |residual|, mm.
    pub max_abs_mm: f64,
}

impl LooResidual {
    fn of(values: &[f64]) -> Self {
        let n = values.len().max(1) as f64;
        Self {
            mean_mm: values.iter().sum::<f64>() / n,
            rms_mm: (values.iter().map(|v| v * v).sum::<f64>() / n).sqrt(),
            max_abs_mm: values.iter().fold(0.0, |a, v| a.max(v.abs())),
        }
    }
}

/// A fit and how far to trust it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MasterFit {
    /// The model fitted on every valid pose.
    pub model: MasterModel,
    /// Valid poses used.
    pub poses: usize,
    /// Per pose, each measurand's error (corrected − true) with the model fitted on the
    /// others, mm.
    pub loo_per_pose_mm: Vec<PerMeasurand<f64>>,
    /// Leave-one-pose-out residuals per measurand.
    pub loo: PerMeasurand<LooResidual>,
    /// Per pose, each measurand's error before any correction, mm.
    pub raw_error_mm: Vec<PerMeasurand<f64>>,
    /// Condition number of the column-normalised design.
    pub condition: f64,
}

/// Why a master's poses cannot be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MasterError {
    /// Not enough poses with length, width and thickness.
    #[error(
        "too few valid poses: {valid} of {total} measured the whole master; mastering needs at least {needed} \
         (place the master at 5–10 positions and yaws)"
    )]
    TooFewPoses {
        /// Poses with every dimension.
        valid: usize,
        /// Poses offered.
        total: usize,
        /// [`MIN_POSES`].
        needed: usize,
    },
    /// Every pose has nearly the same yaw, so the projector term cannot be told apart.
    #[error(
        "the poses do not cover both axes: the projector's share on the width axis (sin²θ) spans only \
         {spread:.3} (needs ≥ {needed:.3}); turn the master between poses, e.g. −25°, 0°, +25° from the belt's direction"
    )]
    OneAxisOnly {
        /// max − min of `sin²θ` over the poses.
        spread: f64,
        /// [`MIN_AXIS_SPREAD`].
        needed: f64,
    },
    /// The design cannot separate the terms numerically.
    #[error(
        "the poses give an ill-conditioned fit (condition {condition:.0} > {MAX_CONDITION:.0})"
    )]
    IllConditioned {
        /// The condition number found.
        condition: f64,
    },
    /// The master's size is not a positive size.
    #[error("the master's size must be a positive length per measurand, got {}", size_text(.0))]
    BadMasterSize(PerMeasurand<f64>),
}

/// `length 200 mm, width 150 mm, …`, for messages.
fn size_text(size: &PerMeasurand<f64>) -> String {
    size.iter()
        .map(|(m, v)| format!("{m} {v} mm"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Fits the model to `poses` of a master of true size `master_mm`; poses with a missing or
/// non-finite value are left out, and counted as invalid.
/// `projector` is the side of the sensor the poses' angles are measured from.
pub fn fit(
    poses: &[Option<MasterPose>],
    master_mm: PerMeasurand<f64>,
    projector: ProjectorSide,
) -> Result<MasterFit, MasterError> {
    if !master_mm.values().all(|v| v.is_finite() && *v > 0.0) {
        return Err(MasterError::BadMasterSize(master_mm));
    }
    let valid: Vec<MasterPose> = poses
        .iter()
        .flatten()
        .copied()
        .filter(|p| p.is_finite())
        .collect();
    if valid.len() < MIN_POSES {
        return Err(MasterError::TooFewPoses {
            valid: valid.len(),
            total: poses.len(),
            needed: MIN_POSES,
        });
    }
    let sins: Vec<f64> = valid.iter().map(|p| p.shares().1).collect();
    let spread = sins.iter().fold(f64::NEG_INFINITY, |a, &v| a.max(v))
        - sins.iter().fold(f64::INFINITY, |a, &v| a.min(v));
    if spread < MIN_AXIS_SPREAD {
        return Err(MasterError::OneAxisOnly {
            spread,
            needed: MIN_AXIS_SPREAD,
        });
    }
    let condition = condition_number(&valid);
    if condition.is_nan() || condition > MAX_CONDITION {
        return Err(MasterError::IllConditioned { condition });
    }
    let model =
        solve(&valid, master_mm, projector).ok_or(MasterError::IllConditioned { condition })?;
    let raw_error_mm: Vec<PerMeasurand<f64>> =
        valid.iter().map(|p| error_mm(p, master_mm)).collect();
    let loo_per_pose_mm: Vec<PerMeasurand<f64>> = (0..valid.len())
        .map(|i| {
            let others: Vec<MasterPose> = valid
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, p)| *p)
                .collect();
            // Without pose i the design may be degenerate; then the pose is predicted by
            // nothing, and its raw error stands.
            let held_out =
                solve(&others, master_mm, projector).unwrap_or(MasterModel::none(projector));
            corrected_error_mm(&held_out, &valid[i], master_mm)
        })
        .collect();
    let loo = PerMeasurand::from_fn(|m| {
        let column: Vec<f64> = loo_per_pose_mm.iter().map(|e| e[m]).collect();
        LooResidual::of(&column)
    });
    Ok(MasterFit {
        model,
        poses: valid.len(),
        loo_per_pose_mm,
        loo,
        raw_error_mm,
        condition,
    })
}

impl MasterModel {
    /// No correction.
    pub fn none(projector: ProjectorSide) -> Self {
        Self {
            common_px: 0.0,
            projector_px: 0.0,
            thickness_mm: 0.0,
            projector,
        }
    }

    /// What the model says the pipeline adds to each measurand at this pose, mm.
    pub fn offsets_mm(&self, mm_per_px: f64, axis_to_projector_deg: f64) -> PerMeasurand<f64> {
        let (sin, cos) = axis_to_projector_deg.to_radians().sin_cos();
        PerMeasurand::from_fn(|m| match m {
            Measurand::Length => mm_per_px * (2.0 * self.common_px + self.projector_px * cos * cos),
            Measurand::Width => mm_per_px * (2.0 * self.common_px + self.projector_px * sin * sin),
            Measurand::Thickness => self.thickness_mm,
        })
    }

    /// What the model says the pipeline adds to `m` when the image pose is unknown, mm:
    /// only what does not depend on the pose (the edges' offsets are in pixels).
    fn offset_without_pose_mm(&self, m: Measurand) -> Option<f64> {
        match m {
            Measurand::Length | Measurand::Width => None,
            Measurand::Thickness => Some(self.thickness_mm),
        }
    }
}

/// Corrects a measurement's measurands; the uncorrected values go to `m.uncorrected_mm`.
/// Values that are absent stay absent; length and width need the measurement's image pose
/// (they have it whenever the edges were fitted).
pub fn apply(model: &MasterModel, m: &mut Measurement) {
    let projector = model.projector;
    let uncorrected = m.values_mm();
    if uncorrected.values().all(Option::is_none) {
        return;
    }
    m.uncorrected_mm = Some(uncorrected);
    let offsets = m.image_pose.map(|pose| {
        model.offsets_mm(
            pose.mm_per_px,
            pose.length_axis_deg - projector_angle_deg(projector),
        )
    });
    let corrected = PerMeasurand::from_fn(|q| {
        let offset = match offsets {
            Some(offsets) => Some(offsets[q]),
            None => model.offset_without_pose_mm(q),
        };
        match (uncorrected[q], offset) {
            (Some(v), Some(d)) => Some(v - d),
            (v, None) => v,
            (None, Some(_)) => None,
        }
    });
    // `Measurement` keeps one field per measurand; the exhaustive match names a new one.
    for q in Measurand::ALL {
        let field = match q {
            Measurand::Length => &mut m.length_mm,
            Measurand::Width => &mut m.width_mm,
            Measurand::Thickness => &mut m.thickness_mm,
        };
        *field = corrected[q];
    }
}

fn error_mm(pose: &MasterPose, master_mm: PerMeasurand<f64>) -> PerMeasurand<f64> {
    PerMeasurand::from_fn(|m| pose.measured_mm[m] - master_mm[m])
}

fn corrected_error_mm(
    model: &MasterModel,
    pose: &MasterPose,
    master_mm: PerMeasurand<f64>,
) -> PerMeasurand<f64> {
    let offsets = model.offsets_mm(pose.mm_per_px, pose.axis_to_projector_deg);
    let raw = error_mm(pose, master_mm);
    PerMeasurand::from_fn(|m| raw[m] - offsets[m])
}

/// The design rows `[2k, k·share]` and targets (errors in mm) of the length and width of
/// every pose.
fn design(
    poses: &[MasterPose],
    master_mm: PerMeasurand<f64>,
) -> (nalgebra::DMatrix<f64>, Vec<f64>) {
    let mut rows = Vec::with_capacity(poses.len() * 4);
    let mut targets = Vec::with_capacity(poses.len() * 2);
    for pose in poses {
        let (cos, sin) = pose.shares();
        let error = error_mm(pose, master_mm);
        for (share, e) in [
            (cos, error[Measurand::Length]),
            (sin, error[Measurand::Width]),
        ] {
            rows.extend([2.0 * pose.mm_per_px, pose.mm_per_px * share]);
            targets.push(e);
        }
    }
    (
        nalgebra::DMatrix::from_row_slice(targets.len(), 2, &rows),
        targets,
    )
}

/// Condition number of the design with unit-norm columns (so that it measures how far apart
/// the two terms' effects are, not their units).
fn condition_number(poses: &[MasterPose]) -> f64 {
    let (mut a, _) = design(poses, PerMeasurand::default());
    for mut column in a.column_iter_mut() {
        let norm = column.norm();
        if norm > 0.0 {
            column /= norm;
        }
    }
    let singular = a.singular_values();
    let (max, min) = (singular.max(), singular.min());
    if min > 0.0 { max / min } else { f64::INFINITY }
}

/// Least squares for `(a, s)` and the mean thickness error; `None` when degenerate.
fn solve(
    poses: &[MasterPose],
    master_mm: PerMeasurand<f64>,
    projector: ProjectorSide,
) -> Option<MasterModel> {
    if poses.is_empty() {
        return None;
    }
    let (a, targets) = design(poses, master_mm);
    let b = nalgebra::DVector::from_vec(targets);
    let solution = a.svd(true, true).solve(&b, 1e-9).ok()?;
    let thickness_mm = poses
        .iter()
        .map(|p| p.measured_mm[Measurand::Thickness] - master_mm[Measurand::Thickness])
        .sum::<f64>()
        / poses.len() as f64;
    let model = MasterModel {
        common_px: solution[0],
        projector_px: solution[1],
        thickness_mm,
        projector,
    };
    (model.common_px.is_finite() && model.projector_px.is_finite()).then_some(model)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MASTER: PerMeasurand<f64> = PerMeasurand::from_array([200.0, 150.0, 25.0]);

    /// A pose of a gauge whose error follows `model` exactly, plus `noise_mm` on L and W.
    fn pose(model: &MasterModel, yaw_deg: f64, noise_mm: f64) -> Option<MasterPose> {
        let k = 1.2;
        let offsets = model.offsets_mm(k, yaw_deg);
        let noise = PerMeasurand::from_array([noise_mm, -noise_mm, 0.0]);
        Some(MasterPose {
            measured_mm: PerMeasurand::from_fn(|m| MASTER[m] + offsets[m] + noise[m]),
            mm_per_px: k,
            axis_to_projector_deg: yaw_deg,
        })
    }

    const TRUE_MODEL: MasterModel = MasterModel {
        common_px: -0.9,
        projector_px: 2.1,
        thickness_mm: 0.1,
        projector: ProjectorSide::Right,
    };

    #[test]
    fn recovers_the_terms_and_predicts_held_out_poses() {
        let poses: Vec<_> = [-30.0, -20.0, -8.0, 0.0, 10.0, 22.0, 30.0]
            .iter()
            .enumerate()
            .map(|(i, &y)| pose(&TRUE_MODEL, y, if i % 2 == 0 { 0.02 } else { -0.02 }))
            .collect();
        let fit = fit(&poses, MASTER, ProjectorSide::Right).expect("fits");
        assert!(
            (fit.model.common_px - TRUE_MODEL.common_px).abs() < 0.05,
            "{fit:?}"
        );
        assert!(
            (fit.model.projector_px - TRUE_MODEL.projector_px).abs() < 0.1,
            "{fit:?}"
        );
        assert!((fit.model.thickness_mm - 0.1).abs() < 1e-9);
        assert!(
            fit.loo.values().all(|r| r.max_abs_mm < 0.1),
            "{:?}",
            fit.loo
        );
        assert!(
            fit.raw_error_mm
                .iter()
                .any(|e| e[Measurand::Width].abs() > 1.0)
        );
    }

    #[test]
    fn refuses_too_few_and_one_axis_poses_by_name() {
        let few: Vec<_> = [-30.0, 0.0, 30.0]
            .iter()
            .map(|&y| pose(&TRUE_MODEL, y, 0.0))
            .collect();
        let err = fit(&few, MASTER, ProjectorSide::Right).expect_err("refused");
        assert!(
            matches!(err, MasterError::TooFewPoses { valid: 3, .. }),
            "{err}"
        );
        assert!(err.to_string().contains("too few valid poses"));
        let mut invalid = few.clone();
        invalid.extend([None, None, None]);
        assert!(matches!(
            fit(&invalid, MASTER, ProjectorSide::Right),
            Err(MasterError::TooFewPoses {
                valid: 3,
                total: 6,
                ..
            })
        ));
        let one_yaw: Vec<_> = (0..8)
            .map(|i| pose(&TRUE_MODEL, f64::from(i), 0.0))
            .collect();
        let err = fit(&one_yaw, MASTER, ProjectorSide::Right).expect_err("refused");
        assert!(matches!(err, MasterError::OneAxisOnly { .. }), "{err}");
        assert!(err.to_string().contains("do not cover both axes"));
    }

    #[test]
    fn apply_corrects_and_keeps_the_uncorrected_values() {
        let mut m = crate::measure::Measurement::empty();
        m.length_mm = Some(200.9);
        m.width_mm = Some(148.4);
        m.thickness_mm = Some(25.1);
        m.image_pose = Some(crate::measure::ImagePose {
            mm_per_px: 1.2,
            length_axis_deg: 10.0,
        });
        let model = MasterModel {
            projector: ProjectorSide::Left,
            ..TRUE_MODEL
        };
        apply(&model, &mut m);
        let d = TRUE_MODEL.offsets_mm(1.2, 10.0 - 180.0);
        assert!((m.length_mm.expect("corrected") - (200.9 - d[Measurand::Length])).abs() < 1e-12);
        assert!((m.width_mm.expect("corrected") - (148.4 - d[Measurand::Width])).abs() < 1e-12);
        assert!(
            (m.thickness_mm.expect("corrected") - (25.1 - d[Measurand::Thickness])).abs() < 1e-12
        );
        assert_eq!(
            m.uncorrected_mm,
            Some(PerMeasurand::from_array([
                Some(200.9),
                Some(148.4),
                Some(25.1)
            ]))
        );
    }

    #[test]
    fn apply_without_an_image_pose_corrects_thickness_alone() {
        let mut m = crate::measure::Measurement::empty();
        m.length_mm = Some(200.9);
        m.thickness_mm = Some(25.1);
        apply(&TRUE_MODEL, &mut m);
        assert_eq!(m.length_mm, Some(200.9));
        assert_eq!(m.width_mm, None);
        assert!((m.thickness_mm.expect("corrected") - 25.0).abs() < 1e-12);
        assert_eq!(
            m.uncorrected_mm,
            Some(PerMeasurand::from_array([Some(200.9), None, Some(25.1)]))
        );
        let mut nothing = crate::measure::Measurement::empty();
        apply(&TRUE_MODEL, &mut nothing);
        assert_eq!(nothing.uncorrected_mm, None);
    }

    #[test]
    fn a_bad_master_size_is_refused_naming_each_measurand() {
        let poses: Vec<_> = [-30.0, -10.0, 0.0, 10.0, 30.0]
            .iter()
            .map(|&y| pose(&TRUE_MODEL, y, 0.0))
            .collect();
        let size = PerMeasurand::from_array([200.0, -1.0, 25.0]);
        let err = fit(&poses, size, ProjectorSide::Right).expect_err("refused");
        assert_eq!(
            err.to_string(),
            "the master's size must be a positive length per measurand, got length 200 mm, \
             width -1 mm, thickness 25 mm"
        );
    }
}
