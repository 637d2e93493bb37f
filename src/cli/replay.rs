//! `playtable replay`: re-simulate a recording bit for bit, or continue its chain with a
//! policy from a step.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use playtable::env::Env;
use playtable::sim::TaskTable;
use serde_json::json;

use super::Exit;

/// The options of `playtable replay`.
#[derive(clap::Args)]
pub struct ReplayCommand {
    /// The recording (.mcap).
    file: PathBuf,
    /// Check every step's robot_obs and scene_obs against the recording.
    #[arg(long, conflicts_with_all = ["from", "policy"])]
    verify: bool,
    /// Apply the recorded actions up to this control step, then let `--policy` act.
    #[arg(long, requires = "policy")]
    from: Option<u64>,
    /// The policy that continues from `--from`, as `eval --policy` names it: scripted, noop,
    /// random, onnx:PATH[,...].
    #[arg(long, requires = "from")]
    policy: Option<String>,
    /// Record the continued chain to this file.
    #[arg(long, requires = "from")]
    record: Option<PathBuf>,
    /// Where the recorded scene is, when not where the recording says.
    #[arg(long)]
    scene: Option<String>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

impl ReplayCommand {
    pub fn run(self) -> Result<()> {
        let scene = self.scene.as_deref();
        match (self.verify, self.from, &self.policy) {
            (true, _, _) => replay_verify(&self.file, scene, self.json),
            (false, Some(from), Some(policy)) => replay_from(
                &self.file,
                scene,
                from,
                policy,
                self.record.as_deref(),
                self.json,
            ),
            _ => anyhow::bail!("replay: give --verify, or --from STEP --policy NAME"),
        }
    }
}

pub fn open_recording(file: &Path) -> Result<playtable::replay::Recording> {
    Ok(playtable::replay::Recording::open(file)?)
}

fn replay_verify(file: &Path, scene: Option<&str>, as_json: bool) -> Result<()> {
    let rec = open_recording(file)?;
    let scene = rec.scene(scene)?;
    let v = rec.verify(&scene)?;
    if as_json {
        outln!("{}", serde_json::to_string_pretty(&v)?);
    }
    match &v.divergence {
        None => {
            if !as_json {
                outln!(
                    "{}: {} steps replayed, every robot_obs and scene_obs bit-identical",
                    file.display(),
                    v.steps
                );
            }
            Ok(())
        }
        Some(d) => Err(Exit(3, format!("{}: replay diverges at {d}", file.display())).into()),
    }
}

fn replay_from(
    file: &Path,
    scene: Option<&str>,
    from: u64,
    policy_name: &str,
    record: Option<&Path>,
    as_json: bool,
) -> Result<()> {
    use playtable::eval::{run_chain, ChainOptions, ChainSink};
    let rec = open_recording(file)?;
    let chain_meta = rec.meta.chain.clone().with_context(|| {
        format!(
            "{}: not an evaluation recording (no chain): --from needs one",
            file.display()
        )
    })?;
    anyhow::ensure!(
        from as usize <= rec.actions.len(),
        "--from {from}: the recording has {} steps",
        rec.actions.len()
    );
    let scene = rec.scene(scene)?;
    let chain = playtable::sim::chains::Chain {
        state: chain_meta.state,
        tasks: chain_meta.tasks.clone(),
    };
    let mut policy = playtable::policy::PolicyMaker::named(policy_name)?
        .make(playtable::eval::chain_seed(rec.meta.seed, chain_meta.index));
    let mut env = Env::new(&scene, record.is_some() || policy.needs_images())?;
    let mut recorder = match record {
        Some(path) => {
            let meta = playtable::record::RecordingMeta {
                policy: format!("{} (from step {from}) + {policy_name}", rec.meta.policy),
                renderer: env.renderer().map(|r| r.identity().to_string()),
                ..rec.meta.clone()
            };
            Some(playtable::record::Recorder::create(
                path,
                &meta,
                scene.control_period(),
            )?)
        }
        None => None,
    };
    let result = run_chain(
        &mut env,
        TaskTable::bundled(),
        chain_meta.index,
        &chain,
        policy.as_mut(),
        ChainOptions {
            sinks: recorder
                .iter_mut()
                .map(|r| r as &mut dyn ChainSink)
                .collect(),
            forced: &rec.actions[..from as usize],
            ..ChainOptions::default()
        },
    )?;
    if let Some(r) = recorder {
        r.finish()?;
    }
    let recorded = rec
        .events
        .iter()
        .find(|e| e["event"] == "chain_ended")
        .and_then(|e| e["completed"].as_u64());
    if as_json {
        outln!(
            "{}",
            serde_json::to_string_pretty(
                &json!({"result": result, "recorded_completed": recorded})
            )?
        );
        return Ok(());
    }
    outln!(
        "chain {}: recorded actions for steps 0..{from}, then policy {policy_name}",
        chain_meta.index
    );
    for (i, t) in result.tasks.iter().enumerate().take(result.steps.len()) {
        let outcome = if i < result.completed {
            "succeeded"
        } else {
            "failed"
        };
        outln!("  {} {t}: {outcome} in {} steps", i + 1, result.steps[i]);
    }
    if let Some(f) = &result.failure {
        outln!("  failure: {f}");
    }
    outln!(
        "  completed {} of {} (the recording: {})",
        result.completed,
        result.tasks.len(),
        recorded.map(|c| c.to_string()).unwrap_or("?".into())
    );
    Ok(())
}
