//! URDF loading on top of rapier3d-urdf: parse, reject what would be silently dropped, fold
//! welded links into their parents (`fold`), and keep the link names, fixed frames and visuals
//! that rapier does not carry.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rapier3d::math::Pose;
use rapier3d::prelude::*;
use rapier3d_urdf::urdf_rs;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};

use crate::error::{Result, SimError};
use crate::math::pose_from_xyz_rpy;

mod fold;

/// A primitive or mesh shape of a visual.
#[derive(Debug, Clone, PartialEq)]
pub enum VisualGeometry {
    /// Full extents (m).
    Box([f32; 3]),
    /// Radius and length along the local z axis.
    Cylinder {
        /// Radius (m).
        radius: f32,
        /// Length (m).
        length: f32,
    },
    /// Radius.
    Sphere(f32),
    /// Radius and length of the cylindrical part along z.
    Capsule {
        /// Radius (m).
        radius: f32,
        /// Length (m).
        length: f32,
    },
}

/// A visual element of a link: geometry, pose in the link's body frame, colour.
#[derive(Debug, Clone)]
pub struct Visual {
    /// Geometry.
    pub geometry: VisualGeometry,
    /// Pose in the frame of the rapier body carrying it.
    pub body_from_visual: Pose,
    /// RGBA colour from the URDF material (white if none).
    pub rgba: [f32; 4],
    /// The URDF material name, if any.
    pub material: Option<String>,
    /// The URDF link it belongs to.
    pub link: String,
}

/// A URDF inserted into the physics world as one multibody.
pub struct LoadedUrdf {
    /// The file it came from (for messages).
    pub path: PathBuf,
    /// Link name -> rapier body, for links that became bodies (a link welded to its parent by
    /// a fixed joint is folded into the parent's body: see `frames`).
    pub bodies: BTreeMap<String, RigidBodyHandle>,
    /// Link name -> its colliders (a folded link's are on its parent's body, filed here under
    /// its own name).
    pub colliders: BTreeMap<String, Vec<ColliderHandle>>,
    /// Joint name -> multibody joint handle (moving and fixed joints that were kept).
    pub joints: BTreeMap<String, MultibodyJointHandle>,
    /// Link name -> (body link name, pose of the link in that body's frame), for every link,
    /// including the frame-only links rapier squeezed away (e.g. `tcp`).
    pub frames: BTreeMap<String, (String, Pose)>,
    /// All visuals, attached to bodies.
    pub visuals: Vec<(RigidBodyHandle, Visual)>,
}

/// Parses URDF text and checks it uses only what playtable supports.
pub fn parse(path: &Path, text: &str) -> Result<urdf_rs::Robot> {
    let robot = urdf_rs::read_from_string(text).map_err(|e| SimError::Urdf {
        path: path.to_path_buf(),
        message: format!("cannot parse URDF: {e}"),
    })?;
    check_numbers(path, &robot)?;
    check_tree(path, &robot)?;
    for link in &robot.links {
        let geoms = link
            .collision
            .iter()
            .map(|c| &c.geometry)
            .chain(link.visual.iter().map(|v| &v.geometry));
        for g in geoms {
            if let urdf_rs::Geometry::Mesh { filename, .. } = g {
                // rapier3d-urdf drops meshes it cannot load without a word; refuse instead.
                return Err(SimError::Urdf {
                    path: path.to_path_buf(),
                    message: format!(
                        "link `{}`: mesh geometry `{filename}` is not supported yet; use box, cylinder, sphere or capsule",
                        link.name
                    ),
                });
            }
        }
    }
    Ok(robot)
}

/// Refuses joints that do not make the links one tree: a link that is its own parent, a link
/// with two parents, a loop, or links that hang from nothing. rapier3d-urdf panics on the first
/// and silently builds a collapsing mechanism from the others.
fn check_tree(path: &Path, robot: &urdf_rs::Robot) -> Result<()> {
    let bad = |message: String| SimError::Urdf {
        path: path.to_path_buf(),
        message,
    };
    let mut parent_of: BTreeMap<&str, (&str, &str)> = BTreeMap::new();
    for j in &robot.joints {
        let (parent, child) = (j.parent.link.as_str(), j.child.link.as_str());
        if parent == child {
            return Err(bad(format!(
                "joint `{}`: link `{child}` is its own parent; expected the links to form a tree",
                j.name
            )));
        }
        if let Some((other, _)) = parent_of.insert(child, (j.name.as_str(), parent)) {
            return Err(bad(format!(
                "joints `{other}` and `{}` both give link `{child}` a parent; expected one parent per link",
                j.name
            )));
        }
    }
    // With at most one parent each, every link's chain of parents either ends at a root or
    // comes back on itself.
    for link in &robot.links {
        let mut at = link.name.as_str();
        for _ in 0..=robot.links.len() {
            match parent_of.get(at) {
                Some((_, parent)) => at = parent,
                None => break,
            }
            if at == link.name {
                return Err(bad(format!(
                    "link `{}` is its own ancestor (a kinematic loop through joint `{}`); expected the links to form a tree",
                    link.name, parent_of[at].0
                )));
            }
        }
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|l| !parent_of.contains_key(l))
        .collect();
    if roots.len() != 1 {
        return Err(bad(format!(
            "{} links have no parent ({}); expected exactly one root link",
            roots.len(),
            roots.join(", ")
        )));
    }
    Ok(())
}

