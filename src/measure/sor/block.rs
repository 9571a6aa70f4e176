//! The outlier search's fast path, for k from 15 to 21 (the pipeline's 15 among them).
//!
//! The exact search ([`super::nearest_mean`]) keeps the k best distances sorted while it
//! visits the window ring by ring, and its first chance to stop is after the ring at √5 pixels:
//! the 5 × 5 block around the point without its corners, 21 cells. On a surface it nearly
//! always stops there. This module handles exactly those points, with less work:
//! - the 21 distances come in pairs from the coordinate planes, row by row of the block;
//! - their k-th smallest comes from sorting the two lanes' 11 values side by side with one
//!   sorting network (35 comparators, each a min and a max on both lanes) and merging the two
//!   sorted lanes at one rank, instead of one sorted list of k places;
//! - the mean sums the roots of the distances below the k-th, and of the k-th as often as it is
//!   needed to make k, in whatever order the lanes give.
//!
//! The set summed is the exact search's k nearest (the same values, from the same arithmetic),
//! but not in ascending order, so the sum can differ from the exact one in its last bits:
//! by at most [`MEAN_RELATIVE_ERROR`] of the mean. [`super::GridSearch::keep`] decides with that
//! bound ([`threshold_margin`]) and falls back to the exact search where it cannot.

use wide::f64x2;

use super::{Cells, Cut};

/// The cells within √5 pixels of a point's own, its own included: the block.
pub(super) const CELLS: usize = 21;

/// The highest rank, counted from the largest of the 22 values, that the block serves.
const PLACES: usize = 8;

/// The block's 21 distances and one infinite pad fill 11 pairs.
const PAIRS: usize = CELLS.div_ceil(2);

/// The k-th smallest of the 22 values is the (23 − k)-th largest, served for ranks up to
/// [`PLACES`] (the pipeline's k = 15 is rank 8).
const FEWEST_NEIGHBOURS: usize = 2 * PAIRS + 1 - PLACES;

/// How far a mean from [`mean`] may lie from the exact search's, relative to itself. Both sums
/// add the same k ≤ 21 roots: the exact one in ascending order (within γ₂₀ of the true sum),
/// this one in two lanes of at most eleven, then the lanes and the k-th's multiple (within γ₁₄);
/// each divides by k once. So they differ by less than 36 units of 2⁻⁵³, under 4 · 10⁻¹⁵;
/// this allows 25 times that.
pub(super) const MEAN_RELATIVE_ERROR: f64 = 1e-13;

/// Whether this path can serve k neighbours.
pub(super) fn covers(k: usize) -> bool {
    (FEWEST_NEIGHBOURS..=CELLS).contains(&k)
}

/// The mean distance from `p`, in cell `centre` of a grid `width` cells wide, to its k nearest,
/// when they lie in the block: when the k-th smallest of the block's distances is at most
/// `exit_bound2`, the least squared distance any cell beyond the block can have. `None` when it
/// is not, and the window beyond must be searched.
#[inline]
pub(super) fn mean(
    cells: &Cells,
    centre: usize,
    width: usize,
    p: [f64; 3],
    k: usize,
    exit_bound2: f64,
) -> Option<f64> {
    let distances = distances(cells, centre, width, p);
    // The roots need not wait for the selection, so they are taken while it runs.
    let roots = distances.map(f64x2::sqrt);
    let kth = kth_smallest(&distances, k);
    // The exact search stops only where `kth <= exit_bound2` holds: an infinite k-th (empty
    // cells) never does, and neither does anything against a NaN bound.
    if kth > exit_bound2 || exit_bound2.is_nan() {
        return None;
    }
    let limit = f64x2::splat(kth);
    let mut sum = f64x2::ZERO;
    let mut below = 0;
    for (&pair, &root) in distances.iter().zip(&roots) {
        let nearer = pair.simd_lt(limit);
        below += nearer.to_bitmask().count_ones() as usize;
        // A masked-out lane is +0, which adds nothing.
        sum += root & nearer;
    }
    let ties = k - below;
    Some((sum.reduce_add() + ties as f64 * kth.sqrt()) / k as f64)
}

