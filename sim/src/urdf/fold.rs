//! Folding links welded by fixed joints into their parents before rapier builds the multibody.
//!
//! rapier rebuilds a multibody's mass matrix, Jacobians and Coriolis terms link by link on
//! every internal substep (32 per control step here), welded links included: their zero-dof
//! joints add no coordinates but cost as much per link as a moving one. A link welded to its
//! parent moves with it, so one body carrying both links' colliders and their combined inertia
//! is the same mechanism with fewer links. rapier3d-urdf already drops empty welded links; this
//! folds the ones with mass or colliders (the Panda's hand and camera, the desk's LED, bulb and
//! shelf plank). Frames, visuals and contacts keep naming the URDF's own links: the caller
//! resolves frames through the original description, and [`Folded::collision_owners`] says
//! which link each collider came from.

use std::collections::BTreeMap;

use rapier3d::na;
use rapier3d_urdf::urdf_rs;

type Iso = na::Isometry3<f64>;

/// A URDF description with no fixed joints left.
pub(super) struct Folded {
    /// The description rapier builds: every fixed joint's child merged into its parent.
    pub robot: urdf_rs::Robot,
    /// For each link of `robot`, the original link of each of its collision elements, in order.
    pub collision_owners: BTreeMap<String, Vec<String>>,
}

/// Folds every link attached by a fixed joint into its parent, in document order, until no
/// fixed joint is left: the child's collisions and visuals move to the parent with their
/// origins composed, its inertial is combined with the parent's, and joints that hung from the
/// child hang from the parent at the composed origin.
pub(super) fn fold_fixed_joints(robot: &urdf_rs::Robot) -> Folded {
    let mut out = robot.clone();
    let mut collision_owners: BTreeMap<String, Vec<String>> = out
        .links
        .iter()
        .map(|l| (l.name.clone(), vec![l.name.clone(); l.collision.len()]))
        .collect();
    // The next fixed joint and the positions of its parent and child; a fixed joint naming a
    // link that does not exist is left for rapier3d-urdf to judge.
    let next = |out: &urdf_rs::Robot| {
        out.joints.iter().enumerate().find_map(|(j, joint)| {
            if !matches!(joint.joint_type, urdf_rs::JointType::Fixed) {
                return None;
            }
            let at = |name: &str| out.links.iter().position(|l| l.name == name);
            Some((j, at(&joint.parent.link)?, at(&joint.child.link)?))
        })
    };
    while let Some((j, pi, ci)) = next(&out) {
        let joint = out.joints.remove(j);
        let (parent, child) = (joint.parent.link.as_str(), joint.child.link.as_str());
        let parent_from_child = iso(&joint.origin);
        let folded = out.links.remove(ci);
        let pi = if ci < pi { pi - 1 } else { pi };
        let target = &mut out.links[pi];
        for mut c in folded.collision {
            c.origin = pose(&(parent_from_child * iso(&c.origin)));
            target.collision.push(c);
        }
        for mut v in folded.visual {
            v.origin = pose(&(parent_from_child * iso(&v.origin)));
            target.visual.push(v);
        }
        target.inertial = combine(&target.inertial, &folded.inertial, &parent_from_child);
        let moved = collision_owners.remove(child).unwrap_or_default();
        collision_owners
            .entry(parent.to_string())
            .or_default()
            .extend(moved);
        for other in &mut out.joints {
            if other.parent.link == child {
                other.parent.link = parent.to_string();
                other.origin = pose(&(parent_from_child * iso(&other.origin)));
            }
        }
    }
    Folded {
        robot: out,
        collision_owners,
    }
}

/// The inertial of a body made of `parent` and `child` welded at `parent_from_child`, in the
/// parent's link frame. rapier3d-urdf reads an inertia tensor in the link's axes about the
/// centre of mass (it ignores the inertial's `rpy`), so both are read that way here and the
/// result is written that way, with `rpy` zero.
fn combine(
    parent: &urdf_rs::Inertial,
    child: &urdf_rs::Inertial,
    parent_from_child: &Iso,
) -> urdf_rs::Inertial {
    if is_empty(child) {
        return parent.clone();
    }
    let rotation = parent_from_child.rotation.to_rotation_matrix();
    let parts = [
        (
            parent.mass.value,
            na::Vector3::from(*parent.origin.xyz),
            tensor(&parent.inertia),
        ),
        (
            child.mass.value,
            (parent_from_child * na::Point3::from(*child.origin.xyz)).coords,
            rotation * tensor(&child.inertia) * rotation.transpose(),
        ),
    ];
    let mass: f64 = parts.iter().map(|p| p.0).sum();
    let com = if mass > 0.0 {
        parts.iter().map(|p| p.1 * p.0).sum::<na::Vector3<f64>>() / mass
    } else {
        na::Vector3::zeros()
    };
    // Each part's tensor moved from its own centre of mass to the combined one (parallel axes).
    let inertia = parts
        .iter()
        .map(|(m, c, i)| {
            let d = c - com;
            i + (na::Matrix3::identity() * d.dot(&d) - d * d.transpose()) * *m
        })
        .sum::<na::Matrix3<f64>>();
    urdf_rs::Inertial {
        origin: urdf_rs::Pose {
            xyz: urdf_rs::Vec3([com.x, com.y, com.z]),
            rpy: urdf_rs::Vec3([0.0; 3]),
        },
        mass: urdf_rs::Mass { value: mass },
        inertia: urdf_rs::Inertia {
            ixx: inertia[(0, 0)],
            ixy: inertia[(0, 1)],
            ixz: inertia[(0, 2)],
            iyy: inertia[(1, 1)],
            iyz: inertia[(1, 2)],
            izz: inertia[(2, 2)],
        },
    }
}

