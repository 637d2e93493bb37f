//! Arm joint limits left out of the physics steps that cannot reach them
//! (`Robot::far_limits_left_out`): the same states as with every limit in every step, bit for
//! bit, and the limits still hold where they are met.

use playtable_sim::{Action, Scene, World};

/// The wrist joint's limit (rad) in the bundled Franka URDF (`panda_joint7`).
const WRIST_LIMIT: f32 = 2.9671;

fn state_bits(w: &World) -> Vec<u32> {
    w.robot_obs()
        .iter()
        .chain(w.scene_obs().iter())
        .map(|v| v.to_bits())
        .collect()
}

#[test]
fn far_limits_left_out_give_the_same_states_bit_for_bit_and_limits_still_hold() {
    let scene = Scene::load("D").expect("bundled scene D");
    let mut gated = World::new(&scene).expect("world D");
    let mut full = World::new(&scene).expect("world D");
    assert!(gated.robot.far_limits_left_out, "the default");
    full.robot.far_limits_left_out = false;
    let neutral: [f32; 7] = gated.robot_obs()[7..14].try_into().expect("7 joints");
    // Drive the wrist past both of its limits, then the base joint toward one, and move the
    // hand in between: the limits are far most of the time and met some of it.
    let with = |joint: usize, q: f32| {
        let mut a = [0.0; 8];
        a[..7].copy_from_slice(&neutral);
        a[joint] = q;
        a[7] = 1.0;
        Action::JointAbs(a)
    };
    let mut actions = Vec::new();
    actions.extend(std::iter::repeat_n(with(6, 3.3), 60));
    actions.extend(std::iter::repeat_n(with(6, -3.3), 120));
    actions.extend(std::iter::repeat_n(
        Action::CartesianRel([0.5, 0.0, -0.5, 0.0, 0.0, 0.5, -1.0]),
        30,
    ));
    actions.extend(std::iter::repeat_n(with(0, 2.6), 60));
    let (mut nearest, mut farthest_past) = (f32::MAX, f32::MIN);
    for (i, a) in actions.iter().enumerate() {
        gated.step(a);
        full.step(a);
        assert_eq!(state_bits(&gated), state_bits(&full), "step {i}");
        let wrist = gated.robot_obs()[13];
        nearest = nearest.min(WRIST_LIMIT - wrist.abs());
        farthest_past = farthest_past.max(wrist.abs() - WRIST_LIMIT);
    }
    assert!(
        nearest < 0.01,
        "the wrist never met its limit ({nearest} rad short)"
    );
    assert!(
        farthest_past < 0.01,
        "the wrist went {farthest_past} rad past its limit"
    );
}