/// The squared distances from `p` to the block's cells, in pairs; the last lane is +∞.
#[inline(always)]
fn distances(cells: &Cells, centre: usize, width: usize, p: [f64; 3]) -> [f64x2; PAIRS] {
    let x = block_pairs(&cells.x, centre, width);
    let y = block_pairs(&cells.y, centre, width);
    let z = block_pairs(&cells.z, centre, width);
    let (px, py, pz) = (f64x2::splat(p[0]), f64x2::splat(p[1]), f64x2::splat(p[2]));
    // The exact search's expression, so every distance has the same bits.
    std::array::from_fn(|i| {
        let (dx, dy, dz) = (x[i] - px, y[i] - py, z[i] - pz);
        dx * dx + dy * dy + dz * dz
    })
}

/// One coordinate plane's values over the block, in pairs: the rows 2 above and below give
/// columns −1..=1, the middle three −2..=2; the pairs of neighbouring columns come first,
/// then the five columns left over, then the pad.
#[inline(always)]
fn block_pairs(plane: &[f64], centre: usize, width: usize) -> [f64x2; PAIRS] {
    let row = |dy: isize| {
        let start = centre.wrapping_add_signed(dy * width as isize - 2);
        let r = &plane[start..start + 5];
        [r[0], r[1], r[2], r[3], r[4]]
    };
    let (a, b, c, d, e) = (row(-2), row(-1), row(0), row(1), row(2));
    let pair = |u: f64, v: f64| f64x2::new([u, v]);
    [
        pair(a[1], a[2]),
        pair(b[0], b[1]),
        pair(b[2], b[3]),
        pair(c[0], c[1]),
        pair(c[2], c[3]),
        pair(d[0], d[1]),
        pair(d[2], d[3]),
        pair(e[1], e[2]),
        pair(a[3], b[4]),
        pair(c[4], d[4]),
        pair(e[3], f64::INFINITY),
    ]
}

/// Sorts each lane of 11 pairs ascending along the pairs: an optimal 11-input network (35
/// comparators in 8 layers, checked by the 0-1 principle in the tests), each comparator one
/// min and one max on both lanes at once, with no branch and no lane shuffle.
#[inline(always)]
fn sort_lanes(v: &mut [f64x2; PAIRS]) {
    macro_rules! compare {
        ($(($i:literal, $j:literal)),* $(,)?) => {
            $(
                let (low, high) = (v[$i].fast_min(v[$j]), v[$i].fast_max(v[$j]));
                v[$i] = low;
                v[$j] = high;
            )*
        };
    }
    // One layer per line: the comparators of a layer are independent of each other.
    #[rustfmt::skip]
    compare!(
        (0, 9), (1, 6), (2, 4), (3, 7), (5, 8),
        (0, 1), (3, 5), (4, 10), (6, 9), (7, 8),
        (1, 3), (2, 5), (4, 7), (8, 10),
        (0, 4), (1, 2), (3, 7), (5, 9), (6, 8),
        (0, 1), (2, 6), (4, 5), (7, 8), (9, 10),
        (2, 4), (3, 6), (5, 7), (8, 9),
        (1, 2), (3, 4), (5, 6), (7, 8),
        (2, 3), (4, 5), (6, 7),
    );
}

/// The k-th smallest of the pairs' values (k ≥ [`FEWEST_NEIGHBOURS`]): their (2 · PAIRS + 1 − k)-th
/// largest. Each lane is sorted on its own (two sets of 11 side by side); the rank-th largest
/// of both is the largest over i of min(i-th largest of one, (rank − i)-th of the other), the
/// 0-th of either being +∞.
#[inline(always)]
fn kth_smallest(values: &[f64x2; PAIRS], k: usize) -> f64 {
    let mut sorted = *values;
    sort_lanes(&mut sorted);
    let rank = 2 * PAIRS + 1 - k;
    // The q-th largest of a lane (q ≥ 1) is in pair PAIRS − q.
    let swapped = |v: f64x2| {
        let [u, w] = v.to_array();
        f64x2::new([w, u])
    };
    if rank == PLACES {
        // Lane 0 of min(i-th, swapped (8 − i)-th) is the term of i, lane 1 that of 8 − i.
        let terms = (1..=PLACES / 2).fold(sorted[PAIRS - PLACES], |m, i| {
            m.fast_max(sorted[PAIRS - i].fast_min(swapped(sorted[PAIRS - (PLACES - i)])))
        });
        let [u, v] = terms.to_array();
        return if u > v { u } else { v };
    }
    kth_at_rank(sorted, rank)
}

