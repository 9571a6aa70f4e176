//! The search for each side's edge in the colour image: the outline projected from depth, slid
//! to where the image's edges are (the colour frame's delay), then one sub-pixel edge per
//! normal across the side.

use nalgebra::Vector2;

use super::line_fit::fit_outline;
use super::sampling::grey_at;
use super::{ColourEdges, ColourParams, ColourView, side_normals};
use crate::measure::edges::BeltFrame;
use crate::measure::rect::Rect;

/// Step of the brightness profile across a side, pixels.
const PROFILE_STEP_PX: f64 = 0.5;
/// Gradients above this (grey levels per pixel) count no more in the slide's score: a glint
/// must not outvote the outline.
const SCORE_CLIP: f64 = 25.0;

/// One normal across a side: where the side projects, and the image direction outwards.
#[derive(Debug, Clone, Copy)]
struct Normal {
    /// The side's point in the colour image, px.
    at: Vector2<f64>,
    /// Unit image direction of the side's outward normal.
    out: Vector2<f64>,
    /// Pixels per mm along `out`.
    px_per_mm: f64,
}

/// The colour outline of the piece whose depth rectangle is `rect` (belt coordinates of
/// `belt`, top face `thickness` above the belt).
pub fn find_colour_edges(
    view: &ColourView<'_>,
    belt: &BeltFrame,
    rect: &Rect,
    thickness: f64,
    params: &ColourParams,
) -> ColourEdges {
    // The depth rectangle where the piece stood when the colour frame was taken.
    let moved = Rect {
        center: rect.center + Vector2::from(view.moved_mm),
        ..*rect
    };
    let rect = &moved;
    let normals = side_normals(&rect.axis);
    let camera_2d = belt.to_2d(&view.camera.centre());
    // Where the camera sees the wall, the rubber's edge against the belt is the wall's foot.
    let heights: [f64; 4] = std::array::from_fn(|k| {
        let offset = normals[k].dot(&rect.center) + rect.extent[k % 2] / 2.0;
        if normals[k].dot(&camera_2d) > offset {
            0.0
        } else {
            thickness
        }
    });
    let sides: [Vec<Normal>; 4] =
        std::array::from_fn(|k| side_normal_points(view, belt, rect, k, heights[k], params));
    // The slide along the length axis moves sides 0 and 2, along the width axis 1 and 3.
    let shift_mm = [0, 1].map(|j| best_shift(view, &sides[j], &sides[j + 2], params));
    let mut points: [Vec<Vector2<f64>>; 4] = Default::default();
    let mut contrast = [0.0; 4];
    for k in 0..4 {
        let sign = if k < 2 { 1.0 } else { -1.0 };
        let slide = sign * shift_mm[k % 2];
        let profiles: Vec<(Vector2<f64>, &Normal, Vec<f64>)> = sides[k]
            .iter()
            .filter_map(|normal| {
                let start = normal.at + normal.out * (slide * normal.px_per_mm);
                Some((start, normal, profile(view, &start, normal, params)?))
            })
            .collect();
        // The side's two levels: the rubber at the window's inner end, the belt at its outer.
        let ends = |inner: bool| -> f64 {
            let mut values: Vec<f64> = profiles
                .iter()
                .map(|(_, _, p)| {
                    if inner {
                        p[0].min(p[1])
                    } else {
                        p[p.len() - 1].max(p[p.len() - 2])
                    }
                })
                .collect();
            median(&mut values)
        };
        let (rubber, belt_level) = (ends(true), ends(false));
        contrast[k] = belt_level - rubber;
        if contrast[k] < params.min_contrast {
            continue;
        }
        let mid = 0.5 * (rubber + belt_level);
        for (start, normal, p) in &profiles {
            let Some(t) = crossing(p, mid) else { continue };
            let m = start + normal.out * t;
            let level = -belt.plane.offset + heights[k];
            if let Some(q) = view.camera.cast_onto(&m, &belt.plane.normal, level) {
                points[k].push(belt.to_2d(&q));
            }
        }
    }
    let fit = fit_outline(&points, rect);
    let found: [bool; 4] = std::array::from_fn(|k| {
        fit.samples[k] >= params.min_samples && contrast[k] >= params.min_contrast
    });
    ColourEdges {
        extent_mm: [0, 1]
            .map(|j| (found[j] && found[j + 2]).then_some(fit.offsets[j] + fit.offsets[j + 2])),
        samples: fit.samples,
        scatter_mm: fit.scatter_mm,
        contrast,
        found,
        shift_mm,
        turn_deg: fit.turn_rad.to_degrees(),
        sides_mm: fit.offsets,
        axis: {
            let theta = rect.axis.y.atan2(rect.axis.x) + fit.turn_rad;
            [theta.cos(), theta.sin()]
        },
    }
}

