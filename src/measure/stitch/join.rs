//! One measurement of a piece longer than the view from its frames: the leading end seen in
//! some, the trailing end in later ones, joined by the belt's travel between them. Each end is
//! fused over the frames that see it, in belt-fixed coordinates (its position less the travel
//! at its frame); the length is their distance along the piece's own axis (its turn from the
//! sides). With an encoder's travel (`belt_mm`) the ends' own motion checks it: an encoder
//! that slips or is miswired moves otherwise than the ends it should carry, and is then not
//! trusted. Without one the travel is estimated from the ends' own motion, the speed assumed
//! to change steadily in between, and the result says so with its larger uncertainty. Width
//! and thickness are fused over every frame, with their least and greatest along the piece.

use super::CentredSums;
use super::ends::{EndLine, RegionEnds};

/// What one frame showed of a cut piece.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EndSighting {
    /// Capture time, µs.
    pub timestamp_us: u64,
    /// The belt's travel at capture time, mm (an encoder's); `None`: no encoder.
    pub belt_mm: Option<f64>,
    /// The ends, sides and thickness the frame showed.
    pub ends: RegionEnds,
}

/// A long piece measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stitched {
    /// Length along the piece's axis, mm.
    pub length_mm: f64,
    /// Width, the median over the frames that saw both sides, mm.
    pub width_mm: f64,
    /// Thickness, the median over the frames, mm.
    pub thickness_mm: f64,
    /// Least and greatest width a frame saw along the piece, mm.
    pub width_range_mm: [f64; 2],
    /// Least and greatest thickness a frame saw along the piece, mm.
    pub thickness_range_mm: [f64; 2],
    /// The travel between the ends was estimated from their motion (no encoder, or one not
    /// trusted).
    pub travel_estimated: bool,
    /// An encoder's travel was there but disagreed with the ends' motion (slip, miswiring).
    pub encoder_suspect: bool,
    /// The length's uncertainty, mm (about two standard deviations; with estimated travel,
    /// plus the speed's possible change between the ends).
    pub uncertainty_mm: f64,
    /// Frames the leading and the trailing end were seen in.
    pub end_frames: [usize; 2],
    /// Belt travel from the last sighting of the leading end to the first of the trailing one,
    /// mm.
    pub travel_mm: f64,
}

/// Why a cut piece could not be measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum JoinError {
    /// The leading end was never seen (the piece was already in view, or it came in askew).
    #[error("the leading end was never seen")]
    NoLead,
    /// The trailing end was never seen.
    #[error("the trailing end was never seen")]
    NoTrail,
    /// No frame saw both sides, or the top.
    #[error("no frame saw both sides and the top")]
    NoSides,
    /// Without travel the ends' speed needs a few sightings of each over some time.
    #[error("too few sightings of an end to estimate the belt's speed")]
    TooFewForSpeed,
}

/// Largest share by which an encoder's travel may differ from the ends' motion before it is
/// not trusted: 3 %, well above a rippling belt's effect on the fit (the ends are carried by
/// the travel exactly) and well below a slipping drive's or a wrong scale's.
pub const SLIP_SHARE: f64 = 0.03;
/// Sightings of an end the speed (or the encoder's check) needs.
pub const MIN_SPEED_SIGHTINGS: usize = 3;
/// The speed's change between the ends that an estimated travel allows for beyond what the
/// ends' own motion shows, as a share of the travel: 5 %, the steadiness issue 29 specifies
/// for the belt (a ripple of ±5 % over seconds can hide wholly between the ends' sightings).
pub const UNSEEN_SPEED_SHARE: f64 = 0.05;

/// An end's sightings: time from the first sighting of the piece, s; travel, mm; the line.
type Seen = (f64, Option<f64>, EndLine);

