//! [`Evaluator`]: CALVIN's protocol over a chain list, in parallel worker threads, resumable
//! when it has an output folder, returning a typed [`RunReport`]. The command line, Python
//! and Rust tests all evaluate through it.

use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use playtable_policy::{Policy, PolicyError, PolicyMaker};
use playtable_render::Renderer;
use playtable_sim::chains::{self, Chain};
use playtable_sim::{Scene, TaskTable};
use serde::{Deserialize, Serialize};

use super::run_dir::{recording_path, RunDir};
use super::{
    run_chain, score, ChainOptions, ChainResult, ChainSink, EvalError, PolicyClock, RunId,
    RunReport,
};
use crate::batch::RenderBatch;
use crate::env::Env;
use crate::record::{ChainMeta, Recorder, RecordingMeta, Start};

/// When to render the cameras.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecordMode {
    /// None.
    None,
    /// The failed chains (the first `max_recordings` by index), re-run with cameras after
    /// scoring, so which chains are recorded does not depend on the number of workers.
    Failures,
    /// Every chain, recorded as it is scored.
    All,
}

/// Makes the policy of chain `index`.
pub type PolicyFactory<'a> =
    dyn Fn(usize) -> Result<Box<dyn Policy>, PolicyError> + Send + Sync + 'a;

/// How far a run is, after each finished chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Chains finished, including those a resumed run found done.
    pub done: usize,
    /// Chains of this run (of this shard).
    pub total: usize,
    /// Average length over the finished chains.
    pub avg_len: f64,
    /// Control steps per wall second since this invocation started.
    pub steps_per_second: f64,
}

/// Watches a run: progress, warnings, cancellation. The library never prints; the command
/// line draws a progress bar from this, Python checks for Ctrl-C.
pub trait Observer: Sync {
    /// Before the first chain runs.
    fn started(&self, _progress: &Progress) {}
    /// After each finished chain (from a worker thread).
    fn chain_finished(&self, _result: &ChainResult, _progress: &Progress) {}
    /// Something the user should know that does not stop the run.
    fn warning(&self, _message: &str) {}
    /// Asked before each chain: `true` stops the run with [`EvalError::Cancelled`].
    fn cancelled(&self) -> bool {
        false
    }
}

/// What a finished evaluation gives back.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The report (`results.json`).
    pub report: RunReport,
    /// Every chain of the run (of the shard), in index order (`chains.jsonl`).
    pub chains: Vec<ChainResult>,
}

enum PolicySource<'a> {
    Named(String),
    Custom(Box<PolicyFactory<'a>>),
}

enum ChainSource {
    Generated(usize),
    List(Vec<Chain>),
}

/// An evaluation of one policy on one scene: the builder, and [`Evaluator::run`].
///
/// ```no_run
/// use playtable::eval::Evaluator;
/// use playtable::sim::Scene;
///
/// let outcome = Evaluator::new(Scene::load("D")?, "D")
///     .built_in("scripted")
///     .chains(20)
///     .jobs(2)
///     .run()?;
/// println!("avg len {:.3}", outcome.report.scores.avg_len);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct Evaluator<'a> {
    scene: Scene,
    scene_spec: String,
    policy_name: String,
    policy: PolicySource<'a>,
    chains: ChainSource,
    seed: u64,
    jobs: usize,
    worlds: usize,
    shard: Option<(usize, usize)>,
    render: RenderMode,
    record: RecordMode,
    max_recordings: usize,
    vary: bool,
    out: Option<PathBuf>,
    observer: Option<&'a dyn Observer>,
    writer: Option<&'a dyn ChainWriter>,
}

/// Writes each chain of a run down as it is scored, with the cameras rendered every step
/// (the dataset generator's frames). A chain's files are complete ([`ChainFrames::finish`])
/// before the chain counts as done, so a resumed run redoes only unfinished chains.
pub trait ChainWriter: Sync {
    /// What the output is beyond the run (its format and options), kept in `run.json`: a
    /// resumed run with other options is refused.
    fn identity(&self) -> String;
    /// Whether it writes camera images (then the cameras are rendered every step).
    fn needs_images(&self) -> bool {
        true
    }
    /// Starts chain `index` (its world built, not yet reset).
    fn open(&self, index: usize, env: &Env) -> Result<Box<dyn ChainFrames>, EvalError>;
}

