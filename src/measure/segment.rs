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

/// One connected region standing above the belt; its pixels are in the [`Components`] that
/// found it.
#[derive(Debug, Clone, PartialEq)]
pub struct Component {
    /// Where its pixel indices start in [`Components::pixels_of`]'s storage.
    first: usize,
    /// Number of pixels.
    len: usize,
    /// Whether the region reaches the ROI's or the image's border (the piece may extend beyond).
    pub touches_border: bool,
    /// Bounding box in pixels: min x, min y, max x, max y (inclusive).
    pub bbox: [u32; 4],
}

impl Component {
    /// Number of pixels.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the region has no pixel (never, for a found region).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// The regions of one frame, largest first, with their pixels (row-major indices in scan
/// order); filled by [`Labeller::label`], which reuses its storage frame after frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Components {
    list: Vec<Component>,
    /// Every region's pixels, one region after the other.
    pixels: Vec<usize>,
}

impl Components {
    /// The regions, largest first (equal sizes: the one whose first pixel comes first).
    pub fn list(&self) -> &[Component] {
        &self.list
    }

    /// Number of regions.
    pub fn len(&self) -> usize {
        self.list.len()
    }

    /// Whether no region was found.
    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// The pixel indices (row-major, in scan order) of `component`, one of these regions.
    pub fn pixels_of(&self, component: &Component) -> &[usize] {
        &self.pixels[component.first..component.first + component.len]
    }
}

/// A run of pixels standing above the belt in one row: columns `start..end`.
#[derive(Debug, Clone, Copy)]
struct Run {
    row: u32,
    start: u32,
    end: u32,
}

/// What a region gathers from its runs while they are labelled.
#[derive(Debug, Clone, Copy)]
struct Tally {
    pixels: usize,
    touches_border: bool,
    bbox: [u32; 4],
    /// Index of the region in the output, once it is large enough.
    slot: usize,
}

/// Finds 8-connected regions by labelling runs of pixels (union-find over the runs of
/// neighbouring rows), which touches each pixel once; its buffers are kept for the next frame.
#[derive(Debug, Clone, Default)]
pub struct Labeller {
    runs: Vec<Run>,
    /// Union-find parent of each run; a root is the region's first run in scan order.
    parent: Vec<u32>,
    tallies: Vec<Tally>,
}

impl Labeller {
    /// The 8-connected regions of `above` (pixels standing above the belt; false outside the
    /// ROI), largest first, into `out`; regions smaller than `min_pixels` are dropped as debris.
    pub fn label(
        &mut self,
        above: &[bool],
        roi: &RoiMask,
        min_pixels: usize,
        out: &mut Components,
    ) {
        let (w, h) = (roi.width as usize, roi.height as usize);
        self.start();
        for (y, row) in above.chunks_exact(w).take(h).enumerate() {
            self.add_row(y, row);
        }
        self.label_rows(roi, min_pixels, out);
    }

    /// Forgets the previous frame's rows, for a frame given row by row with [`Self::add_row`]
    /// and labelled with [`Self::label_rows`] (so that no full-frame mask need be written).
    pub fn start(&mut self) {
        self.runs.clear();
    }

    /// Adds image row `y` (rows in order, from 0): its pixels standing above the belt, false
    /// outside the ROI.
    pub fn add_row(&mut self, y: usize, row: &[bool]) {
        let w = row.len();
        let mut x = 0;
        while let Some(start) = next_set(row, x) {
            let end = row[start..]
                .iter()
                .position(|&a| !a)
                .map_or(w, |e| e + start);
            self.runs.push(Run {
                row: y as u32,
                start: start as u32,
                end: end as u32,
            });
            x = end;
        }
    }

