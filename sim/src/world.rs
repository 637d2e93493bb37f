//! The physics world of one scene: robot, desk with articulated parts and lights, blocks.

use std::collections::{BTreeSet, HashMap};

use rapier3d::math::{Pose, Vector};
use rapier3d::prelude::*;
use serde::Serialize;

use crate::action::Action;
use crate::contacts::{BodyRef, ContactRef, ContactSet};
use crate::error::{Result, SimError};
use crate::joints;
use crate::layout;
use crate::math::{euler_from_quat, quat_from_euler};
use crate::robot::Robot;
use crate::scene::Scene;
use crate::urdf::{self, LoadedUrdf, Visual, VisualGeometry};

/// Length of `robot_obs`.
pub const ROBOT_OBS_LEN: usize = 15;

/// Length of `scene_obs` for a scene with `n` blocks (24 for CALVIN's three).
pub fn scene_obs_len(n_blocks: usize) -> usize {
    6 + 6 * n_blocks
}

/// The articulated desk parts in scene_obs order.
struct Desk {
    urdf: LoadedUrdf,
    door: MultibodyJointHandle,
    drawer: MultibodyJointHandle,
    button: MultibodyJointHandle,
    switch: MultibodyJointHandle,
    ranges: [[f32; 2]; 4],
}

/// A block or a distractor.
struct Block {
    body: RigidBodyHandle,
    half_extents: [f32; 3],
    /// How much higher its centre rests than the URDF's unscaled box would: scene positions
    /// (surfaces, eval spots) are written for unscaled blocks.
    rest_lift: f32,
}

/// Logical light state (spec 1.5): not a physics quantity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Lights {
    /// LED on (green).
    pub led: bool,
    /// Bulb on (yellow).
    pub bulb: bool,
    /// Whether the button was past its midpoint after the last control step.
    pub button_was_pressed: bool,
}

/// State of one block in a snapshot.
#[derive(Debug, Clone, Serialize)]
pub struct BlockSnapshot {
    /// Block name.
    pub name: String,
    /// Centre position.
    pub position: [f32; 3],
    /// Orientation quaternion (x, y, z, w).
    pub quaternion: [f32; 4],
    /// Linear velocity.
    pub linvel: [f32; 3],
    /// Angular velocity.
    pub angvel: [f32; 3],
    /// What it touches.
    pub contacts: ContactSet,
}

/// Everything the task checks read (spec 5.1), taken after a control step.
#[derive(Debug, Clone, Serialize)]
pub struct Snapshot {
    /// Blocks in scene order.
    pub blocks: Vec<BlockSnapshot>,
    /// What the robot touches.
    pub robot_contacts: ContactSet,
    /// Door, drawer, button, switch joint values.
    pub joints: [f32; 4],
    /// Light state.
    pub lights: Lights,
}

/// How a visual's surface looks beyond its colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Finish {
    /// Flat colour.
    Plain,
    /// Wood (desk body, shelf, drawer, door).
    Wood,
    /// The floor's checker.
    Checker,
}

/// A visual placed in the world, for a renderer.
#[derive(Debug, Clone)]
pub struct PlacedVisual {
    /// Geometry.
    pub geometry: VisualGeometry,
    /// World pose.
    pub world_from_visual: Pose,
    /// RGBA colour.
    pub rgba: [f32; 4],
    /// Surface finish.
    pub finish: Finish,
}

/// The simulated play table.
pub struct World {
    /// The scene it was built from.
    pub scene: Scene,
    /// The rapier world.
    pub phys: PhysicsWorld,
    /// The robot and its controller.
    pub robot: Robot,
    robot_urdf: LoadedUrdf,
    desk: Desk,
    blocks: Vec<Block>,
    distractors: Vec<Block>,
    /// Blocks' then distractors' visuals.
    block_visuals: Vec<(RigidBodyHandle, Visual)>,
    lights: Lights,
    owners: HashMap<ColliderHandle, ContactRef>,
    steps: u64,
}