/// One chain being written by a [`ChainWriter`].
pub trait ChainFrames: Send {
    /// What watches the chain's steps.
    fn sink(&mut self) -> &mut dyn ChainSink;
    /// The chain ended with `result`: make its files complete.
    fn finish(self: Box<Self>, result: &ChainResult) -> Result<(), EvalError>;
}

/// The seed of chain `index`'s policy in a run with seed `seed`.
pub fn chain_seed(seed: u64, index: usize) -> u64 {
    seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ (index as u64).wrapping_mul(0xd1b5_4a32_d192_ed03)
}

impl<'a> Evaluator<'a> {
    /// An evaluation on `scene`, named `scene_spec` (a bundled name or a path, which
    /// recordings keep to find the scene again). Defaults: the built-in `scripted` policy,
    /// the first 1000 chains of the list generated with seed 0, one worker, cameras when the
    /// policy needs them, no output folder (nothing written, nothing recorded).
    pub fn new(scene: Scene, scene_spec: impl Into<String>) -> Evaluator<'a> {
        Evaluator {
            scene,
            scene_spec: scene_spec.into(),
            policy_name: "scripted".into(),
            policy: PolicySource::Named("scripted".into()),
            chains: ChainSource::Generated(1000),
            seed: 0,
            jobs: 1,
            worlds: 1,
            shard: None,
            render: RenderMode::Auto,
            record: RecordMode::None,
            max_recordings: 10,
            vary: false,
            out: None,
            observer: None,
            writer: None,
        }
    }

    /// A policy by name, as `--policy` names it: built in (`scripted`, `noop`, `random`,
    /// seeded per chain from the run seed) or `onnx:PATH[,KEY=VALUE...]`
    /// ([`playtable_policy::PolicySpec`]). It is loaded once, when the run starts.
    pub fn named(mut self, spec: &str) -> Self {
        self.policy_name = spec.to_string();
        self.policy = PolicySource::Named(spec.to_string());
        self
    }

    /// A built-in policy (`scripted`, `noop`, `random`); the same as [`Evaluator::named`].
    pub fn built_in(self, name: &str) -> Self {
        self.named(name)
    }

    /// A policy of one's own, named `name` in the outputs: `make(index)` makes chain
    /// `index`'s policy.
    pub fn policy(
        mut self,
        name: impl Into<String>,
        make: impl Fn(usize) -> Result<Box<dyn Policy>, PolicyError> + Send + Sync + 'a,
    ) -> Self {
        self.policy_name = name.into();
        self.policy = PolicySource::Custom(Box::new(make));
        self
    }

    /// The first `n` chains of the generated list.
    pub fn chains(mut self, n: usize) -> Self {
        self.chains = ChainSource::Generated(n);
        self
    }

    /// A given chain list (CALVIN's published one, parsed with
    /// [`playtable_sim::chains::parse_sequences`]).
    pub fn chain_list(mut self, list: Vec<Chain>) -> Self {
        self.chains = ChainSource::List(list);
        self
    }

    /// The run seed: of the generated chain list, seeded policies and variation.
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Worker threads (at least 1); results do not depend on it.
    pub fn jobs(mut self, jobs: usize) -> Self {
        self.jobs = jobs.max(1);
        self
    }

    /// Worlds each worker steps side by side when the cameras are rendered (at least 1):
    /// their chains run on threads of their own and their images are rendered in one
    /// submission ([`RenderBatch`]), which shares a software rasterizer's fixed costs.
    /// Results do not depend on it.
    pub fn worlds(mut self, worlds: usize) -> Self {
        self.worlds = worlds.max(1);
        self
    }

    /// Only the chains with `index % n == i`.
    pub fn shard(mut self, shard: Option<(usize, usize)>) -> Self {
        self.shard = shard;
        self
    }

    /// When to render the cameras.
    pub fn render(mut self, mode: RenderMode) -> Self {
        self.render = mode;
        self
    }

    /// Which chains to record (needs an output folder); with `Failures`, at most `max`.
    pub fn record(mut self, mode: RecordMode, max: usize) -> Self {
        self.record = mode;
        self.max_recordings = max;
        self
    }

    /// Apply the scene's seeded `[variation]` to each chain, drawn from (seed, chain index).
    pub fn vary(mut self, vary: bool) -> Self {
        self.vary = vary;
        self
    }

    /// The output folder: `run.json`, `chains.jsonl`, `results.json`, `recordings/`; a run
    /// with one resumes an interrupted run of the same command.
    pub fn out(mut self, dir: impl Into<PathBuf>) -> Self {
        self.out = Some(dir.into());
        self
    }

    /// Writes every chain down as it is scored (cameras rendered every step).
    pub fn writer(mut self, writer: &'a dyn ChainWriter) -> Self {
        self.writer = Some(writer);
        self
    }

    /// Who is told of progress and warnings, and asked about cancellation.
    pub fn observer(mut self, observer: &'a dyn Observer) -> Self {
        self.observer = Some(observer);
        self
    }

    /// Runs the evaluation.
    pub fn run(self) -> Result<Outcome, EvalError> {
        let table = TaskTable::bundled();
        let list = match &self.chains {
            ChainSource::Generated(n) => chains::generate(table, *n, self.seed),
            ChainSource::List(l) => l.clone(),
        };
        let seed = self.seed;
        let maker = match &self.policy {
            PolicySource::Named(spec) => Some(PolicyMaker::named(spec)?),
            PolicySource::Custom(_) => None,
        };
        let named = |i: usize| -> Result<Box<dyn Policy>, PolicyError> {
            match &maker {
                Some(m) => Ok(m.make(chain_seed(seed, i))),
                None => Err(PolicyError("no policy was loaded".into())),
            }
        };
        let make: &PolicyFactory<'_> = match &self.policy {
            PolicySource::Named(_) => &named,
            PolicySource::Custom(f) => f.as_ref(),
        };
        if self.vary && self.scene.variation.is_none() {
            return Err(EvalError::NoVariation(self.scene.name.clone()));
        }
        if self.record != RecordMode::None && self.out.is_none() {
            return Err(EvalError::RecordWithoutOut);
        }
        let probe = make(0).map_err(|e| EvalError::MakePolicy {
            index: 0,
            message: e.0,
        })?;
        let render = match self.render {
            _ if self.writer.is_some_and(|w| w.needs_images()) => true,
            RenderMode::Always => true,
            RenderMode::Never => false,
            RenderMode::Auto => probe.needs_images(),
        };
        drop(probe);
        let id = RunId {
            scene: self.scene.name.clone(),
            scene_hash: self.scene.content_hash()?,
            policy: self.policy_name.clone(),
            policy_hash: maker.as_ref().and_then(PolicyMaker::content_hash),
            policy_kernels: maker.as_ref().and_then(PolicyMaker::kernels),
            seed,
            chains: list.len(),
            chain_list_hash: playtable_sim::hash::Fnv1a::default()
                .part(serde_json::to_string(&list).unwrap_or_default().as_bytes())
                .hex(),
            shard: self.shard,
            render,
            vary: self.vary,
            output: self.writer.map(|w| w.identity()),
        };
        let wanted: Vec<usize> = (0..list.len())
            .filter(|i| self.shard.is_none_or(|(k, n)| i % n == k))
            .collect();
        let (mut dir, done) = match &self.out {
            Some(out) => {
                let (d, done) = RunDir::open(out, &id, &list, &wanted)?;
                (Some(d), done)
            }
            None => (None, Vec::new()),
        };
        let todo: Vec<usize> = wanted
            .iter()
            .copied()
            .filter(|i| !done.iter().any(|r| r.index == *i))
            .collect();

        // One renderer is made here, to fail early and to name it in the outputs; workers
        // borrow renderers from this pool and make more only when it is empty.
        let mut renderers = Vec::new();
        let mut record = self.record;
        if render || record == RecordMode::All {
            renderers.push(Renderer::new().map_err(EvalError::NoRenderer)?);
        } else if record == RecordMode::Failures {
            // The default: a machine that cannot render still scores the policy.
            match Renderer::new() {
                Ok(r) => renderers.push(r),
                Err(e) => {
                    if let Some(o) = self.observer {
                        o.warning(&format!("failed chains are not recorded: {e} (`playtable doctor` says more; --record none silences this)"));
                    }
                    record = RecordMode::None;
                }
            }
        }
        let renderer_id = renderers.first().map(|r| r.identity().to_string());
        let job = ChainJob {
            ev: &self,
            table,
            list: &list,
            scene_hash: &id.scene_hash,
            renderer_id: renderer_id.as_deref(),
            make,
            renderers: Mutex::new(renderers),
            clock: PolicyClock::default(),
        };
        let record_all = record == RecordMode::All;
        let started = Instant::now();
        let total = wanted.len();
        let mut results = done;
        let sink = Mutex::new(Sink {
            dir: dir.as_mut(),
            results: &mut results,
            steps: 0,
        });
        let progress = |s: &Sink<'_>| Progress {
            done: s.results.len(),
            total,
            avg_len: s.results.iter().map(|r| r.completed as f64).sum::<f64>()
                / s.results.len().max(1) as f64,
            steps_per_second: s.steps as f64 / started.elapsed().as_secs_f64().max(1e-9),
        };
        if let Some(o) = self.observer {
            o.started(&progress(&*sink.lock().map_err(|_| poisoned())?));
        }
        let outcome = job.for_each(
            &todo,
            |r| {
                let mut s = sink.lock().map_err(|_| poisoned())?;
                if let Some(d) = s.dir.as_deref_mut() {
                    d.append(&r)?;
                }
                s.steps += r.steps.iter().map(|n| *n as u64).sum::<u64>();
                s.results.push(r);
                if let Some(o) = self.observer {
                    let p = progress(&s);
                    o.chain_finished(s.results.last().expect("just pushed"), &p);
                }
                Ok(())
            },
            render || record_all,
            record_all,
            true,
        );
        let new_steps = sink.into_inner().map_err(|_| poisoned())?.steps;
        outcome?;
        let wall = started.elapsed().as_secs_f64();
        results.sort_by_key(|r| r.index);
        let report = RunReport::new(
            &id,
            score(&results),
            wall,
            new_steps,
            renderer_id.clone(),
            self.scene.control_period(),
        )
        .with_times(job.clock.policy.summary(), job.clock.simulator.summary());
        if let Some(d) = &dir {
            // The scores are saved before any recording is made again: a recording that
            // fails (a full disk) leaves a complete results.json behind its error.
            d.finish_chains(&results)?;
            d.finish_report(&report)?;
            match record {
                RecordMode::Failures => {
                    let failed = results
                        .iter()
                        .filter(|r| r.completed < r.tasks.len())
                        .take(self.max_recordings);
                    job.record_again(d.path(), failed)?;
                }
                // Chains a resumed run found done were scored without a recording (an
                // earlier `--record none` or `failures`): record them now.
                RecordMode::All => job.record_again(d.path(), results.iter())?,
                RecordMode::None => {}
            }
        }
        // Renderers (GPU devices) go before the workers' results are handed back, on this
        // thread: nothing of the GPU stack outlives the evaluation.
        drop(job);
        Ok(Outcome {
            report,
            chains: results,
        })
    }
}

