//! Previews for scene authors: a wide overview camera that shows the whole desk and robot, and
//! a contact sheet of seeded random layouts.

use anyhow::{Context, Result};
use image::{Rgb, RgbImage};
use playtable_render::{CameraSpec, Frame, Lens};

use crate::env::Env;
use crate::export::draw_text;

/// Size of the overview image.
pub const OVERVIEW: (u32, u32) = (480, 360);

/// A camera behind the robot's right shoulder, high, looking at the desk: everything the
/// scene holds is in view.
pub fn overview_camera(env: &Env) -> CameraSpec {
    let s = &env.world.scene;
    let desk = s.desk.position;
    let base = s.robot.base_position;
    let target = [
        0.5 * (desk[0] + base[0]) + 0.1,
        0.5 * (desk[1] + base[1]) + 0.15,
        desk[2] + 0.35,
    ];
    let eye = [target[0] + 1.2, target[1] - 1.5, target[2] + 1.0];
    let lens = Lens::new(OVERVIEW.0, OVERVIEW.1, 45.0, 0.05, 20.0);
    CameraSpec::look_at(lens, eye, target, [0.0, 0.0, 1.0])
}

/// Renders the overview camera at the world's current state.
pub fn overview(env: &mut Env) -> Result<Frame> {
    let spec = overview_camera(env);
    let mut frames = env.render_views(&[spec])?;
    frames.pop().context("the renderer returned no image")
}

/// `n` random layouts (seeds `seed`, `seed + 1`, ...) from the overview camera, in a grid,
/// each labelled with its seed. Leaves the world at the last layout.
pub fn grid(env: &mut Env, n: usize, seed: u64) -> Result<RgbImage> {
    let cols = (n as f64).sqrt().ceil() as u32;
    let rows = (n as u32).div_ceil(cols);
    let (w, h) = (OVERVIEW.0 / 2, OVERVIEW.1 / 2);
    let mut sheet = RgbImage::from_pixel(cols * w, rows * h, Rgb([24, 24, 24]));
    for k in 0..n {
        let s = seed + k as u64;
        env.world
            .reset_random(s)
            .with_context(|| format!("random layout {s}"))?;
        let f = overview(env)?;
        let img = RgbImage::from_raw(f.width, f.height, f.rgb).context("image size")?;
        let small = image::imageops::resize(&img, w, h, image::imageops::FilterType::Triangle);
        let (x, y) = ((k as u32 % cols) * w, (k as u32 / cols) * h);
        image::imageops::overlay(&mut sheet, &small, x as i64, y as i64);
        draw_text(
            &mut sheet,
            x + 4,
            y + 4,
            &format!("seed {s}"),
            Rgb([20, 20, 20]),
        );
    }
    Ok(sheet)
}
