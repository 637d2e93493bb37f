//! The expert's skills, one at a time: each plans from a CALVIN start state, the plan is
//! followed as `Scripted` follows it, and the test asserts what the skill is for in the
//! physics (a block up, turned, moved; a part moved; a light switched) and, where a task
//! names it, that the task's own check passes. Plus the pure parts (angle wrapping, the coast
//! prediction, the grasp yaw under the roof, the cabinet spot's finger room).

use playtable_sim::chains::{reset_vectors, Drawer, Place, Slider, SymState};
use playtable_sim::math::euler_from_quat;
use playtable_sim::{BodyRef, Scene, TaskTable, Verdict, World};

use super::plan::{Planner, Release};
use super::*;

/// CALVIN's start state with the given places (door right, drawer as given, lights off).
fn world(red: Place, blue: Place, pink: Place, drawer: Drawer) -> World {
    world_at(&SymState {
        led: 0,
        lightbulb: 0,
        slider: Slider::Right,
        drawer,
        red_block: red,
        blue_block: blue,
        pink_block: pink,
        grasped: 0,
    })
}

/// Scene D reset to CALVIN's start of `state`, as a chain from it starts.
fn world_at(state: &SymState) -> World {
    let mut w = World::new(&Scene::load("D").unwrap()).unwrap();
    let (robot, scene) = reset_vectors(&w, state).unwrap();
    w.reset_from_obs(&robot, &scene).unwrap();
    w
}

fn default_world() -> World {
    world(
        Place::Table,
        Place::SliderRight,
        Place::SliderLeft,
        Drawer::Closed,
    )
}

