//! One chain of CALVIN's long-horizon evaluation protocol (spec 6.2-6.3): reset from the
//! symbolic state, then up to five subtasks of at most 360 steps each, the requested task
//! checked after every step, stopping at the first failure, never resetting in between.

use std::collections::VecDeque;
use std::time::Instant;

use playtable_policy::{CameraObs, Observation, Policy, PolicyError};
use playtable_sim::chains::{self, Chain, SymState};
use playtable_sim::{Action, StabilityLimits, TaskTable, Verdict, World};
use serde::{Deserialize, Serialize};

use super::PolicyClock;
use crate::env::{CameraImage, Env, EnvError};
use crate::record::Recorder;

/// Control steps per subtask (CALVIN's EP_LEN).
pub const EP_LEN: u32 = 360;

/// One chain's outcome: a line of `chains.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChainResult {
    /// Index in the chain list.
    pub index: usize,
    /// Initial symbolic state.
    pub state: SymState,
    /// The five tasks.
    pub tasks: Vec<String>,
    /// Their instructions.
    pub instructions: Vec<String>,
    /// Subtasks completed in a row (0-5).
    pub completed: usize,
    /// Control steps used per attempted subtask (the failed one uses 360).
    pub steps: Vec<u32>,
    /// Why the failed subtask's check did not pass at its last step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
    /// When the physics blew up: the step and body ([`playtable_sim::Unstable`]); the chain
    /// ended there, its subtask counted as failed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unstable: Option<String>,
}

impl ChainResult {
    /// Checks that this result could have come out of [`run_chain`] (for the chain it names,
    /// when `chain` is given): counts, steps and failure consistent with each other and with
    /// the protocol. A result edited by hand or from another run fails with what is wrong.
    pub fn check(&self, chain: Option<&Chain>) -> Result<(), String> {
        let n = self.tasks.len();
        let attempted = if self.completed < n {
            self.completed + 1
        } else {
            self.completed
        };
        if self.completed > n {
            return Err(format!("completed {} of {n} tasks", self.completed));
        }
        if self.steps.len() != attempted || self.instructions.len() != attempted {
            return Err(format!(
                "{} subtasks attempted but {} step counts and {} instructions",
                attempted,
                self.steps.len(),
                self.instructions.len()
            ));
        }
        if let Some(s) = self.steps.iter().find(|s| **s == 0 || **s > EP_LEN) {
            return Err(format!("a subtask of {s} steps (1 to {EP_LEN})"));
        }
        let failed = self.completed < n;
        if failed != self.failure.is_some() {
            return Err(if failed {
                "a failed chain without its failure".into()
            } else {
                "a finished chain with a failure".into()
            });
        }
        if failed && self.unstable.is_none() && self.steps.last() != Some(&EP_LEN) {
            return Err(format!(
                "the failed subtask ended after {} steps, not {EP_LEN}",
                self.steps.last().copied().unwrap_or(0)
            ));
        }
        if let Some(c) = chain {
            if c.state != self.state || c.tasks != self.tasks {
                return Err("its state or tasks are not those of this chain".into());
            }
        }
        Ok(())
    }
}

/// What watches a chain step by step and writes it down: an MCAP recording ([`Recorder`]),
/// a dataset's frames. `t` counts control steps since the chain's reset, over all subtasks;
/// `observation(t)` comes before `action(t)`, and the state after the last action comes as
/// one more observation with no action after it.
pub trait ChainSink {
    /// Subtask `subtask` (from 0) of task `task` starts at step `t`.
    fn subtask(
        &mut self,
        t: u64,
        subtask: usize,
        task: &str,
        instruction: &str,
    ) -> Result<(), EnvError>;
    /// The state (and camera images, when rendered) at step `t`.
    fn observation(
        &mut self,
        t: u64,
        world: &World,
        images: &[CameraImage],
    ) -> Result<(), EnvError>;
    /// The action executed at step `t`.
    fn action(&mut self, t: u64, action: &Action) -> Result<(), EnvError>;
    /// The subtask ended at step `t`: its check passed there (`reason` is `None`), or it
    /// failed for `reason`.
    fn subtask_ended(
        &mut self,
        t: u64,
        subtask: usize,
        task: &str,
        reason: Option<&str>,
    ) -> Result<(), EnvError>;
    /// The chain's result, after everything else.
    fn outcome(&mut self, result: &ChainResult) -> Result<(), EnvError>;
}

