//! Scene geometry of the synthetic camera: the belt plane seen from the camera, rectangular
//! blocks standing on it (tread pieces and debris), profiled treads standing in for pieces
//! ([`super::profiled`]), and exact ray casting against them all.
//! Everything is in the depth camera's frame (x right, y down, z forward), millimetres.

use nalgebra::Vector3;

/// Where the belt is relative to the camera: an orthonormal frame on the belt surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeltPose {
    /// The point of the belt straight below the camera (foot of the perpendicular).
    pub origin: Vector3<f64>,
    /// Unit vector along the belt's running direction.
    pub running: Vector3<f64>,
    /// Unit vector across the belt.
    pub across: Vector3<f64>,
    /// Unit normal of the belt, pointing up towards the camera.
    pub normal: Vector3<f64>,
}

impl BeltPose {
    /// A belt `distance_mm` below the camera (perpendicular distance), the camera tilted by
    /// `tilt_x_deg` about its x axis and `tilt_y_deg` about its y axis, and the belt's running
    /// direction turned by `camera_yaw_deg` from the image's x axis.
    pub fn new(distance_mm: f64, tilt_x_deg: f64, tilt_y_deg: f64, camera_yaw_deg: f64) -> Self {
        let rotation =
            nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), tilt_x_deg.to_radians())
                * nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), tilt_y_deg.to_radians())
                * nalgebra::Rotation3::from_axis_angle(
                    &Vector3::z_axis(),
                    camera_yaw_deg.to_radians(),
                );
        // Untilted, the belt's running direction is image +x, "across" is image −y (so the frame
        // is right-handed with the normal towards the camera, −z).
        let running = rotation * Vector3::new(1.0, 0.0, 0.0);
        let across = rotation * Vector3::new(0.0, -1.0, 0.0);
        let normal = rotation * Vector3::new(0.0, 0.0, -1.0);
        Self {
            origin: -distance_mm * normal,
            running,
            across,
            normal,
        }
    }

    /// The camera-frame point at belt coordinates (`along`, `across`) and `height` above the belt.
    pub fn point(&self, along: f64, across: f64, height: f64) -> Vector3<f64> {
        self.origin + along * self.running + across * self.across + height * self.normal
    }

    /// Perpendicular distance from the camera to the belt, mm.
    pub fn distance_mm(&self) -> f64 {
        -self.origin.dot(&self.normal)
    }
}

/// What a block is, for colour and for ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BlockKind {
    /// A tread piece to be measured.
    Piece,
    /// Belt debris: crumbs of rubber, too small and low to be a piece.
    Debris,
}

/// A rectangular block standing on the belt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Block {
    /// Piece or debris.
    pub kind: BlockKind,
    /// Caller's identifier (the piece number in a conveyor sequence).
    pub id: u32,
    /// Centre of the bottom face, camera frame.
    pub base_center: Vector3<f64>,
    /// Unit vector along the block's length.
    pub axis_length: Vector3<f64>,
    /// Unit vector along the block's width.
    pub axis_width: Vector3<f64>,
    /// Unit vector along the block's thickness (the belt normal).
    pub axis_up: Vector3<f64>,
    /// Length, mm.
    pub length: f64,
    /// Width, mm.
    pub width: f64,
    /// Thickness (height above the belt), mm.
    pub thickness: f64,
}

impl Block {
    /// A block on `belt` centred at belt coordinates (`along`, `across`), turned by `yaw_deg`
    /// from the running direction.
    #[allow(clippy::too_many_arguments)]
    pub fn on_belt(
        belt: &BeltPose,
        kind: BlockKind,
        id: u32,
        along: f64,
        across: f64,
        yaw_deg: f64,
        length: f64,
        width: f64,
        thickness: f64,
    ) -> Self {
        let (sin, cos) = yaw_deg.to_radians().sin_cos();
        Self {
            kind,
            id,
            base_center: belt.point(along, across, 0.0),
            axis_length: cos * belt.running + sin * belt.across,
            axis_width: -sin * belt.running + cos * belt.across,
            axis_up: belt.normal,
            length,
            width,
            thickness,
        }
    }

