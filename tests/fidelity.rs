//! playtable beside CALVIN (issue #16): each of CALVIN's measured action streams
//! (`tests/fixtures/calvin/`, its README says how they were measured) replayed in playtable
//! from the same reset, compared step by step with CALVIN's own trajectory.
//!
//! Tolerances, and why:
//! - TCP within 2 mm at every step on the free-space streams: both run the same relative
//!   controller and IK on the same kinematics, so what is left is the servo's transient and
//!   the two IKs' small differences (CALVIN's undershoots a little more on a step).
//! - gripper width within 3 mm at every step: the servo is CALVIN's (`gain · error` per
//!   physics step, capped), so the widths agree to the contact model's squeeze.
//! - no arm joint faster than CALVIN's cap (2 rad/s = 0.0667 rad per control step) + 1%.
//! - the part a stream moves within 5 mm of CALVIN's travel at every step: the contact
//!   models differ (rapier's, not Bullet's), the friction and the geometry do not.
//! - the switch push ends with the bulb on, as CALVIN's does.
//! - the block streams (the scripted expert's pushes, lifts and a rotation, open loop:
//!   `scripts/block_streams.py`) hold the block's centre to the parts' 5 mm; no tolerance was
//!   set for a block's yaw, so it is held where it was measured. The two pushes are outside
//!   5 mm (pushed blocks slide and turn more than CALVIN's, `docs/fidelity.md`, "Blocks") and
//!   are held where they were measured: a ratchet, it may only come down.
//!
//! `python3 scripts/fidelity.py` prints the same comparison as a table.

// Tests report measured numbers.
#![allow(clippy::print_stdout, clippy::print_stderr)]

use std::path::{Path, PathBuf};

use playtable::files::{read_actions, read_reset};
use playtable::sim::{Scene, World};

const TCP_MM: f32 = 2.0;
const GRIP_MM: f32 = 3.0;
const PART_MM: f32 = 5.0;
const JOINT_CAP: f32 = 2.0 / 30.0 * 1.01;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/calvin")
}

/// CALVIN's state after each step: `(step, robot_obs, scene_obs)`, step -1 the reset.
fn calvin(stream: &str) -> Vec<(i64, Vec<f32>, Vec<f32>)> {
    let text = std::fs::read_to_string(fixtures().join(stream).join("calvin.jsonl")).unwrap();
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            let nums = |k: &str| -> Vec<f32> {
                v[k].as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap() as f32)
                    .collect()
            };
            (
                v["step"].as_i64().unwrap(),
                nums("robot_obs"),
                nums("scene_obs"),
            )
        })
        .collect()
}

/// The worst differences of one stream.
#[derive(Debug, Default)]
struct Worst {
    tcp_mm: f32,
    gripper_mm: f32,
    joint_rad_per_step: f32,
    part_mm: f32,
    block_mm: f32,
    block_yaw_deg: f32,
    bulb: f32,
    calvin_bulb: f32,
}

fn replay(stream: &str, part: Option<usize>, block: Option<usize>) -> Worst {
    let dir = fixtures().join(stream);
    let reset = read_reset(&fixtures().join("reset_state6.json")).unwrap();
    let actions = read_actions(&dir.join("actions.jsonl")).unwrap();
    let reference = calvin(stream);
    let mut world = World::new(&Scene::load("D").unwrap()).unwrap();
    world
        .reset_from_obs(&reset.robot_obs, &reset.scene_obs)
        .unwrap();
    let mut worst = Worst::default();
    let mut prev = world.robot_obs();
    for (step, action) in actions.iter().enumerate() {
        world.step(action);
        let r = world.robot_obs();
        let s = world.scene_obs();
        let (_, cr, cs) = reference
            .iter()
            .find(|(k, _, _)| *k == step as i64)
            .unwrap_or_else(|| panic!("{stream}: CALVIN has no step {step}"));
        let tcp = ((0..3).map(|k| (r[k] - cr[k]).powi(2)).sum::<f32>()).sqrt();
        worst.tcp_mm = worst.tcp_mm.max(tcp * 1000.0);
        worst.gripper_mm = worst.gripper_mm.max((r[6] - cr[6]).abs() * 1000.0);
        let joint = (7..14).map(|k| (r[k] - prev[k]).abs()).fold(0.0, f32::max);
        worst.joint_rad_per_step = worst.joint_rad_per_step.max(joint);
        if let Some(j) = part {
            worst.part_mm = worst.part_mm.max((s[j] - cs[j]).abs() * 1000.0);
        }
        if let Some(b) = block {
            let d = ((b..b + 3).map(|k| (s[k] - cs[k]).powi(2)).sum::<f32>()).sqrt();
            worst.block_mm = worst.block_mm.max(d * 1000.0);
            let turn = (s[b + 5] - cs[b + 5] + std::f32::consts::PI)
                .rem_euclid(std::f32::consts::TAU)
                - std::f32::consts::PI;
            worst.block_yaw_deg = worst.block_yaw_deg.max(turn.abs().to_degrees());
        }
        prev = r;
        worst.bulb = s[4];
        worst.calvin_bulb = cs[4];
    }
    eprintln!("{stream}: {worst:?}");
    worst
}

