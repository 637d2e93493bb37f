//! `scripted`: a privileged expert that reads the simulator and solves each task through the
//! public action interface only (absolute Cartesian targets and the gripper; no teleporting, no
//! joint writes). Each task is a short list of waypoints planned when the subtask starts.

use playtable_sim::math::{euler_from_quat, quat_from_euler};
use playtable_sim::tasks::{Check, LightName, Part};
use playtable_sim::{Action, Orientation, TaskTable, World};
use rapier3d::math::{Rotation, Vector};

use crate::{Observation, Policy};

/// Height (TCP z) at which the hand travels between places.
const TRAVEL_Z: f32 = 0.60;
/// Largest TCP move per control step along a planned path (m).
const SPEED: f32 = 0.015;
const OPEN: f32 = 1.0;
/// How far from the drawer's middle (x) a block may lie and still leave room for the fingers
/// beside it: the inner walls are 15.5 cm out, a finger reaches 5.2 cm from the hand.
const DRAWER_FREE_X: f32 = 0.08;
/// Room kept between a block placed in the cabinet and the door's plate (m): the hand, which
/// lies along x there, is 20 cm long and the plate slopes back over the shelf, so a hand
/// within its half-length of the plate is pushed back against the cabinet's back wall with the
/// block (then neither can be lifted out again).
const DOOR_ROOM: f32 = HAND_HALF_LENGTH + 0.01;
/// The deepest y a grasp in the cabinet aims at (blocks pushed back to y 0.13 are gripped by
/// their front part; 67-chain subset as above: 4.31 -> 4.37).
const DEEP_GRIP_Y: f32 = 0.115;
/// Room kept between a finger's place beside a block and the next block: from a block's centre,
/// half the open gripper, a finger (2 cm) and 5 mm of margin, beyond the wider of the two
/// blocks' half extents.
const FINGER_ROOM: f32 = GRIPPER_OPEN / 2.0 + 0.025;
/// Room beyond the needed clearances up to which a cabinet place prefers more room over staying
/// near the scene's spot (m).
const PLACE_SLACK: f32 = 0.02;
/// The open gripper's width between the fingers (m).
const GRIPPER_OPEN: f32 = 0.08;
/// The sliding cabinet's side walls' inner faces (±x), as every bundled desk has them.
const CABINET_INNER_X: f32 = 0.42;
/// Half the hand's length along its closing axis (the Panda hand is 20 cm across).
const HAND_HALF_LENGTH: f32 = 0.1;
/// How high above its resting height a rotated or pushed block is let go (m).
const DROP: f32 = 0.02;
/// The desk's front face (y), which the open drawer slides out from under.
const DESK_FRONT_Y: f32 = -0.18;
/// From the drawer's inside frame to the inner face of its front wall (y).
const DRAWER_INSIDE_HALF_Y: f32 = 0.0975;
/// How far past a part's threshold a let-go part is predicted to coast (m).
const RELEASE_MARGIN: f32 = 0.005;
/// The door's deceleration coasting (m per control step²): 4 N of brake on 1.54 kg is
/// 2.6 m/s², measured 0.003 m/step² from door positions after the hand stops.
const DOOR_DECEL: f32 = 0.003;
/// The drawer's (4 N on 4.2 kg: measured 0.00105 m/step²), taken a little higher so the hand
/// lets go a little later.
const DRAWER_DECEL: f32 = 0.0013;
const CLOSE: f32 = -1.0;

#[derive(Debug, Clone, Copy)]
struct Waypoint {
    position: Vector,
    rotation: Rotation,
    gripper: f32,
    /// Control steps spent reaching the waypoint (at least 1), then `hold` steps at it.
    steps: u32,
    hold: u32,
    /// Leave this waypoint early, from wherever the hand is, once the part would coast on
    /// past its goal untouched.
    release: Option<Release>,
}

/// "Let go when it will get there by itself": a part pushed (or pulled) by a hand that must
/// touch nothing when the part crosses its threshold, because the next subtask checks that
/// the hand holds a block and nothing else.
#[derive(Debug, Clone, Copy)]
struct Release {
    /// Index of the part's joint in `scene_obs` (0 door, 1 drawer).
    joint: usize,
    /// The joint value to pass (already past the task's threshold by a margin).
    goal: f32,
    /// +1 when the value increases toward the goal, -1 when it decreases.
    dir: f32,
    /// The part's deceleration when let go (m per control step², from its brake and mass).
    decel: f32,
    /// Where the next waypoint goes, from the hand's position when it lets go.
    retreat: Vector,
}

