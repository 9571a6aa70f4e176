//! Profiled treads: a prism whose cross-section is a polyline of (offset from the centre line,
//! thickness) points with an optional parabolic crown over the plateau, each end skive-cut at
//! its own angle from the belt, and exact ray casting against it. The leading end (+ along the
//! piece's own length axis) leans back (a ramp seen from above), the trailing end leans back
//! too (an overhang whose foot the camera cannot see): the side view is a parallelogram when
//! both angles are equal. 90° at both ends is a square-cut profiled slab.

use nalgebra::Vector3;
use serde::Serialize;

/// Which face of a prism a ray entered through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PrismFace {
    /// The profiled top (plateau, crown, shoulders, wings).
    Top,
    /// A vertical side at a base edge, or an end face.
    Side,
    /// The bottom (never seen from above).
    Bottom,
}

/// Where a prism stands: the centre line's point at the middle of the base length, on the
/// belt, and its unit axes (along the length, across, up), camera frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrismPose {
    /// The origin, mm.
    pub origin: Vector3<f64>,
    /// Along, across, up.
    pub axes: [Vector3<f64>; 3],
}

/// The box a prism fills: along and across ranges from its origin and its height, mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrismBounds {
    /// [min, max] along.
    pub along: [f64; 2],
    /// [min, max] across.
    pub across: [f64; 2],
    /// Largest thickness.
    pub top: f64,
}

/// A nominal tread: cross-section and end cuts, as `synth --tread` draws it.
#[derive(Debug, Clone, PartialEq)]
pub struct TreadProfile {
    /// (offset from the centre line, thickness) points, mm; offsets strictly increasing, the
    /// first and last the base's edges.
    pub points_mm: Vec<[f64; 2]>,
    /// Extra thickness at the plateau's middle, parabolic over the plateau (the span between
    /// the first and last point of the largest thickness), mm; 0 for none.
    pub crown_mm: f64,
    /// End angles from the belt, degrees, [leading, trailing]; 90 is a square cut.
    pub skive_deg: [f64; 2],
    /// Offsets whose true thickness the manifest records, mm.
    pub stations_mm: Vec<f64>,
}

/// Why a tread profile cannot be rendered.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct TreadError {
    /// The field at fault.
    pub field: &'static str,
    /// What is wrong.
    pub reason: String,
}

impl TreadProfile {
    /// The passenger tread of issue #28: 220 mm base, 140 mm cap 16 mm thick with a 0.8 mm
    /// crown, 3.5 mm wings, 2.5 mm edges, both ends skived at 25°.
    pub fn passenger() -> Self {
        Self {
            points_mm: vec![
                [-110.0, 2.5],
                [-85.0, 3.5],
                [-70.0, 16.0],
                [70.0, 16.0],
                [85.0, 3.5],
                [110.0, 2.5],
            ],
            crown_mm: 0.8,
            skive_deg: [25.0, 25.0],
            stations_mm: vec![-97.0, -77.0, -35.0, 0.0, 35.0, 77.0, 97.0],
        }
    }

    /// A symmetric passenger-like tread: base and cap widths, cap, wing and edge thickness,
    /// shoulders `shoulder_mm` wide, both ends at `skive_deg`. Stations sit mid-wing, mid-
    /// shoulder, on the cap at ±¼ of its width and at the centre.
    pub fn symmetric(
        base_width_mm: f64,
        cap_width_mm: f64,
        [cap_mm, wing_mm, edge_mm]: [f64; 3],
        shoulder_mm: f64,
        crown_mm: f64,
        skive_deg: [f64; 2],
    ) -> Self {
        let (b, c) = (base_width_mm / 2.0, cap_width_mm / 2.0);
        let s = c + shoulder_mm;
        let wing_mid = (s + b) / 2.0;
        let shoulder_mid = c + shoulder_mm / 2.0;
        Self {
            points_mm: vec![
                [-b, edge_mm],
                [-s, wing_mm],
                [-c, cap_mm],
                [c, cap_mm],
                [s, wing_mm],
                [b, edge_mm],
            ],
            crown_mm,
            skive_deg,
            stations_mm: vec![
                -wing_mid,
                -shoulder_mid,
                -c / 2.0,
                0.0,
                c / 2.0,
                shoulder_mid,
                wing_mid,
            ],
        }
    }