/// What a stream is held to: #16's tolerance where playtable meets it, else the worst error
/// measured when the stream's gap was last narrowed (a ratchet: it may only come down), with
/// why it is still open in `docs/fidelity.md`.
#[derive(Debug, Clone, Copy)]
struct Bound {
    tcp_mm: Option<f32>,
    gripper_mm: f32,
    part: Option<(usize, f32)>,
    block: Option<BlockBound>,
}

/// A block stream's block (`scene_obs` index of its x; y, z and its Euler angles follow) and
/// how far its centre (mm) and its yaw (degrees) may be from CALVIN's at any step.
#[derive(Debug, Clone, Copy)]
struct BlockBound {
    index: usize,
    mm: f32,
    yaw_deg: f32,
}

const ISSUE: Bound = Bound {
    tcp_mm: Some(TCP_MM),
    gripper_mm: GRIP_MM,
    part: None,
    block: None,
};

const RED: usize = 6;
const PINK: usize = 18;

/// A block stream: the block's centre within `mm` of CALVIN's, its yaw within `yaw_deg`.
const fn block(index: usize, mm: f32, yaw_deg: f32) -> Bound {
    Bound {
        tcp_mm: None,
        block: Some(BlockBound { index, mm, yaw_deg }),
        ..ISSUE
    }
}

fn check(stream: &str, bound: Bound) -> Worst {
    let w = replay(
        stream,
        bound.part.map(|(j, _)| j),
        bound.block.map(|b| b.index),
    );
    if let Some(tcp) = bound.tcp_mm {
        assert!(w.tcp_mm <= tcp, "{stream}: TCP {:.2} mm > {tcp}", w.tcp_mm);
    }
    assert!(
        w.gripper_mm <= bound.gripper_mm,
        "{stream}: gripper {:.2} mm > {}",
        w.gripper_mm,
        bound.gripper_mm
    );
    assert!(
        w.joint_rad_per_step <= JOINT_CAP,
        "{stream}: a joint moved {:.4} rad in a step",
        w.joint_rad_per_step
    );
    if let Some((_, part)) = bound.part {
        assert!(
            w.part_mm <= part,
            "{stream}: part {:.2} mm > {part}",
            w.part_mm
        );
    }
    if let Some(b) = bound.block {
        assert!(
            w.block_mm <= b.mm,
            "{stream}: block {:.2} mm > {}",
            w.block_mm,
            b.mm
        );
        assert!(
            w.block_yaw_deg <= b.yaw_deg,
            "{stream}: block yaw {:.2} deg > {}",
            w.block_yaw_deg,
            b.yaw_deg
        );
    }
    w
}