fn is_empty(i: &urdf_rs::Inertial) -> bool {
    let t = &i.inertia;
    i.mass.value == 0.0 && [t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz] == [0.0; 6]
}

fn tensor(i: &urdf_rs::Inertia) -> na::Matrix3<f64> {
    na::Matrix3::new(
        i.ixx, i.ixy, i.ixz, //
        i.ixy, i.iyy, i.iyz, //
        i.ixz, i.iyz, i.izz,
    )
}

/// URDF's origin: translation, then fixed-axis roll, pitch, yaw (`Rz · Ry · Rx`).
fn iso(o: &urdf_rs::Pose) -> Iso {
    Iso::from_parts(
        na::Translation3::new(o.xyz[0], o.xyz[1], o.xyz[2]),
        na::UnitQuaternion::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]),
    )
}

fn pose(i: &Iso) -> urdf_rs::Pose {
    let (r, p, y) = i.rotation.euler_angles();
    let t = i.translation.vector;
    urdf_rs::Pose {
        xyz: urdf_rs::Vec3([t.x, t.y, t.z]),
        rpy: urdf_rs::Vec3([r, p, y]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rapier3d::prelude::*;
    use rapier3d_urdf::{UrdfLoaderOptions, UrdfRobot};

    fn bundled(name: &str) -> urdf_rs::Robot {
        let text = crate::bundled::ASSETS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, t)| *t)
            .unwrap();
        urdf_rs::read_from_string(text).unwrap()
    }

    /// Each link's body as rapier3d-urdf builds it (one dynamic body per link, at its pose
    /// in the root's frame), keyed by link name.
    fn bodies(robot: &urdf_rs::Robot) -> BTreeMap<String, RigidBody> {
        let options = UrdfLoaderOptions {
            squeeze_empty_fixed_links: false,
            ..Default::default()
        };
        let built = UrdfRobot::from_robot(robot, options, std::path::Path::new("."));
        built
            .links
            .into_iter()
            .map(|l| (robot.links[l.urdf_link_index].name.clone(), l.body))
            .collect()
    }

    /// The mass properties of `body` in world coordinates about the world origin's axes.
    fn world_mprops(body: &RigidBody) -> MassProperties {
        let local = body
            .mass_properties()
            .additional_local_mprops
            .as_deref()
            .map(|a| match a {
                RigidBodyAdditionalMassProps::MassProps(m) => *m,
                RigidBodyAdditionalMassProps::Mass(_) => panic!("a URDF inertial is a full one"),
            })
            .unwrap_or_default();
        local.transform_by(body.position())
    }

    #[test]
    fn panda_folds_hand_and_camera_into_link7_with_their_mass() {
        let original = bundled("panda_longer_finger.urdf");
        let folded = fold_fixed_joints(&original);
        assert!(folded
            .robot
            .joints
            .iter()
            .all(|j| !matches!(j.joint_type, urdf_rs::JointType::Fixed)));
        let names: Vec<&str> = folded.robot.links.iter().map(|l| l.name.as_str()).collect();
        for gone in ["panda_link8", "panda_hand", "tcp", "gripper_cam"] {
            assert!(!names.contains(&gone), "{gone} still a link: {names:?}");
        }
        // The fingers hang from link 7 now, where the hand held them.
        let finger = folded
            .robot
            .joints
            .iter()
            .find(|j| j.name == "panda_finger_joint1")
            .unwrap();
        assert_eq!(finger.parent.link, "panda_link7");
        // The hand's two boxes are filed under the hand.
        assert_eq!(
            folded.collision_owners["panda_link7"],
            [
                vec!["panda_link7".to_string(); original.links[7].collision.len()],
                vec!["panda_hand".into(); 2]
            ]
            .concat()
        );

        // Folded link 7 weighs and turns like link 7, link 8, the hand and the camera together,
        // as rapier's own mass-property sum of the unfolded bodies has it.
        let unfolded = bodies(&original);
        let expected = ["panda_link7", "panda_link8", "panda_hand", "gripper_cam"]
            .iter()
            .map(|n| world_mprops(&unfolded[*n]))
            .fold(MassProperties::default(), |a, b| a + b);
        let got = world_mprops(&bodies(&folded.robot)["panda_link7"]);
        assert!((got.mass() - expected.mass()).abs() < 1e-5);
        assert!((got.local_com - expected.local_com).length() < 1e-5);
        let (a, b) = (
            got.reconstruct_inertia_matrix(),
            expected.reconstruct_inertia_matrix(),
        );
        for k in 0..9 {
            assert!(
                (a.as_ref()[k] - b.as_ref()[k]).abs() < 1e-6,
                "{a:?} vs {b:?}"
            );
        }
    }
}