/// Joins a cut piece's sightings, in frame order, into one measurement.
pub fn join(sightings: &[EndSighting]) -> Result<Stitched, JoinError> {
    let t0 = sightings.first().ok_or(JoinError::NoLead)?.timestamp_us;
    let time = |s: &EndSighting| (s.timestamp_us - t0) as f64 / 1e6;
    let leads: Vec<Seen> = sightings
        .iter()
        .filter_map(|s| s.ends.lead.map(|l| (time(s), s.belt_mm, l)))
        .collect();
    let trails: Vec<Seen> = sightings
        .iter()
        .filter_map(|s| s.ends.trail.map(|l| (time(s), s.belt_mm, l)))
        .collect();
    if leads.is_empty() {
        return Err(JoinError::NoLead);
    }
    if trails.is_empty() {
        return Err(JoinError::NoTrail);
    }
    let widths: Vec<f64> = sightings
        .iter()
        .filter_map(|s| s.ends.sides.map(|d| d.width_mm))
        .collect();
    let thicknesses: Vec<f64> = sightings
        .iter()
        .filter_map(|s| s.ends.thickness_mm)
        .collect();
    if widths.is_empty() || thicknesses.is_empty() {
        return Err(JoinError::NoSides);
    }
    // The piece's turn: tan from the sides (long lines, many frames), else from the ends.
    let side_slopes: Vec<f64> = sightings
        .iter()
        .filter_map(|s| s.ends.sides.map(|d| d.slope))
        .collect();
    let turn = if side_slopes.len() >= MIN_SPEED_SIGHTINGS {
        median(side_slopes)
    } else {
        -median(leads.iter().chain(&trails).map(|s| s.2.slope).collect())
    };
    let with_travel = leads.iter().chain(&trails).all(|s| s.1.is_some());
    let encoder_suspect = with_travel && (!encoder_carries(&leads) || !encoder_carries(&trails));
    let (along, travel_mm, uncertainty, estimated) = if with_travel && !encoder_suspect {
        let (along, travel, u) = by_travel(&leads, &trails);
        (along, travel, u, false)
    } else {
        let (along, travel, u) = estimated(&leads, &trails)?;
        (along, travel, u, true)
    };
    let axis = turn.hypot(1.0);
    let range = |v: &[f64]| {
        [
            v.iter().copied().fold(f64::INFINITY, f64::min),
            v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        ]
    };
    Ok(Stitched {
        length_mm: along / axis,
        width_mm: median(widths.clone()),
        thickness_mm: median(thicknesses.clone()),
        width_range_mm: range(&widths),
        thickness_range_mm: range(&thicknesses),
        travel_estimated: estimated,
        encoder_suspect,
        uncertainty_mm: uncertainty / axis,
        end_frames: [leads.len(), trails.len()],
        travel_mm,
    })
}

/// Whether the encoder's travel carries the end as the end moves: the slope of its position
/// over the travel is 1 within [`SLIP_SHARE`] (too few sightings, or too little travel, to
/// tell: trusted).
fn encoder_carries(seen: &[Seen]) -> bool {
    let points: Vec<(f64, f64)> = seen
        .iter()
        .filter_map(|(_, s, l)| s.map(|s| (s, l.at_mm)))
        .collect();
    let spread = points.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max)
        - points.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    if points.len() < MIN_SPEED_SIGHTINGS || spread < 20.0 {
        return true;
    }
    line(&points).is_none_or(|(_, slope, _)| (slope - 1.0).abs() <= SLIP_SHARE)
}

/// The length along the belt by the encoder's travel: each end's belt-fixed position fused
/// (median); the travel between the ends' sightings; the uncertainty, mm.
fn by_travel(leads: &[Seen], trails: &[Seen]) -> (f64, f64, f64) {
    let fixed = |seen: &[Seen]| -> Vec<f64> {
        seen.iter()
            .map(|(_, s, l)| l.at_mm - s.unwrap_or(0.0))
            .collect()
    };
    let (lead, trail) = (fixed(leads), fixed(trails));
    let error = |v: &[f64]| {
        let m = median(v.to_vec());
        1.4826 * median(v.iter().map(|x| (x - m).abs()).collect()) / (v.len() as f64).sqrt()
    };
    let travel = trails[0].1.unwrap_or(0.0) - leads[leads.len() - 1].1.unwrap_or(0.0);
    (
        median(lead.clone()) - median(trail.clone()),
        travel,
        2.0 * error(&lead).hypot(error(&trail)),
    )
}