impl Release {
    /// Whether a part at `q` moving `v` per step (toward the goal when positive) would coast past
    /// the goal.
    fn coasts_past(&self, q: f32, v: f32) -> bool {
        let left = (self.goal - q) * self.dir;
        v > 0.0 && v * v / (2.0 * self.decel) >= left
    }
}

/// The scripted expert.
pub struct Scripted {
    table: &'static TaskTable,
    plan: Vec<Waypoint>,
    index: usize,
    step_in_waypoint: u32,
    from: (Vector, Rotation),
    planned: bool,
    last_gripper: f32,
    /// Plans made again this subtask because the last one ran out without success.
    replans: u32,
    /// Door and drawer values at the last step, for their speeds.
    last_parts: [f32; 2],
    /// The last commanded TCP pose.
    last_cmd: (Vector, Rotation),
}

/// Fresh plans per subtask after the first one ran out (a missed grasp, a block that slid).
const MAX_REPLANS: u32 = 3;

impl Default for Scripted {
    fn default() -> Self {
        Scripted::new()
    }
}

/// A downward gripper with the given yaw, leaning `tilt` rad forward (toward +y).
fn down(yaw: f32, tilt: f32) -> Rotation {
    Rotation::from_rotation_x(tilt) * quat_from_euler([std::f32::consts::PI, 0.0, yaw])
}

fn wrap_near(angle: f32, reference: f32, period: f32) -> f32 {
    let mut a = angle;
    while a - reference > period / 2.0 {
        a -= period;
    }
    while a - reference < -period / 2.0 {
        a += period;
    }
    a
}

impl Scripted {
    /// An expert for the bundled task table.
    pub fn new() -> Scripted {
        Scripted {
            table: TaskTable::bundled(),
            plan: Vec::new(),
            index: 0,
            step_in_waypoint: 0,
            from: (Vector::ZERO, Rotation::IDENTITY),
            planned: false,
            last_gripper: OPEN,
            replans: 0,
            last_parts: [0.0; 2],
            last_cmd: (Vector::ZERO, Rotation::IDENTITY),
        }
    }

    fn tcp_yaw(world: &World) -> f32 {
        euler_from_quat(quat_from_euler(world.robot.target_euler))[2]
    }

    /// Gripper yaw that closes across block `i`'s 4 cm side, nearest to `reference`.
    fn grasp_yaw(world: &World, i: usize, reference: f32) -> f32 {
        use std::f32::consts::{FRAC_PI_2, PI};
        let h = world.block_half_extents(i);
        let yaw = euler_from_quat(world.block_pose(i).rotation)[2];
        // Fingers close along (sin ψ, -cos ψ): across the block's shorter horizontal side,
        // or across either side when both fit the open fingers.
        let across_y = if h[1] <= h[0] { yaw } else { yaw + FRAC_PI_2 };
        let both_fit = h[0].max(h[1]) < 0.033;
        let candidates: Vec<f32> = if both_fit {
            vec![across_y, across_y + FRAC_PI_2]
        } else {
            vec![across_y]
        };
        // Under the cabinet roof the hand must lie along x (ψ near π/2 mod π); elsewhere stay
        // near the current wrist yaw.
        let under_roof = world.block_pose(i).translation.y > 0.02;
        // Exactly along x when the block's x extent fits the open fingers: closing turns it
        // square. A hand turned 22° to match a block reaches over the back wall, where the
        // LED stands (13 of 38 failed lifts from the cabinet in 1000 chains).
        let x_extent = 2.0 * (h[0] * yaw.cos().abs() + h[1] * yaw.sin().abs());
        if under_roof && x_extent < GRIPPER_OPEN - 0.012 {
            return FRAC_PI_2;
        }
        let goal = if under_roof { FRAC_PI_2 } else { reference };
        let off = |a: f32| (wrap_near(a, goal, PI) - goal).abs();
        let best = candidates
            .into_iter()
            .min_by(|a, b| off(*a).total_cmp(&off(*b)))
            .unwrap_or(across_y);
        wrap_near(best, if under_roof { FRAC_PI_2 } else { reference }, PI)
    }

