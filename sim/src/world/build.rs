//! Building a world from a scene: the rapier bodies, colliders and joints of the robot, the
//! desk and the blocks.

use super::*;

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
    ///
    /// The layout reset is not only for callers that use the world as built: rapier keeps
    /// contact and solver state across resets, so a chain reset from CALVIN's vectors
    /// evolves differently after this layout than straight after construction (measured: 12
    /// of the expert's first 24 chains changed without it). Every chain starts from here.
    ///
    /// Fails with every problem of the layout's geometry (`World::layout_problems`): a
    /// scene loads without building a world, so this is where those are found outside
    /// `playtable validate`.
    pub fn new(scene: &Scene) -> Result<World> {
        let world = World::new_unchecked(scene)?;
        let problems: Vec<crate::validate::Problem> = world
            .layout_problems()
            .into_iter()
            .map(|(field, message)| crate::validate::Problem {
                path: scene.path(),
                line: None,
                column: None,
                field,
                message,
            })
            .collect();
        if problems.is_empty() {
            Ok(world)
        } else {
            Err(SimError::SceneInvalid(problems))
        }
    }

    /// `World::new` without the layout's geometry checked: validation builds the world this
    /// way to list those problems itself, with their lines.
    pub(crate) fn new_unchecked(scene: &Scene) -> Result<World> {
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
            ip.num_internal_pgs_iterations = p.pgs_iterations;
            // One Coulomb cone per contact point: the simplified model lets a pinched block
            // pivot between the fingers.
            ip.friction_model = FrictionModel::Coulomb;
            // Contacts must be reported out to the snapshot distance.
            let need = 2.0 * p.contact_distance / p.length_unit;
            ip.normalized_prediction_distance = ip.normalized_prediction_distance.max(need);
        }
        let mut owners = super::owners::Owners::default();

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
            &phys.colliders,
        );

        // Robot: gravity-compensated, never asleep.
        let r = &scene.robot;
        let (rpath, rtext) = scene.read_asset(&r.urdf)?;
        let rdesc = urdf::parse(&rpath, &rtext)?;
        urdf::check_arm_chain(&rpath, &rdesc, &r.control.arm_joints)?;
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
                    &phys.colliders,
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
        let parts = &d.parts;
        urdf::check_parts_independent(
            &dpath,
            &ddesc,
            &[
                &parts.door_joint,
                &parts.drawer_joint,
                &parts.button_joint,
                &parts.switch_joint,
            ],
        )?;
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
                    &phys.colliders,
                );
            }
        }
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
            // CALVIN's button is a pybullet servo held at 0 (force 4 N), which rests exactly at
            // its target under the button's weight; a spring sags by weight / stiffness (0.75
            // mm in scene D). So the spring's rest is set that far above 0: it rests at 0.
            let (mass, weight) = phys
                .multibody_joints
                .get(desk.button)
                .and_then(|(mb, link)| {
                    let l = mb.link(link)?;
                    // Before the first step the URDF's inertial is still the body's
                    // additional mass, not yet folded into its mass.
                    let mprops = phys.bodies.get(l.rigid_body_handle())?.mass_properties();
                    let added = match mprops.additional_local_mprops.as_deref() {
                        Some(RigidBodyAdditionalMassProps::MassProps(m)) => m.mass(),
                        Some(RigidBodyAdditionalMassProps::Mass(m)) => *m,
                        None => 0.0,
                    };
                    let mass = mprops.local_mprops.mass() + added;
                    let parent = l
                        .parent_id()
                        .and_then(|p| mb.link(p))
                        .and_then(|p| phys.bodies.get(p.rigid_body_handle()))
                        .map(|b| *b.rotation())
                        .unwrap_or(Rotation::IDENTITY);
                    // The load along the joint's travel (its axis points the way a press goes).
                    let axis = parent * (l.joint().data.local_frame1.rotation * Vector::X);
                    Some((mass, mass * phys.gravity.dot(axis)))
                })
                .unwrap_or((0.0, 0.0));
            let (data, axis) = joints::data_mut(&mut phys.multibody_joints, desk.button);
            data.set_motor_model(axis, MotorModel::ForceBased);
            let rest = -weight / parts.button_stiffness.max(1e-6);
            data.set_motor_position(axis, rest, parts.button_stiffness, 20.0);
            data.set_motor_max_force(axis, parts.button_force);
            // pybullet's joint limit is a velocity-level constraint that only acts once the
            // limit is passed and corrects a fraction of the error per step; pressed by the
            // arm it gives way (9.8 mm in CALVIN's button fixture). rapier's limit is rigid
            // unless the joint is softened: its softness is a spring on the limit whose
            // stiffness is the link's projected mass times the angular frequency squared.
            if parts.button_limit_stiffness > 0.0 && mass > 0.0 {
                let omega = (parts.button_limit_stiffness / mass).sqrt();
                data.softness = SpringCoefficients {
                    natural_frequency: omega / std::f32::consts::TAU,
                    damping_ratio: 1.0,
                };
            }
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
                &phys.colliders,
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
            engine_failure: None,
            timings: Default::default(),
        };
        world.reset_random(0)?;
        Ok(world)
    }
}
