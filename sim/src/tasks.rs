//! CALVIN's 34 task checks (spec 5.2): each compares a start snapshot with the current one.
//! The table of tasks (names, categories, instructions, thresholds) is data:
//! `scenes/tasks.toml`.

use serde::{Deserialize, Serialize};

use crate::contacts::{BodyRef, ContactSet};
use crate::math::euler_from_quat;
use crate::world::{BlockSnapshot, Snapshot};
use rapier3d::math::Rotation;

/// Which desk part a door task moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Part {
    /// The sliding door (scene_obs[0]).
    Door,
    /// The drawer (scene_obs[1]).
    Drawer,
}

/// Which light a toggle task switches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LightName {
    /// The LED (button).
    Led,
    /// The bulb (switch).
    Bulb,
}

/// A task's success test and its thresholds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Check {
    /// Rotate a block about z by more than `degrees` (sign gives the direction).
    Rotate {
        /// Block name.
        block: String,
        /// +60 (left, counter-clockwise) or -60 (right).
        degrees: f32,
        /// Largest x and y rotation allowed (degrees).
        tolerance: f32,
        /// Largest displacement allowed (m).
        max_move: f32,
    },
    /// Push a block along x by more than `dx`, keeping its support.
    Push {
        /// Block name.
        block: String,
        /// +0.1 (right) or -0.1 (left).
        dx: f32,
    },
    /// Move the door or the drawer by more than `delta` (sign gives the direction).
    MovePart {
        /// Which part.
        part: Part,
        /// Threshold (m).
        delta: f32,
    },
    /// Lift a block that started on `surface` by more than `dz`, held in the air.
    Lift {
        /// Block name.
        block: String,
        /// Threshold (m).
        dz: f32,
        /// Desk link the block must start on.
        surface: String,
    },
    /// Let go of the held block on `surface`.
    Place {
        /// Desk link it must end on.
        surface: String,
    },
    /// Put a block on another one.
    Stack {
        /// Largest velocity component at the end.
        max_speed: f32,
    },
    /// Take a stacked block off.
    Unstack {
        /// Largest velocity component of the stacked block at the start.
        max_speed: f32,
    },
    /// Push a block from the desk top into the drawer without holding it.
    PushIntoDrawer,
    /// A light goes from `from` to `to`.
    Toggle {
        /// Which light.
        light: LightName,
        /// State at the start.
        from: bool,
        /// State at the end.
        to: bool,
    },
}

/// One task of the table.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Task {
    /// CALVIN's task name.
    pub name: String,
    /// Spec 6.1 category (tasks of one chain have distinct categories).
    pub category: u32,
    /// The success test.
    pub check: Check,
    /// CALVIN's eval instruction.
    pub instruction: String,
    /// Other phrasings.
    #[serde(default)]
    pub variants: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TaskFile {
    task: Vec<Task>,
}

/// The task table.
#[derive(Debug, Clone)]
pub struct TaskTable {
    /// Tasks in CALVIN's order.
    pub tasks: Vec<Task>,
}

/// The bundled task table text.
pub const BUNDLED_TASKS: &str = include_str!("../../scenes/tasks.toml");

impl TaskTable {
    /// The bundled table, parsed once per process.
    pub fn bundled() -> &'static TaskTable {
        static TABLE: std::sync::OnceLock<TaskTable> = std::sync::OnceLock::new();
        TABLE.get_or_init(|| {
            TaskTable::parse(BUNDLED_TASKS).expect("the bundled task table parses (tested)")
        })
    }

    /// Parses a table.
    pub fn parse(text: &str) -> Result<TaskTable, String> {
        let f: TaskFile = toml::from_str(text).map_err(|e| e.to_string())?;
        Ok(TaskTable { tasks: f.task })
    }

    /// A task by name.
    pub fn get(&self, name: &str) -> Option<&Task> {
        self.tasks.iter().find(|t| t.name == name)
    }

    /// The task whose eval instruction or variant is `text`.
    pub fn by_instruction(&self, text: &str) -> Option<&Task> {
        self.tasks
            .iter()
            .find(|t| t.instruction == text || t.variants.iter().any(|v| v == text))
    }
}

