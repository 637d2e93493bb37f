//! Resets: from CALVIN's state vectors, or to a seeded random layout.

use super::*;

/// How far past its limits an arm joint of a reset vector may be (rad).
pub const RESET_JOINT_MARGIN: f32 = 0.05;
/// How far outside its range a desk part of a reset vector may be (m).
pub const RESET_PART_MARGIN: f32 = 0.01;
/// The largest magnitude of any number of a reset vector.
pub const RESET_MAGNITUDE: f32 = 100.0;

fn check_vector(what: &'static str, v: &[f32], len: usize) -> Result<()> {
    if v.len() != len {
        return Err(SimError::InvalidState {
            what,
            message: format!("expected {len} numbers, got {}", v.len()),
        });
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(SimError::InvalidState {
            what,
            message: format!("element {i} is not a finite number"),
        });
    }
    Ok(())
}

impl World {
    /// Resets from CALVIN state vectors as its eval does (spec 6.5): arm joints and finger
    /// width from `robot_obs` (the TCP fields are informational; the gripper command is taken
    /// from index 14), the scene from `scene_obs`, then one physics step.
    pub fn reset_from_obs(&mut self, robot_obs: &[f32], scene_obs: &[f32]) -> Result<()> {
        check_vector("robot_obs", robot_obs, ROBOT_OBS_LEN)?;
        check_vector("scene_obs", scene_obs, scene_obs_len(self.blocks.len()))?;
        self.check_reset_ranges(robot_obs, scene_obs)?;
        let arm: [f32; 7] = robot_obs[7..14].try_into().unwrap_or_default();
        self.robot
            .reset(&mut self.phys, arm, robot_obs[6], robot_obs[14]);
        let m = [
            self.desk.door,
            self.desk.drawer,
            self.desk.button,
            self.desk.switch,
        ];
        let targets: Vec<_> = m
            .iter()
            .copied()
            .zip(scene_obs[0..4].iter().copied())
            .collect();
        joints::set_positions(&mut self.phys, &targets);
        self.lights.bulb = scene_obs[4] > 0.5;
        self.lights.led = scene_obs[5] > 0.5;
        let brange = self.desk.ranges[2];
        // HEAD behaviour: the button's state is synced at reset, so one press is one toggle.
        self.lights.button_was_pressed = scene_obs[2] > 0.5 * (brange[0] + brange[1]);
        let block_poses = self.blocks.iter().enumerate().map(|(i, b)| {
            let s = &scene_obs[6 + 6 * i..12 + 6 * i];
            let pose = Pose::from_parts(
                Vector::new(s[0], s[1], s[2]),
                quat_from_euler([s[3], s[4], s[5]]),
            );
            (b.body, pose)
        });
        let distractor_poses = self.distractor_poses();
        let poses: Vec<_> = block_poses.chain(distractor_poses).collect();
        for (handle, pose) in poses {
            let body = &mut self.phys.bodies[handle];
            body.set_position(pose, true);
            body.set_linvel(Vector::ZERO, true);
            body.set_angvel(Vector::ZERO, true);
        }
        // The motors still hold the last step's servo speeds: set them for the new targets.
        self.robot
            .servo(&mut self.phys, self.scene.physics.timestep);
        self.phys.step();
        Ok(())
    }

    /// Where the scene's distractors stand at every reset (their declared poses, lifted as
    /// their scale needs).
    /// Refuses reset vectors the simulator cannot start from: an arm joint more than
    /// [`RESET_JOINT_MARGIN`] rad past its limits (rapier's joint solver fails far past them), a
    /// desk part more than [`RESET_PART_MARGIN`] m outside its range, any number larger than
    /// [`RESET_MAGNITUDE`] (a place in the room is metres, an angle radians).
    fn check_reset_ranges(&self, robot_obs: &[f32], scene_obs: &[f32]) -> Result<()> {
        let bad = |what: &'static str, message: String| SimError::InvalidState { what, message };
        for (what, v) in [("robot_obs", robot_obs), ("scene_obs", scene_obs)] {
            if let Some(i) = v.iter().position(|x| x.abs() > RESET_MAGNITUDE) {
                return Err(bad(
                    what,
                    format!(
                        "element {i} is {}: numbers must lie within ±{RESET_MAGNITUDE}",
                        v[i]
                    ),
                ));
            }
        }
        let c = &self.scene.robot.control;
        for (k, q) in robot_obs[7..14].iter().enumerate() {
            let (lo, hi) = (c.ik_lower[k], c.ik_upper[k]);
            if *q < lo - RESET_JOINT_MARGIN || *q > hi + RESET_JOINT_MARGIN {
                return Err(bad(
                    "robot_obs",
                    format!(
                        "element {} (joint {}) is {q} rad, outside its limits [{lo}, {hi}]",
                        7 + k,
                        c.arm_joints[k]
                    ),
                ));
            }
        }
        let names = ["door", "drawer", "button", "switch"];
        for (k, x) in scene_obs[0..4].iter().enumerate() {
            let [lo, hi] = self.desk.ranges[k];
            if *x < lo - RESET_PART_MARGIN || *x > hi + RESET_PART_MARGIN {
                return Err(bad(
                    "scene_obs",
                    format!(
                        "element {k} ({}) is {x} m, outside its range [{lo}, {hi}]",
                        names[k]
                    ),
                ));
            }
        }
        Ok(())
    }

    pub(crate) fn distractor_poses(&self) -> Vec<(RigidBodyHandle, Pose)> {
        self.distractors
            .iter()
            .zip(&self.scene.distractors)
            .map(|(b, d)| {
                let p = d.position;
                let at = Vector::new(p[0], p[1], p[2] + b.rest_lift);
                (
                    b.body,
                    Pose::from_parts(at, quat_from_euler([0.0, 0.0, d.yaw])),
                )
            })
            .collect()
    }

    /// How much higher block `i`'s centre rests than the scene's positions assume (non-zero
    /// for a scaled block).
    pub fn block_rest_lift(&self, i: usize) -> f32 {
        self.blocks[i].rest_lift
    }

    /// Resets to the neutral robot, parts at 0, lights off and a seeded random block layout.
    pub fn reset_random(&mut self, seed: u64) -> Result<()> {
        let halves: Vec<[f32; 3]> = self.blocks.iter().map(|b| b.half_extents).collect();
        let obstacles: Vec<(Pose, [f32; 3])> = self
            .distractor_poses()
            .into_iter()
            .zip(&self.distractors)
            .map(|((_, pose), b)| (pose, b.half_extents))
            .collect();
        let mut placements = layout::sample(&self.scene, &halves, &obstacles, seed)?;
        for (p, b) in placements.iter_mut().zip(&self.blocks) {
            p.position[2] += b.rest_lift;
        }
        let mut robot_obs = [0.0; ROBOT_OBS_LEN];
        robot_obs[6] = self.robot.control.gripper_open_width;
        robot_obs[7..14].copy_from_slice(&self.scene.robot.neutral_joints);
        robot_obs[14] = 1.0;
        let mut scene_obs = vec![0.0; scene_obs_len(self.blocks.len())];
        for (i, p) in placements.iter().enumerate() {
            scene_obs[6 + 6 * i..9 + 6 * i].copy_from_slice(&p.position);
            scene_obs[11 + 6 * i] = p.yaw;
        }
        self.reset_from_obs(&robot_obs, &scene_obs)
    }
}
