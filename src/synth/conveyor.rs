//! Scene layouts over time: a static scene (pieces and debris lying still, fresh sensor noise
//! every frame) and a conveyor (a belt at constant speed carrying a sequence of pieces with gaps,
//! so pieces enter, cross and leave the view), with the ground truth of each frame.

use rand::{Rng, RngExt};
use rand_distr::{Distribution, Normal};

use super::scene::{BeltPose, Block, BlockKind, Scene};
use crate::frame::Intrinsics;

/// The true size and pose of one piece.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PieceSpec {
    /// Piece number, 0-based in the order pieces pass the camera.
    pub id: u32,
    /// True length (along its own long axis, which runs with the belt at zero yaw), mm.
    pub length_mm: f64,
    /// True width, mm.
    pub width_mm: f64,
    /// True thickness, mm.
    pub thickness_mm: f64,
    /// Turn from the running direction, degrees.
    pub yaw_deg: f64,
    /// Offset across the belt from the camera's centre line, mm.
    pub across_mm: f64,
    /// Whether the generator deliberately made this piece out of tolerance.
    pub out_of_tolerance: bool,
}

/// A piece of debris lying on the belt (moves with the belt in conveyor mode).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DebrisSpec {
    /// Position along the belt, mm (belt coordinates at time 0).
    pub along_mm: f64,
    /// Position across the belt, mm.
    pub across_mm: f64,
    /// Side length, mm.
    pub size_mm: f64,
    /// Height, mm.
    pub height_mm: f64,
    /// Turn, degrees.
    pub yaw_deg: f64,
}

/// How the pieces are laid out over time.
#[derive(Debug, Clone, PartialEq)]
pub enum Layout {
    /// Pieces at fixed belt positions (`along`, the piece), no motion.
    Static {
        /// (position along the belt in mm, piece).
        pieces: Vec<(f64, PieceSpec)>,
    },
    /// A moving belt: piece `i`'s leading edge enters the view's upstream border after the
    /// previous piece and a gap have passed.
    Conveyor {
        /// Belt speed, mm/s.
        speed_mm_s: f64,
        /// Free belt between consecutive pieces, mm.
        gap_mm: f64,
        /// Where the first piece's leading edge is at time 0, along the belt, mm.
        start_mm: f64,
        /// The pieces in order of arrival.
        pieces: Vec<PieceSpec>,
    },
}

/// The ground truth of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameTruth {
    /// Pieces any pixel sees, whole or not.
    pub visible: Vec<u32>,
    /// Pieces whose eight corners all project inside the image.
    pub whole: Vec<u32>,
}

impl Layout {
    /// The pieces this layout carries.
    pub fn pieces(&self) -> Vec<PieceSpec> {
        match self {
            Layout::Static { pieces } => pieces.iter().map(|(_, p)| *p).collect(),
            Layout::Conveyor { pieces, .. } => pieces.clone(),
        }
    }

    /// How far the belt has moved at `time_s`, mm.
    pub fn belt_travel_mm(&self, time_s: f64) -> f64 {
        match self {
            Layout::Static { .. } => 0.0,
            Layout::Conveyor { speed_mm_s, .. } => speed_mm_s * time_s,
        }
    }

    /// The scene at `time_s`: pieces and debris at their places on the belt.
    pub fn scene_at(&self, belt: &BeltPose, debris: &[DebrisSpec], time_s: f64) -> Scene {
        let travel = self.belt_travel_mm(time_s);
        let mut blocks = Vec::new();
        match self {
            Layout::Static { pieces } => {
                for (along, piece) in pieces {
                    blocks.push(piece_block(belt, piece, *along));
                }
            }
            Layout::Conveyor {
                gap_mm,
                start_mm,
                pieces,
                ..
            } => {
                let mut leading = start_mm + travel;
                for piece in pieces {
                    blocks.push(piece_block(belt, piece, leading - piece.length_mm / 2.0));
                    leading -= piece.length_mm + gap_mm;
                }
            }
        }
        for (i, d) in debris.iter().enumerate() {
            blocks.push(Block::on_belt(
                belt,
                BlockKind::Debris,
                i as u32,
                d.along_mm + travel,
                d.across_mm,
                d.yaw_deg,
                d.size_mm,
                d.size_mm,
                d.height_mm,
            ));
        }
        Scene {
            belt: *belt,
            blocks,
            profiled: Vec::new(),
        }
    }

    /// The time at which the last piece's trailing edge has left the view, s; `None` when static.
    pub fn duration_s(&self, view_half_length_mm: f64) -> Option<f64> {
        match self {
            Layout::Static { .. } => None,
            Layout::Conveyor {
                speed_mm_s,
                gap_mm,
                start_mm,
                pieces,
            } => {
                let train: f64 = pieces.iter().map(|p| p.length_mm + gap_mm).sum::<f64>() - gap_mm;
                Some((view_half_length_mm + train - start_mm).max(0.0) / speed_mm_s)
            }
        }
    }
}