/// A task's verdict between two states.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    /// The task counts as done.
    Done,
    /// It does not: the first condition of the check that failed, e.g. `dz 0.021 < 0.05`.
    NotDone(String),
}

impl Verdict {
    /// Whether the task counts as done.
    pub fn is_done(&self) -> bool {
        matches!(self, Verdict::Done)
    }
}

/// A task that cannot be judged in a scene: a configuration error, not "not done".
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TaskError {
    /// The check names a block the scene does not have.
    #[error("the task names block `{0}`, which this scene does not have")]
    UnknownBlock(String),
}

fn block<'a>(s: &'a Snapshot, name: &str) -> Result<(usize, &'a BlockSnapshot), String> {
    // `Check::evaluate` made sure the block exists.
    s.blocks
        .iter()
        .enumerate()
        .find(|(_, b)| b.name == name)
        .ok_or_else(|| format!("no block named `{name}` in this scene"))
}

fn non_robot(c: &ContactSet) -> ContactSet {
    c.iter()
        .filter(|c| c.body != BodyRef::Robot)
        .cloned()
        .collect()
}

fn touches_non_robot(c: &ContactSet) -> bool {
    c.iter().any(|c| c.body != BodyRef::Robot)
}

fn touches_robot(c: &ContactSet) -> bool {
    c.iter().any(|c| c.body == BodyRef::Robot)
}

fn touches_desk_link(c: &ContactSet, link: &str) -> bool {
    c.iter().any(|c| c.body == BodyRef::Desk && c.link == link)
}

fn n_bodies(c: &ContactSet) -> usize {
    crate::contacts::bodies(c).len()
}

fn touches_block(c: &ContactSet) -> bool {
    c.iter().any(|c| matches!(c.body, BodyRef::Block(_)))
}

fn only_blocks(c: &ContactSet) -> bool {
    !c.is_empty() && c.iter().all(|c| matches!(c.body, BodyRef::Block(_)))
}

fn slow(b: &BlockSnapshot, max: f32) -> bool {
    b.linvel.iter().chain(&b.angvel).all(|v| v.abs() < max)
}

