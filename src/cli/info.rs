//! `playtable info`: a scene's bodies, joints, cameras and surfaces.

use anyhow::Result;
use serde_json::json;

use super::start::load_world;

/// The options of `playtable info`.
#[derive(clap::Args)]
pub struct InfoCommand {
    /// Bundled scene name (A, B, C, D, swapped) or path to a scene .toml file.
    #[arg(long, default_value = "D")]
    scene: String,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

impl InfoCommand {
    pub fn run(self) -> Result<()> {
        info(&self.scene, self.json)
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
        outln!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    outln!("scene {} — {}", s.name, s.description);
    outln!("  source: {}", s.path().display());
    outln!("robot {} at {:?}", s.robot.urdf, s.robot.base_position);
    for (i, j) in s.robot.control.arm_joints.iter().enumerate() {
        outln!(
            "  {j}: [{:.4}, {:.4}] rad, neutral {:.4}",
            s.robot.control.ik_lower[i],
            s.robot.control.ik_upper[i],
            s.robot.neutral_joints[i]
        );
    }
    outln!("desk {}", s.desk.urdf);
    for ((n, j), r) in names.iter().zip(joints).zip(ranges) {
        outln!("  {n:<7} {j}: [{:.3}, {:.3}] m", r[0], r[1]);
    }
    outln!("blocks (scene_obs order)");
    for b in &s.blocks {
        outln!(
            "  {:<5} {} mass {} kg, friction {}",
            b.name,
            b.urdf,
            b.mass,
            b.friction
        );
    }
    outln!("surfaces");
    for (n, b) in &s.surfaces {
        outln!(
            "  {n:<13} x [{:.2}, {:.2}]  y [{:.2}, {:.2}]  z {:.2}",
            b.min[0],
            b.max[0],
            b.min[1],
            b.max[1],
            b.min[2]
        );
    }
    outln!("cameras");
    for (n, c) in &s.cameras {
        let mount = c
            .link
            .as_ref()
            .map(|l| format!("on link {l}"))
            .unwrap_or_else(|| "fixed".into());
        outln!(
            "  {n:<8} {}x{}, fov {}°, near {}, far {}, {mount}",
            c.width,
            c.height,
            c.fov_deg,
            c.near,
            c.far
        );
    }
    Ok(())
}
