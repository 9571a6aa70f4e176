//! Point-to-point ICP (paper Eq. 5–6): nearest neighbours from a k-d tree over the target,
//! correspondences farther than a maximum distance rejected, the closed-form rigid update of each
//! iteration from the SVD of the cross-covariance (Arun/Umeyama, reflection-safe), stopping when
//! the RMSE stops changing or at an iteration cap. Used to check the belt against its taught
//! reference, and general enough for any two clouds.

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Matrix3, Rotation3, Vector3};

/// How ICP iterates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IcpParams {
    /// Iteration cap.
    pub max_iterations: u32,
    /// Correspondences farther apart than this are rejected, in the clouds' unit.
    pub max_distance: f64,
    /// Stop when the RMSE changes by less than this between iterations.
    pub tolerance: f64,
    /// Fewer inliers than this share of the source means the alignment failed.
    pub min_inlier_share: f64,
}

impl Default for IcpParams {
    fn default() -> Self {
        Self {
            max_iterations: 60,
            max_distance: 50.0,
            tolerance: 1e-7,
            min_inlier_share: 0.3,
        }
    }
}

/// The outcome of an alignment: `target ≈ rotation · source + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IcpResult {
    /// Rotation taking the source onto the target.
    pub rotation: Rotation3<f64>,
    /// Translation taking the source onto the target.
    pub translation: Vector3<f64>,
    /// Root-mean-square distance of the inlier correspondences (Eq. 6).
    pub rmse: f64,
    /// Iterations run.
    pub iterations: u32,
    /// Share of source points with a correspondence within the maximum distance.
    pub inlier_share: f64,
    /// The RMSE settled and enough points corresponded.
    pub converged: bool,
}

impl IcpResult {
    /// The rotation's angle, degrees.
    pub fn angle_deg(&self) -> f64 {
        rotation_angle_deg(&self.rotation)
    }
}

/// The angle of a rotation, degrees, robust near zero (through the quaternion, not acos of the
/// trace, which rounding can push past 1).
pub fn rotation_angle_deg(r: &Rotation3<f64>) -> f64 {
    nalgebra::UnitQuaternion::from_rotation_matrix(r)
        .angle()
        .to_degrees()
}

/// The rigid motion that best maps `from[i]` onto `to[i]` in the least-squares sense.
pub fn rigid_fit(
    from: &[Vector3<f64>],
    to: &[Vector3<f64>],
) -> Option<(Rotation3<f64>, Vector3<f64>)> {
    if from.len() < 3 || from.len() != to.len() {
        return None;
    }
    let n = from.len() as f64;
    let cf = from.iter().sum::<Vector3<f64>>() / n;
    let ct = to.iter().sum::<Vector3<f64>>() / n;
    let mut h = Matrix3::zeros();
    for (p, q) in from.iter().zip(to) {
        h += (p - cf) * (q - ct).transpose();
    }
    let svd = h.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut v = v_t.transpose();
    if (v * u.transpose()).determinant() < 0.0 {
        let mut last = v.column_mut(2);
        last *= -1.0;
    }
    let r = Rotation3::from_matrix_unchecked(v * u.transpose());
    Some((r, ct - r * cf))
}

/// Aligns `source` onto `target`, starting from the identity.
pub fn icp(source: &[Vector3<f64>], target: &[Vector3<f64>], params: &IcpParams) -> IcpResult {
    let mut result = IcpResult {
        rotation: Rotation3::identity(),
        translation: Vector3::zeros(),
        rmse: f64::INFINITY,
        iterations: 0,
        inlier_share: 0.0,
        converged: false,
    };
    let coords: Vec<[f64; 3]> = target.iter().map(|p| [p.x, p.y, p.z]).collect();
    let (Ok(tree), Some(one)) = (
        ImmutableKdTree::<f64, 3>::new_from_slice(&coords),
        NonZeroUsize::new(1),
    ) else {
        return result;
    };
    let max_sq = params.max_distance * params.max_distance;
    let mut previous = f64::INFINITY;
    let (mut from, mut to) = (
        Vec::with_capacity(source.len()),
        Vec::with_capacity(source.len()),
    );
    while result.iterations < params.max_iterations {
        result.iterations += 1;
        from.clear();
        to.clear();
        let mut sq_sum = 0.0;
        for p in source {
            let moved = result.rotation * p + result.translation;
            let found = tree
                .query(&[moved.x, moved.y, moved.z])
                .nearest_n::<SquaredEuclidean<f64>>(one)
                .execute();
            if let Some(nearest) = found.first()
                && nearest.distance <= max_sq
            {
                sq_sum += nearest.distance;
                from.push(*p);
                to.push(target[nearest.item as usize]);
            }
        }
        result.inlier_share = from.len() as f64 / source.len().max(1) as f64;
        if from.len() < 3 || result.inlier_share < params.min_inlier_share {
            result.converged = false;
            return result;
        }
        result.rmse = (sq_sum / from.len() as f64).sqrt();
        if (previous - result.rmse).abs() < params.tolerance {
            result.converged = true;
            return result;
        }
        previous = result.rmse;
        let Some((r, t)) = rigid_fit(&from, &to) else {
            return result;
        };
        result.rotation = r;
        result.translation = t;
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rigid_fit_is_exact_on_exact_pairs() {
        let from: Vec<Vector3<f64>> = (0..20)
            .map(|i| Vector3::new(f64::from(i), f64::from(i * i % 7), f64::from(i % 3) * 5.0))
            .collect();
        let r = Rotation3::from_euler_angles(0.1, -0.2, 0.3);
        let t = Vector3::new(5.0, -3.0, 12.0);
        let to: Vec<Vector3<f64>> = from.iter().map(|p| r * p + t).collect();
        let (fr, ft) = rigid_fit(&from, &to).expect("fit");
        let angle = rotation_angle_deg(&(fr.inverse() * r));
        assert!(
            angle < 1e-7 && (ft - t).norm() < 1e-9,
            "{angle} {}",
            (ft - t).norm()
        );
    }
}