/// The length along the belt with the travel estimated. Each end's own sightings give its
/// position, speed and acceleration at their mean time (a parabola over time); the speed in
/// between is taken as the cubic through both ends' speeds and accelerations, whose integral
/// is the travel between those times. The uncertainty is what the acceleration terms moved
/// the travel by (the model's own doubt), [`UNSEEN_SPEED_SHARE`] of the travel (a change
/// the ends never saw) and the fits' scatter.
fn estimated(leads: &[Seen], trails: &[Seen]) -> Result<(f64, f64, f64), JoinError> {
    let fit = |seen: &[Seen]| {
        let points: Vec<(f64, f64)> = seen.iter().map(|(t, _, l)| (*t, l.at_mm)).collect();
        (points.len() >= MIN_SPEED_SIGHTINGS)
            .then(|| parabola(&points))
            .flatten()
            .ok_or(JoinError::TooFewForSpeed)
    };
    let lead = fit(leads)?;
    let trail = fit(trails)?;
    let h = (trail.time - lead.time).max(0.0);
    let trapezoid = 0.5 * h * (lead.speed + trail.speed);
    let bend = h * h / 12.0 * (lead.acceleration - trail.acceleration);
    let travel = trapezoid + bend;
    let along = lead.at - trail.at + travel;
    let scatter = 2.0 * lead.error.hypot(trail.error);
    let uncertainty = bend.abs() + UNSEEN_SPEED_SHARE * travel.abs() + scatter;
    Ok((along, travel, uncertainty))
}

/// An end's motion over its sightings, at their mean time.
#[derive(Debug, Clone, Copy)]
struct Motion {
    /// The mean time, s.
    time: f64,
    /// Position then, mm.
    at: f64,
    /// Speed then, mm/s.
    speed: f64,
    /// Acceleration, mm/s².
    acceleration: f64,
    /// Standard error of `at`, mm.
    error: f64,
}

/// The parabola through `(t, position)` points by least squares, about their mean time.
fn parabola(points: &[(f64, f64)]) -> Option<Motion> {
    let n = points.len() as f64;
    let time = points.iter().map(|p| p.0).sum::<f64>() / n;
    let mut normal = nalgebra::Matrix3::<f64>::zeros();
    let mut rhs = nalgebra::Vector3::<f64>::zeros();
    for &(t, y) in points {
        let x = t - time;
        let basis = nalgebra::Vector3::new(1.0, x, x * x);
        normal += basis * basis.transpose();
        rhs += basis * y;
    }
    let c = normal.lu().solve(&rhs)?;
    let residual: f64 = points
        .iter()
        .map(|&(t, y)| {
            let x = t - time;
            (y - c[0] - c[1] * x - c[2] * x * x).powi(2)
        })
        .sum();
    let sd = if points.len() > 3 {
        (residual / (n - 3.0)).sqrt()
    } else {
        0.0
    };
    Some(Motion {
        time,
        at: c[0],
        speed: c[1],
        acceleration: 2.0 * c[2],
        error: sd / n.sqrt(),
    })
}