    /// The 8-connected regions of the rows added since [`Self::start`], as [`Self::label`]
    /// finds them in a whole mask.
    pub fn label_rows(&mut self, roi: &RoiMask, min_pixels: usize, out: &mut Components) {
        let (w, h) = (roi.width as usize, roi.height as usize);
        self.join_rows();
        self.tally(roi, w, h);
        out.list.clear();
        let mut stored = 0;
        for (r, t) in self.tallies.iter_mut().enumerate() {
            if self.parent[r] as usize == r && t.pixels >= min_pixels {
                t.slot = out.list.len();
                out.list.push(Component {
                    first: stored,
                    len: t.pixels,
                    touches_border: t.touches_border,
                    bbox: t.bbox,
                });
                stored += t.pixels;
            }
        }
        out.pixels.clear();
        out.pixels.resize(stored, 0);
        // Runs come in scan order, so each region's pixels are written in scan order; `first`
        // walks along its region meanwhile and is put back after.
        for (r, run) in self.runs.iter().enumerate() {
            let t = &self.tallies[self.parent[r] as usize];
            if t.pixels < min_pixels {
                continue;
            }
            let c = &mut out.list[t.slot];
            let row = run.row as usize * w;
            let len = (run.end - run.start) as usize;
            for (slot, x) in out.pixels[c.first..c.first + len]
                .iter_mut()
                .zip(run.start as usize..)
            {
                *slot = row + x;
            }
            c.first += len;
        }
        for c in &mut out.list {
            c.first -= c.len;
        }
        let pixels = &out.pixels;
        // First pixels differ, so the order is total and an unstable sort gives it.
        out.list.sort_unstable_by(|a, b| {
            b.len
                .cmp(&a.len)
                .then(pixels[a.first].cmp(&pixels[b.first]))
        });
    }

    /// Joins the runs of neighbouring rows that touch, even at a corner.
    fn join_rows(&mut self) {
        self.parent.clear();
        self.parent.extend(0..self.runs.len() as u32);
        let mut above_first = 0;
        let mut row_first = 0;
        // The first run of the row above that may still touch the runs to come.
        let mut scan = 0;
        for r in 0..self.runs.len() {
            let run = self.runs[r];
            if run.row != self.runs[row_first].row {
                above_first = row_first;
                row_first = r;
                scan = above_first;
            }
            if self.runs[above_first].row + 1 != run.row {
                continue;
            }
            while scan < row_first && self.runs[scan].end < run.start {
                scan += 1;
            }
            for p in scan..row_first {
                let upper = self.runs[p];
                if upper.start > run.end {
                    break;
                }
                if upper.end >= run.start {
                    self.union(p, r);
                }
            }
        }
        for r in 0..self.runs.len() {
            let root = self.root(r);
            self.parent[r] = root as u32;
        }
    }

    fn root(&mut self, mut r: usize) -> usize {
        while self.parent[r] as usize != r {
            let grand = self.parent[self.parent[r] as usize];
            self.parent[r] = grand;
            r = grand as usize;
        }
        r
    }

    /// Makes the earlier root the root of both, so a region's root is its first run.
    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.root(a), self.root(b));
        let (keep, join) = (ra.min(rb), ra.max(rb));
        self.parent[join] = keep as u32;
    }

    /// Each region's size, bounding box and border contact, at its root run.
    fn tally(&mut self, roi: &RoiMask, w: usize, h: usize) {
        self.tallies.clear();
        self.tallies.resize(
            self.runs.len(),
            Tally {
                pixels: 0,
                touches_border: false,
                bbox: [u32::MAX, u32::MAX, 0, 0],
                slot: 0,
            },
        );
        for (r, run) in self.runs.iter().enumerate() {
            let t = &mut self.tallies[self.parent[r] as usize];
            t.pixels += (run.end - run.start) as usize;
            t.bbox = [
                t.bbox[0].min(run.start),
                t.bbox[1].min(run.row),
                t.bbox[2].max(run.end - 1),
                t.bbox[3].max(run.row),
            ];
            t.touches_border |= run_touches_border(run, roi, w, h);
        }
    }
}

/// Pixels tested together for any set: most of an image is empty belt.
const SKIP_CHUNK: usize = 32;

/// The first set pixel of `row` at or after `from`.
fn next_set(row: &[bool], from: usize) -> Option<usize> {
    let mut at = from;
    // A bitwise or over a chunk vectorises where a search does not.
    while let Some(chunk) = row.get(at..at + SKIP_CHUNK) {
        if chunk.iter().fold(false, |any, &a| any | a) {
            break;
        }
        at += SKIP_CHUNK;
    }
    row[at.min(row.len())..]
        .iter()
        .position(|&a| a)
        .map(|k| k + at)
}

