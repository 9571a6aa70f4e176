//! The cross-section over the middle of the piece's length (the cap's extent less the end
//! margin at each end, so the skived ends stay out):
//! - per bin across, the clipped mean of the heights ([`super::clipped_mean`]);
//! - the coarse base: the bins from the cap outward whose mean stands above the detection
//!   level; the belt's own level and RMS in bands 8–30 mm beyond it on each side, removed
//!   from every height as a line across the piece (the plane fitted to the whole belt need
//!   not be exact under the piece);
//! - each base edge: the pixels above half the edge height counted across the edge, divided
//!   by their density just inside ([`Sorted::edge`]). With pixel centres spread across the
//!   edge (a piece turned a little, a camera tilted a little) the count is the edge's position
//!   without the half-pixel step a per-row threshold gives; it integrates along the piece;
//! - the cap: the plateau (bins within 3 % of the span from wing to top) fitted by a
//!   parabola, each shoulder (25–75 % of the span) by a line, the cap's edges where they meet;
//! - the stations (clipped means in a window), the area and ∫t² (bins, edge height at the
//!   partial bins), the largest thickness (5-bin means) and the RMS against the nominal.

use super::axes::{PieceAxes, Sample};
use super::{
    NominalProfile, ProfileError, ProfileParams, Sorted, StationValue, clipped_mean, fit_line,
};

/// A bin's mean must stand this far above the belt to count as the piece, mm.
const DETECT_MM: f64 = 0.8;
/// Belt bands beside the coarse edges, from and to, mm.
const BELT_BAND_MM: [f64; 2] = [8.0, 30.0];
/// Bins each side of the coarse edge the share is summed over.
const EDGE_WINDOW_BINS: [usize; 2] = [4, 6];

/// The cross-section as measured.
#[derive(Debug, Clone)]
pub(super) struct CrossSection {
    /// Across coordinate of the base's centre line in the cap's frame, mm.
    pub centre_mm: f64,
    /// The along range the section used, mm.
    pub along_mm: [f64; 2],
    pub base_width_mm: f64,
    pub cap_width_mm: f64,
    pub area_mm2: f64,
    pub max_thickness_mm: f64,
    pub stations: Vec<StationValue>,
    pub rms_to_nominal_mm: Option<f64>,
    /// The belt's level beside the piece (mean of both sides) and its RMS, mm.
    pub belt_level_mm: f64,
    pub belt_rms_mm: f64,
    /// Belt level at the left and right edge, mm (a line across between them).
    belt_sides_mm: [f64; 2],
    /// The base edges in the cap's frame, mm.
    edges_mm: [f64; 2],
    /// Edge heights, [left, right], mm.
    edge_heights_mm: [f64; 2],
    /// Bins: left boundary of the first bin, width, thickness (NaN without samples).
    first_mm: f64,
    bin_mm: f64,
    thickness: Vec<f64>,
}

/// The last bin from `centre` in direction `step` whose mean stands above the detection level
/// (up to two bins below it are crossed: a mixed or empty bin does not end the piece).
fn coarse_edge(raw: &[f64], centre: usize, step: isize) -> Option<usize> {
    let mut j = centre as isize;
    let mut last = None;
    let mut misses = 0;
    while j >= 0 && (j as usize) < raw.len() {
        if raw[j as usize] > DETECT_MM {
            last = Some(j as usize);
            misses = 0;
        } else {
            misses += 1;
            if misses > 2 {
                break;
            }
        }
        j += step;
    }
    last
}

