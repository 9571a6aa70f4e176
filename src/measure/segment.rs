//! The region of interest and piece segmentation: pixels standing clearly above the belt,
//! grouped into 8-connected regions, so debris and a second piece never pollute a measurement.

use serde::{Deserialize, Serialize};

/// A region of the image, in pixels, that may contain the piece.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum RoiShape {
    /// Columns `x0..x1` and rows `y0..y1` (end exclusive).
    Rect {
        /// First column.
        x0: u32,
        /// First row.
        y0: u32,
        /// One past the last column.
        x1: u32,
        /// One past the last row.
        y1: u32,
    },
    /// A polygon of `[x, y]` vertices; pixels whose centre lies inside belong to it.
    Polygon(Vec<[f64; 2]>),
}

/// The ROI as a per-pixel mask.
#[derive(Debug, Clone)]
pub struct RoiMask {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// `true` for pixels inside, row-major.
    pub inside: Vec<bool>,
}

impl RoiMask {
    /// The whole image.
    pub fn full(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            inside: vec![true; width as usize * height as usize],
        }
    }

    /// The mask of a shape; `None` when the shape has no pixel inside the image.
    pub fn new(shape: &RoiShape, width: u32, height: u32) -> Option<Self> {
        let mut mask = Self::full(width, height);
        for y in 0..height {
            for x in 0..width {
                let (px, py) = (f64::from(x), f64::from(y));
                mask.inside[(y * width + x) as usize] = match shape {
                    RoiShape::Rect { x0, y0, x1, y1 } => x >= *x0 && x < *x1 && y >= *y0 && y < *y1,
                    RoiShape::Polygon(vertices) => point_in_polygon(px, py, vertices),
                };
            }
        }
        mask.inside.iter().any(|&i| i).then_some(mask)
    }
}

/// Even-odd rule point-in-polygon test.
fn point_in_polygon(x: f64, y: f64, vertices: &[[f64; 2]]) -> bool {
    let mut inside = false;
    let n = vertices.len();
    for i in 0..n {
        let [xi, yi] = vertices[i];
        let [xj, yj] = vertices[(i + n - 1) % n];
        if (yi > y) != (yj > y) && x < (xj - xi) * (y - yi) / (yj - yi) + xi {
            inside = !inside;
        }
    }
    inside
}

/// One connected region standing above the belt.
#[derive(Debug, Clone, PartialEq)]
pub struct Component {
    /// Pixel indices (row-major), in scan order.
    pub pixels: Vec<usize>,
    /// Whether the region reaches the ROI's or the image's border (the piece may extend beyond).
    pub touches_border: bool,
    /// Bounding box in pixels: min x, min y, max x, max y (inclusive).
    pub bbox: [u32; 4],
}

/// 8-connected regions of `above` (pixels standing above the belt), largest first; regions
/// smaller than `min_pixels` are dropped as debris.
pub fn components(above: &[bool], roi: &RoiMask, min_pixels: usize) -> Vec<Component> {
    let (w, h) = (roi.width as usize, roi.height as usize);
    let mut label = vec![false; w * h];
    let mut found = Vec::new();
    let mut stack = Vec::new();
    for start in 0..w * h {
        if !above[start] || label[start] {
            continue;
        }
        label[start] = true;
        stack.push(start);
        let mut pixels = Vec::new();
        let mut touches_border = false;
        let mut bbox = [u32::MAX, u32::MAX, 0, 0];
        while let Some(i) = stack.pop() {
            pixels.push(i);
            let (x, y) = (i % w, i / w);
            bbox = [
                bbox[0].min(x as u32),
                bbox[1].min(y as u32),
                bbox[2].max(x as u32),
                bbox[3].max(y as u32),
            ];
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    if dx == 0 && dy == 0 {
                        continue;
                    }
                    let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        touches_border = true;
                        continue;
                    }
                    let j = ny as usize * w + nx as usize;
                    if !roi.inside[j] {
                        touches_border = true;
                    } else if above[j] && !label[j] {
                        label[j] = true;
                        stack.push(j);
                    }
                }
            }
        }
        if pixels.len() >= min_pixels {
            pixels.sort_unstable();
            found.push(Component {
                pixels,
                touches_border,
                bbox,
            });
        }
    }
    found.sort_by(|a, b| {
        b.pixels
            .len()
            .cmp(&a.pixels.len())
            .then(a.pixels[0].cmp(&b.pixels[0]))
    });
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regions_are_separated_and_border_contact_is_seen() {
        let (w, h) = (20u32, 10u32);
        let mut above = vec![false; 200];
        for y in 2..6 {
            for x in 3..8 {
                above[y * 20 + x] = true; // 20 pixels, inside
            }
        }
        for y in 0..3 {
            for x in 15..20 {
                above[y * 20 + x] = true; // 15 pixels at the corner
            }
        }
        above[9 * 20 + 10] = true; // one crumb
        let roi = RoiMask::full(w, h);
        let found = components(&above, &roi, 2);
        assert_eq!(found.len(), 2);
        assert_eq!(found[0].pixels.len(), 20);
        assert!(!found[0].touches_border);
        assert_eq!(found[0].bbox, [3, 2, 7, 5]);
        assert!(found[1].touches_border);
        let narrow = RoiMask::new(
            &RoiShape::Rect {
                x0: 4,
                y0: 0,
                x1: 20,
                y1: 10,
            },
            w,
            h,
        )
        .expect("roi");
        let inside: Vec<bool> = above
            .iter()
            .zip(&narrow.inside)
            .map(|(a, i)| *a && *i)
            .collect();
        assert!(
            components(&inside, &narrow, 2)[0].touches_border,
            "cut by the ROI"
        );
    }

    #[test]
    fn polygon_mask() {
        let shape = RoiShape::Polygon(vec![[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]]);
        let mask = RoiMask::new(&shape, 10, 10).expect("roi");
        assert!(mask.inside[11]);
        assert!(!mask.inside[99]);
        assert!(
            RoiMask::new(
                &RoiShape::Rect {
                    x0: 50,
                    y0: 50,
                    x1: 60,
                    y1: 60
                },
                10,
                10
            )
            .is_none()
        );
    }
}
