//! Running an action sequence and logging the state after every control step.

use std::io::Write;

use anyhow::Result;
use playtable_sim::{Action, StabilityLimits};
use serde::Serialize;

use crate::env::Env;
use crate::record::Recorder;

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

/// Steps the world through `actions`, writing one JSON line per step to `out` and, with a
/// recorder, every state, image and action to the recording (cameras rendered when the
/// environment has a renderer).
pub fn run(
    env: &mut Env,
    actions: &[Action],
    out: &mut dyn Write,
    mut recorder: Option<&mut Recorder>,
) -> Result<()> {
    for (step, a) in actions.iter().enumerate() {
        if let Some(rec) = recorder.as_deref_mut() {
            let images = env.images()?;
            rec.observation(step as u64, &env.world, &images)?;
            rec.action(step as u64, a)?;
        }
        env.step(a);
        env.world
            .check_stable(&StabilityLimits::default())
            .map_err(|u| anyhow::anyhow!("action {} of the file: {u}", step + 1))?;
        let robot_obs = env.world.robot_obs();
        let scene_obs = env.world.scene_obs();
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
    if let Some(rec) = recorder {
        let images = env.images()?;
        rec.observation(actions.len() as u64, &env.world, &images)?;
    }
    Ok(())
}
