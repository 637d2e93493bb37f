//! Every task check on constructed snapshot pairs: a passing case and the failing ones.

use playtable_sim::contacts::{BodyRef, ContactRef, ContactSet};
use playtable_sim::math::quat_from_euler;
use playtable_sim::{BlockSnapshot, Lights, Snapshot, TaskTable, Verdict};

fn desk(link: &str) -> ContactRef {
    ContactRef {
        body: BodyRef::Desk,
        link: link.into(),
    }
}
fn robot() -> ContactRef {
    ContactRef {
        body: BodyRef::Robot,
        link: "panda_leftfinger".into(),
    }
}
fn blk(i: usize) -> ContactRef {
    ContactRef {
        body: BodyRef::Block(i),
        link: "base_link".into(),
    }
}
fn set(c: &[ContactRef]) -> ContactSet {
    c.iter().cloned().collect()
}

/// Red, blue, pink resting on the desk top, nothing held, parts at 0, lights off.
fn base() -> Snapshot {
    let b = |name: &str, x: f32| BlockSnapshot {
        name: name.into(),
        position: [x, -0.12, 0.46],
        quaternion: quat_from_euler([0.0, 0.0, 1.57]).to_array(),
        linvel: [0.0; 3],
        angvel: [0.0; 3],
        contacts: set(&[desk("base_link")]),
    };
    Snapshot {
        blocks: vec![b("red", 0.05), b("blue", 0.23), b("pink", -0.24)],
        robot_contacts: ContactSet::new(),
        joints: [0.0; 4],
        lights: Lights {
            led: false,
            bulb: false,
            button_was_pressed: false,
        },
    }
}

/// The task's verdict, checked against `Check::is_done` (the verdict without its reason) on
/// every case of this file, passing and failing.
fn check(task: &str, start: &Snapshot, end: &Snapshot) -> Result<(), String> {
    let check = &TaskTable::bundled()
        .get(task)
        .unwrap_or_else(|| panic!("task {task}"))
        .check;
    let verdict = check
        .evaluate(start, end)
        .expect("the snapshot has the task's block");
    let done = check
        .is_done(start, end)
        .expect("the snapshot has the task's block");
    assert_eq!(
        done,
        verdict.is_done(),
        "{task}: is_done disagrees with {verdict:?}"
    );
    match verdict {
        Verdict::Done => Ok(()),
        Verdict::NotDone(why) => Err(why),
    }
}

fn fails_with(task: &str, start: &Snapshot, end: &Snapshot, needle: &str) {
    match check(task, start, end) {
        Ok(()) => panic!("{task} should fail ({needle})"),
        Err(e) => assert!(e.contains(needle), "{task}: expected `{needle}` in `{e}`"),
    }
}

#[test]
fn the_table_has_calvins_34_tasks() {
    let t = TaskTable::bundled();
    assert_eq!(t.tasks.len(), 34);
    assert_eq!(t.tasks[0].name, "rotate_red_block_right");
    assert_eq!(t.tasks[33].name, "push_into_drawer");
    assert_eq!(
        t.get("lift_red_block_drawer").unwrap().instruction,
        "Take the red block from the drawer"
    );
    assert!(t.tasks.iter().all(|x| x.variants.len() >= 3));
    assert_eq!(
        t.by_instruction("open the drawer").unwrap().name,
        "open_drawer"
    );
}

#[test]
fn rotate() {
    let s = base();
    let mut e = base();
    e.blocks[0].quaternion = quat_from_euler([0.0, 0.0, 1.57 + 1.3]).to_array();
    check("rotate_red_block_left", &s, &e).unwrap();
    fails_with("rotate_red_block_right", &s, &e, "not in (-180, -60)");
    let mut small = base();
    small.blocks[0].quaternion = quat_from_euler([0.0, 0.0, 1.57 + 0.9]).to_array();
    fails_with("rotate_red_block_left", &s, &small, "z rotation 51.6°");
    let mut right = base();
    right.blocks[0].quaternion = quat_from_euler([0.0, 0.0, 1.57 - 1.2]).to_array();
    check("rotate_red_block_right", &s, &right).unwrap();
    let mut tilted = e.clone();
    tilted.blocks[0].quaternion = quat_from_euler([0.7, 0.0, 1.57 + 1.3]).to_array();
    fails_with("rotate_red_block_left", &s, &tilted, "tilted");
    let mut held = e.clone();
    held.blocks[0].contacts = set(&[robot()]);
    fails_with("rotate_red_block_left", &s, &held, "not resting");
    let mut far = e.clone();
    far.blocks[0].position[0] += 0.15;
    fails_with("rotate_red_block_left", &s, &far, "moved 0.150 m");
}

#[test]
fn push() {
    let s = base();
    let mut e = base();
    e.blocks[1].position[0] -= 0.12;
    e.blocks[1].contacts = set(&[desk("base_link"), robot()]);
    check("push_blue_block_left", &s, &e).unwrap();
    fails_with("push_blue_block_right", &s, &e, "dx -0.120 < 0.1");
    let mut short = base();
    short.blocks[1].position[0] -= 0.08;
    fails_with("push_blue_block_left", &s, &short, "dx -0.080");
    let mut lifted = e.clone();
    lifted.blocks[1].contacts = set(&[robot()]);
    fails_with(
        "push_blue_block_left",
        &s,
        &lifted,
        "not resting on anything at the end",
    );
    let mut elsewhere = e.clone();
    elsewhere.blocks[1].contacts = set(&[desk("drawer_link")]);
    fails_with("push_blue_block_left", &s, &elsewhere, "left its support");
}