impl ChainSink for Recorder {
    fn subtask(
        &mut self,
        t: u64,
        subtask: usize,
        task: &str,
        instruction: &str,
    ) -> Result<(), EnvError> {
        Ok(Recorder::subtask(self, t, subtask, task, instruction)?)
    }
    fn observation(
        &mut self,
        t: u64,
        world: &World,
        images: &[CameraImage],
    ) -> Result<(), EnvError> {
        Ok(Recorder::observation(self, t, world, images)?)
    }
    fn action(&mut self, t: u64, action: &Action) -> Result<(), EnvError> {
        Ok(Recorder::action(self, t, action)?)
    }
    fn subtask_ended(
        &mut self,
        t: u64,
        subtask: usize,
        task: &str,
        reason: Option<&str>,
    ) -> Result<(), EnvError> {
        Ok(Recorder::subtask_ended(self, t, subtask, task, reason)?)
    }
    fn outcome(&mut self, result: &ChainResult) -> Result<(), EnvError> {
        Ok(Recorder::outcome(self, result)?)
    }
}

/// How a chain runs besides its policy: what watches it (a recording, a dataset writer),
/// and actions forced from a recording (replay). The default runs the policy alone. Cameras
/// are rendered when the [`Env`] has a renderer.
#[derive(Default)]
pub struct ChainOptions<'a> {
    /// Watch the chain step by step (a recording, a dataset writer), in this order.
    pub sinks: Vec<&'a mut dyn ChainSink>,
    /// Applied instead of the policy's actions for the first `forced.len()` control steps.
    pub forced: &'a [Action],
    /// Times the policy's calls and the simulator's steps.
    pub clock: Option<&'a PolicyClock>,
    /// After the chain's last subtask, one more step of the policy (on the last
    /// instruction), shown to the sinks: a dataset's last frame then has an executed action
    /// and a next state like every other frame. Not taken after a blow-up. The result does
    /// not depend on it.
    pub trailing_step: bool,
}

