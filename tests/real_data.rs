//! Checks on real clouds that no one here made: PCL's plane-RANSAC test cloud and the
//! table-top scene of its segmentation tutorial, against the results PCL publishes (see the
//! READMEs in `../shared/data`).

use std::path::PathBuf;

use nalgebra::Vector3;
use treadgauge::formats::pcd::read_pcd;
use treadgauge::measure::ransac::{RansacParams, fit_plane};

fn shared(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data")
        .join(path)
}

#[test]
fn pcl_sac_plane_test_cloud() {
    let cloud = read_pcd(&shared("pcl_sac_plane_test/sac_plane_test.pcd")).expect("ascii PCD");
    assert_eq!(cloud.points.len(), 3283);
    assert_eq!((cloud.width, cloud.height), (3283, 1));
    assert!((cloud.points[0] - Vector3::new(1.068, 0.094720997, -0.016231)).norm() < 1e-6);
    let params = RansacParams {
        max_iterations: 1000,
        threshold: 0.03,
        confidence: 0.99,
        max_scored: usize::MAX,
        seed: 0,
    };
    let found = fit_plane(&cloud.points, &params).expect("plane");
    // PCL: more than 2000 inliers; a/d, b/d (and c/d) within 0.1 of the published values.
    assert!(
        found.inliers.len() > 2000,
        "{} inliers",
        found.inliers.len()
    );
    let p = found.plane;
    let d = p.offset;
    let (ad, bd, cd) = (p.normal.x / d, p.normal.y / d, p.normal.z / d);
    assert!((ad - -0.8964).abs() < 0.1, "a/d {ad}");
    assert!((bd - -0.5868).abs() < 0.1, "b/d {bd}");
    assert!((cd - -1.208).abs() < 0.1, "c/d {cd}");
    // Inliers projected onto the refined plane, in ascending index order as PCL keeps them.
    let project = |i: usize| {
        let q = cloud.points[found.inliers[i]];
        q - p.normal * p.signed_distance(&q)
    };
    for (i, expected) in [
        (20, [1.1266, 0.0152, -0.0156]),
        (30, [1.1843, -0.0635, -0.0201]),
        (50, [1.0749, -0.0586, 0.0587]),
    ] {
        let got = project(i);
        let err = (got - Vector3::from(expected)).abs().max();
        assert!(err < 1e-3, "projected inlier #{i}: {got:?} vs {expected:?}");
    }
}

#[test]
fn pcl_table_scene_plane() {
    let cloud = read_pcd(&shared(
        "pcl_table_scene_mug_stereo_textured/table_scene_mug_stereo_textured.pcd",
    ))
    .expect("binary_compressed PCD");
    assert_eq!((cloud.width, cloud.height), (640, 480));
    assert_eq!(cloud.points.len(), 307_200);
    assert_eq!(cloud.finite().len(), 209_280);
    let near: Vec<Vector3<f64>> = cloud
        .finite()
        .into_iter()
        .filter(|p| (0.0..=1.5).contains(&p.z))
        .collect();
    assert_eq!(near.len(), 139_897, "the tutorial's pass-through count");
    let params = RansacParams {
        max_iterations: 100,
        threshold: 0.03,
        confidence: 0.99,
        max_scored: usize::MAX,
        seed: 0,
    };
    let found = fit_plane(&near, &params).expect("plane");
    let published = Vector3::new(-0.0161854, 0.837724, 0.545855);
    let published_d = -0.528787;
    // The sign of a plane is arbitrary: compare with the normal turned to match.
    let sign = found.plane.normal.dot(&published).signum();
    let angle = (found.plane.normal * sign)
        .dot(&published)
        .min(1.0)
        .acos()
        .to_degrees();
    assert!(
        angle < 1.0,
        "plane {:?} is {angle:.2}° from the published one",
        found.plane
    );
    assert!(
        (found.plane.offset * sign - published_d).abs() < 0.01,
        "offset {}",
        found.plane.offset * sign
    );
    // PCL weights normals as well (SACMODEL_NORMAL_PLANE), which drops some points near the mug;
    // a plain distance test keeps roughly the same set.
    let ratio = found.inliers.len() as f64 / 117_410.0;
    assert!(
        (0.95..1.10).contains(&ratio),
        "{} inliers against the published 117 410",
        found.inliers.len()
    );
}