impl CrossSection {
    /// The cross-section of the piece `axes` found, with the stations of `nominal`.
    pub fn measure(
        samples: &[Sample],
        axes: &PieceAxes,
        nominal: &NominalProfile,
        params: &ProfileParams,
    ) -> Result<Self, ProfileError> {
        let [cap_s0, cap_s1] = axes.cap_along;
        let margin = params.end_margin_mm;
        let along_mm = if cap_s1 - cap_s0 > 2.0 * margin + 40.0 {
            [cap_s0 + margin, cap_s1 - margin]
        } else {
            let third = (cap_s1 - cap_s0) / 3.0;
            [cap_s0 + third, cap_s1 - third]
        };
        let central = Sorted::new(
            samples
                .iter()
                .filter(|p| (along_mm[0]..=along_mm[1]).contains(&p.s))
                .map(|p| (p.c, p.h))
                .collect(),
        );
        let bin = params.bin_mm;
        let first = axes.cap_across[0] - 100.0;
        let count = ((axes.cap_across[1] + 100.0 - first) / bin).ceil() as usize;
        let raw: Vec<f64> = (0..count)
            .map(|j| {
                let a = first + j as f64 * bin;
                let mut v = central.heights(a, a + bin);
                clipped_mean(&mut v, 1.0).map_or(f64::NAN, |m| m.0)
            })
            .collect();
        let centre_bin = ((-first / bin).floor()).clamp(0.0, count as f64 - 1.0) as usize;
        let j_left = coarse_edge(&raw, centre_bin, -1).ok_or(ProfileError::EdgeNotFound)?;
        let j_right = coarse_edge(&raw, centre_bin, 1).ok_or(ProfileError::EdgeNotFound)?;
        let c_left = first + j_left as f64 * bin;
        let c_right = first + (j_right + 1) as f64 * bin;
        let reach = (EDGE_WINDOW_BINS[1] + 8) as f64 * bin;
        if j_right < j_left + 16
            || c_left - reach < first
            || c_right + reach > first + count as f64 * bin
        {
            return Err(ProfileError::EdgeNotFound);
        }
        // The belt beside each side.
        let mut belt_left = central.heights(c_left - BELT_BAND_MM[1], c_left - BELT_BAND_MM[0]);
        let mut belt_right = central.heights(c_right + BELT_BAND_MM[0], c_right + BELT_BAND_MM[1]);
        let level = |v: &mut Vec<f64>| clipped_mean(v, 1.0).map(|m| m.0);
        let (bl, br) = match (level(&mut belt_left), level(&mut belt_right)) {
            (Some(l), Some(r)) => (l, r),
            (Some(l), None) => (l, l),
            (None, Some(r)) => (r, r),
            (None, None) => (0.0, 0.0),
        };
        let belt_at = |c: f64| bl + (br - bl) * ((c - c_left) / (c_right - c_left)).clamp(0.0, 1.0);
        let rms = |v: &[f64], b: f64| -> (f64, usize) {
            let kept: Vec<f64> = v.iter().map(|h| h - b).filter(|d| d.abs() < 3.0).collect();
            (kept.iter().map(|d| d * d).sum::<f64>(), kept.len())
        };
        let (sl, nl) = rms(&belt_left, bl);
        let (sr, nr) = rms(&belt_right, br);
        // Edge heights 3–6 mm inside each coarse edge.
        let inside_mean = |from: f64, to: f64| -> Option<f64> {
            clipped_mean(&mut central.heights(from, to), 1.0).map(|m| m.0)
        };
        let e_left =
            inside_mean(c_left + 3.0, c_left + 6.0).ok_or(ProfileError::EdgeNotFound)? - bl;
        let e_right =
            inside_mean(c_right - 6.0, c_right - 3.0).ok_or(ProfileError::EdgeNotFound)? - br;
        if !(e_left > DETECT_MM && e_right > DETECT_MM) {
            return Err(ProfileError::EdgeNotFound);
        }
        let window = EDGE_WINDOW_BINS.map(|n| n as f64 * bin);
        let edge_left = central
            .edge(c_left, -1.0, bl + e_left / 2.0, window, BELT_BAND_MM)
            .ok_or(ProfileError::EdgeNotFound)?;
        let edge_right = central
            .edge(c_right, 1.0, br + e_right / 2.0, window, BELT_BAND_MM)
            .ok_or(ProfileError::EdgeNotFound)?;
        let mut section = Self {
            centre_mm: (edge_left + edge_right) / 2.0,
            along_mm,
            base_width_mm: edge_right - edge_left,
            cap_width_mm: f64::NAN,
            area_mm2: 0.0,
            max_thickness_mm: f64::NAN,
            stations: Vec::new(),
            rms_to_nominal_mm: None,
            belt_level_mm: (bl + br) / 2.0,
            belt_rms_mm: ((sl + sr) / (nl + nr).max(1) as f64).sqrt(),
            belt_sides_mm: [bl, br],
            edges_mm: [edge_left, edge_right],
            edge_heights_mm: [e_left, e_right],
            first_mm: first,
            bin_mm: bin,
            thickness: raw
                .iter()
                .enumerate()
                .map(|(j, t)| t - belt_at(first + (j as f64 + 0.5) * bin))
                .collect(),
        };
        section.area_mm2 = section.integral(|t| t);
        section.max_thickness_mm = section.max_thickness();
        section.cap_width_mm = section.cap_width().ok_or(ProfileError::EdgeNotFound)?;
        section.stations = section.stations(&central, nominal, params);
        if section.stations.iter().any(|s| s.samples == 0) {
            return Err(ProfileError::EdgeNotFound);
        }
        section.rms_to_nominal_mm = section.rms_to(nominal);
        Ok(section)
    }

