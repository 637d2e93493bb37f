//! Rendering scene D: depth against analytic geometry, colours where projection says,
//! golden images, determinism. Runs on the software adapter where there is no GPU.

use playtable::sim::chains::{EVAL_ROBOT_OBS, FIRST_EVAL_SCENE_OBS};
use std::path::PathBuf;

use playtable::env::{camera_specs, CameraImage, Env};
use playtable::render::CameraSpec;
use playtable::sim::Scene;

fn env(scene_obs: &[f32]) -> Env {
    let mut env =
        Env::new(&Scene::load("D").unwrap(), true).expect("renderer (run scripts/setup.sh)");
    env.world
        .reset_from_obs(&EVAL_ROBOT_OBS, scene_obs)
        .unwrap();
    env
}

fn image<'a>(images: &'a [CameraImage], name: &str) -> &'a CameraImage {
    images.iter().find(|i| i.name == name).unwrap()
}

type V3 = [f32; 3];
fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: V3, b: V3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn unit(a: V3) -> V3 {
    let n = dot(a, a).sqrt();
    [a[0] / n, a[1] / n, a[2] / n]
}

/// Where the ray through the centre of pixel (col, row) meets the plane z = `z`, and the depth
/// along the optical axis there.
fn ray_hits_plane(c: &CameraSpec, col: usize, row: usize, z: f32) -> (V3, f32) {
    let k = c.intrinsics();
    let f = unit(c.forward);
    let r = unit(cross(f, c.up));
    let u = cross(r, f);
    let (x, y) = (
        (col as f32 + 0.5 - k.cx) / k.fx,
        -((row as f32 + 0.5 - k.cy) / k.fy),
    );
    let dir = [
        f[0] + x * r[0] + y * u[0],
        f[1] + x * r[1] + y * u[1],
        f[2] + x * r[2] + y * u[2],
    ];
    let t = (z - c.eye[2]) / dir[2];
    let hit = [c.eye[0] + t * dir[0], c.eye[1] + t * dir[1], z];
    (hit, dot(sub(hit, c.eye), f))
}

#[test]
fn static_depth_at_the_centre_is_the_table_top() {
    let mut env = env(&FIRST_EVAL_SCENE_OBS);
    let images = env.render().unwrap();
    let im = image(&images, "static");
    let (hit, want) = ray_hits_plane(&im.spec, 100, 100, 0.44);
    // The ray lands on the front work area of the desk top.
    assert!(
        hit[0].abs() < 0.44 && hit[1] > -0.18 && hit[1] < 0.02,
        "hit {hit:?}"
    );
    let got = im.frame.depth[100 * 200 + 100];
    assert!(
        (got - want).abs() < 0.005,
        "depth {got} vs analytic {want} at {hit:?}"
    );
    // CALVIN's static depth ranges over about 3.7 to 6.2 m from the eval start (spec 3.3).
    let min = im.frame.depth.iter().cloned().fold(f32::MAX, f32::min);
    assert!(min > 3.0 && min < 4.2, "nearest static depth {min}");
}

#[test]
fn gripper_depth_on_a_block_in_front_of_the_camera() {
    // Find where the gripper camera's centre ray crosses z = 0.48 at the neutral pose and put
    // the blue block's top face there.
    let mut e = env(&FIRST_EVAL_SCENE_OBS);
    let cams = camera_specs(&e.world).unwrap();
    let grip = cams.iter().find(|(n, _)| n == "gripper").unwrap().1;
    let (hit, _) = ray_hits_plane(&grip, 42, 42, 0.48);
    let mut s = FIRST_EVAL_SCENE_OBS;
    s[12..18].copy_from_slice(&[hit[0], hit[1], 0.46, 0.0, 0.0, 0.0]);
    e.world.reset_from_obs(&EVAL_ROBOT_OBS, &s).unwrap();
    let top = e.world.scene_obs()[14] + 0.02;
    let images = e.render().unwrap();
    let im = image(&images, "gripper");
    let (_, want) = ray_hits_plane(&im.spec, 42, 42, top);
    let got = im.frame.depth[42 * 84 + 42];
    assert!(
        (got - want).abs() < 0.005,
        "gripper depth {got} vs analytic {want}"
    );
    let px = &im.frame.rgb[(42 * 84 + 42) * 3..(42 * 84 + 42) * 3 + 3];
    assert!(
        px[2] > 80 && px[2] > 2 * px[0].max(px[1]),
        "blue block seen as {px:?}"
    );
}

