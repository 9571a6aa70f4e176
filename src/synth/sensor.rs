//! The structured-light sensor model: how an Astra-like camera turns the scene into a depth
//! image. Depth is formed through disparity (baseline × focal length / depth), with Gaussian
//! disparity noise and sub-pixel quantisation, and carries the artefacts that bias real
//! measurements: mixed ("flying") pixels and holes on depth edges, the projector's shadow,
//! dropouts on grazing surfaces and at random.

use nalgebra::Vector3;
use rand::{Rng, RngExt};
use rand_distr::{Distribution, Normal};

use super::scene::{BlockKind, Face, Hit, Scene, ViewBounds};
use crate::frame::Intrinsics;

/// Sensor parameters; defaults follow the Astra Pro (paper, Table 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorModel {
    /// IR projector to IR camera distance, mm (75 on the Astra).
    pub baseline_mm: f64,
    /// +1: the projector sits at +x of the IR camera; −1: at −x. Decides the shadow's side.
    pub projector_side: f64,
    /// Standard deviation of the disparity noise, pixels.
    pub disparity_noise_px: f64,
    /// Disparity steps per pixel (8 = 1/8-pixel quantisation); 0 turns quantisation off.
    pub subpixel_steps: u32,
    /// Millimetres per output depth count (1.0 or 0.1).
    pub unit_mm: f64,
    /// Nearest depth the sensor reports, mm.
    pub min_range_mm: f64,
    /// Farthest depth the sensor reports, mm.
    pub max_range_mm: f64,
    /// Share of pixels lost at random.
    pub dropout: f64,
    /// Probability that a pixel straddling a depth edge becomes a hole.
    pub edge_hole: f64,
    /// Probability that an edge pixel that is not a hole reports a mixed depth between the
    /// surfaces it straddles (a flying pixel) rather than the surface at its centre.
    pub edge_mix: f64,
    /// Whether the projector casts shadows (no pattern, no depth) behind blocks.
    pub shadow: bool,
    /// Sub-samples per pixel side used to resolve edge pixels.
    pub edge_samples: u32,
    /// Scale error of the reported depth (1.0: none); consumer RGB-D cameras are often ~1 % off,
    /// from a baseline or focal length slightly off in the sensor's own conversion.
    pub depth_scale: f64,
}

impl Default for SensorModel {
    fn default() -> Self {
        Self {
            baseline_mm: 75.0,
            projector_side: 1.0,
            disparity_noise_px: 0.05,
            subpixel_steps: 8,
            unit_mm: 1.0,
            min_range_mm: 600.0,
            max_range_mm: 8000.0,
            dropout: 0.02,
            edge_hole: 0.35,
            edge_mix: 0.6,
            shadow: true,
            edge_samples: 4,
            depth_scale: 1.0,
        }
    }
}

impl SensorModel {
    /// A perfect sensor: exact depth (only the output unit's rounding), no artefacts.
    pub fn ideal(unit_mm: f64) -> Self {
        Self {
            disparity_noise_px: 0.0,
            subpixel_steps: 0,
            unit_mm,
            dropout: 0.0,
            edge_hole: 0.0,
            edge_mix: 0.0,
            shadow: false,
            ..Self::default()
        }
    }

    /// Depth quantisation step at depth `z_mm` for focal length `focal_px`:
    /// z² / (f · b · steps), the size of one disparity step in depth.
    pub fn quantisation_step_mm(&self, z_mm: f64, focal_px: f64) -> f64 {
        if self.subpixel_steps == 0 {
            return 0.0;
        }
        z_mm * z_mm / (focal_px * self.baseline_mm * f64::from(self.subpixel_steps))
    }
}

/// A sensor's last step, shared by both sensor models: from a disparity to the depth count it
/// reports.
#[derive(Debug, Clone, Copy)]
pub(super) struct DepthConversion {
    /// Disparity steps per pixel it is quantised to; 0: not quantised.
    pub subpixel_steps: u32,
    /// Scale error of the depth (1: none).
    pub depth_scale: f64,
    /// Focal length (pixels) × baseline (mm).
    pub focal_baseline: f64,
    pub min_range_mm: f64,
    pub max_range_mm: f64,
    /// Depth of one count, mm.
    pub unit_mm: f64,
}

/// Why a disparity gives no depth count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum NoDepth {
    /// Zero or negative once quantised.
    NotPositive,
    /// Its depth is outside the sensor's range.
    OutOfRange,
    /// Its depth rounds to no count a `u16` holds (0 or past the largest).
    Unrepresentable,
}

