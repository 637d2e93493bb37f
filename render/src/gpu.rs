//! The wgpu device, pipeline, meshes, per-camera render targets and the shared readback.

use std::collections::BTreeMap;
use std::sync::mpsc;
use std::time::Instant;

use bytemuck::{Pod, Zeroable};
use glam::{Mat3, Mat4};
use wgpu::util::DeviceExt;

use crate::background::{Background, Kept, Plan};
use crate::mesh::{MeshData, Vertex};
use crate::{
    CameraSpec, Frame, Item, Layer, Lighting, MeshId, Pattern, RenderError, RenderStats, Shape,
    View, RESTING_GRID,
};

pub(crate) const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
pub(crate) const LINEAR_DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Uint;
pub(crate) const Z_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// Which adapter renders: recorded with every image, because images differ between rasterizers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AdapterIdentity {
    /// Adapter name, e.g. `llvmpipe (LLVM 15.0.6, 256 bits)`.
    pub name: String,
    /// Backend: `vulkan`, `gl`, `metal`, `dx12`.
    pub backend: String,
    /// Driver name, e.g. `llvmpipe`.
    pub driver: String,
    /// Driver details, e.g. `Mesa 22.3.6`.
    pub driver_info: String,
    /// `cpu` for software rasterizers, else the GPU kind.
    pub device_type: String,
}

impl std::fmt::Display for AdapterIdentity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} ({}, {} {}, {})",
            self.name, self.backend, self.driver, self.driver_info, self.device_type
        )
    }
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct CameraUniform {
    view_proj: [f32; 16],
    view: [f32; 16],
    light: [f32; 4],
    _pad: [f32; 28],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Instance {
    model: [f32; 16],
    normal: [f32; 12],
    color: [f32; 4],
}

struct GpuMesh {
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    count: u32,
    /// The box (least and greatest corner) around every vertex, for culling.
    bound: (glam::Vec3, glam::Vec3),
}

/// An item as an instance of a unit mesh, with its mesh's box in the world (centre, and the
/// vectors from it to the middles of three adjacent faces).
struct Placed {
    mesh: MeshId,
    pattern: Pattern,
    layer: Layer,
    instance: Instance,
    centre: glam::Vec3,
    axes: [glam::Vec3; 3],
}

struct Targets {
    width: u32,
    height: u32,
    color: wgpu::Texture,
    linear_depth: wgpu::Texture,
    z: wgpu::Texture,
    z_view: wgpu::TextureView,
    color_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
    padded_row: u32,
    /// This camera slot's kept backgrounds (see `background.rs`): of its fixed items, and of
    /// its fixed and resting items.
    kept: [Kept; 2],
    /// Which kept image the colour and linear depth hold since the last frame, and where that
    /// frame drew over it.
    holds: Option<Holds>,
    /// Where the last frame was read back to (offset in, and number of, the readback buffer):
    /// while it is still there, a frame over the same kept image reads back only the pixels
    /// that may differ from it (`holds`' rectangle and its own), as the buffer's memory
    /// keeps the rest from one mapping to the next.
    read_at: Option<(u64, u64)>,
}

/// The colour and linear depth of a camera's targets equal the kept background of `stamp`
/// everywhere outside `dirty` (the pixels its last frame drew over it; `None`: none), so
/// putting that background back is copying `dirty` alone. z is always copied whole: wgpu
/// copies depth textures only whole.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Holds {
    stamp: u64,
    dirty: Option<Rect>,
}

/// The staging belt's buffer size: a frame's instances (112 bytes each) and uniforms fit one
/// for a few dozen worlds; a larger upload gets a buffer of its own size.
const STAGING_CHUNK: u64 = 256 * 1024;

/// Records copying `bytes` to the start of `target` through `belt`.
fn stage(
    belt: &mut wgpu::util::StagingBelt,
    encoder: &mut wgpu::CommandEncoder,
    target: &wgpu::Buffer,
    bytes: &[u8],
) {
    if let Some(size) = wgpu::BufferSize::new(bytes.len() as u64) {
        belt.write_buffer(encoder, target, 0, size)
            .copy_from_slice(bytes);
    }
}

/// Pixels `x0..x1` by `y0..y1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Rect {
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
}

/// A camera's draw calls by [`Layer`]: its fixed items', its resting items', its moving
/// items', drawn in that order.
#[derive(Default)]
struct ViewDraws {
    layers: [Vec<Draw>; 3],
}

/// Where a pass draws: colour, linear depth and z, and whether z is kept after the pass.
struct Attachments<'a> {
    color: &'a wgpu::TextureView,
    depth: &'a wgpu::TextureView,
    z: &'a wgpu::TextureView,
    keep_z: bool,
    /// Start from what the targets hold (a kept background copied in) instead of clearing.
    load: bool,
}

/// One draw call: a mesh, the pattern (pipeline) it is drawn with and the range of its
/// instances in the instance buffer.
struct Draw {
    mesh: MeshId,
    pattern: Pattern,
    instances: std::ops::Range<u32>,
}

fn pipeline_index(p: Pattern) -> usize {
    match p {
        Pattern::Plain => 0,
        Pattern::Wood => 1,
        Pattern::Checker => 2,
    }
}