#[test]
fn the_red_block_is_red_where_it_projects() {
    let mut s = FIRST_EVAL_SCENE_OBS;
    s[6..12].copy_from_slice(&[0.05, -0.12, 0.46, 0.0, 0.0, 1.57]);
    let mut e = env(&s);
    let images = e.render().unwrap();
    let im = image(&images, "static");
    let o = e.world.scene_obs();
    let (p, _) = im.spec.project([o[6], o[7], o[8] + 0.02]).unwrap();
    let (col, row) = (p[0] as usize, p[1] as usize);
    let px = &im.frame.rgb[(row * 200 + col) * 3..(row * 200 + col) * 3 + 3];
    assert!(
        px[0] > 120 && px[1] < 40 && px[2] < 40,
        "pixel ({col}, {row}) is {px:?}"
    );
}

#[test]
fn rendering_is_deterministic() {
    let mut e = env(&FIRST_EVAL_SCENE_OBS);
    let a = e.render().unwrap();
    let b = e.render().unwrap();
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.frame, y.frame, "camera {}", x.name);
    }
}

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

/// The largest mean difference of any 8x8 tile between two images of `channels` values per
/// pixel: a missing or moved object changes its tiles a lot even when it covers under 1% of
/// the image, while a rasterizer's last-bit change moves no tile far.
fn worst_tile(width: u32, height: u32, channels: usize, diff: impl Fn(usize) -> f64) -> f64 {
    let (w, h) = (width as usize, height as usize);
    let mut worst = 0.0f64;
    for ty in (0..h).step_by(8) {
        for tx in (0..w).step_by(8) {
            let (mut sum, mut n) = (0.0, 0usize);
            for y in ty..(ty + 8).min(h) {
                for x in tx..(tx + 8).min(w) {
                    for c in 0..channels {
                        sum += diff((y * w + x) * channels + c);
                        n += 1;
                    }
                }
            }
            worst = worst.max(sum / n as f64);
        }
    }
    worst
}

/// Colour against a golden image: mean channel difference, pixels far off, and the worst
/// 8x8 tile (mean channel difference).
fn compare_rgb(golden: &[u8], f: &playtable::render::Frame) -> Result<(), String> {
    let diffs: Vec<u8> = golden
        .iter()
        .zip(&f.rgb)
        .map(|(a, b)| a.abs_diff(*b))
        .collect();
    let mean = diffs.iter().map(|d| *d as f64).sum::<f64>() / diffs.len() as f64;
    let far_off = diffs
        .chunks(3)
        .filter(|p| p.iter().any(|d| *d > 24))
        .count() as f64
        / (diffs.len() / 3) as f64;
    let tile = worst_tile(f.width, f.height, 3, |i| diffs[i] as f64);
    if mean < 1.5 && far_off < 0.01 && tile < 12.0 {
        Ok(())
    } else {
        Err(format!(
            "mean channel difference {mean:.3}, {:.2}% of pixels off by > 24, worst 8x8 tile {tile:.1}",
            far_off * 100.0
        ))
    }
}

/// Depth (millimetres, as `render` writes `NAME_depth.png`) against a golden: the mean and the
/// worst 8x8 tile of absolute differences, in millimetres.
fn compare_depth(golden_mm: &[u16], f: &playtable::render::Frame) -> Result<(), String> {
    let mm: Vec<f64> = f
        .depth
        .iter()
        .map(|d| (d * 1000.0).round() as f64)
        .collect();
    let diff = |i: usize| (mm[i] - golden_mm[i] as f64).abs();
    let mean = (0..mm.len()).map(diff).sum::<f64>() / mm.len() as f64;
    let tile = worst_tile(f.width, f.height, 1, diff);
    if mean < 1.0 && tile < 10.0 {
        Ok(())
    } else {
        Err(format!(
            "mean depth difference {mean:.2} mm, worst 8x8 tile {tile:.1} mm"
        ))
    }
}

fn golden_rgb(name: &str) -> (PathBuf, Option<image::RgbImage>) {
    let path = golden_dir().join(format!("D_{name}_rgb.png"));
    let img = image::open(&path).ok().map(|i| i.to_rgb8());
    (path, img)
}

