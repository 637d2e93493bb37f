//! CALVIN's long-horizon evaluation protocol (spec 6.2-6.3): per chain, reset from the
//! symbolic state, then up to five subtasks of at most 360 steps each, the requested task
//! checked after every step, stopping at the first failure, never resetting in between.

use std::collections::BTreeMap;

use playtable_policy::{CameraObs, Observation, Policy};
use playtable_render::Renderer;
use playtable_sim::chains::{self, Chain, SymState};
use playtable_sim::{Action, Scene, TaskTable, World};
use serde::{Deserialize, Serialize};

use crate::env::{render_cameras, EnvError};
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
}

/// How a chain runs besides its policy: cameras, a recording, and actions forced from a
/// recording (replay). The default runs the policy alone, without cameras.
#[derive(Default)]
pub struct ChainOptions<'a> {
    /// Renders every camera every step, for the policy and the recorder.
    pub renderer: Option<&'a mut Renderer>,
    /// Writes the chain to a recording.
    pub recorder: Option<&'a mut Recorder>,
    /// Applied instead of the policy's actions for the first `forced.len()` control steps.
    pub forced: &'a [Action],
}

/// Runs one chain with a fresh world, so its result does not depend on what ran before it.
pub fn run_chain(
    scene: &Scene,
    table: &TaskTable,
    index: usize,
    chain: &Chain,
    policy: &mut dyn Policy,
    opts: ChainOptions<'_>,
) -> Result<ChainResult, EnvError> {
    let ChainOptions {
        mut renderer,
        mut recorder,
        forced,
    } = opts;
    let mut world = World::new(scene)?;
    let (robot_obs, scene_obs) = chain_start(&world, chain)?;
    world.reset_from_obs(&robot_obs, &scene_obs)?;
    let mut result = ChainResult {
        index,
        state: chain.state,
        tasks: chain.tasks.clone(),
        instructions: Vec::new(),
        completed: 0,
        steps: Vec::new(),
        failure: None,
    };
    // Control steps since the reset, over all subtasks: the recording's clock.
    let mut t: u64 = 0;
    let mut images = render_cameras(&world, renderer.as_deref_mut())?;
    for (subtask, name) in chain.tasks.iter().enumerate() {
        let Some(task) = table.get(name) else { break };
        result.instructions.push(task.instruction.clone());
        policy.reset();
        if let Some(rec) = recorder.as_deref_mut() {
            rec.subtask(t, subtask, name, &task.instruction)?;
        }
        let start = world.snapshot();
        let mut done = false;
        let mut used = 0;
        let mut last_reason = String::new();
        for step in 1..=EP_LEN {
            if let Some(rec) = recorder.as_deref_mut() {
                rec.observation(t, &world, &images)?;
            }
            let action = match forced.get(t as usize) {
                Some(a) => *a,
                None => {
                    let r = world.robot_obs();
                    let s = world.scene_obs();
                    let views: Vec<CameraObs<'_>> = images.iter().map(|im| im.view()).collect();
                    let obs = Observation {
                        robot_obs: &r,
                        scene_obs: &s,
                        cameras: &views,
                        world: &world,
                    };
                    policy
                        .try_step(&obs, &task.instruction)
                        .map_err(|e| EnvError::Policy {
                            subtask: subtask + 1,
                            task: name.clone(),
                            step: step - 1,
                            message: e.0,
                        })?
                }
            };
            if let Some(rec) = recorder.as_deref_mut() {
                rec.action(t, &action)?;
            }
            world.step(&action);
            t += 1;
            used = step;
            images = render_cameras(&world, renderer.as_deref_mut())?;
            match task.check.evaluate(&start, &world.snapshot()) {
                Ok(()) => {
                    done = true;
                    break;
                }
                Err(why) => last_reason = why,
            }
        }
        result.steps.push(used);
        if let Some(rec) = recorder.as_deref_mut() {
            let reason = (!done).then_some(last_reason.as_str());
            rec.subtask_ended(t, subtask, name, reason)?;
        }
        if !done {
            result.failure = Some(format!("{name}: {last_reason}"));
            break;
        }
        result.completed += 1;
    }
    if let Some(rec) = recorder {
        rec.observation(t, &world, &images)?;
        rec.outcome(&result)?;
    }
    Ok(result)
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

/// Every task's verdict between two states (each reset from CALVIN's vectors, one physics
/// step to settle as CALVIN does): `{"completed": [...], "tasks": {"name": {"done", "reason"}}}`.
pub fn explain(
    world: &mut World,
    table: &TaskTable,
    start: (&[f32], &[f32]),
    end: (&[f32], &[f32]),
) -> Result<serde_json::Value, EnvError> {
    world.reset_from_obs(start.0, start.1)?;
    let s = world.snapshot();
    world.reset_from_obs(end.0, end.1)?;
    let e = world.snapshot();
    let mut completed = Vec::new();
    let mut tasks = serde_json::Map::new();
    for t in &table.tasks {
        let verdict = t.check.evaluate(&s, &e);
        if verdict.is_ok() {
            completed.push(t.name.clone());
        }
        tasks.insert(
            t.name.clone(),
            serde_json::json!({"done": verdict.is_ok(), "reason": verdict.err().unwrap_or_default()}),
        );
    }
    Ok(serde_json::json!({"completed": completed, "tasks": tasks}))
}

/// Per-task successes and attempts.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TaskScore {
    /// Subtasks of this task completed.
    pub success: usize,
    /// Subtasks of this task attempted.
    pub attempts: usize,
}