/// The normals across side `k` of `rect` at `height` above the belt, one per colour pixel of
/// its length between the corner margins.
fn side_normal_points(
    view: &ColourView<'_>,
    belt: &BeltFrame,
    rect: &Rect,
    k: usize,
    height: f64,
    params: &ColourParams,
) -> Vec<Normal> {
    let normals = side_normals(&rect.axis);
    let (n, t) = (normals[k], normals[(k + 1) % 4]);
    let middle = rect.center + n * (rect.extent[k % 2] / 2.0);
    let half_len = rect.extent[(k + 1) % 2] / 2.0 * (1.0 - 2.0 * params.corner_margin);
    let project = |q: Vector2<f64>| view.camera.project(&belt.to_3d(&q, height));
    let (Some(a), Some(b)) = (
        project(middle - t * half_len),
        project(middle + t * half_len),
    ) else {
        return Vec::new();
    };
    let count = ((b - a).norm().ceil() as usize).clamp(2, 2000);
    (0..count)
        .filter_map(|i| {
            let s = -half_len + 2.0 * half_len * (i as f64 + 0.5) / count as f64;
            let q = middle + t * s;
            let at = project(q)?;
            let further = project(q + n * 0.5)?;
            let d = further - at;
            let len = d.norm();
            (len > 1e-9).then(|| Normal {
                at,
                out: d / len,
                px_per_mm: len / 0.5,
            })
        })
        .collect()
}

/// Brightness rise per pixel outwards at `m` along `out` (central difference over 1 px).
fn rise(view: &ColourView<'_>, m: &Vector2<f64>, out: &Vector2<f64>) -> Option<f64> {
    let a = m - out * 0.5;
    let b = m + out * 0.5;
    Some(
        grey_at(view.frame, &view.camera.linear, b.x, b.y)?
            - grey_at(view.frame, &view.camera.linear, a.x, a.y)?,
    )
}

/// The slide (mm, along the first side's outward normal) that puts the strongest rises under
/// both of the opposite sides `front` and `back` (the weaker side's sum is the score).
fn best_shift(
    view: &ColourView<'_>,
    front: &[Normal],
    back: &[Normal],
    params: &ColourParams,
) -> f64 {
    let px_per_mm = front
        .iter()
        .chain(back)
        .map(|n| n.px_per_mm)
        .fold(0.0f64, f64::max);
    if px_per_mm <= 0.0 || params.max_shift_mm <= 0.0 {
        return 0.0;
    }
    let step = 0.5 / px_per_mm;
    let steps = (params.max_shift_mm / step).ceil() as i64;
    // Every other normal is plenty to place the outline.
    let score = |shift: f64| -> f64 {
        let side = |normals: &[Normal], sign: f64| -> f64 {
            normals
                .iter()
                .step_by(2)
                .filter_map(|n| rise(view, &(n.at + n.out * (sign * shift * n.px_per_mm)), &n.out))
                .map(|g| g.clamp(0.0, SCORE_CLIP))
                .sum()
        };
        // Both sides must agree: a stripe under one side alone does not place the outline.
        side(front, 1.0).min(side(back, -1.0))
    };
    let mut best: (f64, f64) = (0.0, f64::NEG_INFINITY);
    for i in -steps..=steps {
        let shift = i as f64 * step;
        let s = score(shift);
        // Ties go to the smaller slide (a still piece has none).
        if s > best.1 + 1e-9 || ((s - best.1).abs() <= 1e-9 && shift.abs() < best.0.abs()) {
            best = (shift, s);
        }
    }
    best.0
}

/// The brightness along one normal from `start`, from the window's inner end to its outer
/// end in steps of [`PROFILE_STEP_PX`]; `None` when it leaves the image.
fn profile(
    view: &ColourView<'_>,
    start: &Vector2<f64>,
    normal: &Normal,
    params: &ColourParams,
) -> Option<Vec<f64>> {
    let steps = (params.window_mm * normal.px_per_mm / PROFILE_STEP_PX).ceil() as i64;
    (-steps..=steps)
        .map(|i| {
            let m = start + normal.out * (i as f64 * PROFILE_STEP_PX);
            grey_at(view.frame, &view.camera.linear, m.x, m.y)
        })
        .collect()
}

/// The edge on one profile (px from the window's middle): where the profile, walked in from
/// the belt, first falls through `mid`, whatever lies further in (glints, stripes), refined to
/// the peak of the rise there. `None` when the belt end is not above `mid`.
fn crossing(profile: &[f64], mid: f64) -> Option<f64> {
    let n = profile.len();
    if n < 2 || profile[n - 1] < mid {
        return None;
    }
    let steps = (n - 1) as f64 / 2.0;
    let i = (0..n - 1).rev().find(|&i| profile[i] < mid)?;
    // The crossing finds the edge; its place is the steepest rise within a pixel of it (a
    // threshold would follow the belt's light, which the piece's own shade makes a ramp).
    let rise = |j: usize| profile[j + 1] - profile[j];
    let lo = i.saturating_sub(2);
    let hi = (i + 2).min(n - 2);
    let j = (lo..=hi).max_by(|&a, &b| rise(a).total_cmp(&rise(b)))?;
    let centre = j as f64 + 0.5;
    let frac = if j > 0 && j + 1 < n - 1 {
        let (l, c, r) = (rise(j - 1), rise(j), rise(j + 1));
        let denom = l - 2.0 * c + r;
        if denom < 0.0 {
            (0.5 * (l - r) / denom).clamp(-0.5, 0.5)
        } else {
            0.0
        }
    } else {
        0.0
    };
    Some((centre + frac - steps) * PROFILE_STEP_PX)
}

/// The median of `values` (0 for none); reorders them.
fn median(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let middle = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(middle, f64::total_cmp);
    *m
}
