//! Pinhole cameras: pose, intrinsics, view and projection matrices.

use glam::{Mat4, Vec3, Vec4};

/// A camera: image size, vertical field of view, clip planes and pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraSpec {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Vertical field of view in degrees.
    pub fov_y_deg: f32,
    /// Near plane (m).
    pub near: f32,
    /// Far plane (m).
    pub far: f32,
    /// Eye position, world frame.
    pub eye: [f32; 3],
    /// Viewing direction, world frame.
    pub forward: [f32; 3],
    /// Up direction (need not be orthogonal to `forward`).
    pub up: [f32; 3],
}

/// Image size, field of view and clip planes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lens {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Vertical field of view in degrees.
    pub fov_y_deg: f32,
    /// Near plane (m).
    pub near: f32,
    /// Far plane (m).
    pub far: f32,
}

impl Lens {
    /// A lens from its numbers.
    pub fn new(width: u32, height: u32, fov_y_deg: f32, near: f32, far: f32) -> Lens {
        Lens {
            width,
            height,
            fov_y_deg,
            near,
            far,
        }
    }
}

/// Pinhole intrinsics in pixels (principal point at the image centre).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x (px).
    pub fx: f32,
    /// Focal length along y (px).
    pub fy: f32,
    /// Principal point x (px).
    pub cx: f32,
    /// Principal point y (px).
    pub cy: f32,
}

impl CameraSpec {
    /// A camera looking from `eye` at `target`, as OpenGL's look-at.
    pub fn look_at(lens: Lens, eye: [f32; 3], target: [f32; 3], up: [f32; 3]) -> Self {
        let forward = (Vec3::from(target) - Vec3::from(eye)).to_array();
        CameraSpec::looking(lens, eye, forward, up)
    }

    /// A camera at `eye` looking along `forward`.
    pub fn looking(lens: Lens, eye: [f32; 3], forward: [f32; 3], up: [f32; 3]) -> Self {
        let Lens {
            width,
            height,
            fov_y_deg,
            near,
            far,
        } = lens;
        CameraSpec {
            width,
            height,
            fov_y_deg,
            near,
            far,
            eye,
            forward,
            up,
        }
    }

    /// Why this camera cannot be used, if it cannot.
    pub fn problem(&self) -> Option<String> {
        if self.width == 0 || self.height == 0 {
            return Some("image size must be at least 1x1".into());
        }
        if !(self.fov_y_deg > 0.0 && self.fov_y_deg < 180.0) {
            return Some(format!(
                "field of view must be in (0, 180) degrees, got {}",
                self.fov_y_deg
            ));
        }
        if !(self.near > 0.0 && self.far > self.near) {
            return Some("expected 0 < near < far".into());
        }
        let f = Vec3::from(self.forward);
        let u = Vec3::from(self.up);
        if !f.is_finite()
            || !u.is_finite()
            || f.length() < 1e-9
            || f.normalize().cross(u).length() < 1e-6
        {
            return Some("forward must be non-zero and not parallel to up".into());
        }
        None
    }

    /// World-to-camera transform (right-handed, looking down -z, y up).
    pub fn view(&self) -> Mat4 {
        // OpenGL look-at: right = forward x up, true up = right x forward.
        let f = Vec3::from(self.forward).normalize();
        let r = f.cross(Vec3::from(self.up)).normalize();
        let u = r.cross(f);
        let e = Vec3::from(self.eye);
        Mat4::from_cols(
            Vec4::new(r.x, u.x, -f.x, 0.0),
            Vec4::new(r.y, u.y, -f.y, 0.0),
            Vec4::new(r.z, u.z, -f.z, 0.0),
            Vec4::new(-r.dot(e), -u.dot(e), f.dot(e), 1.0),
        )
    }

    /// Camera-to-clip transform (wgpu depth range 0-1).
    pub fn projection(&self) -> Mat4 {
        let f = 1.0 / (0.5 * self.fov_y_deg.to_radians()).tan();
        let aspect = self.width as f32 / self.height as f32;
        let (n, fa) = (self.near, self.far);
        Mat4::from_cols(
            Vec4::new(f / aspect, 0.0, 0.0, 0.0),
            Vec4::new(0.0, f, 0.0, 0.0),
            Vec4::new(0.0, 0.0, fa / (n - fa), -1.0),
            Vec4::new(0.0, 0.0, n * fa / (n - fa), 0.0),
        )
    }

