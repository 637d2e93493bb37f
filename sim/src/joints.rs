//! Reading and writing one-degree-of-freedom multibody joints (revolute or prismatic).

use rapier3d::prelude::*;

/// The free axis of a one-DoF joint (its index in the joint's coordinates).
fn free_axis(joint: &MultibodyJoint) -> usize {
    let locked = joint.data.locked_axes.bits() as u32;
    (!locked & 0x3f).trailing_zeros() as usize
}

/// The `JointAxis` of a one-DoF joint.
pub fn joint_axis(joint: &MultibodyJoint) -> JointAxis {
    match free_axis(joint) {
        0 => JointAxis::LinX,
        1 => JointAxis::LinY,
        2 => JointAxis::LinZ,
        3 => JointAxis::AngX,
        4 => JointAxis::AngY,
        _ => JointAxis::AngZ,
    }
}

/// Position of a one-DoF joint (rad or m).
pub fn position(set: &MultibodyJointSet, h: MultibodyJointHandle) -> f32 {
    let (mb, link) = set.get(h).expect("joint handle of this world");
    let j = mb.link(link).expect("link of this multibody").joint();
    j.coords()[free_axis(j)]
}

/// Mutable access to a joint's motor data.
pub fn data_mut(
    set: &mut MultibodyJointSet,
    h: MultibodyJointHandle,
) -> (&mut GenericJoint, JointAxis) {
    let (mb, link) = set.get_mut(h).expect("joint handle of this world");
    let l = mb.link_mut(link).expect("link of this multibody");
    let axis = joint_axis(&l.joint);
    (&mut l.joint.data, axis)
}

/// Teleports joints of one multibody to the given positions with zero velocity, and moves the
/// bodies to match.
pub fn set_positions(world: &mut PhysicsWorld, targets: &[(MultibodyJointHandle, f32)]) {
    let Some((first, _)) = targets.first() else {
        return;
    };
    let (mb, _) = world
        .multibody_joints
        .get_mut(*first)
        .expect("joint handle of this world");
    let mut disp = vec![0.0; mb.ndofs()];
    for (h, q) in targets {
        let (_, link) = world
            .multibody_joints
            .get(*h)
            .expect("joint handle of this world");
        let (mb, _) = world
            .multibody_joints
            .get(*first)
            .expect("joint handle of this world");
        let l = mb.link(link).expect("link of this multibody");
        let j = l.joint();
        disp[l.assembly_id()] = q - j.coords()[free_axis(j)];
    }
    let (mb, _) = world
        .multibody_joints
        .get_mut(*first)
        .expect("joint handle of this world");
    mb.apply_displacements(&disp);
    mb.generalized_velocity_mut().fill(0.0);
    mb.forward_kinematics(&world.bodies, true);
    mb.update_rigid_bodies(&mut world.bodies, false);
    for i in 0..mb.num_links() {
        let rb = mb.link(i).expect("link").rigid_body_handle();
        if let Some(body) = world.bodies.get_mut(rb) {
            body.set_linvel(Vector::ZERO, false);
            body.set_angvel(Vector::ZERO, false);
        }
    }
}