    /// The thickness at the nominal's stations: clipped means in a window, inside the base.
    fn stations(
        &self,
        central: &Sorted,
        nominal: &NominalProfile,
        params: &ProfileParams,
    ) -> Vec<StationValue> {
        let [left, right] = self.edges_mm;
        nominal
            .stations_mm
            .iter()
            .map(|&offset| {
                let at = self.centre_mm + offset;
                let (lo, hi) = (
                    (at - params.station_half_mm).max(left + 1.0),
                    (at + params.station_half_mm).min(right - 1.0),
                );
                let mut v: Vec<f64> = if lo < hi {
                    central
                        .slice(lo, hi)
                        .iter()
                        .map(|p| p.1 - self.belt_at(p.0))
                        .collect()
                } else {
                    Vec::new()
                };
                let (t, n) = clipped_mean(&mut v, 1.0).unwrap_or((f64::NAN, 0));
                StationValue {
                    offset_mm: offset,
                    thickness_mm: t,
                    deviation_mm: nominal.thickness_at(offset).map(|nom| t - nom),
                    samples: n,
                }
            })
            .collect()
    }

    /// Bin `j`'s centre across, cap frame, mm.
    fn bin_centre(&self, j: usize) -> f64 {
        self.first_mm + (j as f64 + 0.5) * self.bin_mm
    }

    /// The bins wholly inside the base, with their centres.
    fn inside(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        let [l, r] = self.edges_mm;
        let half = self.bin_mm / 2.0;
        self.thickness
            .iter()
            .enumerate()
            .map(|(j, &t)| (self.bin_centre(j), t))
            .filter(move |&(c, t)| c - half >= l && c + half <= r && t.is_finite())
    }

    /// ∫ g(thickness) across the base: whole bins, and the partial bins at the edges at the
    /// edge's height.
    fn integral(&self, g: impl Fn(f64) -> f64) -> f64 {
        let [l, r] = self.edges_mm;
        let mut sum = 0.0;
        for (j, &t) in self.thickness.iter().enumerate() {
            let a = self.first_mm + j as f64 * self.bin_mm;
            let overlap = ((a + self.bin_mm).min(r) - a.max(l)).max(0.0);
            if overlap <= 0.0 {
                continue;
            }
            let value = if overlap < self.bin_mm - 1e-9 || !t.is_finite() {
                let c = a + self.bin_mm / 2.0;
                if c - l < r - c {
                    self.edge_heights_mm[0]
                } else {
                    self.edge_heights_mm[1]
                }
            } else {
                t
            };
            sum += overlap * g(value);
        }
        sum
    }

    /// ∫ t² across the base, mm³ per mm of length.
    pub fn thickness_sq_integral(&self) -> f64 {
        self.integral(|t| t * t)
    }

    fn max_thickness(&self) -> f64 {
        let inside: Vec<f64> = self.inside().map(|p| p.1).collect();
        inside
            .windows(5)
            .map(|w| w.iter().sum::<f64>() / 5.0)
            .fold(f64::NAN, f64::max)
    }

