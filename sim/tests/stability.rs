//! Blow-up detection: the penetration limit and a physics-engine failure, at the world's API.

use playtable_sim::{Action, Orientation, Scene, StabilityLimits, World};

fn press(world: &mut World, steps: usize) {
    // The hand driven 16 cm below the desk top: the fingertips rest on it, pressed in by a
    // fraction of a millimetre.
    let a = Action::CartesianAbs {
        position: [0.1, -0.1, 0.30],
        orientation: Orientation::Euler([std::f32::consts::PI, 0.0, 0.0]),
        gripper: 1.0,
    };
    for _ in 0..steps {
        world.step(&a);
    }
}

#[test]
fn a_hand_pressed_into_the_desk_is_within_the_default_penetration_limit_only() {
    let mut w = World::new(&Scene::load("D").unwrap()).unwrap();
    press(&mut w, 40);
    assert_eq!(w.check_stable(&StabilityLimits::default()), Ok(()));
    // With a limit below what the soft contact sinks, the same state is reported, by body.
    let strict = StabilityLimits {
        max_penetration: 0.00001,
        ..StabilityLimits::default()
    };
    let e = w.check_stable(&strict).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("robot/") && text.contains("inside desk/"),
        "{text}"
    );
    assert_eq!(e.step, 40);
}