/// An off-screen renderer on one wgpu device.
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    /// Pipelines for [`Pattern::Plain`], [`Pattern::Wood`], [`Pattern::Checker`].
    pipelines: [wgpu::RenderPipeline; 3],
    /// Whether a still camera keeps its first layers' image (`background.rs`): on every
    /// backend but GL, whose texture copies cannot read depth.
    keeps: bool,
    bind_layout: wgpu::BindGroupLayout,
    uniforms: Vec<(wgpu::Buffer, wgpu::BindGroup)>,
    meshes: Vec<GpuMesh>,
    capsules: BTreeMap<(u32, u32), MeshId>,
    unit_box: MeshId,
    unit_cylinder: MeshId,
    unit_sphere: MeshId,
    /// Render targets per camera slot (the n-th camera of a render call).
    targets: Vec<Targets>,
    /// One mappable buffer all cameras' pixels are copied into.
    readback: Option<wgpu::Buffer>,
    /// How many readback buffers were made: a slot's last frame is in the buffer only while
    /// it is the same one (`Targets::read_at`).
    readbacks_made: u64,
    /// The camera slots' sizes in the last render call: with another layout, slots' regions
    /// of the readback buffer move and overlap what others left there.
    read_layout: Vec<(u32, u32)>,
    instances: Option<(wgpu::Buffer, usize)>,
    /// Mapped buffers each frame's instances and camera uniforms are written into and copied
    /// from, in the frame's command buffer.
    belt: wgpu::util::StagingBelt,
    identity: AdapterIdentity,
    lighting: Lighting,
    timings: RenderStats,
}

/// The names `WGPU_BACKEND` may list (comma-separated), as wgpu reads them.
const BACKEND_NAMES: [&str; 11] = [
    "vulkan", "vk", "dx12", "d3d12", "metal", "mtl", "opengl", "gles", "gl", "webgpu", "noop",
];

/// wgpu skips a `WGPU_BACKEND` name it does not know with a log line nobody sees, and then
/// finds no adapter; name the variable as the cause instead.
fn check_backend_env() -> Result<(), RenderError> {
    let Some(value) = std::env::var_os("WGPU_BACKEND") else {
        return Ok(());
    };
    let value = value.to_string_lossy();
    let unknown: Vec<&str> = value
        .split(',')
        .map(str::trim)
        .filter(|b| !BACKEND_NAMES.contains(&b.to_lowercase().as_str()))
        .collect();
    if unknown.is_empty() {
        Ok(())
    } else {
        Err(RenderError::BackendEnv(format!(
            "WGPU_BACKEND={value} names {}, which wgpu does not know: expected a comma-separated list of {}, or leave it unset",
            unknown
                .iter()
                .map(|b| format!("`{b}`"))
                .collect::<Vec<_>>()
                .join(", "),
            BACKEND_NAMES.join(", ")
        )))
    }
}

fn align(n: u32, to: u32) -> u32 {
    n.div_ceil(to) * to
}

