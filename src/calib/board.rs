//! The checkerboard: its geometry, and finding its inner corners in an image. Detection and
//! grid labelling come from the `calib-targets` crate (ChESS corners); this module keeps only
//! the board's own `cols × rows` window, drops stray points, puts the corners in one canonical
//! order (so two cameras of a pair number the same physical corner alike) and refines each with
//! [`super::subpix`].

use std::collections::HashMap;
use std::fmt;
use std::str::FromStr;

use super::subpix::{GrayView, SubpixParams, refine};

/// A planar checkerboard target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Board {
    /// Inner corners along a row (the longer side by convention, e.g. 9 of 9 × 6).
    pub cols: u32,
    /// Inner corners along a column.
    pub rows: u32,
    /// Side of one square, in millimetres; sets the unit of translations.
    pub square_mm: f64,
}

impl Board {
    /// Number of inner corners.
    pub fn corner_count(&self) -> usize {
        (self.cols * self.rows) as usize
    }

    /// Corner positions on the board plane (z = 0) in millimetres, row-major like the detected
    /// corners: index `j·cols + i` is at `(i·square, j·square)`.
    pub fn object_points(&self) -> Vec<[f64; 2]> {
        (0..self.rows)
            .flat_map(|j| {
                (0..self.cols)
                    .map(move |i| [f64::from(i) * self.square_mm, f64::from(j) * self.square_mm])
            })
            .collect()
    }
}

/// `COLSxROWS`, such as `9x6`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoardSize {
    /// Inner corners along a row.
    pub cols: u32,
    /// Inner corners along a column.
    pub rows: u32,
}

impl FromStr for BoardSize {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let (cols, rows) = text
            .split_once(['x', 'X', '×'])
            .ok_or_else(|| format!("`{text}` is not COLSxROWS (inner corners, e.g. 9x6)"))?;
        let parse = |s: &str| {
            s.trim()
                .parse::<u32>()
                .ok()
                .filter(|n| *n >= 2)
                .ok_or_else(|| format!("`{s}` in `{text}` is not a corner count of 2 or more"))
        };
        Ok(Self {
            cols: parse(cols)?,
            rows: parse(rows)?,
        })
    }
}

impl fmt::Display for BoardSize {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}", self.cols, self.rows)
    }
}

/// Why a board was not found in an image.
#[derive(Clone, Debug, thiserror::Error, PartialEq)]
pub enum BoardError {
    /// The detector found no chessboard structure at all.
    #[error("no chessboard found ({0})")]
    NotFound(String),
    /// A grid was found but not the whole board: a part is out of view, occluded or blurred.
    #[error("only part of the {cols}x{rows} board was found ({found} labelled corners)")]
    Incomplete {
        /// Corners the detector labelled.
        found: usize,
        /// The expected board's columns.
        cols: u32,
        /// The expected board's rows.
        rows: u32,
    },
}

/// Finds the board's inner corners in a grey image: `cols·rows` points in pixels, row-major
/// (see [`Board::object_points`]).
///
/// Order is canonical (see `canonical_order`), so both cameras of a stereo pair looking at the
/// same board from similar angles number the same physical corner alike.
pub fn find_corners(
    image: &image::GrayImage,
    board: &Board,
    subpix: &SubpixParams,
) -> Result<Vec<[f64; 2]>, BoardError> {
    let detection = calib_targets::detect::detect_chessboard(
        image,
        &calib_targets::detect::default_chess_config(),
        &calib_targets::chessboard::ChessboardParams::default(),
    )
    .map_err(|err| BoardError::NotFound(err.to_string()))?;
    let labelled: HashMap<(i32, i32), [f64; 2]> = detection
        .corners
        .iter()
        .map(|c| {
            (
                (c.grid.u, c.grid.v),
                [f64::from(c.position.x), f64::from(c.position.y)],
            )
        })
        .collect();
    let incomplete = BoardError::Incomplete {
        found: labelled.len(),
        cols: board.cols,
        rows: board.rows,
    };
    let window = board_window(&labelled, board).ok_or(incomplete.clone())?;
    let grid = complete_grid(window, board).ok_or(incomplete)?;
    let ordered = canonical_order(grid, board);
    let view = GrayView {
        pixels: image.as_raw(),
        width: image.width() as usize,
        height: image.height() as usize,
    };
    Ok(ordered
        .into_iter()
        .map(|p| refine(&view, p, subpix))
        .collect())
}

