//! Scripted absolute-pose motions that prove the world can be manipulated: grasp and lift a

// The state vectors keep the spec's digits as published.
#![allow(clippy::excessive_precision)]
//! block, open the drawer, push the door, press the button, push the switch.

use playtable_sim::chains::EVAL_ROBOT_OBS;
use playtable_sim::{Action, Orientation, Scene, World};
use std::f32::consts::{FRAC_PI_2, PI};

/// Scene D with red at T0, blue at T1 (both yaw π/2), pink in slider_left; parts at 0.
fn world() -> World {
    let mut w = World::new(&Scene::load("D").expect("scene D")).expect("world D");
    let mut s = vec![0.0f32; 24];
    s[6..12].copy_from_slice(&[0.05, -0.12, 0.46, 0.0, 0.0, FRAC_PI_2]);
    s[12..18].copy_from_slice(&[0.23, -0.12, 0.46, 0.0, 0.0, FRAC_PI_2]);
    s[18..24].copy_from_slice(&[-0.24, 0.092, 0.461, 0.0, 0.0, FRAC_PI_2]);
    w.reset_from_obs(&EVAL_ROBOT_OBS, &s).expect("reset");
    w
}

/// Moves the TCP target in a straight line to `to` over `steps` control steps, then holds it
/// for `settle` steps.
fn move_to(w: &mut World, to: [f32; 3], yaw: f32, gripper: f32, steps: usize, settle: usize) {
    move_oriented(
        w,
        to,
        Orientation::Euler([PI, 0.0, yaw]),
        gripper,
        steps,
        settle,
    );
}

/// `move_to` with any orientation.
fn move_oriented(
    w: &mut World,
    to: [f32; 3],
    orientation: Orientation,
    gripper: f32,
    steps: usize,
    settle: usize,
) {
    let from = w.robot.target_position.to_array();
    for i in 1..=steps + settle {
        let t = (i.min(steps) as f32) / steps as f32;
        let p = [0, 1, 2].map(|k| from[k] + (to[k] - from[k]) * t);
        w.step(&Action::CartesianAbs {
            position: p,
            orientation,
            gripper,
        });
    }
}

fn tcp(w: &World) -> [f32; 3] {
    let o = w.robot_obs();
    [o[0], o[1], o[2]]
}

#[test]
fn grasp_lift_and_hold_a_block() {
    let mut w = world();
    let start = w.scene_obs();
    move_to(&mut w, [0.05, -0.12, 0.56], FRAC_PI_2, 1.0, 20, 5);
    move_to(&mut w, [0.05, -0.12, 0.462], FRAC_PI_2, 1.0, 20, 10);
    move_to(&mut w, [0.05, -0.12, 0.462], FRAC_PI_2, -1.0, 1, 10);
    move_to(&mut w, [0.05, -0.12, 0.57], FRAC_PI_2, -1.0, 25, 5);
    let lifted = w.scene_obs();
    let offset0 = [0, 1, 2].map(|k| lifted[6 + k] - tcp(&w)[k]);
    // Hold 2 s (60 steps) and check the block neither falls nor slips in the fingers.
    move_to(&mut w, [0.05, -0.12, 0.57], FRAC_PI_2, -1.0, 1, 60);
    let end = w.scene_obs();
    let offset1 = [0, 1, 2].map(|k| end[6 + k] - tcp(&w)[k]);
    let dz = end[8] - start[8];
    assert!(
        dz > 0.10,
        "block rose only {dz} m (start z {}, end z {})",
        start[8],
        end[8]
    );
    let slip: f32 = (0..3)
        .map(|k| (offset1[k] - offset0[k]).powi(2))
        .sum::<f32>()
        .sqrt();
    // 0.5 mm: 0.19 mm measured over these 2 s since the solver runs 4 PGS iterations in each
    // of its 2 (2026-12-22). At 4 x 1 the block crept up and sideways out of the squeezing
    // fingers at about 1 mm/s (2.0 mm here, 5.9 mm over 6 s: the friction's convergence,
    // docs/fidelity.md); this bound keeps that from coming back.
    assert!(
        slip < 0.0005,
        "block slipped {slip} m in the gripper over 2 s ({offset0:?} -> {offset1:?})"
    );
    let snap = w.snapshot();
    let red = &snap.blocks[0];
    assert!(
        red.contacts
            .iter()
            .all(|c| c.body == playtable_sim::BodyRef::Robot),
        "held block touches {:?}",
        red.contacts
    );
    assert!(
        w.robot_obs()[6] > 0.035,
        "fingers should rest on the 4 cm block, width {}",
        w.robot_obs()[6]
    );
}

