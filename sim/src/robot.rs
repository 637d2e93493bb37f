//! The robot: CALVIN's controller (spec 2.3-2.6) on a rapier multibody.

use rapier3d::math::{Jacobian, Pose, Rotation, Vector};
use rapier3d::na;
use rapier3d::prelude::*;

use crate::action::{gripper_opens, Action, Orientation};
use crate::error::Result;
use crate::joints;
use crate::math::{euler_from_quat, quat_from_euler};
use crate::scene::RobotControl;
use crate::urdf::LoadedUrdf;

/// The arm, the gripper and the controller state that persists between steps.
pub struct Robot {
    /// Arm joints, base to tip.
    pub arm: [MultibodyJointHandle; 7],
    /// Finger joints (the second is coupled to the first).
    pub fingers: [MultibodyJointHandle; 2],
    /// The rapier body the IK drives: the hand's, which is the last arm link's when the
    /// URDF welds the hand to it (fixed joints are folded, see `urdf`).
    pub hand_body: RigidBodyHandle,
    hand_link_id: usize,
    /// The TCP in `hand_body`'s frame.
    body_from_tcp: Pose,
    /// Controller gains and limits.
    pub control: RobotControl,
    /// The integrated relative-action target: TCP position.
    pub target_position: Vector,
    /// The integrated relative-action target: TCP Euler angles (not wrapped, as in CALVIN).
    pub target_euler: [f32; 3],
    /// The last gripper command (+1 open, -1 close).
    pub gripper_action: f32,
    /// The joint angles the arm's servo is driving toward (the controller's last output).
    arm_target: [f32; 7],
    /// The finger position (m, each finger) the gripper's servo is driving toward, and the
    /// force it may use.
    finger_target: (f32, f32),
    /// The finger position at the last physics step and the move the servo asked for then.
    finger_last: (f32, f32),
    /// The rest pose the IK's null space pulls toward (the scene's neutral joints).
    rest: [f32; 7],
    /// The TCP pose before the last physics step: what CALVIN's `robot_obs` reports.
    observed_tcp: TcpPose,
    ik_scratch: DVector,
    /// The arm joints' limits as the URDF gave them (`None`: unlimited).
    arm_limits: [Option<[f32; 2]>; 7],
    /// Whether an arm joint's limit is left out of a physics step that cannot reach it
    /// (default true). rapier 0.36 builds a limit constraint for every limited joint on every
    /// solver iteration (an LU solve of the mass matrix each), and inside the limits it is
    /// inert: its impulse bounds are [0, 0], and its only other effect, clamping the motor's
    /// target speed to what reaches the limit in one step, does not act either while the
    /// joint is farther from it than that. So leaving it out while the joint is far from it
    /// gives the same states bit for bit, as long as no joint gains more than the margin
    /// below within one physics step (`sim/tests/limits.rs` compares; the 1000 expert chains
    /// are unchanged), and ~5% fewer physics instructions (docs/speed.md).
    pub far_limits_left_out: bool,
}

/// How far (rad) an arm joint is taken to be able to move in one physics step, beyond its
/// speed and the servo's target speed: a margin for what contacts and the motor add within
/// the step. Past `LIMIT_SPEED_MARGIN · dt + LIMIT_MARGIN` from a limit, the limit cannot act.
const LIMIT_SPEED_MARGIN: f32 = 2.0;
/// See [`LIMIT_SPEED_MARGIN`] (rad).
const LIMIT_MARGIN: f32 = 0.01;

/// Whether a joint at `q` moving at `speed`, its motor asking for `target_speed`, may meet a
/// limit in `[lo, hi]` within a physics step of `dt`.
fn limit_in_reach(q: f32, speed: f32, target_speed: f32, [lo, hi]: [f32; 2], dt: f32) -> bool {
    let reach = (speed.abs() + target_speed.abs() + LIMIT_SPEED_MARGIN) * dt + LIMIT_MARGIN;
    q - reach <= lo || q + reach >= hi
}

/// The largest change of any joint in one IK step (rad): BussIK's `MaxAngleDLS`, 45°.
const IK_MAX_STEP: f32 = std::f32::consts::FRAC_PI_4;

/// The hand's Jacobian over the arm's seven joints (linear rows, then angular).
type ArmJacobian = na::SMatrix<f32, 6, 7>;
/// One value per arm joint.
type ArmVector = na::SVector<f32, 7>;

/// A TCP pose in world coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TcpPose {
    /// Position (m).
    pub position: Vector,
    /// Orientation.
    pub rotation: Rotation,
}

