//! The `playtable` command line: one file per subcommand, each an `XxxCommand` argument
//! struct with its own `run`. The command line owns stdout and stderr; the library never
//! prints.

/// `println!` that returns an error instead of panicking when stdout is closed or full
/// (`playtable eval ... | head`, `> /dev/full`), so the command still writes its files, runs
/// its gates and exits with a message.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*)
            .map_err(|e| anyhow::anyhow!("writing to standard output: {e}"))?
    }};
}

mod bench;
mod chain_list;
mod chains;
mod dataset;
mod doctor;
mod eval;
mod export;
mod info;
mod inspect;
mod render;
mod replay;
mod report;
mod rollout;
mod start;
mod tasks;
mod validate;

use anyhow::Result;
use clap::{Parser, Subcommand};

/// The parsed command line.
#[derive(Parser)]
#[command(
    name = "playtable",
    version,
    about = "CALVIN-like simulation and evaluation for robot manipulation"
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Bodies, joints with ranges, cameras and surfaces of a scene.
    Info(info::InfoCommand),
    /// Run an action file and write one JSON line per control step.
    Rollout(rollout::RolloutCommand),
    /// Time one control step (4 physics steps + IK + observation vectors), and with
    /// `--render` also rendering both cameras and reading colour and depth back.
    Bench(bench::BenchCommand),
    /// Score a policy on CALVIN's long-horizon protocol (`eval merge DIR...` combines shards).
    #[command(args_conflicts_with_subcommands = true)]
    Eval(eval::EvalCommand),
    /// Write the scripted expert's play as a training dataset (CALVIN's layout).
    Dataset(dataset::DatasetCommand),
    /// The chain list an evaluation runs, each chain with its start state (`--json`: index,
    /// state, tasks, instructions, robot_obs, scene_obs per line), without running anything.
    Chains(chains::ChainsCommand),
    /// The task table, and why each task does or does not count as done between two states.
    Tasks(tasks::TasksCommand),
    /// Which graphics adapter renders, and whether rendering both cameras works.
    Doctor(doctor::DoctorCommand),
    /// Check a scene file and everything it names; list every problem with file, line,
    /// column and field (exit 0 only for a valid scene).
    Validate(validate::ValidateCommand),
    /// Re-simulate a recording: `--verify` checks every step bit for bit (exit 3 on the first
    /// difference); `--from STEP --policy NAME` continues the recorded chain with a policy.
    Replay(replay::ReplayCommand),
    /// Summarize a recording: scene, chain, instructions, per-subtask outcome and steps, channels.
    Inspect(inspect::InspectCommand),
    /// Export a recording's camera images, labelled with step, subtask, instruction and outcome.
    Export(export::ExportCommand),
    /// A run folder's report.html: success, per-task failures grouped by reason, the recorded
    /// failures as animations with the commands that replay them (`eval` writes it too).
    Report(report::ReportCommand),
    /// Render every camera of a scene: PNG colour, .npy depth, 16-bit PNG depth, cameras.json.
    Render(render::RenderCommand),
}

impl Cli {
    /// Runs the command.
    pub fn run(self) -> Result<()> {
        match self.command {
            Command::Info(c) => c.run(),
            Command::Rollout(c) => c.run(),
            Command::Bench(c) => c.run(),
            Command::Eval(c) => c.run(),
            Command::Chains(c) => c.run(),
            Command::Dataset(c) => c.run(),
            Command::Tasks(c) => c.run(),
            Command::Doctor(c) => c.run(),
            Command::Validate(c) => c.run(),
            Command::Replay(c) => c.run(),
            Command::Inspect(c) => c.run(),
            Command::Export(c) => c.run(),
            Command::Report(c) => c.run(),
            Command::Render(c) => c.run(),
        }
    }
}

/// A result that is not an error of playtable's but must set the exit status (a replay that
/// diverged: 3; a failed gate: 4).
#[derive(Debug)]
pub struct Exit(pub i32, pub String);

impl std::fmt::Display for Exit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.1)
    }
}

impl std::error::Error for Exit {}
