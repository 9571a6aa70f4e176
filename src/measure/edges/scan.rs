//! The edge search along scanlines: where each crosses the top's edge at half height, and
//! where that puts the edge on the belt, beside the projector's shadow or not.

use nalgebra::{Vector2, Vector3};

use super::{BeltFrame, EdgeParams, HeightMap, ShadowModel};
use crate::measure::deproject::RayTable;
use crate::measure::rect::Rect;

/// Where one scanline crosses the edge: the samples on either side of the half-height
/// crossing and the interpolated position between them.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Crossing {
    /// Half-height position interpolated between `last_top` and `first_low`, pixels.
    at: f64,
    /// Height of the plane the interpolated position is to be intersected with, mm.
    height: f64,
    /// Position of the outermost sample at or above half height.
    last_top: f64,
    /// Position of the first sample below half height beyond it.
    first_low: f64,
    /// Missing samples between the two.
    gap: usize,
    /// +1 or −1: the outward direction along the scan axis.
    step: f64,
}

fn crossing(
    samples: &[(f64, Option<f64>)],
    thickness: f64,
    wall_visible: bool,
) -> Option<Crossing> {
    let half = thickness / 2.0;
    let first_valid = samples.iter().position(|s| s.1.is_some())?;
    // The scan starts inside the top face.
    if samples[first_valid].1? < 0.75 * thickness {
        return None;
    }
    let mut last_top = first_valid;
    for (i, &(_, h)) in samples.iter().enumerate().skip(first_valid + 1) {
        let Some(h) = h else { continue };
        if h >= half {
            last_top = i;
            continue;
        }
        // First sample below half height after the top: the belt or the lower wall.
        let (s_a, h_a) = (samples[last_top].0, samples[last_top].1?);
        let after_is_low = samples[i + 1..]
            .iter()
            .find_map(|s| s.1)
            .is_none_or(|next| next < half);
        if !after_is_low {
            return None;
        }
        return Some(Crossing {
            at: s_a + (h_a - half) / (h_a - h) * (samples[i].0 - s_a),
            height: if wall_visible { half } else { thickness },
            last_top: s_a,
            first_low: samples[i].0,
            gap: i - last_top - 1,
            step: (samples[i].0 - s_a).signum(),
        });
    }
    None
}

/// What every side's search shares.
pub(super) struct EdgeSearch<'a> {
    pub map: &'a HeightMap<'a>,
    pub rays: &'a RayTable,
    pub frame: &'a BeltFrame,
    /// The top's height above the belt, mm.
    pub thickness: f64,
    pub params: &'a EdgeParams,
    pub shadow: Option<ShadowModel>,
}

/// The edge search's working vectors, kept between fits so that a fit allocates nothing once
/// they have grown to a side's size.
#[derive(Debug, Default)]
pub struct EdgeScratch {
    /// Heights along one scanline.
    samples: Vec<(f64, Option<f64>)>,
    /// One side's crossings: scanline, crossing, predicted shadow width.
    crossings: Vec<(i64, Crossing, Option<f64>)>,
    /// The crossings' hole widths beyond their shadow's.
    excess: Vec<f64>,
    /// Residuals of one side's crossings (the rectangle fit's).
    pub(super) residuals: Vec<f64>,
}

/// One side of the coarse rectangle as the image shows it, and how scanlines cross it.
struct SideScan {
    /// The side's ends in the image.
    a: (f64, f64),
    b: (f64, f64),
    /// Scanlines are image rows (the side runs up the image), else columns.
    scan_rows: bool,
    /// The side's outward unit normal in the image.
    image_normal: (f64, f64),
    /// Outward direction along the scan axis, ±1 pixel.
    outward: f64,
    /// The scanlines crossing the side away from its corners.
    lines: std::ops::RangeInclusive<i64>,
    /// The camera sees the side's wall.
    wall_visible: bool,
    /// The projector casts a shadow beyond the side.
    wall_shadowed: bool,
}