fn multiply_friction(b: ColliderBuilder, friction: f32) -> ColliderBuilder {
    b.friction(friction)
        .friction_combine_rule(CoefficientCombineRule::Multiply)
        .restitution(0.0)
}

/// The half extents of the one box a block (or distractor) URDF is made of, unscaled.
pub(crate) fn block_box(scene: &Scene, urdf_name: &str) -> Result<[f32; 3]> {
    let (path, text) = scene.read_asset(urdf_name)?;
    let desc = urdf::parse(&path, &text)?;
    let link = match desc.links.as_slice() {
        [link] => link,
        _ => {
            return Err(SimError::Urdf {
                path,
                message: format!(
                    "a block URDF must have exactly one link, found {}",
                    desc.links.len()
                ),
            })
        }
    };
    let boxes: Vec<_> = link
        .collision
        .iter()
        .filter_map(|c| match &c.geometry {
            rapier3d_urdf::urdf_rs::Geometry::Box { size } => Some([
                size[0] as f32 / 2.0,
                size[1] as f32 / 2.0,
                size[2] as f32 / 2.0,
            ]),
            _ => None,
        })
        .collect();
    match boxes.as_slice() {
        [half] => Ok(*half),
        _ => Err(SimError::Urdf {
            path,
            message: "a block URDF must have exactly one <box> collision".into(),
        }),
    }
}

