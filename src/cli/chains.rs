//! `playtable chains`: the chain list an evaluation would run, with each chain's start state
//! (the reset vectors CALVIN's recipe gives), without running anything.

use std::path::PathBuf;

use anyhow::{Context, Result};
use playtable::eval::chain_start;
use playtable::files::write_atomically;
use playtable::sim::chains::{self, SymState};
use playtable::sim::TaskTable;
use serde::Serialize;

use super::chain_list::ChainListArgs;
use super::start::load_world;

/// The options of `playtable chains`.
#[derive(clap::Args)]
pub struct ChainsCommand {
    /// Bundled scene name or path (its eval positions place the blocks).
    #[arg(long, default_value = "D")]
    scene: String,
    #[command(flatten)]
    list: ChainListArgs,
    /// One JSON object per line: index, state, tasks, instructions, robot_obs, scene_obs.
    #[arg(long)]
    json: bool,
    /// Write the list to FILE (`-`: standard output) in CALVIN's published format instead,
    /// byte for byte as CALVIN writes its `eval_sequences.json` (the default list is that
    /// file: md5 `dd9695b4…`); `eval --sequences` reads it back.
    #[arg(long, value_name = "FILE", conflicts_with = "json")]
    calvin: Option<PathBuf>,
}

impl ChainsCommand {
    pub fn run(self) -> Result<()> {
        let world = load_world(&self.scene)?;
        let table = TaskTable::bundled();
        let list = self.list.list()?;
        if let Some(path) = &self.calvin {
            let text = chains::to_calvin_json(&list);
            return write_atomically(path, |w| Ok(w.write_all(text.as_bytes())?))
                .with_context(|| format!("writing the chain list to {}", path.display()));
        }
        for (index, chain) in list.iter().enumerate() {
            let (robot_obs, scene_obs) =
                chain_start(&world, chain).with_context(|| format!("chain {index}"))?;
            if self.json {
                let instructions: Vec<&str> = chain
                    .tasks
                    .iter()
                    .filter_map(|t| table.get(t).map(|t| t.instruction.as_str()))
                    .collect();
                // A struct, not `json!`: serde writes f32 fields in their shortest form.
                let line = serde_json::to_string(&ChainLine {
                    index,
                    state: &chain.state,
                    tasks: &chain.tasks,
                    instructions,
                    robot_obs,
                    scene_obs,
                })?;
                outln!("{line}");
            } else {
                outln!("{index:>5}  {}  {}", chain.state, chain.tasks.join(" > "));
            }
        }
        Ok(())
    }
}

/// One line of `chains --json`.
#[derive(Serialize)]
struct ChainLine<'a> {
    index: usize,
    state: &'a SymState,
    tasks: &'a [String],
    instructions: Vec<&'a str>,
    robot_obs: [f32; 15],
    scene_obs: Vec<f32>,
}