    /// Checks the profile, naming the field at fault.
    pub fn validate(&self) -> Result<(), TreadError> {
        let err = |field, reason: String| Err(TreadError { field, reason });
        if self.points_mm.len() < 2 {
            return err("tread.points_mm", "needs at least two points".into());
        }
        for pair in self.points_mm.windows(2) {
            if pair[1][0].is_nan() || pair[1][0] <= pair[0][0] {
                return err(
                    "tread.points_mm",
                    format!(
                        "offsets must increase strictly, got {} after {}",
                        pair[1][0], pair[0][0]
                    ),
                );
            }
        }
        if let Some(p) = self
            .points_mm
            .iter()
            .find(|p| !(p[0].is_finite() && p[1].is_finite() && p[1] > 0.0))
        {
            return err(
                "tread.points_mm",
                format!("thickness must be positive, got {} at {}", p[1], p[0]),
            );
        }
        if !(self.crown_mm.is_finite() && self.crown_mm >= 0.0) {
            return err(
                "tread.crown_mm",
                format!("must be ≥ 0, got {}", self.crown_mm),
            );
        }
        if self.skive_deg.iter().any(|a| !(10.0..=90.0).contains(a)) {
            return err(
                "tread.skive_deg",
                format!("must lie within 10–90°, got {:?}", self.skive_deg),
            );
        }
        Ok(())
    }

    /// The base's edges, [first, last] offset, mm.
    pub fn base_span(&self) -> [f64; 2] {
        let first = self.points_mm.first().map_or(0.0, |p| p[0]);
        let last = self.points_mm.last().map_or(0.0, |p| p[0]);
        [first, last]
    }

    /// Width at the belt, mm.
    pub fn base_width_mm(&self) -> f64 {
        let [a, b] = self.base_span();
        b - a
    }

    /// The plateau: indices of the first and last point of the largest nominal thickness.
    fn plateau(&self) -> (usize, usize) {
        let top = self
            .points_mm
            .iter()
            .map(|p| p[1])
            .fold(f64::NEG_INFINITY, f64::max);
        let first = self.points_mm.iter().position(|p| p[1] == top).unwrap_or(0);
        let last = self
            .points_mm
            .iter()
            .rposition(|p| p[1] == top)
            .unwrap_or(0);
        (first, last)
    }

    /// Width of the cap (the plateau), mm.
    pub fn cap_width_mm(&self) -> f64 {
        let (a, b) = self.plateau();
        self.points_mm[b][0] - self.points_mm[a][0]
    }

    /// Largest thickness (plateau plus crown), mm.
    pub fn max_thickness_mm(&self) -> f64 {
        let (a, _) = self.plateau();
        self.points_mm[a][1] + self.crown_mm
    }

    /// Thickness at offset `c`, mm; 0 outside the base.
    pub fn thickness_at(&self, c: f64) -> f64 {
        let (pa, pb) = self.plateau();
        for (k, pair) in self.points_mm.windows(2).enumerate() {
            let ([c0, t0], [c1, t1]) = (pair[0], pair[1]);
            if (c0..=c1).contains(&c) {
                let mut t = t0 + (t1 - t0) * (c - c0) / (c1 - c0);
                if k >= pa && k < pb {
                    t += self.crown(c);
                }
                return t;
            }
        }
        0.0
    }

    /// The crown's extra thickness at offset `c` (inside the plateau), mm.
    fn crown(&self, c: f64) -> f64 {
        let (pa, pb) = self.plateau();
        let (a, b) = (self.points_mm[pa][0], self.points_mm[pb][0]);
        let half = (b - a) / 2.0;
        if half <= 0.0 {
            return 0.0;
        }
        let u = (c - (a + b) / 2.0) / half;
        self.crown_mm * (1.0 - u * u)
    }

    /// Cross-section area, mm²: trapezoids and the crown's parabolic segment (⅔ × crown ×
    /// plateau width), exact.
    pub fn area_mm2(&self) -> f64 {
        let trapezoids: f64 = self
            .points_mm
            .windows(2)
            .map(|p| (p[1][0] - p[0][0]) * (p[0][1] + p[1][1]) / 2.0)
            .sum();
        trapezoids + 2.0 / 3.0 * self.crown_mm * self.cap_width_mm()
    }

