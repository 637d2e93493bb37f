//! The expert's plans: waypoints for the hand, and the motion primitives every skill is
//! written in (move, move slowly, set the gripper, approach from travel height).

use playtable_sim::World;
use rapier3d::math::{Rotation, Vector};

use super::desk::DeskGeometry;
use super::tuning::ExpertTuning;

/// Gripper command: open.
pub const OPEN: f32 = 1.0;
/// Gripper command: closed.
pub const CLOSE: f32 = -1.0;

/// One target of the hand along a plan.
#[derive(Debug, Clone, Copy)]
pub struct Waypoint {
    /// TCP position.
    pub position: Vector,
    /// TCP orientation.
    pub rotation: Rotation,
    /// Gripper command on the way and at the waypoint.
    pub gripper: f32,
    /// Control steps spent reaching the waypoint (at least 1), then `hold` steps at it.
    pub steps: u32,
    /// Control steps held at the waypoint.
    pub hold: u32,
    /// Leave this waypoint early, from wherever the hand is, once the part would coast on
    /// past its goal untouched.
    pub release: Option<Release>,
    /// Hold the carried block this far above another while following this waypoint, by
    /// measuring the gap every step and moving the hand's height to match.
    pub keep_gap: Option<KeepGap>,
    /// Close the hand's horizontal error on the way to and at this waypoint by feedback
    /// (`reach_correction`): the IK can settle centimetres short where a grasp must land.
    pub reach: bool,
}

/// "Hold the block just off the other one": the gap an unstacked block must keep is under a
/// millimetre (the checks count closer as touching), less than the hand's height error with
/// a block gripped and pressed on another (1-3 mm), so it is kept by feedback, not planned.
#[derive(Debug, Clone, Copy)]
pub struct KeepGap {
    /// The carried block.
    pub block: usize,
    /// The block it is held above.
    pub below: usize,
    /// The gap to keep between its bottom and the other's top (m).
    pub gap: f32,
}

/// How much of the gap's error the hand's height moves by per control step (the servo runs
/// about two steps behind: more overshoots).
const GAP_GAIN: f32 = 0.4;
/// The most the hand's height moves per control step to keep a gap (m).
const GAP_STEP: f32 = 0.001;

impl KeepGap {
    /// The gap now: the least height of the carried block's bottom face over the other's top,
    /// where one is over the other (a 5 x 5 grid over the bottom face, measured in the other
    /// block's frame: a block gripped by its sides pivots between the fingers as the hand
    /// starts to move, and its trailing end rises off the other first). `None` once it is off.
    pub fn gap(&self, world: &World) -> Option<f32> {
        let (a, b) = (world.block_pose(self.block), world.block_pose(self.below));
        let (ea, eb) = (
            world.block_half_extents(self.block),
            world.block_half_extents(self.below),
        );
        let to_b = b.rotation.inverse();
        let steps = [-1.0f32, -0.5, 0.0, 0.5, 1.0];
        steps
            .iter()
            .flat_map(|&u| steps.iter().map(move |&v| (u, v)))
            .map(|(u, v)| {
                let local = Vector::new(u * ea[0], v * ea[1], -ea[2]);
                to_b * (a.rotation * local + a.translation - b.translation)
            })
            .filter(|p| p.x.abs() <= eb[0] && p.y.abs() <= eb[1])
            .map(|p| p.z - eb[2])
            .reduce(f32::min)
    }

    /// The change in the hand's height this step, from the blocks' poses now (none once the
    /// carried block is off the other).
    pub fn correction(&self, world: &World) -> f32 {
        self.gap(world).map_or(0.0, |g| {
            (GAP_GAIN * (self.gap - g)).clamp(-GAP_STEP, GAP_STEP)
        })
    }
}

// "Get the hand where the grasp is": CALVIN's IK pulls toward its rest pose on every
// iteration, and from some postures it settles centimetres short of a still target (a grasp
// at the left compartment's back, x -0.24, y 0.09, the hand along x: the TCP rested at
// y 0.060, the fingers closed in front of the block). Waypoints marked `reach` move the
// command by the part of the horizontal error beyond `REACH_DEADBAND`, a share per step;
// the correction is held while the hand stays where it was made and undone along the next
// waypoint that moves it.

/// The horizontal error (m) the hand is left with uncorrected: the IK's usual shortfall at a
/// still target is under 2 mm, and within this the plans stay as they are.
const REACH_DEADBAND: f32 = 0.004;
/// How much of the error beyond the deadband the command moves by per control step (the
/// servo runs about two steps behind: more overshoots).
const REACH_GAIN: f32 = 0.2;
/// The most the command moves per control step to correct the reach (m).
const REACH_STEP: f32 = 0.002;
/// The largest correction (m): a hand held back by something it touches is not pushed on.
const REACH_MAX: f32 = 0.025;

/// How far (m) the TCP must have come toward the planned position in the last step for the
/// correction to wait: the IK answers a moved command late (from some postures 10 steps and
/// more, then all at once), and a correction grown meanwhile overshoots.
const REACH_PROGRESS: f32 = 0.001;