impl Renderer {
    /// Opens the best adapter wgpu finds (`WGPU_BACKEND=vulkan|gl` forces a backend).
    pub fn new() -> Result<Renderer, RenderError> {
        check_backend_env()?;
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
            apply_limit_buckets: false,
        }))
        .map_err(|e| RenderError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let identity = AdapterIdentity {
            name: info.name.clone(),
            backend: info.backend.to_string(),
            driver: info.driver.clone(),
            driver_info: info.driver_info.clone(),
            device_type: format!("{:?}", info.device_type).to_lowercase(),
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("playtable"),
            required_features: wgpu::Features::empty(),
            required_limits:
                wgpu::Limits::downlevel_webgl2_defaults().using_resolution(adapter.limits()),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| RenderError::Device {
            adapter: identity.name.clone(),
            message: e.to_string(),
        })?;

        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("playtable shader"),
            source: wgpu::ShaderSource::Wgsl(include_str!("shader.wgsl").into()),
        });
        let bind_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("camera"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("playtable"),
            bind_group_layouts: &[Some(&bind_layout)],
            immediate_size: 0,
        });
        let instance_attrs = wgpu::vertex_attr_array![
            2 => Float32x4, 3 => Float32x4, 4 => Float32x4, 5 => Float32x4,
            6 => Float32x4, 7 => Float32x4, 8 => Float32x4, 9 => Float32x4
        ];
        let vertex_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
        // One pipeline per pattern, in `Pattern` order (see the shader's PATTERN).
        let pipeline_for = |pattern: f64| {
            let constants = [("PATTERN", pattern)];
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some("playtable"),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some(if pattern == 0.0 { "vs_plain" } else { "vs" }),
                    compilation_options: Default::default(),
                    buffers: &[
                        Some(wgpu::VertexBufferLayout {
                            array_stride: std::mem::size_of::<Vertex>() as u64,
                            step_mode: wgpu::VertexStepMode::Vertex,
                            attributes: &vertex_attrs,
                        }),
                        Some(wgpu::VertexBufferLayout {
                            array_stride: std::mem::size_of::<Instance>() as u64,
                            step_mode: wgpu::VertexStepMode::Instance,
                            attributes: &instance_attrs,
                        }),
                    ],
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    front_face: wgpu::FrontFace::Ccw,
                    // Back faces are culled (as pybullet does), so a camera inside its own link's
                    // visual box sees out of it.
                    cull_mode: Some(wgpu::Face::Back),
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: Z_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: Default::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some(if pattern == 0.0 { "fs_plain" } else { "fs" }),
                    compilation_options: wgpu::PipelineCompilationOptions {
                        constants: &constants,
                        ..Default::default()
                    },
                    targets: &[
                        Some(wgpu::ColorTargetState {
                            format: COLOR_FORMAT,
                            blend: None,
                            write_mask: wgpu::ColorWrites::ALL,
                        }),
                        Some(wgpu::ColorTargetState {
                            format: LINEAR_DEPTH_FORMAT,
                            blend: None,
                            write_mask: wgpu::ColorWrites::ALL,
                        }),
                    ],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let pipelines = [pipeline_for(0.0), pipeline_for(1.0), pipeline_for(2.0)];
        let belt = wgpu::util::StagingBelt::new(device.clone(), STAGING_CHUNK);
        let mut r = Renderer {
            device,
            queue,
            pipelines,
            keeps: info.backend != wgpu::Backend::Gl,
            bind_layout,
            uniforms: Vec::new(),
            meshes: Vec::new(),
            capsules: BTreeMap::new(),
            unit_box: MeshId(0),
            unit_cylinder: MeshId(0),
            unit_sphere: MeshId(0),
            targets: Vec::new(),
            readback: None,
            readbacks_made: 0,
            read_layout: Vec::new(),
            instances: None,
            belt,
            identity,
            lighting: Lighting::default(),
            timings: RenderStats::default(),
        };
        r.unit_box = r.add_mesh(&MeshData::unit_box());
        r.unit_cylinder = r.add_mesh(&MeshData::unit_cylinder(20));
        r.unit_sphere = r.add_mesh(&MeshData::capsule(1.0, 0.0, 10, 20));
        Ok(r)
    }

    /// The adapter in use.
    pub fn identity(&self) -> &AdapterIdentity {
        &self.identity
    }

    /// Replaces the lighting.
    pub fn set_lighting(&mut self, lighting: Lighting) {
        self.lighting = lighting;
    }

    /// Uploads a triangle mesh for [`Shape::Mesh`].
    pub fn add_mesh(&mut self, mesh: &MeshData) -> MeshId {
        let vertices = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("vertices"),
                contents: bytemuck::cast_slice(&mesh.vertices),
                usage: wgpu::BufferUsages::VERTEX,
            });
        let indices = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("indices"),
                contents: bytemuck::cast_slice(&mesh.indices),
                usage: wgpu::BufferUsages::INDEX,
            });
        let (lo, hi) = mesh.vertices.iter().fold(
            (glam::Vec3::splat(f32::MAX), glam::Vec3::splat(f32::MIN)),
            |(lo, hi), v| {
                let p = glam::Vec3::from(v.position);
                (lo.min(p), hi.max(p))
            },
        );
        let bound = if mesh.vertices.is_empty() {
            (glam::Vec3::ZERO, glam::Vec3::ZERO)
        } else {
            (lo, hi)
        };
        self.meshes.push(GpuMesh {
            vertices,
            indices,
            count: mesh.indices.len() as u32,
            bound,
        });
        MeshId(self.meshes.len() - 1)
    }

    /// The mesh and the scale that turn a shape into a unit mesh instance.
    fn mesh_for(&mut self, shape: &Shape) -> (MeshId, [f32; 3]) {
        match *shape {
            Shape::Box(s) => (self.unit_box, s),
            Shape::Cylinder { radius, length } => (self.unit_cylinder, [radius, radius, length]),
            Shape::Sphere(r) => (self.unit_sphere, [r, r, r]),
            Shape::Capsule { radius, length } => {
                let key = (radius.to_bits(), length.to_bits());
                let id = match self.capsules.get(&key) {
                    Some(id) => *id,
                    None => {
                        let id = self.add_mesh(&MeshData::capsule(radius, length, 10, 20));
                        self.capsules.insert(key, id);
                        id
                    }
                };
                (id, [1.0, 1.0, 1.0])
            }
            Shape::Mesh(id) => (id, [1.0, 1.0, 1.0]),
        }
    }

    /// The render targets of camera slot `slot` (the slot-th camera of a render call), made
    /// or remade at this size.
    fn target_slot(&mut self, slot: usize, width: u32, height: u32) {
        if self
            .targets
            .get(slot)
            .is_some_and(|t| (t.width, t.height) == (width, height))
        {
            return;
        }
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let tex = |format, usage, label| {
            self.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        // COPY_DST: a kept background is copied in (`background.rs`).
        let rw = wgpu::TextureUsages::RENDER_ATTACHMENT
            | wgpu::TextureUsages::COPY_SRC
            | wgpu::TextureUsages::COPY_DST;
        let color = tex(COLOR_FORMAT, rw, "color");
        let linear_depth = tex(LINEAR_DEPTH_FORMAT, rw, "linear depth");
        let z = tex(
            Z_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_DST,
            "z",
        );
        let targets = Targets {
            width,
            height,
            color_view: color.create_view(&Default::default()),
            depth_view: linear_depth.create_view(&Default::default()),
            z_view: z.create_view(&Default::default()),
            color,
            linear_depth,
            z,
            padded_row: align(width * 4, wgpu::COPY_BYTES_PER_ROW_ALIGNMENT),
            kept: Default::default(),
            holds: None,
            read_at: None,
        };
        if slot < self.targets.len() {
            self.targets[slot] = targets;
        } else {
            self.targets.push(targets);
        }
    }

    /// The shared readback buffer, grown to at least `size` bytes.
    fn readback_of(&mut self, size: u64) -> &wgpu::Buffer {
        if self.readback.as_ref().is_none_or(|b| b.size() < size) {
            self.readbacks_made += 1;
            self.readback = Some(self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("readback"),
                size: size.next_power_of_two(),
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            }));
        }
        self.readback.as_ref().expect("allocated above")
    }

    fn uniform_slot(&mut self, i: usize) {
        while self.uniforms.len() <= i {
            let buf = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("camera"),
                size: std::mem::size_of::<CameraUniform>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("camera"),
                layout: &self.bind_layout,
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: buf.as_entire_binding(),
                }],
            });
            self.uniforms.push((buf, group));
        }
    }

    /// What the last render call drew and where its time went.
    pub fn last_stats(&self) -> RenderStats {
        self.timings
    }

    /// Renders `items` from every camera, lit by [`Renderer::set_lighting`]'s lighting, and
    /// reads colour and depth back.
    pub fn render(
        &mut self,
        items: &[Item],
        cameras: &[CameraSpec],
    ) -> Result<Vec<Frame>, RenderError> {
        let view = View {
            items,
            cameras,
            lighting: self.lighting,
        };
        Ok(self.render_many(&[view])?.pop().unwrap_or_default())
    }

    /// Renders several views (several worlds, each with its own cameras and lighting) in one
    /// submission with one readback, so that the fixed cost of a submission and of mapping
    /// memory is paid once for all of them. Each view's frames are exactly those
    /// [`Renderer::render`] gives for it alone. Camera errors are indexed over all views'
    /// cameras in order.
    pub fn render_many(&mut self, views: &[View<'_>]) -> Result<Vec<Vec<Frame>>, RenderError> {
        let started = Instant::now();
        for (index, c) in views.iter().flat_map(|v| v.cameras).enumerate() {
            if let Some(message) = c.problem() {
                return Err(RenderError::Camera { index, message });
            }
        }
        // Every camera of every view gets its own slot: targets, uniform, draw calls and a
        // region of the readback buffer (colour then depth, rows padded to wgpu's copy
        // alignment).
        let slots: Vec<(usize, CameraSpec)> = views
            .iter()
            .enumerate()
            .flat_map(|(v, view)| view.cameras.iter().map(move |c| (v, *c)))
            .collect();
        // Each camera draws the items it may see (a software rasterizer shades the vertices of
        // what is then clipped away), layer by layer (fixed, resting, moving), each
        // grouped by mesh in first-appearance order (so draw order is deterministic); all
        // cameras' draws in one instance buffer.
        let placed: Vec<Vec<Placed>> = views
            .iter()
            .map(|v| v.items.iter().map(|i| self.place(i)).collect())
            .collect();
        let mut flat: Vec<Instance> = Vec::new();
        let mut draws: Vec<ViewDraws> = Vec::with_capacity(slots.len());
        let mut seen_by_slot: Vec<Vec<&Placed>> = Vec::with_capacity(slots.len());
        for (v, c) in &slots {
            let frustum = c.frustum();
            let seen: Vec<&Placed> = placed[*v]
                .iter()
                .filter(|p| frustum.may_see(p.centre, &p.axes))
                .collect();
            let eye = glam::Vec3::from(c.eye);
            let mut list = ViewDraws::default();
            for (layer, into) in LAYERS.iter().zip(&mut list.layers) {
                let items = seen.iter().copied().filter(|p| p.layer == *layer);
                *into = batch(items, eye, &mut flat);
            }
            draws.push(list);
            seen_by_slot.push(seen);
        }
        let needed = flat.len().max(1);
        if self.instances.as_ref().is_none_or(|(_, cap)| *cap < needed) {
            let buf = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("instances"),
                size: (needed.next_power_of_two() * std::mem::size_of::<Instance>()) as u64,
                usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            self.instances = Some((buf, needed.next_power_of_two()));
        }
        // Uploads go through the staging belt into the frame's own command buffer: with
        // `Queue::write_buffer` wgpu submits them in a command buffer of their own, and each
        // costs lavapipe a reset of its state (see the passes below).
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("frame"),
            });
        if !flat.is_empty() {
            let (buf, _) = self.instances.as_ref().expect("allocated above");
            stage(
                &mut self.belt,
                &mut encoder,
                buf,
                bytemuck::cast_slice(&flat),
            );
        }
        let prepared = Instant::now();

        let mut offsets = Vec::with_capacity(slots.len());
        let mut size = 0u64;
        for (slot, (_, c)) in slots.iter().enumerate() {
            self.target_slot(slot, c.width, c.height);
            offsets.push(size);
            let t = &self.targets[slot];
            size += 2 * u64::from(t.padded_row) * u64::from(t.height);
        }
        self.uniform_slot(slots.len().saturating_sub(1));
        let mut plans = Vec::with_capacity(slots.len());
        let mut view_projs = Vec::with_capacity(slots.len());
        for (slot, (v, c)) in slots.iter().enumerate() {
            let l = views[*v].lighting;
            let toward = glam::Vec3::from(l.toward_light).normalize_or_zero();
            let view = c.view();
            let u = CameraUniform {
                view_proj: (c.projection() * view).to_cols_array(),
                view: view.to_cols_array(),
                light: [toward.x, toward.y, toward.z, l.ambient],
                _pad: [0.0; 28],
            };
            stage(
                &mut self.belt,
                &mut encoder,
                &self.uniforms[slot].0,
                bytemuck::bytes_of(&u),
            );
            view_projs.push(Mat4::from_cols_array(&u.view_proj));
            let t = &mut self.targets[slot];
            let size = (t.width, t.height);
            let [fixed, resting, _] = &draws[slot].layers;
            // The background of the fixed and resting items first; the one of the fixed items
            // only when that is not reused (its plan draws into it when it says Keep).
            let mut plan = [Plan::Whole; 2];
            if self.keeps {
                let key = background_key(&u, c, &[fixed, resting], &flat);
                plan[1] = t.kept[1].plan(key, &self.device, size);
                if plan[1] != Plan::Reuse {
                    let key = background_key(&u, c, &[fixed], &flat);
                    plan[0] = t.kept[0].plan(key, &self.device, size);
                }
            }
            plans.push(plan);
        }
        let layout: Vec<(u32, u32)> = slots.iter().map(|(_, c)| (c.width, c.height)).collect();
        if layout != self.read_layout {
            for t in &mut self.targets {
                t.read_at = None;
            }
            self.read_layout = layout;
        }
        self.readback_of(size.max(4));
        let readback = self.readback.as_ref().expect("allocated above");

        // Every camera's kept backgrounds first, then every camera's pass, then every
        // readback: wgpu records each render pass into command buffers of its own (the pass's
        // and one for its barriers before it) and the copies between passes into another,
        // and lavapipe pays for each command buffer (it resets its whole state for each, ~120 K
        // instructions, docs/speed.md). Grouped so, the copies of all cameras share two
        // command buffers instead of one between every two passes. The cameras' targets,
        // backgrounds and readback regions are their own, so each camera's commands keep
        // their order and the results are the same.
        // Per camera, the first layer its last pass draws (the ones before it come from a kept
        // background).
        let mut firsts = Vec::with_capacity(slots.len());
        let mut holds = Vec::with_capacity(slots.len());
        let mut read_at = Vec::with_capacity(slots.len());
        for (slot, (_, c)) in slots.iter().enumerate() {
            let t = &self.targets[slot];
            let uniform = &self.uniforms[slot].1;
            let d = &draws[slot];
            let (first, stamp) =
                self.encode_backgrounds(&mut encoder, t, plans[slot], &d.layers, uniform, c.far);
            firsts.push(first);
            // Where this frame draws over the background it copied in.
            holds.push(stamp.map(|stamp| {
                Holds {
                    stamp,
                    dirty: screen_rect(
                        seen_by_slot[slot]
                            .iter()
                            .copied()
                            .filter(|p| LAYERS[first..].contains(&p.layer)),
                        view_projs[slot],
                        (t.width, t.height),
                    ),
                }
            }));
        }
        for (slot, (_, c)) in slots.iter().enumerate() {
            let t = &self.targets[slot];
            let target = Attachments {
                color: &t.color_view,
                depth: &t.depth_view,
                z: &t.z_view,
                keep_z: false,
                load: firsts[slot] > 0,
            };
            let rest: Vec<&[Draw]> = draws[slot].layers[firsts[slot]..]
                .iter()
                .map(Vec::as_slice)
                .collect();
            self.encode_pass(&mut encoder, &target, &self.uniforms[slot].1, c.far, &rest);
        }
        for slot in 0..slots.len() {
            let t = &self.targets[slot];
            // What to read back: all of it, or over the same kept image with last frame's
            // pixels still in the buffer, only where the two frames may differ.
            let here = (offsets[slot], self.readbacks_made);
            let region = match (t.holds, holds[slot]) {
                (Some(last), Some(now)) if last.stamp == now.stamp && t.read_at == Some(here) => {
                    union(last.dirty, now.dirty)
                }
                _ => Some(Rect {
                    x0: 0,
                    y0: 0,
                    x1: t.width,
                    y1: t.height,
                }),
            };
            for (k, tex) in [&t.color, &t.linear_depth].into_iter().enumerate() {
                let Some(r) = region else { break };
                let image = offsets[slot] + k as u64 * u64::from(t.padded_row * t.height);
                encoder.copy_texture_to_buffer(
                    wgpu::TexelCopyTextureInfo {
                        texture: tex,
                        mip_level: 0,
                        origin: wgpu::Origin3d {
                            x: r.x0,
                            y: r.y0,
                            z: 0,
                        },
                        aspect: wgpu::TextureAspect::All,
                    },
                    wgpu::TexelCopyBufferInfo {
                        buffer: readback,
                        layout: wgpu::TexelCopyBufferLayout {
                            // The image's own row layout, so the rectangle lands where a
                            // whole copy would put it.
                            offset: image
                                + u64::from(r.y0) * u64::from(t.padded_row)
                                + u64::from(r.x0) * 4,
                            bytes_per_row: Some(t.padded_row),
                            rows_per_image: Some(r.y1 - r.y0),
                        },
                    },
                    wgpu::Extent3d {
                        width: r.x1 - r.x0,
                        height: r.y1 - r.y0,
                        depth_or_array_layers: 1,
                    },
                );
            }
            read_at.push(here);
        }
        for ((t, h), at) in self.targets.iter_mut().zip(holds).zip(read_at) {
            t.holds = h;
            t.read_at = Some(at);
        }
        self.belt.finish();
        let command = encoder.finish();
        let encoded = Instant::now();
        self.queue.submit([command]);
        // The belt's buffers are mapped again once this submission is done (during the wait
        // below), for the next frame.
        self.belt.recall();
        let submitted = Instant::now();
        let (tx, rx) = mpsc::channel();
        readback
            .slice(..size.max(4))
            .map_async(wgpu::MapMode::Read, move |r| {
                let _ = tx.send(r);
            });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| RenderError::Readback(e.to_string()))?
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        let waited = Instant::now();

        let mut out: Vec<Vec<Frame>> = views
            .iter()
            .map(|v| Vec::with_capacity(v.cameras.len()))
            .collect();
        {
            let data = readback
                .slice(..size.max(4))
                .get_mapped_range()
                .map_err(|e| RenderError::Readback(e.to_string()))?;
            for (slot, (v, _)) in slots.iter().enumerate() {
                let t = &self.targets[slot];
                let start = offsets[slot] as usize;
                let bytes = 2 * t.padded_row as usize * t.height as usize;
                out[*v].push(copy_out(t, &data[start..start + bytes]));
            }
        }
        readback.unmap();
        let copied = Instant::now();
        // What the cameras' last passes drew: over a kept background, only the layers after it.
        let drawn: Vec<&Draw> = draws
            .iter()
            .zip(&firsts)
            .flat_map(|(d, first)| d.layers[*first..].iter().flatten())
            .collect();
        self.timings = RenderStats {
            prepare: prepared - started,
            encode: encoded - prepared,
            submit: submitted - encoded,
            wait: waited - submitted,
            copy_out: copied - waited,
            triangles: drawn
                .iter()
                .map(|d| u64::from(self.meshes[d.mesh.0].count / 3) * d.instances.len() as u64)
                .sum(),
            draws: drawn.len() as u64,
            kept: firsts.iter().filter(|f| **f > 0).count() as u64,
        };
        Ok(out)
    }

    /// An item as an instance of a unit mesh, with its box in the world.
    fn place(&mut self, item: &Item) -> Placed {
        let (mesh, instance) = if item.layer == Layer::Resting {
            let mut snapped = *item;
            for x in &mut snapped.world_from_item {
                *x = (*x / RESTING_GRID).round() * RESTING_GRID;
            }
            self.instance(&snapped)
        } else {
            self.instance(item)
        };
        let model = Mat4::from_cols_array(&instance.model);
        let (lo, hi) = self.meshes[mesh.0].bound;
        let half = 0.5 * (hi - lo);
        let axes = [
            model.x_axis.truncate() * half.x,
            model.y_axis.truncate() * half.y,
            model.z_axis.truncate() * half.z,
        ];
        Placed {
            mesh,
            pattern: item.material.pattern,
            layer: item.layer,
            instance,
            centre: model.transform_point3(0.5 * (lo + hi)),
            axes,
        }
    }

    /// An item as an instance of a unit mesh.
    fn instance(&mut self, item: &Item) -> (MeshId, Instance) {
        let (mesh, scale) = self.mesh_for(&item.shape);
        let model = Mat4::from_cols_array(&item.world_from_item) * Mat4::from_scale(scale.into());
        let n = Mat3::from_mat4(model).inverse().transpose();
        let mut normal = [0.0f32; 12];
        for (c, col) in [n.x_axis, n.y_axis, n.z_axis].iter().enumerate() {
            normal[c * 4..c * 4 + 3].copy_from_slice(&col.to_array());
        }
        let inst = Instance {
            model: model.to_cols_array(),
            normal,
            color: item.material.color,
        };
        (mesh, inst)
    }

    /// Records what a camera's kept backgrounds need this frame (`plan`: of its fixed items,
    /// and of its fixed and resting items), and putting the newest one that applies back into
    /// its targets. Returns the first layer the camera's own pass still draws (0 when nothing
    /// was put back and the pass clears, else the layer after that background) and the stamp
    /// of the background put back.
    fn encode_backgrounds(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        t: &Targets,
        plan: [Plan; 2],
        layers: &[Vec<Draw>; 3],
        uniform: &wgpu::BindGroup,
        far: f32,
    ) -> (usize, Option<u64>) {
        let [fixed, resting, _] = layers;
        let [kept0, kept1] = [t.kept[0].background(), t.kept[1].background()];
        if let (Plan::Reuse, Some(b1)) = (plan[1], kept1) {
            return (2, Some(restore(encoder, b1, t)));
        }
        let b0 = match (plan[0], kept0) {
            (Plan::Keep, Some(b0)) => {
                self.encode_pass(encoder, &into_background(b0, false), uniform, far, &[fixed]);
                Some(b0)
            }
            (Plan::Reuse, Some(b0)) => Some(b0),
            _ => None,
        };
        match ((plan[1], kept1), b0) {
            ((Plan::Keep, Some(b1)), Some(b0)) => {
                copy_textures(encoder, b0.textures(), b1.textures());
                self.encode_pass(
                    encoder,
                    &into_background(b1, true),
                    uniform,
                    far,
                    &[resting],
                );
                (2, Some(restore(encoder, b1, t)))
            }
            ((Plan::Keep, Some(b1)), None) => {
                self.encode_pass(
                    encoder,
                    &into_background(b1, false),
                    uniform,
                    far,
                    &[fixed, resting],
                );
                (2, Some(restore(encoder, b1, t)))
            }
            (_, Some(b0)) => (1, Some(restore(encoder, b0, t))),
            (_, None) => (0, None),
        }
    }

    /// Records one camera's render pass into `at`: clear (or load), then `draws` in order.
    fn encode_pass(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        at: &Attachments<'_>,
        uniform: &wgpu::BindGroup,
        far: f32,
        draws: &[&[Draw]],
    ) {
        // The linear-depth target holds f32 bits; cleared to the far plane.
        let far_bits = far.to_bits() as f64;
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("camera"),
            color_attachments: &[
                Some(wgpu::RenderPassColorAttachment {
                    view: at.color,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: if at.load {
                            wgpu::LoadOp::Load
                        } else {
                            wgpu::LoadOp::Clear(wgpu::Color {
                                r: 0.78,
                                g: 0.8,
                                b: 0.83,
                                a: 1.0,
                            })
                        },
                        store: wgpu::StoreOp::Store,
                    },
                }),
                Some(wgpu::RenderPassColorAttachment {
                    view: at.depth,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: if at.load {
                            wgpu::LoadOp::Load
                        } else {
                            wgpu::LoadOp::Clear(wgpu::Color {
                                r: far_bits,
                                g: 0.0,
                                b: 0.0,
                                a: 0.0,
                            })
                        },
                        store: wgpu::StoreOp::Store,
                    },
                }),
            ],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: at.z,
                depth_ops: Some(wgpu::Operations {
                    load: if at.load {
                        wgpu::LoadOp::Load
                    } else {
                        wgpu::LoadOp::Clear(1.0)
                    },
                    store: if at.keep_z {
                        wgpu::StoreOp::Store
                    } else {
                        wgpu::StoreOp::Discard
                    },
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, uniform, &[]);
        if let Some((buf, _)) = &self.instances {
            pass.set_vertex_buffer(1, buf.slice(..));
        }
        let mut pipeline = None;
        for d in draws.iter().flat_map(|d| d.iter()) {
            let p = pipeline_index(d.pattern);
            if pipeline != Some(p) {
                pass.set_pipeline(&self.pipelines[p]);
                pipeline = Some(p);
            }
            let m = &self.meshes[d.mesh.0];
            pass.set_vertex_buffer(0, m.vertices.slice(..));
            pass.set_index_buffer(m.indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..m.count, 0, d.instances.clone());
        }
    }
}