    /// ∫ thickness² dc over the base, mm³ (what the ends' lean adds to the volume), by
    /// Simpson's rule on a fine grid per segment (exact for the linear segments, and to far
    /// below a mm³ for the crown's quartic).
    fn thickness_sq_integral(&self) -> f64 {
        let mut sum = 0.0;
        for pair in self.points_mm.windows(2) {
            let (c0, c1) = (pair[0][0], pair[1][0]);
            let n = 200;
            let h = (c1 - c0) / f64::from(n);
            // Evaluate inside the segment so that the plateau's ends pick the right side.
            let f = |c: f64| self.thickness_at(c.clamp(c0 + 1e-9, c1 - 1e-9)).powi(2);
            let mut s = f(c0) + f(c1);
            for i in 1..n {
                s += f(c0 + h * f64::from(i)) * if i % 2 == 1 { 4.0 } else { 2.0 };
            }
            sum += s * h / 3.0;
        }
        sum
    }

    /// Lean of each end, [leading, trailing]: how far the end face moves along the piece per
    /// mm of height (both lean back, towards −length).
    fn leans(&self) -> [f64; 2] {
        self.skive_deg.map(|a| -1.0 / a.to_radians().tan())
    }

    /// Volume of a piece `length_mm` long at the base, mm³: the area × base length, plus what
    /// unequal ends add (a slice at height h is longer by h × (lean_lead − lean_trail)).
    pub fn volume_mm3(&self, length_mm: f64) -> f64 {
        let [lead, trail] = self.leans();
        length_mm * self.area_mm2() + (lead - trail) * self.thickness_sq_integral() / 2.0
    }

    /// The profile scaled across by `across` and in thickness by `up`.
    pub fn scaled(&self, across: f64, up: f64) -> Self {
        Self {
            points_mm: self
                .points_mm
                .iter()
                .map(|p| [p[0] * across, p[1] * up])
                .collect(),
            crown_mm: self.crown_mm * up,
            skive_deg: self.skive_deg,
            stations_mm: self.stations_mm.iter().map(|s| s * across).collect(),
        }
    }

    /// The true values of a piece `length_mm` long at the base, for the manifest.
    pub fn truth(&self, length_mm: f64) -> TreadTruth {
        TreadTruth {
            base_width_mm: self.base_width_mm(),
            cap_width_mm: self.cap_width_mm(),
            max_thickness_mm: self.max_thickness_mm(),
            area_mm2: self.area_mm2(),
            length_base_mm: length_mm,
            volume_cm3: self.volume_mm3(length_mm) / 1000.0,
            skive_deg: self.skive_deg,
            points_mm: self.points_mm.clone(),
            crown_mm: self.crown_mm,
            stations: self
                .stations_mm
                .iter()
                .map(|&offset_mm| StationTruth {
                    offset_mm,
                    thickness_mm: self.thickness_at(offset_mm),
                })
                .collect(),
        }
    }
}

/// A profiled piece's truth as the manifest records it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TreadTruth {
    /// Width at the belt, mm.
    pub base_width_mm: f64,
    /// Width of the plateau, mm.
    pub cap_width_mm: f64,
    /// Largest thickness, mm.
    pub max_thickness_mm: f64,
    /// Cross-section area, mm².
    pub area_mm2: f64,
    /// Length at the base along the centre line, mm.
    pub length_base_mm: f64,
    /// Volume, cm³.
    pub volume_cm3: f64,
    /// End angles from the belt, [leading, trailing], degrees.
    pub skive_deg: [f64; 2],
    /// The cross-section's points, mm.
    pub points_mm: Vec<[f64; 2]>,
    /// The crown, mm.
    pub crown_mm: f64,
    /// True thickness at the stations.
    pub stations: Vec<StationTruth>,
}

/// The true thickness at one station.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StationTruth {
    /// Offset from the centre line, mm.
    pub offset_mm: f64,
    /// Thickness, mm.
    pub thickness_mm: f64,
}

