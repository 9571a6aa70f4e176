//! The speckle sensor: a depth camera whose artefacts emerge from physics rather than rules.
//! A fixed dot pattern ([`pattern`]) is projected from the projector's position and imaged by
//! the IR camera with albedo, fall-off, blur and noise ([`ir`]); depth comes from block
//! matching that image against a reference image of the pattern ([`matching`]), sub-pixel
//! refinement, quantisation to disparity steps and conversion to depth counts. Shadows, holes,
//! edge fattening and pixel locking are whatever this chain produces.

pub mod ir;
pub mod matching;
pub mod pattern;

use nalgebra::Vector3;
use rand::Rng;

use super::scene::Scene;
use super::sensor::{DepthConversion, NoDepth, PixelKind, Rendered, shade};
use crate::frame::Intrinsics;
use matching::{MatchParams, Reference};
use pattern::DotPattern;

/// The speckle sensor's parameters; the defaults are an Astra-like camera over a dark belt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeckleModel {
    /// IR projector to IR camera distance, mm.
    pub baseline_mm: f64,
    /// +1: projector at +x of the IR camera; −1: at −x.
    pub projector_side: f64,
    /// Whether blocks occlude the projector (cast shadows).
    pub shadow: bool,
    /// Dots per square projector pixel.
    pub dot_density: f64,
    /// Standard deviation of one dot's spot, pixels.
    pub dot_sigma_px: f64,
    /// Share of the projector's light the belt returns.
    pub albedo_belt: f64,
    /// Share the rubber returns (black rubber: less than the belt).
    pub albedo_rubber: f64,
    /// Share debris returns.
    pub albedo_debris: f64,
    /// DN of a full dot on a white surface facing the projector at `falloff_ref_mm`.
    pub signal_dn: f64,
    /// Distance at which `signal_dn` holds; light falls off as 1/r² from the projector.
    pub falloff_ref_mm: f64,
    /// Ambient IR light, DN.
    pub ambient_dn: f64,
    /// Read noise, DN (standard deviation).
    pub read_noise_dn: f64,
    /// Conversion gain, electrons per DN: shot noise variance is DN / this (0: no shot noise).
    pub electrons_per_dn: f64,
    /// Full scale of the IR image, DN (10 bit).
    pub max_dn: f64,
    /// Lens blur, standard deviation in pixels.
    pub blur_sigma_px: f64,
    /// Sub-samples per pixel side with which a pixel integrates the scene.
    pub pixel_samples: u32,
    /// Distance of the reference plane, mm.
    pub reference_mm: f64,
    /// Matching window side, pixels (odd).
    pub window: usize,
    /// Lowest ZNCC score a match may have.
    pub min_score: f64,
    /// The runner-up shift's score must stay below this share of the best.
    pub uniqueness: f64,
    /// Lowest standard deviation of an IR window, DN.
    pub min_contrast_dn: f64,
    /// Disparity steps per pixel (8 = 1/8 pixel); 0 turns quantisation off.
    pub subpixel_steps: u32,
    /// Millimetres per output depth count (1.0 or 0.1).
    pub unit_mm: f64,
    /// Nearest depth the sensor reports, mm.
    pub min_range_mm: f64,
    /// Farthest depth the sensor reports, mm.
    pub max_range_mm: f64,
    /// Scale error of the reported depth (1.0: none).
    pub depth_scale: f64,
}

impl Default for SpeckleModel {
    fn default() -> Self {
        Self {
            baseline_mm: 75.0,
            projector_side: 1.0,
            shadow: true,
            dot_density: 0.15,
            dot_sigma_px: 0.7,
            albedo_belt: 0.5,
            albedo_rubber: 0.2,
            albedo_debris: 0.4,
            signal_dn: 400.0,
            falloff_ref_mm: 1000.0,
            ambient_dn: 8.0,
            read_noise_dn: 2.0,
            electrons_per_dn: 4.0,
            max_dn: 1023.0,
            blur_sigma_px: 0.5,
            pixel_samples: 2,
            reference_mm: 1000.0,
            window: 9,
            min_score: 0.7,
            uniqueness: 0.9,
            min_contrast_dn: 4.0,
            subpixel_steps: 8,
            unit_mm: 1.0,
            min_range_mm: 400.0,
            max_range_mm: 8000.0,
            depth_scale: 1.0,
        }
    }
}

impl SpeckleModel {
    fn focal_baseline(&self, intrinsics: &Intrinsics) -> f64 {
        intrinsics.fx * self.baseline_mm
    }

    /// The shift δ (pixels) against the reference of a surface at depth `z_mm`:
    /// f·b·(1/z − 1/z_ref).
    pub fn shift_px(&self, intrinsics: &Intrinsics, z_mm: f64) -> f64 {
        self.focal_baseline(intrinsics) * (1.0 / z_mm - 1.0 / self.reference_mm)
    }

    fn match_params(&self) -> MatchParams {
        MatchParams {
            window: self.window,
            min_score: self.min_score,
            uniqueness: self.uniqueness,
            min_contrast_dn: self.min_contrast_dn,
        }
    }
}

/// A speckle camera ready to render: its model, its dot pattern and its reference image,
/// made once (a camera's pattern and reference do not change between frames).
#[derive(Debug, Clone)]
pub struct SpeckleDevice {
    /// The parameters.
    pub model: SpeckleModel,
    intrinsics: Intrinsics,
    pattern: DotPattern,
    reference: Reference,
}