/// Draw calls for `items`, their instances appended to `flat`. A mesh's instances are
/// drawn plain first, then wood, then the checker floor, each front to back from `eye`
/// (the camera's; a stable sort, so equally far items keep item order). A
/// software rasterizer pays for every fragment it shades and skips those already hidden:
/// the floor, the first item and behind everything, was shaded under the whole desk before
/// the desk covered it (rasterize + map 3.0 -> 2.55 ms per world-step on lavapipe,
/// measured side by side), and front to back saves another ~12% of it. Depth ties so go to
/// plain over wood over the floor, then to the nearer item, then to the item listed first.
/// One run per pattern: primitives rasterize in draw order, so the images equal those of
/// one draw.
fn batch<'i>(
    items: impl Iterator<Item = &'i Placed>,
    eye: glam::Vec3,
    flat: &mut Vec<Instance>,
) -> Vec<Draw> {
    let mut batches: Vec<(MeshId, Vec<(Pattern, Instance)>)> = Vec::new();
    for p in items {
        let inst = (p.pattern, p.instance);
        match batches.iter_mut().find(|(m, _)| *m == p.mesh) {
            Some((_, v)) => v.push(inst),
            None => batches.push((p.mesh, vec![inst])),
        }
    }
    let mut list = Vec::with_capacity(batches.len());
    for (mesh, mut insts) in batches {
        let dist = |i: &Instance| {
            (glam::Vec3::new(i.model[12], i.model[13], i.model[14]) - eye).length_squared()
        };
        insts.sort_by(|(pa, a), (pb, b)| {
            pipeline_index(*pa)
                .cmp(&pipeline_index(*pb))
                .then(dist(a).total_cmp(&dist(b)))
        });
        for run in insts.chunk_by(|a, b| a.0 == b.0) {
            let first = flat.len() as u32;
            flat.extend(run.iter().map(|(_, inst)| *inst));
            list.push(Draw {
                mesh,
                pattern: run[0].0,
                instances: first..flat.len() as u32,
            });
        }
    }
    list
}

