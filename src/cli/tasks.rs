//! `playtable tasks`: the task table, and every task's verdict between two states.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use playtable::files;
use playtable::sim::TaskTable;

use super::start::load_world;

/// The options of `playtable tasks`.
#[derive(clap::Args)]
pub struct TasksCommand {
    #[command(subcommand)]
    command: TasksSubcommand,
}

#[derive(clap::Subcommand)]
enum TasksSubcommand {
    /// The 34 tasks with their categories and instructions.
    List {
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Reset to each state (settling one physics step, as CALVIN does) and report, for every
    /// task, whether it counts as done and, when not, which condition failed.
    Explain {
        /// Bundled scene name or path.
        #[arg(long, default_value = "D")]
        scene: String,
        /// Start state: {"robot_obs": [...15], "scene_obs": [...24]}.
        #[arg(long)]
        start: PathBuf,
        /// End state, same format.
        #[arg(long)]
        end: PathBuf,
        /// Print JSON: {"completed": [...], "tasks": {"name": {"done": bool, "reason": "..."}}}.
        #[arg(long)]
        json: bool,
    },
}

impl TasksCommand {
    pub fn run(self) -> Result<()> {
        match self.command {
            TasksSubcommand::List { json } => tasks_list(json),
            TasksSubcommand::Explain {
                scene,
                start,
                end,
                json,
            } => tasks_explain(&scene, &start, &end, json),
        }
    }
}

fn tasks_list(as_json: bool) -> Result<()> {
    let table = TaskTable::bundled();
    if as_json {
        outln!("{}", serde_json::to_string_pretty(&table.tasks)?);
        return Ok(());
    }
    for t in &table.tasks {
        outln!("{:<26} cat {:>2}  {}", t.name, t.category, t.instruction);
    }
    Ok(())
}

fn tasks_explain(spec: &str, start: &Path, end: &Path, as_json: bool) -> Result<()> {
    let table = TaskTable::bundled();
    let mut world = load_world(spec)?;
    let (s, e) = (files::read_reset(start)?, files::read_reset(end)?);
    let report = playtable::eval::explain(
        &mut world,
        table,
        (&s.robot_obs, &s.scene_obs),
        (&e.robot_obs, &e.scene_obs),
    )
    .with_context(|| {
        format!(
            "{} / {}: cannot reset from these states",
            start.display(),
            end.display()
        )
    })?;
    if as_json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    for (name, v) in &report.tasks {
        if v.done {
            outln!("{name}: done");
        } else {
            outln!("{name}: {}", v.reason);
        }
    }
    outln!(
        "completed: {}",
        if report.completed.is_empty() {
            "none".to_string()
        } else {
            report.completed.join(", ")
        }
    );
    Ok(())
}