impl Robot {
    /// Wires the controller to an inserted robot URDF.
    pub fn new(
        urdf: &LoadedUrdf,
        control: &RobotControl,
        rest: [f32; 7],
        world: &mut PhysicsWorld,
    ) -> Result<Robot> {
        let mut arm = Vec::with_capacity(7);
        for name in &control.arm_joints {
            arm.push(urdf.joint(name)?);
        }
        let arm: [MultibodyJointHandle; 7] = arm
            .try_into()
            .unwrap_or_else(|_| unreachable!("validated: 7 arm joints"));
        let fingers = [
            urdf.joint(&control.finger_joints[0])?,
            urdf.joint(&control.finger_joints[1])?,
        ];
        let (hand_body, _) = urdf.frame(&control.hand_link)?;
        let (tcp_body, body_from_tcp) = urdf.frame(&control.tcp_link)?;
        if tcp_body != hand_body {
            return Err(crate::SimError::Urdf {
                path: urdf.path.clone(),
                message: format!(
                    "tcp link `{}` must be rigidly attached to the hand `{}`",
                    control.tcp_link, control.hand_link
                ),
            });
        }
        let hand_link_id = world
            .multibody_joints
            .rigid_body_link(hand_body)
            .map(|l| l.id)
            .ok_or_else(|| crate::SimError::Urdf {
                path: urdf.path.clone(),
                message: format!(
                    "hand link `{}` is not part of the robot multibody",
                    control.hand_link
                ),
            })?;
        // Mirror the fingers (URDF <mimic> is ignored by rapier): finger 2 follows finger 1.
        let (_, l1) = world
            .multibody_joints
            .get(fingers[0])
            .expect("finger joint");
        let (_, l2) = world
            .multibody_joints
            .get(fingers[1])
            .expect("finger joint");
        {
            let (mb, _) = world
                .multibody_joints
                .get_mut(fingers[0])
                .expect("finger joint");
            mb.add_dof_coupling(MultibodyDofCoupling {
                link1: l1,
                dof1: 0,
                axis1: 0,
                link2: l2,
                dof2: 0,
                axis2: 0,
                coeff: 1.0,
                offset: 0.0,
            });
        }
        let ndofs = world
            .multibody_joints
            .get(arm[0])
            .map(|(mb, _)| mb.ndofs())
            .unwrap_or(0);
        let mut robot = Robot {
            arm,
            fingers,
            hand_body,
            hand_link_id,
            body_from_tcp,
            control: control.clone(),
            target_position: Vector::ZERO,
            target_euler: [0.0; 3],
            gripper_action: 1.0,
            arm_target: rest,
            finger_target: (0.0, 0.0),
            finger_last: (0.0, 0.0),
            rest,
            observed_tcp: TcpPose {
                position: Vector::ZERO,
                rotation: Rotation::IDENTITY,
            },
            ik_scratch: DVector::zeros(ndofs),
            arm_limits: arm.map(|h| {
                let (mb, link) = world.multibody_joints.get(h).expect("arm joint");
                let joint = mb.link(link).expect("arm link").joint();
                let axis = joints::joint_axis(joint);
                let limit = joint.data.limits[axis as usize];
                joint
                    .data
                    .limit_axes
                    .contains(JointAxesMask::from(axis))
                    .then_some([limit.min, limit.max])
            }),
            far_limits_left_out: true,
        };
        // Finger 2 only follows; its own motor stays off.
        for (i, h) in robot.fingers.iter().enumerate() {
            let (data, axis) = joints::data_mut(&mut world.multibody_joints, *h);
            data.set_motor_model(axis, MotorModel::ForceBased);
            if i == 1 {
                data.set_motor_max_force(axis, 0.0);
            }
        }
        robot.apply_gripper(1.0);
        Ok(robot)
    }

    /// Measured arm joint angles.
    pub fn joint_positions(&self, world: &PhysicsWorld) -> [f32; 7] {
        self.arm
            .map(|h| joints::position(&world.multibody_joints, h))
    }

    /// Measured gripper opening width (sum of the two finger joints).
    pub fn gripper_width(&self, world: &PhysicsWorld) -> f32 {
        self.fingers
            .iter()
            .map(|h| joints::position(&world.multibody_joints, *h))
            .sum()
    }

