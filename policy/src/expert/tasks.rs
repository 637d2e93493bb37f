//! Each task's plan, composed of skills.

use playtable_sim::tasks::{Check, LightName, Part};

use super::plan::Planner;

impl Planner<'_> {
    /// Plans the subtask `check` from the world as it is.
    pub fn task(&mut self, check: &Check) {
        let world = self.world;
        let yaw0 = Planner::tcp_yaw(world);
        // Unless this task needs the carried block, let go of what the last one left in the
        // hand and back off first.
        let keeps_block = matches!(
            check,
            Check::Place { .. } | Check::Stack { .. } | Check::MovePart { .. }
        );
        self.let_go(keeps_block);
        match check {
            Check::Lift { block, .. } => {
                let Some(i) = self.block_index(block) else {
                    return;
                };
                self.uncover(i);
                let yaw = self.grasp_yaw(i, yaw0);
                if !self.slide_clear_of_pad(i, yaw) {
                    self.lift(i, yaw);
                }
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
                // The block under it: the nearest other one in the desk plane.
                let c = world.block_pose(i).translation;
                let j = (0..world.num_blocks()).filter(|&j| j != i).min_by(|a, b| {
                    let d = |k: usize| {
                        let p = world.block_pose(k).translation;
                        (p.x - c.x).powi(2) + (p.y - c.y).powi(2)
                    };
                    d(*a).total_cmp(&d(*b))
                });
                match j {
                    Some(j) => self.unstack(i, j, yaw0),
                    None => {
                        let yaw = self.grasp_yaw(i, yaw0);
                        self.lift(i, yaw);
                    }
                }
            }
            Check::Rotate { block, degrees, .. } => {
                let Some(i) = self.block_index(block) else {
                    return;
                };
                let turn = degrees.signum() * self.tuning.rotate_turn;
                // Of the two equivalent grasps, take the one whose end yaw stays nearest the
                // neutral wrist.
                let yaw = self.grasp_yaw(i, yaw0 - turn / 2.0);
                self.rotate(i, yaw, turn);
            }
            Check::Push { block, dx } => {
                let Some(i) = self.block_index(block) else {
                    return;
                };
                self.push(i, *dx);
            }
            Check::PushIntoDrawer => {
                // The block on the desk top is the one not in a compartment or the drawer.
                let i = (0..world.num_blocks())
                    .find(|&i| {
                        self.desk
                            .on_desk_top(world.block_pose(i).translation.to_array())
                    })
                    .unwrap_or(0);
                let yaw = self.grasp_yaw(i, yaw0);
                if !self.slide_clear_of_pad(i, yaw) {
                    self.push_into_drawer(i, yaw);
                }
            }
            Check::Place { surface } => {
                let dest = if surface == "drawer_link" {
                    self.drawer_spot()
                } else {
                    self.cabinet_spot()
                };
                self.place_at(dest);
            }
            Check::Stack { .. } => {
                let held = self.held_block();
                // The other block on the desk top (the frontmost one).
                let target = (0..world.num_blocks())
                    .filter(|&i| Some(i) != held)
                    .filter(|&i| {
                        self.desk
                            .on_desk_top(world.block_pose(i).translation.to_array())
                    })
                    .min_by(|a, b| {
                        world
                            .block_pose(*a)
                            .translation
                            .y
                            .total_cmp(&world.block_pose(*b).translation.y)
                    });
                let Some(j) = target else { return };
                self.stack_on(j, yaw0);
            }
            Check::MovePart {
                part: Part::Drawer,
                delta,
            } => self.move_drawer(*delta),
            Check::MovePart {
                part: Part::Door,
                delta,
            } => self.move_door(*delta),
            Check::Toggle {
                light: LightName::Led,
                ..
            } => self.press_button(yaw0),
            Check::Toggle {
                light: LightName::Bulb,
                to,
                ..
            } => self.flip_switch(*to),
        }
    }
}
