//! `playtable report`: a run folder's `report.html` (also written by `eval` and `eval merge`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use playtable::files;
use playtable::reports::html::{render, Baseline, PageData, PageOptions};

/// The options of `playtable report`.
#[derive(clap::Args)]
pub struct ReportCommand {
    /// The run's output folder (results.json, run.json, chains.jsonl, recordings/).
    dir: PathBuf,
    /// Where the page goes (default: DIR/report.html; `-` for standard output).
    #[arg(long)]
    out: Option<PathBuf>,
    /// A run to compare with: its results.json (and the chains.jsonl beside it, if any).
    #[arg(long)]
    baseline: Option<PathBuf>,
    /// More folders to look for recordings/chain_NNNN.mcap in (a merged run's shard folders).
    /// Repeatable.
    #[arg(long = "recordings", value_name = "DIR")]
    recordings: Vec<PathBuf>,
    /// Every how many control steps a frame goes into an animation.
    #[arg(long, default_value_t = PageOptions::default().every as u64, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    every: u64,
    /// Animations at most (the first recorded failed chains by index).
    #[arg(long, default_value_t = PageOptions::default().max_animations)]
    max_animations: usize,
}

impl ReportCommand {
    pub fn run(self) -> Result<()> {
        let opts = PageOptions {
            every: self.every as usize,
            max_animations: self.max_animations,
        };
        let out = self.out.unwrap_or_else(|| self.dir.join("report.html"));
        let baseline = self.baseline.as_deref().map(Baseline::read).transpose()?;
        let data = write_report(&self.dir, &out, baseline, &self.recordings, &opts)?;
        if out.as_os_str() != "-" {
            outln!(
                "{}: {} tasks, {} failed chains grouped, {} animations",
                out.display(),
                data.report.scores.per_task.len(),
                data.chains
                    .iter()
                    .filter(|r| r.completed < r.tasks.len())
                    .count(),
                data.animations.len()
            );
        }
        Ok(())
    }
}

/// Reads run folder `dir`, and writes its page, against `baseline` if any, to `out`.
pub(super) fn write_report(
    dir: &Path,
    out: &Path,
    baseline: Option<Baseline>,
    recording_dirs: &[PathBuf],
    opts: &PageOptions,
) -> Result<PageData> {
    let data = PageData::read(dir, recording_dirs, baseline, opts)
        .with_context(|| format!("making the report of {}", dir.display()))?;
    let html = render(&data);
    files::write_atomically(out, |w| Ok(w.write_all(html.as_bytes())?))
        .with_context(|| format!("{}: cannot write the report", out.display()))?;
    Ok(data)
}