    /// Measured TCP pose.
    pub fn tcp(&self, world: &PhysicsWorld) -> TcpPose {
        let world_from_body = *world.bodies[self.hand_body].position();
        let world_from_tcp = world_from_body * self.body_from_tcp;
        TcpPose {
            position: world_from_tcp.translation,
            rotation: world_from_tcp.rotation,
        }
    }

    /// The TCP pose `robot_obs` reports: where the TCP was before the last physics step, as
    /// CALVIN's observation reads pybullet's cached link state (`getLinkState` without
    /// forward kinematics), which the last `stepSimulation` of a control step leaves one
    /// physics step behind the joints. Measured in CALVIN on the fixture `step_x`: its
    /// reported TCP is the forward kinematics of the joints after the 7th of the 8 physics
    /// steps to 0.00 mm, 0.9-1.7 mm behind where the joints have it at a constant +1 x.
    pub fn observed_tcp(&self) -> TcpPose {
        self.observed_tcp
    }

    /// Moves the observed TCP to one servo period before the end of the control step, when
    /// the last physics step (of `dt` seconds) was longer than that: pybullet's cached pose
    /// is one of its 1/240 s steps old, so with physics steps of 1/120 s it lies halfway
    /// through the last one (interpolated between its start and its end).
    pub fn finish_step(&mut self, world: &PhysicsWorld, dt: f32) {
        let t = 1.0 - self.control.servo_period / dt;
        if t > 0.0 {
            let end = self.tcp(world);
            let start = self.observed_tcp;
            self.observed_tcp = TcpPose {
                position: start.position.lerp(end.position, t),
                rotation: start.rotation.slerp(end.rotation, t),
            };
        }
    }

    /// Teleports the arm and fingers, resets the controller target to the measured TCP.
    pub fn reset(
        &mut self,
        world: &mut PhysicsWorld,
        arm: [f32; 7],
        width: f32,
        gripper_action: f32,
    ) {
        let mut targets: Vec<(MultibodyJointHandle, f32)> =
            self.arm.iter().copied().zip(arm).collect();
        targets.push((self.fingers[0], width / 2.0));
        targets.push((self.fingers[1], width / 2.0));
        joints::set_positions(world, &targets);
        self.set_arm_targets(arm);
        self.apply_gripper(gripper_action);
        self.finger_last = (width / 2.0, 0.0);
        let tcp = self.tcp(world);
        self.observed_tcp = tcp;
        self.target_position = tcp.position;
        self.target_euler = euler_from_quat(tcp.rotation);
    }

    /// Turns one action into motor targets (IK for the Cartesian forms).
    pub fn apply(&mut self, world: &mut PhysicsWorld, action: &Action) {
        match *action {
            Action::CartesianRel(a) => {
                let c = &self.control;
                self.target_position += Vector::new(a[0], a[1], a[2]) * c.max_rel_pos;
                for k in 0..3 {
                    self.target_euler[k] += a[3 + k] * c.max_rel_orn;
                }
                let q = self.solve_ik(
                    world,
                    self.target_position,
                    quat_from_euler(self.target_euler),
                );
                self.set_arm_targets(q);
            }
            Action::CartesianAbs {
                position,
                orientation,
                ..
            } => {
                let rot = match orientation {
                    Orientation::Euler(e) => quat_from_euler(e),
                    Orientation::Quaternion([x, y, z, w]) => {
                        Rotation::from_xyzw(x, y, z, w).normalize()
                    }
                };
                self.target_position = Vector::from(position);
                self.target_euler = euler_from_quat(rot);
                let q = self.solve_ik(world, self.target_position, rot);
                self.set_arm_targets(q);
            }
            Action::JointRel(a) => {
                let mut q = self.joint_positions(world);
                for k in 0..7 {
                    q[k] += a[k];
                }
                self.set_arm_targets(q);
            }
            Action::JointAbs(a) => {
                let q = [a[0], a[1], a[2], a[3], a[4], a[5], a[6]];
                self.set_arm_targets(q);
            }
        }
        self.apply_gripper(action.gripper());
    }

