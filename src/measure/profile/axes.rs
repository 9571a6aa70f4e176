//! The piece's axes from its cap: the pixels standing more than the seed height above the
//! belt, the largest 8-connected region of them. Along is the cap's principal axis, signed so
//! that it runs with the belt (the leading end is +along); across is the belt normal × along.
//! The cap's centre is the provisional origin; the cross-section re-centres across on the
//! base's centre line.

use super::heights::HeightField;
use super::{ProfileError, ProfileParams};

/// How far beyond the cap the piece's pixels are looked for, across and along, mm (a base
/// wider than its cap by up to 2 × 100 mm; skive runs up to 100 mm).
const REACH_ACROSS_MM: f64 = 100.0;
const REACH_ALONG_MM: f64 = 100.0;

/// One pixel in piece coordinates.
#[derive(Debug, Clone, Copy)]
pub(super) struct Sample {
    /// Along the piece from the cap's centre, mm (+: downstream).
    pub s: f64,
    /// Across from the cap's centre, mm.
    pub c: f64,
    /// Height above the belt plane, mm.
    pub h: f64,
}

/// The piece's frame on the belt.
#[derive(Debug, Clone, Copy)]
pub(super) struct PieceAxes {
    /// The cap's centre, belt coordinates, mm.
    pub centre: [f64; 2],
    /// Unit along-piece direction in belt coordinates.
    pub along: [f64; 2],
    /// The cap's extent along, [min, max], piece coordinates, mm.
    pub cap_along: [f64; 2],
    /// The cap's extent across, [min, max], mm.
    pub cap_across: [f64; 2],
}

impl PieceAxes {
    /// The cap of `field` and the axes it gives; refuses a missing or cut piece.
    pub fn find(field: &HeightField, params: &ProfileParams) -> Result<Self, ProfileError> {
        let (w, h) = (field.width, field.height);
        let above: Vec<bool> = field
            .points
            .iter()
            .map(|p| p[2] > params.seed_height_mm)
            .collect();
        let mut label = vec![u32::MAX; w * h];
        let mut best: Vec<usize> = Vec::new();
        let mut stack = Vec::new();
        for start in 0..w * h {
            if !above[start] || label[start] != u32::MAX {
                continue;
            }
            let id = start as u32;
            let mut region = vec![start];
            label[start] = id;
            stack.push(start);
            while let Some(i) = stack.pop() {
                let (x, y) = ((i % w) as i64, (i / w) as i64);
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let (nx, ny) = (x + dx, y + dy);
                        if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                            continue;
                        }
                        let j = ny as usize * w + nx as usize;
                        if above[j] && label[j] == u32::MAX {
                            label[j] = id;
                            region.push(j);
                            stack.push(j);
                        }
                    }
                }
            }
            if region.len() > best.len() {
                best = region;
            }
        }
        if best.len() < params.min_cap_pixels {
            return Err(ProfileError::NoPiece);
        }
        if best
            .iter()
            .any(|&i| i % w == 0 || i / w == 0 || i % w == w - 1 || i / w == h - 1)
        {
            return Err(ProfileError::PieceCut);
        }
        let n = best.len() as f64;
        let (mx, my) = best.iter().fold((0.0, 0.0), |(x, y), &i| {
            (x + field.points[i][0] / n, y + field.points[i][1] / n)
        });
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for &i in &best {
            let (dx, dy) = (field.points[i][0] - mx, field.points[i][1] - my);
            sxx += dx * dx;
            sxy += dx * dy;
            syy += dy * dy;
        }
        // The principal axis of the 2 × 2 scatter matrix.
        let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        let mut along = [angle.cos(), angle.sin()];
        if along[0] < 0.0 {
            along = [-along[0], -along[1]];
        }
        let mut axes = Self {
            centre: [mx, my],
            along,
            cap_along: [f64::INFINITY, f64::NEG_INFINITY],
            cap_across: [f64::INFINITY, f64::NEG_INFINITY],
        };
        for &i in &best {
            let (s, c) = axes.to_piece(field.points[i]);
            axes.cap_along = [axes.cap_along[0].min(s), axes.cap_along[1].max(s)];
            axes.cap_across = [axes.cap_across[0].min(c), axes.cap_across[1].max(c)];
        }
        Ok(axes)
    }

    /// Piece coordinates (along, across) of a belt point.
    fn to_piece(self, p: [f64; 3]) -> (f64, f64) {
        let (dx, dy) = (p[0] - self.centre[0], p[1] - self.centre[1]);
        (
            dx * self.along[0] + dy * self.along[1],
            -dx * self.along[1] + dy * self.along[0],
        )
    }

    /// Belt coordinates of piece coordinates (along, across).
    pub fn to_belt(self, s: f64, c: f64) -> [f64; 2] {
        let [ax, ay] = self.along;
        [
            self.centre[0] + s * ax - c * ay,
            self.centre[1] + s * ay + c * ax,
        ]
    }

    /// Turn of the piece's axis from the running direction, degrees.
    pub fn yaw_deg(&self) -> f64 {
        self.along[1].atan2(self.along[0]).to_degrees()
    }

    /// The pixels with depth near the piece, in piece coordinates.
    pub fn samples(&self, field: &HeightField) -> Vec<Sample> {
        let s_range = (
            self.cap_along[0] - REACH_ALONG_MM,
            self.cap_along[1] + REACH_ALONG_MM,
        );
        let c_range = (
            self.cap_across[0] - REACH_ACROSS_MM,
            self.cap_across[1] + REACH_ACROSS_MM,
        );
        field
            .points
            .iter()
            .filter(|p| p[2].is_finite())
            .filter_map(|&p| {
                let (s, c) = self.to_piece(p);
                ((s_range.0..=s_range.1).contains(&s) && (c_range.0..=c_range.1).contains(&c))
                    .then_some(Sample { s, c, h: p[2] })
            })
            .collect()
    }
}
