//! `playtable doctor`: which kernels run ONNX policies, which adapter renders, and whether
//! rendering works.

use std::time::Instant;

use anyhow::{Context, Result};

use super::start::load_env;

/// The options of `playtable doctor`.
#[derive(clap::Args)]
pub struct DoctorCommand {
    /// Bundled scene name or path to render as the check.
    #[arg(long, default_value = "D")]
    scene: String,
}

impl DoctorCommand {
    pub fn run(self) -> Result<()> {
        doctor(&self.scene)
    }
}

fn doctor(spec: &str) -> Result<()> {
    outln!("playtable {}", env!("CARGO_PKG_VERSION"));
    match std::env::var("WGPU_BACKEND") {
        Ok(b) => outln!("WGPU_BACKEND={b} (forced)"),
        Err(_) => outln!("WGPU_BACKEND not set: wgpu picks the best adapter"),
    }
    // ONNX policies' kernels first: they need no GPU, and differ from machine to machine
    // unless pinned (docs/policies.md).
    let isa = playtable::policy::kernels::kernel_isa()
        .map_err(anyhow::Error::msg)
        .context("asking tract which kernels it runs ONNX policies with")?;
    let why = if std::env::var_os("TRACT_CPU_ISA").is_some() {
        "TRACT_CPU_ISA is set: ONNX policies may act differently from other machines"
    } else if cfg!(target_arch = "x86_64") {
        "pinned to AVX2 + FMA at most: ONNX policies act the same on every such x86-64 machine"
    } else {
        "not x86-64: ONNX policies may differ from x86-64 machines in the last bits"
    };
    outln!("onnx kernels: {isa} ({why})");
    let mut env = load_env(spec, true)?;
    let id = env
        .renderer()
        .map(|r| r.identity().clone())
        .context("no renderer")?;
    outln!("adapter:  {}", id.name);
    outln!("backend:  {}", id.backend);
    outln!("driver:   {} {}", id.driver, id.driver_info);
    outln!("type:     {}", id.device_type);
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
        outln!(
            "camera {:<8} {}x{} ok ({} of {} pixels hit geometry)",
            im.name,
            f.width,
            f.height,
            drawn,
            f.depth.len()
        );
    }
    outln!("rendering works: first frame {:.1} ms, then {per:.2} ms per frame (all cameras, colour + depth read back)", first.as_secs_f64() * 1e3);
    let kept = env.renderer().map_or(0, |r| r.last_stats().kept);
    if kept > 0 {
        outln!(
            "kept backgrounds: {kept} of {} cameras stand still and draw only what moves over their fixed items' kept image",
            images.len()
        );
    } else if id.backend == "gl" {
        outln!("kept backgrounds: none on GL (its texture copies cannot read depth); Vulkan renders a step with cameras faster (`scripts/setup.sh` installs Mesa's lavapipe)");
    } else {
        outln!("kept backgrounds: none (no camera stood still)");
    }
    Ok(())
}
