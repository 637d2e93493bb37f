//! `scripted`: a privileged expert that reads the simulator and solves each task through the
//! public action interface only (absolute Cartesian targets and the gripper; no teleporting, no
//! joint writes).
//!
//! It is a planner: when a subtask starts, the task's plan (`tasks.rs`) is composed of named
//! skills (`skills.rs`, `place.rs`, `push.rs`: grasp, lift, rotate, push, place, stack, move
//! a part, press, flip) written in motion primitives (`plan.rs`), around the desk's geometry
//! ([`DeskGeometry`]) and with the numbers of [`ExpertTuning`]. [`Scripted`] then follows the
//! plan's waypoints one control step at a time, and plans again when a plan ran out without
//! the subtask done.

mod desk;
mod place;
mod plan;
mod push;
mod skills;
mod tasks;
#[cfg(test)]
mod tests;
mod tuning;

pub use desk::DeskGeometry;
pub use tuning::ExpertTuning;

use playtable_sim::math::quat_from_euler;
use playtable_sim::tasks::Check;
use playtable_sim::{Action, Orientation, TaskTable};
use rapier3d::math::{Rotation, Vector};

use crate::{Observation, Policy};
use plan::{reach_correction, Planner, Waypoint, OPEN};

/// The scripted expert.
pub struct Scripted {
    tuning: ExpertTuning,
    table: &'static TaskTable,
    plan: Vec<Waypoint>,
    index: usize,
    step_in_waypoint: u32,
    from: (Vector, Rotation),
    planned: bool,
    /// Plans made again this subtask because the last one ran out without success.
    replans: u32,
    /// `scene_obs` at the last step, for the speeds of parts and blocks a release watches.
    last_scene: Vec<f32>,
    /// The last commanded TCP pose.
    last_cmd: (Vector, Rotation),
    /// The gripper command when the plan was made.
    last_gripper: f32,
    /// Control steps waited this subtask for the door to come to rest.
    settled: u32,
    /// What the plan's positions are moved by from here on, by waypoints that keep a gap
    /// (`Waypoint::keep_gap`); zero in a new plan.
    trim: Vector,
    /// Whether a waypoint of this plan has started keeping a gap.
    keeping_gap: bool,
    /// What the plan's positions are moved by to correct the hand's reach
    /// (`Waypoint::reach`); zero in a new plan and after the waypoint that undoes it.
    reach_trim: Vector,
    /// The TCP at the last step.
    last_tcp: Vector,
}

impl Default for Scripted {
    fn default() -> Self {
        Scripted::new()
    }
}

/// A downward gripper with the given yaw, leaning `tilt` rad forward (toward +y).
fn down(yaw: f32, tilt: f32) -> Rotation {
    Rotation::from_rotation_x(tilt) * quat_from_euler([std::f32::consts::PI, 0.0, yaw])
}

/// `angle` shifted by whole periods to within half a period of `reference`.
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
    /// An expert for the bundled task table, with the default tuning.
    pub fn new() -> Scripted {
        Scripted::with_tuning(ExpertTuning::default())
    }

    /// An expert for the bundled task table, with `tuning`.
    pub fn with_tuning(tuning: ExpertTuning) -> Scripted {
        Scripted {
            tuning,
            table: TaskTable::bundled(),
            plan: Vec::new(),
            index: 0,
            step_in_waypoint: 0,
            from: (Vector::ZERO, Rotation::IDENTITY),
            planned: false,
            last_gripper: OPEN,
            replans: 0,
            last_scene: Vec::new(),
            last_cmd: (Vector::ZERO, Rotation::IDENTITY),
            settled: 0,
            trim: Vector::ZERO,
            keeping_gap: false,
            reach_trim: Vector::ZERO,
            last_tcp: Vector::ZERO,
        }
    }

    /// The pose and gripper the plan ends with (or starts from, when empty).
    fn plan_end(&self) -> (Vector, Rotation, f32) {
        let (p, r) = self
            .plan
            .last()
            .map(|w| (w.position, w.rotation))
            .unwrap_or(self.from);
        let g = self
            .plan
            .last()
            .map(|w| w.gripper)
            .unwrap_or(self.last_gripper);
        (p, r, g)
    }
}

impl Scripted {
    /// Whether the subtask lifts a block from the cabinet while the door still moves faster
    /// than `settle_speed` (its step since the last observation; more than 3 cm is a reset,
    /// not a step).
    fn door_settling(&self, obs: &Observation<'_>, instruction: &str) -> bool {
        let lifts_from_cabinet = self.table.by_instruction(instruction).is_some_and(
            |t| matches!(&t.check, Check::Lift { surface, .. } if surface == "plank_link"),
        );
        let moved = match (obs.scene_obs.first(), self.last_scene.first()) {
            (Some(q), Some(l)) => (q - l).abs(),
            _ => 0.0,
        };
        lifts_from_cabinet && moved > self.tuning.settle_speed && moved < 0.03
    }
}

impl Policy for Scripted {
    fn reset(&mut self) {
        self.plan.clear();
        self.index = 0;
        self.step_in_waypoint = 0;
        self.planned = false;
        self.replans = 0;
        self.settled = 0;
    }