impl DepthConversion {
    /// The count for `disparity` (pixels): quantised, turned into depth
    /// (`depth_scale × focal_baseline / disparity`), counted in `unit_mm`.
    pub fn count(&self, mut disparity: f64) -> Result<u16, NoDepth> {
        if self.subpixel_steps > 0 {
            let steps = f64::from(self.subpixel_steps);
            disparity = (disparity * steps).round() / steps;
        }
        if disparity <= 0.0 {
            return Err(NoDepth::NotPositive);
        }
        let depth_mm = self.depth_scale * self.focal_baseline / disparity;
        if !(self.min_range_mm..=self.max_range_mm).contains(&depth_mm) {
            return Err(NoDepth::OutOfRange);
        }
        let count = (depth_mm / self.unit_mm).round();
        if (1.0..=f64::from(u16::MAX)).contains(&count) {
            Ok(count as u16)
        } else {
            Err(NoDepth::Unrepresentable)
        }
    }
}

/// Why a pixel has the value it has; the generator's own truth about its artefacts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelKind {
    /// A clean measurement of the surface at the pixel centre.
    Clean,
    /// A flying pixel: depth mixed from the surfaces the pixel straddles.
    Mixed,
    /// A hole on a depth edge.
    EdgeHole,
    /// No depth: the projector's pattern does not reach this point.
    Shadow,
    /// No depth: the surface is seen at too grazing an angle.
    Grazing,
    /// No depth: lost at random.
    Dropout,
    /// No depth: nearer or farther than the sensor's range, or nothing hit.
    OutOfRange,
    /// No depth: block matching found no match it trusts (the speckle sensor's holes on
    /// lit surfaces: edges, grazing faces, low contrast).
    Unmatched,
}

/// What a rendered frame holds besides the depth image.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// Depth counts, row-major (0 = no data).
    pub depth: Vec<u16>,
    /// Exact depth of the surface at each pixel centre, mm (0 where nothing is hit).
    pub true_depth_mm: Vec<f32>,
    /// Per-pixel cause of the value.
    pub kinds: Vec<PixelKind>,
    /// Per-pixel surface key of the centre ray (see [`Hit::surface_key`]); `u32::MAX` for none.
    pub surfaces: Vec<u32>,
    /// Registered 8-bit RGB colour image.
    pub rgb: Vec<u8>,
    /// For each block of the scene, whether any pixel centre sees it.
    pub block_visible: Vec<bool>,
}