/// Refuses a desk whose moving parts carry one another: each named part joint must hang from
/// links that no other part joint moves. A joint turned around (`slide_link` the parent of
/// `base_link`) still makes a tree, but the fixed root is then the door and the desk itself
/// rides on the door's joint and falls.
pub fn check_parts_independent<'a>(
    path: &Path,
    robot: &'a urdf_rs::Robot,
    parts: &[&str],
) -> Result<()> {
    let parent_of: BTreeMap<&str, &str> = robot
        .joints
        .iter()
        .map(|j| (j.child.link.as_str(), j.parent.link.as_str()))
        .collect();
    // Whether `link` is `ancestor` or hangs below it (the links form a tree: `check_tree`).
    let below = |mut link: &'a str, ancestor: &str| loop {
        if link == ancestor {
            return true;
        }
        match parent_of.get(link) {
            Some(p) => link = p,
            None => return false,
        }
    };
    let joint = |name: &str| robot.joints.iter().find(|j| j.name == name);
    for &a in parts {
        let Some(ja) = joint(a) else { continue };
        for &b in parts {
            let Some(jb) = joint(b) else { continue };
            if a != b && below(&jb.parent.link, &ja.child.link) {
                return Err(SimError::Urdf {
                    path: path.to_path_buf(),
                    message: format!(
                        "part joint `{b}` hangs from link `{}`, which part joint `{a}` moves; expected every part to hang from the desk's fixed links",
                        ja.child.link
                    ),
                });
            }
        }
    }
    Ok(())
}

/// Refuses an arm whose joints do not run in order from the robot's fixed root link: the
/// first hangs from the root and each next one below the previous one's child. Turned around,
/// the root is a moving link and the base rides on the arm.
pub fn check_arm_chain(path: &Path, robot: &urdf_rs::Robot, arm: &[String]) -> Result<()> {
    let parent_of: BTreeMap<&str, &str> = robot
        .joints
        .iter()
        .map(|j| (j.child.link.as_str(), j.parent.link.as_str()))
        .collect();
    let mut above: Option<&str> = None;
    for name in arm {
        let Some(j) = robot.joints.iter().find(|j| &j.name == name) else {
            // A missing joint is named where the arm is built.
            return Ok(());
        };
        let mut link = j.parent.link.as_str();
        let ok = loop {
            match (above, parent_of.get(link)) {
                (Some(a), _) if link == a => break true,
                (None, None) => break true,
                (_, Some(p)) => link = p,
                (Some(_), None) => break false,
            }
            if above.is_none() {
                // The first arm joint must hang from the root itself.
                break false;
            }
        };
        if !ok {
            let expected = match above {
                Some(a) => format!("below link `{a}`, the previous arm joint's child"),
                None => "from the root link".to_string(),
            };
            return Err(SimError::Urdf {
                path: path.to_path_buf(),
                message: format!(
                    "arm joint `{name}` hangs from link `{}`; expected it to hang {expected}",
                    j.parent.link
                ),
            });
        }
        above = Some(j.child.link.as_str());
    }
    Ok(())
}

