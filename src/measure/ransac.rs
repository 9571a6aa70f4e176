//! Seeded RANSAC for planes (paper §3.5, Eq. 3): 3-point samples, an iteration cap, early
//! stopping by 1 − P = (1 − wⁿ)ᵏ, then a least-squares refit on the inliers. The same points and
//! seed always give the same plane.

use nalgebra::Vector3;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

use super::plane::Plane;

/// How RANSAC searches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RansacParams {
    /// Iteration cap (the paper's 500).
    pub max_iterations: u32,
    /// Inlier distance, in the points' unit.
    pub threshold: f64,
    /// Confidence P of the early-stopping bound.
    pub confidence: f64,
    /// Points scored per hypothesis at most; larger sets are scored on an even subsample and
    /// only the final inlier set uses every point.
    pub max_scored: usize,
    /// Seed of the sample draws.
    pub seed: u64,
}

impl Default for RansacParams {
    fn default() -> Self {
        Self {
            max_iterations: 500,
            threshold: 2.0,
            confidence: 0.999,
            max_scored: 4000,
            seed: 0x7EAD_6A06E,
        }
    }
}

/// A RANSAC plane and its support.
#[derive(Debug, Clone, PartialEq)]
pub struct RansacPlane {
    /// The plane refitted by least squares on the inliers.
    pub plane: Plane,
    /// Indices (into the input) of the points within the threshold of the refitted plane.
    pub inliers: Vec<usize>,
    /// Hypotheses drawn.
    pub iterations: u32,
}

/// A RANSAC plane whose inliers were written to the caller's buffer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FoundPlane {
    /// The plane refitted by least squares on the inliers.
    pub plane: Plane,
    /// Hypotheses drawn.
    pub iterations: u32,
}

/// Scratch space a RANSAC search reuses from one call to the next.
#[derive(Debug, Clone, Default)]
pub struct RansacBuffers {
    /// The subsample hypotheses are scored on.
    scored: Vec<Vector3<f64>>,
    /// The best hypothesis' inliers, refitted.
    first: Vec<usize>,
}

/// Number of iterations the bound (1 − P) = (1 − wⁿ)ᵏ asks for with inlier share `w`, n = 3.
pub fn required_iterations(inlier_share: f64, confidence: f64) -> f64 {
    let all_inliers = inlier_share.clamp(0.0, 1.0).powi(3);
    if all_inliers >= 1.0 {
        return 1.0;
    }
    if all_inliers <= 0.0 {
        return f64::INFINITY;
    }
    (1.0 - confidence).ln() / (1.0 - all_inliers).ln()
}

/// Fits a plane to `points` by RANSAC; `None` when fewer than three points or no hypothesis
/// has support.
pub fn fit_plane(points: &[Vector3<f64>], params: &RansacParams) -> Option<RansacPlane> {
    fit_plane_where(points, params, |_| true)
}

/// As [`fit_plane`], but only hypotheses that `accept` allows compete (e.g. planes whose
/// normal is near the camera axis).
pub fn fit_plane_where(
    points: &[Vector3<f64>],
    params: &RansacParams,
    accept: impl Fn(&Plane) -> bool,
) -> Option<RansacPlane> {
    let mut inliers = Vec::new();
    let found = fit_plane_into(
        points,
        params,
        accept,
        &mut RansacBuffers::default(),
        &mut inliers,
    )?;
    Some(RansacPlane {
        plane: found.plane,
        inliers,
        iterations: found.iterations,
    })
}