    fn step(&mut self, obs: &Observation<'_>, instruction: &str) -> Action {
        let world = obs.world;
        // Still asked to act after the whole plan: it did not work; look again and replan from
        // where things are now.
        if self.planned && self.index >= self.plan.len() && self.replans < self.tuning.max_replans {
            self.replans += 1;
            self.planned = false;
            self.plan.clear();
            self.index = 0;
            self.step_in_waypoint = 0;
        }
        if !self.planned
            && self.settled < self.tuning.max_settle_steps
            && self.door_settling(obs, instruction)
        {
            // Plan on where the door comes to rest: hold the last command meanwhile.
            self.settled += 1;
            self.last_scene.clear();
            self.last_scene.extend_from_slice(obs.scene_obs);
            let r = quat_from_euler(world.robot.target_euler);
            return abs(world.robot.target_position, r, world.robot.gripper_action);
        }
        if !self.planned {
            self.planned = true;
            self.trim = Vector::ZERO;
            self.keeping_gap = false;
            self.reach_trim = Vector::ZERO;
            self.from = (
                world.robot.target_position,
                quat_from_euler(world.robot.target_euler),
            );
            self.last_gripper = world.robot.gripper_action;
            // A desk the expert cannot measure gets no plan: the subtask fails.
            let desk = DeskGeometry::of(world);
            if let (Some(task), Some(desk)) = (self.table.by_instruction(instruction), desk) {
                let mut planner =
                    Planner::new(world, &desk, &self.tuning, self.from, self.last_gripper);
                planner.task(&task.check);
                self.plan = planner.waypoints;
            }
        }
        let speed_of = |k: usize, last: &[f32]| match (obs.scene_obs.get(k), last.get(k)) {
            (Some(q), Some(l)) => (*q, q - l),
            (Some(q), None) => (*q, 0.0),
            _ => (0.0, 0.0),
        };
        let release = self.plan.get(self.index).and_then(|w| w.release);
        let watched = release.map(|rel| speed_of(rel.joint, &self.last_scene));
        self.last_scene.clear();
        self.last_scene.extend_from_slice(obs.scene_obs);
        if let (Some(rel), Some((q, v))) = (release, watched) {
            if self.step_in_waypoint > 0 && rel.coasts_past(q, v * rel.dir) {
                // Back off from where the hand is now (the command runs ahead of it).
                let tcp = Vector::from_slice(&obs.robot_obs[0..3]);
                let r = self.last_cmd.1;
                let w = &mut self.plan[self.index];
                w.position = tcp;
                w.rotation = r;
                self.index += 1;
                self.step_in_waypoint = 0;
                let speed = self.tuning.speed;
                let steps = ((rel.retreat.length() / speed).ceil() as u32).max(1);
                if let Some(next) = self.plan.get(self.index).copied() {
                    if rel.in_gap {
                        // Between two of the part's faces, the hand goes out with the coasting
                        // part one step at a time: the face behind it catches a hand that
                        // backs off along a straight line (8 of 1000 chains' places after a
                        // carried drawer opening started with the hand on the drawer).
                        let path = rel.follow(tcp, v * rel.dir, steps);
                        let last = path.len() - 1;
                        let path = path.into_iter().enumerate().map(|(k, p)| Waypoint {
                            position: p,
                            rotation: r,
                            steps: 1,
                            hold: if k == last { next.hold } else { 0 },
                            release: None,
                            ..next
                        });
                        self.plan.splice(self.index..=self.index, path);
                    } else {
                        let w = &mut self.plan[self.index];
                        w.position = tcp + rel.along * rel.coast(v * rel.dir, steps) + rel.retreat;
                        w.rotation = r;
                        w.steps = steps;
                    }
                }
            }
        }
        let Some(w) = self.plan.get(self.index).copied() else {
            let (p, r, g) = self.plan_end();
            return abs(p, r, g);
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
        let planned = from_p + (w.position - from_p) * t;
        let tcp = Vector::from_slice(&obs.robot_obs[0..3]);
        if let Some(keep) = w.keep_gap {
            if !self.keeping_gap {
                // A block pressed on another holds the hand above its command (by 1-3 mm):
                // start from where the hand is, or the first steps only unload the press.
                self.keeping_gap = true;
                self.trim.z = tcp.z - planned.z;
            }
            self.trim.z += keep.correction(world);
        }
        // A reach correction is made on `reach` waypoints, kept while the hand stays where it
        // was made and undone along the next waypoint that moves the hand.
        let moves = w.position != from_p;
        if w.reach {
            let travel = w.position - from_p;
            let along = Vector::new(travel.x, travel.y, 0.0).normalize_or_zero();
            self.reach_trim = reach_correction(self.reach_trim, planned, tcp, self.last_tcp, along);
        }
        self.last_tcp = tcp;
        let reach = if w.reach || !moves {
            self.reach_trim
        } else {
            self.reach_trim * (1.0 - t)
        };
        let p = planned + self.trim + reach;
        let r = from_r.slerp(w.rotation, t);
        if self.step_in_waypoint >= w.steps + w.hold {
            self.index += 1;
            self.step_in_waypoint = 0;
            if !w.reach && moves {
                self.reach_trim = Vector::ZERO;
            }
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
