//! Planes in the camera frame and their least-squares fit (centroid + smallest eigenvector of
//! the scatter matrix), the building block of the belt and top-surface estimates.

use nalgebra::{Matrix3, Vector3};

/// The plane `normal · p + offset = 0` with a unit normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vector3<f64>,
    /// Signed offset: the distance from the origin is `-offset` along the normal.
    pub offset: f64,
}

/// A least-squares plane fit with its quality.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneFit {
    /// The fitted plane.
    pub plane: Plane,
    /// Root-mean-square distance of the fitted points from the plane, mm.
    pub rms: f64,
    /// Number of points fitted.
    pub count: usize,
}

impl Plane {
    /// The plane `a·x + b·y + c·z + d = 0` from its coefficients `[a, b, c, d]` (the form
    /// configurations and belt references store), normalised; `None` without a normal.
    pub fn from_coefficients([a, b, c, d]: [f64; 4]) -> Option<Self> {
        let normal = Vector3::new(a, b, c);
        let norm = normal.norm();
        (norm > 0.0).then(|| Self {
            normal: normal / norm,
            offset: d / norm,
        })
    }

    /// The coefficients `[a, b, c, d]` of `a·x + b·y + c·z + d = 0`, unit normal.
    pub fn to_coefficients(&self) -> [f64; 4] {
        [self.normal.x, self.normal.y, self.normal.z, self.offset]
    }

    /// The plane through three points; `None` when they are (nearly) collinear.
    pub fn through(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>) -> Option<Self> {
        let normal = (b - a).cross(&(c - a));
        let norm = normal.norm();
        if norm <= 1e-12 * (b - a).norm() * (c - a).norm() {
            return None;
        }
        let normal = normal / norm;
        Some(Self {
            normal,
            offset: -normal.dot(a),
        })
    }

    /// Signed distance of `p` from the plane (positive on the side the normal points to).
    pub fn signed_distance(&self, p: &Vector3<f64>) -> f64 {
        self.normal.dot(p) + self.offset
    }

    /// The same plane with its normal turned so that `point` lies on the positive side.
    pub fn facing(self, point: &Vector3<f64>) -> Self {
        if self.signed_distance(point) < 0.0 {
            Self {
                normal: -self.normal,
                offset: -self.offset,
            }
        } else {
            self
        }
    }

    /// Angle between the two planes' normals, degrees, 0–90.
    pub fn angle_deg(&self, other: &Plane) -> f64 {
        self.normal
            .dot(&other.normal)
            .abs()
            .min(1.0)
            .acos()
            .to_degrees()
    }

    /// Where the ray `t · dir` (from the origin) meets the plane, if in front of the origin.
    pub fn intersect_ray(&self, dir: &Vector3<f64>) -> Option<Vector3<f64>> {
        let denom = self.normal.dot(dir);
        if denom.abs() < 1e-12 {
            return None;
        }
        let t = -self.offset / denom;
        (t > 0.0).then(|| dir * t)
    }

    /// The parallel plane `height` further along the normal.
    pub fn shifted(&self, height: f64) -> Plane {
        Plane {
            normal: self.normal,
            offset: self.offset - height,
        }
    }

    /// Least-squares plane through points: the normal is the eigenvector of the smallest
    /// eigenvalue of the scatter matrix about the centroid. `None` for fewer than 3 points or
    /// a degenerate (collinear) set.
    pub fn fit<I>(points: I) -> Option<PlaneFit>
    where
        I: IntoIterator<Item = Vector3<f64>> + Clone,
    {
        let mut count = 0usize;
        let mut sum = Vector3::zeros();
        for p in points.clone() {
            sum += p;
            count += 1;
        }
        Self::fit_about(points, sum, count)
    }