/// The rank-th largest of both sorted lanes, for ranks below [`PLACES`] (k above 15). Apart
/// from [`kth_smallest`], and given the lanes by value: its indexing by a rank known only at
/// run time would otherwise keep the sorted pairs in memory on the pipeline's path too.
#[inline(never)]
fn kth_at_rank(sorted: [f64x2; PAIRS], rank: usize) -> f64 {
    let place = |lane: usize, q: usize| {
        if q == 0 {
            f64::INFINITY
        } else {
            sorted[PAIRS - q].to_array()[lane]
        }
    };
    // No NaN can occur (an empty cell is +∞), so plain comparisons do, without the NaN
    // handling of `f64::min`.
    (0..=rank)
        .map(|i| {
            let (u, v) = (place(0, i), place(1, rank - i));
            if u < v { u } else { v }
        })
        .fold(f64::NEG_INFINITY, |a, b| if a > b { a } else { b })
}

/// How far apart the threshold from bounded means and the exact one can lie, given the cut
/// of the bounded means and the largest of them. Two parts, each taken twice for safety:
/// - moving every mean by at most ē moves their mean by at most ē and their standard
///   deviation by at most ē · √(n / (n − 1)) (the centring map has norm at most 1, also with
///   Open3D's quirk of counting zero means in n but not in the sums);
/// - each computation rounds its sums of n terms, within γₙ of the sums, which the second term
///   over-covers.
///
/// `ratio` must be positive (the caller checks): the bound is not valid for a negative one.
pub(super) fn threshold_margin(cut: &Cut, ratio: f64, largest_mean: f64) -> f64 {
    let n = cut.valid as f64;
    let moved = MEAN_RELATIVE_ERROR * largest_mean * (1.0 + ratio * (n / (n - 1.0)).sqrt());
    let rounded = 4.0
        * (n + 8.0)
        * f64::EPSILON
        * (cut.mean + ratio * (cut.mean + cut.sd) + cut.threshold.abs());
    2.0 * (moved + 2.0 * rounded)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pairs_of(lanes: [[f64; PAIRS]; 2]) -> [f64x2; PAIRS] {
        std::array::from_fn(|i| f64x2::new([lanes[0][i], lanes[1][i]]))
    }

    /// The 0-1 principle: a comparator network that sorts every sequence of zeros and ones
    /// sorts every sequence. Both lanes get all 2¹¹ of them, in different orders.
    #[test]
    fn the_network_sorts_both_lanes() {
        for bits in 0u32..1 << PAIRS {
            let lane = |b: u32| std::array::from_fn(|i| f64::from((b >> i) & 1));
            let mut v = pairs_of([lane(bits), lane(!bits ^ (bits >> 3))]);
            sort_lanes(&mut v);
            for l in 0..2 {
                let sorted: Vec<f64> = v.iter().map(|p| p.to_array()[l]).collect();
                assert!(sorted.is_sorted(), "{bits:011b}, lane {l}: {sorted:?}");
            }
        }
    }

    /// The k-th smallest against a sort of all 22 values, with ties and empty cells (+∞).
    #[test]
    fn kth_smallest_is_the_sorted_kth() {
        let mut state = 0x2545_F491_4F6C_DD1Du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for case in 0..4000 {
            let lanes: [[f64; PAIRS]; 2] = std::array::from_fn(|_| {
                std::array::from_fn(|_| match next() % 10 {
                    0 => f64::INFINITY,
                    // Few distinct values, so ties are common.
                    r if case % 2 == 0 => f64::from(r as u32 % 4),
                    _ => (next() % 1_000_000) as f64 / 1e3,
                })
            });
            let mut all: Vec<f64> = lanes.iter().flatten().copied().collect();
            all.sort_by(f64::total_cmp);
            let v = pairs_of(lanes);
            for k in FEWEST_NEIGHBOURS..=CELLS {
                assert_eq!(kth_smallest(&v, k), all[k - 1], "case {case}, k {k}");
            }
        }
    }
}