impl World {
    /// Builds the world of a scene, in its neutral state (robot neutral, parts at 0, blocks
    /// from the seed-0 random layout).
    pub fn new(scene: &Scene) -> Result<World> {
        let mut phys = PhysicsWorld::new();
        let p = &scene.physics;
        phys.gravity = Vector::from(p.gravity);
        {
            let ip = &mut phys.integration_parameters;
            ip.dt = p.timestep;
            ip.length_unit = p.length_unit;
            ip.contact_softness.natural_frequency = p.contact_natural_frequency;
            ip.static_contact_softness.natural_frequency = p.static_contact_natural_frequency;
            ip.num_solver_iterations = p.solver_iterations;
            // One Coulomb cone per contact point: the simplified model lets a pinched block
            // pivot between the fingers.
            ip.friction_model = FrictionModel::Coulomb;
            // Contacts must be reported out to the snapshot distance.
            let need = 2.0 * p.contact_distance / p.length_unit;
            ip.normalized_prediction_distance = ip.normalized_prediction_distance.max(need);
        }
        let mut owners = HashMap::new();

        // Floor: a big box whose top face is z = 0.
        let floor = phys
            .bodies
            .insert(RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -5.0)));
        let fc = phys.colliders.insert_with_parent(
            multiply_friction(ColliderBuilder::cuboid(100.0, 100.0, 5.0), 1.0),
            floor,
            &mut phys.bodies,
        );
        owners.insert(
            fc,
            ContactRef {
                body: BodyRef::Floor,
                link: "base_link".into(),
            },
        );

        // Robot: gravity-compensated, never asleep.
        let r = &scene.robot;
        let (rpath, rtext) = scene.read_asset(&r.urdf)?;
        let rdesc = urdf::parse(&rpath, &rtext)?;
        let base = Pose::from_parts(
            Vector::from(r.base_position),
            quat_from_euler([0.0, 0.0, r.base_yaw]),
        );
        let robot_urdf = urdf::insert(
            &rpath,
            &rdesc,
            base,
            RigidBodyBuilder::dynamic()
                .gravity_scale(0.0)
                .can_sleep(false),
            multiply_friction(ColliderBuilder::default().density(0.0), r.control.friction),
            &mut phys,
        )?;
        for (link, cols) in &robot_urdf.colliders {
            for c in cols {
                owners.insert(
                    *c,
                    ContactRef {
                        body: BodyRef::Robot,
                        link: link.clone(),
                    },
                );
            }
        }
        for fj in &r.control.finger_joints {
            let child = rdesc
                .joints
                .iter()
                .find(|j| &j.name == fj)
                .map(|j| j.child.link.clone());
            for c in child
                .and_then(|l| robot_urdf.colliders.get(&l))
                .into_iter()
                .flatten()
            {
                if let Some(col) = phys.colliders.get_mut(*c) {
                    col.set_friction(r.control.finger_friction);
                }
            }
        }
        let robot = Robot::new(&robot_urdf, &r.control, r.neutral_joints, &mut phys)?;

        // Desk.
        let d = &scene.desk;
        let (dpath, dtext) = scene.read_asset(&d.urdf)?;
        let ddesc = urdf::parse(&dpath, &dtext)?;
        let desk_urdf = urdf::insert(
            &dpath,
            &ddesc,
            Pose::from_translation(Vector::from(d.position)),
            RigidBodyBuilder::dynamic().can_sleep(false),
            multiply_friction(ColliderBuilder::default().density(0.0), d.friction),
            &mut phys,
        )?;
        for (link, cols) in &desk_urdf.colliders {
            for c in cols {
                owners.insert(
                    *c,
                    ContactRef {
                        body: BodyRef::Desk,
                        link: link.clone(),
                    },
                );
            }
        }
        let parts = &d.parts;
        let range = |name: &str| -> Result<[f32; 2]> {
            let j = ddesc
                .joints
                .iter()
                .find(|j| j.name == name)
                .ok_or_else(|| SimError::Urdf {
                    path: dpath.clone(),
                    message: format!("no joint named `{name}`"),
                })?;
            Ok([j.limit.lower as f32, j.limit.upper as f32])
        };
        let desk = Desk {
            door: desk_urdf.joint(&parts.door_joint)?,
            drawer: desk_urdf.joint(&parts.drawer_joint)?,
            button: desk_urdf.joint(&parts.button_joint)?,
            switch: desk_urdf.joint(&parts.switch_joint)?,
            ranges: [
                range(&parts.door_joint)?,
                range(&parts.drawer_joint)?,
                range(&parts.button_joint)?,
                range(&parts.switch_joint)?,
            ],
            urdf: desk_urdf,
        };
        // Door, drawer and switch stay where they are left, braking with a bounded force;
        // the button springs back to 0.
        for h in [desk.door, desk.drawer, desk.switch] {
            let (data, axis) = joints::data_mut(&mut phys.multibody_joints, h);
            data.set_motor_model(axis, MotorModel::ForceBased);
            // A stiff velocity constraint capped at the brake force acts as Coulomb friction;
            // with a soft one (1000 N·s/m) the switch crept down its incline at 2 mm/s under
            // its own weight (measured) and the bulb went out by itself.
            data.set_motor_velocity(axis, 0.0, 1.0e6);
            data.set_motor_max_force(axis, parts.brake_force);
        }
        {
            let (data, axis) = joints::data_mut(&mut phys.multibody_joints, desk.button);
            data.set_motor_model(axis, MotorModel::ForceBased);
            data.set_motor_position(axis, 0.0, parts.button_stiffness, 20.0);
            data.set_motor_max_force(axis, parts.button_force);
        }

        // Blocks and distractors: one dynamic body each, a box from its URDF scaled by the
        // scene, mass and friction from the scene.
        let mut blocks = Vec::new();
        let mut block_visuals = Vec::new();
        let movable = scene
            .blocks
            .iter()
            .enumerate()
            .map(|(i, b)| {
                (
                    BodyRef::Block(i),
                    &b.name,
                    &b.urdf,
                    b.color,
                    b.mass,
                    b.friction,
                    b.scale,
                )
            })
            .chain(scene.distractors.iter().enumerate().map(|(i, d)| {
                (
                    BodyRef::Distractor(i),
                    &d.name,
                    &d.urdf,
                    d.color,
                    d.mass,
                    d.friction,
                    d.scale,
                )
            }));
        let mut distractors = Vec::new();
        for (owner, name, urdf, color, mass, friction, scale) in movable {
            let unscaled = block_box(scene, urdf)?;
            let half = unscaled.map(|h| h * scale);
            let body = phys
                .bodies
                .insert(RigidBodyBuilder::dynamic().can_sleep(false));
            let col = phys.colliders.insert_with_parent(
                multiply_friction(ColliderBuilder::cuboid(half[0], half[1], half[2]), friction)
                    .mass(mass),
                body,
                &mut phys.bodies,
            );
            let is_block = matches!(owner, BodyRef::Block(_));
            owners.insert(
                col,
                ContactRef {
                    body: owner,
                    link: "base_link".into(),
                },
            );
            block_visuals.push((
                body,
                Visual {
                    geometry: VisualGeometry::Box(half.map(|h| 2.0 * h)),
                    body_from_visual: Pose::IDENTITY,
                    rgba: [color[0], color[1], color[2], 1.0],
                    material: None,
                    link: name.clone(),
                },
            ));
            let b = Block {
                body,
                half_extents: half,
                rest_lift: half[2] - unscaled[2],
            };
            if is_block {
                blocks.push(b);
            } else {
                distractors.push(b);
            }
        }

        let mut world = World {
            scene: scene.clone(),
            phys,
            robot,
            robot_urdf,
            desk,
            blocks,
            distractors,
            block_visuals,
            lights: Lights {
                led: false,
                bulb: false,
                button_was_pressed: false,
            },
            owners,
            steps: 0,
        };
        world.reset_random(0)?;
        Ok(world)
    }

    /// Number of blocks.
    pub fn num_blocks(&self) -> usize {
        self.blocks.len()
    }

    /// Control steps taken since the world was built.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Lower and upper limits of door, drawer, button and switch.
    pub fn part_ranges(&self) -> [[f32; 2]; 4] {
        self.desk.ranges
    }

    /// The current light state.
    pub fn lights(&self) -> Lights {
        self.lights
    }

    /// One 30 Hz control step: controller, `substeps` physics steps, then the light logic.
    pub fn step(&mut self, action: &Action) {
        self.robot.apply(&mut self.phys, action);
        for _ in 0..self.scene.physics.substeps {
            self.phys.step();
        }
        self.update_lights();
        self.steps += 1;
    }

    fn update_lights(&mut self) {
        let [_, _, button, switch] = self.part_positions();
        let [_, _, brange, srange] = self.desk.ranges;
        let pressed = button > 0.5 * (brange[0] + brange[1]);
        if pressed && !self.lights.button_was_pressed {
            self.lights.led = !self.lights.led;
        }
        self.lights.button_was_pressed = pressed;
        self.lights.bulb = switch > 0.5 * (srange[0] + srange[1]);
    }

    /// Door, drawer, button and switch joint values.
    pub fn part_positions(&self) -> [f32; 4] {
        let m = &self.phys.multibody_joints;
        [
            self.desk.door,
            self.desk.drawer,
            self.desk.button,
            self.desk.switch,
        ]
        .map(|h| joints::position(m, h))
    }

    /// CALVIN's `robot_obs` (spec 3.1).
    pub fn robot_obs(&self) -> [f32; ROBOT_OBS_LEN] {
        let tcp = self.robot.tcp(&self.phys);
        let e = euler_from_quat(tcp.rotation);
        let q = self.robot.joint_positions(&self.phys);
        let mut o = [0.0; ROBOT_OBS_LEN];
        o[0..3].copy_from_slice(&tcp.position.to_array());
        o[3..6].copy_from_slice(&e);
        o[6] = self.robot.gripper_width(&self.phys);
        o[7..14].copy_from_slice(&q);
        o[14] = self.robot.gripper_action;
        o
    }

    /// CALVIN's `scene_obs` (spec 3.2), blocks in scene order (red, blue, pink).
    pub fn scene_obs(&self) -> Vec<f32> {
        let mut o = Vec::with_capacity(scene_obs_len(self.blocks.len()));
        o.extend_from_slice(&self.part_positions());
        o.push(self.lights.bulb as u8 as f32);
        o.push(self.lights.led as u8 as f32);
        for b in &self.blocks {
            let pose = self.phys.bodies[b.body].position();
            o.extend_from_slice(&pose.translation.to_array());
            o.extend_from_slice(&euler_from_quat(pose.rotation));
        }
        o
    }

    /// Resets from CALVIN state vectors as its eval does (spec 6.5): arm joints and finger
    /// width from `robot_obs` (the TCP fields are informational; the gripper command is taken
    /// from index 14), the scene from `scene_obs`, then one physics step.
    pub fn reset_from_obs(&mut self, robot_obs: &[f32], scene_obs: &[f32]) -> Result<()> {
        check_vector("robot_obs", robot_obs, ROBOT_OBS_LEN)?;
        check_vector("scene_obs", scene_obs, scene_obs_len(self.blocks.len()))?;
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
        self.phys.step();
        Ok(())
    }

    /// Where the scene's distractors stand at every reset (their declared poses, lifted as
    /// their scale needs).
    fn distractor_poses(&self) -> Vec<(RigidBodyHandle, Pose)> {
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

    fn contacts_of(&self, colliders: &[ColliderHandle]) -> ContactSet {
        use rapier3d::parry::query;
        let threshold = self.scene.physics.contact_distance;
        let mut out = BTreeSet::new();
        for &c in colliders {
            for pair in self.phys.narrow_phase.contact_pairs_with(c) {
                let other = if pair.collider1 == c {
                    pair.collider2
                } else {
                    pair.collider1
                };
                // The exact distance between the two shapes where they are now. The narrow
                // phase's manifold points can be stale: a block resting still on the shelf
                // kept points 1.0-1.6 mm away while the shapes touched (0 mm, 5 µm deep),
                // and so "touched nothing".
                let (a, b) = (&self.phys.colliders[c], &self.phys.colliders[other]);
                let touching = query::distance(a.position(), a.shape(), b.position(), b.shape())
                    .map(|d| d.distance < threshold)
                    .unwrap_or(false);
                if touching {
                    if let Some(owner) = self.owners.get(&other) {
                        out.insert(owner.clone());
                    }
                }
            }
        }
        out
    }

    /// The contact snapshot the task checks compare.
    pub fn snapshot(&self) -> Snapshot {
        let mut robot_cols = Vec::new();
        for cols in self.robot_urdf.colliders.values() {
            robot_cols.extend_from_slice(cols);
        }
        let robot_contacts = self
            .contacts_of(&robot_cols)
            .into_iter()
            .filter(|c| c.body != BodyRef::Robot)
            .collect();
        let blocks = self
            .blocks
            .iter()
            .zip(&self.scene.blocks)
            .map(|(b, cfg)| {
                let body = &self.phys.bodies[b.body];
                let cols: Vec<ColliderHandle> = body.colliders().to_vec();
                let pose = body.position();
                BlockSnapshot {
                    name: cfg.name.clone(),
                    position: pose.translation.to_array(),
                    quaternion: pose.rotation.to_array(),
                    linvel: body.linvel().to_array(),
                    angvel: body.angvel().to_array(),
                    contacts: self.contacts_of(&cols),
                }
            })
            .collect();
        Snapshot {
            blocks,
            robot_contacts,
            joints: self.part_positions(),
            lights: self.lights,
        }
    }

    /// World pose of a desk link or named frame (`drawer_handle`, `door_handle`, `switch_knob`,
    /// `button_top`, `drawer_inside`, ...).
    pub fn desk_link_pose(&self, link: &str) -> Result<Pose> {
        let (body, body_from_link) = self.desk.urdf.frame(link)?;
        Ok(*self.phys.bodies[body].position() * body_from_link)
    }

    /// Half extents of block `i`'s box.
    pub fn block_half_extents(&self, i: usize) -> [f32; 3] {
        self.blocks[i].half_extents
    }

    /// World pose of block `i`.
    pub fn block_pose(&self, i: usize) -> Pose {
        *self.phys.bodies[self.blocks[i].body].position()
    }

    /// World pose of a robot link (including frame-only links such as `tcp` and `gripper_cam`).
    pub fn robot_link_pose(&self, link: &str) -> Result<Pose> {
        let (body, body_from_link) = self.robot_urdf.frame(link)?;
        Ok(*self.phys.bodies[body].position() * body_from_link)
    }

    /// Problems of the scene's layout that parse but cannot work: an evaluation block
    /// position inside the desk or overlapping another, the robot's base inside the desk.
    /// Each is (field, message).
    pub fn layout_problems(&self) -> Vec<(String, String)> {
        use rapier3d::parry::query;
        use rapier3d::parry::shape::{Cuboid, Shape};
        let desk: Vec<(String, &Collider)> = self
            .desk
            .urdf
            .colliders
            .iter()
            .flat_map(|(link, hs)| hs.iter().map(move |h| (link.clone(), h)))
            .filter_map(|(link, h)| self.phys.colliders.get(*h).map(|c| (link, c)))
            .collect();
        let hits = |pose: &Pose, shape: &dyn Shape| -> Option<String> {
            desk.iter()
                .find(|(_, c)| {
                    query::intersection_test(c.position(), c.shape(), pose, shape)
                        .map(|r| r.intersecting)
                        .unwrap_or(false)
                })
                .map(|(link, _)| link.clone())
        };
        let mut out = Vec::new();
        // The largest block, 2 mm smaller: resting on a surface is touching, not inside.
        let mut half = [0.0f32; 3];
        for b in &self.blocks {
            for (h, e) in half.iter_mut().zip(b.half_extents) {
                *h = h.max(e - 0.002);
            }
        }
        let block = Cuboid::new(Vector::new(half[0], half[1], half[2]));
        if let Some(e) = &self.scene.eval {
            let spots = [
                ("eval.table[0]", e.table[0]),
                ("eval.table[1]", e.table[1]),
                ("eval.slider_left", e.slider_left),
                ("eval.slider_right", e.slider_right),
            ];
            let yaw = quat_from_euler([0.0, 0.0, std::f32::consts::FRAC_PI_2]);
            let pose = |p: [f32; 3]| Pose::from_parts(Vector::from(p), yaw);
            for (i, (field, p)) in spots.iter().enumerate() {
                if let Some(link) = hits(&pose(*p), &block) {
                    out.push((
                        field.to_string(),
                        format!("a block at {p:?} is inside the desk (link `{link}`): expected a free spot on a surface"),
                    ));
                }
                for (other, q) in &spots[..i] {
                    let overlap = query::intersection_test(&pose(*p), &block, &pose(*q), &block)
                        .map(|r| r.intersecting)
                        .unwrap_or(false);
                    if overlap {
                        out.push((
                            field.to_string(),
                            format!("a block at {p:?} overlaps the block at `{other}` {q:?}"),
                        ));
                    }
                }
            }
        }
        let shrunk = |h: [f32; 3]| Cuboid::new(Vector::new(h[0], h[1], h[2]).map(|e| e - 0.002));
        let spots: Vec<[f32; 3]> = self
            .scene
            .eval
            .iter()
            .flat_map(|e| [e.table[0], e.table[1], e.slider_left, e.slider_right])
            .collect();
        let placed = self.distractor_poses();
        for (i, ((_, at), d)) in placed.iter().zip(&self.distractors).enumerate() {
            let field = format!("distractors[{i}].position");
            let shape = shrunk(d.half_extents);
            let p = self.scene.distractors[i].position;
            if let Some(link) = hits(at, &shape) {
                out.push((
                    field.clone(),
                    format!("a distractor at {p:?} is inside the desk (link `{link}`): expected a free spot on a surface"),
                ));
            }
            let upright = quat_from_euler([0.0, 0.0, std::f32::consts::FRAC_PI_2]);
            for q in &spots {
                let spot = Pose::from_parts(Vector::from(*q), upright);
                if query::intersection_test(at, &shape, &spot, &block)
                    .map(|r| r.intersecting)
                    .unwrap_or(false)
                {
                    out.push((
                        field.clone(),
                        format!(
                            "a distractor at {p:?} overlaps the evaluation block position {q:?}"
                        ),
                    ));
                }
            }
            for (j, ((_, other), od)) in placed.iter().zip(&self.distractors).enumerate().take(i) {
                if query::intersection_test(at, &shape, other, &shrunk(od.half_extents))
                    .map(|r| r.intersecting)
                    .unwrap_or(false)
                {
                    out.push((field.clone(), format!("overlaps distractors[{j}]")));
                }
            }
        }
        // Every block must fit between the open fingers, at the largest size variation draws.
        let open = self.robot.control.gripper_open_width;
        let grow = self
            .scene
            .variation
            .as_ref()
            .and_then(|v| v.block_scale)
            .map_or(1.0, |[_, hi]| hi);
        for (i, b) in self.blocks.iter().enumerate() {
            let width = 2.0 * b.half_extents[0].min(b.half_extents[1]) * grow;
            if width > open - 0.005 {
                let field = if grow > 1.0 {
                    "variation.block_scale".to_string()
                } else {
                    format!("blocks[{i}].scale")
                };
                out.push((
                    field,
                    format!(
                        "block `{}` would be {width:.3} m across its narrow side: expected less than the open gripper ({open} m) minus 5 mm",
                        self.scene.blocks[i].name
                    ),
                ));
            }
        }
        // Variation distractors: their files must be blocks, and no spot of the region may put
        // one inside the desk.
        if let Some(v) = self
            .scene
            .variation
            .as_ref()
            .and_then(|v| v.distractors.as_ref())
        {
            let mut half = [0.0f32; 3];
            for (k, u) in v.urdf.iter().enumerate() {
                match block_box(&self.scene, u) {
                    Ok(h) => {
                        for (a, b) in half.iter_mut().zip(h) {
                            *a = a.max(b);
                        }
                    }
                    Err(e) => out.push((format!("variation.distractors.urdf[{k}]"), e.to_string())),
                }
            }
            let r = &v.region;
            let centre = Vector::new(
                0.5 * (r.min[0] + r.max[0]),
                0.5 * (r.min[1] + r.max[1]),
                0.5 * (r.min[2] + r.max[2]),
            );
            let reach = half[0].hypot(half[1]);
            let sweep = Cuboid::new(
                Vector::new(
                    0.5 * (r.max[0] - r.min[0]) + reach,
                    0.5 * (r.max[1] - r.min[1]) + reach,
                    0.5 * (r.max[2] - r.min[2]) + half[2],
                )
                .map(|e| e - 0.002),
            );
            if let Some(link) = hits(&Pose::from_translation(centre), &sweep) {
                out.push((
                    "variation.distractors.region".to_string(),
                    format!("a distractor drawn in this region can land inside the desk (link `{link}`): expected a free area of a surface"),
                ));
            }
        }
        // At the neutral pose no part of the robot may be in the desk: a base placed inside it
        // is the usual cause.
        'links: for (link, hs) in &self.robot_urdf.colliders {
            for h in hs {
                let Some(c) = self.phys.colliders.get(*h) else {
                    continue;
                };
                if let Some(desk_link) = hits(c.position(), c.shape()) {
                    out.push((
                        "robot.base_position".to_string(),
                        format!(
                            "with the base at {:?} the robot's `{link}` is inside the desk (link `{desk_link}`) in the neutral pose",
                            self.scene.robot.base_position
                        ),
                    ));
                    break 'links;
                }
            }
        }
        out
    }

    /// The world pose of every body, named for a transform tree: `robot/LINK`, `desk/LINK`
    /// `block/NAME` and `distractor/NAME`, in a fixed order (robot links, desk links, blocks,
    /// distractors, each in scene order).
    pub fn body_poses(&self) -> Vec<(String, Pose)> {
        let mut out = Vec::new();
        for (prefix, u) in [("robot", &self.robot_urdf), ("desk", &self.desk.urdf)] {
            for (link, body) in &u.bodies {
                out.push((
                    format!("{prefix}/{link}"),
                    *self.phys.bodies[*body].position(),
                ));
            }
        }
        for (b, cfg) in self.blocks.iter().zip(&self.scene.blocks) {
            out.push((
                format!("block/{}", cfg.name),
                *self.phys.bodies[b.body].position(),
            ));
        }
        for (b, cfg) in self.distractors.iter().zip(&self.scene.distractors) {
            out.push((
                format!("distractor/{}", cfg.name),
                *self.phys.bodies[b.body].position(),
            ));
        }
        out
    }

    /// Every visual of the world at its current pose, lights coloured by their state, the
    /// desk's woods in the scene's colours, and the floor (CALVIN's grey and white checker).
    pub fn visuals(&self) -> Vec<PlacedVisual> {
        let d = &self.scene.desk;
        let lights = &d.lights;
        let front_links = [
            self.desk_child_link(&d.parts.door_joint),
            self.desk_child_link(&d.parts.drawer_joint),
        ];
        let mut out = vec![PlacedVisual {
            geometry: VisualGeometry::Box([8.0, 8.0, 0.01]),
            world_from_visual: Pose::from_translation(Vector::new(0.0, 0.0, -0.005)),
            rgba: [1.0; 4],
            finish: Finish::Checker,
        }];
        let all = self
            .robot_urdf
            .visuals
            .iter()
            .map(|v| (v, false))
            .chain(self.desk.urdf.visuals.iter().map(|v| (v, true)))
            .chain(self.block_visuals.iter().map(|v| (v, false)));
        for ((body, v), is_desk) in all {
            let mut rgba = v.rgba;
            let mut finish = Finish::Plain;
            if is_desk {
                let light = |on: bool, on_rgb: [f32; 3]| if on { on_rgb } else { lights.off };
                let rgb = if v.link == lights.led_link {
                    light(self.lights.led, lights.led_on)
                } else if v.link == lights.bulb_link {
                    light(self.lights.bulb, lights.bulb_on)
                } else if front_links
                    .iter()
                    .any(|l| l.as_deref() == Some(v.link.as_str()))
                {
                    finish = Finish::Wood;
                    d.front_color
                } else if v.material.as_deref() == Some("wood") {
                    finish = Finish::Wood;
                    d.color
                } else {
                    [rgba[0], rgba[1], rgba[2]]
                };
                rgba = [rgb[0], rgb[1], rgb[2], rgba[3]];
            }
            out.push(PlacedVisual {
                geometry: v.geometry.clone(),
                world_from_visual: *self.phys.bodies[*body].position() * v.body_from_visual,
                rgba,
                finish,
            });
        }
        out
    }

    fn desk_child_link(&self, joint: &str) -> Option<String> {
        self.desk
            .urdf
            .joints
            .get(joint)
            .and_then(|h| self.phys.multibody_joints.get(*h))
            .and_then(|(mb, l)| mb.link(l).map(|l| l.rigid_body_handle()))
            .and_then(|rb| {
                self.desk
                    .urdf
                    .bodies
                    .iter()
                    .find(|(_, b)| **b == rb)
                    .map(|(n, _)| n.clone())
            })
    }

    /// A hash of every body pose and velocity, every joint coordinate and the controller and
    /// light state: equal hashes mean bit-identical states.
    pub fn state_hash(&self) -> u64 {
        let mut h = crate::hash::Fnv1a::default();
        for (_, b) in self.phys.bodies.iter() {
            let p = b.position();
            h.floats(&p.translation.to_array());
            h.floats(&p.rotation.to_array());
            h.floats(&b.linvel().to_array());
            h.floats(&b.angvel().to_array());
        }
        h.floats(&self.robot_obs());
        h.floats(&self.scene_obs());
        h.floats(&self.robot.target_position.to_array());
        h.floats(&self.robot.target_euler);
        h.bytes(&[
            self.lights.led as u8,
            self.lights.bulb as u8,
            self.lights.button_was_pressed as u8,
        ]);
        h.finish()
    }
}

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
