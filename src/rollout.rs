//! Running an action sequence and logging the state after every control step.

use std::io::Write;

use anyhow::Result;
use playtable_sim::{Action, World};
use serde::Serialize;

/// One line of a rollout log.
#[derive(Debug, Serialize)]
pub struct StepRecord<'a> {
    /// Control step index, from 0.
    pub step: usize,
    /// CALVIN's robot state after the step.
    pub robot_obs: &'a [f32],
    /// CALVIN's scene state after the step.
    pub scene_obs: &'a [f32],
}

/// Steps the world through `actions`, writing one JSON line per step.
pub fn run(world: &mut World, actions: &[Action], out: &mut dyn Write) -> Result<()> {
    for (step, a) in actions.iter().enumerate() {
        world.step(a);
        let robot_obs = world.robot_obs();
        let scene_obs = world.scene_obs();
        serde_json::to_writer(
            &mut *out,
            &StepRecord {
                step,
                robot_obs: &robot_obs,
                scene_obs: &scene_obs,
            },
        )?;
        out.write_all(b"\n")?;
    }
    Ok(())
}
