//! [`Relative`]: any policy's absolute Cartesian commands turned into CALVIN's normalized
//! relative actions (spec 2.4), the action space learned policies act in.
//!
//! Each step the wrapped policy's target pose is compared with the robot's integrated target
//! pose (what a relative action adds to), and the difference is divided by `max_rel_pos` /
//! `max_rel_orn` and clipped to ±1 per axis. So the motion per step stays within 2 cm and
//! 0.05 rad per axis, and the action that reaches the simulator is the relative one, which is
//! what datasets record: replaying the recorded relative actions reproduces the rollout.
//! When a command moves faster than that, the target falls behind and catches up over the next
//! steps (the wrapped planner does not know).

use playtable_sim::math::euler_from_quat;
use playtable_sim::{Action, Orientation};
use rapier3d::math::{Rotation, Vector};

use crate::{Observation, Policy, PolicyError};

/// A policy whose absolute Cartesian actions are converted to clipped relative ones; its
/// other actions pass through unchanged.
pub struct Relative<P> {
    inner: P,
}

impl<P: Policy> Relative<P> {
    /// Wraps `inner`.
    pub fn new(inner: P) -> Relative<P> {
        Relative { inner }
    }
}

/// `angle` wrapped into [-π, π).
fn wrap(angle: f32) -> f32 {
    use std::f32::consts::PI;
    (angle + PI).rem_euclid(2.0 * PI) - PI
}

/// The normalized relative action that moves the robot's target toward `action`'s pose, as
/// far as one step allows.
pub fn to_relative(obs: &Observation<'_>, action: Action) -> Action {
    let Action::CartesianAbs {
        position,
        orientation,
        gripper,
    } = action
    else {
        return action;
    };
    let robot = &obs.world.robot;
    let euler = match orientation {
        Orientation::Euler(e) => e,
        Orientation::Quaternion([x, y, z, w]) => {
            euler_from_quat(Rotation::from_xyzw(x, y, z, w).normalize())
        }
    };
    let dp = Vector::from(position) - robot.target_position;
    let mut rel = [0.0f32; 7];
    for k in 0..3 {
        rel[k] = (dp[k] / robot.control.max_rel_pos).clamp(-1.0, 1.0);
        rel[3 + k] =
            (wrap(euler[k] - robot.target_euler[k]) / robot.control.max_rel_orn).clamp(-1.0, 1.0);
    }
    rel[6] = if playtable_sim::action::gripper_opens(gripper) {
        1.0
    } else {
        -1.0
    };
    Action::CartesianRel(rel)
}

impl<P: Policy> Policy for Relative<P> {
    fn needs_images(&self) -> bool {
        self.inner.needs_images()
    }

    fn reset(&mut self) {
        self.inner.reset()
    }

    fn step(&mut self, obs: &Observation<'_>, instruction: &str) -> Action {
        to_relative(obs, self.inner.step(obs, instruction))
    }

    fn try_step(
        &mut self,
        obs: &Observation<'_>,
        instruction: &str,
    ) -> Result<Action, PolicyError> {
        Ok(to_relative(obs, self.inner.try_step(obs, instruction)?))
    }
}
