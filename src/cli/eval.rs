//! `playtable eval` and `playtable eval merge`: CALVIN's protocol, gates and CI reports.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use playtable::eval::{
    ChainResult, Evaluator, Observer, Progress, RecordMode, RenderMode, RunReport,
};
use playtable::files;
use playtable::reports::html::{Baseline, PageOptions};
use playtable::sim::input::{limits, read_text};

use super::chain_list::ChainListArgs;
use super::start::load_scene;
use super::Exit;

/// The options of `playtable eval`.
#[derive(clap::Args)]
pub struct EvalCommand {
    #[command(subcommand)]
    merge: Option<EvalSubcommand>,
    #[command(flatten)]
    args: Box<EvalArgs>,
}

#[derive(clap::Subcommand)]
enum EvalSubcommand {
    /// Combine the outputs of `--shard I/N` runs into one report.
    Merge {
        /// The shard output folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where the merged chains.jsonl, results.json and report.html go.
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        report: ReportArgs,
    },
}

/// When to render, as the command line spells it.
#[derive(Clone, Copy, clap::ValueEnum)]
enum RenderArg {
    /// When the policy needs images.
    Auto,
    /// Every step.
    Always,
    /// Never.
    Never,
}

/// What to record, as the command line spells it.
#[derive(Clone, Copy, clap::ValueEnum)]
enum RecordArg {
    /// Nothing.
    None,
    /// The failed chains (the first --max-recordings by index), re-run with cameras.
    Failures,
    /// Every chain.
    All,
}

/// The options of an evaluation run.
#[derive(clap::Args)]
struct EvalArgs {
    /// Bundled scene name or path.
    #[arg(long, default_value = "D")]
    scene: String,
    /// The policy: built in (scripted, scripted-rel, noop, random) or an ONNX model,
    /// onnx:PATH[,action_type=T][,execute=N][,embeddings=FILE] (docs/policies.md).
    #[arg(long, default_value = "scripted")]
    policy: String,
    #[command(flatten)]
    list: ChainListArgs,
    /// Worker threads, 1 to 1024 (default: all cores).
    #[arg(long, value_parser = parse_jobs)]
    jobs: Option<usize>,
    /// Worlds each worker steps side by side when the cameras are rendered, 1 to 64: their
    /// images are rendered in one submission, which shares the rasterizer's fixed costs;
    /// results do not depend on it.
    #[arg(long, value_parser = parse_worlds, default_value_t = 1)]
    worlds: usize,
    /// Run only shard I of N: chains whose index % N == I. Either number may be `env:VAR`,
    /// read from the environment (env:JOB_COMPLETION_INDEX/4 on a Kubernetes Indexed Job,
    /// env:SLURM_ARRAY_TASK_ID/env:SLURM_ARRAY_TASK_COUNT on a Slurm array).
    #[arg(long, value_parser = parse_shard)]
    shard: Option<(usize, usize)>,
    /// Render the cameras: when the policy needs images, always, or never.
    #[arg(long, value_enum, default_value = "auto")]
    render: RenderArg,
    /// Output folder: chains.jsonl, results.json, run.json, report.html, recordings/.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Record chains to DIR/recordings/chain_NNNN.mcap: none, the failed ones, or all.
    #[arg(long, value_enum, default_value = "failures")]
    record: RecordArg,
    /// With `--record failures`, record at most this many (the first failed chains by index).
    #[arg(long, default_value_t = 10)]
    max_recordings: usize,
    /// Apply the scene's seeded [variation] (looks, block sizes, distractors) to each chain,
    /// drawn from (seed, chain index).
    #[arg(long)]
    vary: bool,
    #[command(flatten)]
    report: ReportArgs,
}