/// The reach correction after one more step: `trim` moved toward closing the horizontal
/// error between the planned position and the TCP (at `tcp`, and at `last` a step before),
/// across `along` (the waypoint's horizontal direction of travel, zero when it only holds
/// or goes up or down): along its travel the hand runs behind its command by the servo's
/// lag, which is not a miss.
pub fn reach_correction(
    trim: Vector,
    planned: Vector,
    tcp: Vector,
    last: Vector,
    along: Vector,
) -> Vector {
    let flat = |v: Vector| Vector::new(v.x, v.y, 0.0);
    let miss = flat(planned - tcp);
    let miss = miss - along * miss.dot(along);
    let beyond = miss.length() - REACH_DEADBAND;
    if beyond <= 0.0 || flat(tcp - last).dot(miss.normalize()) > REACH_PROGRESS {
        return trim;
    }
    let next = trim + miss.normalize() * (REACH_GAIN * beyond).min(REACH_STEP);
    if next.length() > REACH_MAX {
        next * (REACH_MAX / next.length())
    } else {
        next
    }
}

/// How many control steps the arm's servo runs behind its command (measured: about 1.7).
const SERVO_LAG_STEPS: f32 = 2.0;

/// "Let go when it will get there by itself": a part pushed (or pulled) by a hand that must
/// touch nothing when the part crosses its threshold, because the next subtask checks that
/// the hand holds a block and nothing else.
#[derive(Debug, Clone, Copy)]
pub struct Release {
    /// The watched value's index in `scene_obs` (0 door, 1 drawer, `6 + 6 i` block `i`'s x).
    pub joint: usize,
    /// The joint value to pass (already past the task's threshold by a margin).
    pub goal: f32,
    /// +1 when the value increases toward the goal, -1 when it decreases.
    pub dir: f32,
    /// The part's deceleration when let go (m per control step², from its brake and mass).
    pub decel: f32,
    /// Where the next waypoint goes, from the hand's position when it lets go.
    pub retreat: Vector,
    /// The unit direction, in the world, in which the hand moved the part. While backing off,
    /// the hand keeps moving this way as far as the part coasts: a hand that stops dead in a
    /// drawer's handle is caught up by the coasting drawer front, which then stops against it
    /// with the hand touching it when the next subtask starts.
    pub along: Vector,
    /// Whether the hand sits between two of the part's faces (behind a drawer's handle bar, in
    /// front of its panel), so that it must move on with the part when it lets go.
    pub in_gap: bool,
    /// The check's threshold (a value of the watched joint), for a part that must not cross
    /// it still touched: a pushed block, which the next subtask may need untouched. `None`
    /// for parts that may.
    pub untouched_past: Option<f32>,
}

impl Release {
    /// Whether a part at `q` moving `v` per step (toward the goal when positive) would coast
    /// past the goal.
    pub fn coasts_past(&self, q: f32, v: f32) -> bool {
        let left = (self.goal - q) * self.dir;
        // A hand in the gap drives the part on while the servo lags behind its command, and
        // must be out of the gap before the part crosses its threshold: let go that much
        // earlier (1 000 chains: 16 of 224 places after a carried opening started with the
        // hand or block still on the drawer, released 2 steps before the crossing).
        let driven = if self.in_gap {
            v * SERVO_LAG_STEPS
        } else {
            0.0
        };
        let coast = v * v / (2.0 * self.decel);
        // Driven one more step, the part would cross the threshold touched (at 12-13 mm a
        // step a block coasts 14-17 mm, so a push decided by the goal alone crossed touched
        // when the goal was 14-18 mm off a step before: chains 175 and 500 of CALVIN's list,
        // a `push_into_drawer` next): let go now if it still coasts over the threshold,
        // if not past the goal's margin.
        let crosses_driven = self.untouched_past.is_some_and(|t| {
            let to_threshold = (t - q) * self.dir;
            to_threshold < v && coast >= to_threshold
        });
        v > 0.0 && (coast + driven >= left || crosses_driven)
    }

    /// How far a part let go at `v` per step coasts in the next `steps` steps.
    pub fn coast(&self, v: f32, steps: u32) -> f32 {
        (1..=steps)
            .map(|k| (v - self.decel * k as f32).max(0.0))
            .sum()
    }

    /// The hand's commands, one per step for `steps` steps, to leave a part let go at `v`
    /// per step with the hand at `hand` in its gap: each is where the part will have coasted
    /// `SERVO_LAG_STEPS` steps later, as the servo follows its command that far behind
    /// (so the hand moves with the part instead of stopping against the face coming after
    /// it), raised by an even share of `retreat`.
    pub fn follow(&self, hand: Vector, v: f32, steps: u32) -> Vec<Vector> {
        let lag = SERVO_LAG_STEPS as u32;
        (1..=steps.max(1))
            .map(|k| {
                let share = k as f32 / steps.max(1) as f32;
                hand + self.along * self.coast(v, k + lag) + self.retreat * share
            })
            .collect()
    }
}

