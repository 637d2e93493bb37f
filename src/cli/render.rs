//! `playtable render`: every camera of a scene at a state, an overview and a layout grid.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use playtable::{files, images};
use serde_json::json;

use super::start::{load_env, reset_world, StartArgs};

/// The options of `playtable render`.
#[derive(clap::Args)]
pub struct RenderCommand {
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
}

impl RenderCommand {
    pub fn run(mut self) -> Result<()> {
        if let Some(f) = self.file.take() {
            self.state.scene = f;
        }
        if let Some(n) = self.grid {
            // Checked before anything is written.
            anyhow::ensure!(
                (1..=64).contains(&n),
                "--grid {n}: expected 1 to 64 layouts"
            );
        }
        render(&self.state, &self.out, self.grid)
    }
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
        outln!(
            "{}: {}_rgb.png, {}_depth.npy, {}_depth.png",
            out.display(),
            im.name,
            im.name,
            im.name
        );
    }
    images::write_rgb_png(&out.join("overview.png"), &overview)?;
    outln!("{}: overview.png (the whole desk and robot)", out.display());
    if let Some(n) = grid {
        let sheet = playtable::preview::grid(&mut env, n, start.seed)?;
        let path = out.join("grid.png");
        files::write_atomically(&path, |w| {
            let mut buf = std::io::Cursor::new(Vec::new());
            sheet.write_to(&mut buf, image::ImageFormat::Png)?;
            Ok(w.write_all(buf.get_ref())?)
        })?;
        outln!(
            "{}: grid.png ({n} layouts, seeds {}..{})",
            out.display(),
            start.seed,
            start.seed + n as u64 - 1
        );
    }
    outln!("{}: cameras.json (renderer: {id})", out.display());
    Ok(())
}