/// y = a + b·x by least squares: (a, b, the residuals' standard deviation).
fn line(points: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    let n = points.len() as f64;
    let CentredSums { mx, my, sxx, sxy } = CentredSums::of(points)?;
    if sxx <= 1e-12 {
        return None;
    }
    let b = sxy / sxx;
    let a = my - b * mx;
    let ss: f64 = points.iter().map(|(x, y)| (y - a - b * x).powi(2)).sum();
    let sd = if points.len() > 2 {
        (ss / (n - 2.0)).sqrt()
    } else {
        0.0
    };
    Some((a, b, sd))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::stitch::ends::SideLines;

    /// A 1500 × 220 × 12 mm piece turned by atan(0.02) on a belt whose travel at `t` s is
    /// `travel(t)`, seen at 30 fps through a view 700 mm long (−350…350 mm along); the
    /// encoder reads `encoder(t)` (`None`: none).
    fn sightings(
        travel: impl Fn(f64) -> f64,
        encoder: impl Fn(f64) -> Option<f64>,
    ) -> Vec<EndSighting> {
        let turn: f64 = 0.02;
        let along = 1500.0 * turn.hypot(1.0);
        let mut out = Vec::new();
        for k in 0..200 {
            let t = f64::from(k) / 30.0;
            let lead = -350.0 + travel(t);
            let trail = lead - along;
            let seen = |at: f64| {
                (-350.0..350.0).contains(&at).then_some(EndLine {
                    at_mm: at,
                    slope: -turn,
                    points: 50,
                })
            };
            if lead <= -350.0 || trail >= 350.0 {
                continue;
            }
            let (lead, trail) = (seen(lead), seen(trail));
            out.push(EndSighting {
                timestamp_us: (t * 1e6).round() as u64,
                belt_mm: encoder(t),
                ends: RegionEnds {
                    lead,
                    trail,
                    sides: Some(SideLines {
                        width_mm: 220.0 + 0.1 * f64::from(k % 3),
                        slope: turn,
                        points: 200,
                    }),
                    thickness_mm: Some(12.0),
                },
            });
        }
        out
    }

    fn rippling(t: f64) -> f64 {
        // 400 mm/s ±5 % over 4 s.
        400.0 * t
            + 400.0 * 0.05 * 4.0 / std::f64::consts::TAU
                * (1.0 - (std::f64::consts::TAU * t / 4.0).cos())
    }

    #[test]
    fn the_encoder_joins_the_ends_exactly() {
        let piece = join(&sightings(rippling, |t| Some(rippling(t) + 1234.0))).expect("joined");
        assert!((piece.length_mm - 1500.0).abs() < 1e-6, "{piece:?}");
        assert!(!piece.travel_estimated && !piece.encoder_suspect);
        assert_eq!(piece.width_range_mm, [220.0, 220.2]);
        assert!((piece.width_mm - 220.1).abs() < 1e-9);
    }

    #[test]
    fn without_an_encoder_the_travel_is_estimated_within_its_uncertainty() {
        let piece = join(&sightings(rippling, |_| None)).expect("joined");
        assert!(piece.travel_estimated && !piece.encoder_suspect);
        let error = (piece.length_mm - 1500.0).abs();
        assert!(error > 0.01, "a rippling belt is not steady: {piece:?}");
        assert!(error <= piece.uncertainty_mm, "{error} > {piece:?}");
        // A steady belt is estimated all but exactly.
        let steady = join(&sightings(|t| 400.0 * t, |_| None)).expect("joined");
        assert!((steady.length_mm - 1500.0).abs() < 1e-3, "{steady:?}");
    }

    #[test]
    fn a_slipping_encoder_is_flagged_and_not_trusted() {
        // The encoder counts 10 % short: the ends move faster than it says.
        let piece = join(&sightings(rippling, |t| Some(0.9 * rippling(t)))).expect("joined");
        assert!(piece.encoder_suspect && piece.travel_estimated, "{piece:?}");
        assert!((piece.length_mm - 1500.0).abs() <= piece.uncertainty_mm);
    }

    #[test]
    fn a_piece_without_its_trailing_end_is_refused() {
        let mut seen = sightings(rippling, |_| None);
        seen.iter_mut().for_each(|s| s.ends.trail = None);
        assert_eq!(join(&seen), Err(JoinError::NoTrail));
        assert_eq!(join(&[]), Err(JoinError::NoLead));
    }
}