impl SideScan {
    /// Heights along `line` across the side, from inside the top outwards, into `samples`.
    fn samples(
        &self,
        map: &HeightMap<'_>,
        line: i64,
        params: &EdgeParams,
        samples: &mut Vec<(f64, Option<f64>)>,
    ) {
        let (a, b) = (self.a, self.b);
        // Where the coarse edge meets this scanline.
        let t = if self.scan_rows {
            (line as f64 - a.1) / (b.1 - a.1)
        } else {
            (line as f64 - a.0) / (b.0 - a.0)
        };
        let at_edge = if self.scan_rows {
            a.0 + t * (b.0 - a.0)
        } else {
            a.1 + t * (b.1 - a.1)
        };
        // Saturating: a side projected far outside the image samples nothing, not an overflow.
        let base = at_edge.round() as i64;
        samples.clear();
        samples.extend((-params.inward_px..=params.outward_px).map(|k| {
            let s = base.saturating_add(k.saturating_mul(self.outward as i64));
            let h = if self.scan_rows {
                map.at(s, line)
            } else {
                map.at(line, s)
            };
            (s as f64, h)
        }));
    }

    /// The image pixel at position `at` along scanline `line`.
    fn to_image(&self, line: i64, at: f64) -> (f64, f64) {
        if self.scan_rows {
            (at, line as f64)
        } else {
            (line as f64, at)
        }
    }
}

