//! ICP recovers known rigid motions of a synthetic scene and of PCL's real table-top cloud, with
//! an RMSE near the noise added, and says so when it is started too far away.

use nalgebra::{Rotation3, Unit, Vector3};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use treadgauge::measure::icp::{IcpParams, icp};

/// Points on a belt and three blocks of different sizes (no symmetry ICP could slide along).
fn scene(rng: &mut ChaCha8Rng) -> Vec<Vector3<f64>> {
    let mut points = Vec::new();
    for _ in 0..6000 {
        points.push(Vector3::new(
            rng.random_range(-300.0..300.0),
            rng.random_range(-200.0..200.0),
            700.0,
        ));
    }
    for (cx, cy, l, w, h) in [
        (-120.0, 40.0, 150.0, 37.0, 26.0),
        (90.0, -60.0, 80.0, 60.0, 40.0),
        (160.0, 110.0, 30.0, 90.0, 15.0),
    ] {
        for _ in 0..2500 {
            let (u, v): (f64, f64) = (rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5));
            match rng.random_range(0..5) {
                0 => points.push(Vector3::new(cx + u * l, cy + v * w, 700.0 - h)),
                1 => points.push(Vector3::new(
                    cx + l / 2.0,
                    cy + u * w,
                    700.0 - h * (v + 0.5),
                )),
                2 => points.push(Vector3::new(
                    cx - l / 2.0,
                    cy + u * w,
                    700.0 - h * (v + 0.5),
                )),
                3 => points.push(Vector3::new(
                    cx + u * l,
                    cy + w / 2.0,
                    700.0 - h * (v + 0.5),
                )),
                _ => points.push(Vector3::new(
                    cx + u * l,
                    cy - w / 2.0,
                    700.0 - h * (v + 0.5),
                )),
            }
        }
    }
    points
}

fn moved(
    points: &[Vector3<f64>],
    r: &Rotation3<f64>,
    t: &Vector3<f64>,
    noise: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<Vector3<f64>> {
    let n = Normal::new(0.0, noise.max(1e-12)).expect("normal");
    points
        .iter()
        .map(|p| {
            r * p
                + t
                + Vector3::new(n.sample(rng), n.sample(rng), n.sample(rng))
                    * f64::from(u8::from(noise > 0.0))
        })
        .collect()
}

/// A rotation of `deg` about an axis through `centre`, plus `shift`: as R·p + t.
fn motion(
    axis: Vector3<f64>,
    deg: f64,
    centre: Vector3<f64>,
    shift: Vector3<f64>,
) -> (Rotation3<f64>, Vector3<f64>) {
    let r = Rotation3::from_axis_angle(&Unit::new_normalize(axis), deg.to_radians());
    (r, centre - r * centre + shift)
}

#[test]
fn recovers_known_motions_of_a_synthetic_scene() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let source = scene(&mut rng);
    let centre = source.iter().sum::<Vector3<f64>>() / source.len() as f64;
    for (axis, deg, shift) in [
        (
            Vector3::new(0.0, 0.0, 1.0),
            10.0,
            Vector3::new(50.0, 0.0, 0.0),
        ),
        (
            Vector3::new(1.0, 0.3, 0.0),
            -7.0,
            Vector3::new(-20.0, 35.0, 10.0),
        ),
        (
            Vector3::new(0.2, 1.0, 0.5),
            4.0,
            Vector3::new(0.0, -50.0, -15.0),
        ),
        (
            Vector3::new(0.0, 0.0, 1.0),
            0.5,
            Vector3::new(2.0, 1.0, 0.0),
        ),
    ] {
        let (r, t) = motion(axis, deg, centre, shift);
        let noise = 0.3;
        let target = moved(&source, &r, &t, noise, &mut rng);
        let result = icp(
            &source,
            &target,
            &IcpParams {
                max_distance: 150.0,
                ..Default::default()
            },
        );
        let angle_err =
            treadgauge::measure::icp::rotation_angle_deg(&(result.rotation.inverse() * r));
        let trans_err = (result.translation - t).norm();
        println!(
            "{deg:>5}° + {:>5.1} mm: angle error {angle_err:.4}°, translation error {trans_err:.4} mm, RMSE {:.3} mm, {} iterations, inliers {:.3}",
            shift.norm(),
            result.rmse,
            result.iterations,
            result.inlier_share
        );
        assert!(result.converged, "{result:?}");
        assert!(
            angle_err < 0.05 && trans_err < 0.1,
            "{deg}°: {angle_err}° / {trans_err} mm"
        );
        // The distance to the nearest noisy neighbour: about the noise (3D, σ = 0.3 per axis).
        assert!(
            result.rmse > 0.2 && result.rmse < 1.2,
            "RMSE {}",
            result.rmse
        );
    }
}

#[test]
fn recovers_a_known_motion_of_the_real_table_scene() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(
        "../shared/data/pcl_table_scene_mug_stereo_textured/table_scene_mug_stereo_textured.pcd",
    );
    let cloud = treadgauge::formats::pcd::read_pcd(&path).expect("pcd");
    let source: Vec<Vector3<f64>> = cloud
        .finite()
        .iter()
        .filter(|p| p.z <= 1.5)
        .step_by(8)
        .map(|p| p * 1000.0)
        .collect();
    let centre = source.iter().sum::<Vector3<f64>>() / source.len() as f64;
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for (axis, deg, shift) in [
        (
            Vector3::new(0.1, 1.0, 0.2),
            6.0,
            Vector3::new(30.0, -20.0, 15.0),
        ),
        (
            Vector3::new(1.0, 0.0, 0.3),
            -10.0,
            Vector3::new(0.0, 40.0, -25.0),
        ),
    ] {
        let (r, t) = motion(axis, deg, centre, shift);
        let target = moved(&source, &r, &t, 0.0, &mut rng);
        let result = icp(
            &source,
            &target,
            &IcpParams {
                max_distance: 200.0,
                max_iterations: 400,
                ..Default::default()
            },
        );
        let angle_err =
            treadgauge::measure::icp::rotation_angle_deg(&(result.rotation.inverse() * r));
        let trans_err = (result.translation - t).norm();
        println!(
            "table scene, {} points, {deg}°: angle error {angle_err:.5}°, translation error {trans_err:.5} mm, RMSE {:.4} mm, {} iterations",
            source.len(),
            result.rmse,
            result.iterations
        );
        assert!(result.converged);
        assert!(
            angle_err < 0.05 && trans_err < 0.1,
            "{angle_err}° / {trans_err} mm"
        );
    }
}

#[test]
fn refuses_when_started_too_far_away() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let source = scene(&mut rng);
    let target = moved(
        &source,
        &Rotation3::identity(),
        &Vector3::new(2000.0, 0.0, 0.0),
        0.3,
        &mut rng,
    );
    let result = icp(
        &source,
        &target,
        &IcpParams {
            max_distance: 100.0,
            ..Default::default()
        },
    );
    assert!(!result.converged);
    assert!(result.inlier_share < 0.3, "{}", result.inlier_share);
}
