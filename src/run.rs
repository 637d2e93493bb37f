//! `playtable eval`: runs the protocol over a chain list in parallel, resumably, and writes
//! `chains.jsonl` and `results.json`.

use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use playtable_policy::Policy;
use playtable_render::Renderer;
use playtable_sim::chains::{self, Chain};
use playtable_sim::{Scene, TaskTable};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::eval::{run_chain, score, ChainOptions, ChainResult};
use crate::files::write_atomically;
use crate::record::{ChainMeta, Recorder, RecordingMeta, Start};

/// When to render the cameras.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RenderMode {
    /// When the policy needs images.
    Auto,
    /// Every step.
    Always,
    /// Never.
    Never,
}

/// Which chains of an evaluation are recorded to MCAP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecordMode {
    /// None.
    None,
    /// The failed chains (the first `max_recordings` by index), re-run with cameras after
    /// scoring, so which chains are recorded does not depend on `--jobs`.
    Failures,
    /// Every chain, recorded as it is scored.
    All,
}

/// Where chain `index`'s recording goes.
pub fn recording_path(out: &Path, index: usize) -> PathBuf {
    out.join("recordings")
        .join(format!("chain_{index:04}.mcap"))
}

/// What identifies a run: resumed and merged outputs must agree on all of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunId {
    /// Scene name.
    pub scene: String,
    /// FNV-1a hash of the scene file and the assets it names.
    pub scene_hash: String,
    /// Policy name.
    pub policy: String,
    /// Run seed.
    pub seed: u64,
    /// Chains in the full list.
    pub chains: usize,
    /// FNV-1a hash of the full chain list.
    pub chain_list_hash: String,
    /// `I/N` when sharded.
    pub shard: Option<(usize, usize)>,
    /// Whether cameras were rendered.
    pub render: bool,
    /// Whether each chain saw its seeded [variation] (`--vary`).
    #[serde(default)]
    pub vary: bool,
}

