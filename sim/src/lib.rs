//! playtable's simulation: scene files, URDF loading, the rapier world, CALVIN's robot
//! control, observation vectors, lights and contact snapshots.

pub mod action;
pub mod bundled;
pub mod chains;
pub mod contacts;
mod error;
pub mod hash;
pub mod input;
mod joints;
pub mod layout;
pub mod math;
pub mod numpy_rng;
pub mod robot;
pub mod scene;
pub mod tasks;
pub mod urdf;
pub mod validate;
mod variation;
pub mod world;

pub use action::{Action, Orientation};
pub use contacts::{BodyRef, ContactRef, ContactSet};
pub use error::{Result, SimError};
pub use scene::Scene;
pub use tasks::{Check, Task, TaskError, TaskTable, Verdict};
pub use world::{
    in_physics_step, BlockSnapshot, DeskHit, Finish, Lights, PlacedVisual, Snapshot,
    StabilityLimits, StepTimings, Unstable, World, WorldBox, ROBOT_OBS_LEN,
};