/// Refuses numbers the physics cannot take (they become NaN or trip its assertions) and joints
/// that name links the file does not have; rapier3d-urdf would panic on either.
fn check_numbers(path: &Path, robot: &urdf_rs::Robot) -> Result<()> {
    let bad = |what: String, message: &str| SimError::Urdf {
        path: path.to_path_buf(),
        message: format!("{what}: {message}"),
    };
    let finite = |what: String, values: &[f64], limit: f64| -> Result<()> {
        match values.iter().find(|v| !(v.is_finite() && v.abs() <= limit)) {
            Some(v) => Err(bad(
                what,
                &format!("expected numbers within ±{limit}, got {v}"),
            )),
            None => Ok(()),
        }
    };
    let pose = |what: String, o: &urdf_rs::Pose| -> Result<()> {
        finite(format!("{what} origin xyz"), &o.xyz[..], 100.0)?;
        finite(format!("{what} origin rpy"), &o.rpy[..], 100.0)
    };
    let geometry = |what: String, g: &urdf_rs::Geometry| -> Result<()> {
        let sizes: Vec<f64> = match g {
            urdf_rs::Geometry::Box { size } => size.to_vec(),
            urdf_rs::Geometry::Cylinder { radius, length }
            | urdf_rs::Geometry::Capsule { radius, length } => vec![*radius, *length],
            urdf_rs::Geometry::Sphere { radius } => vec![*radius],
            urdf_rs::Geometry::Mesh { .. } => Vec::new(),
        };
        if sizes
            .iter()
            .any(|v| !(v.is_finite() && *v > 0.0 && *v <= 100.0))
        {
            return Err(bad(
                what,
                &format!("expected sizes in (0, 100] m, got {sizes:?}"),
            ));
        }
        Ok(())
    };
    let links: std::collections::BTreeSet<&str> =
        robot.links.iter().map(|l| l.name.as_str()).collect();
    for l in &robot.links {
        let i = &l.inertial;
        pose(format!("link `{}` inertial", l.name), &i.origin)?;
        finite(format!("link `{}` mass", l.name), &[i.mass.value], 1e6)?;
        if i.mass.value < 0.0 {
            return Err(bad(
                format!("link `{}` mass", l.name),
                "expected a mass >= 0",
            ));
        }
        let t = &i.inertia;
        finite(
            format!("link `{}` inertia", l.name),
            &[t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz],
            1e6,
        )?;
        for (k, c) in l.collision.iter().enumerate() {
            pose(format!("link `{}` collision {k}", l.name), &c.origin)?;
            geometry(format!("link `{}` collision {k}", l.name), &c.geometry)?;
        }
        for (k, v) in l.visual.iter().enumerate() {
            pose(format!("link `{}` visual {k}", l.name), &v.origin)?;
            geometry(format!("link `{}` visual {k}", l.name), &v.geometry)?;
        }
    }
    for j in &robot.joints {
        let what = format!("joint `{}`", j.name);
        for (role, link) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !links.contains(link.as_str()) {
                return Err(bad(
                    what.clone(),
                    &format!("{role} link `{link}` is not a link of this file"),
                ));
            }
        }
        pose(what.clone(), &j.origin)?;
        let axis = &j.axis.xyz[..];
        finite(format!("{what} axis"), axis, 1e3)?;
        if axis.iter().all(|v| *v == 0.0) {
            return Err(bad(format!("{what} axis"), "expected a non-zero axis"));
        }
        let lim = &j.limit;
        finite(
            format!("{what} limit"),
            &[lim.lower, lim.upper, lim.effort, lim.velocity],
            1e9,
        )?;
        let moving = matches!(
            j.joint_type,
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Prismatic
        );
        if moving && lim.lower > lim.upper {
            return Err(bad(format!("{what} limit"), "lower above upper"));
        }
    }
    Ok(())
}

fn visual_geometry(g: &urdf_rs::Geometry) -> Option<VisualGeometry> {
    match g {
        urdf_rs::Geometry::Box { size } => Some(VisualGeometry::Box([
            size[0] as f32,
            size[1] as f32,
            size[2] as f32,
        ])),
        urdf_rs::Geometry::Cylinder { radius, length } => Some(VisualGeometry::Cylinder {
            radius: *radius as f32,
            length: *length as f32,
        }),
        urdf_rs::Geometry::Capsule { radius, length } => Some(VisualGeometry::Capsule {
            radius: *radius as f32,
            length: *length as f32,
        }),
        urdf_rs::Geometry::Sphere { radius } => Some(VisualGeometry::Sphere(*radius as f32)),
        urdf_rs::Geometry::Mesh { .. } => None,
    }
}

fn origin_pose(o: &urdf_rs::Pose) -> Pose {
    pose_from_xyz_rpy(
        [o.xyz[0], o.xyz[1], o.xyz[2]],
        [o.rpy[0], o.rpy[1], o.rpy[2]],
    )
}

