//! What the colour camera sees at a surface point: the materials (a grey textured belt, black
//! rubber with a rough top that glints, identification stripes along the tread, lighter
//! debris), two LED bars' light with its 1/r² fall-off and their shadows, and the textures, fixed
//! by the session's seed and moving with the belt or the piece they belong to.

use nalgebra::Vector3;

use super::scene::{BeltPose, BlockKind, Face, Hit, Scene};

/// Samples of each LED bar along its length.
const BAR_SAMPLES: usize = 8;
/// Two bars, one each side of the camera along the belt (a single bar leaves a hard shadow
/// beside every piece's far side, where the rubber's edge against the shaded belt vanishes).
const LED_SAMPLES: usize = 2 * BAR_SAMPLES;
/// Blinn–Phong exponent of the rubber's glints.
const SHININESS: f64 = 400.0;
/// Light from the hall, as a share of the bar's under its middle: shadows are not black.
const AMBIENT: f64 = 0.25;

/// The bars' place and the materials, as the colour camera's options give them.
#[derive(Debug, Clone, Copy)]
pub(super) struct Materials {
    pub led_height_mm: f64,
    pub led_along_mm: f64,
    pub led_length_mm: f64,
    pub belt_albedo: f64,
    pub rubber_albedo: f64,
    pub glint: f64,
    pub stripes: bool,
}

/// The light and the materials of one frame.
#[derive(Debug, Clone)]
pub(super) struct Shading {
    belt: BeltPose,
    lights: [Vector3<f64>; LED_SAMPLES],
    /// 1 / the irradiance of the belt below the camera.
    norm: f64,
    belt_albedo: f64,
    rubber_albedo: f64,
    glint: f64,
    stripes: bool,
    seed: u64,
}

impl Shading {
    pub(super) fn new(options: &Materials, belt: &BeltPose, seed: u64) -> Self {
        let lights = std::array::from_fn(|j| {
            let (bar, i) = (j / BAR_SAMPLES, j % BAR_SAMPLES);
            let across = options.led_length_mm * ((i as f64 + 0.5) / BAR_SAMPLES as f64 - 0.5);
            let along = if bar == 0 {
                options.led_along_mm
            } else {
                -options.led_along_mm
            };
            belt.point(along, across, options.led_height_mm)
        });
        let mut shading = Self {
            belt: *belt,
            lights,
            norm: 1.0,
            belt_albedo: options.belt_albedo,
            rubber_albedo: options.rubber_albedo,
            glint: options.glint,
            stripes: options.stripes,
            seed,
        };
        let below = belt.point(0.0, 0.0, 0.0);
        let e0: f64 = shading
            .lights
            .iter()
            .map(|l| shading.irradiance_from(l, &below, &belt.normal))
            .sum();
        shading.norm = if e0 > 0.0 { 1.0 / e0 } else { 1.0 };
        shading
    }

    /// Lambertian bar element at `light` on a surface at `p` with normal `n`, unnormalised.
    fn irradiance_from(&self, light: &Vector3<f64>, p: &Vector3<f64>, n: &Vector3<f64>) -> f64 {
        let v = light - p;
        let r2 = v.norm_squared();
        let l = v / r2.sqrt();
        n.dot(&l).max(0.0) * l.dot(&self.belt.normal).max(0.0) / r2
    }
}

/// Linear RGB radiance (1 = a white surface under the bar) of the surface `hit` seen along
/// `dir` from `eye`; `travel` is how far the belt has moved (its texture moves with it).
pub(super) fn radiance(
    scene: &Scene,
    shading: &Shading,
    hit: &Hit,
    eye: &Vector3<f64>,
    dir: &Vector3<f64>,
    travel: f64,
) -> [f64; 3] {
    let p = eye + dir * hit.t;
    let n = hit.normal;
    let view = -dir.normalize();
    let belt = &shading.belt;
    let (albedo, rough): ([f64; 3], Option<Vector3<f64>>) = match hit.block {
        None => {
            let d = p - belt.origin;
            let (a, c) = (d.dot(&belt.running) - travel, d.dot(&belt.across));
            // Weave and wear of the belt: coarse blotches and a fine grain, moving with it.
            let t = 0.14 * value_noise(shading.seed, a / 6.0, c / 6.0)
                + 0.10 * value_noise(shading.seed ^ 0x51, a / 0.9, c / 0.9);
            let g = shading.belt_albedo * (1.0 + t);
            ([g * 0.97, g, g * 1.05], None)
        }
        Some(b) => {
            let block = &scene.blocks[b];
            let d = p - block.base_center;
            let (u, w) = (d.dot(&block.axis_length), d.dot(&block.axis_width));
            match (block.kind, hit.face) {
                (BlockKind::Debris, _) => ([0.22, 0.2, 0.18], None),
                (BlockKind::Piece, face) => {
                    let seed = shading.seed ^ (u64::from(block.id) << 20);
                    let t = 0.12 * value_noise(seed, u / 1.5, w / 1.5);
                    let g = shading.rubber_albedo * (1.0 + t);
                    let mut albedo = [g, g, g * 1.04];
                    if face == Face::Top && shading.stripes {
                        // A yellow and a white identification stripe, 2.5 mm wide.
                        if (w - 0.2 * block.width).abs() < 1.25 {
                            albedo = [0.55, 0.45, 0.08];
                        } else if (w + 0.1 * block.width).abs() < 1.25 {
                            albedo = [0.6, 0.6, 0.6];
                        }
                    }
                    // The rubber's rough skin: a micro-normal that catches the bar here and there.
                    let gu = value_noise(seed ^ 0xA5, u / 0.35, w / 0.35);
                    let gw = value_noise(seed ^ 0x5A, u / 0.35, w / 0.35);
                    let micro = n + 0.25 * (gu * block.axis_length + gw * block.axis_width);
                    (albedo, Some(micro.normalize()))
                }
            }
        }
    };
    let lift = p + n * 0.01;
    let mut diffuse = 0.0;
    let mut specular = 0.0;
    for light in &shading.lights {
        if scene.blocked(&lift, light) {
            continue;
        }
        let e = shading.irradiance_from(light, &p, &n) * shading.norm;
        diffuse += e;
        if let Some(micro) = rough {
            let l = (light - p).normalize();
            let h = (l + view).normalize();
            let lobe = micro.dot(&h).max(0.0).powf(SHININESS);
            specular += shading.glint * (SHININESS + 8.0) / (8.0 * std::f64::consts::PI) * lobe * e;
        }
    }
    albedo.map(|a| a * (diffuse + AMBIENT) + specular)
}

/// A smooth pseudo-random field in −1…1 of the seed, unit cells.
fn value_noise(seed: u64, x: f64, y: f64) -> f64 {
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
    let (ix, iy) = (x0 as i64, y0 as i64);
    let v = |dx: i64, dy: i64| lattice(seed, ix + dx, iy + dy);
    let top = v(0, 0) + sx * (v(1, 0) - v(0, 0));
    let bottom = v(0, 1) + sx * (v(1, 1) - v(0, 1));
    top + sy * (bottom - top)
}

/// A hash of a lattice point to −1…1 (splitmix64).
fn lattice(seed: u64, x: i64, y: i64) -> f64 {
    let mut z = seed
        ^ (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}
