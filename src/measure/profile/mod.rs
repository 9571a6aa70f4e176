//! The profiled-piece stage: a tread as a height field on its own axes, its cross-section
//! profile, its skived ends, its volume. Pure, and run only for a recipe with a profile: the
//! slab's length/width/thickness path does not call it.
//!
//! One algorithm per file, in the order [`measure_profile`] runs them:
//! 1. [`heights`]: every depth pixel as a point in belt coordinates with its height above the
//!    belt (depth correction applied).
//! 2. [`axes`]: the cap (the pixels well above the belt, the largest 8-connected region) and
//!    the piece's axes from it: along from its principal axis, signed by the running
//!    direction; across from its centre (re-centred on the base's centre line later).
//! 3. [`section`]: the cross-section over the middle of the piece's length (the skived ends
//!    excluded): the belt's own level and noise beside the piece, per-millimetre clipped
//!    means of the thickness, the base edges from the share of pixels above half the edge
//!    height integrated across each edge, the cap from the plateau and shoulder fits, the
//!    stations, the area and the residual against the nominal profile.
//! 4. [`ends`]: the side view along the centre band: a ramp end's angle and foot fitted to
//!    the slope it shows the camera (measured); a step end's top edge located as the base
//!    edges are (measured), its foot and angle inferred (see [`ends`]); the base length.

mod axes;
mod ends;
mod heights;
mod section;

use serde::Serialize;

use super::deproject::RayTable;
use crate::frame::DepthFrame;

/// The nominal profile a recipe gives, as the stage needs it.
#[derive(Debug, Clone, PartialEq)]
pub struct NominalProfile {
    /// (offset from the centre line, nominal thickness) points, mm, offsets increasing.
    pub points_mm: Vec<[f64; 2]>,
    /// Extra thickness at the plateau's middle, parabolic over the plateau, mm.
    pub crown_mm: f64,
    /// Offsets at which the thickness is reported, mm.
    pub stations_mm: Vec<f64>,
}

impl NominalProfile {
    /// Nominal thickness at offset `c` from the centre line, mm; `None` outside the base.
    pub fn thickness_at(&self, c: f64) -> Option<f64> {
        let top = self
            .points_mm
            .iter()
            .map(|p| p[1])
            .fold(f64::NEG_INFINITY, f64::max);
        let first = self.points_mm.iter().position(|p| p[1] == top)?;
        let last = self.points_mm.iter().rposition(|p| p[1] == top)?;
        let (a, b) = (self.points_mm[first][0], self.points_mm[last][0]);
        for (k, pair) in self.points_mm.windows(2).enumerate() {
            let ([c0, t0], [c1, t1]) = (pair[0], pair[1]);
            if (c0..=c1).contains(&c) && c1 > c0 {
                let mut t = t0 + (t1 - t0) * (c - c0) / (c1 - c0);
                if k >= first && k < last && b > a {
                    let u = (c - (a + b) / 2.0) / ((b - a) / 2.0);
                    t += self.crown_mm * (1.0 - u * u);
                }
                return Some(t);
            }
        }
        None
    }
}

/// How the stage measures; the defaults are what the accuracy tables were made with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileParams {
    /// Pixels this far above the belt are the cap that seeds the piece, mm.
    pub seed_height_mm: f64,
    /// Bin width across and along, mm.
    pub bin_mm: f64,
    /// The cross-section uses the piece's length less this much at each end of the cap, mm
    /// (more than a 20° skive's run on a 22 mm cap).
    pub end_margin_mm: f64,
    /// Half-width of the window a station's thickness is averaged over, mm.
    pub station_half_mm: f64,
    /// Smallest cap region, pixels.
    pub min_cap_pixels: usize,
    /// An end that falls more steeply than this is a step (an overhang's or a square cut's
    /// top edge), degrees. Treads are skived at 15–40°; a step seen through a block-matching
    /// sensor's window (9 px, about 11 mm at 700 mm) falls over that width and fits as a
    /// 45–60° ramp on a 12–18 mm cap.
    pub max_ramp_deg: f64,
}