    /// Half of block `i`'s extent along x, as it lies.
    fn half_x(world: &World, i: usize) -> f32 {
        let h = world.block_half_extents(i);
        let yaw = euler_from_quat(world.block_pose(i).rotation)[2];
        h[0] * yaw.cos().abs() + h[1] * yaw.sin().abs()
    }

    /// Waypoint helper: move to `p` with `r`, steps from the distance.
    fn go(&mut self, p: Vector, r: Rotation, gripper: f32, hold: u32) {
        let (from_p, from_r) = self
            .plan
            .last()
            .map(|w| (w.position, w.rotation))
            .unwrap_or(self.from);
        let dist = (p - from_p).length();
        let turn = from_r.angle_between(r);
        let steps = ((dist / SPEED).max(turn / 0.06)).ceil().max(1.0) as u32;
        self.plan.push(Waypoint {
            position: p,
            rotation: r,
            gripper,
            steps,
            hold,
            release: None,
        });
    }

    /// Makes the last waypoint end early by `release`.
    fn release_last(&mut self, release: Release) {
        if let Some(w) = self.plan.last_mut() {
            w.release = Some(release);
        }
    }

    /// Like `go`, at half speed: for the last centimetres before contact.
    fn go_slow(&mut self, p: Vector, r: Rotation, gripper: f32, hold: u32) {
        self.go(p, r, gripper, hold);
        if let Some(w) = self.plan.last_mut() {
            w.steps *= 2;
        }
    }

    fn set_gripper(&mut self, gripper: f32, hold: u32) {
        let (p, r) = self
            .plan
            .last()
            .map(|w| (w.position, w.rotation))
            .unwrap_or(self.from);
        self.plan.push(Waypoint {
            position: p,
            rotation: r,
            gripper,
            steps: 1,
            hold,
            release: None,
        });
    }

    /// Up to travel height, across, and down to above `p`.
    fn approach(&mut self, p: Vector, r: Rotation, gripper: f32) {
        let (cur, _) = self
            .plan
            .last()
            .map(|w| (w.position, w.rotation))
            .unwrap_or(self.from);
        let z = TRAVEL_Z.max(p.z);
        if cur.z < z - 0.01 {
            // Rise with the hand as it is: closing open fingers that are still around a block
            // just stacked or placed would pick it up again (11 of 11 failed unstacks in 1000
            // chains started from a stack whose top block the door push had carried off).
            let keep = self.plan.last().map(|w| w.rotation).unwrap_or(self.from.1);
            let grip = self
                .plan
                .last()
                .map(|w| w.gripper)
                .unwrap_or(self.last_gripper);
            self.go(Vector::new(cur.x, cur.y, z), keep, grip, 0);
        }
        // Cross in front of the cabinet, not over it: the door's top edge is higher than the
        // fingers at travel height.
        const FRONT_Y: f32 = -0.06;
        let (cur, _) = self
            .plan
            .last()
            .map(|w| (w.position, w.rotation))
            .unwrap_or(self.from);
        if (cur.x - p.x).abs() > 0.05 && (cur.y > FRONT_Y || p.y > FRONT_Y) {
            if cur.y > FRONT_Y {
                self.go(Vector::new(cur.x, FRONT_Y, z), r, gripper, 0);
            }
            self.go(Vector::new(p.x, FRONT_Y.min(p.y), z), r, gripper, 0);
        }
        self.go(Vector::new(p.x, p.y, z), r, gripper, 6);
        self.go(p, r, gripper, 3);
    }

    /// Grasp block `i` where it lies, with the given yaw.
    fn grasp_block(&mut self, world: &World, i: usize, yaw: f32) -> Vector {
        let mut c = world.block_pose(i).translation;
        if c.y > 0.02 {
            // Deep in the cabinet, grip the block's front part: the hand stays clear of the
            // back wall and what stands on it.
            c.y = c.y.min(DEEP_GRIP_Y);
        }
        let r = down(yaw, 0.0);
        self.approach(Vector::new(c.x, c.y, c.z + 0.10), r, OPEN);
        let at = Vector::new(c.x, c.y, c.z + 0.004);
        self.go_slow(at, r, OPEN, 4);
        self.set_gripper(CLOSE, 6);
        at
    }