fn poisoned() -> EvalError {
    EvalError::Merge("a worker panicked while holding the results".into())
}

/// Where finished chains go, under one lock.
struct Sink<'s> {
    dir: Option<&'s mut RunDir>,
    results: &'s mut Vec<ChainResult>,
    steps: u64,
}

/// Everything a worker needs to run (and record) one chain of a run.
struct ChainJob<'j, 'a> {
    ev: &'j Evaluator<'a>,
    table: &'j TaskTable,
    list: &'j [Chain],
    scene_hash: &'j str,
    renderer_id: Option<&'j str>,
    make: &'j PolicyFactory<'j>,
    /// Renderers lent to workers: at most one per worker thread is ever made.
    renderers: Mutex<Vec<Renderer>>,
    /// Times the policy's calls while chains are scored (not while they are recorded again).
    clock: PolicyClock,
}

impl ChainJob<'_, '_> {
    /// Runs `chains` on the evaluator's worker threads, handing each result to `done` as it
    /// finishes. Workers are scoped threads, joined before this returns, and each gives its
    /// renderer back to the pool: nothing runs on after the evaluation. The first error (or
    /// panic, named by its chain) stops the workers from taking new chains and is returned.
    /// With cameras and more than one world per worker, each worker is that many threads,
    /// one world each, rendered together in the worker's [`RenderBatch`].
    fn for_each(
        &self,
        chains: &[usize],
        done: impl Fn(ChainResult) -> Result<(), EvalError> + Sync,
        render: bool,
        record: bool,
        timed: bool,
    ) -> Result<(), EvalError> {
        let next = AtomicUsize::new(0);
        let stop = AtomicBool::new(false);
        let first_error: Mutex<Option<(usize, EvalError)>> = Mutex::new(None);
        let fail = |k: usize, e: EvalError| {
            stop.store(true, Ordering::SeqCst);
            if let Ok(mut g) = first_error.lock() {
                if g.as_ref().is_none_or(|(j, _)| k < *j) {
                    *g = Some((k, e));
                }
            }
        };
        let per_worker = if render { self.ev.worlds } else { 1 };
        let threads = (self.ev.jobs * per_worker).min(chains.len()).max(1);
        let mut batches = Vec::new();
        if per_worker > 1 {
            for _ in 0..threads.div_ceil(per_worker) {
                batches.push(Arc::new(RenderBatch::new(self.take_renderer()?)));
            }
        }
        std::thread::scope(|s| {
            for t in 0..threads {
                let batch = batches.get(t / per_worker).cloned();
                // Joined here, before any member can render, so the batch waits for all.
                let member = batch.as_ref().map(|b| b.join());
                let (fail, next, stop, done) = (&fail, &next, &stop, &done);
                s.spawn(move || loop {
                    if stop.load(Ordering::SeqCst) {
                        break;
                    }
                    if self.ev.observer.is_some_and(|o| o.cancelled()) {
                        fail(usize::MAX, EvalError::Cancelled);
                        break;
                    }
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&i) = chains.get(k) else { break };
                    let result = std::panic::catch_unwind(AssertUnwindSafe(|| {
                        self.run(i, render, record, timed, batch.as_ref())
                    }))
                    .unwrap_or_else(|panic| {
                        Err(EvalError::Panicked {
                            index: i,
                            message: panic_message(panic.as_ref()),
                        })
                    });
                    if let Err(e) = result.and_then(done) {
                        fail(k, e);
                        break;
                    }
                    let _ = &member;
                });
            }
        });
        // Every thread has ended and dropped its share: the renderers go back to the pool.
        for b in batches {
            if let Ok(b) = Arc::try_unwrap(b) {
                if let Ok(mut pool) = self.renderers.lock() {
                    pool.push(b.into_renderer());
                }
            }
        }
        match first_error.into_inner().ok().flatten() {
            Some((_, e)) => Err(e),
            None => Ok(()),
        }
    }

    fn take_renderer(&self) -> Result<Renderer, EvalError> {
        let lent = self.renderers.lock().ok().and_then(|mut p| p.pop());
        match lent {
            Some(r) => Ok(r),
            None => Renderer::new().map_err(EvalError::NoRenderer),
        }
    }

    /// Runs chain `i`, rendering the cameras when `render`, recording it to its file when
    /// `record`, and timing the policy's calls when `timed`.
    fn run(
        &self,
        i: usize,
        render: bool,
        record: bool,
        timed: bool,
        batch: Option<&Arc<RenderBatch>>,
    ) -> Result<ChainResult, EvalError> {
        let ev = self.ev;
        let chain = &self.list[i];
        let mut policy = (self.make)(i).map_err(|e| EvalError::MakePolicy {
            index: i,
            message: e.0,
        })?;
        let variation_seed = ev.vary.then(|| chain_seed(ev.seed, i));
        let scene = match variation_seed {
            Some(v) => ev.scene.varied(v),
            None => ev.scene.clone(),
        };
        let chain_err = |source| EvalError::Chain { index: i, source };
        let mut env = match batch {
            Some(b) => Env::in_batch(&scene, b.clone()).map_err(chain_err)?,
            None => {
                let renderer = if render {
                    Some(self.take_renderer()?)
                } else {
                    None
                };
                Env::with_renderer(&scene, renderer).map_err(chain_err)?
            }
        };
        let result = (|| {
            let mut recorder = match (record, &ev.out) {
                (true, Some(out)) => Some(self.recorder(out, i, &env, variation_seed)?),
                _ => None,
            };
            // The writer sees the scoring pass only, not the re-runs for recordings.
            let mut frames = match (timed, ev.writer) {
                (true, Some(w)) => Some(w.open(i, &env)?),
                _ => None,
            };
            let trailing_step = frames.is_some();
            let mut sinks: Vec<&mut dyn ChainSink> = Vec::new();
            if let Some(rec) = recorder.as_mut() {
                sinks.push(rec);
            }
            if let Some(f) = frames.as_mut() {
                sinks.push(f.sink());
            }
            let r = run_chain(
                &mut env,
                self.table,
                i,
                chain,
                policy.as_mut(),
                ChainOptions {
                    sinks,
                    forced: &[],
                    clock: timed.then_some(&self.clock),
                    trailing_step,
                },
            )
            .map_err(chain_err)?;
            if let Some(rec) = recorder {
                rec.finish()?;
            }
            if let Some(f) = frames {
                f.finish(&r)?;
            }
            Ok(r)
        })();
        if let Some(r) = env.into_renderer() {
            if let Ok(mut pool) = self.renderers.lock() {
                pool.push(r);
            }
        }
        result
    }

    /// A recorder for chain `i` of the run, writing to its file in `out`.
    fn recorder(
        &self,
        out: &Path,
        i: usize,
        env: &Env,
        variation_seed: Option<u64>,
    ) -> Result<Recorder, EvalError> {
        let ev = self.ev;
        let chain = &self.list[i];
        let (robot_obs, scene_obs) = super::chain_start(&env.world, chain)
            .map_err(|source| EvalError::Chain { index: i, source })?;
        let meta = RecordingMeta {
            seed: ev.seed,
            chain: Some(ChainMeta {
                index: i,
                state: chain.state,
                tasks: chain.tasks.clone(),
            }),
            renderer: self.renderer_id.map(String::from),
            variation_seed,
            ..RecordingMeta::new(
                &ev.scene_spec,
                &ev.scene.name,
                self.scene_hash,
                Start::Obs {
                    robot_obs: robot_obs.to_vec(),
                    scene_obs,
                },
                &ev.policy_name,
            )
        };
        Ok(Recorder::create(
            &recording_path(out, i),
            &meta,
            env.world.scene.control_period(),
        )?)
    }

    /// Re-runs the scored chains `chosen` with cameras and records them, skipping those
    /// already recorded; a re-run that does not reproduce its scored result is an error,
    /// since it would mean the run was not deterministic.
    fn record_again<'r>(
        &self,
        out: &Path,
        chosen: impl Iterator<Item = &'r ChainResult>,
    ) -> Result<(), EvalError> {
        let missing: Vec<&ChainResult> = chosen
            .filter(|r| !recording_path(out, r.index).exists())
            .collect();
        let indices: Vec<usize> = missing.iter().map(|r| r.index).collect();
        self.for_each(
            &indices,
            |again| {
                let scored = missing
                    .iter()
                    .find(|r| r.index == again.index)
                    .expect("re-ran one of these");
                if again != **scored {
                    let _ = std::fs::remove_file(recording_path(out, scored.index));
                    return Err(EvalError::NotReproduced {
                        index: scored.index,
                        again: again.completed,
                        scored: scored.completed,
                    });
                }
                Ok(())
            },
            true,
            true,
            false,
        )
    }
}

fn panic_message(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(no message)".into())
}