/// The streams, each with the part it moves (`scene_obs` index) and its bound today.
const STREAMS: [(&str, Bound); 15] = [
    ("trans_x", ISSUE),
    // Also held by its own test (`rot_z` below), which excuses the steps of CALVIN's
    // single-iteration IK events where the two stacks take them a step apart (none since
    // 2026-12-22, at 2 solver x 4 PGS iterations).
    ("rot_z", ISSUE),
    ("gripper", ISSUE),
    ("step_x", ISSUE),
    ("random_smooth", ISSUE),
    ("abs", ISSUE),
    (
        "drawer",
        Bound {
            tcp_mm: None,
            part: Some((1, PART_MM)),
            ..ISSUE
        },
    ),
    (
        "door",
        Bound {
            tcp_mm: None,
            part: Some((0, PART_MM)),
            ..ISSUE
        },
    ),
    (
        "button",
        Bound {
            tcp_mm: None,
            part: Some((2, PART_MM)),
            ..ISSUE
        },
    ),
    (
        "switch",
        Bound {
            tcp_mm: None,
            part: Some((3, PART_MM)),
            ..ISSUE
        },
    ),
    // Measured 2026-12-22 with physics steps of 1/120 s (2 solver x 8 PGS iterations, 50 N
    // fingers): 6.0 mm and 19.3 degrees (docs/fidelity.md, "Blocks"). Reset with that change,
    // from 7.7 mm and 19.8 degrees at 1/240 s, 2 x 4 (11.4 mm, 17.4 degrees at 4 x 1).
    ("push_pink_block_left", block(PINK, 6.1, 19.4)),
    // Measured 2026-12-22 with physics steps of 1/120 s: 26.2 mm and 15.5 degrees (at 1/240 s,
    // 2 x 4: 39.2 mm, 14.3 degrees, the block sliding 122 mm where CALVIN's slides 84; at
    // 4 x 1 27.9 mm, 22.3 degrees, 111 mm); the gripper 7.0 mm on the one step CALVIN's
    // closed fingers are driven 6.9 mm past their closed limit by the push.
    (
        "push_red_block_right",
        Bound {
            gripper_mm: 7.1,
            ..block(RED, 26.3, 15.6)
        },
    ),
    // Yaw measured 2026-12-22 with physics steps of 1/120 s: 1.4, 0.9 and 0.9 degrees (at
    // 1/240 s, 2 x 4: 0.2, 0.5, 1.7; 4 x 1: 0.5, 0.1, 1.1; the rotation turns the block 83
    // degrees in CALVIN).
    ("lift_pink_block_table", block(PINK, PART_MM, 1.5)),
    ("lift_red_block_table", block(RED, PART_MM, 1.0)),
    ("rotate_red_block_right", block(RED, PART_MM, 2.0)),
];

fn run(stream: &str) -> Worst {
    let (_, bound) = STREAMS.iter().find(|(s, _)| *s == stream).unwrap();
    check(stream, *bound)
}

#[test]
fn trans_x() {
    run("trans_x");
}

/// The steps at whose start CALVIN's IK (pybullet's) finds the TCP within its residual of
/// the target, and so takes a single damped step instead of up to 20: in CALVIN's run (its
/// joints from the fixture through playtable's forward kinematics, which agrees with
/// pybullet's to 1 µm) and in playtable's. `rot_z` only: it never moves the target position,
/// so the target stays the reset TCP.
fn rot_z_single_iteration_steps() -> (Vec<usize>, Vec<usize>) {
    let reset = read_reset(&fixtures().join("reset_state6.json")).unwrap();
    let actions = read_actions(&fixtures().join("rot_z").join("actions.jsonl")).unwrap();
    let scene = Scene::load("D").unwrap();
    let threshold = scene.robot.control.ik_residual;
    let target =
        rapier3d::math::Vector::new(reset.robot_obs[0], reset.robot_obs[1], reset.robot_obs[2]);
    let mut world = World::new(&scene).unwrap();
    world
        .reset_from_obs(&reset.robot_obs, &reset.scene_obs)
        .unwrap();
    let mut fk = World::new(&scene).unwrap();
    let reference = calvin("rot_z");
    let (mut theirs, mut ours) = (Vec::new(), Vec::new());
    for (step, action) in actions.iter().enumerate() {
        let (_, v) = action.to_parts();
        assert!(
            v[0..3].iter().all(|x| *x == 0.0),
            "rot_z moves the target position"
        );
        if (world.robot.tcp(&world.phys).position - target).length() <= threshold {
            ours.push(step);
        }
        let (_, before, _) = reference
            .iter()
            .find(|(k, _, _)| *k == step as i64 - 1)
            .unwrap();
        fk.reset_from_obs(before, &reset.scene_obs).unwrap();
        if (fk.robot.tcp(&fk.phys).position - target).length() <= threshold {
            theirs.push(step);
        }
        world.step(action);
    }
    (theirs, ours)
}

