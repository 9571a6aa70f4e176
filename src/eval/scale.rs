//! The depth scale correction `check-scale` derives from gauge blocks of known thickness: a
//! least-squares scale through the origin over the blocks and, given the true belt distance,
//! the offset. A depth scale error scales the whole cloud about the camera, so one factor
//! corrects thickness, length and width alike.

/// One block's measurements.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockReading {
    /// True thickness, mm.
    pub true_mm: f64,
    /// Median measured thickness, mm.
    pub measured_mm: f64,
    /// Frames measured valid.
    pub frames: usize,
    /// Median belt distance along its normal, mm.
    pub belt_mm: f64,
}

/// The derived correction.
#[derive(Debug, Clone, PartialEq)]
pub struct ScaleCorrection {
    /// Reported / true depth.
    pub depth_scale: f64,
    /// Reported − scale × true depth, mm (0 without a known belt distance).
    pub depth_offset_mm: f64,
    /// The readings it rests on.
    pub blocks: Vec<BlockReading>,
}

/// The middle value (the upper one of an even count); `None` for no values.
pub fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

fn fit_scale(blocks: &[BlockReading]) -> f64 {
    blocks
        .iter()
        .map(|b| b.measured_mm * b.true_mm)
        .sum::<f64>()
        / blocks.iter().map(|b| b.true_mm * b.true_mm).sum::<f64>()
}

/// Fits the correction to the readings; the offset comes from the first block's belt distance
/// when the true one is known. `blocks` must not be empty.
pub fn fit_correction(blocks: Vec<BlockReading>, belt_distance_mm: Option<f64>) -> ScaleCorrection {
    let depth_scale = fit_scale(&blocks);
    let depth_offset_mm = match (belt_distance_mm, blocks.first()) {
        (Some(d), Some(first)) => first.belt_mm - depth_scale * d,
        _ => 0.0,
    };
    ScaleCorrection {
        depth_scale,
        depth_offset_mm,
        blocks,
    }
}
