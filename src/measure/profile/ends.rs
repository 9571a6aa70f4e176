//! The ends in side view, along the centre band (the middle half of the cap across): per bin
//! along, the clipped mean height. Walking out from the middle of the piece, an end either
//! falls gradually (a ramp: the face seen from above, between 20 % and 80 % of the thickness
//! over at least 4 mm) or in one step (an overhang's top edge, or a square cut).
//!
//! - A ramp (no steeper than [`ProfileParams::max_ramp_deg`]) is measured: a line fitted to its bins gives the angle from the belt and, where it
//!   meets the belt, the foot.
//! - A step's top edge is measured (the pixels above half the thickness counted across it,
//!   as the base edges are). Its face leans away from the camera and hides its foot
//!   and the belt under it, so its angle is inferred: the other end's measured ramp angle
//!   when there is one (one knife cut makes the trailing end of a piece and the leading end
//!   of the next, so the side view is a parallelogram), else 90° (a square cut). Its foot is
//!   then the top edge moved back by thickness / tan(angle).
//!
//! The base length is foot to foot at the centre line; the volume is area × base length plus
//! what unequal leans add (a slice at height h is longer by h × the difference of the leans).

use super::axes::Sample;
use super::section::CrossSection;
use super::{EndValue, ProfileError, ProfileParams, Sorted, clipped_mean, fit_line};

/// Fewest ramp bins (mm at 1 mm bins) for an end to count as a ramp.
const MIN_RAMP_BINS: usize = 4;

/// Both ends.
#[derive(Debug, Clone)]
pub(super) struct Ends {
    /// [leading, trailing].
    pub ends: [EndValue; 2],
}

/// What one end's walk found before the other end is known.
struct Found {
    ramp: Option<(f64, f64, f64)>,
    top: f64,
}

impl Ends {
    /// Both ends of the piece along the centre band of `section`.
    pub fn measure(
        samples: &[Sample],
        section: &CrossSection,
        params: &ProfileParams,
    ) -> Result<Self, ProfileError> {
        let half = (section.cap_width_mm / 4.0).max(5.0);
        let band = Sorted::new(
            samples
                .iter()
                .filter(|p| (p.c - section.centre_mm).abs() <= half)
                .map(|p| (p.s, p.h - section.belt_at(p.c)))
                .collect(),
        );
        let [s0, s1] = section.along_mm;
        let mut middle = band.heights(s0, s1);
        let (thickness, _) = clipped_mean(&mut middle, 1.0).ok_or(ProfileError::EndNotFound)?;
        let bin = params.bin_mm;
        let mean_at = |a: f64| -> f64 {
            clipped_mean(&mut band.heights(a, a + bin), 1.0).map_or(f64::NAN, |m| m.0)
        };
        let walk = |start: f64, outward: f64| -> Result<Found, ProfileError> {
            let mut ramp: Vec<[f64; 2]> = Vec::new();
            let mut step_at = None;
            let mut below = 0;
            let mut k = 0usize;
            while k < 400 {
                // Bin k outward: [a, a + outward·bin].
                let a = start + outward * k as f64 * bin;
                let h = mean_at(if outward > 0.0 { a } else { a - bin });
                let centre = a + outward * bin / 2.0;
                if h.is_finite() && h > 0.2 * thickness && h < 0.8 * thickness {
                    ramp.push([centre, h]);
                }
                if step_at.is_none() && (h.is_nan() || h < thickness / 2.0) {
                    step_at = Some(a);
                }
                if h.is_nan() || h <= 0.1 * thickness {
                    below += 1;
                    if below >= 3 {
                        break;
                    }
                } else {
                    below = 0;
                }
                k += 1;
            }
            let step = step_at.ok_or(ProfileError::EndNotFound)?;
            if ramp.len() >= MIN_RAMP_BINS {
                let (a, b) = fit_line(&ramp).ok_or(ProfileError::EndNotFound)?;
                let angle = b.abs().atan().to_degrees();
                if b * outward < 0.0 && angle <= params.max_ramp_deg {
                    return Ok(Found {
                        ramp: Some((angle, -a / b, (thickness - a) / b)),
                        top: (thickness - a) / b,
                    });
                }
            }
            // A step: its top edge counted as the base edges are.
            let top = band
                .edge(
                    step,
                    outward,
                    thickness / 2.0,
                    [4.0 * bin, 6.0 * bin],
                    [8.0 * bin, 30.0 * bin],
                )
                .ok_or(ProfileError::EndNotFound)?;
            Ok(Found { ramp: None, top })
        };
        let lead = walk(s1, 1.0)?;
        let trail = walk(s0, -1.0)?;
        let other_angle = |other: &Found| other.ramp.map(|r| r.0);
        let end = |found: &Found, other: &Found, outward: f64| -> EndValue {
            match found.ramp {
                Some((angle, foot, top)) => EndValue {
                    angle_deg: angle,
                    angle_measured: true,
                    ramp: true,
                    foot_mm: foot,
                    top_mm: top,
                },
                None => {
                    let angle = other_angle(other).unwrap_or(90.0);
                    let run = thickness / angle.to_radians().tan();
                    EndValue {
                        angle_deg: angle,
                        angle_measured: false,
                        ramp: false,
                        foot_mm: found.top - outward * if angle < 90.0 { run } else { 0.0 },
                        top_mm: found.top,
                    }
                }
            }
        };
        Ok(Self {
            ends: [end(&lead, &trail, 1.0), end(&trail, &lead, -1.0)],
        })
    }

    /// Foot to foot at the centre line, mm.
    pub fn length_base_mm(&self) -> f64 {
        self.ends[0].foot_mm - self.ends[1].foot_mm
    }

    /// Volume, mm³, from the section's area and ∫t² and the ends' leans.
    pub fn volume_mm3(&self, area_mm2: f64, thickness_sq: f64) -> f64 {
        // Lean: how far each end face moves along +s per mm of height.
        let lean = |e: &EndValue, outward: f64| {
            if e.angle_deg >= 90.0 {
                return 0.0;
            }
            let cot = 1.0 / e.angle_deg.to_radians().tan();
            if e.ramp {
                -outward * cot
            } else {
                outward * cot
            }
        };
        let (lead, trail) = (lean(&self.ends[0], 1.0), lean(&self.ends[1], -1.0));
        self.length_base_mm() * area_mm2 + (lead - trail) * thickness_sq / 2.0
    }
}