/// `rot_z` is held to the issue's 2 mm at every step except where CALVIN's IK and playtable's
/// take their single-iteration step one step apart. The IK takes it when the TCP starts
/// within 1e-4 m of the target, a threshold on micrometres: both stacks do at steps 0, 95,
/// 116, 215 and 236 alike; at 4 solver x 1 PGS iterations (the world until 2026-12-22) their
/// residuals at step 56 (and 176), within 5% (3-5 µm) of each other all along, sat on either
/// side of it (CALVIN 9.66e-5, playtable 1.01e-4), so CALVIN jumped 4.6 mm for a step and
/// playtable made the same jump one step later; at 2 x 4 all events fall on the same steps;
/// with physics steps of 1/120 s (since 2026-12-22) CALVIN's seven fall on the same steps and
/// playtable takes two more, at 115 and 235, a step before CALVIN's 116 and 236, with no jump
/// (TCP within 0.1 mm at every step). The test asserts every event of either stack has one in
/// the other within a step, 5 mm around any event off the other's step and 2 mm on every
/// other step.
#[test]
fn rot_z() {
    let (theirs, ours) = rot_z_single_iteration_steps();
    eprintln!("rot_z single-iteration IK steps: CALVIN {theirs:?}, playtable {ours:?}");
    assert!(
        !theirs.is_empty(),
        "the stream crosses CALVIN's IK residual"
    );
    // Every event of either stack has one in the other within a step.
    let near = |a: usize, list: &[usize]| list.iter().any(|b| a.abs_diff(*b) <= 1);
    for a in &theirs {
        assert!(
            near(*a, &ours),
            "CALVIN's at {a}, none of playtable's {ours:?} within a step"
        );
    }
    for b in &ours {
        assert!(
            near(*b, &theirs),
            "playtable's at {b}, none of CALVIN's {theirs:?} within a step"
        );
    }
    // Where both take it on the same step they agree as on any other; around an event the
    // other stack takes a step earlier or later (or not at all, with one of its own a step
    // away), the TCP may differ by the jump.
    let unmatched: Vec<usize> = theirs
        .iter()
        .filter(|a| !ours.contains(a))
        .chain(ours.iter().filter(|b| !theirs.contains(b)))
        .copied()
        .collect();
    assert!(
        unmatched.len() <= 4,
        "at most four events off the other stack's step: {unmatched:?}"
    );
    let excused: Vec<usize> = unmatched
        .iter()
        .flat_map(|&a| a.saturating_sub(1)..=a + 2)
        .collect();
    let reset = read_reset(&fixtures().join("reset_state6.json")).unwrap();
    let actions = read_actions(&fixtures().join("rot_z").join("actions.jsonl")).unwrap();
    let reference = calvin("rot_z");
    let mut world = World::new(&Scene::load("D").unwrap()).unwrap();
    world
        .reset_from_obs(&reset.robot_obs, &reset.scene_obs)
        .unwrap();
    for (step, action) in actions.iter().enumerate() {
        world.step(action);
        let r = world.robot_obs();
        let (_, cr, _) = reference
            .iter()
            .find(|(k, _, _)| *k == step as i64)
            .unwrap();
        let tcp = ((0..3).map(|k| (r[k] - cr[k]).powi(2)).sum::<f32>()).sqrt() * 1000.0;
        let bound = if excused.contains(&step) { 5.0 } else { TCP_MM };
        assert!(tcp <= bound, "rot_z step {step}: TCP {tcp:.2} mm > {bound}");
    }
    // Gripper and joint speed as every stream.
    check(
        "rot_z",
        Bound {
            tcp_mm: None,
            ..ISSUE
        },
    );
}

#[test]
fn gripper() {
    run("gripper");
}

#[test]
fn step_x() {
    run("step_x");
}

#[test]
fn random_smooth() {
    run("random_smooth");
}

#[test]
fn abs() {
    run("abs");
}

#[test]
fn drawer() {
    run("drawer");
}

#[test]
fn door() {
    run("door");
}

#[test]
fn button() {
    run("button");
}

#[test]
fn switch() {
    let w = run("switch");
    assert_eq!(w.calvin_bulb, 1.0, "CALVIN's push turns the bulb on");
    assert_eq!(w.bulb, 1.0, "playtable's push leaves the bulb on too");
}

#[test]
fn push_pink_block_left() {
    run("push_pink_block_left");
}

#[test]
fn push_red_block_right() {
    run("push_red_block_right");
}

#[test]
fn lift_pink_block_table() {
    run("lift_pink_block_table");
}

#[test]
fn lift_red_block_table() {
    run("lift_red_block_table");
}

#[test]
fn rotate_red_block_right() {
    run("rotate_red_block_right");
}

/// Every stream at #16's own tolerances, and the switch push ending with the bulb on, every
/// block within 5 mm (`cargo test --test fidelity -- --ignored`). Fails on the two block
/// pushes (`docs/fidelity.md`, "Blocks"); until 2026-12-22 also on `rot_z`'s IK event.
#[test]
#[ignore = "the block pushes, see docs/fidelity.md"]
fn every_stream_within_the_issue_tolerances() {
    for (stream, bound) in STREAMS {
        let strict = Bound {
            tcp_mm: bound.tcp_mm.map(|_| TCP_MM),
            gripper_mm: GRIP_MM,
            part: bound.part.map(|(j, _)| (j, PART_MM)),
            block: bound.block.map(|b| BlockBound { mm: PART_MM, ..b }),
        };
        let w = check(stream, strict);
        if stream == "switch" {
            assert_eq!(w.bulb, w.calvin_bulb, "the bulb after the push");
        }
    }
}
