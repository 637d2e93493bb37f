//! Kept backgrounds: a camera that has not moved keeps the image of the items that do not move
//! (the floor, the desk's body, the robot's base) and, over it, of the items that lie still
//! (the desk's parts and the blocks between the robot's touches), and draws only what is left
//! over the newest image that still applies: usually the robot alone.
//!
//! Why the images are exactly those of drawing everything: every camera draws its items layer
//! by layer ([`crate::Layer`]: fixed, then resting, then moving), so after the first layers a
//! pass holds the same colour, linear depth and z whether they were just drawn or copied in
//! from the kept textures, and the later layers then meet the same depth buffer either way.
//! Which path a camera takes depends on what it rendered before, so it must not (and, by this
//! argument, does not) show in a single bit: `render/tests/render.rs` checks it. A resting
//! item is drawn at its transform rounded to [`crate::RESTING_GRID`] (0.1 mm): a block lying
//! on the desk moves in the last bits of its f32 pose on every physics step, and its rounded
//! transform, which is all its image depends on, does not.
//!
//! A software rasterizer pays for every fragment, and the static camera's fixed items are most
//! of its pixels: the floor and the desk under and behind everything (lavapipe, one core, side
//! by side: a step with both cameras 3.3-3.5 -> 2.5-2.9 ms). Keeping the resting items too
//! halves what is left of its rasterizing while they rest (docs/speed.md). Putting a kept
//! image back is copying, into the camera's targets, its colour and linear depth only where
//! the last frame drew over it when the targets still hold it, and its z whole (wgpu copies
//! depth textures only whole); the frame is read back only where this frame or the last one
//! drew, the readback buffer keeping the rest (`gpu.rs`, `Holds`). A copy is a memcpy there; the alternative that works on GL too, a full-screen pass loading the three textures
//! and writing z, was measured at 0.43 ms a step, as much as drawing the fixed items. GL's
//! texture copies cannot read depth and its shaders cannot load a depth texture, so on GL
//! nothing is kept.

use std::sync::atomic::{AtomicU64, Ordering};

use crate::gpu::{COLOR_FORMAT, LINEAR_DEPTH_FORMAT, Z_FORMAT};

/// Source of [`Background::stamp`]s: unique over every background of every renderer.
static STAMPS: AtomicU64 = AtomicU64::new(1);

/// One camera slot's kept image of its first layers, and what it was drawn from.
pub(crate) struct Background {
    /// The bytes the image was drawn from ([`Kept::plan`]'s key).
    key: Vec<u8>,
    /// Which drawing of a kept image this is: a new one each time it is drawn, so a camera's
    /// targets can tell whether they still hold this very image outside what was drawn over
    /// it (`gpu.rs`, `Holds`).
    pub(crate) stamp: u64,
    /// Colour, linear depth and z, as `Targets` holds them.
    textures: [wgpu::Texture; 3],
    pub(crate) color: wgpu::TextureView,
    pub(crate) depth: wgpu::TextureView,
    pub(crate) z: wgpu::TextureView,
}

impl Background {
    fn new(device: &wgpu::Device, width: u32, height: u32) -> Self {
        let tex = |format, label| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width,
                    height,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                    | wgpu::TextureUsages::COPY_SRC
                    | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            })
        };
        let textures = [
            tex(COLOR_FORMAT, "kept colour"),
            tex(LINEAR_DEPTH_FORMAT, "kept linear depth"),
            tex(Z_FORMAT, "kept z"),
        ];
        let [color, depth, z] = textures
            .each_ref()
            .map(|t| t.create_view(&Default::default()));
        Background {
            key: Vec::new(),
            stamp: 0,
            textures,
            color,
            depth,
            z,
        }
    }

    /// Colour, linear depth and z, for copying into a camera's targets.
    pub(crate) fn textures(&self) -> [&wgpu::Texture; 3] {
        self.textures.each_ref()
    }
}

/// How one camera draws this frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Plan {
    /// Nothing kept applies: the layers are drawn.
    Whole,
    /// The layers into the kept background first, then [`Plan::Reuse`].
    Keep,
    /// The kept background copied in, then the later layers.
    Reuse,
}

/// A camera slot's background state: the kept image, if any, and the key of its last frame.
#[derive(Default)]
pub(crate) struct Kept {
    background: Option<Background>,
    last_key: Vec<u8>,
}

impl Kept {
    /// Decides how a frame drawn from `key` (every byte its kept layers' image depends on)
    /// is drawn: from the kept background when it was kept from the same key; a new one is
    /// kept when the previous frame had this key too (the camera and those layers stood
    /// still), so a camera that moves every frame never pays for keeping.
    pub(crate) fn plan(
        &mut self,
        key: Vec<u8>,
        device: &wgpu::Device,
        (width, height): (u32, u32),
    ) -> Plan {
        if self.background.as_ref().is_some_and(|b| b.key == key) {
            return Plan::Reuse;
        }
        if self.last_key != key {
            self.last_key = key;
            return Plan::Whole;
        }
        let background = self
            .background
            .get_or_insert_with(|| Background::new(device, width, height));
        background.key = key;
        background.stamp = STAMPS.fetch_add(1, Ordering::Relaxed);
        Plan::Keep
    }

    /// The kept background (after a [`Plan::Keep`] or [`Plan::Reuse`]).
    pub(crate) fn background(&self) -> Option<&Background> {
        self.background.as_ref()
    }
}