#[test]
fn doors_and_drawer() {
    let s = base();
    let mut e = base();
    e.joints[0] = 0.2;
    e.joints[1] = 0.15;
    check("move_slider_left", &s, &e).unwrap();
    check("open_drawer", &s, &e).unwrap();
    fails_with("move_slider_right", &s, &e, "moved 0.200 > -0.15");
    fails_with("close_drawer", &s, &e, "moved 0.150 > -0.12");
    check("close_drawer", &e, &s).unwrap();
    check("move_slider_right", &e, &s).unwrap();
    let mut little = base();
    little.joints[1] = 0.11;
    fails_with("open_drawer", &s, &little, "moved 0.110 < 0.12");
}

#[test]
fn lift() {
    let s = base();
    let mut e = base();
    e.blocks[2].position[2] += 0.06;
    e.blocks[2].contacts = set(&[robot()]);
    check("lift_pink_block_table", &s, &e).unwrap();
    fails_with(
        "lift_pink_block_slider",
        &s,
        &e,
        "did not start on desk/plank_link",
    );
    let mut low = e.clone();
    low.blocks[2].position[2] = 0.5;
    fails_with("lift_pink_block_table", &s, &low, "dz 0.040 < 0.05");
    let mut dropped = e.clone();
    dropped.blocks[2].contacts = set(&[blk(0)]);
    fails_with("lift_pink_block_table", &s, &dropped, "does not hold");
    let mut dragging = e.clone();
    dragging.blocks[2].contacts = set(&[robot(), desk("base_link")]);
    fails_with("lift_pink_block_table", &s, &dragging, "not in the air");
    let mut shelf = base();
    shelf.blocks[2].contacts = set(&[desk("plank_link")]);
    let mut up = shelf.clone();
    up.blocks[2].position[2] += 0.035;
    up.blocks[2].contacts = set(&[robot()]);
    check("lift_pink_block_slider", &shelf, &up).unwrap();
    fails_with(
        "lift_pink_block_table",
        &shelf,
        &up,
        "did not start on desk/base_link",
    );
}

#[test]
fn place() {
    let mut s = base();
    s.blocks[0].contacts = set(&[robot()]);
    s.robot_contacts = set(&[blk(0)]);
    let mut e = base();
    e.blocks[0].contacts = set(&[desk("plank_link")]);
    check("place_in_slider", &s, &e).unwrap();
    fails_with("place_in_drawer", &s, &e, "not on desk/drawer_link");
    let mut still = e.clone();
    still.blocks[0].contacts = set(&[desk("plank_link"), robot()]);
    fails_with("place_in_slider", &s, &still, "still touches red");
    let mut two = s.clone();
    two.robot_contacts = set(&[blk(0), desk("base_link")]);
    fails_with("place_in_slider", &two, &e, "exactly one block");
    let mut resting = s.clone();
    resting.blocks[0].contacts = set(&[robot(), desk("base_link")]);
    fails_with("place_in_slider", &resting, &e, "not held in the air");
}

#[test]
fn stack_and_unstack() {
    let s = base();
    let mut e = base();
    e.blocks[0].contacts = set(&[blk(1)]);
    e.blocks[1].contacts = set(&[desk("base_link"), blk(0)]);
    check("stack_block", &s, &e).unwrap();
    let mut moving = e.clone();
    moving.blocks[0].linvel = [0.0, 0.0, -1.5];
    fails_with("stack_block", &s, &moving, "still moving");
    let mut held = e.clone();
    held.blocks[0].contacts = set(&[blk(1), robot()]);
    fails_with("stack_block", &s, &held, "red: ends on");
    // Unstack: the stacked red block ends touching no block.
    let mut after = base();
    after.blocks[0].contacts = set(&[robot()]);
    check("unstack_block", &e, &after).unwrap();
    fails_with("unstack_block", &s, &after, "no block unstacked");
    fails_with("unstack_block", &e, &e, "red: still touches block1");
}

#[test]
fn push_into_drawer() {
    let s = base();
    let mut e = base();
    e.blocks[1].contacts = set(&[desk("drawer_link")]);
    check("push_into_drawer", &s, &e).unwrap();
    let mut held = e.clone();
    held.blocks[1].contacts = set(&[desk("drawer_link"), robot()]);
    fails_with("push_into_drawer", &s, &held, "blue: touched by the robot");
    let mut two = s.clone();
    two.blocks[1].contacts = set(&[desk("base_link"), blk(0)]);
    fails_with("push_into_drawer", &two, &e, "blue: started on");
}

#[test]
fn lights() {
    let s = base();
    let mut e = base();
    e.lights.led = true;
    e.lights.bulb = true;
    check("turn_on_led", &s, &e).unwrap();
    check("turn_on_lightbulb", &s, &e).unwrap();
    check("turn_off_led", &e, &s).unwrap();
    check("turn_off_lightbulb", &e, &s).unwrap();
    fails_with("turn_off_led", &s, &e, "light was off at the start");
    fails_with("turn_on_led", &s, &s, "light is off");
}