impl EdgeSearch<'_> {
    /// The crossings of one side (front, left, back, right), in belt coordinates, appended
    /// to `points`.
    pub(super) fn side_points(
        &self,
        coarse: &Rect,
        side: usize,
        scratch: &mut EdgeScratch,
        points: &mut Vec<Vector2<f64>>,
    ) {
        let Some(scan) = self.scan(coarse, side) else {
            return;
        };
        let EdgeScratch {
            samples,
            crossings,
            excess,
            ..
        } = scratch;
        crossings.clear();
        for line in scan.lines.clone() {
            scan.samples(self.map, line, self.params, samples);
            let Some(c) = crossing(samples, self.thickness, scan.wall_visible) else {
                continue;
            };
            let shift = self
                .shadow
                .and_then(|model| self.shadow_shift(&scan, line, &c, model));
            crossings.push((line, c, shift));
        }
        let shadow_seen = shadow_observed(crossings, excess);
        points.extend(crossings.iter().filter_map(|(line, c, shift)| {
            self.edge_point(&scan, *line, c, shift.filter(|_| shadow_seen))
        }));
    }

    /// How `side` of `coarse` lies in the image; `None` when it does not project.
    fn scan(&self, coarse: &Rect, side: usize) -> Option<SideScan> {
        let normals = [coarse.axis, coarse.normal(), -coarse.axis, -coarse.normal()];
        let half_extent = [
            coarse.extent[0] / 2.0,
            coarse.extent[1] / 2.0,
            coarse.extent[0] / 2.0,
            coarse.extent[1] / 2.0,
        ];
        let m = normals[side];
        let along = Vector2::new(-m.y, m.x);
        let middle = coarse.center + m * half_extent[side];
        let half_len = half_extent[(side + 1) % 4];
        // The camera sees this side's wall when its foot (the 2D origin) lies outside it; the
        // projector lights it when its own foot does, and otherwise casts a shadow beyond it.
        let wall_visible = m.dot(&(Vector2::zeros() - middle)) > 0.0;
        let wall_shadowed = self.shadow.is_some_and(|model| {
            let projector = self.frame.to_2d(&Vector3::new(
                model.projector_side * model.baseline_mm,
                0.0,
                0.0,
            ));
            m.dot(&(projector - middle)) < 0.0
        });
        let project = |q: Vector2<f64>| self.rays.project(&self.frame.to_3d(&q, self.thickness));
        let finite = |p: (f64, f64)| (p.0.is_finite() && p.1.is_finite()).then_some(p);
        let a = project(middle - along * half_len).and_then(finite)?;
        let b = project(middle + along * half_len).and_then(finite)?;
        let out = project(middle + m * 5.0).and_then(finite)?;
        let centre = project(middle).and_then(finite)?;
        let scan_rows = (b.0 - a.0).abs() < (b.1 - a.1).abs();
        let image_normal = {
            let (ex, ey) = (b.0 - a.0, b.1 - a.1);
            let len = ex.hypot(ey).max(1e-9);
            let (nx, ny) = (-ey / len, ex / len);
            if nx * (out.0 - centre.0) + ny * (out.1 - centre.1) >= 0.0 {
                (nx, ny)
            } else {
                (-nx, -ny)
            }
        };
        let (outward, lo, hi) = if scan_rows {
            ((out.0 - centre.0).signum(), a.1.min(b.1), a.1.max(b.1))
        } else {
            ((out.1 - centre.1).signum(), a.0.min(b.0), a.0.max(b.0))
        };
        let margin = (hi - lo) * self.params.corner_margin;
        // Scanlines outside the image cross nothing: clamping bounds the search by the image
        // size even where an extreme lens model puts the side billions of pixels away.
        let last_line = if scan_rows {
            i64::from(self.map.height()) - 1
        } else {
            i64::from(self.map.width()) - 1
        };
        let start = ((lo + margin).ceil() as i64).max(0);
        let end = ((hi - margin).floor() as i64).min(last_line);
        Some(SideScan {
            a,
            b,
            scan_rows,
            image_normal,
            outward,
            lines: start..=end,
            wall_visible,
            wall_shadowed,
        })
    }

    /// The belt-coordinate point of the edge that crossing `c` on `line` marks; `shadow_shift`
    /// is the projector's shadow's width along the scanline where the side casts one.
    fn edge_point(
        &self,
        scan: &SideScan,
        line: i64,
        c: &Crossing,
        shadow_shift: Option<f64>,
    ) -> Option<Vector2<f64>> {
        let thickness = self.thickness;
        // Half a pixel beyond the outermost top sample.
        let from_top = c.last_top + 0.5 * c.step;
        let (at, plane_height) = match shadow_shift {
            Some(shift) => {
                // The shadow's far end, moved back by the shadow's width.
                let far = c.first_low - c.step * (0.5 + shift);
                // The hole is the shadow widened on both sides by whatever the sensor loses
                // next to it (nothing, a mixed pixel, a matching window's reach): its middle,
                // less half the shadow, is the edge when it loses alike on both sides.
                ((far + from_top) / 2.0, thickness)
            }
            // Samples missing beside the top without a known projector: assume shadow.
            None if c.gap >= 2 && self.shadow.is_none() => (from_top, thickness),
            None => (c.at, c.height),
        };
        let (u, v) = scan.to_image(line, at);
        let p = self
            .frame
            .plane
            .shifted(plane_height)
            .intersect_ray(&self.rays.ray_at(u, v))?;
        Some(self.frame.to_2d(&p))
    }

    /// On a side facing away from the projector, belt beside the edge lies in shadow: the edge
    /// moved away from the projector along x by the disparity step between top and belt.
    /// Along the scan axis that is a shift of (t·n)/(d·n) pixels; `None` where no shadow is.
    fn shadow_shift(
        &self,
        scan: &SideScan,
        line: i64,
        c: &Crossing,
        model: ShadowModel,
    ) -> Option<f64> {
        let (u, v) = scan.to_image(line, c.last_top + 0.5 * c.step);
        let top_z = self
            .frame
            .plane
            .shifted(self.thickness)
            .intersect_ray(&self.rays.ray_at(u, v))?
            .z;
        let (u, v) = scan.to_image(line, c.first_low);
        let belt_z = self.frame.plane.intersect_ray(&self.rays.ray_at(u, v))?.z;
        let width_px = model.focal_baseline * (1.0 / top_z - 1.0 / belt_z);
        let along_normal = -model.projector_side * scan.image_normal.0;
        let scan_dot = if scan.scan_rows {
            scan.outward * scan.image_normal.0
        } else {
            scan.outward * scan.image_normal.1
        };
        let shift = width_px * along_normal / scan_dot;
        (scan.wall_shadowed && c.gap >= 1 && along_normal > 0.0 && scan_dot > 0.05 && shift > 0.05)
            .then_some(shift)
    }
}