/// Where a pass draws into a kept background.
fn into_background(b: &Background, load: bool) -> Attachments<'_> {
    Attachments {
        color: &b.color,
        depth: &b.depth,
        z: &b.z,
        keep_z: true,
        load,
    }
}

/// Copies colour, linear depth and z from one set of textures to another of the same size.
fn copy_textures(
    encoder: &mut wgpu::CommandEncoder,
    from: [&wgpu::Texture; 3],
    to: [&wgpu::Texture; 3],
) {
    for (from, to) in from.into_iter().zip(to) {
        encoder.copy_texture_to_texture(from.as_image_copy(), to.as_image_copy(), to.size());
    }
}

/// Puts kept background `b` back into a camera's targets: its colour and linear depth where
/// the targets' last frame drew over it when they hold it (`Holds`), else whole; its z whole.
/// Returns its stamp.
fn restore(encoder: &mut wgpu::CommandEncoder, b: &Background, t: &Targets) -> u64 {
    let [color, depth, z] = b.textures();
    let pairs = [(color, &t.color), (depth, &t.linear_depth)];
    match t.holds {
        Some(Holds { stamp, dirty }) if stamp == b.stamp => {
            if let Some(r) = dirty {
                for (from, to) in pairs {
                    let at = wgpu::Origin3d {
                        x: r.x0,
                        y: r.y0,
                        z: 0,
                    };
                    encoder.copy_texture_to_texture(
                        wgpu::TexelCopyTextureInfo {
                            origin: at,
                            ..from.as_image_copy()
                        },
                        wgpu::TexelCopyTextureInfo {
                            origin: at,
                            ..to.as_image_copy()
                        },
                        wgpu::Extent3d {
                            width: r.x1 - r.x0,
                            height: r.y1 - r.y0,
                            depth_or_array_layers: 1,
                        },
                    );
                }
            }
        }
        _ => {
            for (from, to) in pairs {
                encoder.copy_texture_to_texture(
                    from.as_image_copy(),
                    to.as_image_copy(),
                    to.size(),
                );
            }
        }
    }
    encoder.copy_texture_to_texture(z.as_image_copy(), t.z.as_image_copy(), t.z.size());
    b.stamp
}