#[test]
fn pull_the_drawer_open() {
    let mut w = world();
    move_to(&mut w, [0.18, -0.25, 0.50], 0.0, 1.0, 20, 5);
    move_to(&mut w, [0.18, -0.25, 0.362], 0.0, 1.0, 15, 10);
    move_to(&mut w, [0.18, -0.25, 0.362], 0.0, -1.0, 1, 8);
    move_to(&mut w, [0.18, -0.42, 0.362], 0.0, -1.0, 40, 10);
    let drawer = w.scene_obs()[1];
    assert!(drawer > 0.12, "drawer opened only {drawer} m");
}

#[test]
fn push_the_door_left() {
    let mut w = world();
    move_to(&mut w, [0.09, 0.0, 0.62], FRAC_PI_2, -1.0, 20, 5);
    move_to(&mut w, [0.09, 0.0, 0.525], FRAC_PI_2, -1.0, 15, 5);
    move_to(&mut w, [-0.13, 0.0, 0.525], FRAC_PI_2, -1.0, 50, 10);
    let door = w.scene_obs()[0];
    assert!(door > 0.15, "door moved only {door} m");
}

#[test]
fn press_the_button_toggles_the_led_once() {
    let mut w = world();
    assert_eq!(w.scene_obs()[5], 0.0);
    move_to(&mut w, [-0.12, -0.12, 0.56], FRAC_PI_2, -1.0, 20, 5);
    let mut max_button = 0.0f32;
    let mut led_changes = 0;
    let mut led = w.lights().led;
    let mut watch = |w: &World, max_button: &mut f32| {
        *max_button = max_button.max(w.scene_obs()[2]);
        if w.lights().led != led {
            led = w.lights().led;
            led_changes += 1;
        }
    };
    for target_z in [
        0.50, 0.485, 0.485, 0.485, 0.485, 0.485, 0.485, 0.52, 0.56, 0.56, 0.56, 0.56,
    ] {
        for _ in 0..5 {
            w.step(&Action::CartesianAbs {
                position: [-0.12, -0.12, target_z],
                orientation: Orientation::Euler([PI, 0.0, FRAC_PI_2]),
                gripper: -1.0,
            });
            watch(&w, &mut max_button);
        }
    }
    assert!(max_button > 0.01, "button pressed only {max_button} m");
    assert_eq!(led_changes, 1, "the LED must toggle exactly once per press");
    assert!(w.lights().led, "LED should be on after one press");
    assert!(
        w.scene_obs()[2] < 0.003,
        "button did not spring back: {}",
        w.scene_obs()[2]
    );
}

/// The switch is a bar on two posts (CALVIN's): the closed fingers come in below its front face
/// and push it up its 60° travel, as CALVIN's fixture stream `switch` does (there the bulb
/// turns on); the hand stays there, the check is the switch's position and the bulb.
#[test]
fn push_the_switch_up_turns_the_bulb_on() {
    let mut w = world();
    assert!(!w.lights().bulb);
    let yaw = 1.5;
    let go = |w: &mut World, to: [f32; 3], steps: usize, settle: usize| {
        move_to(w, to, yaw, -1.0, steps, settle)
    };
    // In front of the bar's front face, at the height CALVIN's stream pushes from.
    go(&mut w, [0.30, -0.03, 0.5155], 40, 5);
    go(&mut w, [0.30, -0.03, 0.4795], 10, 3);
    go(&mut w, [0.30, 0.005, 0.475], 10, 3);
    // Up the incline (0, 0.5, 0.866) by 12 cm.
    go(&mut w, [0.30, 0.065, 0.57892], 40, 10);
    let switch = w.scene_obs()[3];
    assert!(switch > 0.044, "switch moved only {switch} m");
    assert!(
        w.lights().bulb,
        "bulb should be on with the switch at {switch}"
    );
}

/// The button rests at 0 as CALVIN's servo holds it (a spring alone sagged 0.75 mm under the
/// button's weight in scene D), in every bundled scene.
#[test]
fn the_button_rests_at_zero() {
    for name in Scene::bundled_names() {
        let mut w = World::new(&Scene::load(name).unwrap()).unwrap();
        for _ in 0..30 {
            w.step(&Action::JointRel([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]));
        }
        let rest = w.scene_obs()[2];
        assert!(
            rest.abs() < 1e-5,
            "scene {name}: the button rests at {rest} m"
        );
    }
}
