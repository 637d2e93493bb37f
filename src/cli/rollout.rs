//! `playtable rollout`: an action file run from a reset, one JSON line per control step.

use std::path::PathBuf;

use anyhow::Result;
use playtable::files;
use playtable::record::{Recorder, RecordingMeta, Start};

use super::start::{load_env, reset_world, StartArgs};

/// The options of `playtable rollout`.
#[derive(clap::Args)]
pub struct RolloutCommand {
    #[command(flatten)]
    state: StartArgs,
    /// Action file: JSON lines, each [7 numbers] or {"type": ..., "action": [...]}.
    #[arg(long)]
    actions: PathBuf,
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
        let actions = files::read_actions(&self.actions)?;
        let mut env = load_env(&start.scene, self.record.is_some())?;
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
                        "actions",
                    )
                };
                Some(Recorder::create(path, &meta, scene.control_period())?)
            }
            None => None,
        };
        match &self.out {
            Some(path) => files::write_atomically(path, |w| {
                playtable::rollout::run(&mut env, &actions, w, recorder.as_mut())
            })?,
            None => {
                let stdout = std::io::stdout();
                let mut lock = stdout.lock();
                playtable::rollout::run(&mut env, &actions, &mut lock, recorder.as_mut())?
            }
        }
        if let Some(rec) = recorder {
            let path = rec.finish()?;
            eprintln!("recorded {}", path.display());
        }
        Ok(())
    }
}