    fn held_block(world: &World) -> Option<usize> {
        let snap = world.snapshot();
        snap.robot_contacts.iter().find_map(|c| match c.body {
            playtable_sim::BodyRef::Block(i) => Some(i),
            _ => None,
        })
    }

    fn block_index(world: &World, name: &str) -> Option<usize> {
        world.scene.blocks.iter().position(|b| b.name == name)
    }

    /// A block the hand holds in the air (touching nothing but the robot).
    fn carried_block(world: &World) -> Option<usize> {
        let snap = world.snapshot();
        Scripted::held_block(world).filter(|&i| {
            snap.blocks[i]
                .contacts
                .iter()
                .all(|c| c.body == playtable_sim::BodyRef::Robot)
        })
    }

    fn plan_task(&mut self, world: &World, check: &Check) {
        let yaw0 = Scripted::tcp_yaw(world);
        // A subtask can end with the hand still on something: closed on a block (a rotate or a
        // push counts once the block rests), on the switch knob, on a handle. Unless this task
        // needs the carried block, let go and back off first.
        let keeps_block = matches!(
            check,
            Check::Place { .. } | Check::Stack { .. } | Check::MovePart { .. }
        );
        let carried = Scripted::carried_block(world).is_some();
        let touching = !world.snapshot().robot_contacts.is_empty();
        if touching && !(keeps_block && carried) {
            self.set_gripper(OPEN, 5);
            let (p, r) = self
                .plan
                .last()
                .map(|w| (w.position, w.rotation))
                .unwrap_or(self.from);
            self.go(p + Vector::new(0.0, 0.0, 0.06), r, OPEN, 0);
        }
        let frame = |name: &str| {
            world
                .desk_link_pose(name)
                .map(|p| p.translation)
                .unwrap_or(Vector::ZERO)
        };
        match check {
            Check::Lift { block, .. } => {
                let Some(i) = Scripted::block_index(world, block) else {
                    return;
                };
                let yaw = Scripted::grasp_yaw(world, i, yaw0);
                let at = self.grasp_block(world, i, yaw);
                self.go(at + Vector::new(0.0, 0.0, 0.12), down(yaw, 0.0), CLOSE, 30);
            }
            Check::Unstack { .. } => {
                // The top block is the highest one.
                let i = (0..world.num_blocks())
                    .max_by(|a, b| {
                        world
                            .block_pose(*a)
                            .translation
                            .z
                            .total_cmp(&world.block_pose(*b).translation.z)
                    })
                    .unwrap_or(0);
                let yaw = Scripted::grasp_yaw(world, i, yaw0);
                let at = self.grasp_block(world, i, yaw);
                self.go(at + Vector::new(0.0, 0.0, 0.12), down(yaw, 0.0), CLOSE, 30);
            }
            Check::Rotate { block, degrees, .. } => {
                let Some(i) = Scripted::block_index(world, block) else {
                    return;
                };
                let turn = degrees.signum() * 1.45;
                // Of the two equivalent grasps, take the one whose end yaw stays nearest the
                // neutral wrist.
                let yaw = Scripted::grasp_yaw(world, i, yaw0 - turn / 2.0);
                let at = self.grasp_block(world, i, yaw);
                let up = at + Vector::new(0.0, 0.0, 0.025);
                self.go(up, down(yaw, 0.0), CLOSE, 1);
                self.go(up, down(yaw + turn, 0.0), CLOSE, 2);
                // Let it drop the last millimetres: the check passes when it lands, with the
                // fingers already off it, so the next subtask starts with a free block.
                self.go(
                    at + Vector::new(0.0, 0.0, DROP),
                    down(yaw + turn, 0.0),
                    CLOSE,
                    2,
                );
                self.set_gripper(OPEN, 4);
                self.go(
                    at + Vector::new(0.0, 0.0, 0.10),
                    down(yaw + turn, 0.0),
                    OPEN,
                    30,
                );
            }
            Check::Push { block, dx } => {
                let Some(i) = Scripted::block_index(world, block) else {
                    return;
                };
                let yaw = Scripted::grasp_yaw(world, i, yaw0);
                let at = self.grasp_block(world, i, yaw);
                // Carry it clear of the desk top and let it drop: the check passes when it lands, with the fingers
                // already off it (sliding it along the top passed with the hand still closed
                // on it, and a push_into_drawer after a push never started with a free block:
                // 17 of 17 failed in 1000 chains).
                let lifted = at + Vector::new(0.0, 0.0, DROP);
                self.go(lifted, down(yaw, 0.0), CLOSE, 1);
                let to_x = at.x + dx.signum() * 0.125;
                // Drift back only when the path passes the button: farther back, a block can
                // end up touching the door's lower edge.
                let b = frame("button_top");
                let reach = 0.04 + 0.05;
                let passes = at.x.min(to_x) - reach < b.x && b.x < at.x.max(to_x) + reach;
                let y = if passes { at.y.max(-0.05) } else { at.y };
                let to = Vector::new(to_x, y, lifted.z);
                self.go(to, down(yaw, 0.0), CLOSE, 2);
                self.set_gripper(OPEN, 3);
                self.go(to + Vector::new(0.0, 0.0, 0.10), down(yaw, 0.0), OPEN, 30);
            }
            Check::PushIntoDrawer => {
                // The block on the desk top is the one not in a compartment or the drawer.
                let i = (0..world.num_blocks())
                    .find(|&i| {
                        let p = world.block_pose(i).translation;
                        p.y < 0.0 && p.y > -0.18 && p.z > 0.45
                    })
                    .unwrap_or(0);
                let yaw = Scripted::grasp_yaw(world, i, yaw0);
                let at = self.grasp_block(world, i, yaw);
                // Slide it over the front edge above the open drawer, then let go.
                // Over the middle part of the drawer: a block dropped next to its side wall
                // leaves no room for a finger when it is lifted out again (4 of 4 failed
                // lifts of the red block from the drawer in 1000 chains).
                let d = frame("drawer_inside").x;
                let x = at.x.clamp(d - DRAWER_FREE_X, d + DRAWER_FREE_X);
                let over = Vector::new(x, -0.27, at.z + 0.01);
                self.go(over, down(yaw, 0.0), CLOSE, 2);
                self.set_gripper(OPEN, 6);
                self.go(over + Vector::new(0.0, 0.0, 0.12), down(yaw, 0.0), OPEN, 30);
            }
            Check::Place { surface } => {
                let held = Scripted::held_block(world);
                let tcp = world.robot_obs();
                let tcp_p = Vector::new(tcp[0], tcp[1], tcp[2]);
                let below = held
                    .map(|i| tcp_p.z - world.block_pose(i).translation.z)
                    .unwrap_or(0.0);
                let yaw = yaw0;
                let dest = if surface == "drawer_link" {
                    // The middle of the part of the drawer's floor that is out from under the
                    // desk top: a drawer just past the threshold shows only 10 cm of it, and
                    // its centre is still under the top.
                    let p = frame("drawer_inside");
                    let front_wall = p.y - DRAWER_INSIDE_HALF_Y;
                    let y = p.y.min(0.5 * (front_wall + DESK_FRONT_Y - 0.005));
                    Vector::new(p.x, y, p.z + 0.02 + 0.012)
                } else {
                    let e = world.scene.eval.as_ref();
                    let door_left = world.scene_obs()[0] > 0.5 * world.part_ranges()[0][1];
                    let (name, p) = match (e, door_left) {
                        (Some(e), true) => ("slider_right", e.slider_right),
                        (Some(e), false) => ("slider_left", e.slider_left),
                        (None, _) => ("", [0.0, 0.09, 0.46]),
                    };
                    // The open compartment may hold a block already, and the door's plate
                    // may cover part of it (the plate spans ±0.14 m around the handle). Both
                    // blocks must later be gripped with the hand along x, a finger on either
                    // side: keep the fingers' room between them and the door's room from the
                    // plate, and within that stay nearest the usual spot. (Taking the spot
                    // farthest from both put the small block at the shelf's ends, against the
                    // side walls or 6 mm from the other block: 16 of 17 failed lifts of the
                    // blue block from the cabinet in 1000 chains followed the expert's own
                    // place.)
                    let others: Vec<(f32, f32)> = (0..world.num_blocks())
                        .filter(|&i| Some(i) != held)
                        .filter(|&i| {
                            let b = world.block_pose(i).translation;
                            b.y > 0.02 && b.z > 0.44
                        })
                        .map(|i| {
                            (
                                world.block_pose(i).translation.x,
                                Scripted::half_x(world, i),
                            )
                        })
                        .collect();
                    let held_half = held.map(|i| Scripted::half_x(world, i)).unwrap_or(0.02);
                    let mut x = p[0];
                    let mut y = p[1];
                    if let Some(b) = world.scene.surfaces.get(name) {
                        let door_x = frame("door_handle").x;
                        // How much room is left over at x (negative: too little).
                        let slack = |x: f32| {
                            let to_blocks = others
                                .iter()
                                .map(|&(o, half)| (x - o).abs() - half.max(held_half) - FINGER_ROOM)
                                .fold(f32::MAX, f32::min);
                            to_blocks.min((x - door_x).abs() - 0.14 - DOOR_ROOM)
                        };
                        // Within the sampling box: past it the block can end on the cabinet
                        // floor beside the shelf (21 of 35 failed places in 1000 chains with
                        // 3 cm either side).
                        // And the hand, which lies along x under the roof, must not reach
                        // the cabinet's side walls, or the block cannot be picked up again.
                        let lo = b.min[0].max(-CABINET_INNER_X + HAND_HALF_LENGTH + 0.01);
                        let hi = b.max[0].min(CABINET_INNER_X - HAND_HALF_LENGTH - 0.01);
                        // The x in [lo, hi] (5 mm steps) with the most room up to
                        // PLACE_SLACK, then nearest the spot.
                        let pick = |room: &dyn Fn(f32) -> f32| {
                            let score = |c: f32| (room(c).min(PLACE_SLACK), -(c - p[0]).abs());
                            let mut best = p[0].clamp(lo, hi.max(lo));
                            let mut c = lo;
                            while c <= hi + 0.0001 {
                                if score(c) > score(best) {
                                    best = c;
                                }
                                c += 0.005;
                            }
                            best
                        };
                        x = pick(&slack);
                        if slack(x) < 0.0 {
                            // No room beside the block already there (one at the spot leaves
                            // none in D): put this one in front of it, at the sampling box's
                            // front edge less 5 mm, 7 mm clear of a block at the spot; the
                            // fingers gripping either one close along x and are 2 cm wide
                            // along y, so they miss the other (1000 chains: lifts of the blue
                            // block from the cabinet 149/166 -> 163/166).
                            x = pick(&|c: f32| (c - door_x).abs() - 0.14 - DOOR_ROOM);
                            y = b.min[1] - 0.005;
                        }
                    }
                    Vector::new(x, y, p[2] + 0.008)
                };
                let target = Vector::new(dest.x, dest.y, dest.z + below);
                self.approach(target + Vector::new(0.0, 0.0, 0.06), down(yaw, 0.0), CLOSE);
                self.go(target, down(yaw, 0.0), CLOSE, 2);
                self.set_gripper(OPEN, 6);
                self.go(
                    target + Vector::new(0.0, 0.0, 0.10),
                    down(yaw, 0.0),
                    OPEN,
                    30,
                );
            }
            Check::Stack { .. } => {
                let held = Scripted::held_block(world);
                let tcp = world.robot_obs();
                let below = held
                    .map(|i| tcp[2] - world.block_pose(i).translation.z)
                    .unwrap_or(0.0);
                // The other block on the desk top (lowest, on the table area).
                let target = (0..world.num_blocks())
                    .filter(|&i| Some(i) != held)
                    .filter(|&i| {
                        let p = world.block_pose(i).translation;
                        p.y < 0.0 && p.y > -0.18 && p.z > 0.45
                    })
                    .min_by(|a, b| {
                        world
                            .block_pose(*a)
                            .translation
                            .y
                            .total_cmp(&world.block_pose(*b).translation.y)
                    });
                let Some(j) = target else { return };
                let top = world.block_pose(j).translation;
                let hz = held.map(|i| world.block_half_extents(i)[2]).unwrap_or(0.02);
                let z = top.z + world.block_half_extents(j)[2] + hz + 0.006 + below;
                let p = Vector::new(top.x, top.y, z);
                self.approach(p + Vector::new(0.0, 0.0, 0.06), down(yaw0, 0.0), CLOSE);
                self.go(p, down(yaw0, 0.0), CLOSE, 3);
                self.set_gripper(OPEN, 8);
                self.go(p + Vector::new(0.0, 0.0, 0.10), down(yaw0, 0.0), OPEN, 30);
            }
            Check::MovePart {
                part: Part::Drawer,
                delta,
            } => {
                // Hook the closed hand behind the handle bar (opening) or in front of it
                // (closing), move it fast past the threshold, then lift away. Carrying a block
                // (a place follows, which must start with the hand on nothing but the block),
                // let go as soon as the drawer would coast past the threshold by itself.
                let h = frame("drawer_handle");
                let r = down(0.0, 0.0);
                let q = world.scene_obs()[1];
                let carrying = Scripted::carried_block(world).is_some();
                let (side, travel) = if *delta > 0.0 {
                    (1.0, delta + 0.035)
                } else {
                    (-1.0, (-delta + 0.035).min(q + 0.01))
                };
                let hook = Vector::new(h.x, h.y + side * 0.035, h.z + 0.002);
                self.approach(hook + Vector::new(0.0, 0.0, 0.10), r, CLOSE);
                self.go(hook, r, CLOSE, 2);
                let pulled = hook - Vector::new(0.0, side * travel, 0.0);
                self.go(pulled, r, CLOSE, 0);
                let retreat = Vector::new(0.0, 0.0, 0.12);
                if carrying {
                    self.release_last(Release {
                        joint: 1,
                        goal: q + delta + delta.signum() * RELEASE_MARGIN,
                        dir: delta.signum(),
                        decel: DRAWER_DECEL,
                        retreat,
                    });
                }
                self.go(pulled + retreat, r, CLOSE, 30);
            }
            Check::MovePart {
                part: Part::Door,
                delta,
            } => {
                let h = frame("door_handle");
                let r = down(std::f32::consts::FRAC_PI_2, 0.0);
                let side = if *delta > 0.0 { 1.0 } else { -1.0 };
                let start = Vector::new(h.x + side * 0.045, h.y - 0.02, h.z);
                self.approach(start + Vector::new(0.0, 0.0, 0.10), r, CLOSE);
                self.go(start, r, CLOSE, 2);
                // Push the door all the way, so the compartment is fully open for the next
                // grasp. Carrying a block (a place follows, which must start with the hand on
                // nothing but the block), let go as soon as the door would coast past the
                // threshold by itself: on the 72 of D's 1000 chains with a lift, a slider move
                // and a place, stopping the hand 1.2 cm short gave avg len 3.49 (27 of 67
                // places after the move), letting go by the predicted coast 4.25.
                let carrying = Scripted::carried_block(world).is_some();
                let travel = if carrying {
                    delta.abs() + 0.02
                } else {
                    let q = world.scene_obs()[0];
                    let [lo, hi] = world.part_ranges()[0];
                    if *delta > 0.0 {
                        hi - q
                    } else {
                        q - lo
                    }
                };
                let end = start - Vector::new(side * travel, 0.0, 0.0);
                self.go(end, r, CLOSE, 0);
                let retreat = Vector::new(side * 0.03, -0.04, 0.10);
                if carrying {
                    let q = world.scene_obs()[0];
                    self.release_last(Release {
                        joint: 0,
                        goal: q + delta + delta.signum() * RELEASE_MARGIN,
                        dir: delta.signum(),
                        decel: DOOR_DECEL,
                        retreat,
                    });
                }
                self.go(end + retreat, r, CLOSE, 30);
            }
            Check::Toggle {
                light: LightName::Led,
                ..
            } => {
                let b = frame("button_top");
                let r = down(yaw0, 0.0);
                self.approach(Vector::new(b.x, b.y, b.z + 0.08), r, CLOSE);
                self.go(Vector::new(b.x, b.y, b.z + 0.0), r, CLOSE, 8);
                self.go(Vector::new(b.x, b.y, b.z + 0.08), r, CLOSE, 30);
            }
            Check::Toggle {
                light: LightName::Bulb,
                to,
                ..
            } => {
                let k = frame("switch_knob");
                let r = down(std::f32::consts::FRAC_PI_2, 0.6);
                let grip = Vector::new(k.x, k.y, k.z + 0.01);
                self.approach(grip + Vector::new(0.0, -0.035, 0.08), r, OPEN);
                self.go(grip, r, OPEN, 3);
                self.set_gripper(CLOSE, 6);
                let along = Vector::new(0.0, 0.5, 0.866) * if *to { 0.075 } else { -0.075 };
                self.go(grip + along, r, CLOSE, 4);
                self.set_gripper(OPEN, 4);
                self.go(grip + along + Vector::new(0.0, -0.06, 0.06), r, OPEN, 30);
            }
        }
    }
}