/// Whether the data show the shadow the model predicts beside a side: a shadow of width `w`
/// along the scanline leaves the outermost top sample and the first lit belt sample at least
/// `w` apart (about `w + 1` on average over the side's scanlines), so a side whose median
/// distance is shorter than `w` has no shadow (a sensor without a projector, or one whose
/// holes are something else), and its gaps are bridged as on any other side.
/// `excess` is scratch.
fn shadow_observed(crossings: &[(i64, Crossing, Option<f64>)], excess: &mut Vec<f64>) -> bool {
    excess.clear();
    excess.extend(
        crossings
            .iter()
            .filter_map(|(_, c, shift)| shift.map(|w| (c.first_low - c.last_top) * c.step - w)),
    );
    if excess.is_empty() {
        return false;
    }
    let middle = excess.len() / 2;
    let (_, median, _) = excess.select_nth_unstable_by(middle, f64::total_cmp);
    *median >= 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_interpolates_at_half_height() {
        let s = |v: &[Option<f64>]| {
            v.iter()
                .enumerate()
                .map(|(i, h)| (i as f64, *h))
                .collect::<Vec<_>>()
        };
        // Top 26 mm, a mixed pixel at 13 → crossing exactly there.
        let c = crossing(
            &s(&[Some(26.0), Some(26.0), Some(13.0), Some(0.0)]),
            26.0,
            false,
        )
        .expect("edge");
        assert_eq!(
            (c.at, c.height, c.last_top, c.first_low, c.gap),
            (2.0, 26.0, 2.0, 3.0, 0)
        );
        // Straight from 26 to 0: halfway between the two pixels; visible wall → half height.
        let c = crossing(&s(&[Some(26.0), Some(26.0), Some(0.0)]), 26.0, true).expect("edge");
        assert_eq!((c.at, c.height), (1.5, 13.0));
        // A shadow gap of three pixels, scanning towards lower positions.
        let backwards: Vec<(f64, Option<f64>)> =
            [Some(26.0), Some(26.0), None, None, None, Some(0.0)]
                .iter()
                .enumerate()
                .map(|(i, h)| (10.0 - i as f64, *h))
                .collect();
        let c = crossing(&backwards, 26.0, true).expect("edge");
        assert_eq!(
            (c.last_top, c.first_low, c.gap, c.step),
            (9.0, 5.0, 3, -1.0)
        );
        // Not starting on the top, or a dip that rises again: no edge.
        assert!(crossing(&s(&[Some(2.0), Some(0.0)]), 26.0, false).is_none());
        assert!(crossing(&s(&[Some(26.0), Some(5.0), Some(26.0)]), 26.0, false).is_none());
    }

    fn crossing_at(last_top: f64, first_low: f64, step: f64) -> Crossing {
        Crossing {
            at: (last_top + first_low) / 2.0,
            height: 26.0,
            last_top,
            first_low,
            gap: ((first_low - last_top) * step) as usize - 1,
            step,
        }
    }

    #[test]
    fn a_shadow_counts_only_where_the_hole_is_as_wide_as_it() {
        // A 2.4 px shadow: holes of 3–4 px (top to first belt sample) are the shadow…
        let wide: Vec<_> = [(10.0, 13.0), (10.0, 14.0), (11.0, 14.0)]
            .iter()
            .map(|&(a, b)| (0, crossing_at(a, b, 1.0), Some(2.4)))
            .collect();
        assert!(shadow_observed(&wide, &mut Vec::new()));
        // …a one-pixel hole on most scanlines is not, whichever way the scan runs.
        let narrow: Vec<_> = [(10.0, 8.0), (10.0, 8.0), (11.0, 7.0)]
            .iter()
            .map(|&(a, b)| (0, crossing_at(a, b, -1.0), Some(2.4)))
            .collect();
        assert!(!shadow_observed(&narrow, &mut Vec::new()));
        // No scanline with a predicted shadow: nothing observed.
        assert!(!shadow_observed(
            &[(0, crossing_at(10.0, 12.0, 1.0), None)],
            &mut Vec::new()
        ));
    }
}