fn names(c: &ContactSet) -> String {
    if c.is_empty() {
        return "nothing".into();
    }
    c.iter()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// How a check reports a failure: with its reason, or (to judge many tasks a step) with an
/// empty one, never formatted. Formatting the reasons was three quarters of judging all 34
/// tasks, most of which are not done at any step.
#[derive(Clone, Copy)]
struct Reasons(bool);

impl Reasons {
    fn ensure(self, ok: bool, reason: impl FnOnce() -> String) -> Result<(), String> {
        match (ok, self.0) {
            (true, _) => Ok(()),
            (false, true) => Err(reason()),
            (false, false) => Err(String::new()),
        }
    }

    fn fail(self, reason: impl FnOnce() -> String) -> Result<(), String> {
        self.ensure(false, reason)
    }
}

impl Check {
    /// Whether the task counts as done between `start` and `end` and, when not, why not; an
    /// error when the check cannot be judged in this scene.
    pub fn evaluate(&self, start: &Snapshot, end: &Snapshot) -> Result<Verdict, TaskError> {
        self.judgeable(start, end)?;
        Ok(match self.judge(start, end, Reasons(true)) {
            Ok(()) => Verdict::Done,
            Err(why) => Verdict::NotDone(why),
        })
    }

    /// Whether the task counts as done between `start` and `end`: [`Check::evaluate`]'s
    /// verdict without its reason, for callers that judge many tasks a step.
    pub fn is_done(&self, start: &Snapshot, end: &Snapshot) -> Result<bool, TaskError> {
        self.judgeable(start, end)?;
        Ok(self.judge(start, end, Reasons(false)).is_ok())
    }

    /// An error when the check names a block that one of the snapshots does not have.
    fn judgeable(&self, start: &Snapshot, end: &Snapshot) -> Result<(), TaskError> {
        if let Some(name) = self.block() {
            let has = |s: &Snapshot| s.blocks.iter().any(|b| b.name == name);
            if !has(start) || !has(end) {
                return Err(TaskError::UnknownBlock(name.to_string()));
            }
        }
        Ok(())
    }

    /// The block the check is about, for the checks about one block.
    pub fn block(&self) -> Option<&str> {
        match self {
            Check::Rotate { block, .. } | Check::Push { block, .. } | Check::Lift { block, .. } => {
                Some(block)
            }
            _ => None,
        }
    }

    fn judge(&self, start: &Snapshot, end: &Snapshot, r: Reasons) -> Result<(), String> {
        match self {
            Check::Rotate {
                block: name,
                degrees,
                tolerance,
                max_move,
            } => {
                let (_, s) = block(start, name)?;
                let (_, e) = block(end, name)?;
                let moved = (0..3)
                    .map(|k| (e.position[k] - s.position[k]).powi(2))
                    .sum::<f32>()
                    .sqrt();
                r.ensure(moved <= *max_move, || {
                    format!("moved {moved:.3} m > {max_move}")
                })?;
                r.ensure(touches_non_robot(&e.contacts), || {
                    "not resting on anything at the end".into()
                })?;
                let qs = Rotation::from_array(s.quaternion);
                let qe = Rotation::from_array(e.quaternion);
                let turn = euler_from_quat(qe * qs.inverse()).map(f32::to_degrees);
                r.ensure(
                    turn[0].abs() < *tolerance && turn[1].abs() < *tolerance,
                    || {
                        format!(
                            "tilted x {:.1}°, y {:.1}° (limit {tolerance}°)",
                            turn[0], turn[1]
                        )
                    },
                )?;
                if *degrees > 0.0 {
                    r.ensure(turn[2] > *degrees && turn[2] < 180.0, || {
                        format!("z rotation {:.1}° not in ({degrees}, 180)", turn[2])
                    })
                } else {
                    r.ensure(turn[2] < *degrees && turn[2] > -180.0, || {
                        format!("z rotation {:.1}° not in (-180, {degrees})", turn[2])
                    })
                }
            }
            Check::Push { block: name, dx } => {
                let (_, s) = block(start, name)?;
                let (_, e) = block(end, name)?;
                r.ensure(touches_non_robot(&s.contacts), || {
                    "not resting on anything at the start".into()
                })?;
                r.ensure(touches_non_robot(&e.contacts), || {
                    "not resting on anything at the end".into()
                })?;
                // Every support at the start is one at the end (the robot is no support).
                let kept = s
                    .contacts
                    .iter()
                    .filter(|c| c.body != BodyRef::Robot)
                    .all(|c| e.contacts.contains(c));
                r.ensure(kept, || {
                    format!(
                        "left its support: started on {}, ends on {}",
                        names(&non_robot(&s.contacts)),
                        names(&non_robot(&e.contacts))
                    )
                })?;
                let d = e.position[0] - s.position[0];
                if *dx > 0.0 {
                    r.ensure(d > *dx, || format!("dx {d:.3} < {dx}"))
                } else {
                    r.ensure(d < *dx, || format!("dx {d:.3} > {dx}"))
                }
            }
            Check::MovePart { part, delta } => {
                let k = match part {
                    Part::Door => 0,
                    Part::Drawer => 1,
                };
                let d = end.joints[k] - start.joints[k];
                if *delta > 0.0 {
                    r.ensure(d > *delta, || format!("moved {d:.3} < {delta}"))
                } else {
                    r.ensure(d < *delta, || format!("moved {d:.3} > {delta}"))
                }
            }
            Check::Lift {
                block: name,
                dz,
                surface,
            } => {
                let (_, s) = block(start, name)?;
                let (_, e) = block(end, name)?;
                r.ensure(touches_desk_link(&s.contacts, surface), || {
                    format!(
                        "did not start on desk/{surface} (started on {})",
                        names(&non_robot(&s.contacts))
                    )
                })?;
                let d = e.position[2] - s.position[2];
                r.ensure(d > *dz, || format!("dz {d:.3} < {dz}"))?;
                r.ensure(touches_robot(&e.contacts), || {
                    "the robot does not hold it".into()
                })?;
                r.ensure(n_bodies(&e.contacts) == 1, || {
                    format!("not in the air: touches {}", names(&e.contacts))
                })
            }
            Check::Place { surface } => {
                let held: Vec<usize> = crate::contacts::bodies(&start.robot_contacts)
                    .into_iter()
                    .filter_map(|b| {
                        if let BodyRef::Block(i) = b {
                            Some(*i)
                        } else {
                            None
                        }
                    })
                    .collect();
                r.ensure(
                    n_bodies(&start.robot_contacts) == 1 && held.len() == 1,
                    || {
                        format!(
                            "the robot must hold exactly one block at the start (touches {})",
                            names(&start.robot_contacts)
                        )
                    },
                )?;
                let i = held[0];
                let s = &start.blocks[i];
                r.ensure(n_bodies(&s.contacts) == 1, || {
                    format!(
                        "{} is not held in the air at the start (touches {})",
                        s.name,
                        names(&s.contacts)
                    )
                })?;
                let e = &end.blocks[i];
                r.ensure(!touches_robot(&e.contacts), || {
                    format!("the robot still touches {}", e.name)
                })?;
                r.ensure(touches_desk_link(&e.contacts, surface), || {
                    format!(
                        "{} is not on desk/{surface} (touches {})",
                        e.name,
                        names(&e.contacts)
                    )
                })
            }
            Check::Stack { max_speed } => {
                let mut why = Vec::new();
                for (s, e) in start.blocks.iter().zip(&end.blocks) {
                    let outcome = r
                        .ensure(!touches_block(&s.contacts), || {
                            "touched a block at the start".into()
                        })
                        .and_then(|_| {
                            r.ensure(only_blocks(&e.contacts), || {
                                format!("ends on {}", names(&e.contacts))
                            })
                        })
                        .and_then(|_| r.ensure(slow(e, *max_speed), || "still moving".into()));
                    match outcome {
                        Ok(()) => return Ok(()),
                        Err(w) if r.0 => why.push(format!("{}: {w}", s.name)),
                        Err(_) => {}
                    }
                }
                r.fail(|| format!("no block stacked ({})", why.join("; ")))
            }
            Check::Unstack { max_speed } => {
                let mut why = Vec::new();
                for (s, e) in start.blocks.iter().zip(&end.blocks) {
                    let outcome = r
                        .ensure(only_blocks(&s.contacts) && slow(s, *max_speed), || {
                            "was not resting on blocks only at the start".into()
                        })
                        .and_then(|_| {
                            r.ensure(!touches_block(&e.contacts), || {
                                format!("still touches {}", names(&e.contacts))
                            })
                        });
                    match outcome {
                        Ok(()) => return Ok(()),
                        Err(w) if r.0 => why.push(format!("{}: {w}", s.name)),
                        Err(_) => {}
                    }
                }
                r.fail(|| format!("no block unstacked ({})", why.join("; ")))
            }
            Check::PushIntoDrawer => {
                let mut why = Vec::new();
                for (s, e) in start.blocks.iter().zip(&end.blocks) {
                    let only_desk_top =
                        s.contacts.len() == 1 && touches_desk_link(&s.contacts, "base_link");
                    let outcome = r
                        .ensure(
                            !touches_robot(&s.contacts) && !touches_robot(&e.contacts),
                            || "touched by the robot".into(),
                        )
                        .and_then(|_| {
                            r.ensure(only_desk_top, || {
                                format!("started on {}", names(&s.contacts))
                            })
                        })
                        .and_then(|_| {
                            r.ensure(touches_desk_link(&e.contacts, "drawer_link"), || {
                                format!("ends on {}", names(&e.contacts))
                            })
                        });
                    match outcome {
                        Ok(()) => return Ok(()),
                        Err(w) if r.0 => why.push(format!("{}: {w}", s.name)),
                        Err(_) => {}
                    }
                }
                r.fail(|| format!("no block pushed into the drawer ({})", why.join("; ")))
            }
            Check::Toggle { light, from, to } => {
                let get = |s: &Snapshot| match light {
                    LightName::Led => s.lights.led,
                    LightName::Bulb => s.lights.bulb,
                };
                r.ensure(get(start) == *from, || {
                    format!(
                        "light was {} at the start",
                        if get(start) { "on" } else { "off" }
                    )
                })?;
                r.ensure(get(end) == *to, || {
                    format!("light is {}", if get(end) { "on" } else { "off" })
                })
            }
        }
    }
}