    /// Pixel intrinsics.
    pub fn intrinsics(&self) -> Intrinsics {
        let fy = 0.5 * self.height as f32 / (0.5 * self.fov_y_deg.to_radians()).tan();
        Intrinsics {
            fx: fy,
            fy,
            cx: 0.5 * self.width as f32,
            cy: 0.5 * self.height as f32,
        }
    }

    /// The view frustum's six planes, for culling.
    pub(crate) fn frustum(&self) -> Frustum {
        let ty = (0.5 * self.fov_y_deg.to_radians()).tan();
        let tx = ty * self.width as f32 / self.height as f32;
        Frustum {
            view: self.view(),
            near: self.near,
            far: self.far,
            tx,
            ty,
            norm_x: (1.0 + tx * tx).sqrt().recip(),
            norm_y: (1.0 + ty * ty).sqrt().recip(),
        }
    }

    /// The pixel (column, row; top-left origin, pixel centres at .5) a world point projects to,
    /// and its depth along the optical axis.
    pub fn project(&self, p: [f32; 3]) -> Option<([f32; 2], f32)> {
        let c = self.view().transform_point3(Vec3::from(p));
        if c.z >= 0.0 {
            return None;
        }
        let k = self.intrinsics();
        let depth = -c.z;
        Some((
            [k.cx + k.fx * c.x / depth, k.cy - k.fy * c.y / depth],
            depth,
        ))
    }
}

/// A camera's view frustum (from [`CameraSpec::frustum`]).
pub(crate) struct Frustum {
    view: Mat4,
    near: f32,
    far: f32,
    /// Tangents of the horizontal and vertical half angles.
    tx: f32,
    ty: f32,
    /// `1 / sqrt(1 + t^2)`: turns `|x| - depth * t` into a distance from a side plane.
    norm_x: f32,
    norm_y: f32,
}

impl Frustum {
    /// How far outside a plane a point must be for culling to trust it (metres): far above
    /// f32 rounding of points a few metres from the eye.
    const MARGIN: f32 = 1e-3;

    /// Whether any of a box (world centre, and the vectors from its centre to the middles
    /// of three adjacent faces) may be inside the frustum. False only when all of it is
    /// outside one of the six planes by [`Frustum::MARGIN`], so a box it refuses holds
    /// nothing the camera would draw a fragment of. Testing a box rather than a sphere around
    /// it refuses long thin items (the arm's links) that only pass beside the view.
    pub(crate) fn may_see(&self, centre: Vec3, axes: &[Vec3; 3]) -> bool {
        let c = self.view.transform_point3(centre);
        let a = axes.map(|v| self.view.transform_vector3(v));
        // A plane's distance outside, `n . p + d`, is least over the box at its centre less
        // `sum |n . a|`. In view space depth is -z, and a side plane's distance is
        // `(±x - depth t) / sqrt(1 + t^2)`.
        let least = |n: Vec3, d: f32| n.dot(c) + d - a.iter().map(|v| n.dot(*v).abs()).sum::<f32>();
        let (tx, ty) = (self.tx, self.ty);
        let outside = [
            least(Vec3::Z, self.near),
            least(-Vec3::Z, -self.far),
            least(Vec3::new(1.0, 0.0, tx), 0.0) * self.norm_x,
            least(Vec3::new(-1.0, 0.0, tx), 0.0) * self.norm_x,
            least(Vec3::new(0.0, 1.0, ty), 0.0) * self.norm_y,
            least(Vec3::new(0.0, -1.0, ty), 0.0) * self.norm_y,
        ];
        outside.iter().all(|o| *o <= Self::MARGIN)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calvin_static_camera_focal_length() {
        // Spec 3.3: 200x200, fov 10°, focal length 1143.0 px.
        let c = CameraSpec::look_at(
            Lens::new(200, 200, 10.0, 0.01, 10.0),
            [2.87, -2.17, 2.56],
            [0.0, 0.0, 0.4],
            [0.4, 0.23, 0.89],
        );
        assert!(
            (c.intrinsics().fx - 1143.0).abs() < 0.5,
            "{:?}",
            c.intrinsics()
        );
        let g = CameraSpec::look_at(
            Lens::new(84, 84, 75.0, 0.01, 2.0),
            [0.0; 3],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, -1.0],
        );
        assert!(
            (g.intrinsics().fx - 54.74).abs() < 0.05,
            "{:?}",
            g.intrinsics()
        );
    }