impl Default for ProfileParams {
    fn default() -> Self {
        Self {
            seed_height_mm: 6.0,
            bin_mm: 1.0,
            end_margin_mm: 65.0,
            station_half_mm: 2.5,
            min_cap_pixels: 400,
            max_ramp_deg: 45.0,
        }
    }
}

/// What the stage is given of the frame besides its depth.
#[derive(Debug, Clone, Copy)]
pub struct ProfileInput<'a> {
    /// The frame.
    pub frame: &'a DepthFrame,
    /// Its pixels' rays.
    pub rays: &'a RayTable,
    /// The belt plane `[a, b, c, d]`, normal towards the camera (the pipeline's).
    pub belt_plane: [f64; 4],
    /// The belt's running direction in the image, `[dx, dy]`: the leading end is downstream.
    pub running: [f64; 2],
    /// Depth correction: true = (reported − offset) / scale.
    pub depth_scale: f64,
    /// Depth offset of the correction, mm.
    pub depth_offset_mm: f64,
}

/// Why the stage measured no profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ProfileError {
    /// The belt plane is degenerate or seen edge-on.
    #[error("no usable belt plane")]
    NoBelt,
    /// No region stands high enough above the belt to be a tread's cap.
    #[error("no piece: no region stands above the seed height")]
    NoPiece,
    /// The piece touches the image border.
    #[error("the piece is cut by the image border")]
    PieceCut,
    /// A base edge was not found.
    #[error("base edge not found")]
    EdgeNotFound,
    /// An end of the piece was not found.
    #[error("piece end not found")]
    EndNotFound,
}

impl ProfileError {
    /// The error's name in JSON and logs.
    pub fn name(self) -> &'static str {
        match self {
            Self::NoBelt => "no_belt",
            Self::NoPiece => "no_piece",
            Self::PieceCut => "piece_cut",
            Self::EdgeNotFound => "edge_not_found",
            Self::EndNotFound => "end_not_found",
        }
    }
}

/// The thickness at one station.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StationValue {
    /// Offset from the measured centre line, mm.
    pub offset_mm: f64,
    /// Measured thickness, mm.
    pub thickness_mm: f64,
    /// Measured − nominal, mm (`None` without a nominal thickness there).
    pub deviation_mm: Option<f64>,
    /// Pixels averaged.
    pub samples: usize,
}

/// One end of the piece.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EndValue {
    /// Angle of the end face from the belt, degrees (90: square).
    pub angle_deg: f64,
    /// The camera saw the face (a ramp) and the angle was fitted to it; false: the end shows
    /// only its top edge (an overhang or a square cut) and the angle is inferred.
    pub angle_measured: bool,
    /// The end is a ramp (its face seen from above).
    pub ramp: bool,
    /// Along-piece coordinate of the end's foot on the belt, mm (piece frame, not yet from the
    /// leading edge).
    pub foot_mm: f64,
    /// Along-piece coordinate of the top edge, mm.
    pub top_mm: f64,
}

/// The profiled piece as measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProfileMeasurement {
    /// Width at belt level, wings included, mm.
    pub base_width_mm: f64,
    /// Width of the cap (plateau between the shoulders' kinks), mm.
    pub cap_width_mm: f64,
    /// Cross-section area, mm².
    pub area_mm2: f64,
    /// Largest thickness of the cross-section, mm.
    pub max_thickness_mm: f64,
    /// Thickness at the nominal's stations.
    pub stations: Vec<StationValue>,
    /// RMS of the measured profile against the nominal over the base, mm.
    pub rms_to_nominal_mm: Option<f64>,
    /// The measured thickness profile: (offset from the centre line, thickness) per bin, mm.
    pub profile_mm: Vec<[f64; 2]>,
    /// The ends, [leading, trailing].
    pub ends: [EndValue; 2],
    /// Length at the base along the centre line, mm.
    pub length_base_mm: f64,
    /// Volume, cm³.
    pub volume_cm3: f64,
    /// Height of the belt beside the piece above the pipeline's belt plane, mm (the local
    /// correction applied), and the RMS of the belt's pixels there, mm.
    pub belt_local_mm: [f64; 2],
    /// Turn of the piece's axis from the running direction, degrees.
    pub yaw_deg: f64,
    /// Belt coordinates (along the running direction, across) of the leading end's foot on
    /// the centre line, mm: the origin of the along-piece coordinate.
    pub leading_foot_mm: [f64; 2],
    /// Belt coordinates of the trailing end's foot on the centre line, mm.
    pub trailing_foot_mm: [f64; 2],
}

