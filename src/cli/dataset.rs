//! `playtable dataset`: the scripted expert's play (in CALVIN's relative action space)
//! written as training data.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use indicatif::ProgressBar;
use playtable::dataset::calvin::{finish, CalvinOptions, CalvinWriter};
use playtable::dataset::FrameOptions;
use playtable::eval::{ChainResult, Evaluator, Observer, Progress, RecordMode};

use super::chain_list::ChainListArgs;
use super::eval::{chains_bar, parse_jobs, parse_worlds};
use super::start::load_scene;

/// The policy that generates the data: the expert, moving at most one relative action per
/// step.
const EXPERT: &str = "scripted-rel";

/// A dataset's layout.
#[derive(Clone, Copy, clap::ValueEnum)]
enum FormatArg {
    /// calvin_agent's: one episode_NNNNNNN.npz per frame, training/ and validation/.
    Calvin,
    /// The CALVIN layout, then a LeRobotDataset (v3.0) in DIR/lerobot written by lerobot's own
    /// writer (needs a Python with lerobot and playtable: PLAYTABLE_PYTHON, default python3).
    Lerobot,
}

/// The options of `playtable dataset`.
#[derive(clap::Args)]
pub struct DatasetCommand {
    /// Bundled scene name or path.
    #[arg(long, default_value = "D")]
    scene: String,
    /// The layout to write.
    #[arg(long, value_enum, default_value = "calvin")]
    format: FormatArg,
    #[command(flatten)]
    list: ChainListArgs,
    /// Output folder (an interrupted run with the same options resumes in it).
    #[arg(long)]
    out: PathBuf,
    /// Worker threads, 1 to 1024 (default: all cores); the files do not depend on it.
    #[arg(long, value_parser = parse_jobs)]
    jobs: Option<usize>,
    /// Worlds each worker steps side by side when the cameras are rendered, 1 to 64: their
    /// images are rendered in one submission, which shares the rasterizer's fixed costs;
    /// results do not depend on it.
    #[arg(long, value_parser = parse_worlds, default_value_t = 1)]
    worlds: usize,
    /// Apply the scene's seeded [variation] to each chain.
    #[arg(long)]
    vary: bool,
    /// Chains (the last ones) written to validation/ (default: a tenth, at least one when
    /// there are two chains or more).
    #[arg(long)]
    validation: Option<usize>,
    /// Leave the depth images out.
    #[arg(long)]
    no_depth: bool,
    /// Leave all camera images out (the cameras are not rendered): state-only data, for
    /// state policies and CALVIN's `state_only` observation space; several times faster.
    #[arg(long)]
    no_images: bool,
    /// Deflate each frame's arrays (as np.savez_compressed): smaller, slower.
    #[arg(long)]
    compress: bool,
    /// Language embeddings for the windows: a JSON object from instruction to vector (every
    /// training variant of scenes/tasks.toml, and each task's eval instruction).
    #[arg(long)]
    lang_embeddings: Option<PathBuf>,
}

impl DatasetCommand {
    pub fn run(self) -> Result<()> {
        if self.list.chains.is_none() && self.list.sequences.is_none() {
            bail!("--chains N is required (a chain is about 370 frames, ~120 MB with depth)");
        }
        if self.no_images && matches!(self.format, FormatArg::Lerobot) {
            bail!(
                "--no-images with --format lerobot: LeRobot episodes are written with their images"
            );
        }
        let scene = load_scene(&self.scene)?;
        let list = self.list.list()?;
        let chains = list.len();
        let validation =
            self.validation
                .unwrap_or(if chains >= 2 { (chains / 10).max(1) } else { 0 });
        if validation > chains {
            bail!("--validation {validation}: there are only {chains} chains");
        }
        let options = CalvinOptions {
            validation,
            frames: FrameOptions {
                images: !self.no_images,
                depth: !self.no_depth,
                compress: self.compress,
            },
        };
        let jobs = self.jobs.unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        });
        let writer = CalvinWriter::new(&self.out, self.list.seed, options.clone());
        let bar = Bar::new(
            std::io::IsTerminal::is_terminal(&std::io::stderr()),
            self.out.join("chains"),
        );
        let scene_name = scene.name.clone();
        let outcome = Evaluator::new(scene, &self.scene)
            .named(EXPERT)
            .seed(self.list.seed)
            .jobs(jobs)
            .worlds(self.worlds)
            .record(RecordMode::None, 0)
            .vary(self.vary)
            .chain_list(list)
            .out(&self.out)
            .writer(&writer)
            .observer(&bar)
            .run();
        bar.bar.finish_and_clear();
        let outcome = outcome?;
        let report = finish(
            &self.out,
            &scene_name,
            chains,
            &options,
            self.lang_embeddings.as_deref(),
        )
        .with_context(|| format!("finishing the dataset in {}", self.out.display()))?;
        let seconds = bar.started.elapsed().as_secs_f64();
        let new_frames = bar.frames.load(Ordering::Relaxed);
        outln!(
            "dataset ({}) of scene {} in {}: {} chains, expert avg len {:.3}",
            report.format,
            report.scene,
            self.out.display(),
            chains,
            outcome.report.scores.avg_len
        );
        for (name, s) in &report.splits {
            outln!(
                "  {name:<10} {:>8} frames  {:>4} play segments  {:>5} language windows  {:.1} MB ({:.0} KB per frame)",
                s.frames,
                s.episodes,
                s.windows,
                s.bytes as f64 / 1e6,
                s.bytes as f64 / 1e3 / s.frames.max(1) as f64
            );
        }
        let failed: u64 = report.attempts.values().map(|a| a[1]).sum();
        outln!("  failed attempts (kept as unlabelled play): {failed}");
        if !report.unstable_chains.is_empty() {
            outln!(
                "  chains dropped because the physics blew up: {:?}",
                report.unstable_chains
            );
        }
        if new_frames > 0 {
            outln!(
                "  {new_frames} frames written in {seconds:.1} s ({:.0} frames/s)",
                new_frames as f64 / seconds
            );
        }
        if let FormatArg::Lerobot = self.format {
            to_lerobot(&self.out)?;
        }
        if !report.embeddings {
            outln!(
                "  no language embeddings: the windows have `ann` and `task` but no `emb`; add them with \
                 --lang-embeddings FILE (rerun in the same --out: only the index files are rewritten) \
                 or python -m playtable.datasets embed {} (sentence-transformers)",
                self.out.display()
            );
        }
        Ok(())
    }
}