/// FNV-1a of bytes, hex.
pub fn fnv_hex(parts: &[&[u8]]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for b in *p {
            h ^= *b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        h ^= 0xff;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Hash of a scene's content: its fields and every asset it names.
pub fn scene_hash(scene: &Scene) -> Result<String> {
    let mut parts: Vec<Vec<u8>> = vec![serde_json::to_vec(scene)?];
    let mut names = vec![scene.robot.urdf.clone(), scene.desk.urdf.clone()];
    names.extend(scene.blocks.iter().map(|b| b.urdf.clone()));
    for n in names {
        parts.push(scene.read_asset(&n)?.1.into_bytes());
    }
    let refs: Vec<&[u8]> = parts.iter().map(|p| p.as_slice()).collect();
    Ok(fnv_hex(&refs))
}

/// Options of one evaluation.
pub struct EvalOptions {
    /// Scene.
    pub scene: Scene,
    /// Built-in policy name.
    pub policy: String,
    /// Number of chains (ignored with `sequences`).
    pub chains: usize,
    /// Seed of the chain list and the policies.
    pub seed: u64,
    /// A chain list in CALVIN's format.
    pub sequences: Option<PathBuf>,
    /// Worker threads.
    pub jobs: usize,
    /// `(I, N)`: run chains with index % N == I.
    pub shard: Option<(usize, usize)>,
    /// Rendering.
    pub render: RenderMode,
    /// Output folder.
    pub out: PathBuf,
    /// Show a progress bar.
    pub progress: bool,
    /// Which chains to record.
    pub record: RecordMode,
    /// At most this many failure recordings.
    pub max_recordings: usize,
    /// How the scene was named (a bundled name or a path), for recordings to find it again.
    pub scene_spec: String,
    /// Apply the scene's `[variation]` per chain, seeded by (seed, chain index).
    pub vary: bool,
}

/// The seed of chain `index`'s policy in a run with seed `seed`.
pub fn chain_seed(seed: u64, index: usize) -> u64 {
    seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ (index as u64).wrapping_mul(0xd1b5_4a32_d192_ed03)
}

fn read_progress(path: &Path) -> Vec<ChainResult> {
    let Ok(f) = std::fs::File::open(path) else {
        return Vec::new();
    };
    // A line cut short by a crash does not parse and is simply redone.
    std::io::BufReader::new(f)
        .lines()
        .map_while(|l| l.ok())
        .filter_map(|l| serde_json::from_str(&l).ok())
        .collect()
}

/// Reads a finished run's `chains.jsonl`.
pub fn read_chains(dir: &Path) -> Result<Vec<ChainResult>> {
    let path = dir.join("chains.jsonl");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    text.lines()
        .enumerate()
        .map(|(i, l)| {
            serde_json::from_str(l)
                .with_context(|| format!("{}: line {}: not a chain result", path.display(), i + 1))
        })
        .collect()
}

/// Makes the policy of chain `index`.
pub type PolicyFactory<'a> = dyn Fn(usize) -> Result<Box<dyn Policy>> + Sync + 'a;

/// Runs an evaluation of the built-in policy `o.policy`; returns the results.json value.
pub fn eval(o: &EvalOptions) -> Result<serde_json::Value> {
    if playtable_policy::built_in(&o.policy, 0).is_none() {
        bail!(
            "unknown policy `{}`: expected one of {}",
            o.policy,
            playtable_policy::BUILT_IN.join(", ")
        );
    }
    let make = |i: usize| -> Result<Box<dyn Policy>> {
        playtable_policy::built_in(&o.policy, chain_seed(o.seed, i)).context("policy")
    };
    eval_with(o, &make)
}

/// Runs an evaluation with a policy per chain from `make` (`o.policy` names it in the
/// outputs); returns the results.json value.
pub fn eval_with(o: &EvalOptions, make: &PolicyFactory<'_>) -> Result<serde_json::Value> {
    let table = TaskTable::bundled();
    let list: Vec<Chain> = match &o.sequences {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("{}: cannot read", p.display()))?;
            chains::parse_sequences(&text, &table)
                .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?
        }
        None => chains::generate(&table, o.chains, o.seed),
    };
    let probe = make(0)?;
    let render = match o.render {
        RenderMode::Always => true,
        RenderMode::Never => false,
        RenderMode::Auto => probe.needs_images(),
    };
    let id = RunId {
        scene: o.scene.name.clone(),
        scene_hash: scene_hash(&o.scene)?,
        policy: o.policy.clone(),
        seed: o.seed,
        chains: list.len(),
        chain_list_hash: fnv_hex(&[serde_json::to_string(&list)?.as_bytes()]),
        shard: o.shard,
        render,
        vary: o.vary,
    };
    if o.vary && o.scene.variation.is_none() {
        bail!(
            "--vary: scene `{}` declares no [variation] (docs/scenes.md describes it)",
            o.scene.name
        );
    }
    std::fs::create_dir_all(&o.out)
        .with_context(|| format!("{}: cannot create folder", o.out.display()))?;
    let run_path = o.out.join("run.json");
    let progress_path = o.out.join("chains.progress.jsonl");
    let mut done: Vec<ChainResult> = Vec::new();
    if let Ok(text) = std::fs::read_to_string(&run_path) {
        let old: RunId = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a playtable run", run_path.display()))?;
        if old != id {
            bail!(
                "{} holds a different run ({} / {} / seed {}); use another --out folder",
                o.out.display(),
                old.scene,
                old.policy,
                old.seed
            );
        }
        done = read_progress(&progress_path);
        if done.is_empty() {
            done = read_progress(&o.out.join("chains.jsonl"));
        }
    }
    write_atomically(&run_path, |w| Ok(serde_json::to_writer_pretty(w, &id)?))?;
    let wanted: Vec<usize> = (0..list.len())
        .filter(|i| o.shard.is_none_or(|(k, n)| i % n == k))
        .collect();
    done.retain(|r| wanted.contains(&r.index));
    done.sort_by_key(|r| r.index);
    done.dedup_by_key(|r| r.index);
    // Rewrite the progress file from what is known good, then append as chains finish.
    {
        let mut f = std::fs::File::create(&progress_path)
            .with_context(|| format!("{}: cannot write", progress_path.display()))?;
        for r in &done {
            writeln!(f, "{}", serde_json::to_string(r)?)?;
        }
        f.sync_all()?;
    }
    let todo: Vec<usize> = wanted
        .iter()
        .copied()
        .filter(|i| !done.iter().any(|r| r.index == *i))
        .collect();
    let bar = if o.progress {
        ProgressBar::new(wanted.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} chains  {msg}  [{elapsed_precise} < {eta_precise}]",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_position(done.len() as u64);
    let started = Instant::now();
    let state = Mutex::new((
        std::fs::OpenOptions::new()
            .append(true)
            .open(&progress_path)?,
        done.clone(),
        0u64,
    ));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(o.jobs.max(1))
        .build()?;
    let recordings = o.out.join("recordings");
    remove_partials(&recordings);
    let hash = id.scene_hash.clone();
    let mut renderers = Vec::new();
    let mut record = o.record;
    if render || record == RecordMode::All {
        renderers.push(Renderer::new().context("no renderer: run `playtable doctor`")?);
    } else if record == RecordMode::Failures {
        // The default: a machine that cannot render still scores the policy.
        match Renderer::new() {
            Ok(r) => renderers.push(r),
            Err(e) => {
                eprintln!("warning: failed chains are not recorded: {e} (`playtable doctor` says more; --record none silences this)");
                record = RecordMode::None;
            }
        }
    }
    let renderer_id = renderers.first().map(|r| r.identity().to_string());
    let record_all = o.record == RecordMode::All;
    let job = ChainJob {
        o,
        table: &table,
        list: &list,
        scene_hash: &hash,
        renderer_id: renderer_id.as_deref(),
        make,
        renderers: Mutex::new(renderers),
    };
    let errors: Vec<anyhow::Error> = pool.install(|| {
        todo.par_iter()
            .map(|&i| -> Result<()> {
                let r = job.run(i, render || record_all, record_all)?;
                let mut g = state
                    .lock()
                    .map_err(|_| anyhow::anyhow!("a worker panicked"))?;
                writeln!(g.0, "{}", serde_json::to_string(&r)?)?;
                g.2 += r.steps.iter().map(|s| *s as u64).sum::<u64>();
                g.1.push(r);
                let avg = g.1.iter().map(|r| r.completed as f64).sum::<f64>() / g.1.len() as f64;
                let sps = g.2 as f64 / started.elapsed().as_secs_f64().max(1e-9);
                bar.set_message(format!("avg len {avg:.3}  {sps:.0} steps/s"));
                bar.inc(1);
                Ok(())
            })
            .filter_map(|r| r.err())
            .collect()
    });
    bar.finish_and_clear();
    if let Some(e) = errors.into_iter().next() {
        return Err(e);
    }
    let wall = started.elapsed().as_secs_f64();
    let (_, mut results, new_steps) = state
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a worker panicked"))?;
    results.sort_by_key(|r| r.index);
    write_atomically(&o.out.join("chains.jsonl"), |w| {
        for r in &results {
            writeln!(w, "{}", serde_json::to_string(r)?)?;
        }
        Ok(())
    })?;
    let _ = std::fs::remove_file(&progress_path);
    if record == RecordMode::Failures {
        record_failures(&job, &pool, &results)?;
    }
    let report = results_json(&id, &score(&results), wall, new_steps, renderer_id);
    write_atomically(&o.out.join("results.json"), |w| {
        Ok(serde_json::to_writer_pretty(w, &report)?)
    })?;
    Ok(report)
}

/// Everything a worker needs to run (and record) one chain of a run.
struct ChainJob<'a> {
    o: &'a EvalOptions,
    table: &'a TaskTable,
    list: &'a [Chain],
    scene_hash: &'a str,
    renderer_id: Option<&'a str>,
    make: &'a PolicyFactory<'a>,
    /// Renderers lent to workers: at most one per worker thread is ever made.
    renderers: Mutex<Vec<Renderer>>,
}

