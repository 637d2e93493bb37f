//! `Env`: the simulated world plus its cameras, rendered off-screen.

use playtable_render::{
    CameraSpec, Frame, Item, Layer, Lens, Lighting, Material, Pattern, Renderer, Shape, View,
};
use playtable_sim::urdf::VisualGeometry;
use playtable_sim::{Action, Finish, Scene, World};
use rapier3d::math::Vector;
use std::sync::Arc;

use crate::batch::RenderBatch;

/// Errors of the environment.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// The simulation failed (scene, URDF, state).
    #[error(transparent)]
    Sim(#[from] playtable_sim::SimError),
    /// A task cannot be judged in this scene (a configuration error).
    #[error(transparent)]
    Task(#[from] playtable_sim::TaskError),
    /// The renderer failed.
    #[error(transparent)]
    Render(#[from] playtable_render::RenderError),
    /// A recording could not be written or read.
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
    /// The policy gave no action.
    #[error("subtask {subtask} ({task}), step {step}: {message}")]
    Policy {
        /// Subtask, from 1.
        subtask: usize,
        /// Its task.
        task: String,
        /// Control step within the subtask, from 0.
        step: u32,
        /// What the policy said.
        message: String,
    },
    /// A dataset's frames could not be written.
    #[error(transparent)]
    Dataset(#[from] crate::dataset::DatasetError),
    /// Rendering was asked of an environment built without a renderer.
    #[error("this environment was built without a renderer")]
    NoRenderer,
    /// The batch this environment's world was rendered in failed ([`RenderBatch`]).
    #[error("rendering a batch of worlds: {0}")]
    Batch(String),
}

/// A named camera image.
#[derive(Debug, Clone)]
pub struct CameraImage {
    /// Camera name from the scene (`static`, `gripper`).
    pub name: String,
    /// Where the camera was.
    pub spec: CameraSpec,
    /// RGB and depth.
    pub frame: Frame,
}

impl CameraImage {
    /// The image as a policy sees it.
    pub fn view(&self) -> playtable_policy::CameraObs<'_> {
        playtable_policy::CameraObs {
            name: &self.name,
            width: self.frame.width,
            height: self.frame.height,
            rgb: &self.frame.rgb,
            depth: &self.frame.depth,
        }
    }
}

/// The world and, optionally, a renderer for its cameras: what every rollout, evaluation
/// chain and Python environment steps.
pub struct Env {
    /// The physics world.
    pub world: World,
    renderer: Option<Renderer>,
    /// Rendered with other worlds instead of by a renderer of its own.
    batch: Option<Arc<RenderBatch>>,
}

impl Env {
    /// Builds the world of a scene, and a renderer when `render` is set.
    pub fn new(scene: &Scene, render: bool) -> Result<Env, EnvError> {
        let renderer = if render { Some(Renderer::new()?) } else { None };
        Env::with_renderer(scene, renderer)
    }

    /// Builds the world of a scene around a renderer made earlier (one a worker reuses from
    /// chain to chain), or none.
    pub fn with_renderer(scene: &Scene, renderer: Option<Renderer>) -> Result<Env, EnvError> {
        Ok(Env {
            world: World::new(scene)?,
            renderer,
            batch: None,
        })
    }

    /// Builds the world of a scene whose cameras are rendered in `batch`, with the worlds of
    /// its other members; the calling thread must be a member ([`RenderBatch::join`]).
    pub fn in_batch(scene: &Scene, batch: Arc<RenderBatch>) -> Result<Env, EnvError> {
        Ok(Env {
            world: World::new(scene)?,
            renderer: None,
            batch: Some(batch),
        })
    }

    /// Gives the renderer back, for the next environment.
    pub fn into_renderer(self) -> Option<Renderer> {
        self.renderer
    }

    /// The renderer, if any.
    pub fn renderer(&self) -> Option<&Renderer> {
        self.renderer.as_ref()
    }

    /// Resets the world to CALVIN's state vectors.
    pub fn reset(&mut self, robot_obs: &[f32], scene_obs: &[f32]) -> Result<(), EnvError> {
        Ok(self.world.reset_from_obs(robot_obs, scene_obs)?)
    }

    /// Applies one action for one control period.
    pub fn step(&mut self, action: &Action) {
        self.world.step(action);
    }

    /// Renders every camera of the scene when the environment has a renderer or a batch;
    /// nothing when not.
    pub fn images(&mut self) -> Result<Vec<CameraImage>, EnvError> {
        match &self.batch {
            Some(b) => b.images(&self.world),
            None => render_cameras(&self.world, self.renderer.as_mut()),
        }
    }

    /// Renders the world from cameras of one's own (a preview's), lit as the scene says.
    pub fn render_views(&mut self, specs: &[CameraSpec]) -> Result<Vec<Frame>, EnvError> {
        let renderer = self.renderer.as_mut().ok_or(EnvError::NoRenderer)?;
        renderer.set_lighting(scene_lighting(&self.world));
        Ok(renderer.render(&items(&self.world), specs)?)
    }

    /// Renders every camera of the scene; an error without a renderer.
    pub fn render(&mut self) -> Result<Vec<CameraImage>, EnvError> {
        if let Some(b) = &self.batch {
            return b.images(&self.world);
        }
        let renderer = self.renderer.as_mut().ok_or(EnvError::NoRenderer)?;
        render_cameras(&self.world, Some(renderer))
    }
}

/// Renders every camera of the world's scene; nothing without a renderer.
fn render_cameras(
    world: &World,
    renderer: Option<&mut Renderer>,
) -> Result<Vec<CameraImage>, EnvError> {
    let Some(renderer) = renderer else {
        return Ok(Vec::new());
    };
    Ok(render_worlds(renderer, &[world])?.pop().unwrap_or_default())
}

/// Renders every camera of several worlds in one submission ([`Renderer::render_many`]): the
/// images of each world are exactly those it would get rendered alone.
pub fn render_worlds(
    renderer: &mut Renderer,
    worlds: &[&World],
) -> Result<Vec<Vec<CameraImage>>, EnvError> {
    let mut cams = Vec::with_capacity(worlds.len());
    let mut specs = Vec::with_capacity(worlds.len());
    let mut all_items = Vec::with_capacity(worlds.len());
    for world in worlds {
        let c = camera_specs(world)?;
        specs.push(c.iter().map(|(_, s)| *s).collect::<Vec<CameraSpec>>());
        cams.push(c);
        all_items.push(items(world));
    }
    let views: Vec<View<'_>> = worlds
        .iter()
        .zip(&all_items)
        .zip(&specs)
        .map(|((world, items), cameras)| View {
            items,
            cameras,
            lighting: scene_lighting(world),
        })
        .collect();
    let frames = renderer.render_many(&views)?;
    Ok(cams
        .into_iter()
        .zip(frames)
        .map(|(cams, frames)| {
            cams.into_iter()
                .zip(frames)
                .map(|((name, spec), frame)| CameraImage { name, spec, frame })
                .collect()
        })
        .collect())
}

/// The lighting of the world's scene (`[lighting]`, varied by `eval --vary`).
pub(crate) fn scene_lighting(world: &World) -> Lighting {
    let l = &world.scene.lighting;
    Lighting {
        toward_light: l.toward_light,
        ambient: l.ambient,
    }
}

/// The world's visuals as renderer items.
pub fn items(world: &World) -> Vec<Item> {
    world
        .visuals()
        .into_iter()
        .map(|v| {
            let shape = match v.geometry {
                VisualGeometry::Box(s) => Shape::Box(s),
                VisualGeometry::Cylinder { radius, length } => Shape::Cylinder { radius, length },
                VisualGeometry::Sphere(r) => Shape::Sphere(r),
                VisualGeometry::Capsule { radius, length } => Shape::Capsule { radius, length },
            };
            let pattern = match v.finish {
                Finish::Plain => Pattern::Plain,
                Finish::Wood => Pattern::Wood,
                Finish::Checker => Pattern::Checker,
            };
            Item {
                shape,
                world_from_item: v.world_from_visual.to_mat4().to_cols_array(),
                material: Material {
                    color: v.rgba,
                    pattern,
                },
                layer: if v.fixed {
                    Layer::Fixed
                } else if v.moving {
                    Layer::Moving
                } else {
                    Layer::Resting
                },
            }
        })
        .collect()
}

/// The scene's cameras at the world's current state: fixed cameras from their look-at, link
/// cameras from the link pose (eye at the link origin, looking along its +y, up its -z).
pub fn camera_specs(world: &World) -> Result<Vec<(String, CameraSpec)>, EnvError> {
    let mut out = Vec::new();
    let mut cams: Vec<_> = world.scene.cameras.iter().collect();
    cams.sort_by_key(|(name, c)| (c.link.is_some(), name.as_str()));
    for (name, c) in cams {
        let lens = Lens::new(c.width, c.height, c.fov_deg, c.near, c.far);
        let spec = match (&c.link, c.eye, c.target, c.up) {
            (Some(link), _, _, _) => {
                let pose = world.robot_link_pose(link)?;
                let forward = pose.rotation * Vector::Y;
                let up = pose.rotation * -Vector::Z;
                CameraSpec::looking(
                    lens,
                    pose.translation.to_array(),
                    forward.to_array(),
                    up.to_array(),
                )
            }
            (None, Some(eye), Some(target), Some(up)) => CameraSpec::look_at(lens, eye, target, up),
            // Scene validation guarantees one of the two forms.
            _ => continue,
        };
        out.push((name.clone(), spec));
    }
    Ok(out)
}
