//! `playtable bench`: the time of a control step, of rendering and of recording.

use std::time::Instant;

use anyhow::Result;
use playtable::record::{Recorder, RecordingMeta, Start};
use playtable::sim::Action;

use super::start::load_env;

/// The options of `playtable bench`.
#[derive(clap::Args)]
pub struct BenchCommand {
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
}

/// Timings in milliseconds, sorted, for percentiles.
struct Timings(Vec<f64>);

impl Timings {
    fn new(mut ms: Vec<f64>) -> Timings {
        ms.sort_by(f64::total_cmp);
        Timings(ms)
    }

    /// The `p` quantile (0..1), nearest rank below.
    fn q(&self, p: f64) -> f64 {
        self.0[((self.0.len() - 1) as f64 * p) as usize]
    }

    fn mean(&self) -> f64 {
        self.0.iter().sum::<f64>() / self.0.len() as f64
    }
}

/// A varied relative action for step `i`, so the arm moves all over and the gripper cycles.
fn bench_action(i: usize) -> Action {
    let t = i as f32 * 0.05;
    Action::CartesianRel([
        t.sin() * 0.5,
        (t * 0.7).cos() * 0.5,
        (t * 0.3).sin() * 0.3,
        0.0,
        0.0,
        0.2 * t.cos(),
        if (i / 60).is_multiple_of(2) {
            1.0
        } else {
            -1.0
        },
    ])
}

impl BenchCommand {
    pub fn run(self) -> Result<()> {
        let spec = &self.scene;
        let mut env = load_env(spec, self.render)?;
        let record_path =
            std::env::temp_dir().join(format!("playtable-bench-{}.mcap", std::process::id()));
        let mut recorder = if self.record {
            let scene = &env.world.scene;
            let meta = RecordingMeta::new(
                spec,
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
        env.world.reset_random(0)?;
        let mut times = Vec::with_capacity(self.steps);
        let mut checksum = 0.0f32;
        for i in 0..self.steps.max(1) {
            let a = bench_action(i);
            let start = Instant::now();
            env.step(&a);
            let r = env.world.robot_obs();
            let s = env.world.scene_obs();
            times.push(start.elapsed().as_secs_f64() * 1e3);
            checksum += r[0] + s[0];
            if i % 300 == 299 {
                env.world.reset_random(i as u64)?;
            }
        }
        let mut render_times = Vec::new();
        let mut record_times = Vec::new();
        if self.render {
            for i in 0..self.steps.max(1) {
                let start = Instant::now();
                let images = env.render()?;
                render_times.push(start.elapsed().as_secs_f64() * 1e3);
                let a = Action::CartesianRel([
                    (i as f32 * 0.05).sin() * 0.3,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    1.0,
                ]);
                if let Some(rec) = recorder.as_mut() {
                    let start = Instant::now();
                    rec.observation(i as u64, &env.world, &images)?;
                    rec.action(i as u64, &a)?;
                    record_times.push(start.elapsed().as_secs_f64() * 1e3);
                }
                env.step(&a);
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
            let r = Timings::new(record_times);
            record_line = Some(format!(
                "  record one step (both cameras RGB + depth, calibration, transforms, state, action; zstd): mean {mean:.3} ms incl. finishing   median {:.3} ms   p90 {:.3} ms   {:.0} KB per step",
                r.q(0.5),
                r.q(0.9),
                size as f64 / n / 1024.0
            ));
        }
        let world = &env.world;
        let t = Timings::new(times);
        let mean = t.mean();
        outln!(
            "scene {}: {} control steps of {} physics substeps (+ IK + observation vectors)",
            world.scene.name,
            t.0.len(),
            world.scene.physics.substeps
        );
        outln!(
            "  median {:.3} ms   p90 {:.3} ms   p99 {:.3} ms   mean {:.3} ms   ({:.0} steps/s on one core)",
            t.q(0.5),
            t.q(0.9),
            t.q(0.99),
            mean,
            1e3 / mean
        );
        if !render_times.is_empty() {
            let r = Timings::new(render_times);
            let id = env
                .renderer()
                .map(|r| r.identity().to_string())
                .unwrap_or_default();
            outln!(
                "  render all cameras + read colour and depth back: median {:.3} ms   p90 {:.3} ms   p99 {:.3} ms",
                r.q(0.5),
                r.q(0.9),
                r.q(0.99)
            );
            outln!("  renderer: {id}");
        }
        if let Some(line) = record_line {
            outln!("{line}");
        }
        outln!("  (checksum {checksum:.3})");
        Ok(())
    }
}
