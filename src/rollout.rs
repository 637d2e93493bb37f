//! Running an action sequence, or a policy on one instruction, and logging the state after
//! every control step.

use std::collections::VecDeque;
use std::io::Write;

use anyhow::{Context, Result};
use playtable_policy::Policy;
use playtable_sim::{Action, StabilityLimits, Task, Verdict};
use serde::Serialize;

use crate::env::Env;
use crate::eval::next_action;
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
    /// The action executed (policy rollouts: an action file line, so the rollout can be run
    /// again with `--actions`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub action: Option<ActionLine>,
    /// Whether the task's check passed after the step (policy rollouts).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub task_done: Option<bool>,
}

/// An action as an action file spells it: `{"type": ..., "action": [...]}`.
#[derive(Debug, Serialize)]
pub struct ActionLine {
    /// `cartesian_rel`, `cartesian_abs`, `joint_rel` or `joint_abs`.
    #[serde(rename = "type")]
    pub kind: &'static str,
    /// Its numbers.
    pub action: Vec<f32>,
}

impl From<&Action> for ActionLine {
    fn from(a: &Action) -> ActionLine {
        let (kind, action) = a.to_parts();
        ActionLine { kind, action }
    }
}

/// Writes the line of `step`: the state after it and, for a policy rollout, the action
/// executed and whether the task was done.
fn write_line(
    out: &mut dyn Write,
    step: usize,
    env: &Env,
    policy: Option<(&Action, bool)>,
) -> Result<()> {
    let robot_obs = env.world.robot_obs();
    let scene_obs = env.world.scene_obs();
    serde_json::to_writer(
        &mut *out,
        &StepRecord {
            step,
            robot_obs: &robot_obs,
            scene_obs: &scene_obs,
            action: policy.map(|(a, _)| ActionLine::from(a)),
            task_done: policy.map(|(_, done)| done),
        },
    )?;
    out.write_all(b"\n")?;
    Ok(())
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
        write_line(out, step, env, None)?;
    }
    if let Some(rec) = recorder {
        let images = env.images()?;
        rec.observation(actions.len() as u64, &env.world, &images)?;
    }
    Ok(())
}

/// Runs `policy` on `task`'s instruction from the current state for at most `steps` control
/// steps, stopping after the step at which the task's check passes, as a subtask of the
/// protocol does: one JSON line per step with the executed action (a chunk is executed in
/// order before the policy is asked again). Returns the steps run and whether the task was
/// done.
pub fn run_policy(
    env: &mut Env,
    policy: &mut dyn Policy,
    task: &Task,
    steps: usize,
    out: &mut dyn Write,
    mut recorder: Option<&mut Recorder>,
) -> Result<(usize, bool)> {
    let start = env.world.snapshot();
    let mut queued: VecDeque<Action> = VecDeque::new();
    let mut images = env.images()?;
    policy.reset();
    if let Some(rec) = recorder.as_deref_mut() {
        rec.subtask(0, 0, &task.name, &task.instruction)?;
    }
    let mut done = false;
    let mut ran = 0;
    for step in 0..steps {
        if let Some(rec) = recorder.as_deref_mut() {
            rec.observation(step as u64, &env.world, &images)?;
        }
        let action = next_action(
            &mut queued,
            policy,
            &env.world,
            &images,
            &task.instruction,
            None,
        )
        .with_context(|| format!("step {step}: the policy"))?;
        if let Some(rec) = recorder.as_deref_mut() {
            rec.action(step as u64, &action)?;
        }
        env.step(&action);
        ran = step + 1;
        env.world
            .check_stable(&StabilityLimits::default())
            .map_err(|u| anyhow::anyhow!("step {step}: {u}"))?;
        images = env.images()?;
        done = matches!(
            task.check.evaluate(&start, &env.world.snapshot())?,
            Verdict::Done
        );
        write_line(out, step, env, Some((&action, done)))?;
        if done {
            break;
        }
    }
    if let Some(rec) = recorder {
        rec.subtask_ended(ran as u64, 0, &task.name, (!done).then_some("not done"))?;
        rec.observation(ran as u64, &env.world, &images)?;
    }
    Ok((ran, done))
}
