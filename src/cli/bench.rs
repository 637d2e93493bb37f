//! `playtable bench`: where a control step's time goes, stage by stage: the controller, the
//! physics, the observation vectors and a task check; with `--render`, building the camera
//! views, preparing, encoding, submitting, rasterizing and reading back both cameras, for K
//! worlds rendered in one submission, then what else an evaluation's step pays (the
//! stability check, the observation vectors, a contact snapshot and a task check: what
//! CALVIN's `env.step()` returns, so that the two steps compare); with `--record`, writing
//! the recording.

use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use playtable::env::render_worlds;
use playtable::record::{Recorder, RecordingMeta, Start};
use playtable::render::{RenderStats, Renderer};
use playtable::sim::{Action, Scene, Snapshot, StabilityLimits, StepTimings, TaskTable, World};

use super::start::load_scene;

/// The options of `playtable bench`.
#[derive(clap::Args)]
pub struct BenchCommand {
    /// Bundled scene name or path.
    #[arg(long, default_value = "D")]
    scene: String,
    /// Number of control steps to time (per world).
    #[arg(long, default_value_t = 2000)]
    steps: usize,
    /// Also time rendering every camera each step.
    #[arg(long)]
    render: bool,
    /// Worlds stepped in lockstep and rendered in one submission, one run per number
    /// (comma-separated, e.g. `1,4,16`); per-world figures divide by K.
    #[arg(long, value_delimiter = ',', default_value = "1", requires = "render")]
    worlds: Vec<usize>,
    /// Also time recording each rendered step (images, calibration, transforms, state,
    /// action) to an MCAP file in the temporary folder (the first world's, K = 1 only).
    #[arg(long, requires = "render")]
    record: bool,
}

/// Durations of one stage, one per call, for percentiles.
#[derive(Default)]
struct Stage(Vec<f64>);

impl Stage {
    fn add(&mut self, d: Duration) {
        self.0.push(d.as_secs_f64() * 1e3);
    }

    fn sorted(&self) -> Vec<f64> {
        let mut v = self.0.clone();
        v.sort_by(f64::total_cmp);
        v
    }

    /// The `p` quantile (0..1), nearest rank below, in ms.
    fn q(&self, p: f64) -> f64 {
        let v = self.sorted();
        v.get(((v.len().max(1) - 1) as f64 * p) as usize)
            .copied()
            .unwrap_or(0.0)
    }

    fn mean(&self) -> f64 {
        self.0.iter().sum::<f64>() / self.0.len().max(1) as f64
    }
}

/// A varied relative action for step `i` of world `w`, so the arms move all over, apart,
/// and the grippers cycle.
fn bench_action(i: usize, w: usize) -> Action {
    let t = i as f32 * 0.05 + w as f32;
    Action::CartesianRel([
        t.sin() * 0.5,
        (t * 0.7).cos() * 0.5,
        (t * 0.3).sin() * 0.3,
        0.0,
        0.0,
        0.2 * t.cos(),
        if ((i + 17 * w) / 60).is_multiple_of(2) {
            1.0
        } else {
            -1.0
        },
    ])
}

/// A table row: a stage's median, p90 and mean per call, and its mean per world-step.
fn row(name: &str, s: &Stage, per_world: usize) -> Result<()> {
    outln!(
        "| {name} | {:.3} | {:.3} | {:.3} | {:.3} |",
        s.q(0.5),
        s.q(0.9),
        s.mean(),
        s.mean() / per_world as f64
    );
    Ok(())
}