    /// The block with the vertical face whose outward normal points most along `toward`
    /// moved outward by `mm` (the opposite face stays): a block grown on one side.
    pub fn grown_towards(&self, toward: &Vector3<f64>, mm: f64) -> Self {
        let faces = [
            (self.axis_length, true),
            (-self.axis_length, true),
            (self.axis_width, false),
            (-self.axis_width, false),
        ];
        let (normal, along_length) = faces
            .into_iter()
            .max_by(|a, b| a.0.dot(toward).total_cmp(&b.0.dot(toward)))
            .unwrap_or((self.axis_length, true));
        let mut grown = *self;
        if along_length {
            grown.length += mm;
        } else {
            grown.width += mm;
        }
        grown.base_center += normal * (mm / 2.0);
        grown
    }

    /// The eight corners, bottom four then top four.
    pub fn corners(&self) -> [Vector3<f64>; 8] {
        let mut corners = [Vector3::zeros(); 8];
        for (i, corner) in corners.iter_mut().enumerate() {
            let sl = if i & 1 == 0 { -0.5 } else { 0.5 };
            let sw = if i & 2 == 0 { -0.5 } else { 0.5 };
            let h = if i & 4 == 0 { 0.0 } else { self.thickness };
            *corner = self.base_center
                + sl * self.length * self.axis_length
                + sw * self.width * self.axis_width
                + h * self.axis_up;
        }
        corners
    }

    /// Ray–box intersection by the slab method in the block's own frame: the entry parameter
    /// and the face it enters through, when the ray meets the box at a parameter > `t_min`.
    fn intersect(
        &self,
        origin: &Vector3<f64>,
        dir: &Vector3<f64>,
        t_min: f64,
    ) -> Option<(f64, Face, Vector3<f64>)> {
        // Most rays pass far from a block: reject them with its bounding sphere first.
        let to_middle = self.base_center + 0.5 * self.thickness * self.axis_up - origin;
        let along = to_middle.dot(dir);
        let radius_sq = 0.25
            * (self.length * self.length
                + self.width * self.width
                + self.thickness * self.thickness);
        if to_middle.norm_squared() - along * along / dir.norm_squared() > radius_sq {
            return None;
        }
        let rel = origin - self.base_center;
        let axes = [self.axis_length, self.axis_width, self.axis_up];
        let lows = [-self.length / 2.0, -self.width / 2.0, 0.0];
        let highs = [self.length / 2.0, self.width / 2.0, self.thickness];
        let mut t_enter = f64::NEG_INFINITY;
        let mut t_exit = f64::INFINITY;
        let mut enter_axis = 0;
        let mut enter_sign = 1.0;
        for k in 0..3 {
            let o = rel.dot(&axes[k]);
            let d = dir.dot(&axes[k]);
            if d.abs() < 1e-12 {
                if o < lows[k] || o > highs[k] {
                    return None;
                }
                continue;
            }
            let (mut t0, mut t1) = ((lows[k] - o) / d, (highs[k] - o) / d);
            let mut sign = -1.0;
            if t0 > t1 {
                std::mem::swap(&mut t0, &mut t1);
                sign = 1.0;
            }
            if t0 > t_enter {
                t_enter = t0;
                enter_axis = k;
                enter_sign = sign;
            }
            t_exit = t_exit.min(t1);
            if t_enter > t_exit {
                return None;
            }
        }
        if t_enter <= t_min || !t_enter.is_finite() {
            return None;
        }
        let face = match (enter_axis, enter_sign > 0.0) {
            (2, true) => Face::Top,
            (2, false) => Face::Bottom,
            _ => Face::Side,
        };
        Some((t_enter, face, enter_sign * axes[enter_axis]))
    }
}

/// Which face of an object a ray hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Face {
    /// The belt surface.
    Belt,
    /// A block's top face.
    Top,
    /// One of a block's four vertical faces.
    Side,
    /// A block's bottom face (only seen from below, never by the camera).
    Bottom,
}

/// The nearest surface a ray meets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Ray parameter; for camera rays with direction z = 1 this is the depth z in mm.
    pub t: f64,
    /// `None` for the belt, else the index of the block in [`Scene::blocks`].
    pub block: Option<usize>,
    /// Which face was hit.
    pub face: Face,
    /// Outward unit normal at the hit.
    pub normal: Vector3<f64>,
}

