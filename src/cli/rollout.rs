//! `playtable rollout`: an action file, or a policy on one task, run from a reset; one JSON
//! line per control step.

use std::path::PathBuf;

use anyhow::{Context, Result};
use playtable::files;
use playtable::record::{Recorder, RecordingMeta, Start};
use playtable::sim::TaskTable;

use super::start::{load_env, reset_world, StartArgs};

/// The options of `playtable rollout`.
#[derive(clap::Args)]
pub struct RolloutCommand {
    #[command(flatten)]
    state: StartArgs,
    /// Action file: JSON lines, each [7 numbers] or {"type": ..., "action": [...]}.
    #[arg(long, required_unless_present = "policy", conflicts_with = "policy")]
    actions: Option<PathBuf>,
    /// Instead of an action file, a policy as `eval --policy` names it (scripted, noop,
    /// random, onnx:PATH, ws://HOST:PORT), given --task's instruction; stops when the task is
    /// done. Each line then also holds the executed action and `task_done`.
    #[arg(long, requires = "task")]
    policy: Option<String>,
    /// The task whose instruction the policy is given and whose check ends the rollout
    /// (`playtable tasks list`).
    #[arg(long, requires = "policy")]
    task: Option<String>,
    /// With --policy: at most this many control steps (CALVIN's subtask: 360).
    #[arg(long, default_value_t = 360, requires = "policy")]
    steps: usize,
    /// Output file (JSON lines); default: standard output.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also record the rollout, with both cameras, to this MCAP file.
    #[arg(long)]
    record: Option<PathBuf>,
}

impl RolloutCommand {
    pub fn run(self) -> Result<()> {
        let start = &self.state;
        let actions = match &self.actions {
            Some(path) => Some(files::read_actions(path)?),
            None => None,
        };
        let policy = match (&self.policy, &self.task) {
            (Some(spec), Some(task)) => {
                let task = TaskTable::bundled().get(task).with_context(|| {
                    format!("--task `{task}`: no such task (`playtable tasks list` names them)")
                })?;
                let maker = playtable::policy::PolicyMaker::named(spec)?;
                Some((maker.make(playtable::eval::chain_seed(start.seed, 0)), task))
            }
            _ => None,
        };
        let images = policy.as_ref().is_some_and(|(p, _)| p.needs_images());
        let mut env = load_env(&start.scene, self.record.is_some() || images)?;
        reset_world(&mut env.world, start.reset.as_deref(), start.seed)?;
        let mut recorder = match &self.record {
            Some(path) => {
                let scene = &env.world.scene;
                let start_state = match &start.reset {
                    Some(p) => {
                        let s = files::read_reset(p)?;
                        Start::Obs {
                            robot_obs: s.robot_obs,
                            scene_obs: s.scene_obs,
                        }
                    }
                    None => Start::Random { seed: start.seed },
                };
                let meta = RecordingMeta {
                    seed: start.seed,
                    renderer: env.renderer().map(|r| r.identity().to_string()),
                    ..RecordingMeta::new(
                        &start.scene,
                        &scene.name,
                        &scene.content_hash()?,
                        start_state,
                        self.policy.as_deref().unwrap_or("actions"),
                    )
                };
                Some(Recorder::create(path, &meta, scene.control_period())?)
            }
            None => None,
        };
        let mut policy = policy;
        let mut run = |w: &mut dyn std::io::Write| -> Result<()> {
            match (&actions, policy.as_mut()) {
                (Some(actions), _) => {
                    playtable::rollout::run(&mut env, actions, w, recorder.as_mut())
                }
                (None, Some((p, task))) => {
                    let (steps, done) = playtable::rollout::run_policy(
                        &mut env,
                        p.as_mut(),
                        task,
                        self.steps,
                        w,
                        recorder.as_mut(),
                    )?;
                    eprintln!(
                        "{}: {} after {steps} steps",
                        task.name,
                        if done { "done" } else { "not done" }
                    );
                    Ok(())
                }
                (None, None) => {
                    anyhow::bail!("rollout: give --actions FILE or --policy NAME --task TASK")
                }
            }
        };
        match &self.out {
            Some(path) => files::write_atomically(path, run)?,
            None => {
                let stdout = std::io::stdout();
                let mut lock = stdout.lock();
                run(&mut lock)?
            }
        }
        if let Some(rec) = recorder {
            let path = rec.finish()?;
            eprintln!("recorded {}", path.display());
        }
        Ok(())
    }
}
