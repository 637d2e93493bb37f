//! The physics world of one scene: robot, desk with articulated parts and lights, blocks.

use std::collections::BTreeSet;

use rapier3d::math::{Pose, Vector};
use rapier3d::prelude::*;
use serde::Serialize;

use crate::action::Action;
use crate::contacts::{BodyRef, ContactRef, ContactSet};
use crate::error::{Result, SimError};
use crate::joints;
use crate::layout;
use crate::math::{euler_from_quat, quat_from_euler};
use crate::robot::Robot;
use crate::scene::Scene;
use crate::urdf::{self, LoadedUrdf, Visual, VisualGeometry};

/// Length of `robot_obs`.
pub const ROBOT_OBS_LEN: usize = 15;

/// Length of `scene_obs` for a scene with `n` blocks (24 for CALVIN's three).
pub fn scene_obs_len(n_blocks: usize) -> usize {
    6 + 6 * n_blocks
}

/// The articulated desk parts in scene_obs order.
pub(crate) struct Desk {
    pub(crate) urdf: LoadedUrdf,
    pub(crate) door: MultibodyJointHandle,
    pub(crate) drawer: MultibodyJointHandle,
    pub(crate) button: MultibodyJointHandle,
    pub(crate) switch: MultibodyJointHandle,
    pub(crate) ranges: [[f32; 2]; 4],
}

/// A block or a distractor.
pub(crate) struct Block {
    pub(crate) body: RigidBodyHandle,
    pub(crate) half_extents: [f32; 3],
    /// How much higher its centre rests than the URDF's unscaled box would: scene positions
    /// (surfaces, eval spots) are written for unscaled blocks.
    pub(crate) rest_lift: f32,
}

/// Logical light state (spec 1.5): not a physics quantity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Lights {
    /// LED on (green).
    pub led: bool,
    /// Bulb on (yellow).
    pub bulb: bool,
    /// Whether the button was past its midpoint after the last control step.
    pub button_was_pressed: bool,
}

/// State of one block in a snapshot.
#[derive(Debug, Clone, Serialize)]
pub struct BlockSnapshot {
    /// Block name.
    pub name: String,
    /// Centre position.
    pub position: [f32; 3],
    /// Orientation quaternion (x, y, z, w).
    pub quaternion: [f32; 4],
    /// Linear velocity.
    pub linvel: [f32; 3],
    /// Angular velocity.
    pub angvel: [f32; 3],
    /// What it touches.
    pub contacts: ContactSet,
}

/// Everything the task checks read (spec 5.1), taken after a control step.
#[derive(Debug, Clone, Serialize)]
pub struct Snapshot {
    /// Blocks in scene order.
    pub blocks: Vec<BlockSnapshot>,
    /// What the robot touches.
    pub robot_contacts: ContactSet,
    /// Door, drawer, button, switch joint values.
    pub joints: [f32; 4],
    /// Light state.
    pub lights: Lights,
}

/// How a visual's surface looks beyond its colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Finish {
    /// Flat colour.
    Plain,
    /// Wood (desk body, shelf, drawer, door).
    Wood,
    /// The floor's checker.
    Checker,
}

/// The speed (m/s) under which a body of the desk's parts, a block or a distractor counts
/// as resting for [`PlacedVisual::moving`]: a still camera keeps the image of resting bodies.
pub const RESTING_SPEED: f32 = 0.005;
/// The angular speed (rad/s) under which such a body counts as resting.
pub const RESTING_SPIN: f32 = 0.05;

/// A visual placed in the world, for a renderer.
#[derive(Debug, Clone)]
pub struct PlacedVisual {
    /// Geometry.
    pub geometry: VisualGeometry,
    /// World pose.
    pub world_from_visual: Pose,
    /// RGBA colour.
    pub rgba: [f32; 4],
    /// Surface finish.
    pub finish: Finish,
    /// On a fixed body (the floor, the desk's body, the robot's base): it never moves.
    pub fixed: bool,
    /// Moving now: on one of the robot's moving links (they move nearly every step), or on a
    /// body of the desk's parts, a block or a distractor faster than [`RESTING_SPEED`] or
    /// [`RESTING_SPIN`] (those lie still between the robot's touches).
    pub moving: bool,
}

/// The simulated play table.
pub struct World {
    /// The scene it was built from.
    pub scene: Scene,
    /// The rapier world.
    pub phys: PhysicsWorld,
    /// The robot and its controller.
    pub robot: Robot,
    pub(crate) robot_urdf: LoadedUrdf,
    pub(crate) desk: Desk,
    pub(crate) blocks: Vec<Block>,
    pub(crate) distractors: Vec<Block>,
    /// Blocks' then distractors' visuals.
    pub(crate) block_visuals: Vec<(RigidBodyHandle, Visual)>,
    pub(crate) lights: Lights,
    pub(crate) owners: owners::Owners,
    pub(crate) steps: u64,
    /// The physics engine's own failure (a panic inside rapier, caught), after which the
    /// world no longer steps; `check_stable` reports it.
    pub(crate) engine_failure: Option<String>,
    /// The last control step's stage times (for `playtable bench`).
    pub(crate) timings: step::StepTimings,
}

mod build;
mod geometry;
mod observe;
mod owners;
mod reset;
mod stability;
mod step;
mod visuals;

pub(crate) use build::block_box;
pub use geometry::{DeskHit, WorldBox};
pub use reset::{RESET_JOINT_MARGIN, RESET_MAGNITUDE, RESET_PART_MARGIN};
pub use stability::{StabilityLimits, Unstable};
pub use step::{in_physics_step, StepTimings};

impl World {
    /// Number of blocks.
    pub fn num_blocks(&self) -> usize {
        self.blocks.len()
    }

    /// Control steps taken since the world was built.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Lower and upper limits of door, drawer, button and switch.
    pub fn part_ranges(&self) -> [[f32; 2]; 4] {
        self.desk.ranges
    }

    /// The current light state.
    pub fn lights(&self) -> Lights {
        self.lights
    }

    /// World pose of a desk link or named frame (`drawer_handle`, `door_handle`, `switch_handle`,
    /// `button_top`, `drawer_inside`, ...).
    pub fn desk_link_pose(&self, link: &str) -> Result<Pose> {
        let (body, body_from_link) = self.desk.urdf.frame(link)?;
        Ok(*self.phys.bodies[body].position() * body_from_link)
    }

    /// Half extents of block `i`'s box.
    pub fn block_half_extents(&self, i: usize) -> [f32; 3] {
        self.blocks[i].half_extents
    }

    /// World pose of block `i`.
    pub fn block_pose(&self, i: usize) -> Pose {
        *self.phys.bodies[self.blocks[i].body].position()
    }

    /// World pose of a robot link (including frame-only links such as `tcp` and `gripper_cam`).
    pub fn robot_link_pose(&self, link: &str) -> Result<Pose> {
        let (body, body_from_link) = self.robot_urdf.frame(link)?;
        Ok(*self.phys.bodies[body].position() * body_from_link)
    }
}