    /// CALVIN's IK: pybullet's `calculateInverseKinematics` with rest poses, as CALVIN calls it
    /// (spec 2.6; bullet3's `IKTrajectoryHelper` and BussIK's `CalcDeltaThetasDLSwithNullspace`,
    /// re-implemented): from the measured joints, up to `ik_max_iterations` damped-least-squares
    /// steps on the TCP's position and orientation error, each with the null-space pull
    /// `ik_rest_gain · (rest − q)` added through `I − J⁺J`, each step scaled to at most 45° per
    /// joint, stopping once the TCP was within `ik_residual` of the target before a step;
    /// clipped to the controller's joint limits.
    ///
    /// The damping is heavy (λ = 0.6) and the pull goes in on every iteration, so the solution
    /// does not reach the target: it stops short by a few millimetres while the target moves
    /// (CALVIN's TCP under a constant +1 x action advances 9.8 mm in the first step, not the
    /// servo's 11.4 mm) and rests about 1.7 mm short of a still target after a 20 cm move
    /// (the fixture `step_x`). Checked against pybullet 3.2.7 itself on that stream: the TCP of
    /// this solution is within 0.07 mm of pybullet's.
    fn solve_ik(&mut self, world: &PhysicsWorld, position: Vector, rotation: Rotation) -> [f32; 7] {
        let c = &self.control;
        let (mb, _) = world.multibody_joints.get(self.arm[0]).expect("arm joint");
        let ndofs = mb.ndofs();
        if self.ik_scratch.len() != ndofs {
            self.ik_scratch = DVector::zeros(ndofs);
        }
        self.ik_scratch.fill(0.0);
        let q0 = self.joint_positions(world);
        let ids = self.arm.map(|h| {
            let (mb, link) = world.multibody_joints.get(h).expect("arm joint");
            mb.link(link).expect("arm link").assembly_id()
        });
        let branch = mb.kinematic_branch(self.hand_link_id);
        // rapier's Jacobian moves the hand body's centre of mass; pybullet's, the TCP.
        let local_com = world.bodies[self.hand_body]
            .mass_properties()
            .local_mprops
            .local_com;
        // rapier fills a Jacobian over all of the multibody's coordinates; the solve uses the
        // arm's seven columns only (the fingers' are not on the hand's branch), in fixed-size
        // matrices: a 6 x ndofs product goes through matrixmultiply, whose kernel (and so the
        // last bits of the solution) depends on the CPU's vector units, and allocates.
        let mut jacobian = Jacobian::zeros(ndofs);
        let damping2 = c.ik_damping * c.ik_damping;
        for _ in 0..c.ik_max_iterations {
            let hand = mb.forward_kinematics_single_branch(
                &world.bodies,
                &branch,
                Some(self.ik_scratch.as_slice()),
                Some(&mut jacobian),
            );
            let mut arm = ArmJacobian::zeros();
            for (k, &id) in ids.iter().enumerate() {
                arm.set_column(k, &jacobian.column(id));
            }
            let tcp = hand * self.body_from_tcp;
            // v_tcp = v_com + ω × r = v_com + [r]ₓᵀ ω, r from the centre of mass to the TCP.
            let r = tcp.translation - hand * local_com;
            let r_cross_tr = na::Matrix3::new(0.0, r.z, -r.y, -r.z, 0.0, r.x, r.y, -r.x, 0.0);
            let angular = arm.fixed_rows::<3>(3).into_owned();
            let mut linear = arm.fixed_rows_mut::<3>(0);
            linear += r_cross_tr * angular;
            let lin = position - tcp.translation;
            let residual = lin.length();
            // pybullet wraps the error angle into (-π, π]: the same as taking the target's
            // sign nearest the TCP's.
            let target = if rotation.dot(tcp.rotation) < 0.0 {
                -rotation
            } else {
                rotation
            };
            let ang = (target * tcp.rotation.inverse()).to_scaled_axis();
            let error = na::Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z);
            let pull = ArmVector::from_fn(|k, _| {
                c.ik_rest_gain * (self.rest[k] - (q0[k] + self.ik_scratch[ids[k]]))
            });
            // dq = J⁺ e + (I − J⁺J) z = J⁺ (e − J z) + z, with the damped pseudo-inverse
            // J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹.
            let jjt = gram(&arm) + na::Matrix6::identity() * damping2;
            let inv = jjt.try_inverse().unwrap_or_else(na::Matrix6::identity);
            let mut step = arm.transpose() * (inv * (error - arm * pull)) + pull;
            let largest = step.amax();
            if largest > IK_MAX_STEP {
                step *= IK_MAX_STEP / largest;
            }
            for (k, &id) in ids.iter().enumerate() {
                self.ik_scratch[id] += step[k];
            }
            if residual <= c.ik_residual {
                break;
            }
        }
        let mut q = q0;
        for (k, &id) in ids.iter().enumerate() {
            q[k] = (q0[k] + self.ik_scratch[id]).clamp(c.ik_lower[k], c.ik_upper[k]);
        }
        q
    }

    fn set_arm_targets(&mut self, q: [f32; 7]) {
        self.arm_target = q;
    }

    fn apply_gripper(&mut self, command: f32) {
        let open = gripper_opens(command);
        self.gripper_action = if open { 1.0 } else { -1.0 };
        let c = &self.control;
        self.finger_target = if open {
            (c.gripper_open_width / 2.0, c.gripper_open_force)
        } else {
            (0.0, c.gripper_close_force)
        };
    }

    /// Sets the motors for one physics step of `dt` seconds, as pybullet's `POSITION_CONTROL`
    /// servo does on every step: each joint is asked for `gain · error / dt` (compounded over
    /// the servo periods the step spans, `servo_share`), at most its speed cap, with at most
    /// its force. Called before every physics step, so the arm
    /// and the gripper approach their targets over several control steps as CALVIN's do
    /// (fixture `step_x`: 9.8, 15.1, 17.5 mm per step under a constant action; `gripper`:
    /// 34.4, 14.8, 6.4 mm closing) instead of in one. Records the TCP first: the pose
    /// [`Robot::observed_tcp`] reports once the step is taken ([`Robot::finish_step`] moves
    /// it on when the step is longer than a servo period).
    pub fn servo(&mut self, world: &mut PhysicsWorld, dt: f32) {
        self.observed_tcp = self.tcp(world);
        let c = &self.control;
        let arm_cap = c.arm_max_velocity;
        let share = servo_share(c.servo_gain, dt, c.servo_period);
        for (h, target) in self.arm.iter().zip(self.arm_target) {
            let q = joints::position(&world.multibody_joints, *h);
            let speed = (share * (target - q) / dt).clamp(-arm_cap, arm_cap);
            let (data, axis) = joints::data_mut(&mut world.multibody_joints, *h);
            data.set_motor_velocity(axis, speed, c.arm_damping);
            data.set_motor_max_force(axis, c.arm_max_force);
        }
        self.gate_arm_limits(world, dt);
        // Opening fingers run pybullet's velocity servo itself (`gain · error / dt`, capped,
        // at most the small opening force), as the arm does: on the stiff spring below they
        // carried their momentum on past the servo's speed and opened 7 mm ahead of CALVIN's
        // in the second step (fixture `gripper`: 63.5 against 56.3 mm). Closing fingers stay
        // on the spring: a velocity motor there (tried) pushed against a gripped block at its
        // force limit on one substep and let go on the next (the width jittered by 2.7 mm
        // while carrying and the block slid in the grip), and closing at the servo's speed
        // (tried: within 2 mm of CALVIN's widths) slammed a finger into a block the hand was
        // off-centre over and shoved it out of the grasp (the expert's lifts from the right
        // compartment fell from 92% to 85%).
        let (target, force) = self.finger_target;
        let position = joints::position(&world.multibody_joints, self.fingers[0]);
        let error = target - position;
        let (data, axis) = joints::data_mut(&mut world.multibody_joints, self.fingers[0]);
        // The one motor drives both coupled fingers, so it gets twice the per-finger force.
        data.set_motor_max_force(axis, 2.0 * force);
        if self.gripper_action > 0.0 {
            let cap = c.finger_max_velocity;
            let speed = (share * error / dt).clamp(-cap, cap);
            self.finger_last = (position, speed * dt);
            data.set_motor_velocity(axis, speed, c.arm_damping);
            return;
        }
        // Closing, the fingers follow a setpoint that moves as the servo would move them,
        // held by a stiff force-limited position motor. Blocked (they moved less than half of
        // what the last step asked: free fingers keep up, fingers on a block stand still),
        // they are driven at the target itself, so the spring squeezes as hard as it can, up
        // to the force limit, as pybullet's servo does on a gripped block. A lead of
        // `gain · error` there squeezed ten times less (rapier's spring is soft against the
        // fingers' small mass) and carried blocks slid down and out of the grip.
        let (last_position, last_lead) = self.finger_last;
        let moved = (position - last_position) * last_lead.signum();
        let blocked = last_lead.abs() > 1e-6
            && last_lead.signum() == error.signum()
            && moved < 0.5 * last_lead.abs();
        let lead = if blocked {
            error
        } else {
            // The motion the servo would make this step, less the spring's overshoot.
            (share * error).clamp(-c.finger_max_velocity * dt, c.finger_max_velocity * dt)
                / c.spring_overshoot
        };
        self.finger_last = (position, lead);
        // Force-based, so the squeeze force is the motor force limit whatever the finger mass.
        // Stiff enough that the force limit, not the spring, sets the squeeze: a softer spring
        // (2e4) let a 1 kg block work the fingers apart and slip out (measured). A hard
        // constraint (1e8) with the servo's speed as its velocity target closed 1.8x faster
        // than CALVIN's (rapier applies the bias on each of its solver substeps).
        data.set_motor_position(axis, position + lead, 2.0e5, 200.0);
    }
}