/// Times `steps` control steps of the world without rendering: the controller, the physics
/// and the light logic (the world's own stage timings), the observation vectors, a task check.
fn bench_control(scene: &Scene, steps: usize) -> Result<()> {
    let mut world = World::new(scene).context("building the world")?;
    let table = TaskTable::bundled();
    let task = table
        .get("open_drawer")
        .context("the task table has no open_drawer")?;
    world.reset_random(0)?;
    let mut start = world.snapshot();
    let [mut controller, mut physics, mut lights, mut observe, mut check, mut total] =
        std::array::from_fn(|_| Stage::default());
    let mut checksum = 0.0f32;
    for i in 0..steps {
        let t0 = Instant::now();
        world.step(&bench_action(i, 0));
        let t1 = Instant::now();
        let r = world.robot_obs();
        let s = world.scene_obs();
        let t2 = Instant::now();
        let verdict = task.check.evaluate(&start, &world.snapshot())?;
        let t3 = Instant::now();
        let StepTimings {
            controller: c,
            physics: p,
            lights: l,
        } = world.last_step_timings();
        controller.add(c);
        physics.add(p);
        lights.add(l);
        observe.add(t2 - t1);
        check.add(t3 - t2);
        total.add(t3 - t0);
        checksum += r[0] + s[0] + f32::from(u8::from(verdict.is_done()));
        if i % 300 == 299 {
            world.reset_random(i as u64)?;
            start = world.snapshot();
        }
    }
    outln!(
        "scene {}: {steps} control steps of {} physics substeps, no cameras (one thread)",
        scene.name,
        scene.physics.substeps
    );
    outln!("| stage | median ms | p90 ms | mean ms | mean ms per world-step |");
    outln!("|---|---|---|---|---|");
    row("controller (IK, motor targets)", &controller, 1)?;
    row("physics substeps (rapier)", &physics, 1)?;
    row("light logic", &lights, 1)?;
    row("observation vectors", &observe, 1)?;
    row("task check (snapshot + open_drawer)", &check, 1)?;
    row("**control step**", &total, 1)?;
    outln!(
        "  {:.0} steps/s on one core   (checksum {checksum:.3})",
        1e3 / total.mean()
    );
    Ok(())
}

/// Times `steps` lockstep steps of `k` worlds, each step followed by one submission that
/// renders every world's cameras and reads them back, then by each world's stability check,
/// observation vectors, contact snapshot and task check.
fn bench_render(
    scene: &Scene,
    steps: usize,
    k: usize,
    renderer: &mut Renderer,
    mut recorder: Option<&mut Recorder>,
) -> Result<f64> {
    let mut worlds = (0..k)
        .map(|w| {
            let mut world = World::new(scene).context("building the world")?;
            world.reset_random(w as u64)?;
            Ok(world)
        })
        .collect::<Result<Vec<World>>>()?;
    let table = TaskTable::bundled();
    let task = table
        .get("open_drawer")
        .context("the task table has no open_drawer")?;
    let starts: Vec<Snapshot> = worlds.iter().map(World::snapshot).collect();
    let limits = StabilityLimits::default();
    let [mut stepping, mut views, mut prepare, mut encode, mut submit, mut wait, mut copy, mut observe, mut record, mut total] =
        std::array::from_fn(|_| Stage::default());
    let mut checksum = 0.0f32;
    // One untimed frame of the start states first: the renderer's one-time costs (shader
    // variants compiled on first use, targets and buffers allocated, the still cameras'
    // kept images made) are not a step's; an evaluation pays them once per process.
    let warm = Instant::now();
    render_worlds(renderer, &worlds.iter().collect::<Vec<&World>>())?;
    let warm = warm.elapsed();
    let mut pixels = 0u64;
    let mut drawn = (0, 0, 0);
    for i in 0..steps {
        let t0 = Instant::now();
        for (w, world) in worlds.iter_mut().enumerate() {
            world.step(&bench_action(i, w));
        }
        let t1 = Instant::now();
        let refs: Vec<&World> = worlds.iter().collect();
        let images = render_worlds(renderer, &refs)?;
        let t2 = Instant::now();
        // What else an evaluation's step pays and CALVIN's `env.step()` returns (its
        // observation and its info, contacts included): the stability check, the observation
        // vectors, the contact snapshot and a task check.
        for (world, start) in worlds.iter().zip(&starts) {
            world
                .check_stable(&limits)
                .map_err(|u| anyhow::anyhow!("bench's world became unstable: {u}"))?;
            let r = world.robot_obs();
            let s = world.scene_obs();
            let verdict = task.check.evaluate(start, &world.snapshot())?;
            checksum += r[0] + s[0] + f32::from(u8::from(verdict.is_done()));
        }
        let t3 = Instant::now();
        let RenderStats {
            prepare: p,
            encode: e,
            submit: s,
            wait: wt,
            copy_out: c,
            triangles: tris,
            draws: n_draws,
            kept,
        } = renderer.last_stats();
        drawn = (tris, n_draws, kept);
        stepping.add(t1 - t0);
        views.add((t2 - t1).saturating_sub(p + e + s + wt + c));
        prepare.add(p);
        encode.add(e);
        submit.add(s);
        wait.add(wt);
        copy.add(c);
        observe.add(t3 - t2);
        total.add(t3 - t0);
        pixels = images
            .iter()
            .flatten()
            .map(|im| u64::from(im.frame.width * im.frame.height))
            .sum();
        if let Some(rec) = recorder.as_deref_mut() {
            let t = Instant::now();
            rec.observation(i as u64, &worlds[0], &images[0])?;
            rec.action(i as u64, &bench_action(i, 0))?;
            record.add(t.elapsed());
        }
    }
    outln!(
        "K = {k} world(s) per submission, {steps} lockstep steps after one untimed frame of the start states ({:.1} ms); per submission {pixels} pixels, {} triangles in {} draw calls, {} camera(s) over their kept background",
        warm.as_secs_f64() * 1e3,
        drawn.0,
        drawn.1,
        drawn.2
    );
    outln!("| stage | median ms | p90 ms | mean ms | mean ms per world-step |");
    outln!("|---|---|---|---|---|");
    row("control steps (all K worlds)", &stepping, k)?;
    row("camera poses and scene items", &views, k)?;
    row("render: instances + upload", &prepare, k)?;
    row("render: uniforms + encode", &encode, k)?;
    row("render: submit", &submit, k)?;
    row("render: rasterize + map (wait)", &wait, k)?;
    row("render: copy out", &copy, k)?;
    row("observations, contacts, task check", &observe, k)?;
    if !record.0.is_empty() {
        row("record (first world)", &record, 1)?;
    }
    row("**step + both cameras**", &total, k)?;
    let per_world = total.mean() / k as f64;
    outln!(
        "  {:.3} ms per world-step: {:.0} world-steps/s   (checksum {checksum:.3})",
        per_world,
        1e3 / per_world
    );
    Ok(per_world)
}