/// Renders one frame of `scene` through `sensor`; all randomness comes from `rng`.
pub fn render(
    scene: &Scene,
    intrinsics: &Intrinsics,
    sensor: &SensorModel,
    rng: &mut impl Rng,
) -> Rendered {
    let (width, height) = (intrinsics.width as usize, intrinsics.height as usize);
    let ray = |u: f64, v: f64| {
        let [x, y] = crate::measure::deproject::undistort(intrinsics, u, v);
        Vector3::new(x, y, 1.0)
    };
    let origin = Vector3::zeros();
    let projector = Vector3::new(sensor.projector_side * sensor.baseline_mm, 0.0, 0.0);
    let (blocks, whole_scene) = (scene.blocks.len(), scene);
    let focal_baseline = intrinsics.fx * sensor.baseline_mm;
    let conversion = DepthConversion {
        subpixel_steps: sensor.subpixel_steps,
        depth_scale: sensor.depth_scale,
        focal_baseline,
        min_range_mm: sensor.min_range_mm,
        max_range_mm: sensor.max_range_mm,
        unit_mm: sensor.unit_mm,
    };
    let noise = Normal::new(0.0, sensor.disparity_noise_px.max(0.0)).ok();

    let bounds = image_bounds(intrinsics);
    // Every ray below starts at the camera within `bounds`, or at a point so seen and ends at
    // the projector; 1 mm covers the offset a shadow ray starts from.
    let scene = scene.in_view(&bounds, projector.norm() + 1.0);

    // Rays through pixel corners, shared by neighbouring pixels, tell which pixels straddle an edge.
    let corner_keys: Vec<u32> = (0..=height)
        .flat_map(|y| (0..=width).map(move |x| (x, y)))
        .map(|(x, y)| {
            scene
                .cast(&origin, &ray(x as f64 - 0.5, y as f64 - 0.5), 0.0)
                .map_or(u32::MAX, |h| h.surface_key())
        })
        .collect();

    let lit = |hit: &Hit, dir: &Vector3<f64>| -> bool {
        if !sensor.shadow {
            return true;
        }
        let point = dir * hit.t + hit.normal * 1e-6;
        !scene.blocked(&point, &projector)
    };

    let mut out = Rendered {
        depth: vec![0; width * height],
        true_depth_mm: vec![0.0; width * height],
        kinds: vec![PixelKind::OutOfRange; width * height],
        surfaces: vec![u32::MAX; width * height],
        rgb: vec![0; width * height * 3],
        block_visible: vec![false; blocks],
    };
    let samples = sensor.edge_samples.max(1) as usize;
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            let dir = ray(x as f64, y as f64);
            let Some(hit) = scene.cast(&origin, &dir, 0.0) else {
                continue;
            };
            let key = hit.surface_key();
            out.surfaces[i] = key;
            out.true_depth_mm[i] = hit.t as f32;
            if let Some(b) = hit.block {
                out.block_visible[b] = true;
            }
            out.rgb[i * 3..i * 3 + 3].copy_from_slice(&shade(whole_scene, &hit, &dir, rng));

            let corners = [
                corner_keys[y * (width + 1) + x],
                corner_keys[y * (width + 1) + x + 1],
                corner_keys[(y + 1) * (width + 1) + x],
                corner_keys[(y + 1) * (width + 1) + x + 1],
            ];
            let on_edge = corners.iter().any(|&c| c != key);

            // Disparity of this pixel before noise, and what kind of value it becomes.
            let (disparity, kind) = if on_edge {
                if rng.random_bool(sensor.edge_hole.clamp(0.0, 1.0)) {
                    (None, PixelKind::EdgeHole)
                } else if rng.random_bool(sensor.edge_mix.clamp(0.0, 1.0)) {
                    // Block matching over a window that straddles two surfaces reports a
                    // disparity between theirs, weighted by how much of each it sees.
                    let mut sum = 0.0;
                    let mut lit_count = 0usize;
                    for sy in 0..samples {
                        for sx in 0..samples {
                            let u = x as f64 - 0.5 + (sx as f64 + 0.5) / samples as f64;
                            let v = y as f64 - 0.5 + (sy as f64 + 0.5) / samples as f64;
                            let sub_dir = ray(u, v);
                            if let Some(sub) = scene.cast(&origin, &sub_dir, 0.0)
                                && lit(&sub, &sub_dir)
                            {
                                sum += focal_baseline / sub.t;
                                lit_count += 1;
                            }
                        }
                    }
                    if lit_count * 2 < samples * samples {
                        (None, PixelKind::Shadow)
                    } else {
                        (Some(sum / lit_count as f64), PixelKind::Mixed)
                    }
                } else if lit(&hit, &dir) {
                    (Some(focal_baseline / hit.t), PixelKind::Clean)
                } else {
                    (None, PixelKind::Shadow)
                }
            } else if !lit(&hit, &dir) {
                (None, PixelKind::Shadow)
            } else {
                (Some(focal_baseline / hit.t), PixelKind::Clean)
            };

            let Some(mut disparity) = disparity else {
                out.kinds[i] = kind;
                continue;
            };
            // Grazing surfaces return too little pattern: holes grow as the incidence nears 90°.
            let cos_incidence = (-hit.normal.dot(&dir) / dir.norm()).clamp(0.0, 1.0);
            let grazing_loss = ((0.3 - cos_incidence) / 0.3).clamp(0.0, 1.0);
            if grazing_loss > 0.0 && rng.random_bool(grazing_loss) {
                out.kinds[i] = PixelKind::Grazing;
                continue;
            }
            if sensor.dropout > 0.0 && rng.random_bool(sensor.dropout.clamp(0.0, 1.0)) {
                out.kinds[i] = PixelKind::Dropout;
                continue;
            }
            if let Some(noise) = &noise {
                disparity += noise.sample(rng);
            }
            if let Ok(count) = conversion.count(disparity) {
                out.depth[i] = count;
                out.kinds[i] = kind;
            }
        }
    }
    out
}

/// The cone of rays through the image: the outline of its pixels' corners, undistorted.
fn image_bounds(intrinsics: &Intrinsics) -> ViewBounds {
    let (width, height) = (intrinsics.width as usize, intrinsics.height as usize);
    let (w, h) = (width as f64 - 0.5, height as f64 - 0.5);
    let across = (0..=width).flat_map(|x| [[x as f64 - 0.5, -0.5], [x as f64 - 0.5, h]]);
    let down = (0..=height).flat_map(|y| [[-0.5, y as f64 - 0.5], [w, y as f64 - 0.5]]);
    ViewBounds::around(
        across
            .chain(down)
            .map(|[u, v]| crate::measure::deproject::undistort(intrinsics, u, v)),
    )
}

/// Colour of a surface point as the registered RGB camera sees it under the LED bar: a dark
/// belt with a little texture, black rubber, lighter debris.
pub(super) fn shade(scene: &Scene, hit: &Hit, dir: &Vector3<f64>, rng: &mut impl Rng) -> [u8; 3] {
    let base: [f64; 3] = match (hit.block.map(|b| scene.blocks[b].kind), hit.face) {
        (None, _) => [46.0, 47.0, 52.0],
        (Some(BlockKind::Piece), Face::Top) => [22.0, 22.0, 24.0],
        (Some(BlockKind::Piece), _) => [30.0, 30.0, 32.0],
        (Some(BlockKind::Debris), _) => [96.0, 90.0, 84.0],
    };
    let light = (-hit.normal.dot(dir) / dir.norm()).clamp(0.2, 1.0);
    let texture: f64 = rng.random_range(-4.0..4.0);
    base.map(|c| (c * (0.6 + 0.4 * light) + texture).clamp(0.0, 255.0) as u8)
}