/// Converts the CALVIN-layout frames in `out` into a LeRobotDataset at `out/lerobot` with
/// lerobot's own writer, through the Python package (`python -m playtable.datasets lerobot`).
/// Written to a temporary folder and renamed, so `out/lerobot` is complete or absent.
fn to_lerobot(out: &std::path::Path) -> Result<()> {
    let dest = out.join("lerobot");
    if dest.exists() {
        outln!("  {} already holds the LeRobotDataset", dest.display());
        return Ok(());
    }
    let partial = out.join(".lerobot.partial");
    if partial.exists() {
        std::fs::remove_dir_all(&partial)
            .with_context(|| format!("removing {}", partial.display()))?;
    }
    let python = std::env::var("PLAYTABLE_PYTHON").unwrap_or_else(|_| "python3".into());
    let status = std::process::Command::new(&python)
        .args(["-m", "playtable.datasets", "lerobot"])
        .arg(out)
        .arg(&partial)
        .stdout(std::process::Stdio::null())
        .status()
        .with_context(|| format!("--format lerobot runs `{python} -m playtable.datasets lerobot`: cannot start {python} (set PLAYTABLE_PYTHON to a Python with lerobot and playtable)"))?;
    if !status.success() {
        // Nothing half-written stays behind.
        let _ = std::fs::remove_dir_all(&partial);
        bail!(
            "--format lerobot: `{python} -m playtable.datasets lerobot {} {}` failed ({status}); it needs lerobot              (pip install lerobot) and playtable's Python package in that Python (PLAYTABLE_PYTHON names another).              The CALVIN-format frames are complete: rerun the same command to convert only",
            out.display(),
            partial.display()
        );
    }
    std::fs::rename(&partial, &dest)
        .with_context(|| format!("renaming {} to {}", partial.display(), dest.display()))?;
    outln!(
        "  LeRobotDataset (v3.0) in {}: LeRobotDataset(repo_id, root=\"{}\")",
        dest.display(),
        dest.display()
    );
    Ok(())
}

/// The progress bar: chains, frames, frames/s, disk written.
struct Bar {
    bar: ProgressBar,
    chains_dir: PathBuf,
    started: Instant,
    frames: AtomicU64,
    bytes: AtomicU64,
}

impl Bar {
    fn new(visible: bool, chains_dir: PathBuf) -> Bar {
        Bar {
            bar: chains_bar(visible),
            chains_dir,
            started: Instant::now(),
            frames: AtomicU64::new(0),
            bytes: AtomicU64::new(0),
        }
    }
}

impl Observer for Bar {
    fn started(&self, p: &Progress) {
        self.bar.set_length(p.total as u64);
        self.bar.set_position(p.done as u64);
    }

    fn chain_finished(&self, result: &ChainResult, p: &Progress) {
        if let Ok(s) = playtable::dataset::read_summary(&self.chains_dir, result.index) {
            self.frames.fetch_add(s.frames, Ordering::Relaxed);
            self.bytes.fetch_add(s.bytes, Ordering::Relaxed);
        }
        let frames = self.frames.load(Ordering::Relaxed);
        self.bar.set_message(format!(
            "{frames} frames  {:.0} frames/s  {:.2} GB  expert avg len {:.3}",
            frames as f64 / self.started.elapsed().as_secs_f64().max(1e-9),
            self.bytes.load(Ordering::Relaxed) as f64 / 1e9,
            p.avg_len
        ));
        self.bar.set_position(p.done as u64);
    }

    fn warning(&self, message: &str) {
        self.bar.suspend(|| eprintln!("warning: {message}"));
    }
}