/// Whether a pixel of `run` has a neighbour outside the image or the ROI.
fn run_touches_border(run: &Run, roi: &RoiMask, w: usize, h: usize) -> bool {
    let (y, start, end) = (run.row as usize, run.start as usize, run.end as usize);
    if y == 0 || y + 1 >= h || start == 0 || end >= w {
        return true;
    }
    let outside = |row: usize, columns: std::ops::Range<usize>| {
        roi.inside[row * w + columns.start..row * w + columns.end]
            .iter()
            .any(|&i| !i)
    };
    outside(y - 1, start - 1..end + 1)
        || outside(y + 1, start - 1..end + 1)
        || !roi.inside[y * w + start - 1]
        || !roi.inside[y * w + end]
}

/// 8-connected regions of `above` (pixels standing above the belt; false outside the ROI),
/// largest first; regions smaller than `min_pixels` are dropped as debris. Allocates afresh:
/// the measurer keeps a [`Labeller`] and its [`Components`] instead.
pub fn components(above: &[bool], roi: &RoiMask, min_pixels: usize) -> Components {
    let mut out = Components::default();
    Labeller::default().label(above, roi, min_pixels, &mut out);
    out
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
        let list = found.list();
        assert_eq!(list[0].len(), 20);
        assert!(!list[0].touches_border);
        assert_eq!(list[0].bbox, [3, 2, 7, 5]);
        assert!(list[1].touches_border);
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
            components(&inside, &narrow, 2).list()[0].touches_border,
            "cut by the ROI"
        );
    }

    /// The flood fill this module used before run labelling, as the reference.
    fn flood_fill(
        above: &[bool],
        roi: &RoiMask,
        min_pixels: usize,
    ) -> Vec<(Vec<usize>, bool, [u32; 4])> {
        let (w, h) = (roi.width as usize, roi.height as usize);
        let mut label = vec![false; w * h];
        let mut found = Vec::new();
        for start in 0..w * h {
            if !above[start] || label[start] {
                continue;
            }
            label[start] = true;
            let (mut stack, mut pixels) = (vec![start], Vec::new());
            let (mut touches, mut bbox) = (false, [u32::MAX, u32::MAX, 0, 0]);
            while let Some(i) = stack.pop() {
                pixels.push(i);
                let (x, y) = (i % w, i / w);
                bbox = [
                    bbox[0].min(x as u32),
                    bbox[1].min(y as u32),
                    bbox[2].max(x as u32),
                    bbox[3].max(y as u32),
                ];
                for (dx, dy) in (-1i64..=1).flat_map(|dy| (-1i64..=1).map(move |dx| (dx, dy))) {
                    let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        touches = true;
                        continue;
                    }
                    let j = ny as usize * w + nx as usize;
                    if !roi.inside[j] {
                        touches = true;
                    } else if above[j] && !label[j] {
                        label[j] = true;
                        stack.push(j);
                    }
                }
            }
            if pixels.len() >= min_pixels {
                pixels.sort_unstable();
                found.push((pixels, touches, bbox));
            }
        }
        found.sort_by(|a, b| b.0.len().cmp(&a.0.len()).then(a.0[0].cmp(&b.0[0])));
        found
    }

    #[test]
    fn run_labelling_agrees_with_a_flood_fill() {
        let (w, h) = (61u32, 37u32);
        let roi = RoiMask::new(
            &RoiShape::Polygon(vec![[3.0, 2.0], [58.0, 6.0], [40.0, 35.0], [5.0, 30.0]]),
            w,
            h,
        )
        .expect("roi");
        let mut labeller = Labeller::default();
        let mut out = Components::default();
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        for density in [2u64, 4, 6, 8] {
            let above: Vec<bool> = roi
                .inside
                .iter()
                .map(|&inside| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    inside && state % 10 < density
                })
                .collect();
            for (mask, min_pixels) in [(&roi, 3), (&RoiMask::full(w, h), 1)] {
                let above: Vec<bool> = above
                    .iter()
                    .zip(&mask.inside)
                    .map(|(a, i)| *a && *i)
                    .collect();
                labeller.label(&above, mask, min_pixels, &mut out);
                let expected = flood_fill(&above, mask, min_pixels);
                assert!(!expected.is_empty());
                let got: Vec<_> = out
                    .list()
                    .iter()
                    .map(|c| (out.pixels_of(c).to_vec(), c.touches_border, c.bbox))
                    .collect();
                assert_eq!(got, expected, "density {density}");
            }
        }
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