impl ProfileMeasurement {
    /// The end angles, [leading, trailing], degrees.
    pub fn skive_deg(&self) -> [f64; 2] {
        [self.ends[0].angle_deg, self.ends[1].angle_deg]
    }
}

/// Measures the profiled piece of one frame against `nominal` (whose stations it reports).
pub fn measure_profile(
    input: &ProfileInput<'_>,
    nominal: &NominalProfile,
    params: &ProfileParams,
) -> Result<ProfileMeasurement, ProfileError> {
    let field = heights::HeightField::new(input)?;
    let axes = axes::PieceAxes::find(&field, params)?;
    let samples = axes.samples(&field);
    let section = section::CrossSection::measure(&samples, &axes, nominal, params)?;
    let ends = ends::Ends::measure(&samples, &section, params)?;
    let volume_mm3 = ends.volume_mm3(section.area_mm2, section.thickness_sq_integral());
    Ok(ProfileMeasurement {
        base_width_mm: section.base_width_mm,
        cap_width_mm: section.cap_width_mm,
        area_mm2: section.area_mm2,
        max_thickness_mm: section.max_thickness_mm,
        stations: section.stations.clone(),
        rms_to_nominal_mm: section.rms_to_nominal_mm,
        profile_mm: section.profile_mm(),
        ends: ends.ends,
        length_base_mm: ends.length_base_mm(),
        volume_cm3: volume_mm3 / 1000.0,
        belt_local_mm: [section.belt_level_mm, section.belt_rms_mm],
        yaw_deg: axes.yaw_deg(),
        leading_foot_mm: axes.to_belt(ends.ends[0].foot_mm, section.centre_mm),
        trailing_foot_mm: axes.to_belt(ends.ends[1].foot_mm, section.centre_mm),
    })
}

/// Samples (position, height) sorted by position: the cross-section's across, the side
/// view's along.
pub(crate) struct Sorted(pub(crate) Vec<(f64, f64)>);

impl Sorted {
    /// Sorts `samples` by position.
    pub(crate) fn new(mut samples: Vec<(f64, f64)>) -> Self {
        samples.sort_by(|a, b| a.0.total_cmp(&b.0));
        Self(samples)
    }

    /// The samples with position in [lo, hi) (the bounds in either order).
    pub(crate) fn slice(&self, lo: f64, hi: f64) -> &[(f64, f64)] {
        let (lo, hi) = (lo.min(hi), lo.max(hi));
        let start = self.0.partition_point(|p| p.0 < lo);
        let end = self.0.partition_point(|p| p.0 < hi);
        &self.0[start..end.max(start)]
    }

    /// Their heights.
    pub(crate) fn heights(&self, lo: f64, hi: f64) -> Vec<f64> {
        self.slice(lo, hi).iter().map(|p| p.1).collect()
    }

    /// How many there are, and how many stand above `threshold`.
    fn counts(&self, lo: f64, hi: f64, threshold: f64) -> (usize, usize) {
        let slice = self.slice(lo, hi);
        (
            slice.len(),
            slice.iter().filter(|p| p.1 > threshold).count(),
        )
    }