/// Gates and CI reports, for `eval` and `eval merge`.
#[derive(clap::Args)]
struct ReportArgs {
    /// Fail (exit 4) unless METRIC reaches VALUE: avg_len=3.5, success@K=0.8 (K = 1..5),
    /// task:NAME=0.9. Repeatable.
    #[arg(long = "fail-under", value_name = "METRIC=VALUE")]
    fail_under: Vec<playtable::gates::Gate>,
    /// A stored results.json to compare the average length with.
    #[arg(long)]
    baseline: Option<PathBuf>,
    /// With --baseline: fail (exit 4) when the average length drops by more than this.
    #[arg(long, requires = "baseline", default_value_t = 0.0)]
    max_drop: f64,
    /// Write a JUnit XML report: one test case per chain.
    #[arg(long)]
    junit: Option<PathBuf>,
    /// Write a Markdown summary (success@1..5, per task, gates) for a CI job page.
    #[arg(long)]
    summary: Option<PathBuf>,
}

impl EvalCommand {
    pub fn run(self) -> Result<()> {
        match self.merge {
            Some(EvalSubcommand::Merge { dirs, out, report }) => {
                let merged = playtable::eval::merge(&dirs, &out)?;
                let printed = print_table(&merged.report);
                // The shards' recordings stay in their folders; the page finds them there.
                finish_report(&merged.report, &merged.chains, &out, &dirs, &report)?;
                printed
            }
            None => self.args.run(),
        }
    }
}

impl EvalArgs {
    fn run(self) -> Result<()> {
        let out = self.out.clone().context("--out DIR is required")?;
        let scene = load_scene(&self.scene)?;
        let jobs = self.jobs.unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        });
        let mut evaluator = Evaluator::new(scene, &self.scene)
            .named(&self.policy)
            .seed(self.list.seed)
            .jobs(jobs)
            .worlds(self.worlds)
            .shard(self.shard)
            .render(match self.render {
                RenderArg::Auto => RenderMode::Auto,
                RenderArg::Always => RenderMode::Always,
                RenderArg::Never => RenderMode::Never,
            })
            .record(
                match self.record {
                    RecordArg::None => RecordMode::None,
                    RecordArg::Failures => RecordMode::Failures,
                    RecordArg::All => RecordMode::All,
                },
                self.max_recordings,
            )
            .vary(self.vary)
            .out(&out);
        evaluator = evaluator.chain_list(self.list.list()?);
        let bar = Bar::new(std::io::IsTerminal::is_terminal(&std::io::stderr()));
        let outcome = evaluator.observer(&bar).run();
        bar.0.finish_and_clear();
        let outcome = outcome?;
        // The reports and gates do not depend on the table reaching stdout.
        let printed = print_table(&outcome.report);
        finish_report(&outcome.report, &outcome.chains, &out, &[], &self.report)?;
        printed
    }
}

/// The progress bar on stderr (hidden when stderr is not a terminal); warnings print above it.
struct Bar(ProgressBar);

impl Bar {
    fn new(visible: bool) -> Bar {
        Bar(chains_bar(visible))
    }
}