/// The rectangle around two (`None`: empty).
fn union(a: Option<Rect>, b: Option<Rect>) -> Option<Rect> {
    match (a, b) {
        (Some(a), Some(b)) => Some(Rect {
            x0: a.x0.min(b.x0),
            y0: a.y0.min(b.y0),
            x1: a.x1.max(b.x1),
            y1: a.y1.max(b.y1),
        }),
        (a, b) => a.or(b),
    }
}

/// The pixels (of an image of `size`) that drawing `items` with `view_proj` may touch: their
/// boxes' corners projected, with a pixel's margin for rounding; the whole image when a corner
/// lies behind the eye. `None` when there are no items.
fn screen_rect<'p>(
    items: impl Iterator<Item = &'p Placed>,
    view_proj: Mat4,
    (width, height): (u32, u32),
) -> Option<Rect> {
    let whole = Rect {
        x0: 0,
        y0: 0,
        x1: width,
        y1: height,
    };
    let (mut lo, mut hi) = (glam::Vec2::splat(f32::MAX), glam::Vec2::splat(f32::MIN));
    let mut any = false;
    for p in items {
        any = true;
        for i in 0..8 {
            let sign = |bit: usize| if i & bit == 0 { -1.0 } else { 1.0 };
            let corner = p.centre + sign(1) * p.axes[0] + sign(2) * p.axes[1] + sign(4) * p.axes[2];
            let clip = view_proj * corner.extend(1.0);
            if clip.w.is_nan() || clip.w <= 1e-6 {
                return Some(whole);
            }
            let ndc = clip.truncate().truncate() / clip.w;
            let px = glam::Vec2::new(
                (ndc.x * 0.5 + 0.5) * width as f32,
                (0.5 - ndc.y * 0.5) * height as f32,
            );
            lo = lo.min(px);
            hi = hi.max(px);
        }
    }
    if !any {
        return None;
    }
    // Clamped in f32 first: a corner just in front of the eye projects far outside.
    let clamp = |v: f32, to: u32| v.clamp(0.0, to as f32) as u32;
    let r = Rect {
        x0: clamp(lo.x.floor() - 1.0, width),
        y0: clamp(lo.y.floor() - 1.0, height),
        x1: clamp(hi.x.ceil() + 1.0, width),
        y1: clamp(hi.y.ceil() + 1.0, height),
    };
    (r.x0 < r.x1 && r.y0 < r.y1).then_some(r)
}