fn piece_block(belt: &BeltPose, piece: &PieceSpec, along: f64) -> Block {
    Block::on_belt(
        belt,
        BlockKind::Piece,
        piece.id,
        along,
        piece.across_mm,
        piece.yaw_deg,
        piece.length_mm,
        piece.width_mm,
        piece.thickness_mm,
    )
}

/// Ground truth of a frame given which blocks the renderer saw.
pub fn frame_truth(scene: &Scene, block_visible: &[bool], intrinsics: &Intrinsics) -> FrameTruth {
    let mut truth = FrameTruth {
        visible: Vec::new(),
        whole: Vec::new(),
    };
    for (block, &visible) in scene.blocks.iter().zip(block_visible) {
        if block.kind != BlockKind::Piece || !visible {
            continue;
        }
        truth.visible.push(block.id);
        let inside = block.corners().iter().all(|c| {
            if c.z <= 0.0 {
                return false;
            }
            let (x, y) = crate::measure::deproject::distort(intrinsics, c.x / c.z, c.y / c.z);
            let (u, v) = (
                intrinsics.fx * x + intrinsics.cx,
                intrinsics.fy * y + intrinsics.cy,
            );
            (0.0..=f64::from(intrinsics.width) - 1.0).contains(&u)
                && (0.0..=f64::from(intrinsics.height) - 1.0).contains(&v)
        });
        if inside {
            truth.whole.push(block.id);
        }
    }
    truth
}

/// Nominal piece and how the sequence varies from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PieceVariation {
    /// Nominal length, mm.
    pub length_mm: f64,
    /// Nominal width, mm.
    pub width_mm: f64,
    /// Nominal thickness, mm.
    pub thickness_mm: f64,
    /// Standard deviation of the cut-to-cut size variation, as a fraction of each dimension.
    pub size_sigma: f64,
    /// Largest random turn from the running direction, degrees (uniform ±).
    pub yaw_jitter_deg: f64,
    /// Largest random offset across the belt, mm (uniform ±).
    pub across_jitter_mm: f64,
    /// Every n-th piece (n > 0) is made out of tolerance; 0 never.
    pub reject_every: u32,
}

/// Draws a sequence of `count` pieces. Deliberate rejects cycle through too long, too thin,
/// too narrow and too thick, by margins (+4 %, −9 %, −4 %, +9 %) well outside grade 3.
pub fn draw_pieces(
    count: u32,
    variation: &PieceVariation,
    base_yaw_deg: f64,
    base_across_mm: f64,
    rng: &mut impl Rng,
) -> Vec<PieceSpec> {
    let size = Normal::new(0.0, variation.size_sigma.max(0.0)).ok();
    let mut reject_no = 0u32;
    (0..count)
        .map(|id| {
            let mut jitter = || size.as_ref().map_or(0.0, |n| n.sample(rng));
            let mut length = variation.length_mm * (1.0 + jitter());
            let mut width = variation.width_mm * (1.0 + jitter());
            let mut thickness = variation.thickness_mm * (1.0 + jitter());
            let out_of_tolerance =
                variation.reject_every > 0 && (id + 1) % variation.reject_every == 0;
            if out_of_tolerance {
                match reject_no % 4 {
                    0 => length = variation.length_mm * 1.04,
                    1 => thickness = variation.thickness_mm * 0.91,
                    2 => width = variation.width_mm * 0.96,
                    _ => thickness = variation.thickness_mm * 1.09,
                }
                reject_no += 1;
            }
            let yaw = base_yaw_deg + symmetric(rng, variation.yaw_jitter_deg);
            let across = base_across_mm + symmetric(rng, variation.across_jitter_mm);
            PieceSpec {
                id,
                length_mm: length,
                width_mm: width,
                thickness_mm: thickness,
                yaw_deg: yaw,
                across_mm: across,
                out_of_tolerance,
            }
        })
        .collect()
}

/// Scatters `count` debris crumbs over a belt area of `along_span` × `across_span` mm centred on
/// `along_center`.
pub fn draw_debris(
    count: u32,
    along_center: f64,
    along_span: f64,
    across_span: f64,
    rng: &mut impl Rng,
) -> Vec<DebrisSpec> {
    (0..count)
        .map(|_| DebrisSpec {
            along_mm: along_center + symmetric(rng, along_span / 2.0),
            across_mm: symmetric(rng, across_span / 2.0),
            size_mm: rng.random_range(3.0..9.0),
            height_mm: rng.random_range(1.0..4.0),
            yaw_deg: rng.random_range(0.0..90.0),
        })
        .collect()
}

fn symmetric(rng: &mut impl Rng, half_range: f64) -> f64 {
    if half_range > 0.0 {
        rng.random_range(-half_range..=half_range)
    } else {
        0.0
    }
}