impl ChainJob<'_> {
    /// Runs chain `i`, rendering the cameras when `render`, and recording it to its file when
    /// `record`.
    fn run(&self, i: usize, render: bool, record: bool) -> Result<ChainResult> {
        let o = self.o;
        let mut renderer = None;
        if render {
            let lent = self
                .renderers
                .lock()
                .map_err(|_| anyhow::anyhow!("a worker panicked"))?
                .pop();
            renderer = Some(match lent {
                Some(r) => r,
                None => Renderer::new().context("no renderer: run `playtable doctor`")?,
            });
        }
        let mut policy = (self.make)(i)?;
        let chain = &self.list[i];
        let variation_seed = o.vary.then(|| chain_seed(o.seed, i));
        let scene = match variation_seed {
            Some(v) => o.scene.varied(v),
            None => o.scene.clone(),
        };
        let mut recorder = if record {
            let world = playtable_sim::World::new(&scene)?;
            let (robot_obs, scene_obs) = crate::eval::chain_start(&world, chain)?;
            let meta = RecordingMeta {
                scene: o.scene_spec.clone(),
                scene_name: o.scene.name.clone(),
                scene_hash: self.scene_hash.to_string(),
                seed: o.seed,
                start: Start::Obs {
                    robot_obs: robot_obs.to_vec(),
                    scene_obs,
                },
                chain: Some(ChainMeta {
                    index: i,
                    state: chain.state,
                    tasks: chain.tasks.clone(),
                }),
                policy: o.policy.clone(),
                playtable_version: env!("CARGO_PKG_VERSION").to_string(),
                renderer: self.renderer_id.map(String::from),
                variation_seed,
            };
            Some(Recorder::create(
                &recording_path(&o.out, i),
                &meta,
                scene.control_period(),
            )?)
        } else {
            None
        };
        let r = run_chain(
            &scene,
            self.table,
            i,
            chain,
            policy.as_mut(),
            ChainOptions {
                renderer: renderer.as_mut(),
                recorder: recorder.as_mut(),
                forced: &[],
            },
        )
        .with_context(|| format!("chain {i}"));
        if let Some(r) = renderer {
            if let Ok(mut pool) = self.renderers.lock() {
                pool.push(r);
            }
        }
        let r = r?;
        if let Some(rec) = recorder {
            rec.finish()?;
        }
        Ok(r)
    }
}

