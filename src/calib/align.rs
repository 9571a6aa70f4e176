//! Aligning colour to depth with a pair's calibration: every depth pixel is deprojected with
//! the depth camera's model, moved into the colour camera by the depth→colour rotation and
//! translation, projected with the colour camera's model (distortion included), and the colour
//! there is sampled bilinearly. The result is a colour image on the depth image's pixel grid,
//! black where depth is missing or the colour camera does not see the point. Pure: frames in,
//! frame out.

use nalgebra::Vector3;

use super::camera::{CameraModel, Pose};
use crate::frame::{ColorFrame, DepthFrame, Intrinsics};
use crate::measure::deproject::RayTable;

/// Colour registered to a depth frame's pixels.
pub fn align_color_to_depth(
    depth: &DepthFrame,
    depth_intrinsics: &Intrinsics,
    color: &ColorFrame,
    color_model: &CameraModel,
    depth_to_color: &Pose,
) -> ColorFrame {
    let rays = RayTable::new(depth_intrinsics);
    let (w, h) = (depth.width() as usize, depth.height() as usize);
    let mut aligned = ColorFrame::black(depth.width(), depth.height());
    let rotation = depth_to_color.rotation_matrix();
    let sample = |u: f64, v: f64| -> Option<[u8; 3]> {
        let (cw, ch) = (color.width() as usize, color.height() as usize);
        if !(u >= 0.0 && v >= 0.0 && u <= (cw - 1) as f64 && v <= (ch - 1) as f64) {
            return None;
        }
        let (x0, y0) = (u.floor() as usize, v.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(cw - 1), (y0 + 1).min(ch - 1));
        let (fx, fy) = (u - x0 as f64, v - y0 as f64);
        let at = |x: usize, y: usize, c: usize| f64::from(color.rgb()[(y * cw + x) * 3 + c]);
        Some(std::array::from_fn(|c| {
            let top = at(x0, y0, c) * (1.0 - fx) + at(x1, y0, c) * fx;
            let bottom = at(x0, y1, c) * (1.0 - fx) + at(x1, y1, c) * fx;
            (top * (1.0 - fy) + bottom * fy).round() as u8
        }))
    };
    if color.width() == 0
        || color.height() == 0
        || rays.width() != depth.width()
        || rays.height() != depth.height()
    {
        return aligned;
    }
    let rgb = aligned.rgb_mut();
    for i in 0..w * h {
        let count = depth.data()[i];
        if count == 0 {
            continue;
        }
        let p: Vector3<f64> = rays.point(i, f64::from(count) * depth.unit_mm());
        let q = rotation * p + depth_to_color.translation;
        if q.z <= 0.0 {
            continue;
        }
        let [u, v] = color_model.project(&q);
        if let Some(px) = sample(u, v) {
            rgb[i * 3..i * 3 + 3].copy_from_slice(&px);
        }
    }
    aligned
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::deproject::undistort;

    /// A plane at 800 mm seen by a depth camera and by a colour camera 25 mm to its right,
    /// turned 2°, with a different lens; the colour image paints waves on the plane.
    #[test]
    fn a_painted_plane_lines_up_after_alignment() {
        let depth_k = Intrinsics {
            width: 160,
            height: 120,
            fx: 140.0,
            fy: 140.0,
            cx: 79.5,
            cy: 59.5,
            distortion: None,
        };
        let color_model = CameraModel {
            fx: 180.0,
            fy: 181.0,
            cx: 82.0,
            cy: 58.0,
            dist: [-0.05, 0.01, 0.0, 0.0, 0.0],
        };
        let depth_to_color = Pose::from_rotation(
            &nalgebra::Rotation3::from_euler_angles(0.0, 2f64.to_radians(), 0.0),
            Vector3::new(-25.0, 0.0, 0.0),
        );
        let z = 800.0;
        let depth = DepthFrame::new(160, 120, 1.0, vec![800; 160 * 120], 0, 0).expect("160×120");
        // Paint: red and green waves along x and y (depth camera coordinates), 251 mm long.
        let paint = |p: &Vector3<f64>| {
            [
                128.0 + 100.0 * (p.x / 40.0).sin(),
                128.0 + 100.0 * (p.y / 40.0).sin(),
            ]
        };
        // Render the colour image by ray casting its pixels onto the plane z = 800 (depth frame).
        let inverse = depth_to_color.rotation_matrix().inverse();
        let (cw, ch) = (200usize, 150usize);
        let color_k = Intrinsics {
            width: cw as u32,
            height: ch as u32,
            fx: color_model.fx,
            fy: color_model.fy,
            cx: color_model.cx,
            cy: color_model.cy,
            distortion: Some(color_model.dist),
        };
        let mut rgb = vec![0u8; cw * ch * 3];
        for y in 0..ch {
            for x in 0..cw {
                // The pixel's ray through the colour lens, intersected with the plane.
                let [xn, yn] = undistort(&color_k, x as f64, y as f64);
                let dir = inverse * Vector3::new(xn, yn, 1.0);
                let origin = inverse * (-depth_to_color.translation);
                let t = (z - origin.z) / dir.z;
                let [r, g] = paint(&(origin + dir * t));
                rgb[(y * cw + x) * 3] = r.round() as u8;
                rgb[(y * cw + x) * 3 + 1] = g.round() as u8;
            }
        }
        let color = ColorFrame::new(cw as u32, ch as u32, rgb).expect("cw×ch RGB pixels");
        let aligned = align_color_to_depth(&depth, &depth_k, &color, &color_model, &depth_to_color);
        let rays = RayTable::new(&depth_k);
        let mut checked = 0;
        for i in (0..160 * 120).step_by(7) {
            let px = &aligned.rgb()[i * 3..i * 3 + 3];
            if px == [0, 0, 0] {
                continue;
            }
            let [r, g] = paint(&rays.point(i, z));
            assert!(
                (f64::from(px[0]) - r).abs() <= 3.0 && (f64::from(px[1]) - g).abs() <= 3.0,
                "pixel {i}: {px:?} vs {r} {g}"
            );
            checked += 1;
        }
        assert!(checked > 2000, "{checked} pixels checked");
        // Without the transform the colours land in the wrong place.
        let naive = align_color_to_depth(
            &depth,
            &depth_k,
            &color,
            &color_model,
            &Pose::from_params(&[0.0; 6]),
        );
        let errors: Vec<f64> = (0..160 * 120)
            .step_by(7)
            .filter(|i| naive.rgb()[i * 3..i * 3 + 3] != [0, 0, 0])
            .map(|i| (f64::from(naive.rgb()[i * 3]) - paint(&rays.point(i, z))[0]).abs())
            .collect();
        let mean = errors.iter().sum::<f64>() / errors.len().max(1) as f64;
        assert!(
            mean > 4.0,
            "without the extrinsics the mean error is {mean}"
        );
    }
}