    /// An axis-aligned box as [`Frustum::may_see`] takes it (world centre, half extents).
    fn aligned(centre: Vec3, half: Vec3) -> (Vec3, [Vec3; 3]) {
        (centre, [half * Vec3::X, half * Vec3::Y, half * Vec3::Z])
    }

    #[test]
    fn a_box_is_seen_unless_wholly_outside_one_plane() {
        let c = CameraSpec::look_at(
            Lens::new(40, 20, 60.0, 0.1, 5.0),
            [0.0; 3],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
        );
        let f = c.frustum();
        let sees = |(centre, axes): (Vec3, [Vec3; 3])| f.may_see(centre, &axes);
        let cube = |x: f32, y: f32, z: f32, h: f32| aligned(Vec3::new(x, y, z), Vec3::splat(h));
        // In front; behind the eye; beyond the far plane; nearer than the near plane.
        assert!(sees(cube(2.0, 0.0, 0.0, 0.1)));
        assert!(!sees(cube(-1.0, 0.0, 0.0, 0.5)));
        assert!(!sees(cube(5.5, 0.0, 0.0, 0.4)));
        assert!(sees(cube(5.5, 0.0, 0.0, 0.6)));
        assert!(!sees(cube(0.02, 0.0, 0.0, 0.01)));
        // The vertical half angle is 30 degrees. A cube of half size 0.1 at depth 2 keeps a
        // corner inside the top plane while its lower far corners (depth 2.1, where the plane
        // is at z = 1.212) are under it: up to a centre at z = 1.312.
        assert!(sees(cube(2.0, 0.0, 1.30, 0.1)));
        assert!(!sees(cube(2.0, 0.0, 1.32, 0.1)));
        // The image is twice as wide, so the side planes are wider (tan = 1.155; at depth
        // 2.1 the plane is at y = -2.425).
        assert!(sees(cube(2.0, -2.5, 0.0, 0.1)));
        assert!(!sees(cube(2.0, -2.55, 0.0, 0.1)));
        // A long thin bar across the view just above it: the sphere around it reaches into
        // the frustum, the bar does not.
        let bar = aligned(Vec3::new(2.0, 0.0, 1.3), Vec3::new(0.02, 1.0, 0.02));
        assert!(!sees(bar));
        let sphere_gap = (c.view().transform_point3(bar.0).y - 2.0 * f.ty) * f.norm_y;
        assert!(
            sphere_gap < Vec3::new(0.02, 1.0, 0.02).length(),
            "{sphere_gap}"
        );
        // The same bar turned a quarter turn about the view axis (x) stands across the middle
        // of the view; turned an eighth, it leans into the view from above.
        let standing = aligned(Vec3::new(2.0, 0.0, 1.3), Vec3::new(0.02, 0.02, 1.0));
        let s = std::f32::consts::FRAC_1_SQRT_2;
        let leaning = (
            Vec3::new(2.0, 0.0, 1.3),
            [
                Vec3::new(0.02, 0.0, 0.0),
                Vec3::new(0.0, s, s),
                Vec3::new(0.0, -0.02 * s, 0.02 * s),
            ],
        );
        assert!(sees(leaning));
        assert!(sees(standing));
    }

    #[test]
    fn target_projects_to_the_centre() {
        let c = CameraSpec::look_at(
            Lens::new(200, 200, 10.0, 0.01, 10.0),
            [2.0, -2.0, 2.0],
            [0.0, 0.0, 0.4],
            [0.0, 0.0, 1.0],
        );
        let (px, d) = c.project([0.0, 0.0, 0.4]).unwrap();
        assert!(
            (px[0] - 100.0).abs() < 1e-3 && (px[1] - 100.0).abs() < 1e-3,
            "{px:?}"
        );
        assert!((d - Vec3::new(2.0, -2.0, 1.6).length()).abs() < 1e-4);
        assert!(c.problem().is_none());
        let mut bad = c;
        bad.up = bad.forward;
        assert!(bad.problem().is_some());
    }
}
