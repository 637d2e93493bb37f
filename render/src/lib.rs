//! playtable's off-screen renderer: wgpu on a real GPU or on Mesa's software rasterizers
//! (lavapipe, llvmpipe).
//!
//! It knows meshes, materials and cameras, not physics: callers describe a frame as a list of
//! [`Item`]s (shape, world transform, material) and [`CameraSpec`]s, and get back RGB and
//! linear depth per camera.

mod background;
mod camera;
mod gpu;
pub mod mesh;

pub use camera::{CameraSpec, Intrinsics, Lens};
pub use gpu::{AdapterIdentity, Renderer};

/// Errors of the renderer.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// wgpu found no adapter at all.
    #[error(
        "no graphics adapter found ({0}). On a machine without a GPU install Mesa's software drivers: \
         `apt-get install libvulkan1 mesa-vulkan-drivers` (Vulkan, preferred) or \
         `apt-get install libegl1 libgl1-mesa-dri` (GL); `scripts/setup.sh` does this"
    )]
    NoAdapter(String),
    /// `WGPU_BACKEND` names a backend wgpu does not know.
    #[error("{0}")]
    BackendEnv(String),
    /// The adapter refused to create a device.
    #[error("cannot create a device on {adapter}: {message}")]
    Device {
        /// Adapter name.
        adapter: String,
        /// wgpu's message.
        message: String,
    },
    /// A camera is unusable.
    #[error("camera {index}: {message}")]
    Camera {
        /// Index in the list passed to `render`.
        index: usize,
        /// What is wrong.
        message: String,
    },
    /// Reading an image back failed.
    #[error("reading the image back failed: {0}")]
    Readback(String),
}

/// The shape of an item.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// Full extents.
    Box([f32; 3]),
    /// Radius and length along local z.
    Cylinder {
        /// Radius.
        radius: f32,
        /// Length.
        length: f32,
    },
    /// Radius.
    Sphere(f32),
    /// Radius and length of the straight part along local z.
    Capsule {
        /// Radius.
        radius: f32,
        /// Length.
        length: f32,
    },
    /// A mesh registered with [`Renderer::add_mesh`].
    Mesh(MeshId),
}

/// Handle of a registered triangle mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct MeshId(pub(crate) usize);

/// A procedural surface pattern that modulates the colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Pattern {
    /// Flat colour.
    #[default]
    Plain,
    /// Wood grain.
    Wood,
    /// The floor's 0.5 m checker.
    Checker,
}

/// Colour and pattern of an item.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Linear RGBA in 0-1.
    pub color: [f32; 4],
    /// Pattern.
    pub pattern: Pattern,
}

/// One thing to draw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Item {
    /// Shape.
    pub shape: Shape,
    /// Column-major 4x4 transform from the shape's frame to the world.
    pub world_from_item: [f32; 16],
    /// Material.
    pub material: Material,
    /// How often the item moves, which decides when it is drawn: see [`Layer`].
    pub layer: Layer,
}

/// How often an item moves. A camera draws its fixed items first, then its resting ones,
/// then its moving ones (so a depth tie goes to the earlier layer), and a camera that has
/// not moved keeps the image of its first layers for as long as they look the same, drawing
/// only the rest over it, with the same bits as drawing everything (`background.rs`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Layer {
    /// Never moves: the floor, the desk's body, the robot's base.
    Fixed,
    /// Moves now and then and lies still in between: the desk's parts, the blocks. Drawn at
    /// its transform rounded to [`RESTING_GRID`], so that a body at rest, which the solver
    /// nudges in its last bits every step, keeps the same image.
    Resting,
    /// Moves nearly every frame: the robot's arm and fingers.
    Moving,
}

/// The step (m for translations, unitless for the rotation part) a [`Layer::Resting`]
/// item's transform is rounded to before drawing: 0.1 mm, well under a pixel of either of
/// CALVIN's cameras (about 4 mm at the desk for the static one, 1 mm at 5 cm for the
/// gripper's).
pub const RESTING_GRID: f32 = 1e-4;

/// One camera's output.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// RGB, 8 bits per channel, rows top to bottom (H x W x 3).
    pub rgb: Vec<u8>,
    /// Depth in metres along the optical axis (eye-space z, CALVIN's convention), H x W;
    /// the far plane where nothing was drawn.
    pub depth: Vec<f32>,
}

/// One world's frame for [`Renderer::render_many`]: what to draw, from where, how lit.
#[derive(Debug, Clone, Copy)]
pub struct View<'a> {
    /// What to draw.
    pub items: &'a [Item],
    /// The cameras, each giving one frame.
    pub cameras: &'a [CameraSpec],
    /// The lighting.
    pub lighting: Lighting,
}

/// What one render call drew and where its wall time went, stage by stage
/// ([`Renderer::last_stats`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RenderStats {
    /// Items turned into mesh instances (model and normal matrices) and uploaded.
    pub prepare: std::time::Duration,
    /// Camera uniforms written, render passes and copies recorded.
    pub encode: std::time::Duration,
    /// The command buffer submitted.
    pub submit: std::time::Duration,
    /// Waiting for the GPU (on a software rasterizer: the rasterizing itself) and for the
    /// readback buffer to map.
    pub wait: std::time::Duration,
    /// The mapped pixels copied out into RGB and depth arrays.
    pub copy_out: std::time::Duration,
    /// Triangles drawn, over all cameras.
    pub triangles: u64,
    /// Draw calls, over all cameras.
    pub draws: u64,
    /// Cameras that drew only their moving items, over the kept image of their fixed ones.
    pub kept: u64,
}

/// The fixed lighting: one directional light plus ambient.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lighting {
    /// Direction toward the light, world frame (need not be unit length).
    pub toward_light: [f32; 3],
    /// Share of ambient light, 0-1; the rest is Lambertian.
    pub ambient: f32,
}

impl Default for Lighting {
    /// From above, in front of and to the right of the robot.
    fn default() -> Self {
        Lighting {
            toward_light: [0.4, -0.5, 1.0],
            ambient: 0.45,
        }
    }
}
