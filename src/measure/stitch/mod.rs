//! Pieces longer than the view (issue 29): a region cut by the image's border still shows the
//! ends and the sides that are in view. [`ends`] finds them in one frame (sub-pixel, at half
//! height, as lines in belt coordinates); [`join`] joins the leading end seen in some frames and
//! the trailing end seen in later ones by the belt's travel between them (an encoder's, or
//! estimated from the ends' own motion) into one measurement. Pure: heights in, lines out;
//! sightings and travel in, a measurement out.

pub mod ends;
pub mod join;

pub use ends::{EndLine, RegionEnds, SideLines};
pub use join::{EndSighting, JoinError, Stitched, join};

/// Means and centred sums of points (x, y), the terms of a least-squares line; none for fewer
/// than two points.
struct CentredSums {
    mx: f64,
    my: f64,
    sxx: f64,
    sxy: f64,
}

impl CentredSums {
    fn of(points: &[(f64, f64)]) -> Option<Self> {
        let n = points.len() as f64;
        if points.len() < 2 {
            return None;
        }
        let (mx, my) = points
            .iter()
            .fold((0.0, 0.0), |(sx, sy), (x, y)| (sx + x / n, sy + y / n));
        let (sxx, sxy) = points.iter().fold((0.0, 0.0), |(sxx, sxy), (x, y)| {
            (sxx + (x - mx) * (x - mx), sxy + (x - mx) * (y - my))
        });
        Some(Self { mx, my, sxx, sxy })
    }
}
