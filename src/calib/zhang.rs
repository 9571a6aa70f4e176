//! Zhang's closed-form start (Zhang 2000, "A flexible new technique for camera calibration"):
//! a homography per view, the intrinsics from the image of the absolute conic, and each view's
//! pose from its homography. Distortion is taken as zero here; the refinement estimates it.

use nalgebra::{Matrix3, Rotation3, SMatrix, SymmetricEigen, Vector3};

use super::camera::{CameraModel, Pose};

/// The plane-to-image homography of one view by the normalised DLT (Hartley), scaled so that
/// `H[(2, 2)] = 1` when possible. `None` with fewer than four points or a degenerate layout.
pub fn homography(object: &[[f64; 2]], image: &[[f64; 2]]) -> Option<Matrix3<f64>> {
    if object.len() < 4 || object.len() != image.len() {
        return None;
    }
    let (t_obj, t_img) = (normaliser(object)?, normaliser(image)?);
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    for (o, i) in object.iter().zip(image) {
        let p = t_obj * Vector3::new(o[0], o[1], 1.0);
        let q = t_img * Vector3::new(i[0], i[1], 1.0);
        let (x, y) = (p.x, p.y);
        let (u, v) = (q.x, q.y);
        let rows = [
            [-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u],
            [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v],
        ];
        for row in rows {
            let r = SMatrix::<f64, 9, 1>::from_row_slice(&row);
            ata += r * r.transpose();
        }
    }
    let eigen = SymmetricEigen::new(ata);
    let smallest = eigen.eigenvalues.imin();
    let h = eigen.eigenvectors.column(smallest);
    let normalised = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let h = t_img.try_inverse()? * normalised * t_obj;
    let scale = if h[(2, 2)].abs() > 1e-12 {
        h[(2, 2)]
    } else {
        h.norm()
    };
    Some(h / scale)
}

/// The similarity that moves points to zero mean and mean distance √2 from the origin.
fn normaliser(points: &[[f64; 2]]) -> Option<Matrix3<f64>> {
    let n = points.len() as f64;
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(x, y), p| (x + p[0] / n, y + p[1] / n));
    let spread = points
        .iter()
        .map(|p| ((p[0] - mx).powi(2) + (p[1] - my).powi(2)).sqrt())
        .sum::<f64>()
        / n;
    if spread <= 1e-12 {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / spread;
    Some(Matrix3::new(
        s,
        0.0,
        -s * mx,
        0.0,
        s,
        -s * my,
        0.0,
        0.0,
        1.0,
    ))
}

/// Intrinsics (zero skew, no distortion) from three or more homographies by Zhang's closed
/// form; when that is ill-posed (few or near-parallel views give an invalid conic), the
/// principal point is put at the image centre and the two focal lengths solved for, as
/// OpenCV's start does.
pub fn initial_intrinsics(homographies: &[Matrix3<f64>], width: u32, height: u32) -> CameraModel {
    let centre = (f64::from(width) / 2.0 - 0.5, f64::from(height) / 2.0 - 0.5);
    closed_form(homographies)
        .filter(|m| {
            m.fx.is_finite()
                && m.fy.is_finite()
                && m.fx > 0.0
                && m.fy > 0.0
                && (m.cx - centre.0).abs() < f64::from(width) / 2.0
                && (m.cy - centre.1).abs() < f64::from(height) / 2.0
        })
        .or_else(|| centred(homographies, centre))
        .unwrap_or(CameraModel {
            fx: f64::from(width),
            fy: f64::from(width),
            cx: centre.0,
            cy: centre.1,
            dist: [0.0; 5],
        })
}

fn conic_row(h: &Matrix3<f64>, i: usize, j: usize) -> [f64; 6] {
    let (a, b) = (h.column(i), h.column(j));
    [
        a[0] * b[0],
        a[0] * b[1] + a[1] * b[0],
        a[1] * b[1],
        a[2] * b[0] + a[0] * b[2],
        a[2] * b[1] + a[1] * b[2],
        a[2] * b[2],
    ]
}

fn closed_form(homographies: &[Matrix3<f64>]) -> Option<CameraModel> {
    if homographies.len() < 3 {
        return None;
    }
    let mut vtv = SMatrix::<f64, 6, 6>::zeros();
    let mut add = |row: [f64; 6]| {
        let r = SMatrix::<f64, 6, 1>::from_row_slice(&row);
        vtv += r * r.transpose();
    };
    for h in homographies {
        let h = h / h.column(0).norm().max(1e-300);
        let v12 = conic_row(&h, 0, 1);
        let (v11, v22) = (conic_row(&h, 0, 0), conic_row(&h, 1, 1));
        add(v12);
        add(std::array::from_fn(|k| v11[k] - v22[k]));
    }
    let eigen = SymmetricEigen::new(vtv);
    let b = eigen
        .eigenvectors
        .column(eigen.eigenvalues.imin())
        .into_owned();
    let b = if b[0] < 0.0 { -b } else { b };
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let denominator = b11 * b22 - b12 * b12;
    if b11 <= 0.0 || denominator <= 0.0 {
        return None;
    }
    let v0 = (b12 * b13 - b11 * b23) / denominator;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    if lambda <= 0.0 {
        return None;
    }
    let alpha = (lambda / b11).sqrt();
    let beta = (lambda * b11 / denominator).sqrt();
    let gamma = -b12 * alpha * alpha * beta / lambda;
    let u0 = gamma * v0 / beta - b13 * alpha * alpha / lambda;
    Some(CameraModel {
        fx: alpha,
        fy: beta,
        cx: u0,
        cy: v0,
        dist: [0.0; 5],
    })
}

