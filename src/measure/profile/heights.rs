//! The frame as a height field: every depth pixel's foot on the belt (belt coordinates, first
//! axis along the running direction) and its height above the belt plane, depth correction
//! applied. NaN height where the pixel has no depth.

use nalgebra::Vector3;

use super::{ProfileError, ProfileInput};
use crate::measure::edges::BeltFrame;
use crate::measure::plane::Plane;

/// Every pixel's belt coordinates and height, row-major.
pub(super) struct HeightField {
    /// Image width and height.
    pub width: usize,
    pub height: usize,
    /// (along, across, height above the belt), mm; height NaN without depth.
    pub points: Vec<[f64; 3]>,
}

impl HeightField {
    /// The height field of `input`'s frame over its belt plane.
    pub fn new(input: &ProfileInput<'_>) -> Result<Self, ProfileError> {
        let plane = Plane::from_coefficients(input.belt_plane).ok_or(ProfileError::NoBelt)?;
        let [dx, dy] = input.running;
        let frame =
            BeltFrame::new(plane, &Vector3::new(dx, dy, 0.0)).ok_or(ProfileError::NoBelt)?;
        let depth = input.frame.data();
        let unit = input.frame.unit_mm();
        let (width, height) = (input.frame.width() as usize, input.frame.height() as usize);
        let scale = if input.depth_scale > 0.0 {
            input.depth_scale
        } else {
            1.0
        };
        let points = depth
            .iter()
            .enumerate()
            .map(|(i, &count)| {
                if count == 0 {
                    return [f64::NAN; 3];
                }
                let z = (f64::from(count) * unit - input.depth_offset_mm) / scale;
                let p = input.rays.point(i, z);
                let q = frame.to_2d(&p);
                [q.x, q.y, plane.signed_distance(&p)]
            })
            .collect();
        Ok(Self {
            width,
            height,
            points,
        })
    }
}