impl SpeckleDevice {
    /// The camera `model` with `intrinsics`, its pattern drawn from `pattern_seed`.
    pub fn new(model: SpeckleModel, intrinsics: &Intrinsics, pattern_seed: u64) -> Self {
        let window = (model.window.max(3)) | 1;
        let model = SpeckleModel { window, ..model };
        let (width, height) = (f64::from(intrinsics.width), f64::from(intrinsics.height));
        let reach = [model.min_range_mm.max(1.0), model.max_range_mm]
            .map(|z| model.shift_px(intrinsics, z).abs())
            .into_iter()
            .fold(0.0, f64::max);
        let margin = reach.ceil() as usize + window + 2;
        // The pattern must cover every projector coordinate a reference or scene pixel can see.
        let spread = margin as f64 + model.focal_baseline(intrinsics) / model.min_range_mm.max(1.0);
        let pad = 0.1 * height + 10.0;
        let pattern = DotPattern::new(
            pattern_seed,
            [-spread - pad, width + spread + pad],
            [-pad, height + pad],
            model.dot_density,
            model.dot_sigma_px,
        );
        let image = ir::render_reference(&model, intrinsics, &pattern, margin);
        let reference = Reference::new(
            image,
            intrinsics.width as usize + 2 * margin,
            intrinsics.height as usize,
            margin,
            window,
        );
        Self {
            model,
            intrinsics: *intrinsics,
            pattern,
            reference,
        }
    }
}

/// A speckle frame: the depth image with its truth, and the sensor's own intermediate images.
#[derive(Debug, Clone)]
pub struct SpeckleFrame {
    /// Depth, truth and colour, as every sensor renders them.
    pub rendered: Rendered,
    /// The IR image the depth was matched from, DN.
    pub ir: Vec<f32>,
    /// Whether the projector lights the surface at each pixel centre (false: shadow).
    pub lit: Vec<bool>,
    /// The refined shift of each pixel against the reference (`NaN`: a hole).
    pub shift_px: Vec<f32>,
}

/// Renders one frame of `scene` through `device`; all noise comes from `rng`.
pub fn render(scene: &Scene, device: &SpeckleDevice, rng: &mut impl Rng) -> SpeckleFrame {
    let intrinsics = &device.intrinsics;
    let model = &device.model;
    let (width, height) = (intrinsics.width as usize, intrinsics.height as usize);
    let mut out = Rendered {
        depth: vec![0; width * height],
        true_depth_mm: vec![0.0; width * height],
        kinds: vec![PixelKind::OutOfRange; width * height],
        surfaces: vec![u32::MAX; width * height],
        rgb: vec![0; width * height * 3],
        block_visible: vec![false; scene.blocks.len()],
    };
    let mut lit = vec![false; width * height];
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            let dir = ir::pixel_ray(intrinsics, x as f64, y as f64);
            let Some(hit) = scene.cast(&Vector3::zeros(), &dir, 0.0) else {
                continue;
            };
            out.surfaces[i] = hit.surface_key();
            out.true_depth_mm[i] = hit.t as f32;
            if let Some(b) = hit.block {
                out.block_visible[b] = true;
            }
            out.rgb[i * 3..i * 3 + 3].copy_from_slice(&shade(scene, &hit, &dir, rng));
            lit[i] = ir::lit(scene, model, &hit, &dir);
        }
    }
    let image = ir::render_ir(scene, model, intrinsics, &device.pattern, rng);
    let matches = matching::match_rows(
        &image,
        width,
        height,
        &device.reference,
        model.projector_side,
        shift_range(model, intrinsics, &out.true_depth_mm),
        &model.match_params(),
    );
    let focal_baseline = model.focal_baseline(intrinsics);
    let reference_disparity = focal_baseline / model.reference_mm;
    let conversion = DepthConversion {
        subpixel_steps: model.subpixel_steps,
        depth_scale: model.depth_scale,
        focal_baseline,
        min_range_mm: model.min_range_mm,
        max_range_mm: model.max_range_mm,
        unit_mm: model.unit_mm,
    };
    for (i, &shift) in matches.shift.iter().enumerate() {
        if out.true_depth_mm[i] <= 0.0 {
            continue;
        }
        out.kinds[i] = if lit[i] {
            PixelKind::Unmatched
        } else {
            PixelKind::Shadow
        };
        if shift.is_nan() {
            continue;
        }
        match conversion.count(reference_disparity + f64::from(shift)) {
            Ok(count) => {
                out.depth[i] = count;
                out.kinds[i] = PixelKind::Clean;
            }
            Err(NoDepth::OutOfRange) => out.kinds[i] = PixelKind::OutOfRange,
            Err(NoDepth::NotPositive | NoDepth::Unrepresentable) => {}
        }
    }
    SpeckleFrame {
        rendered: out,
        ir: image,
        lit,
        shift_px: matches.shift,
    }
}

/// The whole-pixel shifts worth searching: those of the scene's depth range (as a sensor is
/// set up for its working range), two pixels wider each way for the sub-pixel fit.
fn shift_range(
    model: &SpeckleModel,
    intrinsics: &Intrinsics,
    true_depth_mm: &[f32],
) -> std::ops::RangeInclusive<i32> {
    let (near, far) = true_depth_mm
        .iter()
        .filter(|&&z| z > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(n, f), &z| {
            (n.min(f64::from(z)), f.max(f64::from(z)))
        });
    if !near.is_finite() {
        return 0..=0;
    }
    let near = near.max(model.min_range_mm);
    let far = far.min(model.max_range_mm).max(near);
    let high = model.shift_px(intrinsics, near).ceil() as i32 + 2;
    let low = model.shift_px(intrinsics, far).floor() as i32 - 2;
    low..=high
}