/// The share of a joint's error pybullet's servo closes over a physics step of `dt`: `gain`
/// per servo `period`, compounded when the step spans several periods (two updates of 0.1
/// close 0.1 + 0.9 · 0.1 = 0.19). Exactly `gain` for a step of one period or less.
/// J Jᵀ, each entry summed over the joints in order with fused multiply-adds: what
/// matrixmultiply's FMA kernels computed when this product went through nalgebra's dynamic
/// matrices (on every machine with FMA; `mul_add` rounds the same way everywhere), so the
/// world did not move when the IK went to fixed sizes.
///
/// Entry (r, c) and (c, r) are the same products in the same order, so only one is summed.
fn gram(j: &ArmJacobian) -> na::Matrix6<f32> {
    let mut out = na::Matrix6::zeros();
    for r in 0..6 {
        for c in r..6 {
            let sum = (0..7).fold(0.0f32, |acc, k| j[(r, k)].mul_add(j[(c, k)], acc));
            out[(r, c)] = sum;
            out[(c, r)] = sum;
        }
    }
    out
}

impl Robot {
    /// Leaves each arm joint's limit out of the coming physics step when it cannot act in it
    /// (see [`Robot::far_limits_left_out`]), and puts it back otherwise.
    fn gate_arm_limits(&self, world: &mut PhysicsWorld, dt: f32) {
        for (h, limits) in self.arm.iter().zip(self.arm_limits) {
            let Some(limits) = limits else { continue };
            let (mb, link) = world.multibody_joints.get(*h).expect("arm joint");
            let l = mb.link(link).expect("arm link");
            let speed = mb.generalized_velocity()[l.assembly_id()];
            let q = joints::position(&world.multibody_joints, *h);
            let (data, axis) = joints::data_mut(&mut world.multibody_joints, *h);
            let target_speed = data.motors[axis as usize].target_vel;
            let needed =
                !self.far_limits_left_out || limit_in_reach(q, speed, target_speed, limits, dt);
            data.limit_axes.set(JointAxesMask::from(axis), needed);
        }
    }
}