/// Focal lengths by least squares with the principal point fixed at `centre`.
fn centred(homographies: &[Matrix3<f64>], centre: (f64, f64)) -> Option<CameraModel> {
    // With K = diag(f, f, 1)·shift, the conic constraints are linear in (1/fx², 1/fy²).
    let shift = Matrix3::new(1.0, 0.0, -centre.0, 0.0, 1.0, -centre.1, 0.0, 0.0, 1.0);
    let mut ata = nalgebra::Matrix2::<f64>::zeros();
    let mut atb = nalgebra::Vector2::<f64>::zeros();
    for h in homographies {
        let h = shift * h;
        let (a, b) = (h.column(0), h.column(1));
        let rows = [
            ([a[0] * b[0], a[1] * b[1]], -a[2] * b[2]),
            (
                [a[0] * a[0] - b[0] * b[0], a[1] * a[1] - b[1] * b[1]],
                -(a[2] * a[2] - b[2] * b[2]),
            ),
        ];
        for (row, rhs) in rows {
            let r = nalgebra::Vector2::new(row[0], row[1]);
            ata += r * r.transpose();
            atb += r * rhs;
        }
    }
    let x = ata.try_inverse()? * atb;
    if x[0] <= 0.0 || x[1] <= 0.0 {
        return None;
    }
    Some(CameraModel {
        fx: 1.0 / x[0].sqrt(),
        fy: 1.0 / x[1].sqrt(),
        cx: centre.0,
        cy: centre.1,
        dist: [0.0; 5],
    })
}

/// A view's pose from its homography and the intrinsics, with the board in front of the camera
/// and the rotation made orthonormal.
pub fn pose_from_homography(h: &Matrix3<f64>, model: &CameraModel) -> Option<Pose> {
    let k = Matrix3::new(
        model.fx, 0.0, model.cx, 0.0, model.fy, model.cy, 0.0, 0.0, 1.0,
    );
    let m = k.try_inverse()? * h;
    let (c1, c2, c3) = (m.column(0), m.column(1), m.column(2));
    let mut scale = 2.0 / (c1.norm() + c2.norm());
    if c3[2] * scale < 0.0 {
        scale = -scale;
    }
    let r1: Vector3<f64> = c1 * scale;
    let r2: Vector3<f64> = c2 * scale;
    let approx = Matrix3::from_columns(&[r1, r2, r1.cross(&r2)]);
    let svd = approx.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut rotation = u * v_t;
    if rotation.determinant() < 0.0 {
        rotation = -rotation;
    }
    Some(Pose::from_rotation(
        &Rotation3::from_matrix_unchecked(rotation),
        c3 * scale,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_camera_from_noise_free_views() {
        let truth = CameraModel {
            fx: 530.0,
            fy: 528.0,
            cx: 330.0,
            cy: 245.0,
            dist: [0.0; 5],
        };
        let object: Vec<[f64; 2]> = (0..6)
            .flat_map(|j| (0..9).map(move |i| [f64::from(i) * 30.0, f64::from(j) * 30.0]))
            .collect();
        let poses = [
            (
                Vector3::new(0.3, -0.2, 0.1),
                Vector3::new(-120.0, -80.0, 600.0),
            ),
            (
                Vector3::new(-0.25, 0.35, -0.2),
                Vector3::new(-100.0, -60.0, 550.0),
            ),
            (
                Vector3::new(0.1, 0.4, 0.3),
                Vector3::new(-140.0, -90.0, 700.0),
            ),
        ];
        let homographies: Vec<Matrix3<f64>> = poses
            .iter()
            .map(|(r, t)| {
                let pose = Pose {
                    rotation: *r,
                    translation: *t,
                };
                let image: Vec<[f64; 2]> = object
                    .iter()
                    .map(|o| truth.project(&pose.apply(&Vector3::new(o[0], o[1], 0.0))))
                    .collect();
                homography(&object, &image).expect("a homography")
            })
            .collect();
        let found = initial_intrinsics(&homographies, 640, 480);
        for (a, b) in found.params().iter().zip(truth.params()) {
            assert!((a - b).abs() < 1e-4 * b.abs().max(1.0), "{found:?}");
        }
        let pose = pose_from_homography(&homographies[1], &found).expect("a pose");
        assert!((pose.rotation - poses[1].0).norm() < 1e-6);
        assert!((pose.translation - poses[1].1).norm() < 1e-3);
    }
}