/// The `cols × rows` (or `rows × cols`) window of labelled grid points holding the most
/// corners, row-major with `cols` points per row, `None` where the detector labelled nothing.
/// `None` overall when no window holds three quarters of the board, or two windows tie.
fn board_window(
    labelled: &HashMap<(i32, i32), [f64; 2]>,
    board: &Board,
) -> Option<Vec<Option<[f64; 2]>>> {
    let (u_min, u_max) = min_max(labelled.keys().map(|k| k.0))?;
    let (v_min, v_max) = min_max(labelled.keys().map(|k| k.1))?;
    let (cols, rows) = (board.cols as i32, board.rows as i32);
    let mut best: Option<(usize, Vec<Option<[f64; 2]>>)> = None;
    let mut tied = false;
    for transposed in [false, true] {
        if transposed && cols == rows {
            break;
        }
        let (width_u, height_v) = if transposed {
            (rows, cols)
        } else {
            (cols, rows)
        };
        for u0 in (u_min - 1)..=(u_max - width_u + 2) {
            for v0 in (v_min - 1)..=(v_max - height_v + 2) {
                let points: Vec<Option<[f64; 2]>> = (0..rows)
                    .flat_map(|j| (0..cols).map(move |i| (i, j)))
                    .map(|(i, j)| {
                        let key = if transposed {
                            (u0 + j, v0 + i)
                        } else {
                            (u0 + i, v0 + j)
                        };
                        labelled.get(&key).copied()
                    })
                    .collect();
                let count = points.iter().flatten().count();
                match &best {
                    Some((n, _)) if *n > count => {}
                    Some((n, _)) if *n == count => tied = true,
                    _ => {
                        tied = false;
                        best = Some((count, points));
                    }
                }
            }
        }
    }
    let (count, points) = best?;
    (!tied && 4 * count >= 3 * board.corner_count()).then_some(points)
}