/// Inserts a parsed URDF as a multibody (roots fixed) placed at `world_from_base`.
#[allow(clippy::too_many_arguments)]
pub fn insert(
    path: &Path,
    robot: &urdf_rs::Robot,
    world_from_base: Pose,
    body_blueprint: RigidBodyBuilder,
    collider_blueprint: ColliderBuilder,
    world: &mut PhysicsWorld,
) -> Result<LoadedUrdf> {
    let options = UrdfLoaderOptions {
        make_roots_fixed: true,
        shift: world_from_base,
        rigid_body_blueprint: body_blueprint,
        collider_blueprint,
        ..Default::default()
    };
    let folded = fold::fold_fixed_joints(robot);
    let urdf_robot = UrdfRobot::from_robot(&folded.robot, options, Path::new("."));
    let link_names: Vec<String> = urdf_robot
        .links
        .iter()
        .map(|l| folded.robot.links[l.urdf_link_index].name.clone())
        .collect();
    let joint_names: Vec<String> = urdf_robot
        .joints
        .iter()
        .map(|j| folded.robot.joints[j.urdf_joint_index].name.clone())
        .collect();
    let handles = urdf_robot.insert_using_multibody_joints(
        &mut world.bodies,
        &mut world.colliders,
        &mut world.multibody_joints,
        UrdfMultibodyOptions::DISABLE_SELF_CONTACTS,
    );
    let mut bodies = BTreeMap::new();
    let mut colliders = BTreeMap::new();
    for (name, h) in link_names.iter().zip(&handles.links) {
        bodies.insert(name.clone(), h.body);
        // Each collider is filed under the URDF link it was written in, folded or not.
        let owners = folded
            .collision_owners
            .get(name)
            .map(Vec::as_slice)
            .unwrap_or_default();
        if owners.len() != h.colliders.len() {
            return Err(SimError::Urdf {
                path: path.to_path_buf(),
                message: format!(
                    "link `{name}`: {} collision elements became {} colliders; expected one each",
                    owners.len(),
                    h.colliders.len()
                ),
            });
        }
        colliders.entry(name.clone()).or_insert_with(Vec::new);
        for (owner, c) in owners.iter().zip(&h.colliders) {
            colliders
                .entry(owner.clone())
                .or_insert_with(Vec::new)
                .push(c.handle);
        }
    }
    let mut joints = BTreeMap::new();
    for (name, h) in joint_names.iter().zip(&handles.joints) {
        if let Some(j) = h.joint {
            joints.insert(name.clone(), j);
        }
    }
    // Frames of every link relative to the nearest ancestor that is a body.
    let mut frames = BTreeMap::new();
    for link in &robot.links {
        let mut offset = Pose::IDENTITY;
        let mut current = link.name.clone();
        let mut guard = 0;
        while !bodies.contains_key(&current) {
            let Some(j) = robot.joints.iter().find(|j| j.child.link == current) else {
                break;
            };
            offset = origin_pose(&j.origin) * offset;
            current = j.parent.link.clone();
            guard += 1;
            if guard > robot.joints.len() {
                break;
            }
        }
        if bodies.contains_key(&current) {
            frames.insert(link.name.clone(), (current, offset));
        }
    }
    let materials: BTreeMap<String, [f32; 4]> = robot
        .materials
        .iter()
        .filter_map(|m| {
            m.color
                .as_ref()
                .map(|c| (m.name.clone(), c.rgba.0.map(|x| x as f32)))
        })
        .collect();
    let mut visuals = Vec::new();
    for link in &robot.links {
        let Some((body_link, body_from_link)) = frames.get(&link.name) else {
            continue;
        };
        let body = bodies[body_link];
        for v in &link.visual {
            let Some(geometry) = visual_geometry(&v.geometry) else {
                continue;
            };
            let rgba = v
                .material
                .as_ref()
                .and_then(|m| {
                    m.color
                        .as_ref()
                        .map(|c| c.rgba.0.map(|x| x as f32))
                        .or_else(|| materials.get(&m.name).copied())
                })
                .unwrap_or([1.0, 1.0, 1.0, 1.0]);
            visuals.push((
                body,
                Visual {
                    geometry,
                    body_from_visual: *body_from_link * origin_pose(&v.origin),
                    rgba,
                    material: v
                        .material
                        .as_ref()
                        .map(|m| m.name.clone())
                        .filter(|n| !n.is_empty()),
                    link: link.name.clone(),
                },
            ));
        }
    }
    Ok(LoadedUrdf {
        path: path.to_path_buf(),
        bodies,
        colliders,
        joints,
        frames,
        visuals,
    })
}

impl LoadedUrdf {
    /// The multibody joint of a named joint, or an error naming the file.
    pub fn joint(&self, name: &str) -> Result<MultibodyJointHandle> {
        self.joints
            .get(name)
            .copied()
            .ok_or_else(|| SimError::Urdf {
                path: self.path.clone(),
                message: format!(
                    "no moving joint named `{name}` (joints: {})",
                    self.joints.keys().cloned().collect::<Vec<_>>().join(", ")
                ),
            })
    }

    /// The body a named link is attached to and the link's pose in it.
    pub fn frame(&self, link: &str) -> Result<(RigidBodyHandle, Pose)> {
        let (body_link, pose) = self.frames.get(link).ok_or_else(|| SimError::Urdf {
            path: self.path.clone(),
            message: format!("no link named `{link}`"),
        })?;
        Ok((self.bodies[body_link], *pose))
    }
}
