//! CALVIN's long-horizon evaluation protocol (spec 6.2-6.3): per chain, reset from the
//! symbolic state, then up to five subtasks of at most 360 steps each, the requested task
//! checked after every step, stopping at the first failure, never resetting in between.

use std::collections::BTreeMap;

use playtable_policy::{CameraObs, Observation, Policy};
use playtable_sim::chains::{self, Chain, SymState};
use playtable_sim::{Scene, TaskTable, World};
use serde::{Deserialize, Serialize};

use crate::env::{camera_specs, items, EnvError};
use playtable_render::Renderer;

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

/// Runs one chain with a fresh world, so its result does not depend on what ran before it.
pub fn run_chain(
    scene: &Scene,
    table: &TaskTable,
    index: usize,
    chain: &Chain,
    policy: &mut dyn Policy,
    renderer: Option<&mut Renderer>,
) -> Result<ChainResult, EnvError> {
    let mut world = World::new(scene)?;
    let (robot_obs, scene_obs) = chains::reset_vectors(&world, &chain.state).map_err(|m| {
        playtable_sim::SimError::InvalidState {
            what: "chain state",
            message: m,
        }
    })?;
    world.reset_from_obs(&robot_obs, &scene_obs)?;
    let mut renderer = renderer;
    let mut result = ChainResult {
        index,
        state: chain.state,
        tasks: chain.tasks.clone(),
        instructions: Vec::new(),
        completed: 0,
        steps: Vec::new(),
        failure: None,
    };
    for name in &chain.tasks {
        let Some(task) = table.get(name) else { break };
        result.instructions.push(task.instruction.clone());
        policy.reset();
        let start = world.snapshot();
        let mut done = false;
        let mut used = 0;
        let mut last_reason = String::new();
        for step in 1..=EP_LEN {
            let action = {
                let r = world.robot_obs();
                let s = world.scene_obs();
                let frames = match renderer.as_deref_mut() {
                    Some(rd) => {
                        let cams = camera_specs(&world)?;
                        let specs: Vec<_> = cams.iter().map(|(_, c)| *c).collect();
                        let f = rd.render(&items(&world), &specs)?;
                        cams.into_iter().map(|(n, _)| n).zip(f).collect::<Vec<_>>()
                    }
                    None => Vec::new(),
                };
                let views: Vec<CameraObs<'_>> = frames
                    .iter()
                    .map(|(n, f)| CameraObs {
                        name: n,
                        width: f.width,
                        height: f.height,
                        rgb: &f.rgb,
                        depth: &f.depth,
                    })
                    .collect();
                let obs = Observation {
                    robot_obs: &r,
                    scene_obs: &s,
                    cameras: &views,
                    world: &world,
                };
                policy.step(&obs, &task.instruction)
            };
            world.step(&action);
            used = step;
            match task.check.evaluate(&start, &world.snapshot()) {
                Ok(()) => {
                    done = true;
                    break;
                }
                Err(why) => last_reason = why,
            }
        }
        result.steps.push(used);
        if !done {
            result.failure = Some(format!("{name}: {last_reason}"));
            break;
        }
        result.completed += 1;
    }
    Ok(result)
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
    let mut success_rate = [0.0; 5];
    let mut per_task: BTreeMap<String, TaskScore> = BTreeMap::new();
    let mut steps = 0u64;
    for r in results {
        for (k, rate) in success_rate.iter_mut().enumerate() {
            if r.completed > k {
                *rate += 1.0 / n;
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
                run_chain(scene, &table, i, c, policy.as_mut(), None)
            })
            .collect()
    })
}