impl Hit {
    /// A key that is equal for samples on the same planar surface; pixels whose samples
    /// disagree straddle an edge.
    pub fn surface_key(&self) -> u32 {
        match (self.block, self.face) {
            (None, _) => 0,
            (Some(i), Face::Top) => 1 + 2 * i as u32,
            (Some(i), _) => 2 + 2 * i as u32,
        }
    }
}

/// The belt and what stands on it.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The belt plane.
    pub belt: BeltPose,
    /// Pieces and debris, in no particular order.
    pub blocks: Vec<Block>,
    /// Profiled treads standing in for some of the blocks (whose boxes then only bound them).
    pub profiled: Vec<super::profiled::ProfiledPrism>,
}

impl Scene {
    /// The nearest hit of the ray `origin + t·dir`, t > `t_min`.
    pub fn cast(&self, origin: &Vector3<f64>, dir: &Vector3<f64>, t_min: f64) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let denom = self.belt.normal.dot(dir);
        if denom < -1e-12 {
            let t = (self.belt.origin - origin).dot(&self.belt.normal) / denom;
            if t > t_min {
                best = Some(Hit {
                    t,
                    block: None,
                    face: Face::Belt,
                    normal: self.belt.normal,
                });
            }
        }
        for (i, block) in self.blocks.iter().enumerate() {
            if let Some((t, face, normal)) = self.intersect_block(i, block, origin, dir, t_min)
                && best.is_none_or(|b| t < b.t)
            {
                best = Some(Hit {
                    t,
                    block: Some(i),
                    face,
                    normal,
                });
            }
        }
        best
    }

    /// Whether any block stands between `from` and `to` (the belt cannot occlude: it is the
    /// floor everything stands on).
    pub fn blocked(&self, from: &Vector3<f64>, to: &Vector3<f64>) -> bool {
        let dir = to - from;
        self.blocks.iter().enumerate().any(|(i, block)| {
            self.intersect_block(i, block, from, &dir, 1e-6)
                .is_some_and(|(t, _, _)| t < 1.0)
        })
    }

    /// Replaces every piece block by a profiled prism of `profile` scaled to the block's width
    /// and thickness, with its base as long as the block; the block becomes the prism's
    /// bounding box (the ends' lean moves the top off the base).
    pub fn profile_pieces(&mut self, profile: &super::profiled::TreadProfile) {
        use super::profiled::{PrismPose, ProfiledPrism};
        for (i, block) in self.blocks.iter_mut().enumerate() {
            if block.kind != BlockKind::Piece {
                continue;
            }
            let scaled = profile.scaled(
                block.width / profile.base_width_mm(),
                block.thickness / profile.max_thickness_mm(),
            );
            let pose = PrismPose {
                origin: block.base_center,
                axes: [block.axis_length, block.axis_width, block.axis_up],
            };
            let (prism, bounds) = ProfiledPrism::new(i, pose, block.length, &scaled);
            block.length = bounds.along[1] - bounds.along[0];
            block.width = bounds.across[1] - bounds.across[0];
            block.thickness = bounds.top;
            block.base_center += block.axis_length * ((bounds.along[0] + bounds.along[1]) / 2.0)
                + block.axis_width * ((bounds.across[0] + bounds.across[1]) / 2.0);
            self.profiled.push(prism);
        }
    }

    /// Block `i`'s entry: its profiled prism's when it has one, else its box's.
    fn intersect_block(
        &self,
        i: usize,
        block: &Block,
        origin: &Vector3<f64>,
        dir: &Vector3<f64>,
        t_min: f64,
    ) -> Option<(f64, Face, Vector3<f64>)> {
        use super::profiled::PrismFace;
        match self.profiled.iter().find(|p| p.block == i) {
            Some(prism) => prism
                .intersect(origin, dir, t_min)
                .map(|(t, face, normal)| {
                    let face = match face {
                        PrismFace::Top => Face::Top,
                        PrismFace::Side => Face::Side,
                        PrismFace::Bottom => Face::Bottom,
                    };
                    (t, face, normal)
                }),
            None => block.intersect(origin, dir, t_min),
        }
    }
}