fn servo_share(gain: f32, dt: f32, period: f32) -> f32 {
    let periods = (dt / period).round().max(1.0) as u32;
    let (mut share, mut left) = (0.0, 1.0);
    for _ in 0..periods {
        share += gain * left;
        left *= 1.0 - gain;
    }
    share
}

#[cfg(test)]
mod tests {
    use super::{gram, servo_share, ArmJacobian};

    #[test]
    fn the_ik_gram_matrix_is_j_times_j_transpose_and_exactly_symmetric() {
        let j = ArmJacobian::from_fn(|r, c| ((r * 7 + c) as f32 * 0.37).sin() * 0.8);
        let g = gram(&j);
        let reference = j * j.transpose();
        for r in 0..6 {
            for c in 0..6 {
                assert_eq!(g[(r, c)].to_bits(), g[(c, r)].to_bits(), "({r}, {c})");
                assert!((g[(r, c)] - reference[(r, c)]).abs() < 1e-5, "({r}, {c})");
            }
        }
    }

    #[test]
    fn a_step_of_one_servo_period_closes_the_gain_exactly() {
        // Bit for bit: the world at CALVIN's 1/240 s step must not move.
        for gain in [0.1f32, 0.3, 1.0] {
            assert_eq!(servo_share(gain, 1.0 / 240.0, 1.0 / 240.0), gain);
            assert_eq!(servo_share(gain, 1.0 / 480.0, 1.0 / 240.0), gain);
        }
    }

    #[test]
    fn a_longer_step_closes_what_that_many_updates_close() {
        let two = servo_share(0.1, 1.0 / 120.0, 1.0 / 240.0);
        assert!((two - 0.19).abs() < 1e-6, "{two}");
        let eight = servo_share(0.1, 1.0 / 30.0, 1.0 / 240.0);
        assert!((eight - (1.0 - 0.9f32.powi(8))).abs() < 1e-6, "{eight}");
    }
}