/// A progress bar over chains on stderr, hidden when stderr is not a terminal (`eval`,
/// `dataset`).
pub(super) fn chains_bar(visible: bool) -> ProgressBar {
    let bar = if visible {
        ProgressBar::new(0)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} chains  {msg}  [{elapsed_precise} < {eta_precise}]",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

impl Observer for Bar {
    fn started(&self, p: &Progress) {
        self.0.set_length(p.total as u64);
        self.0.set_position(p.done as u64);
    }

    fn chain_finished(&self, _result: &ChainResult, p: &Progress) {
        self.0.set_message(format!(
            "avg len {:.3}  {:.0} steps/s",
            p.avg_len, p.steps_per_second
        ));
        self.0.set_position(p.done as u64);
    }

    fn warning(&self, message: &str) {
        self.0.suspend(|| eprintln!("warning: {message}"));
    }
}

/// The table printed at the end of a run.
fn print_table(report: &RunReport) -> Result<()> {
    let s = &report.scores;
    outln!(
        "policy {} on scene {}: {} chains",
        report.policy,
        report.scene,
        s.chains
    );
    for (k, rate) in s.success_rate.iter().enumerate() {
        outln!("  {} in a row: {:6.1}%", k + 1, rate * 100.0);
    }
    outln!("  average length: {:.3}", s.avg_len);
    outln!("  per task (success / attempts):");
    for (name, t) in &s.per_task {
        outln!(
            "    {name:<26} {:>4} / {:<4} {:6.1}%",
            t.success,
            t.attempts,
            100.0 * t.success as f64 / t.attempts.max(1) as f64
        );
    }
    outln!(
        "  {} steps in {:.1} s ({:.0} steps/s)",
        s.steps,
        report.wall_seconds,
        report.steps_per_second
    );
    if let Some(t) = report.policy_seconds_per_call() {
        outln!("  policy: {:.3} ms per call", t * 1e3);
    }
    Ok(())
}

/// Writes `report.html` and the JUnit and Markdown reports, and checks the gates of a
/// finished run.
fn finish_report(
    report: &RunReport,
    chains: &[ChainResult],
    out: &Path,
    recording_dirs: &[PathBuf],
    args: &ReportArgs,
) -> Result<()> {
    // The gate needs only the baseline's `avg_len`; the page needs its scores. A baseline
    // the page cannot use is left off the page, not an error of the run.
    let page_baseline = match &args.baseline {
        Some(path) => match Baseline::read(path) {
            Ok(b) => Some(b),
            Err(e) => {
                eprintln!("warning: report.html is made without the baseline: {e}");
                None
            }
        },
        None => None,
    };
    super::report::write_report(
        out,
        &out.join("report.html"),
        page_baseline,
        recording_dirs,
        &PageOptions::default(),
    )?;
    let baseline = match &args.baseline {
        Some(path) => {
            let text = read_text(path, limits::RUN_FILE, "baseline results.json")?;
            let v: serde_json::Value = serde_json::from_str(&text)
                .with_context(|| format!("{}: not a results.json", path.display()))?;
            let avg = v["avg_len"].as_f64().with_context(|| {
                format!("{}: field `avg_len`: expected a number", path.display())
            })?;
            Some((avg, args.max_drop))
        }
        None => None,
    };
    let failures: Vec<String> =
        playtable::gates::check_all(&report.scores, &args.fail_under, baseline)
            .iter()
            .map(|f| f.to_string())
            .collect();
    if let Some(path) = &args.junit {
        let xml = playtable::reports::junit(report, chains, out);
        files::write_atomically(path, |w| Ok(w.write_all(xml.as_bytes())?))?;
    }
    if let Some(path) = &args.summary {
        let md = playtable::reports::summary(report, &failures);
        files::write_atomically(path, |w| Ok(w.write_all(md.as_bytes())?))?;
    }
    if failures.is_empty() {
        if !args.fail_under.is_empty() || baseline.is_some() {
            outln!("all gates passed");
        }
        return Ok(());
    }
    Err(Exit(4, failures.join("\n")).into())
}

/// `--jobs`: a whole number from 1 to 1024 (more threads than that only cost memory).
pub(super) fn parse_jobs(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if (1..=1024).contains(&n) => Ok(n),
        _ => Err(format!("expected a whole number from 1 to 1024, got `{s}`")),
    }
}

/// `--worlds`: a whole number from 1 to 64.
pub(super) fn parse_worlds(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if (1..=64).contains(&n) => Ok(n),
        _ => Err(format!("expected a whole number from 1 to 64, got `{s}`")),
    }
}

/// One number of a shard spec: a literal or `env:VAR`.
fn shard_number(s: &str, what: &str) -> Result<usize, String> {
    let text = match s.strip_prefix("env:") {
        Some(var) => std::env::var(var)
            .map_err(|_| format!("shard {what}: environment variable {var} is not set"))?,
        None => s.to_string(),
    };
    text.trim()
        .parse()
        .map_err(|_| format!("bad shard {what} `{text}`: expected a whole number"))
}

fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let (i, n) = s
        .split_once('/')
        .ok_or_else(|| format!("expected I/N, got `{s}`"))?;
    let (i, n) = (shard_number(i, "index")?, shard_number(n, "count")?);
    if n == 0 || i >= n {
        return Err(format!("expected 0 <= I < N, got {i}/{n}"));
    }
    Ok((i, n))
}