/// A plan being made for one subtask: the world as it is when the subtask starts, the desk's
/// geometry, the tuning, and the waypoints so far. Skills (`skills.rs`) add to it.
pub struct Planner<'a> {
    /// The world the plan is made in (read only).
    pub world: &'a World,
    /// The desk's geometry.
    pub desk: &'a DeskGeometry,
    /// The expert's tuning.
    pub tuning: &'a ExpertTuning,
    /// The waypoints so far.
    pub waypoints: Vec<Waypoint>,
    /// The commanded TCP pose when the plan starts.
    from: (Vector, Rotation),
    /// The gripper command when the plan starts.
    start_gripper: f32,
}

impl<'a> Planner<'a> {
    /// An empty plan starting from the commanded pose `from` and gripper command `gripper`.
    pub fn new(
        world: &'a World,
        desk: &'a DeskGeometry,
        tuning: &'a ExpertTuning,
        from: (Vector, Rotation),
        gripper: f32,
    ) -> Planner<'a> {
        Planner {
            world,
            desk,
            tuning,
            waypoints: Vec::new(),
            from,
            start_gripper: gripper,
        }
    }

    /// Where the hand is at the end of the plan so far.
    pub fn end_pose(&self) -> (Vector, Rotation) {
        self.waypoints
            .last()
            .map(|w| (w.position, w.rotation))
            .unwrap_or(self.from)
    }

    /// The gripper command at the end of the plan so far.
    pub fn end_gripper(&self) -> f32 {
        self.waypoints
            .last()
            .map(|w| w.gripper)
            .unwrap_or(self.start_gripper)
    }

    /// Control steps to move from the plan's end to `p`, `r` at the tuned speeds.
    pub fn steps_to(&self, p: Vector, r: Rotation) -> u32 {
        let (from_p, from_r) = self.end_pose();
        let dist = (p - from_p).length();
        let turn = from_r.angle_between(r);
        ((dist / self.tuning.speed).max(turn / self.tuning.turn_speed))
            .ceil()
            .max(1.0) as u32
    }

    /// Move to `p` with `r`, then hold `hold` steps.
    pub fn go(&mut self, p: Vector, r: Rotation, gripper: f32, hold: u32) {
        let steps = self.steps_to(p, r);
        self.waypoints.push(Waypoint {
            position: p,
            rotation: r,
            gripper,
            steps,
            hold,
            release: None,
            keep_gap: None,
            reach: false,
        });
    }

    /// Like `go`, at half speed: for the last centimetres before contact.
    pub fn go_slow(&mut self, p: Vector, r: Rotation, gripper: f32, hold: u32) {
        self.go(p, r, gripper, hold);
        if let Some(w) = self.waypoints.last_mut() {
            w.steps *= 2;
        }
    }

    /// Makes the last waypoint end early by `release`.
    pub fn release_last(&mut self, release: Release) {
        if let Some(w) = self.waypoints.last_mut() {
            w.release = Some(release);
        }
    }

    /// Makes the last waypoint keep the carried block `gap` above another.
    pub fn keep_gap_last(&mut self, keep: KeepGap) {
        if let Some(w) = self.waypoints.last_mut() {
            w.keep_gap = Some(keep);
        }
    }

    /// Makes the last waypoint close the hand's horizontal error by feedback (`Reach`).
    pub fn reach_last(&mut self) {
        if let Some(w) = self.waypoints.last_mut() {
            w.reach = true;
        }
    }

    /// Sets the gripper where the hand is, then holds `hold` steps.
    pub fn set_gripper(&mut self, gripper: f32, hold: u32) {
        let (p, r) = self.end_pose();
        self.waypoints.push(Waypoint {
            position: p,
            rotation: r,
            gripper,
            steps: 1,
            hold,
            release: None,
            keep_gap: None,
            reach: false,
        });
    }

    /// Up to travel height, across (in front of the cabinet), and down to above `p`.
    pub fn approach(&mut self, p: Vector, r: Rotation, gripper: f32) {
        let (cur, keep) = self.end_pose();
        let z = self.tuning.travel_z.max(p.z);
        if cur.z < z - 0.01 {
            // Rise with the hand as it is: closing open fingers that are still around a block
            // just stacked or placed would pick it up again (11 of 11 failed unstacks in 1000
            // chains started from a stack whose top block the door push had carried off).
            let grip = self.end_gripper();
            self.go(Vector::new(cur.x, cur.y, z), keep, grip, 0);
        }
        // Cross in front of the cabinet, not over it: the door's top edge is higher than the
        // fingers at travel height.
        let lane = self.desk.lane_y;
        let (cur, _) = self.end_pose();
        if (cur.x - p.x).abs() > 0.05 && (cur.y > lane || p.y > lane) {
            if cur.y > lane {
                self.go(Vector::new(cur.x, lane, z), r, gripper, 0);
            }
            self.go(Vector::new(p.x, lane.min(p.y), z), r, gripper, 0);
        }
        self.go(Vector::new(p.x, p.y, z), r, gripper, 6);
        self.go(p, r, gripper, 3);
    }
}