impl Policy for Scripted {
    fn reset(&mut self) {
        self.plan.clear();
        self.index = 0;
        self.step_in_waypoint = 0;
        self.planned = false;
        self.replans = 0;
    }

    fn step(&mut self, obs: &Observation<'_>, instruction: &str) -> Action {
        let world = obs.world;
        // Still asked to act after the whole plan: it did not work; look again and replan from
        // where things are now.
        if self.planned && self.index >= self.plan.len() && self.replans < MAX_REPLANS {
            self.replans += 1;
            self.planned = false;
            self.plan.clear();
            self.index = 0;
            self.step_in_waypoint = 0;
        }
        if !self.planned {
            self.planned = true;
            self.from = (
                world.robot.target_position,
                quat_from_euler(world.robot.target_euler),
            );
            self.last_gripper = world.robot.gripper_action;
            if let Some(task) = self.table.by_instruction(instruction) {
                let check = task.check.clone();
                self.plan_task(world, &check);
            }
        }
        let parts = [obs.scene_obs[0], obs.scene_obs[1]];
        let speeds = [parts[0] - self.last_parts[0], parts[1] - self.last_parts[1]];
        self.last_parts = parts;
        if let Some(rel) = self.plan.get(self.index).and_then(|w| w.release) {
            if self.step_in_waypoint > 0
                && rel.coasts_past(parts[rel.joint], speeds[rel.joint] * rel.dir)
            {
                // Back off from where the hand is now (the command runs ahead of it).
                let tcp = Vector::from_slice(&obs.robot_obs[0..3]);
                let r = self.last_cmd.1;
                let w = &mut self.plan[self.index];
                w.position = tcp;
                w.rotation = r;
                self.index += 1;
                self.step_in_waypoint = 0;
                if let Some(next) = self.plan.get_mut(self.index) {
                    next.position = tcp + rel.retreat;
                    next.rotation = r;
                    next.steps = ((rel.retreat.length() / SPEED).ceil() as u32).max(1);
                }
            }
        }
        let Some(w) = self.plan.get(self.index).copied() else {
            let (p, r) = self
                .plan
                .last()
                .map(|w| (w.position, w.rotation))
                .unwrap_or(self.from);
            return abs(
                p,
                r,
                self.plan
                    .last()
                    .map(|w| w.gripper)
                    .unwrap_or(self.last_gripper),
            );
        };
        let (from_p, from_r) = if self.index == 0 {
            self.from
        } else {
            (
                self.plan[self.index - 1].position,
                self.plan[self.index - 1].rotation,
            )
        };
        self.step_in_waypoint += 1;
        let t = (self.step_in_waypoint as f32 / w.steps as f32).min(1.0);
        let p = from_p + (w.position - from_p) * t;
        let r = from_r.slerp(w.rotation, t);
        if self.step_in_waypoint >= w.steps + w.hold {
            self.index += 1;
            self.step_in_waypoint = 0;
        }
        self.last_cmd = (p, r);
        abs(p, r, w.gripper)
    }
}

fn abs(p: Vector, r: Rotation, gripper: f32) -> Action {
    Action::CartesianAbs {
        position: p.to_array(),
        orientation: Orientation::Quaternion(r.to_array()),
        gripper,
    }
}