/// Fills the window's gaps and replaces labelled points that disagree with their neighbours:
/// each position is predicted by a homography fitted to the labelled points within two grid
/// steps of it (itself left out), and a point further than a quarter of a square from its
/// prediction is taken to be a mislabelled stray. `None` when a position has too few
/// neighbours to predict it.
fn complete_grid(window: Vec<Option<[f64; 2]>>, board: &Board) -> Option<Vec<[f64; 2]>> {
    let (cols, rows) = (board.cols as i32, board.rows as i32);
    let at = |i: i32, j: i32| window[(j * cols + i) as usize];
    let predict = |i: i32, j: i32| -> Option<([f64; 2], f64)> {
        let (mut grid, mut image) = (Vec::new(), Vec::new());
        for nj in (j - 2).max(0)..=(j + 2).min(rows - 1) {
            for ni in (i - 2).max(0)..=(i + 2).min(cols - 1) {
                if (ni, nj) != (i, j)
                    && let Some(p) = at(ni, nj)
                {
                    grid.push([f64::from(ni), f64::from(nj)]);
                    image.push(p);
                }
            }
        }
        if grid.len() < 6 {
            return None;
        }
        let h = super::zhang::homography(&grid, &image)?;
        let map = |x: f64, y: f64| {
            let q = h * nalgebra::Vector3::new(x, y, 1.0);
            [q.x / q.z, q.y / q.z]
        };
        let (fi, fj) = (f64::from(i), f64::from(j));
        let p = map(fi, fj);
        let right = map(fi + 1.0, fj);
        let down = map(fi, fj + 1.0);
        let square = (distance(p, right) + distance(p, down)) / 2.0;
        Some((p, square))
    };
    (0..rows)
        .flat_map(|j| (0..cols).map(move |i| (i, j)))
        .map(|(i, j)| match (at(i, j), predict(i, j)) {
            (Some(p), Some((q, square))) if distance(p, q) > square / 4.0 => Some(q),
            (Some(p), _) => Some(p),
            (None, prediction) => prediction.map(|(q, _)| q),
        })
        .collect()
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

fn min_max(values: impl Iterator<Item = i32>) -> Option<(i32, i32)> {
    values.fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// Reorders a row-major grid so that the row direction `d_i` and column direction `d_j` satisfy
/// `d_i × d_j > 0` in image coordinates, and of the two labellings that do, the one whose first
/// corner is nearer the image's top-left along the diagonal (smaller x + y). That rule is
/// ambiguous only for a board whose diagonal runs at 45° up-right, not for a board turned on its
/// side, where "row points rightwards" would be.
fn canonical_order(points: Vec<[f64; 2]>, board: &Board) -> Vec<[f64; 2]> {
    let (cols, rows) = (board.cols as usize, board.rows as usize);
    let at = |pts: &[[f64; 2]], i: usize, j: usize| pts[j * cols + i];
    let directions = |pts: &[[f64; 2]]| {
        let (a, b, c) = (at(pts, 0, 0), at(pts, cols - 1, 0), at(pts, 0, rows - 1));
        ([b[0] - a[0], b[1] - a[1]], [c[0] - a[0], c[1] - a[1]])
    };
    let remap = |pts: &[[f64; 2]], f: &dyn Fn(usize, usize) -> (usize, usize)| {
        (0..rows)
            .flat_map(|j| (0..cols).map(move |i| (i, j)))
            .map(|(i, j)| {
                let (si, sj) = f(i, j);
                at(pts, si, sj)
            })
            .collect::<Vec<_>>()
    };
    let (di, dj) = directions(&points);
    let mut out = if di[0] * dj[1] - di[1] * dj[0] < 0.0 {
        remap(&points, &|i, j| (i, rows - 1 - j))
    } else {
        points
    };
    let (first, last) = (out[0], out[out.len() - 1]);
    if first[0] + first[1] > last[0] + last[1] {
        out = remap(&out, &|i, j| (cols - 1 - i, rows - 1 - j));
    }
    out
}

/// Numbers `other`'s corners like `reference`'s, for two cameras of a pair viewing one board:
/// of `other`'s two right-handed labellings (as found, or turned 180°), the one whose row
/// direction agrees with `reference`'s. The cameras of a pair are nearly parallel, so the board's
/// axes point the same way in both images, while a rule applied to each image alone is ambiguous
/// for some board poses.
pub fn match_labelling(
    reference: &[[f64; 2]],
    other: Vec<[f64; 2]>,
    board: &Board,
) -> Vec<[f64; 2]> {
    let cols = board.cols as usize;
    let row_direction = |pts: &[[f64; 2]]| match (pts.first(), pts.get(cols - 1)) {
        (Some(a), Some(b)) => [b[0] - a[0], b[1] - a[1]],
        _ => [0.0, 0.0],
    };
    let (a, b) = (row_direction(reference), row_direction(&other));
    if a[0] * b[0] + a[1] * b[1] < 0.0 {
        // Row-major index k of (i, j) becomes that of (cols−1−i, rows−1−j), which is N−1−k.
        other.into_iter().rev().collect()
    } else {
        other
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn board_sizes_parse_and_refuse() {
        assert_eq!(
            "9x6".parse::<BoardSize>(),
            Ok(BoardSize { cols: 9, rows: 6 })
        );
        assert!(
            "9".parse::<BoardSize>()
                .expect_err("too short")
                .contains("COLSxROWS")
        );
        assert!(
            "9x1"
                .parse::<BoardSize>()
                .expect_err("one row")
                .contains("`1`")
        );
    }

    fn grid(cols: u32, rows: u32, map: impl Fn(f64, f64) -> [f64; 2]) -> Vec<[f64; 2]> {
        (0..rows)
            .flat_map(|j| (0..cols).map(move |i| (i, j)))
            .map(|(i, j)| map(f64::from(i), f64::from(j)))
            .collect()
    }

    #[test]
    fn every_labelling_of_a_board_comes_out_in_one_order() {
        let board = Board {
            cols: 4,
            rows: 3,
            square_mm: 1.0,
        };
        let truth = grid(4, 3, |i, j| [100.0 + 10.0 * i, 50.0 + 10.0 * j]);
        // Mirrored and rotated labellings of the same physical points.
        let mirrored = grid(4, 3, |i, j| [100.0 + 10.0 * i, 50.0 + 10.0 * (2.0 - j)]);
        let rotated = grid(4, 3, |i, j| {
            [100.0 + 10.0 * (3.0 - i), 50.0 + 10.0 * (2.0 - j)]
        });
        let flipped = grid(4, 3, |i, j| [100.0 + 10.0 * (3.0 - i), 50.0 + 10.0 * j]);
        for labelling in [truth.clone(), mirrored, rotated, flipped] {
            assert_eq!(canonical_order(labelling, &board), truth);
        }
    }

    #[test]
    fn the_window_drops_strays_and_accepts_a_transposed_grid() {
        let board = Board {
            cols: 3,
            rows: 2,
            square_mm: 1.0,
        };
        let mut labelled = HashMap::new();
        for u in 0..2 {
            for v in 0..3 {
                labelled.insert((u + 5, v - 1), [f64::from(u), f64::from(v)]);
            }
        }
        labelled.insert((9, 9), [-1.0, -1.0]);
        let window = board_window(&labelled, &board).expect("the transposed 2 × 3 window");
        assert_eq!(window.iter().flatten().count(), 6);
        assert!(!window.contains(&Some([-1.0, -1.0])));
        labelled.remove(&(5, 0));
        labelled.remove(&(6, 0));
        assert_eq!(board_window(&labelled, &board), None, "4 of 6 is too few");
    }

    #[test]
    fn gaps_are_predicted_and_strays_replaced_from_the_neighbours() {
        let board = Board {
            cols: 9,
            rows: 6,
            square_mm: 1.0,
        };
        // A perspective view: x' = (40 i + 100) / (1 + 0.02 i), y' = (40 j + 80) / (1 + 0.02 i).
        let truth = grid(9, 6, |i, j| {
            let w = 1.0 + 0.02 * i;
            [(40.0 * i + 100.0) / w, (40.0 * j + 80.0) / w]
        });
        let mut window: Vec<Option<[f64; 2]>> = truth.iter().copied().map(Some).collect();
        window[3 * 9 + 1] = None;
        window[5 * 9 + 8] = None;
        window[2 * 9 + 4] = Some([truth[2 * 9 + 4][0] - 25.0, truth[2 * 9 + 4][1]]);
        let completed = complete_grid(window, &board).expect("a completed grid");
        for (found, expected) in completed.iter().zip(&truth) {
            assert!(
                distance(*found, *expected) < 1e-6,
                "{found:?} vs {expected:?}"
            );
        }
    }

    #[test]
    fn a_pair_view_is_renumbered_to_match_its_partner() {
        let board = Board {
            cols: 3,
            rows: 2,
            square_mm: 1.0,
        };
        let left = grid(3, 2, |i, j| [10.0 * i, 10.0 * j]);
        let right = grid(3, 2, |i, j| [10.0 * i - 4.0, 10.0 * j]);
        let turned: Vec<[f64; 2]> = right.iter().rev().copied().collect();
        assert_eq!(match_labelling(&left, turned, &board), right);
        assert_eq!(match_labelling(&left, right.clone(), &board), right);
    }
}