/// The numbers of `results.json` that come from the chains alone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scores {
    /// Chains scored.
    pub chains: usize,
    /// Fraction of chains with at least k subtasks done, k = 1..5.
    pub success_rate: [f64; 5],
    /// Mean number of subtasks done in a row.
    pub avg_len: f64,
    /// Per task.
    pub per_task: BTreeMap<String, TaskScore>,
    /// Control steps simulated.
    pub steps: u64,
}

/// Scores a set of chain results.
pub fn score(results: &[ChainResult]) -> Scores {
    let n = results.len().max(1) as f64;
    // Counted, then divided once: summing 1/n per chain gives 1.0000000000000004 for "all".
    let mut reached = [0usize; 5];
    let mut per_task: BTreeMap<String, TaskScore> = BTreeMap::new();
    let mut steps = 0u64;
    for r in results {
        for (k, count) in reached.iter_mut().enumerate() {
            if r.completed > k {
                *count += 1;
            }
        }
        for (i, t) in r.tasks.iter().enumerate().take(r.steps.len()) {
            let e = per_task.entry(t.clone()).or_default();
            e.attempts += 1;
            if i < r.completed {
                e.success += 1;
            }
        }
        steps += r.steps.iter().map(|s| *s as u64).sum::<u64>();
    }
    let avg_len = results.iter().map(|r| r.completed as f64).sum::<f64>() / n;
    let success_rate = reached.map(|c| c as f64 / n);
    Scores {
        chains: results.len(),
        success_rate,
        avg_len,
        per_task,
        steps,
    }
}

/// Evaluates a policy on `chains` with `jobs` threads, one policy per chain from `make(index)`,
/// without rendering (policies that need images get them through `playtable eval`). Results
/// come back in chain order and do not depend on `jobs`.
pub fn evaluate_with<F>(
    scene: &Scene,
    chains: &[Chain],
    jobs: usize,
    make: F,
) -> Result<Vec<ChainResult>, EnvError>
where
    F: Fn(usize) -> Box<dyn Policy> + Sync,
{
    use rayon::prelude::*;
    let table = TaskTable::bundled();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()
        .map_err(|e| {
            EnvError::Sim(playtable_sim::SimError::InvalidState {
                what: "thread pool",
                message: e.to_string(),
            })
        })?;
    pool.install(|| {
        chains
            .par_iter()
            .enumerate()
            .map(|(i, c)| {
                let mut policy = make(i);
                run_chain(
                    scene,
                    &table,
                    i,
                    c,
                    policy.as_mut(),
                    ChainOptions::default(),
                )
            })
            .collect()
    })
}