/// Plans with `skill` from the world as it is and follows the plan to its end as `Scripted`
/// does (no replanning); the steps taken.
fn follow(w: &mut World, skill: impl FnOnce(&mut Planner<'_>)) -> usize {
    follow_watching(w, skill, |_| {})
}

/// `follow`, calling `watch` with the world after every step.
fn follow_watching(
    w: &mut World,
    skill: impl FnOnce(&mut Planner<'_>),
    mut watch: impl FnMut(&World),
) -> usize {
    let mut s = Scripted::new();
    s.from = (
        w.robot.target_position,
        quat_from_euler(w.robot.target_euler),
    );
    s.last_gripper = w.robot.gripper_action;
    {
        let desk = DeskGeometry::of(w).unwrap();
        let mut p = Planner::new(w, &desk, &s.tuning, s.from, s.last_gripper);
        skill(&mut p);
        s.plan = p.waypoints;
    }
    assert!(!s.plan.is_empty(), "the skill planned nothing");
    s.planned = true;
    s.replans = s.tuning.max_replans;
    s.last_scene = w.scene_obs().to_vec();
    let mut steps = 0;
    while s.index < s.plan.len() {
        step_once(w, &mut s, "");
        watch(w);
        steps += 1;
        assert!(steps < 1000, "the plan did not end");
    }
    steps
}

/// One control step: `s` acts on what the world shows under `instruction`, the world steps.
fn step_once(w: &mut World, s: &mut Scripted, instruction: &str) {
    let robot = w.robot_obs();
    let scene = w.scene_obs();
    let obs = Observation {
        robot_obs: &robot,
        scene_obs: &scene,
        cameras: &[],
        world: w,
    };
    let a = s.step(&obs, instruction);
    w.step(&a);
}

/// Whether task `name`'s check passes between the two snapshots.
fn done(name: &str, start: &playtable_sim::Snapshot, end: &playtable_sim::Snapshot) -> bool {
    let task = TaskTable::bundled().get(name).unwrap();
    matches!(task.check.evaluate(start, end).unwrap(), Verdict::Done)
}

fn block_z(w: &World, i: usize) -> f32 {
    w.block_pose(i).translation.z
}

fn touches(w: &World, i: usize) -> bool {
    w.snapshot()
        .robot_contacts
        .iter()
        .any(|c| c.body == BodyRef::Block(i))
}

#[test]
fn wrap_near_shifts_by_whole_periods() {
    use std::f32::consts::PI;
    assert!((wrap_near(3.0 * PI / 2.0, 0.0, PI) - PI / 2.0).abs() < 1e-6);
    assert!((wrap_near(-2.0, 1.0, 2.0 * PI) - (-2.0)).abs() < 1e-6);
    assert!((wrap_near(0.1, 0.0, PI) - 0.1).abs() < 1e-6);
}

#[test]
fn a_release_waits_until_the_part_would_coast_past_its_goal() {
    let r = Release {
        joint: 1,
        goal: 0.10,
        dir: 1.0,
        decel: 0.001,
        retreat: Vector::ZERO,
        along: Vector::NEG_Y,
        in_gap: false,
        untouched_past: None,
    };
    // 2 cm left at 5 mm/step coasts 12.5 mm: not yet; at 7 mm/step 24.5 mm: let go.
    assert!(!r.coasts_past(0.08, 0.005));
    assert!(r.coasts_past(0.08, 0.007));
    // A hand in the gap lets go two steps' drive (10 mm) earlier: 22.5 mm at 5 mm/step.
    let gap = Release { in_gap: true, ..r };
    assert!(gap.coasts_past(0.08, 0.005) && !gap.coasts_past(0.08, 0.003));
    // Moving away from the goal never coasts there.
    assert!(!r.coasts_past(0.08, -0.01));
    // A part that must not cross its threshold touched (at 0.09 here) is let go a step
    // before the goal rule would: 11 mm from the threshold at 12 mm/step, one more step
    // driven would carry it over; let go now, it coasts 72 mm by this decel, over it.
    let pushed = Release {
        untouched_past: Some(0.09),
        goal: 0.2,
        ..r
    };
    assert!(pushed.coasts_past(0.079, 0.012));
    let free = Release {
        untouched_past: None,
        ..pushed
    };
    assert!(!free.coasts_past(0.079, 0.012));
    // Farther than a step from it, the goal rule alone decides.
    assert!(!pushed.coasts_past(0.06, 0.012));
    // Let go at 5 mm/step it coasts 4 + 3 + 2 + 1 mm in the next 4 steps, and no further.
    assert!((r.coast(0.005, 4) - 0.010).abs() < 1e-6);
    assert!((r.coast(0.005, 9) - 0.010).abs() < 1e-6);
    // Following it out of a gap, each command is where the part will be two steps on (the
    // servo's lag), raised by an even share of the retreat.
    let up = Release {
        retreat: Vector::new(0.0, 0.0, 0.04),
        ..r
    };
    let path = up.follow(Vector::ZERO, 0.005, 4);
    let along: Vec<f32> = path.iter().map(|p| -p.y).collect();
    let expected = [0.009, 0.010, 0.010, 0.010];
    assert!(
        along
            .iter()
            .zip(expected)
            .all(|(a, e)| (a - e).abs() < 1e-6),
        "{along:?}"
    );
    assert!((path[1].z - 0.02).abs() < 1e-6 && (path[3].z - 0.04).abs() < 1e-6);
}

#[test]
fn grasps_under_the_roof_lie_along_x() {
    let w = default_world();
    let desk = DeskGeometry::of(&w).unwrap();
    let tuning = ExpertTuning::default();
    let p = Planner::new(&w, &desk, &tuning, (Vector::ZERO, Rotation::IDENTITY), OPEN);
    // Blue (the small block) starts in the right compartment, pink (big) in the left.
    for i in [1, 2] {
        assert!(desk.on_shelf(w.block_pose(i).translation.to_array()));
        let yaw = p.grasp_yaw(i, 0.3);
        assert!(
            (wrap_near(yaw, std::f32::consts::FRAC_PI_2, std::f32::consts::PI)
                - std::f32::consts::FRAC_PI_2)
                .abs()
                < 0.4,
            "block {i}: yaw {yaw}"
        );
    }
}

#[test]
fn lift_raises_the_block_in_the_closed_hand() {
    let mut w = default_world();
    let start = w.snapshot();
    let z0 = block_z(&w, 0);
    follow(&mut w, |p| {
        let yaw = p.grasp_yaw(0, Planner::tcp_yaw(p.world));
        p.lift(0, yaw);
    });
    assert!(block_z(&w, 0) > z0 + 0.05, "red at {}", block_z(&w, 0));
    assert!(touches(&w, 0));
    assert!(done("lift_red_block_table", &start, &w.snapshot()));
}

#[test]
fn lift_takes_a_block_out_of_the_cabinet() {
    let mut w = default_world();
    let start = w.snapshot();
    // The door on the right leaves the left compartment open, where pink stands.
    follow(&mut w, |p| {
        let yaw = p.grasp_yaw(2, Planner::tcp_yaw(p.world));
        p.lift(2, yaw);
    });
    assert!(done("lift_pink_block_slider", &start, &w.snapshot()));
}

#[test]
fn a_turned_block_beside_the_housing_is_gripped_across_its_side() {
    // The big block in the right compartment, turned 18° (chain 60 of the 1000: CALVIN's
    // start yaw for this state), the door on the left. A hand along x cannot straddle it
    // clear of the right housing: its end met the incline 3 cm above the grasp, the fingers
    // closed on the block's top edge and squeezed it out.
    let mut w = world_at(&SymState {
        led: 1,
        lightbulb: 0,
        slider: Slider::Left,
        drawer: Drawer::Open,
        red_block: Place::Table,
        blue_block: Place::SliderLeft,
        pink_block: Place::SliderRight,
        grasped: 0,
    });
    let block_yaw = euler_from_quat(w.block_pose(2).rotation)[2];
    let half_pi = std::f32::consts::FRAC_PI_2;
    assert!(
        (block_yaw - half_pi).abs() > 0.25,
        "pink's start yaw {block_yaw}"
    );
    let start = w.snapshot();
    let mut yaw = 0.0;
    follow(&mut w, |p| {
        yaw = p.grasp_yaw(2, Planner::tcp_yaw(p.world));
        p.lift(2, yaw);
    });
    let off = wrap_near(yaw, half_pi, std::f32::consts::PI) - half_pi;
    assert!(off.abs() > 0.2, "the hand lay along x (yaw {yaw})");
    assert!(done("lift_pink_block_slider", &start, &w.snapshot()));
}

#[test]
fn rotate_turns_the_block_and_lets_go() {
    let mut w = default_world();
    let start = w.snapshot();
    let yaw0 = euler_from_quat(w.block_pose(0).rotation)[2];
    follow(&mut w, |p| {
        let turn = p.tuning.rotate_turn;
        let yaw = p.grasp_yaw(0, Planner::tcp_yaw(p.world) - turn / 2.0);
        p.rotate(0, yaw, turn);
    });
    let yaw1 = euler_from_quat(w.block_pose(0).rotation)[2];
    let turned = wrap_near(yaw1 - yaw0, 0.0, 2.0 * std::f32::consts::PI);
    assert!(turned > 60f32.to_radians(), "turned {turned} rad");
    assert!(!touches(&w, 0), "the hand is still on the block");
    assert!(done("rotate_red_block_left", &start, &w.snapshot()));
}

/// `default_world` with the red block moved to (x, y) on the desk top, square to the axes.
fn red_at(x: f32, y: f32) -> World {
    let mut w = default_world();
    let robot = w.robot_obs();
    let mut scene = w.scene_obs();
    scene[6] = x;
    scene[7] = y;
    scene[9..12].copy_from_slice(&[0.0, 0.0, 0.0]);
    w.reset_from_obs(&robot, &scene).unwrap();
    w
}

/// Follows `push` on block 0 by `dx`; the highest the block's centre rose above where it
/// started (m).
fn push_watching_height(w: &mut World, dx: f32) -> f32 {
    let z0 = block_z(w, 0);
    let mut rose = 0.0f32;
    follow_watching(
        w,
        |p| p.push(0, dx),
        |w| rose = rose.max(block_z(w, 0) - z0),
    );
    rose
}

#[test]
fn a_push_slides_the_block_along_the_desk_both_ways() {
    for (dx, task) in [(-0.1, "push_red_block_left"), (0.1, "push_red_block_right")] {
        let mut w = red_at(0.15, -0.12);
        let start = w.snapshot();
        let z0 = block_z(&w, 0);
        let (mut rose, mut touched_when_done) = (0.0f32, None);
        follow_watching(
            &mut w,
            |p| p.push(0, dx),
            |w| {
                rose = rose.max(block_z(w, 0) - z0);
                if touched_when_done.is_none() && done(task, &start, &w.snapshot()) {
                    touched_when_done = Some(touches(w, 0));
                }
            },
        );
        // A push, not a carry: the block never leaves the desk top (issue #16 item 7).
        assert!(rose < 0.002, "{task}: the block rose {rose:.4} m");
        assert!(done(task, &start, &w.snapshot()), "{task}");
        // It slides over the threshold by itself: the next subtask starts with it free.
        assert_eq!(touched_when_done, Some(false), "{task}");
    }
}

#[test]
fn a_push_toward_the_buttons_pad_goes_behind_it() {
    // From the table slot nearest the button, a 10 cm push left meets the button's pad: the
    // first plan slides the block back into the room behind the pad, the second pushes it
    // left along there; it slides all the way.
    let mut w = red_at(0.05, -0.12);
    let start = w.snapshot();
    let d = DeskGeometry::of(&w).unwrap();
    let pad = d.top_obstacles[0];
    let first = push_watching_height(&mut w, -0.1);
    let p = w.block_pose(0).translation;
    assert!(p.y - 0.02 > pad.max[1], "not behind the pad: {p:?}");
    assert!(!done("push_red_block_left", &start, &w.snapshot()));
    let second = push_watching_height(&mut w, -0.1);
    assert!(first.max(second) < 0.002, "rose {first:.4} / {second:.4} m");
    assert!(done("push_red_block_left", &start, &w.snapshot()));
}

#[test]
fn the_drawer_opens_and_closes() {
    let mut w = default_world();
    let start = w.snapshot();
    follow(&mut w, |p| p.move_drawer(0.12));
    assert!(w.scene_obs()[1] > 0.12, "drawer at {}", w.scene_obs()[1]);
    assert!(done("open_drawer", &start, &w.snapshot()));
    let start = w.snapshot();
    follow(&mut w, |p| {
        p.let_go(false);
        p.move_drawer(-0.12)
    });
    assert!(done("close_drawer", &start, &w.snapshot()));
}

#[test]
fn the_door_slides_both_ways() {
    let mut w = default_world();
    let start = w.snapshot();
    follow(&mut w, |p| p.move_door(0.15));
    assert!(done("move_slider_left", &start, &w.snapshot()));
    let start = w.snapshot();
    follow(&mut w, |p| {
        p.let_go(false);
        p.move_door(-0.15)
    });
    assert!(done("move_slider_right", &start, &w.snapshot()));
}

#[test]
fn opening_the_drawer_leaves_a_block_on_the_desk_above_it_alone() {
    // Red pushed to the drawer's end of the desk top, just behind the handle: a hand along y
    // reached over it on its way down and dragged it into the opening drawer.
    let mut w = red_at(0.17, -0.12);
    let before = w.block_pose(0).translation;
    let start = w.snapshot();
    follow(&mut w, |p| p.move_drawer(0.12));
    assert!(done("open_drawer", &start, &w.snapshot()));
    let after = w.block_pose(0).translation;
    assert!(
        (after - before).length() < 0.005,
        "red moved from {before} to {after}"
    );
}

#[test]
fn the_drawer_closes_after_the_wrist_turned_left() {
    // Chain 188 of the 1000: pink turned left, then the open drawer closed. Turning the hand
    // back to yaw 0 drove the last wrist joint into its limit; yaw π is the same closed hand.
    let mut w = world(Place::Table, Place::SliderRight, Place::Table, Drawer::Open);
    follow(&mut w, |p| {
        let turn = p.tuning.rotate_turn;
        let yaw = p.grasp_yaw(2, Planner::tcp_yaw(p.world) - turn / 2.0);
        p.rotate(2, yaw, turn);
    });
    let start = w.snapshot();
    follow(&mut w, |p| {
        p.let_go(false);
        p.move_drawer(-0.12)
    });
    assert!(
        done("close_drawer", &start, &w.snapshot()),
        "drawer at {}",
        w.scene_obs()[1]
    );
}

#[test]
fn pressing_the_button_toggles_the_led() {
    let mut w = default_world();
    assert!(!w.lights().led);
    follow(&mut w, |p| p.press_button(Planner::tcp_yaw(p.world)));
    assert!(w.lights().led);
}

#[test]
fn flipping_the_switch_turns_the_bulb_on() {
    let mut w = default_world();
    assert!(!w.lights().bulb);
    follow(&mut w, |p| p.flip_switch(true));
    assert!(w.lights().bulb);
}

#[test]
fn a_lifted_block_is_placed_in_the_open_drawer() {
    let mut w = world(
        Place::Table,
        Place::SliderRight,
        Place::SliderLeft,
        Drawer::Open,
    );
    follow(&mut w, |p| {
        let yaw = p.grasp_yaw(0, Planner::tcp_yaw(p.world));
        p.lift(0, yaw);
    });
    let start = w.snapshot();
    follow(&mut w, |p| {
        let spot = p.drawer_spot();
        p.place_at(spot)
    });
    assert!(!touches(&w, 0));
    assert!(done("place_in_drawer", &start, &w.snapshot()));
}

#[test]
fn a_lifted_block_is_stacked_on_another() {
    let mut w = world(
        Place::Table,
        Place::Table,
        Place::SliderLeft,
        Drawer::Closed,
    );
    follow(&mut w, |p| {
        let yaw = p.grasp_yaw(0, Planner::tcp_yaw(p.world));
        p.lift(0, yaw);
    });
    let start = w.snapshot();
    follow(&mut w, |p| p.stack_on(1, Planner::tcp_yaw(p.world)));
    assert!(block_z(&w, 0) > block_z(&w, 1) + 0.03);
    assert!(done("stack_block", &start, &w.snapshot()));
}

#[test]
fn a_cabinet_spot_leaves_the_fingers_room_beside_the_block_there() {
    // The door on the right leaves the left compartment open, where pink stands.
    let w = default_world();
    let desk = DeskGeometry::of(&w).unwrap();
    let tuning = ExpertTuning::default();
    let p = Planner::new(&w, &desk, &tuning, (Vector::ZERO, Rotation::IDENTITY), OPEN);
    let spot = p.cabinet_spot();
    let pink = w.block_pose(2).translation;
    let room = desk.gripper_open / 2.0 + tuning.finger_margin + p.half_x(2);
    let apart_x = (spot.x - pink.x).abs();
    let apart_y = (spot.y - pink.y).abs();
    assert!(
        apart_x >= room - 1e-4 || apart_y > 0.03,
        "spot {spot:?} vs pink {pink:?}"
    );
}

#[test]
fn the_desk_geometry_is_measured_from_the_scene() {
    // Scene D's desk (CALVIN's geometry, 1 mm): the cabinet's sides are the slanted
    // housings' faces beside the shelf, the lane 4 cm in front of the door handle's bar.
    let w = default_world();
    let d = DeskGeometry::of(&w).unwrap();
    let close = |a: f32, b: f32| (a - b).abs() < 1e-3;
    assert!(close(d.front_y, -0.18) && close(d.roof_y, 0.02), "{d:?}");
    assert!(
        close(d.cabinet_x[0], -0.364) && close(d.cabinet_x[1], 0.164),
        "{d:?}"
    );
    assert!(
        close(d.deep_grip_y, 0.115) && close(d.lane_y, -0.0746),
        "{d:?}"
    );
    assert!(close(d.door_half_width, 0.141) && close(d.drawer_inside_half_y, 0.0975));
    assert!(close(d.drawer_free_x, 0.08) && close(d.drawer_drop_y, -0.27));
    // Standing on the desk top: the button's housing (a ring 8 cm across, 12 boxes merged into
    // one), nothing else; the door plate's lower
    // edge comes down to the top 5 mm in front of its back edge.
    assert_eq!(d.top_obstacles.len(), 1, "{d:?}");
    let pad = d.top_obstacles[0];
    assert!(
        close(pad.min[0], -0.16) && close(pad.max[1], -0.08),
        "{pad:?}"
    );
    assert!(
        close(d.top_z, 0.44) && close(d.door_plate_y, -0.005),
        "{d:?}"
    );
    // The same desk 2 cm nearer the robot and 2 cm to the right: the fixed shapes move with it.
    let (file, text) = playtable_sim::bundled::scene("D").unwrap();
    let text = text.replacen("[desk]\n", "[desk]\nposition = [0.02, -0.02, 0.0]\n", 1);
    assert!(text.contains("position = [0.02, -0.02, 0.0]"));
    let scene = Scene::parse(&text, Default::default(), file).unwrap();
    let moved = DeskGeometry::of(&World::new(&scene).unwrap()).unwrap();
    for (a, b) in [
        (moved.front_y, d.front_y),
        (moved.roof_y, d.roof_y),
        (moved.deep_grip_y, d.deep_grip_y),
        (moved.lane_y, d.lane_y),
    ] {
        assert!(close(a - b, -0.02), "{moved:?}");
    }
    assert!(
        close(moved.cabinet_x[0] - d.cabinet_x[0], 0.02),
        "{moved:?}"
    );
    assert!(
        close(moved.cabinet_x[1] - d.cabinet_x[1], 0.02),
        "{moved:?}"
    );
}

/// Runs `Scripted` on `task` as an evaluation does (its instruction, its plan, replanning
/// included) until the task's check passes; the robot's contacts then.
fn until_done(w: &mut World, s: &mut Scripted, task: &str) -> Vec<String> {
    until_done_watching(w, s, task, |_| {})
}

/// `until_done`, calling `watch` with the world after every step.
fn until_done_watching(
    w: &mut World,
    s: &mut Scripted,
    task: &str,
    mut watch: impl FnMut(&World),
) -> Vec<String> {
    let t = TaskTable::bundled().get(task).unwrap();
    let start = w.snapshot();
    s.reset();
    for _ in 0..360 {
        step_once(w, s, &t.instruction);
        watch(w);
        let now = w.snapshot();
        if matches!(t.check.evaluate(&start, &now).unwrap(), Verdict::Done) {
            return now.robot_contacts.iter().map(|c| c.to_string()).collect();
        }
    }
    panic!("{task} not done in 360 steps");
}

/// Asserts that block `i` rests on the desk top (touches its `base_link`).
fn assert_on_desk(w: &World, i: usize) {
    let b = &w.snapshot().blocks[i];
    let on: Vec<String> = b.contacts.iter().map(|c| c.to_string()).collect();
    assert!(
        on.iter().any(|c| c == "desk/base_link"),
        "{} touches {on:?}",
        b.name
    );
}

/// Scene D reset to CALVIN's start of `state`, with `tasks` done in turn by `Scripted` as a
/// chain does them.
fn after_tasks(state: &SymState, tasks: &[&str]) -> (World, Scripted) {
    let mut w = world_at(state);
    let mut s = Scripted::new();
    for task in tasks {
        until_done(&mut w, &mut s, task);
    }
    (w, s)
}

#[test]
fn a_carried_big_block_is_hooked_behind_the_drawer_bar_and_off_the_drawer_when_it_opens() {
    // Chain 108 of the 1000: pink (8 cm long) lifted out of the left compartment. Lowered
    // onto the handle it rested on the drawer, the hand dragged the drawer open by friction
    // and still touched it when the drawer crossed the threshold, so the next subtask (a
    // place) failed at once. Hooked by its lower centimetre behind the bar, the hand is off.
    let mut w = world(
        Place::SliderRight,
        Place::Table,
        Place::SliderLeft,
        Drawer::Closed,
    );
    let mut s = Scripted::new();
    until_done(&mut w, &mut s, "lift_pink_block_slider");
    let contacts = until_done(&mut w, &mut s, "open_drawer");
    assert_eq!(
        contacts,
        ["block2"],
        "the robot touches {contacts:?} as the drawer opens"
    );
}

#[test]
fn a_hand_turned_past_minus_a_quarter_turn_lifts_from_the_cabinet_at_minus_pi_over_2() {
    // Chain 258 of the 1000: after the push the hand lies at a yaw of about -1.9 rad with the
    // wrist's last joint 0.2 rad from its limit. The short turn to +π/2 ran that joint into its
    // limit and the hand stayed stuck above the cabinet for the rest of the subtask; -π/2 is
    // the same grasp, a small turn away.
    let state = SymState {
        led: 0,
        lightbulb: 0,
        slider: Slider::Left,
        drawer: Drawer::Open,
        red_block: Place::Table,
        blue_block: Place::SliderLeft,
        pink_block: Place::Table,
        grasped: 0,
    };
    let (mut w, mut s) = after_tasks(
        &state,
        &[
            "close_drawer",
            "lift_pink_block_table",
            "place_in_slider",
            "push_red_block_left",
        ],
    );
    let q7 = w.robot_obs()[13];
    assert!(q7 > 2.5, "the wrist's last joint at {q7} after the push");
    until_done(&mut w, &mut s, "lift_pink_block_slider");
}

#[test]
fn a_lift_from_the_cabinet_waits_for_the_coasting_door() {
    // Chain 123 of the 1000: the door, pushed right, passes the slider check at 0.12 and
    // coasts on to 0.06, still over part of the left compartment. Planned from where it was,
    // the push that uncovers the compartment ended short of the handle, and the lift ran out
    // of steps with the block 2.5 cm up. Planned once the door rests, it is done.
    let mut w = world_at(&SymState {
        led: 0,
        lightbulb: 1,
        slider: Slider::Left,
        drawer: Drawer::Open,
        red_block: Place::Table,
        blue_block: Place::SliderLeft,
        pink_block: Place::Table,
        grasped: 0,
    });
    let mut s = Scripted::new();
    until_done(&mut w, &mut s, "move_slider_right");
    let door = w.scene_obs()[0];
    assert!(door > 0.1, "the door passed the check at {door}");
    until_done(&mut w, &mut s, "lift_blue_block_slider");
}

#[test]
fn a_hand_in_the_drawer_bars_gap_leaves_with_the_coasting_drawer() {
    // Chain 25 of the 1000 (before 2026-12-25's generator): the small block, carried, hooked
    // behind the bar. Let go, the hand backed off along a straight line slower than the drawer
    // coasted, and the panel caught the block as the drawer crossed its threshold, so the
    // place that followed failed at once. Followed step by step, the hand is off.
    let state = SymState {
        led: 0,
        lightbulb: 1,
        slider: Slider::Left,
        drawer: Drawer::Closed,
        red_block: Place::SliderLeft,
        blue_block: Place::Table,
        pink_block: Place::SliderRight,
        grasped: 0,
    };
    let (mut w, mut s) = after_tasks(
        &state,
        &[
            "move_slider_right",
            "push_blue_block_right",
            "lift_red_block_slider",
        ],
    );
    let contacts = until_done(&mut w, &mut s, "open_drawer");
    assert_eq!(
        contacts,
        ["block0"],
        "the robot touches {contacts:?} as the drawer opens"
    );
}

#[test]
fn an_unstacked_block_rests_on_the_desk_when_it_leaves_the_other() {
    // Chain 211 of CALVIN's list: pink stacked on blue, unstacked, then pushed right. Lifted
    // off, pink was in the hand in the air when the check passed, and no push can start from
    // there ("not resting on anything at the start"). Slid off and lowered down blue's side,
    // it rests on the desk top when it leaves blue, and the push is done.
    let state = SymState {
        led: 1,
        lightbulb: 0,
        slider: Slider::Right,
        drawer: Drawer::Open,
        red_block: Place::SliderRight,
        blue_block: Place::Table,
        pink_block: Place::Table,
        grasped: 0,
    };
    let (mut w, mut s) = after_tasks(
        &state,
        &["lift_pink_block_table", "stack_block", "unstack_block"],
    );
    assert_on_desk(&w, 2);
    until_done(&mut w, &mut s, "push_pink_block_right");
}

#[test]
fn a_block_pressed_on_the_other_by_the_grip_is_held_just_off_it_as_it_slides() {
    // Chain 481 of CALVIN's list: red stacked on blue. Closing the fingers pressed red 1.3 mm
    // into blue and held the hand 1.8 mm above its command, so a hover planned 0.5 mm up left
    // red resting on blue: the slide dragged blue, tipped it, and red left it in the air. With
    // the gap measured and kept, blue stays level and red rests on the desk.
    let state = SymState {
        led: 1,
        lightbulb: 0,
        slider: Slider::Right,
        drawer: Drawer::Open,
        red_block: Place::SliderLeft,
        blue_block: Place::Table,
        pink_block: Place::SliderRight,
        grasped: 0,
    };
    let (mut w, mut s) = after_tasks(&state, &["lift_red_block_slider", "stack_block"]);
    let mut blue_top = 0.0f32;
    until_done_watching(&mut w, &mut s, "unstack_block", |w| {
        blue_top = blue_top.max(block_z(w, 1));
    });
    assert!(blue_top < 0.461, "blue rose to z {blue_top} (tipped)");
    assert_on_desk(&w, 0);
    until_done(&mut w, &mut s, "push_red_block_left");
}

#[test]
fn an_unstack_does_not_slide_the_block_into_the_doors_handle() {
    // Chain 96 of CALVIN's list: pink stacked on blue near the desk's front edge, the door's
    // handle 3 cm in front of its plate on the other side. Slid along blue toward the handle,
    // pink met it, stuck on blue's edge and left blue in the air. Blue is square: slid off
    // along its other axis, pink lands on the desk and can be pushed.
    let state = SymState {
        led: 1,
        lightbulb: 0,
        slider: Slider::Right,
        drawer: Drawer::Closed,
        red_block: Place::SliderLeft,
        blue_block: Place::Table,
        pink_block: Place::Table,
        grasped: 0,
    };
    let (mut w, mut s) = after_tasks(
        &state,
        &["lift_pink_block_table", "stack_block", "turn_on_lightbulb"],
    );
    let mut met_door = false;
    until_done_watching(&mut w, &mut s, "unstack_block", |w| {
        met_door |= w.snapshot().blocks[2]
            .contacts
            .iter()
            .any(|c| c.to_string() == "desk/slide_link");
    });
    assert!(!met_door, "pink touched the door");
    until_done(&mut w, &mut s, "push_pink_block_left");
}

#[test]
fn a_block_turned_in_the_cabinet_is_gripped_the_way_that_comes_nearest_clearing_the_housing() {
    // Chain 674 of CALVIN's list: pink rests 12° off the cabinet's axis near its right housing.
    // Neither grasp lets the hand clear the housing with the open fingers still around pink;
    // along x, the hand's end came down on the housing 2.8 cm above the grasp and the fingers
    // shot pink along the shelf. Turned to pink's side, it is 1.6 mm short, not 9, and lifts.
    let state = SymState {
        led: 1,
        lightbulb: 1,
        slider: Slider::Left,
        drawer: Drawer::Open,
        red_block: Place::Table,
        blue_block: Place::SliderLeft,
        pink_block: Place::SliderRight,
        grasped: 0,
    };
    let (mut w, mut s) = after_tasks(
        &state,
        &[
            "push_into_drawer",
            "lift_red_block_drawer",
            "place_in_slider",
            "close_drawer",
        ],
    );
    until_done(&mut w, &mut s, "lift_pink_block_slider");
}

#[test]
fn a_block_put_in_front_of_one_lying_along_the_shelf_stays_clear_of_it() {
    // Chain 952 of CALVIN's list: pink stands at the left compartment's spot turned along y,
    // so its front face is 2.5 cm nearer than a block lying along x. Put at the usual spot in
    // front of it, blue came down on pink's front edge, tipped onto its side, and pink could
    // not be lifted out past it.
    let state = SymState {
        led: 0,
        lightbulb: 1,
        slider: Slider::Right,
        drawer: Drawer::Closed,
        red_block: Place::Table,
        blue_block: Place::Table,
        pink_block: Place::SliderLeft,
        grasped: 0,
    };
    let (mut w, mut s) = after_tasks(&state, &["lift_blue_block_table", "place_in_slider"]);
    let e = euler_from_quat(w.block_pose(1).rotation);
    assert!(
        e[0].abs() < 0.1 && e[1].abs() < 0.1,
        "blue tipped: roll {} pitch {}",
        e[0],
        e[1]
    );
    until_done(&mut w, &mut s, "lift_pink_block_slider");
}

#[test]
fn a_grasp_the_ik_settles_short_of_is_reached_by_feedback() {
    // Chain 144 of CALVIN's list: after the door is pushed past its end to uncover the left
    // compartment, the arm comes to red at its back (x -0.24, y 0.09) with the shoulder
    // straight (joint 2 near 0, joints 1 and 3 in line), where CALVIN's IK settles 3 cm short
    // of the grasp in y and 2 cm high: the fingers closed in front of the block, touching
    // nothing. Corrected, the hand comes 8 mm nearer (the IK gives little even to a command
    // moved 2.5 cm), enough for the fingers to close on red's front part.
    let state = SymState {
        led: 0,
        lightbulb: 0,
        slider: Slider::Left,
        drawer: Drawer::Open,
        red_block: Place::SliderLeft,
        blue_block: Place::SliderRight,
        pink_block: Place::Table,
        grasped: 0,
    };
    let (mut w, mut s) = after_tasks(
        &state,
        &[
            "rotate_pink_block_right",
            "close_drawer",
            "move_slider_right",
        ],
    );
    let want = w.block_pose(0).translation;
    let mut first_touch = None;
    until_done_watching(&mut w, &mut s, "lift_red_block_slider", |w| {
        if first_touch.is_none() && touches(w, 0) {
            first_touch = Some(Vector::from_slice(&w.robot_obs()[0..3]));
        }
    });
    let tcp = first_touch.expect("the hand never touched red");
    assert!(
        want.y - tcp.y < 0.03,
        "the fingers first met red with the TCP at y {:.3}, the block at {:.3}",
        tcp.y,
        want.y
    );
}

#[test]
fn the_reach_correction_waits_inside_its_deadband_and_while_the_hand_comes() {
    use super::plan::reach_correction;
    let planned = Vector::new(-0.24, 0.09, 0.47);
    let zero = Vector::ZERO;
    // Within 4 mm: nothing.
    let near = planned - Vector::new(0.0, 0.003, 0.0);
    assert_eq!(reach_correction(zero, planned, near, near, zero), zero);
    // 3 cm short and still: the command moves toward the miss, by at most 2 mm a step.
    let short = planned - Vector::new(0.0, 0.03, 0.01);
    let t = reach_correction(zero, planned, short, short, zero);
    assert!(
        t.x.abs() < 1e-6 && t.z == 0.0 && t.y > 0.0 && t.y <= 0.002 + 1e-6,
        "{t:?}"
    );
    // The same miss with the hand coming 2 mm a step: it waits.
    let last = short - Vector::new(0.0, 0.002, 0.0);
    assert_eq!(reach_correction(t, planned, short, last, zero), t);
    // Held back for good: it stops growing at 2.5 cm.
    let mut trim = zero;
    for _ in 0..100 {
        trim = reach_correction(trim, planned, short, short, zero);
    }
    assert!((trim.length() - 0.025).abs() < 1e-5, "{trim:?}");
    // Moving along y, the hand's lag behind its command along y is no miss; across it is.
    let behind = planned - Vector::new(0.01, 0.03, 0.0);
    let t = reach_correction(zero, planned, behind, behind, Vector::Y);
    assert!(t.y == 0.0 && t.x > 0.0, "{t:?}");
}
#[test]
fn a_pushed_block_crosses_its_threshold_untouched() {
    // Chain 175 of CALVIN's list: blue pushed left at 12-13 mm a step was 17 mm from the
    // release's goal a step before it crossed the check's threshold, so the hand, deciding by
    // the goal alone, still touched it when the push passed, and the `push_into_drawer` that
    // followed could never start with it untouched.
    let state = SymState {
        led: 1,
        lightbulb: 0,
        slider: Slider::Left,
        drawer: Drawer::Open,
        red_block: Place::SliderLeft,
        blue_block: Place::Table,
        pink_block: Place::SliderRight,
        grasped: 0,
    };
    let (mut w, mut s) = after_tasks(&state, &["turn_off_led"]);
    let contacts = until_done(&mut w, &mut s, "push_blue_block_left");
    assert!(
        !contacts.iter().any(|c| c == "block1"),
        "the hand touches {contacts:?} as the push passes"
    );
    until_done(&mut w, &mut s, "push_into_drawer");
}

#[test]
fn a_big_block_against_the_buttons_pad_is_slid_clear_before_the_grasp() {
    // Chain 554 of CALVIN's list: pink (big: one grasp only, across x) pushed left ends
    // against the button's pad, and the open finger on the pad's side came down on the
    // button when the push into the drawer gripped it; the LED went off, and the
    // `turn_off_led` next found it off already.
    let state = SymState {
        led: 1,
        lightbulb: 1,
        slider: Slider::Right,
        drawer: Drawer::Open,
        red_block: Place::SliderLeft,
        blue_block: Place::SliderRight,
        pink_block: Place::Table,
        grasped: 0,
    };
    let (mut w, mut s) = after_tasks(&state, &["push_pink_block_left", "push_into_drawer"]);
    assert_eq!(w.scene_obs()[5], 1.0, "the LED was switched off on the way");
    until_done(&mut w, &mut s, "turn_off_led");
}

#[test]
fn a_block_pushed_into_the_drawer_stays_in_it() {
    // Chain 169 of CALVIN's list: red, carried 1 cm up over the desk's front edge into the
    // open drawer, caught near the edge, pried the fingers open and flew out over the drawer
    // onto the floor; the lift from the drawer next found it 40 cm down.
    let state = SymState {
        led: 0,
        lightbulb: 1,
        slider: Slider::Left,
        drawer: Drawer::Closed,
        red_block: Place::Table,
        blue_block: Place::SliderRight,
        pink_block: Place::SliderLeft,
        grasped: 0,
    };
    let (mut w, mut s) = after_tasks(&state, &["open_drawer", "turn_on_led", "push_into_drawer"]);
    until_done(&mut w, &mut s, "lift_red_block_drawer");
}