/// As [`fit_plane_where`], with the inliers' indices written to `inliers` (whatever it held
/// is dropped, also when `None`) and scratch space from `buffers`: no allocation once the
/// buffers have grown to the points' size.
pub fn fit_plane_into(
    points: &[Vector3<f64>],
    params: &RansacParams,
    accept: impl Fn(&Plane) -> bool,
    buffers: &mut RansacBuffers,
    inliers: &mut Vec<usize>,
) -> Option<FoundPlane> {
    inliers.clear();
    if points.len() < 3 {
        return None;
    }
    let stride = points.len().div_ceil(params.max_scored.max(3));
    buffers.scored.clear();
    buffers.scored.extend(points.iter().step_by(stride));
    let scored = &buffers.scored;
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let mut best: Option<(Plane, usize)> = None;
    let mut needed = f64::from(params.max_iterations);
    let mut iterations = 0;
    while iterations < params.max_iterations && f64::from(iterations) < needed {
        iterations += 1;
        let a = rng.random_range(0..points.len());
        let b = rng.random_range(0..points.len());
        let c = rng.random_range(0..points.len());
        if a == b || b == c || a == c {
            continue;
        }
        let Some(plane) = Plane::through(&points[a], &points[b], &points[c]) else {
            continue;
        };
        if !accept(&plane) {
            continue;
        }
        let support = scored
            .iter()
            .filter(|p| plane.signed_distance(p).abs() <= params.threshold)
            .count();
        if best.is_none_or(|(_, s)| support > s) {
            best = Some((plane, support));
            needed = required_iterations(support as f64 / scored.len() as f64, params.confidence);
        }
    }
    let (hypothesis, _) = best?;
    buffers.first.clear();
    let mut sum = Vector3::zeros();
    for (i, p) in points.iter().enumerate() {
        if hypothesis.signed_distance(p).abs() <= params.threshold {
            sum += p;
            buffers.first.push(i);
        }
    }
    let refit = Plane::fit_indexed(points, &buffers.first, sum)
        .map(|f| f.plane)
        .unwrap_or(hypothesis);
    inliers_of(points, &refit, params.threshold, inliers);
    if inliers.len() < 3 {
        inliers.clear();
        return None;
    }
    Some(FoundPlane {
        plane: refit,
        iterations,
    })
}

/// The indices of `points` within `threshold` of `plane`, in order, into `inliers` (whatever it
/// held is dropped).
pub(crate) fn inliers_of(
    points: &[Vector3<f64>],
    plane: &Plane,
    threshold: f64,
    inliers: &mut Vec<usize>,
) {
    inliers.clear();
    inliers.extend(
        (0..points.len()).filter(|&i| plane.signed_distance(&points[i]).abs() <= threshold),
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bound_matches_the_formula() {
        // w = 0.5: 1 − 0.125 per draw; 0.999 confidence needs ln(0.001)/ln(0.875) ≈ 51.7.
        assert!((required_iterations(0.5, 0.999) - 51.73).abs() < 0.01);
        assert_eq!(required_iterations(1.0, 0.99), 1.0);
        assert!(required_iterations(0.0, 0.99).is_infinite());
    }

    #[test]
    fn finds_the_dominant_plane_deterministically() {
        let mut points = Vec::new();
        for i in 0..60 {
            for j in 0..60 {
                let (x, y) = (f64::from(i) * 5.0, f64::from(j) * 5.0);
                points.push(Vector3::new(
                    x,
                    y,
                    700.0 + 0.01 * x + if (i + j) % 2 == 0 { 0.4 } else { -0.4 },
                ));
            }
        }
        for k in 0..800 {
            let t = f64::from(k);
            points.push(Vector3::new(
                t % 300.0,
                (t * 7.0) % 300.0,
                600.0 + (t * 13.0) % 90.0,
            ));
        }
        let params = RansacParams::default();
        let a = fit_plane(&points, &params).expect("plane");
        let b = fit_plane(&points, &params).expect("plane");
        assert_eq!(a, b);
        assert!(a.inliers.len() >= 3600, "{}", a.inliers.len());
        assert!(a.iterations < 500, "early stop");
        let plane = a.plane.facing(&Vector3::zeros());
        let expected = Vector3::new(-0.01, 0.0, 1.0).normalize();
        assert!(plane.normal.dot(&-expected) > 1.0 - 1e-6);
    }
}