/// A profiled prism placed in the scene, standing in for the scene's block `block` (whose box
/// bounds it and carries its kind, id and truth corners).
#[derive(Debug, Clone, PartialEq)]
pub struct ProfiledPrism {
    /// Index of the bounding block in the scene's blocks.
    pub block: usize,
    /// The centre line's point at the middle of the base length, on the belt.
    origin: Vector3<f64>,
    /// Unit vectors: along the length, across (offsets), up.
    axes: [Vector3<f64>; 3],
    /// The cross-section, (offset, thickness), mm.
    points: Vec<[f64; 2]>,
    /// Plateau point indices and crown.
    plateau: (usize, usize),
    crown: f64,
    /// Half the base length, mm.
    half_length: f64,
    /// Leans of the ends, [leading, trailing].
    leans: [f64; 2],
    /// Largest thickness, mm.
    top: f64,
    /// Bounding sphere: centre and squared radius.
    sphere: (Vector3<f64>, f64),
}

impl ProfiledPrism {
    /// The prism of `profile` at `pose`, `length_mm` long at the base, for the scene's block
    /// `block` (the profile as given: the caller scales it), and the box it fills.
    pub fn new(
        block: usize,
        pose: PrismPose,
        length_mm: f64,
        profile: &TreadProfile,
    ) -> (Self, PrismBounds) {
        let top = profile.max_thickness_mm();
        let leans = profile.leans();
        let half = length_mm / 2.0;
        let across = profile.base_span();
        let along = [
            (-half).min(-half + top * leans[1]),
            half.max(half + top * leans[0]),
        ];
        let [a_s, a_c, a_h] = pose.axes;
        let centre = pose.origin
            + a_s * ((along[0] + along[1]) / 2.0)
            + a_c * ((across[0] + across[1]) / 2.0)
            + a_h * (top / 2.0);
        let radius_sq =
            0.25 * ((along[1] - along[0]).powi(2) + (across[1] - across[0]).powi(2) + top * top);
        let prism = Self {
            block,
            origin: pose.origin,
            axes: pose.axes,
            plateau: profile.plateau(),
            crown: profile.crown_mm,
            points: profile.points_mm.clone(),
            half_length: half,
            leans,
            top,
            sphere: (centre, radius_sq),
        };
        (prism, PrismBounds { along, across, top })
    }