/// The layers in drawing order.
const LAYERS: [Layer; 3] = [Layer::Fixed, Layer::Resting, Layer::Moving];

/// Every byte a camera's image of the items of `layers` depends on: its uniform (view,
/// projection, light), size and far plane, and each of their draws' mesh, pattern and
/// instances.
fn background_key(
    u: &CameraUniform,
    c: &CameraSpec,
    layers: &[&Vec<Draw>],
    flat: &[Instance],
) -> Vec<u8> {
    let mut key = Vec::with_capacity(160 + layers.iter().map(|l| l.len()).sum::<usize>() * 24);
    key.extend_from_slice(bytemuck::bytes_of(u));
    for n in [c.width, c.height, c.far.to_bits()] {
        key.extend_from_slice(&n.to_le_bytes());
    }
    for d in layers.iter().copied().flatten() {
        key.extend_from_slice(&(d.mesh.0 as u64).to_le_bytes());
        key.push(pipeline_index(d.pattern) as u8);
        let range = d.instances.start as usize..d.instances.end as usize;
        key.extend_from_slice(bytemuck::cast_slice(&flat[range]));
    }
    key
}

/// A camera's mapped colour and depth rows (padded) as a frame.
fn copy_out(t: &Targets, data: &[u8]) -> Frame {
    let (w, h, row) = (t.width as usize, t.height as usize, t.padded_row as usize);
    // Appended row by row into buffers reserved once, so nothing is zeroed first.
    let mut rgb = Vec::with_capacity(w * h * 3);
    let mut depth = Vec::with_capacity(w * h);
    for y in 0..h {
        append_rgb(&data[y * row..y * row + w * 4], &mut rgb);
        let d = &data[(h + y) * row..(h + y) * row + w * 4];
        match bytemuck::try_cast_slice::<u8, f32>(d) {
            Ok(d) => depth.extend_from_slice(d),
            // Mapped memory is aligned in practice; unaligned bytes still read right.
            Err(_) => depth.extend(
                d.chunks_exact(4)
                    .map(|px| f32::from_ne_bytes([px[0], px[1], px[2], px[3]])),
            ),
        }
    }
    Frame {
        width: t.width,
        height: t.height,
        rgb,
        depth,
    }
}

