//! The robot against CALVIN's numbers: neutral FK, relative actions, the IK's rest pose.

// Tests report measured numbers.
#![allow(clippy::print_stdout, clippy::print_stderr)]

use playtable_sim::chains::EVAL_ROBOT_OBS;
use playtable_sim::{Action, Scene, World};

fn world() -> World {
    World::new(&Scene::load("D").expect("bundled scene D")).expect("world D")
}

#[test]
fn neutral_tcp_matches_calvin() {
    let w = world();
    let o = w.robot_obs();
    // CALVIN's neutral TCP pose (spec 2.2), as its eval reset vector states it.
    let want_pos = &EVAL_ROBOT_OBS[0..3];
    let want_euler = &EVAL_ROBOT_OBS[3..6];
    for k in 0..3 {
        assert!(
            (o[k] - want_pos[k]).abs() < 1e-3,
            "tcp position {:?} vs {want_pos:?}",
            &o[0..3]
        );
        assert!(
            (o[3 + k] - want_euler[k]).abs() < 0.01,
            "tcp euler {:?} vs {want_euler:?}",
            &o[3..6]
        );
    }
    assert!((o[6] - 0.08).abs() < 1e-3, "gripper width {}", o[6]);
}

#[test]
fn zero_action_holds_pose() {
    let mut w = world();
    let start = w.robot_obs();
    for _ in 0..60 {
        w.step(&Action::hold());
    }
    let end = w.robot_obs();
    let d: f32 = (0..3)
        .map(|k| (end[k] - start[k]).powi(2))
        .sum::<f32>()
        .sqrt();
    assert!(d < 2e-3, "drifted {d} m: {start:?} -> {end:?}");
}

#[test]
fn constant_relative_x_moves_two_cm_per_step() {
    let mut w = world();
    let a = Action::CartesianRel([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    let mut xs = vec![w.robot_obs()[0]];
    for _ in 0..10 {
        w.step(&a);
        xs.push(w.robot_obs()[0]);
    }
    let steps: Vec<f32> = xs.windows(2).map(|p| p[1] - p[0]).collect();
    eprintln!("per-step x advance: {steps:?}");
    for s in &steps[5..] {
        assert!(
            (s - 0.02).abs() < 0.002,
            "steady-state step {s}, all {steps:?}"
        );
    }
    // y and z stay put while x moves.
    let o = w.robot_obs();
    assert!(
        (o[1] + 0.2313).abs() < 0.01 && (o[2] - 0.5713).abs() < 0.01,
        "{o:?}"
    );
}

/// Joint-space distance from the neutral pose.
fn off_neutral(w: &World) -> f32 {
    let q = &w.robot_obs()[7..14];
    let rest = w.scene.robot.neutral_joints;
    q.iter()
        .zip(rest)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f32>()
        .sqrt()
}

/// Takes the hand from the neutral pose around the desk three times (far right and low, where
/// long chains twisted the arm, then far left) and back, as absolute Cartesian targets with the
/// neutral orientation; returns the joints' distance from neutral at the end and how far the hand
/// ended from where it started.
fn tour(gain: f32) -> (f32, f32) {
    let mut scene = Scene::load("D").expect("bundled scene D");
    scene.robot.control.ik_rest_gain = gain;
    let mut w = World::new(&scene).expect("world D");
    let o = w.robot_obs();
    let start = [o[0], o[1], o[2]];
    let euler = [o[3], o[4], o[5]];
    let stops = [[0.36, -0.13, 0.47], [-0.3, 0.0, 0.6], start];
    let mut at = start;
    for _ in 0..3 {
        for to in stops {
            for k in 1..=40 {
                let t = k as f32 / 40.0;
                let p = [0, 1, 2].map(|i| at[i] + (to[i] - at[i]) * t);
                w.step(&Action::CartesianAbs {
                    position: p,
                    orientation: playtable_sim::Orientation::Euler(euler),
                    gripper: 1.0,
                });
            }
            at = to;
        }
    }
    for _ in 0..30 {
        w.step(&Action::CartesianAbs {
            position: start,
            orientation: playtable_sim::Orientation::Euler(euler),
            gripper: 1.0,
        });
    }
    let e = w.robot_obs();
    let miss = (0..3)
        .map(|k| (e[k] - start[k]).powi(2))
        .sum::<f32>()
        .sqrt();
    (off_neutral(&w), miss)
}

#[test]
fn the_ik_keeps_the_arm_near_neutral_over_long_moves() {
    let calvin = playtable_sim::scene::RobotControl::default().ik_rest_gain;
    let (with, miss) = tour(calvin);
    let (without, miss0) = tour(0.0);
    eprintln!(
        "off neutral after the tour: {with} rad with the pull (hand {miss} m from its start), \
         {without} without ({miss0} m)"
    );
    // Both bring the hand back; the pull (pybullet's, 0.001 of the way per IK iteration)
    // brings the arm most of the way back: measured 0.28 rad off neutral against 0.88
    // without it.
    assert!(
        miss < 2e-3 && miss0 < 2e-3,
        "hand ended {miss} / {miss0} m off"
    );
    assert!(
        with < 0.5 * without,
        "the arm ended {with} rad from neutral with the pull, {without} without"
    );
    assert!(
        without > 0.3,
        "without the pull the arm ended only {without} rad off"
    );
}