/// Removes recordings cut short by an interrupted run: they are redone.
fn remove_partials(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') && name.ends_with(".partial") {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Re-runs the first `max_recordings` failed chains (by index) with cameras and records them,
/// skipping those already recorded; a re-run that does not reproduce its scored result is an
/// error, since it would mean the run was not deterministic.
fn record_failures(
    job: &ChainJob<'_>,
    pool: &rayon::ThreadPool,
    results: &[ChainResult],
) -> Result<()> {
    let o = job.o;
    let failed: Vec<&ChainResult> = results
        .iter()
        .filter(|r| r.completed < r.tasks.len())
        .take(o.max_recordings)
        .filter(|r| !recording_path(&o.out, r.index).exists())
        .collect();
    let errors: Vec<anyhow::Error> = pool.install(|| {
        failed
            .par_iter()
            .map(|scored| -> Result<()> {
                    let again = job.run(scored.index, true, true)?;
                    if again != **scored {
                        let _ = std::fs::remove_file(recording_path(&o.out, scored.index));
                        bail!(
                            "chain {} did not reproduce when re-run for its recording (completed {} vs {})",
                            scored.index,
                            again.completed,
                            scored.completed
                        );
                    }
                    Ok(())
                })
            .filter_map(|r| r.err())
            .collect()
    });
    match errors.into_iter().next() {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// The `results.json` document.
pub fn results_json(
    id: &RunId,
    s: &crate::eval::Scores,
    wall: f64,
    steps_run: u64,
    renderer: Option<String>,
) -> serde_json::Value {
    json!({
        "success_rate": s.success_rate,
        "avg_len": s.avg_len,
        "chains": s.chains,
        "per_task": s.per_task,
        "steps": s.steps,
        "wall_seconds": wall,
        "steps_per_second": if wall > 0.0 { steps_run as f64 / wall } else { 0.0 },
        "policy": id.policy,
        "scene": id.scene,
        "scene_hash": id.scene_hash,
        "seed": id.seed,
        "shard": id.shard,
        "render": id.render,
        "renderer": renderer,
        "playtable_version": env!("CARGO_PKG_VERSION"),
    })
}

/// The table printed at the end of a run.
pub fn print_table(report: &serde_json::Value) {
    let sr = &report["success_rate"];
    println!(
        "policy {} on scene {}: {} chains",
        report["policy"].as_str().unwrap_or("?"),
        report["scene"].as_str().unwrap_or("?"),
        report["chains"]
    );
    for k in 0..5 {
        println!(
            "  {} in a row: {:6.1}%",
            k + 1,
            sr[k].as_f64().unwrap_or(0.0) * 100.0
        );
    }
    println!(
        "  average length: {:.3}",
        report["avg_len"].as_f64().unwrap_or(0.0)
    );
    if let Some(tasks) = report["per_task"].as_object() {
        println!("  per task (success / attempts):");
        for (name, t) in tasks {
            let (s, a) = (
                t["success"].as_u64().unwrap_or(0),
                t["attempts"].as_u64().unwrap_or(0),
            );
            println!(
                "    {name:<26} {s:>4} / {a:<4} {:6.1}%",
                100.0 * s as f64 / a.max(1) as f64
            );
        }
    }
    println!(
        "  {} steps in {:.1} s ({:.0} steps/s)",
        report["steps"],
        report["wall_seconds"].as_f64().unwrap_or(0.0),
        report["steps_per_second"].as_f64().unwrap_or(0.0)
    );
}

/// Combines the outputs of the shards of one run into one report in `out`. Refuses shards of
/// different runs (scene content, policy, seed, chain list, rendering) and incomplete sets.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<serde_json::Value> {
    let mut ids: Vec<RunId> = Vec::new();
    let mut results: Vec<ChainResult> = Vec::new();
    for d in dirs {
        let p = d.join("run.json");
        let text =
            std::fs::read_to_string(&p).with_context(|| format!("{}: cannot read", p.display()))?;
        let id: RunId = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a playtable run", p.display()))?;
        let chains = d.join("chains.jsonl");
        if !chains.exists() || !d.join("results.json").exists() {
            bail!(
                "{}: the run is not finished (no chains.jsonl / results.json)",
                d.display()
            );
        }
        results.extend(read_progress(&chains));
        ids.push(id);
    }
    let Some(first) = ids.first().cloned() else {
        bail!("nothing to merge: name the shard folders")
    };
    for (d, id) in dirs.iter().zip(&ids) {
        let same = RunId {
            shard: first.shard,
            ..id.clone()
        } == first;
        if !same {
            bail!(
                "{} is from a different run than {} (scene hash {} vs {}, policy {} vs {}, seed {} vs {}, chain list {} vs {})",
                d.display(),
                dirs[0].display(),
                id.scene_hash,
                first.scene_hash,
                id.policy,
                first.policy,
                id.seed,
                first.seed,
                id.chain_list_hash,
                first.chain_list_hash
            );
        }
    }
    let mut shards: Vec<(usize, usize)> = ids.iter().filter_map(|i| i.shard).collect();
    shards.sort_unstable();
    shards.dedup();
    if let Some(&(_, n)) = shards.first() {
        let want: Vec<(usize, usize)> = (0..n).map(|i| (i, n)).collect();
        if shards != want || ids.len() != n {
            bail!(
                "expected shards 0..{n} of {n} exactly once each, got {:?}",
                ids.iter().map(|i| i.shard).collect::<Vec<_>>()
            );
        }
    }
    results.sort_by_key(|r| r.index);
    let before = results.len();
    results.dedup_by_key(|r| r.index);
    if results.len() != before || results.len() != first.chains {
        bail!(
            "the shards hold {} chains ({} distinct) of the run's {}",
            before,
            results.len(),
            first.chains
        );
    }
    std::fs::create_dir_all(out)
        .with_context(|| format!("{}: cannot create folder", out.display()))?;
    let id = RunId {
        shard: None,
        ..first
    };
    write_atomically(&out.join("run.json"), |w| {
        Ok(serde_json::to_writer_pretty(w, &id)?)
    })?;
    write_atomically(&out.join("chains.jsonl"), |w| {
        for r in &results {
            writeln!(w, "{}", serde_json::to_string(r)?)?;
        }
        Ok(())
    })?;
    let mut wall = 0.0;
    let mut renderer = None;
    for d in dirs {
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("results.json"))?)?;
        wall += r["wall_seconds"].as_f64().unwrap_or(0.0);
        if renderer.is_none() {
            renderer = r["renderer"].as_str().map(String::from);
        }
    }
    let s = score(&results);
    let report = results_json(&id, &s, wall, s.steps, renderer);
    write_atomically(&out.join("results.json"), |w| {
        Ok(serde_json::to_writer_pretty(w, &report)?)
    })?;
    Ok(report)
}