    /// [`Plane::fit`] of `points[i]` for the `indices` (in their order), when the points' sum
    /// `sum` was already taken along the way that chose them: the same plane, one pass fewer.
    pub fn fit_indexed(
        points: &[Vector3<f64>],
        indices: &[usize],
        sum: Vector3<f64>,
    ) -> Option<PlaneFit> {
        Self::fit_about(indices.iter().map(|&i| points[i]), sum, indices.len())
    }

    /// The fit of `count` points whose sum is `sum`, from their scatter about the centroid.
    fn fit_about<I>(points: I, sum: Vector3<f64>, count: usize) -> Option<PlaneFit>
    where
        I: IntoIterator<Item = Vector3<f64>>,
    {
        if count < 3 {
            return None;
        }
        let centroid = sum / count as f64;
        let mut scatter = Matrix3::zeros();
        for p in points {
            let d = p - centroid;
            scatter += d * d.transpose();
        }
        let eigen = scatter.symmetric_eigen();
        let (smallest, _) = eigen
            .eigenvalues
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))?;
        let normal: Vector3<f64> = eigen.eigenvectors.column(smallest).into_owned();
        let norm = normal.norm();
        if norm.is_nan() || norm <= 0.0 || !normal.iter().all(|c| c.is_finite()) {
            return None;
        }
        let normal = normal / norm;
        let rms = (eigen.eigenvalues[smallest].max(0.0) / count as f64).sqrt();
        Some(PlaneFit {
            plane: Plane {
                normal,
                offset: -normal.dot(&centroid),
            },
            rms,
            count,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_a_known_plane() {
        let normal = Vector3::new(0.1, -0.2, 1.0).normalize();
        let offset = -700.0;
        let u = normal.cross(&Vector3::x()).normalize();
        let v = normal.cross(&u);
        let points: Vec<Vector3<f64>> = (0..100)
            .map(|i| {
                let (a, b) = (f64::from(i % 10) * 13.0, f64::from(i / 10) * 7.0);
                normal * -offset
                    + u * a
                    + v * b
                    + normal * if (i + i / 10) % 2 == 0 { 0.5 } else { -0.5 }
            })
            .collect();
        let fit = Plane::fit(points.iter().copied()).expect("fit");
        let plane = fit.plane.facing(&Vector3::zeros());
        assert!((plane.normal.dot(&-normal).abs() - 1.0).abs() < 1e-12);
        assert!((plane.offset.abs() - 700.0).abs() < 1e-9);
        assert!((fit.rms - 0.5).abs() < 1e-9);
        assert!(plane.signed_distance(&Vector3::zeros()) > 0.0);
    }

    #[test]
    fn indexed_fit_is_the_plain_fit() {
        let points: Vec<Vector3<f64>> = (0..50)
            .map(|i| {
                let t = f64::from(i);
                Vector3::new(t * 3.1, (t * 7.3) % 40.0, 700.0 + (t * 0.37).sin())
            })
            .collect();
        let chosen: Vec<usize> = (0..50).filter(|i| i % 3 != 1).collect();
        let sum = chosen.iter().fold(Vector3::zeros(), |s, &i| s + points[i]);
        assert_eq!(
            Plane::fit_indexed(&points, &chosen, sum),
            Plane::fit(chosen.iter().map(|&i| points[i]))
        );
    }

    #[test]
    fn coefficients_round_trip_normalised() {
        let plane = Plane::from_coefficients([0.0, 0.0, -2.0, 1400.0]).expect("a normal");
        assert_eq!(plane.to_coefficients(), [0.0, 0.0, -1.0, 700.0]);
        assert!(Plane::from_coefficients([0.0, 0.0, 0.0, 1.0]).is_none());
    }

    #[test]
    fn degenerate_inputs_give_none() {
        let a = Vector3::new(1.0, 2.0, 3.0);
        assert!(Plane::through(&a, &(a * 2.0), &(a * 3.0)).is_none());
        assert!(Plane::fit([a, a * 2.0].into_iter()).is_none());
    }
}