    /// The cap's width: plateau parabola met by each shoulder's line.
    fn cap_width(&self) -> Option<f64> {
        let bins: Vec<(f64, f64)> = self.inside().collect();
        let top = self.max_thickness_mm;
        let [l, r] = self.edges_mm;
        let low = |from: f64, to: f64| {
            let v: Vec<f64> = bins
                .iter()
                .filter(|p| (from..=to).contains(&p.0))
                .map(|p| p.1)
                .collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        let wing_left = low(l + 3.0, l + 10.0)?;
        let wing_right = low(r - 10.0, r - 3.0)?;
        let wing = wing_left.max(wing_right);
        let span = top - wing;
        if span < 1.0 {
            return None;
        }
        let plateau: Vec<(f64, f64)> = bins
            .iter()
            .copied()
            .filter(|p| p.1 >= top - 0.03 * span - 0.15)
            .collect();
        let quad = fit_parabola(&plateau)?;
        let mut kinks = [f64::NAN; 2];
        for (side, wing_level) in [(0usize, wing_left), (1, wing_right)] {
            let span = top - wing_level;
            let (lo, hi) = (wing_level + 0.25 * span, wing_level + 0.75 * span);
            let centre = (l + r) / 2.0;
            let shoulder: Vec<[f64; 2]> = bins
                .iter()
                .filter(|p| {
                    if side == 0 {
                        p.0 < centre
                    } else {
                        p.0 > centre
                    }
                })
                .filter(|p| (lo..=hi).contains(&p.1))
                .map(|p| [p.0, p.1])
                .collect();
            let (a, b) = fit_line(&shoulder)?;
            // a + b c = q0 + q1 c + q2 c²: the root nearest the shoulder.
            let near = shoulder.iter().map(|p| p[0]).sum::<f64>() / shoulder.len() as f64;
            let (q0, q1, q2) = quad;
            let (ca, cb, cc) = (q2, q1 - b, q0 - a);
            let root = if ca.abs() < 1e-12 {
                (cb.abs() > 1e-12).then(|| -cc / cb)?
            } else {
                let disc = cb * cb - 4.0 * ca * cc;
                if disc < 0.0 {
                    return None;
                }
                let s = disc.sqrt();
                let (r0, r1) = ((-cb - s) / (2.0 * ca), (-cb + s) / (2.0 * ca));
                if (r0 - near).abs() < (r1 - near).abs() {
                    r0
                } else {
                    r1
                }
            };
            kinks[side] = root;
        }
        let width = kinks[1] - kinks[0];
        (width.is_finite() && width > 0.0).then_some(width)
    }

    fn rms_to(&self, nominal: &NominalProfile) -> Option<f64> {
        let (sum, n) = self
            .inside()
            .filter_map(|(c, t)| nominal.thickness_at(c - self.centre_mm).map(|nom| t - nom))
            .fold((0.0, 0usize), |(s, n), d| (s + d * d, n + 1));
        (n > 0).then(|| (sum / n as f64).sqrt())
    }

    /// The measured profile, (offset from the centre line, thickness), per whole bin.
    pub fn profile_mm(&self) -> Vec<[f64; 2]> {
        self.inside()
            .map(|(c, t)| [c - self.centre_mm, t])
            .collect()
    }

    /// The belt's level at across `c` (cap frame), mm.
    pub fn belt_at(&self, c: f64) -> f64 {
        let [l, r] = self.edges_mm;
        let [bl, br] = self.belt_sides_mm;
        bl + (br - bl) * ((c - l) / (r - l)).clamp(0.0, 1.0)
    }
}

/// Least-squares parabola y = q0 + q1 x + q2 x² (x centred for conditioning).
fn fit_parabola(points: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut v = nalgebra::Vector3::<f64>::zeros();
    for &(x, y) in points {
        let u = x - mx;
        let row = nalgebra::Vector3::new(1.0, u, u * u);
        m += row * row.transpose();
        v += row * y;
    }
    let q = m.lu().solve(&v)?;
    // Back from u = x − mx to x.
    let (a, b, c) = (q[0], q[1], q[2]);
    Some((a - b * mx + c * mx * mx, b - 2.0 * c * mx, c))
}