fn golden_depth(name: &str) -> (PathBuf, Option<Vec<u16>>) {
    let path = golden_dir().join(format!("D_{name}_depth.png"));
    let img = image::open(&path).ok().map(|i| i.to_luma16().into_raw());
    (path, img)
}

/// Compares with committed colour and depth images as wgpu's own image tests do, with a
/// per-tile check on top: a real regression (a missing block) fails, a rasterizer's last-bit
/// change does not. `PLAYTABLE_BLESS=1` rewrites the golden files.
#[test]
fn scene_d_matches_the_golden_images() {
    let mut e = env(&FIRST_EVAL_SCENE_OBS);
    let images = e.render().unwrap();
    let bless = std::env::var("PLAYTABLE_BLESS").is_ok();
    for im in &images {
        let f = &im.frame;
        let (rgb_path, rgb) = golden_rgb(&im.name);
        let (depth_path, depth) = golden_depth(&im.name);
        if bless {
            image::RgbImage::from_raw(f.width, f.height, f.rgb.clone())
                .unwrap()
                .save(&rgb_path)
                .unwrap();
            playtable::images::write_depth_png(&depth_path, f).unwrap();
            continue;
        }
        let missing = |p: &PathBuf| format!("{}: missing; run with PLAYTABLE_BLESS=1", p.display());
        let rgb = rgb.unwrap_or_else(|| panic!("{}", missing(&rgb_path)));
        assert_eq!((rgb.width(), rgb.height()), (f.width, f.height));
        if let Err(e) = compare_rgb(rgb.as_raw(), f) {
            panic!("{} colour: {e}", im.name);
        }
        let depth = depth.unwrap_or_else(|| panic!("{}", missing(&depth_path)));
        if let Err(e) = compare_depth(&depth, f) {
            panic!("{} depth: {e}", im.name);
        }
    }
}

/// The golden comparison catches a block that is not where it was: the blue block (on the
/// open desk top in this state) moved out of view fails both the colour and the depth check
/// of the static camera.
#[test]
fn the_golden_check_fails_when_a_block_is_missing() {
    let mut s = FIRST_EVAL_SCENE_OBS;
    // The blue block far out of view, as if it were missing.
    s[12..15].copy_from_slice(&[0.0, 3.0, 0.46]);
    let mut e = env(&s);
    let images = e.render().unwrap();
    let im = image(&images, "static");
    let (_, rgb) = golden_rgb("static");
    let (_, depth) = golden_depth("static");
    let colour = compare_rgb(rgb.expect("golden image").as_raw(), &im.frame);
    assert!(
        colour.is_err(),
        "colour check passed without the blue block"
    );
    let depth = compare_depth(&depth.expect("golden depth"), &im.frame);
    assert!(depth.is_err(), "depth check passed without the blue block");
}

#[test]
fn worlds_rendered_in_one_submission_look_as_each_alone() {
    // Three worlds in different states, one of them under other lighting: rendered together
    // (one submission, one readback), each gets exactly the images it gets alone.
    let scene = Scene::load("D").unwrap();
    let mut dim = scene.clone();
    dim.lighting.ambient = 0.2;
    dim.lighting.toward_light = [-0.3, 0.2, 1.0];
    let mut alone = Vec::new();
    let mut worlds = Vec::new();
    for (seed, scene) in [(1, &scene), (2, &dim), (3, &scene)] {
        let mut e = Env::new(scene, true).expect("renderer (run scripts/setup.sh)");
        e.world.reset_random(seed).unwrap();
        alone.push(e.render().unwrap());
        worlds.push(e);
    }
    let mut renderer = playtable::render::Renderer::new().unwrap();
    let refs: Vec<&playtable::sim::World> = worlds.iter().map(|e| &e.world).collect();
    let together = playtable::env::render_worlds(&mut renderer, &refs).unwrap();
    assert_eq!(together.len(), 3);
    for (w, (a, t)) in alone.iter().zip(&together).enumerate() {
        assert_eq!(a.len(), t.len());
        for (x, y) in a.iter().zip(t) {
            assert_eq!(x.name, y.name);
            assert!(x.frame == y.frame, "world {w}, camera {}", x.name);
        }
    }
    assert!(
        alone[0][0].frame != alone[1][0].frame,
        "the worlds should look different"
    );
}