/// Runs one chain in `env`, reset to the chain's start: a fresh world per chain, so that
/// its result does not depend on what ran before it.
pub fn run_chain(
    env: &mut Env,
    table: &TaskTable,
    index: usize,
    chain: &Chain,
    policy: &mut dyn Policy,
    opts: ChainOptions<'_>,
) -> Result<ChainResult, EnvError> {
    let ChainOptions {
        mut sinks,
        forced,
        clock,
        trailing_step,
    } = opts;
    let (robot_obs, scene_obs) = chain_start(&env.world, chain)?;
    env.reset(&robot_obs, &scene_obs)?;
    let mut result = ChainResult {
        index,
        state: chain.state,
        tasks: chain.tasks.clone(),
        instructions: Vec::new(),
        completed: 0,
        steps: Vec::new(),
        failure: None,
        unstable: None,
    };
    let limits = StabilityLimits::default();
    // Control steps since the reset, over all subtasks: the recording's clock.
    let mut t: u64 = 0;
    let mut images = env.images()?;
    // What is left of the policy's last chunk; a new subtask drops it.
    let mut queued: VecDeque<Action> = VecDeque::new();
    for (subtask, name) in chain.tasks.iter().enumerate() {
        let Some(task) = table.get(name) else { break };
        result.instructions.push(task.instruction.clone());
        policy.reset();
        queued.clear();
        for sink in sinks.iter_mut() {
            sink.subtask(t, subtask, name, &task.instruction)?;
        }
        let start = env.world.snapshot();
        let mut done = false;
        let mut used = 0;
        let mut last_reason = String::new();
        for step in 1..=EP_LEN {
            for sink in sinks.iter_mut() {
                sink.observation(t, &env.world, &images)?;
            }
            let action = match forced.get(t as usize) {
                Some(a) => *a,
                None => next_action(
                    &mut queued,
                    policy,
                    &env.world,
                    &images,
                    &task.instruction,
                    clock,
                )
                .map_err(|e| EnvError::Policy {
                    subtask: subtask + 1,
                    task: name.clone(),
                    step: step - 1,
                    message: e.0,
                })?,
            };
            for sink in sinks.iter_mut() {
                sink.action(t, &action)?;
            }
            let started = clock.map(|_| Instant::now());
            env.step(&action);
            t += 1;
            used = step;
            if let Err(u) = env.world.check_stable(&limits) {
                // The chain ends here; the images are not rendered from a state that blew
                // up (a recording's last frame is the one before).
                if let (Some(c), Some(t0)) = (clock, started) {
                    c.simulator.add(t0.elapsed());
                }
                last_reason = u.to_string();
                result.unstable = Some(last_reason.clone());
                break;
            }
            images = env.images()?;
            let verdict = task.check.evaluate(&start, &env.world.snapshot())?;
            if let (Some(c), Some(t0)) = (clock, started) {
                c.simulator.add(t0.elapsed());
            }
            match verdict {
                Verdict::Done => {
                    done = true;
                    break;
                }
                Verdict::NotDone(why) => last_reason = why,
            }
        }
        result.steps.push(used);
        let reason = (!done).then_some(last_reason.as_str());
        for sink in sinks.iter_mut() {
            sink.subtask_ended(t, subtask, name, reason)?;
        }
        if !done {
            result.failure = Some(format!("{name}: {last_reason}"));
            break;
        }
        result.completed += 1;
    }
    for sink in sinks.iter_mut() {
        sink.observation(t, &env.world, &images)?;
    }
    let last = result.instructions.last();
    if let (true, None, Some(instruction)) = (trailing_step, &result.unstable, last) {
        let action = next_action(&mut queued, policy, &env.world, &images, instruction, None)
            .map_err(|e| EnvError::Policy {
                subtask: result.instructions.len(),
                task: result.tasks[result.instructions.len() - 1].clone(),
                step: result.steps.last().copied().unwrap_or(0),
                message: e.0,
            })?;
        for sink in sinks.iter_mut() {
            sink.action(t, &action)?;
        }
        env.step(&action);
        t += 1;
        let images = env.images()?;
        for sink in sinks.iter_mut() {
            sink.observation(t, &env.world, &images)?;
        }
    }
    for sink in sinks.iter_mut() {
        sink.outcome(&result)?;
    }
    Ok(result)
}

/// The next action of a policy that may answer in chunks: what is left of its last chunk, or
/// a new chunk asked of it with the current observation (the call timed on `clock`).
pub(crate) fn next_action(
    queued: &mut VecDeque<Action>,
    policy: &mut dyn Policy,
    world: &World,
    images: &[CameraImage],
    instruction: &str,
    clock: Option<&PolicyClock>,
) -> Result<Action, PolicyError> {
    if let Some(a) = queued.pop_front() {
        return Ok(a);
    }
    let r = world.robot_obs();
    let s = world.scene_obs();
    let views: Vec<CameraObs<'_>> = images.iter().map(|im| im.view()).collect();
    let obs = Observation {
        robot_obs: &r,
        scene_obs: &s,
        cameras: &views,
        world,
    };
    let started = clock.map(|_| Instant::now());
    let chunk = policy.try_chunk(&obs, instruction);
    if let (Some(c), Some(t0)) = (clock, started) {
        c.policy.add(t0.elapsed());
    }
    queued.extend(chunk?);
    queued
        .pop_front()
        .ok_or_else(|| PolicyError("the policy returned an empty chunk of actions".into()))
}

/// The reset vectors of a chain's initial symbolic state (spec 6.5).
pub fn chain_start(world: &World, chain: &Chain) -> Result<([f32; 15], Vec<f32>), EnvError> {
    chains::reset_vectors(world, &chain.state).map_err(|m| {
        EnvError::Sim(playtable_sim::SimError::InvalidState {
            what: "chain state",
            message: m,
        })
    })
}