impl BenchCommand {
    pub fn run(self) -> Result<()> {
        let scene = load_scene(&self.scene)?;
        let steps = self.steps.max(1);
        if self.worlds.contains(&0) {
            bail!("--worlds: each number of worlds must be at least 1");
        }
        if self.record && self.worlds != [1] {
            bail!("--record times the recording of one world: use it with --worlds 1");
        }
        bench_control(&scene, steps)?;
        if !self.render {
            return Ok(());
        }
        let mut renderer = Renderer::new().context("opening the renderer")?;
        outln!("renderer: {}", renderer.identity());
        let record_path =
            std::env::temp_dir().join(format!("playtable-bench-{}.mcap", std::process::id()));
        let mut recorder = if self.record {
            let meta = RecordingMeta::new(
                &self.spec_name(),
                &scene.name,
                &scene.content_hash()?,
                Start::Random { seed: 0 },
                "bench",
            );
            Some(Recorder::create(
                &record_path,
                &meta,
                scene.control_period(),
            )?)
        } else {
            None
        };
        let mut summary = Vec::new();
        for &k in &self.worlds {
            let per_world = bench_render(&scene, steps, k, &mut renderer, recorder.as_mut())?;
            summary.push((k, per_world));
        }
        if let Some(rec) = recorder {
            let path = rec.finish()?;
            let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
            let _ = std::fs::remove_file(&path);
            outln!(
                "recording: {:.0} KB per step (zstd)",
                size as f64 / steps as f64 / 1024.0
            );
        }
        if summary.len() > 1 {
            outln!("| worlds per submission | ms per world-step | world-steps/s per thread |");
            outln!("|---|---|---|");
            for (k, ms) in summary {
                outln!("| {k} | {ms:.3} | {:.0} |", 1e3 / ms);
            }
        }
        Ok(())
    }

    fn spec_name(&self) -> String {
        self.scene.clone()
    }
}