/// Appends the red, green and blue bytes of RGBA pixels to `rgb`. Four pixels at a time, as
/// one 128-bit word packed with shifts: byte by byte, this loop was most of the copy out of
/// both cameras' images (3 of its 4 instructions, `perf annotate`).
fn append_rgb(rgba: &[u8], rgb: &mut Vec<u8>) {
    const PIXEL: u128 = 0xff_ffff;
    let mut quads = rgba.chunks_exact(16);
    for q in &mut quads {
        let v = u128::from_le_bytes(q.try_into().expect("chunks of 16 bytes"));
        let packed = (v & PIXEL)
            | ((v >> 32) & PIXEL) << 24
            | ((v >> 64) & PIXEL) << 48
            | ((v >> 96) & PIXEL) << 72;
        rgb.extend_from_slice(&packed.to_le_bytes()[..12]);
    }
    for px in quads.remainder().chunks_exact(4) {
        rgb.extend_from_slice(&px[..3]);
    }
}

#[cfg(test)]
mod tests {
    use super::append_rgb;

    #[test]
    fn rgb_drops_every_fourth_byte_for_any_number_of_pixels() {
        for n in 0..11 {
            let rgba: Vec<u8> = (0..4 * n as u8).collect();
            let mut rgb = vec![7];
            append_rgb(&rgba, &mut rgb);
            let expected: Vec<u8> = std::iter::once(7)
                .chain(rgba.chunks(4).flat_map(|p| p[..3].to_vec()))
                .collect();
            assert_eq!(rgb, expected, "{n} pixels");
        }
    }
}