    /// The edge near `coarse` facing `outward` (±1) where the heights fall through
    /// `threshold`, by counting: the samples above it in a window across the edge, divided by
    /// their density just inside (what a millimetre of the piece holds), less the belt's own
    /// samples above it (their density beyond). Counting is not fooled by the belt an edge
    /// hides from the camera or the projector shades (those hold no samples at all), as a share
    /// of each bin would be; it integrates along the piece.
    pub(crate) fn edge(
        &self,
        coarse: f64,
        outward: f64,
        threshold: f64,
        window: [f64; 2],
        belt_band: [f64; 2],
    ) -> Option<f64> {
        let inner = coarse - outward * window[0];
        let (n_in, above_in) = self.counts(inner - outward * window[0], inner, threshold);
        let (n_belt, above_belt) = self.counts(
            coarse + outward * belt_band[0],
            coarse + outward * belt_band[1],
            threshold,
        );
        let density = above_in as f64 / window[0];
        let false_density = if n_belt > 0 {
            above_belt as f64 / (belt_band[1] - belt_band[0])
        } else {
            0.0
        };
        if n_in == 0 || density <= 2.0 * false_density {
            return None;
        }
        let span = window[0] + window[1];
        let (_, above) = self.counts(inner, inner + outward * span, threshold);
        let run = (above as f64 - false_density * span) / (density - false_density);
        Some(inner + outward * run.clamp(0.0, span))
    }
}

/// A clipped mean: the mean of the values within max(3 × 1.4826 × MAD, `floor`) of their
/// median, and how many those are. A median alone would keep a depth sensor's quantisation
/// steps; the clipped mean keeps the dithering that averages them out and drops the flying
/// pixels and the other surface's samples the median rejects.
pub(crate) fn clipped_mean(values: &mut [f64], floor: f64) -> Option<(f64, usize)> {
    if values.is_empty() {
        return None;
    }
    let mid = values.len() / 2;
    values.select_nth_unstable_by(mid, f64::total_cmp);
    let median = values[mid];
    let mut dev: Vec<f64> = values.iter().map(|v| (v - median).abs()).collect();
    dev.select_nth_unstable_by(mid, f64::total_cmp);
    let limit = (3.0 * 1.4826 * dev[mid]).max(floor);
    let (sum, n) = values
        .iter()
        .filter(|v| (*v - median).abs() <= limit)
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| (sum / n as f64, n))
}

/// Least-squares line y = a + b·x; `None` with fewer than two distinct x.
pub(crate) fn fit_line(points: &[[f64; 2]]) -> Option<(f64, f64)> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return None;
    }
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(x, y), p| (x + p[0] / n, y + p[1] / n));
    let (sxx, sxy) = points.iter().fold((0.0, 0.0), |(a, b), p| {
        (a + (p[0] - mx).powi(2), b + (p[0] - mx) * (p[1] - my))
    });
    (sxx > 1e-12).then(|| {
        let b = sxy / sxx;
        (my - b * mx, b)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipped_mean_drops_outliers_and_keeps_dither() {
        let mut v = vec![1.0, 2.0, 1.0, 2.0, 1.0, 2.0, 50.0];
        let (m, n) = clipped_mean(&mut v, 1.0).expect("values");
        assert_eq!(n, 6);
        assert!((m - 1.5).abs() < 1e-12);
        assert!(clipped_mean(&mut [], 1.0).is_none());
    }

    #[test]
    fn a_line_is_fitted_exactly() {
        let (a, b) = fit_line(&[[0.0, 1.0], [1.0, 3.0], [2.0, 5.0]]).expect("line");
        assert!((a - 1.0).abs() < 1e-12 && (b - 2.0).abs() < 1e-12);
        assert!(fit_line(&[[1.0, 1.0], [1.0, 2.0]]).is_none());
    }

    #[test]
    fn the_nominal_has_its_crown_over_the_plateau() {
        let nominal = NominalProfile {
            points_mm: vec![[-10.0, 1.0], [-5.0, 4.0], [5.0, 4.0], [10.0, 1.0]],
            crown_mm: 0.5,
            stations_mm: vec![],
        };
        assert_eq!(nominal.thickness_at(0.0), Some(4.5));
        assert_eq!(nominal.thickness_at(-5.0), Some(4.0));
        assert_eq!(nominal.thickness_at(-7.5), Some(2.5));
        assert_eq!(nominal.thickness_at(11.0), None);
    }
}
