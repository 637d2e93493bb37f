//! playtable's policy interface and built-in policies.
//!
//! A policy maps CALVIN's `reset()` / `step(obs, instruction)` onto Rust: it receives the
//! observation (state vectors, camera images when it asked for them, and read-only access to
//! the simulator for privileged policies) and the instruction, and returns one of the four
//! action forms.

mod chunk;
mod embeddings;
mod expert;
#[cfg(feature = "onnx")]
pub mod kernels;
#[cfg(feature = "onnx")]
pub mod onnx;
mod relative;
pub mod remote;
mod spec;

use playtable_sim::{Action, World};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub use chunk::{ChunkSpec, ACTION_TYPES};
pub use embeddings::Embeddings;
pub use expert::{DeskGeometry, ExpertTuning, Scripted};
pub use relative::{to_relative, Relative};
pub use spec::{LoadError, OnnxOptions, PolicyMaker, PolicySpec};

/// One camera image.
#[derive(Debug, Clone, Copy)]
pub struct CameraObs<'a> {
    /// Camera name (`static`, `gripper`).
    pub name: &'a str,
    /// Width (px).
    pub width: u32,
    /// Height (px).
    pub height: u32,
    /// RGB, H x W x 3, top row first.
    pub rgb: &'a [u8],
    /// Depth (m along the optical axis), H x W.
    pub depth: &'a [f32],
}

/// What a policy sees at one control step.
#[derive(Clone, Copy)]
pub struct Observation<'a> {
    /// CALVIN's 15-number robot state.
    pub robot_obs: &'a [f32; 15],
    /// CALVIN's scene state (6 + 6 per block).
    pub scene_obs: &'a [f32],
    /// Camera images; empty unless the policy needs images.
    pub cameras: &'a [CameraObs<'a>],
    /// The simulator, read-only: for privileged (scripted) policies.
    pub world: &'a World,
}

/// A policy, as CALVIN's evaluation calls it.
pub trait Policy: Send {
    /// Whether the policy looks at camera images (when not, the cameras are not rendered).
    fn needs_images(&self) -> bool {
        false
    }
    /// Called before each subtask.
    fn reset(&mut self) {}
    /// The action for this step.
    fn step(&mut self, obs: &Observation<'_>, instruction: &str) -> Action;
    /// The action for this step, or why the policy cannot give one (a model that raised, a
    /// run that was cancelled): the runner stops the chain with that error. Policies that
    /// cannot fail keep the default, which calls [`Policy::step`].
    fn try_step(
        &mut self,
        obs: &Observation<'_>,
        instruction: &str,
    ) -> Result<Action, PolicyError> {
        Ok(self.step(obs, instruction))
    }
    /// The actions for the next steps: one, or a chunk that the runner executes in order
    /// before it asks again (a new subtask drops what is left of it). Each executed action
    /// is what recordings and `replay --verify` see. The default is one action from
    /// [`Policy::try_step`].
    fn try_chunk(
        &mut self,
        obs: &Observation<'_>,
        instruction: &str,
    ) -> Result<Vec<Action>, PolicyError> {
        Ok(vec![self.try_step(obs, instruction)?])
    }
}

/// [`Policy::step`] of a policy that implements [`Policy::try_chunk`]: the first action of its
/// chunk, or holding still when it fails (the runner calls `try_chunk`, which reports the
/// failure; this is for callers that want one action).
pub fn first_action<P: Policy + ?Sized>(
    policy: &mut P,
    obs: &Observation<'_>,
    instruction: &str,
) -> Action {
    policy
        .try_chunk(obs, instruction)
        .ok()
        .and_then(|c| c.into_iter().next())
        .unwrap_or_else(Action::hold)
}

/// Why a policy gave no action.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct PolicyError(pub String);

/// Holds still with the gripper open.
#[derive(Debug, Default, Clone)]
pub struct Noop;

impl Policy for Noop {
    fn step(&mut self, _obs: &Observation<'_>, _instruction: &str) -> Action {
        Action::hold()
    }
}

/// Uniform random relative actions, seeded.
#[derive(Debug, Clone)]
pub struct Random {
    rng: ChaCha8Rng,
}

impl Random {
    /// A random policy with its own seed.
    pub fn new(seed: u64) -> Random {
        Random {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
}

impl Policy for Random {
    fn step(&mut self, _obs: &Observation<'_>, _instruction: &str) -> Action {
        let mut a = [0.0f32; 7];
        for v in a.iter_mut().take(6) {
            *v = self.rng.gen_range(-1.0..=1.0);
        }
        a[6] = if self.rng.gen_bool(0.5) { 1.0 } else { -1.0 };
        Action::CartesianRel(a)
    }
}

/// The built-in policy names.
pub const BUILT_IN: &[&str] = &["scripted", "scripted-rel", "noop", "random"];

/// Builds a built-in policy for one chain; `seed` is derived from the run seed and the chain
/// index, so a chain's rollout does not depend on which worker runs it.
pub fn built_in(name: &str, seed: u64) -> Option<Box<dyn Policy>> {
    match name {
        "noop" => Some(Box::new(Noop)),
        "random" => Some(Box::new(Random::new(seed))),
        "scripted" => Some(Box::new(Scripted::new())),
        // The expert in the benchmark's action space, as `playtable dataset` runs it.
        "scripted-rel" => Some(Box::new(Relative::new(Scripted::new()))),
        _ => None,
    }
}