    /// The first entry of the ray `origin + t·dir` into the prism at t > `t_min`: parameter,
    /// face and outward normal. `None` when it misses, or starts inside.
    pub fn intersect(
        &self,
        origin: &Vector3<f64>,
        dir: &Vector3<f64>,
        t_min: f64,
    ) -> Option<(f64, PrismFace, Vector3<f64>)> {
        let to_middle = self.sphere.0 - origin;
        let along = to_middle.dot(dir);
        if to_middle.norm_squared() - along * along / dir.norm_squared() > self.sphere.1 {
            return None;
        }
        let rel = origin - self.origin;
        let [a_s, a_c, a_h] = self.axes;
        let (os, oc, oh) = (rel.dot(&a_s), rel.dot(&a_c), rel.dot(&a_h));
        let (ds, dc, dh) = (dir.dot(&a_s), dir.dot(&a_c), dir.dot(&a_h));
        let [c_first, c_last] = [self.points[0][0], self.points[self.points.len() - 1][0]];
        let [lead, trail] = self.leans;
        // The convex hull's half-spaces, value + slope·t ≤ 0, with each face's outward normal.
        let planes: [(f64, f64, PrismFace, Vector3<f64>); 6] = [
            (-oh, -dh, PrismFace::Bottom, -a_h),
            (oh - self.top, dh, PrismFace::Top, a_h),
            (c_first - oc, -dc, PrismFace::Side, -a_c),
            (oc - c_last, dc, PrismFace::Side, a_c),
            (
                os - lead * oh - self.half_length,
                ds - lead * dh,
                PrismFace::Side,
                (a_s - lead * a_h).normalize(),
            ),
            (
                -(os - trail * oh) - self.half_length,
                -(ds - trail * dh),
                PrismFace::Side,
                -(a_s - trail * a_h).normalize(),
            ),
        ];
        let (mut t_lo, mut t_hi) = (f64::NEG_INFINITY, f64::INFINITY);
        let mut entry = (PrismFace::Side, a_s);
        for (value, slope, face, normal) in planes {
            if slope.abs() < 1e-12 {
                if value > 0.0 {
                    return None;
                }
                continue;
            }
            let t = -value / slope;
            if slope < 0.0 {
                if t > t_lo {
                    t_lo = t;
                    entry = (face, normal);
                }
            } else {
                t_hi = t_hi.min(t);
            }
        }
        let clamped = t_lo <= t_min;
        if clamped {
            t_lo = t_min;
        }
        if t_lo > t_hi {
            return None;
        }
        // Walk the profile's segments in the order the ray crosses them.
        let n = self.points.len() - 1;
        let order: Vec<usize> = if dc >= 0.0 {
            (0..n).collect()
        } else {
            (0..n).rev().collect()
        };
        let mut first = true;
        for k in order {
            let ([c0, h0], [c1, h1]) = (self.points[k], self.points[k + 1]);
            let (a, b) = if dc.abs() < 1e-12 {
                if !(c0..=c1).contains(&oc) {
                    continue;
                }
                (t_lo, t_hi)
            } else {
                let (u, v) = ((c0 - oc) / dc, (c1 - oc) / dc);
                (u.min(v).max(t_lo), u.max(v).min(t_hi))
            };
            if a > b {
                continue;
            }
            // f(t) = height of the ray − top of the profile, a quadratic At² + Bt + C.
            let m = (h1 - h0) / (c1 - c0);
            let mut qa = 0.0;
            let mut qb = dh - m * dc;
            let mut qc = oh - h0 - m * (oc - c0);
            let (pa, pb) = self.plateau;
            let crowned = self.crown > 0.0 && k >= pa && k < pb;
            let (mid, half) = (
                (self.points[pa][0] + self.points[pb][0]) / 2.0,
                (self.points[pb][0] - self.points[pa][0]) / 2.0,
            );
            if crowned {
                let g = self.crown / (half * half);
                let u0 = oc - mid;
                qa = g * dc * dc;
                qb += 2.0 * g * u0 * dc;
                qc += -self.crown + g * u0 * u0;
            }
            let f = |t: f64| (qa * t + qb) * t + qc;
            let slope_at = |t: f64| {
                let c = oc + t * dc;
                if crowned {
                    m - 2.0 * self.crown * (c - mid) / (half * half)
                } else {
                    m
                }
            };
            let top_hit = |t: f64| {
                let normal = (a_h - slope_at(t) * a_c).normalize();
                Some((t, PrismFace::Top, normal))
            };
            if f(a) <= 0.0 {
                if first && a == t_lo {
                    if clamped {
                        // The ray starts inside the solid.
                        return None;
                    }
                    return Some((t_lo, entry.0, entry.1));
                }
                return top_hit(a);
            }
            first = false;
            if let Some(t) = first_root(qa, qb, qc, a, b) {
                return top_hit(t);
            }
        }
        None
    }
}

