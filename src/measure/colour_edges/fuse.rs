//! Colour and depth edges combined per dimension: each dimension's variance is the sum of its
//! two sides' (RMS scatter² / points), and the two estimates are weighted by the inverse of
//! theirs; a dimension whose colour sides were not both found comes from depth alone.

use super::side_normals;
use super::{ColourEdges, ColourOutcome, DimensionSource, EdgeSource};
use crate::measure::edges::EdgeFit;

/// Smallest variance a dimension is given, mm²: no estimate is trusted beyond 5 µm.
const MIN_VARIANCE_MM2: f64 = 0.005 * 0.005;

/// Per side, the depth crossings' RMS distance from the fitted side, mm.
fn depth_scatter(fit: &EdgeFit) -> [f64; 4] {
    let normals = side_normals(&fit.rect.axis);
    std::array::from_fn(|k| {
        let offset = normals[k].dot(&fit.rect.center) + fit.rect.extent[k % 2] / 2.0;
        let points = &fit.points[k];
        if points.is_empty() {
            return 0.0;
        }
        let sq: f64 = points
            .iter()
            .map(|p| (normals[k].dot(p) - offset).powi(2))
            .sum();
        (sq / points.len() as f64).sqrt()
    })
}

/// The variance of a dimension measured between two sides with these scatters and counts.
fn variance(scatter: [f64; 2], samples: [usize; 2]) -> f64 {
    let v: f64 = (0..2)
        .map(|i| scatter[i].powi(2) / samples[i].max(1) as f64)
        .sum();
    v.max(MIN_VARIANCE_MM2)
}

/// Length and width from depth's (`depth_mm`, the edges of `fit`) and colour's (`colour`) as
/// `source` says, with what was done.
pub(in crate::measure) fn fuse_with_depth(
    colour: Option<ColourEdges>,
    fit: &EdgeFit,
    depth_mm: [Option<f64>; 2],
    source: EdgeSource,
) -> ([Option<f64>; 2], ColourOutcome) {
    let depth_sd = depth_scatter(fit);
    let mut fallback = false;
    let mut sources = [DimensionSource::Depth; 2];
    let mut values = depth_mm;
    if source != EdgeSource::Depth {
        for j in 0..2 {
            let Some(c) = colour.as_ref().and_then(|c| c.extent_mm[j]) else {
                fallback = true;
                continue;
            };
            let Some(edges) = colour.as_ref() else {
                continue;
            };
            match (source, depth_mm[j]) {
                (EdgeSource::Auto, Some(d)) => {
                    let vc = variance(
                        [edges.scatter_mm[j], edges.scatter_mm[j + 2]],
                        [edges.samples[j], edges.samples[j + 2]],
                    );
                    let vd = variance(
                        [depth_sd[j], depth_sd[j + 2]],
                        [fit.samples[j], fit.samples[j + 2]],
                    );
                    values[j] = Some((c / vc + d / vd) / (1.0 / vc + 1.0 / vd));
                    sources[j] = DimensionSource::Fused;
                }
                _ => {
                    values[j] = Some(c);
                    sources[j] = DimensionSource::Color;
                }
            }
        }
    }
    (
        values,
        ColourOutcome {
            edges: colour,
            depth_mm,
            source: sources,
            fallback,
            colour_us: 0,
        },
    )
}
