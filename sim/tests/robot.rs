//! The robot against CALVIN's numbers: neutral FK, relative actions.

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