/// The smallest root of At² + Bt + C in (a, b], if any.
fn first_root(qa: f64, qb: f64, qc: f64, a: f64, b: f64) -> Option<f64> {
    let inside = |t: f64| t > a && t <= b;
    if qa.abs() < 1e-15 {
        if qb.abs() < 1e-15 {
            return None;
        }
        let t = -qc / qb;
        return inside(t).then_some(t);
    }
    let disc = qb * qb - 4.0 * qa * qc;
    if disc < 0.0 {
        return None;
    }
    let sq = disc.sqrt();
    // The numerically stable pair of roots.
    let q = -0.5 * (qb + qb.signum() * sq);
    let (r0, r1) = if q != 0.0 {
        (q / qa, qc / q)
    } else {
        (-qb / (2.0 * qa), -qb / (2.0 * qa))
    };
    let (lo, hi) = (r0.min(r1), r0.max(r1));
    if inside(lo) {
        Some(lo)
    } else if inside(hi) {
        Some(hi)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A belt 700 mm below the camera, seen straight down: along = x, across = −y, up = −z.
    struct Belt {
        normal: Vector3<f64>,
        running: Vector3<f64>,
        across: Vector3<f64>,
    }

    impl Belt {
        fn point(&self, along: f64, across: f64, height: f64) -> Vector3<f64> {
            Vector3::new(0.0, 0.0, 700.0)
                + along * self.running
                + across * self.across
                + height * self.normal
        }
    }

    fn prism(profile: &TreadProfile, length: f64) -> (ProfiledPrism, Belt) {
        let belt = Belt {
            normal: Vector3::new(0.0, 0.0, -1.0),
            running: Vector3::new(1.0, 0.0, 0.0),
            across: Vector3::new(0.0, -1.0, 0.0),
        };
        let pose = PrismPose {
            origin: belt.point(0.0, 0.0, 0.0),
            axes: [belt.running, belt.across, belt.normal],
        };
        (ProfiledPrism::new(0, pose, length, profile).0, belt)
    }

    /// A vertical ray (straight down the belt normal) meets the top at the profile's thickness.
    #[test]
    fn vertical_rays_meet_the_profile_exactly() {
        let profile = TreadProfile::passenger();
        let (p, belt) = prism(&profile, 400.0);
        for c in [-109.0, -97.0, -85.0, -77.0, -35.0, 0.0, 12.3, 70.0, 97.0] {
            let from = belt.point(0.0, c, 100.0);
            let (t, face, _) = p.intersect(&from, &(-belt.normal), 0.0).expect("hit");
            let h = 100.0 - t;
            assert!(
                (h - profile.thickness_at(c)).abs() < 1e-9,
                "{c}: {h} vs {}",
                profile.thickness_at(c)
            );
            assert_eq!(face, PrismFace::Top);
        }
        // Past the base edge and past the ends: nothing.
        let from = belt.point(0.0, 111.0, 100.0);
        assert!(p.intersect(&from, &(-belt.normal), 0.0).is_none());
    }

    /// The leading end is a ramp: at height h its face is h / tan α behind the base's end;
    /// the trailing end overhangs by as much.
    #[test]
    fn skived_ends_lean_back_by_the_cot_of_the_angle() {
        let profile = TreadProfile {
            crown_mm: 0.0,
            ..TreadProfile::passenger()
        };
        let (p, belt) = prism(&profile, 400.0);
        let cot = 1.0 / 25f64.to_radians().tan();
        // A horizontal ray along −length at height 8 on the centre line enters the leading face.
        let from = belt.point(400.0, 0.0, 8.0);
        let (t, face, _) = p.intersect(&from, &(-belt.running), 0.0).expect("hit");
        assert_eq!(face, PrismFace::Side);
        assert!((400.0 - t - (200.0 - 8.0 * cot)).abs() < 1e-9);
        let from = belt.point(-400.0, 0.0, 8.0);
        let (t, _, _) = p.intersect(&from, &belt.running, 0.0).expect("hit");
        assert!((t - 400.0 - (-200.0 - 8.0 * cot)).abs() < 1e-9);
        assert!((profile.volume_mm3(400.0) - 400.0 * profile.area_mm2()).abs() < 1e-6);
    }

    #[test]
    fn area_and_volume_follow_the_geometry() {
        let profile = TreadProfile::passenger();
        // Trapezoids: 2×(25×3 + 15×9.75) + 140×16, crown ⅔ × 0.8 × 140.
        let expected = 2.0 * (25.0 * 3.0 + 15.0 * 9.75) + 140.0 * 16.0 + 2.0 / 3.0 * 0.8 * 140.0;
        assert!((profile.area_mm2() - expected).abs() < 1e-9);
        assert!((profile.thickness_at(0.0) - 16.8).abs() < 1e-12);
        let steep = TreadProfile {
            skive_deg: [90.0, 25.0],
            ..profile.clone()
        };
        // A square leading end and a trailing overhang: the piece gains ∫t²/2 × cot 25°.
        assert!(steep.volume_mm3(400.0) > profile.volume_mm3(400.0));
        assert!(profile.validate().is_ok());
        let bad = TreadProfile {
            points_mm: vec![[0.0, 1.0], [-1.0, 2.0]],
            ..profile
        };
        assert_eq!(bad.validate().map_err(|e| e.field), Err("tread.points_mm"));
    }
}
