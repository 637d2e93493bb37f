//! The `playtable` command line.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use playtable::env::Env;
use playtable::sim::{Action, Scene, TaskTable, World};
use playtable::{files, images};
use serde_json::json;

#[derive(Parser)]
#[command(
    name = "playtable",
    version,
    about = "CALVIN-like simulation and evaluation for robot manipulation"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Bodies, joints with ranges, cameras and surfaces of a scene.
    Info {
        /// Bundled scene name (A, B, C, D, swapped) or path to a scene .toml file.
        #[arg(long, default_value = "D")]
        scene: String,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Run an action file and write one JSON line per control step.
    Rollout {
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
    },
    /// Time one control step (8 physics substeps + IK + observation vectors), and with
    /// `--render` also rendering both cameras and reading colour and depth back.
    Bench {
        /// Bundled scene name or path.
        #[arg(long, default_value = "D")]
        scene: String,
        /// Number of control steps to time.
        #[arg(long, default_value_t = 2000)]
        steps: usize,
        /// Also time rendering every camera each step.
        #[arg(long)]
        render: bool,
        /// Also time recording each rendered step (images, calibration, transforms, state,
        /// action) to an MCAP file in the temporary folder.
        #[arg(long, requires = "render")]
        record: bool,
    },
    /// Score a policy on CALVIN's long-horizon protocol (`eval merge DIR...` combines shards).
    #[command(args_conflicts_with_subcommands = true)]
    Eval {
        #[command(subcommand)]
        merge: Option<EvalCommand>,
        #[command(flatten)]
        args: Box<EvalArgs>,
    },
    /// The task table, and why each task does or does not count as done between two states.
    Tasks {
        #[command(subcommand)]
        command: TasksCommand,
    },
    /// Which graphics adapter renders, and whether rendering both cameras works.
    Doctor {
        /// Bundled scene name or path to render as the check.
        #[arg(long, default_value = "D")]
        scene: String,
    },
    /// Check a scene file and everything it names; list every problem with file, line,
    /// column and field (exit 0 only for a valid scene).
    Validate {
        /// A scene .toml file, or a bundled scene name.
        scene: String,
        /// Print JSON: {"valid": bool, "problems": [{path, line, column, field, message}]}.
        #[arg(long)]
        json: bool,
    },
    /// Re-simulate a recording: `--verify` checks every step bit for bit (exit 3 on the first
    /// difference); `--from STEP --policy NAME` continues the recorded chain with a policy.
    Replay {
        /// The recording (.mcap).
        file: PathBuf,
        /// Check every step's robot_obs and scene_obs against the recording.
        #[arg(long, conflicts_with_all = ["from", "policy"])]
        verify: bool,
        /// Apply the recorded actions up to this control step, then let `--policy` act.
        #[arg(long, requires = "policy")]
        from: Option<u64>,
        /// Built-in policy that continues from `--from`: scripted, noop, random.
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
    },
    /// Summarize a recording: scene, chain, instructions, per-subtask outcome and steps, channels.
    Inspect {
        /// The recording (.mcap).
        file: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Export a recording's camera images, labelled with step, subtask, instruction and outcome.
    Export {
        /// The recording (.mcap).
        file: PathBuf,
        /// Write an animated GIF.
        #[arg(long)]
        gif: Option<PathBuf>,
        /// Write one PNG per exported step into this folder.
        #[arg(long)]
        frames: Option<PathBuf>,
        /// Export every N-th step.
        #[arg(long, default_value_t = 1)]
        every: usize,
    },
    /// Render every camera of a scene: PNG colour, .npy depth, 16-bit PNG depth, cameras.json.
    Render {
        /// Scene to render (a bundled name or a .toml path); the same as --scene.
        #[arg(value_name = "SCENE", conflicts_with = "scene")]
        file: Option<String>,
        #[command(flatten)]
        state: StartArgs,
        /// Output folder (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Also write grid.png: N seeded random layouts (seeds S, S+1, ...) from the overview
        /// camera, side by side.
        #[arg(long, value_name = "N")]
        grid: Option<usize>,
    },
}

/// Which scene, and the state to start from.
#[derive(clap::Args)]
struct StartArgs {
    /// Bundled scene name (A, B, C, D, swapped) or path to a scene .toml file.
    #[arg(long, default_value = "D")]
    scene: String,
    /// Reset file {"robot_obs": [...15], "scene_obs": [...24]}; default: a seeded random layout.
    #[arg(long)]
    reset: Option<PathBuf>,
    /// Seed of the random layout when no reset file is given.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// The options of `playtable eval`.
#[derive(clap::Args)]
struct EvalArgs {
    /// Bundled scene name or path.
    #[arg(long, default_value = "D")]
    scene: String,
    /// Built-in policy: scripted, noop, random.
    #[arg(long, default_value = "scripted")]
    policy: String,
    /// Number of chains.
    #[arg(long, default_value_t = 1000)]
    chains: usize,
    /// Seed of the chain list (and of seeded policies).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// A chain list in CALVIN's published format instead of a generated one.
    #[arg(long)]
    sequences: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Run only shard I of N: chains whose index % N == I. Either number may be `env:VAR`,
    /// read from the environment (env:JOB_COMPLETION_INDEX/4 on a Kubernetes Indexed Job,
    /// env:SLURM_ARRAY_TASK_ID/env:SLURM_ARRAY_TASK_COUNT on a Slurm array).
    #[arg(long, value_parser = parse_shard)]
    shard: Option<(usize, usize)>,
    /// Render the cameras: when the policy needs images, always, or never.
    #[arg(long, value_enum, default_value = "auto")]
    render: playtable::run::RenderMode,
    /// Output folder: chains.jsonl, results.json, run.json, recordings/.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Record chains to DIR/recordings/chain_NNNN.mcap: none, the failed ones, or all.
    #[arg(long, value_enum, default_value = "failures")]
    record: playtable::run::RecordMode,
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

#[derive(Subcommand)]
enum EvalCommand {
    /// Combine the outputs of `--shard I/N` runs into one report.
    Merge {
        /// The shard output folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where the merged chains.jsonl and results.json go.
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        report: ReportArgs,
    },
}

#[derive(Subcommand)]
enum TasksCommand {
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

fn main() {
    // lavapipe prints warnings at every start without a runtime dir; give it a private one.
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let dir = std::env::temp_dir().join(format!("playtable-runtime-{}", std::process::id()));
        if std::fs::create_dir_all(&dir).is_ok() {
            // Single-threaded here, before anything reads the environment.
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    }
    if let Err(e) = run(Cli::parse()) {
        if let Some(Exit(code, message)) = e.downcast_ref::<Exit>() {
            eprintln!("{message}");
            std::process::exit(*code);
        }
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

/// A result that is not an error of playtable's but must set the exit status (a replay that
/// diverged: 3).
#[derive(Debug)]
struct Exit(i32, String);

impl std::fmt::Display for Exit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.1)
    }
}

impl std::error::Error for Exit {}

fn load_world(spec: &str) -> Result<World> {
    let scene = Scene::load(spec).with_context(|| format!("loading scene `{spec}`"))?;
    World::new(&scene).with_context(|| format!("building the world of scene `{spec}`"))
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Info { scene, json } => info(&scene, json),
        Command::Rollout {
            state,
            actions,
            out,
            record,
        } => rollout(&state, &actions, out.as_deref(), record.as_deref()),
        Command::Replay {
            file,
            verify,
            from,
            policy,
            record,
            scene,
            json,
        } => match (verify, from, policy) {
            (true, _, _) => replay_verify(&file, scene.as_deref(), json),
            (false, Some(from), Some(policy)) => replay_from(
                &file,
                scene.as_deref(),
                from,
                &policy,
                record.as_deref(),
                json,
            ),
            _ => anyhow::bail!("replay: give --verify, or --from STEP --policy NAME"),
        },
        Command::Inspect { file, json } => inspect(&file, json),
        Command::Validate { scene, json } => validate(&scene, json),
        Command::Export {
            file,
            gif,
            frames,
            every,
        } => export(&file, gif.as_deref(), frames.as_deref(), every),
        Command::Bench {
            scene,
            steps,
            render,
            record,
        } => bench(&scene, steps, render, record),
        Command::Doctor { scene } => doctor(&scene),
        Command::Tasks {
            command: TasksCommand::List { json },
        } => tasks_list(json),
        Command::Tasks {
            command:
                TasksCommand::Explain {
                    scene,
                    start,
                    end,
                    json,
                },
        } => tasks_explain(&scene, &start, &end, json),
        Command::Eval {
            merge: Some(EvalCommand::Merge { dirs, out, report }),
            ..
        } => {
            let results = playtable::run::merge(&dirs, &out)?;
            playtable::run::print_table(&results);
            finish_report(&results, &out, &report)
        }
        Command::Eval { merge: None, args } => {
            let EvalArgs {
                scene,
                policy,
                chains,
                seed,
                sequences,
                jobs,
                shard,
                render,
                out,
                record,
                max_recordings,
                vary,
                report: report_args,
            } = *args;
            let out = out.context("--out DIR is required")?;
            let scene_spec = scene;
            let scene = Scene::load(&scene_spec)
                .with_context(|| format!("loading scene `{scene_spec}`"))?;
            let jobs = jobs.unwrap_or_else(|| {
                std::thread::available_parallelism()
                    .map(|n| n.get())
                    .unwrap_or(1)
            });
            let progress = std::io::IsTerminal::is_terminal(&std::io::stderr());
            let opts = playtable::run::EvalOptions {
                scene,
                policy,
                chains,
                seed,
                sequences,
                jobs,
                shard,
                render,
                out,
                progress,
                record,
                max_recordings,
                scene_spec,
                vary,
            };
            let report = playtable::run::eval(&opts)?;
            playtable::run::print_table(&report);
            finish_report(&report, &opts.out, &report_args)
        }
        Command::Render {
            file,
            mut state,
            out,
            grid,
        } => {
            if let Some(f) = file {
                state.scene = f;
            }
            render(&state, &out, grid)
        }
    }
}

fn info(spec: &str, as_json: bool) -> Result<()> {
    let world = load_world(spec)?;
    let s = &world.scene;
    let names = ["door", "drawer", "button", "switch"];
    let parts = &s.desk.parts;
    let joints = [
        &parts.door_joint,
        &parts.drawer_joint,
        &parts.button_joint,
        &parts.switch_joint,
    ];
    let ranges = world.part_ranges();
    let report = json!({
        "scene": s.name,
        "description": s.description,
        "source": s.path(),
        "robot": {
            "urdf": s.robot.urdf,
            "base_position": s.robot.base_position,
            "arm_joints": s.robot.control.arm_joints,
            "ik_lower": s.robot.control.ik_lower,
            "ik_upper": s.robot.control.ik_upper,
            "neutral_joints": s.robot.neutral_joints,
        },
        "desk": { "urdf": s.desk.urdf, "position": s.desk.position },
        "parts": names.iter().zip(joints).zip(ranges).map(|((n, j), r)| json!({"part": n, "joint": j, "range": r})).collect::<Vec<_>>(),
        "blocks": s.blocks.iter().map(|b| json!({"name": b.name, "urdf": b.urdf, "color": b.color, "mass": b.mass, "friction": b.friction})).collect::<Vec<_>>(),
        "surfaces": s.surfaces,
        "cameras": s.cameras,
        "physics": s.physics,
    });
    if as_json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!("scene {} — {}", s.name, s.description);
    println!("  source: {}", s.path().display());
    println!("robot {} at {:?}", s.robot.urdf, s.robot.base_position);
    for (i, j) in s.robot.control.arm_joints.iter().enumerate() {
        println!(
            "  {j}: [{:.4}, {:.4}] rad, neutral {:.4}",
            s.robot.control.ik_lower[i], s.robot.control.ik_upper[i], s.robot.neutral_joints[i]
        );
    }
    println!("desk {}", s.desk.urdf);
    for ((n, j), r) in names.iter().zip(joints).zip(ranges) {
        println!("  {n:<7} {j}: [{:.3}, {:.3}] m", r[0], r[1]);
    }
    println!("blocks (scene_obs order)");
    for b in &s.blocks {
        println!(
            "  {:<5} {} mass {} kg, friction {}",
            b.name, b.urdf, b.mass, b.friction
        );
    }
    println!("surfaces");
    for (n, b) in &s.surfaces {
        println!(
            "  {n:<13} x [{:.2}, {:.2}]  y [{:.2}, {:.2}]  z {:.2}",
            b.min[0], b.max[0], b.min[1], b.max[1], b.min[2]
        );
    }
    println!("cameras");
    for (n, c) in &s.cameras {
        let mount = c
            .link
            .as_ref()
            .map(|l| format!("on link {l}"))
            .unwrap_or_else(|| "fixed".into());
        println!(
            "  {n:<8} {}x{}, fov {}°, near {}, far {}, {mount}",
            c.width, c.height, c.fov_deg, c.near, c.far
        );
    }
    Ok(())
}

fn rollout(
    start: &StartArgs,
    actions: &Path,
    out: Option<&Path>,
    record: Option<&Path>,
) -> Result<()> {
    let actions = files::read_actions(actions)?;
    let mut env = load_env(&start.scene, record.is_some())?;
    reset_world(&mut env.world, start.reset.as_deref(), start.seed)?;
    let mut recorder = match record {
        Some(path) => {
            let scene = &env.world.scene;
            let start_state = match &start.reset {
                Some(p) => {
                    let s = files::read_reset(p)?;
                    playtable::record::Start::Obs {
                        robot_obs: s.robot_obs,
                        scene_obs: s.scene_obs,
                    }
                }
                None => playtable::record::Start::Random { seed: start.seed },
            };
            let meta = playtable::record::RecordingMeta {
                scene: start.scene.clone(),
                scene_name: scene.name.clone(),
                scene_hash: playtable::run::scene_hash(scene)?,
                seed: start.seed,
                start: start_state,
                chain: None,
                policy: "actions".into(),
                playtable_version: env!("CARGO_PKG_VERSION").into(),
                renderer: env.renderer().map(|r| r.identity().to_string()),
                variation_seed: None,
            };
            Some(playtable::record::Recorder::create(
                path,
                &meta,
                scene.control_period(),
            )?)
        }
        None => None,
    };
    match out {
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

fn open_recording(file: &Path) -> Result<playtable::replay::Recording> {
    Ok(playtable::replay::Recording::open(file)?)
}

fn replay_verify(file: &Path, scene: Option<&str>, as_json: bool) -> Result<()> {
    let rec = open_recording(file)?;
    let scene = rec.scene(scene)?;
    let v = rec.verify(&scene)?;
    if as_json {
        println!("{}", serde_json::to_string_pretty(&v)?);
    }
    match &v.divergence {
        None => {
            if !as_json {
                println!(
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
    use playtable::eval::{run_chain, ChainOptions};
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
    let mut policy = playtable::policy::built_in(
        policy_name,
        playtable::run::chain_seed(rec.meta.seed, chain_meta.index),
    )
    .with_context(|| {
        format!(
            "unknown policy `{policy_name}`: expected one of {}",
            playtable::policy::BUILT_IN.join(", ")
        )
    })?;
    let mut env = Env::new(&scene, record.is_some())?;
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
        &scene,
        &TaskTable::bundled(),
        chain_meta.index,
        &chain,
        policy.as_mut(),
        ChainOptions {
            renderer: env.renderer_mut(),
            recorder: recorder.as_mut(),
            forced: &rec.actions[..from as usize],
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
        println!(
            "{}",
            serde_json::to_string_pretty(
                &json!({"result": result, "recorded_completed": recorded})
            )?
        );
        return Ok(());
    }
    println!(
        "chain {}: recorded actions for steps 0..{from}, then policy {policy_name}",
        chain_meta.index
    );
    for (i, t) in result.tasks.iter().enumerate().take(result.steps.len()) {
        let outcome = if i < result.completed {
            "succeeded"
        } else {
            "failed"
        };
        println!("  {} {t}: {outcome} in {} steps", i + 1, result.steps[i]);
    }
    if let Some(f) = &result.failure {
        println!("  failure: {f}");
    }
    println!(
        "  completed {} of {} (the recording: {})",
        result.completed,
        result.tasks.len(),
        recorded.map(|c| c.to_string()).unwrap_or("?".into())
    );
    Ok(())
}

fn validate(spec: &str, as_json: bool) -> Result<()> {
    let problems = playtable::sim::validate::check(spec);
    if as_json {
        println!(
            "{}",
            serde_json::to_string_pretty(
                &json!({"valid": problems.is_empty(), "problems": problems})
            )?
        );
    } else if problems.is_empty() {
        println!("{spec}: valid");
    }
    if problems.is_empty() {
        return Ok(());
    }
    let list: Vec<String> = problems.iter().map(|p| p.to_string()).collect();
    let summary = format!(
        "{}\n{} problem{} found",
        list.join("\n"),
        problems.len(),
        if problems.len() == 1 { "" } else { "s" }
    );
    Err(Exit(1, if as_json { String::new() } else { summary }).into())
}

fn inspect(file: &Path, as_json: bool) -> Result<()> {
    let rec = open_recording(file)?;
    let m = &rec.meta;
    let period = rec
        .scene(None)
        .map(|s| s.control_period())
        .unwrap_or(1.0 / 30.0);
    let mut subtasks = Vec::new();
    for ins in &rec.instructions {
        let i = ins["subtask"].as_u64();
        let start = ins["step"].as_u64().unwrap_or(0);
        let end = rec.events.iter().find(|e| {
            e["subtask"].as_u64() == i && (e["event"] == "succeeded" || e["event"] == "failed")
        });
        subtasks.push(json!({
            "subtask": i,
            "task": ins["task"],
            "instruction": ins["instruction"],
            "outcome": end.map(|e| e["event"].clone()).unwrap_or(json!("unfinished")),
            "reason": end.and_then(|e| e.get("reason").cloned()),
            "start_step": start,
            "steps": end.and_then(|e| e["step"].as_u64()).map(|e| e - start),
        }));
    }
    let report = json!({
        "file": file,
        "meta": m,
        "steps": rec.actions.len(),
        "duration_s": rec.duration_ns as f64 * 1e-9,
        "subtasks": subtasks,
        "channels": rec.channels,
    });
    if as_json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!("{}", file.display());
    println!(
        "  scene {} ({}, hash {}), policy {}, seed {}, playtable {}",
        m.scene_name, m.scene, m.scene_hash, m.policy, m.seed, m.playtable_version
    );
    if let Some(r) = &m.renderer {
        println!("  renderer {r}");
    }
    if let Some(c) = &m.chain {
        println!("  chain {} from {:?}", c.index, c.state);
    }
    println!(
        "  {} control steps, {:.2} s simulated ({:.1} Hz)",
        rec.actions.len(),
        rec.duration_ns as f64 * 1e-9,
        1.0 / period
    );
    for s in &subtasks {
        println!(
            "  subtask {} {}: {} in {} steps (from step {}) — \"{}\"{}",
            s["subtask"].as_u64().map(|i| i + 1).unwrap_or(0),
            s["task"].as_str().unwrap_or(""),
            s["outcome"].as_str().unwrap_or(""),
            s["steps"]
                .as_u64()
                .map(|v| v.to_string())
                .unwrap_or("?".into()),
            s["start_step"],
            s["instruction"].as_str().unwrap_or(""),
            s["reason"]
                .as_str()
                .map(|r| format!(" ({r})"))
                .unwrap_or_default()
        );
    }
    println!("  channels:");
    for (topic, c) in &rec.channels {
        println!(
            "    {topic:<28} {:<26} {:>6} messages ({})",
            c.schema, c.messages, c.encoding
        );
    }
    Ok(())
}

fn export(file: &Path, gif: Option<&Path>, frames: Option<&Path>, every: usize) -> Result<()> {
    anyhow::ensure!(
        gif.is_some() || frames.is_some(),
        "export: give --gif FILE and/or --frames DIR"
    );
    let rec = open_recording(file)?;
    let images = playtable::export::frames(&rec, every)?;
    if let Some(dir) = frames {
        playtable::export::write_frames(&images, dir)?;
        println!("{}: {} frames", dir.display(), images.len());
    }
    if let Some(path) = gif {
        let fps = rec
            .scene(None)
            .map(|s| (1.0 / s.control_period() / every.max(1) as f64).round() as u32)
            .unwrap_or(30);
        playtable::export::write_gif(&images, path, fps)?;
        println!("{}: {} frames", path.display(), images.len());
    }
    Ok(())
}

fn tasks_list(as_json: bool) -> Result<()> {
    let table = TaskTable::bundled();
    if as_json {
        println!("{}", serde_json::to_string_pretty(&table.tasks)?);
        return Ok(());
    }
    for t in &table.tasks {
        println!("{:<26} cat {:>2}  {}", t.name, t.category, t.instruction);
    }
    Ok(())
}

fn tasks_explain(spec: &str, start: &Path, end: &Path, as_json: bool) -> Result<()> {
    let table = TaskTable::bundled();
    let mut world = load_world(spec)?;
    let (s, e) = (files::read_reset(start)?, files::read_reset(end)?);
    let report = playtable::eval::explain(
        &mut world,
        &table,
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
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    if let Some(tasks) = report["tasks"].as_object() {
        for (name, v) in tasks {
            if v["done"].as_bool().unwrap_or(false) {
                println!("{name}: done");
            } else {
                println!("{name}: {}", v["reason"].as_str().unwrap_or(""));
            }
        }
    }
    let completed: Vec<&str> = report["completed"]
        .as_array()
        .map(|a| a.iter().filter_map(|v| v.as_str()).collect())
        .unwrap_or_default();
    println!(
        "completed: {}",
        if completed.is_empty() {
            "none".to_string()
        } else {
            completed.join(", ")
        }
    );
    Ok(())
}

/// Writes the JUnit and Markdown reports and checks the gates of a finished run.
fn finish_report(report: &serde_json::Value, out: &Path, args: &ReportArgs) -> Result<()> {
    let results = playtable::run::read_chains(out)?;
    let scores = playtable::eval::score(&results);
    let baseline = match &args.baseline {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("{}: cannot read baseline", path.display()))?;
            let v: serde_json::Value = serde_json::from_str(&text)
                .with_context(|| format!("{}: not a results.json", path.display()))?;
            let avg = v["avg_len"].as_f64().with_context(|| {
                format!("{}: field `avg_len`: expected a number", path.display())
            })?;
            Some((avg, args.max_drop))
        }
        None => None,
    };
    let failures: Vec<String> = playtable::gates::check_all(&scores, &args.fail_under, baseline)
        .iter()
        .map(|f| f.to_string())
        .collect();
    if let Some(path) = &args.junit {
        let period = Scene::load(report["scene"].as_str().unwrap_or("D"))
            .map(|s| s.control_period())
            .unwrap_or(1.0 / 30.0);
        let xml = playtable::reports::junit(report, &results, out, period);
        files::write_atomically(path, |w| Ok(w.write_all(xml.as_bytes())?))?;
    }
    if let Some(path) = &args.summary {
        let md = playtable::reports::summary(report, &failures);
        files::write_atomically(path, |w| Ok(w.write_all(md.as_bytes())?))?;
    }
    if failures.is_empty() {
        if !args.fail_under.is_empty() || baseline.is_some() {
            println!("all gates passed");
        }
        return Ok(());
    }
    Err(Exit(4, failures.join("\n")).into())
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

fn reset_world(world: &mut World, reset: Option<&Path>, seed: u64) -> Result<()> {
    match reset {
        Some(path) => {
            let state = files::read_reset(path)?;
            world
                .reset_from_obs(&state.robot_obs, &state.scene_obs)
                .with_context(|| format!("{}: cannot reset from this state", path.display()))
        }
        None => world.reset_random(seed).context("random reset"),
    }
}

fn load_env(spec: &str, render: bool) -> Result<Env> {
    let scene = Scene::load(spec).with_context(|| format!("loading scene `{spec}`"))?;
    Env::new(&scene, render).with_context(|| format!("building scene `{spec}`"))
}

fn doctor(spec: &str) -> Result<()> {
    println!("playtable {}", env!("CARGO_PKG_VERSION"));
    match std::env::var("WGPU_BACKEND") {
        Ok(b) => println!("WGPU_BACKEND={b} (forced)"),
        Err(_) => println!("WGPU_BACKEND not set: wgpu picks the best adapter"),
    }
    let mut env = load_env(spec, true)?;
    let id = env
        .renderer()
        .map(|r| r.identity().clone())
        .context("no renderer")?;
    println!("adapter:  {}", id.name);
    println!("backend:  {}", id.backend);
    println!("driver:   {} {}", id.driver, id.driver_info);
    println!("type:     {}", id.device_type);
    let start = Instant::now();
    let images = env.render().context("rendering the scene's cameras")?;
    let first = start.elapsed();
    let start = Instant::now();
    let n = 20;
    for _ in 0..n {
        env.render()?;
    }
    let per = start.elapsed().as_secs_f64() * 1e3 / n as f64;
    for im in &images {
        let f = &im.frame;
        let drawn = f.depth.iter().filter(|d| **d < im.spec.far).count();
        anyhow::ensure!(drawn > 0, "camera `{}` rendered nothing", im.name);
        println!(
            "camera {:<8} {}x{} ok ({} of {} pixels hit geometry)",
            im.name,
            f.width,
            f.height,
            drawn,
            f.depth.len()
        );
    }
    println!("rendering works: first frame {:.1} ms, then {per:.2} ms per frame (all cameras, colour + depth read back)", first.as_secs_f64() * 1e3);
    Ok(())
}

fn render(start: &StartArgs, out: &Path, grid: Option<usize>) -> Result<()> {
    let mut env = load_env(&start.scene, true)?;
    reset_world(&mut env.world, start.reset.as_deref(), start.seed)?;
    let images = env.render()?;
    let overview = playtable::preview::overview(&mut env)?;
    std::fs::create_dir_all(out)
        .with_context(|| format!("{}: cannot create folder", out.display()))?;
    let id = env
        .renderer()
        .map(|r| r.identity().clone())
        .context("no renderer")?;
    let mut cameras = serde_json::Map::new();
    for im in &images {
        let f = &im.frame;
        images::write_rgb_png(&out.join(format!("{}_rgb.png", im.name)), f)?;
        images::write_depth_npy(&out.join(format!("{}_depth.npy", im.name)), f)?;
        images::write_depth_png(&out.join(format!("{}_depth.png", im.name)), f)?;
        let k = im.spec.intrinsics();
        let camera_from_world = im.spec.view();
        cameras.insert(
            im.name.clone(),
            json!({
                "width": f.width, "height": f.height, "fov_y_deg": im.spec.fov_y_deg,
                "near": im.spec.near, "far": im.spec.far,
                "intrinsics": {"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy},
                "eye": im.spec.eye, "forward": im.spec.forward, "up": im.spec.up,
                "camera_from_world": camera_from_world.to_cols_array_2d(),
                "world_from_camera": camera_from_world.inverse().to_cols_array_2d(),
                "conventions": "camera frame: x right, y up, looking down -z (OpenGL); matrices column-major; depth in metres along the optical axis",
            }),
        );
    }
    let report = json!({
        "scene": env.world.scene.name,
        "renderer": {"adapter": id.name, "backend": id.backend, "driver": id.driver, "driver_info": id.driver_info, "device_type": id.device_type},
        "robot_obs": env.world.robot_obs(),
        "scene_obs": env.world.scene_obs(),
        "cameras": cameras,
    });
    files::write_atomically(&out.join("cameras.json"), |w| {
        Ok(serde_json::to_writer_pretty(w, &report)?)
    })?;
    for im in &images {
        println!(
            "{}: {}_rgb.png, {}_depth.npy, {}_depth.png",
            out.display(),
            im.name,
            im.name,
            im.name
        );
    }
    images::write_rgb_png(&out.join("overview.png"), &overview)?;
    println!("{}: overview.png (the whole desk and robot)", out.display());
    if let Some(n) = grid {
        anyhow::ensure!(
            (1..=64).contains(&n),
            "--grid {n}: expected 1 to 64 layouts"
        );
        let sheet = playtable::preview::grid(&mut env, n, start.seed)?;
        let path = out.join("grid.png");
        files::write_atomically(&path, |w| {
            let mut buf = std::io::Cursor::new(Vec::new());
            sheet.write_to(&mut buf, image::ImageFormat::Png)?;
            Ok(w.write_all(buf.get_ref())?)
        })?;
        println!(
            "{}: grid.png ({n} layouts, seeds {}..{})",
            out.display(),
            start.seed,
            start.seed + n as u64 - 1
        );
    }
    println!("{}: cameras.json (renderer: {id})", out.display());
    Ok(())
}

fn bench(spec: &str, steps: usize, with_render: bool, with_record: bool) -> Result<()> {
    let mut env = load_env(spec, with_render)?;
    let mut render_times = Vec::new();
    let mut record_times = Vec::new();
    let record_path =
        std::env::temp_dir().join(format!("playtable-bench-{}.mcap", std::process::id()));
    let mut recorder = if with_record {
        let scene = &env.world.scene;
        let meta = playtable::record::RecordingMeta {
            scene: spec.to_string(),
            scene_name: scene.name.clone(),
            scene_hash: playtable::run::scene_hash(scene)?,
            seed: 0,
            start: playtable::record::Start::Random { seed: 0 },
            chain: None,
            policy: "bench".into(),
            playtable_version: env!("CARGO_PKG_VERSION").into(),
            renderer: None,
            variation_seed: None,
        };
        Some(playtable::record::Recorder::create(
            &record_path,
            &meta,
            scene.control_period(),
        )?)
    } else {
        None
    };
    let world = &mut env.world;
    world.reset_random(0)?;
    let mut times = Vec::with_capacity(steps);
    let mut checksum = 0.0f32;
    for i in 0..steps.max(1) {
        let t = i as f32 * 0.05;
        let a = Action::CartesianRel([
            t.sin() * 0.5,
            (t * 0.7).cos() * 0.5,
            (t * 0.3).sin() * 0.3,
            0.0,
            0.0,
            0.2 * t.cos(),
            if (i / 60) % 2 == 0 { 1.0 } else { -1.0 },
        ]);
        let start = Instant::now();
        world.step(&a);
        let r = world.robot_obs();
        let s = world.scene_obs();
        times.push(start.elapsed().as_secs_f64() * 1e3);
        checksum += r[0] + s[0];
        if i % 300 == 299 {
            world.reset_random(i as u64)?;
        }
    }
    if with_render {
        for i in 0..steps.max(1) {
            let start = Instant::now();
            let images = env.render()?;
            render_times.push(start.elapsed().as_secs_f64() * 1e3);
            let a =
                Action::CartesianRel([(i as f32 * 0.05).sin() * 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
            if let Some(rec) = recorder.as_mut() {
                let start = Instant::now();
                rec.observation(i as u64, &env.world, &images)?;
                rec.action(i as u64, &a)?;
                record_times.push(start.elapsed().as_secs_f64() * 1e3);
            }
            env.world.step(&a);
        }
    }
    let mut record_line = None;
    if let Some(rec) = recorder {
        let start = Instant::now();
        let path = rec.finish()?;
        let finish_ms = start.elapsed().as_secs_f64() * 1e3;
        let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        let _ = std::fs::remove_file(&path);
        let n = record_times.len().max(1) as f64;
        let mean = (record_times.iter().sum::<f64>() + finish_ms) / n;
        record_times.sort_by(f64::total_cmp);
        let r = |p: f64| record_times[((record_times.len() - 1) as f64 * p) as usize];
        record_line = Some(format!(
            "  record one step (both cameras RGB + depth, calibration, transforms, state, action; zstd): mean {mean:.3} ms incl. finishing   median {:.3} ms   p90 {:.3} ms   {:.0} KB per step",
            r(0.5),
            r(0.9),
            size as f64 / n / 1024.0
        ));
    }
    let world = &env.world;
    times.sort_by(f64::total_cmp);
    let q = |p: f64| times[((times.len() - 1) as f64 * p) as usize];
    let mean = times.iter().sum::<f64>() / times.len() as f64;
    println!(
        "scene {}: {} control steps of {} physics substeps (+ IK + observation vectors)",
        world.scene.name,
        times.len(),
        world.scene.physics.substeps
    );
    println!("  median {:.3} ms   p90 {:.3} ms   p99 {:.3} ms   mean {:.3} ms   ({:.0} steps/s on one core)", q(0.5), q(0.9), q(0.99), mean, 1e3 / mean);
    if !render_times.is_empty() {
        render_times.sort_by(f64::total_cmp);
        let r = |p: f64| render_times[((render_times.len() - 1) as f64 * p) as usize];
        let id = env
            .renderer()
            .map(|r| r.identity().to_string())
            .unwrap_or_default();
        println!("  render all cameras + read colour and depth back: median {:.3} ms   p90 {:.3} ms   p99 {:.3} ms", r(0.5), r(0.9), r(0.99));
        println!("  renderer: {id}");
    }
    if let Some(line) = record_line {
        println!("{line}");
    }
    println!("  (checksum {checksum:.3})");
    Ok(())
}
