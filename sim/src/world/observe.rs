//! What is read off the world: CALVIN's observation vectors, contact snapshots, state hashes.

use super::*;

impl World {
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

    /// CALVIN's `robot_obs` (spec 3.1); the TCP fields as CALVIN reports them, from before
    /// the last physics step ([`Robot::observed_tcp`]).
    pub fn robot_obs(&self) -> [f32; ROBOT_OBS_LEN] {
        let tcp = self.robot.observed_tcp();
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

    /// What the colliders touch, by owner, leaving out owners of the body `skip` (the robot's
    /// own links for the robot's contacts). Owners are looked up before the distance query:
    /// the pairs between the robot's own links were nine tenths of the queries a snapshot
    /// made (fingers against each other, the arm's cylinders), all thrown away afterwards.
    pub(crate) fn contacts_of(
        &self,
        colliders: &[ColliderHandle],
        skip: Option<&BodyRef>,
    ) -> ContactSet {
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
                let Some(owner) = self.owners.get(&other) else {
                    continue;
                };
                if skip == Some(&owner.body) || out.contains(owner) {
                    continue;
                }
                // The exact distance between the two shapes where they are now. The narrow
                // phase's manifold points can be stale: a block resting still on the shelf
                // kept points 1.0-1.6 mm away while the shapes touched (0 mm, 5 µm deep),
                // and so "touched nothing".
                let (a, b) = (&self.phys.colliders[c], &self.phys.colliders[other]);
                let touching = query::distance(a.position(), a.shape(), b.position(), b.shape())
                    .map(|d| d.distance < threshold)
                    .unwrap_or(false);
                if touching {
                    out.insert(owner.clone());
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
        let robot_contacts = self.contacts_of(&robot_cols, Some(&BodyRef::Robot));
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
                    contacts: self.contacts_of(&cols, None),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Action;

    /// What `collider` touches, by brute force: the exact distance to every other collider
    /// of the world with an owner, with no help from the narrow phase.
    fn touched_by_brute_force(world: &World, collider: ColliderHandle) -> ContactSet {
        use rapier3d::parry::query;
        let threshold = world.scene.physics.contact_distance;
        let a = &world.phys.colliders[collider];
        world
            .phys
            .colliders
            .iter()
            .filter(|(h, _)| *h != collider)
            .filter_map(|(h, b)| {
                let owner = world.owners.get(&h)?;
                let d = query::distance(a.position(), a.shape(), b.position(), b.shape()).ok()?;
                (d.distance < threshold).then(|| owner.clone())
            })
            .collect()
    }

    #[test]
    fn snapshot_contacts_are_what_a_brute_force_search_finds() {
        let scene = Scene::load("D").expect("bundled scene");
        let (mut robot_touches, mut block_touches) = (0, 0);
        for seed in 0..3 {
            let mut world = World::new(&scene).expect("world");
            world.reset_random(seed).expect("reset");
            for i in 0..150 {
                // Down toward the desk and its blocks while sweeping, the gripper toggling.
                let t = i as f32 * 0.07 + seed as f32;
                let grip = if (i / 40) % 2 == 0 { 1.0 } else { -1.0 };
                world.step(&Action::CartesianRel([
                    t.sin() * 0.6,
                    (t * 0.7).cos() * 0.6,
                    -0.4,
                    0.0,
                    0.0,
                    0.0,
                    grip,
                ]));
                let snap = world.snapshot();
                let robot: ContactSet = world
                    .robot_urdf
                    .colliders
                    .values()
                    .flatten()
                    .flat_map(|&c| touched_by_brute_force(&world, c))
                    .filter(|c| c.body != BodyRef::Robot)
                    .collect();
                assert_eq!(snap.robot_contacts, robot, "seed {seed}, step {i}: robot");
                robot_touches += robot.len();
                for (b, block) in world.blocks.iter().zip(&snap.blocks) {
                    let found: ContactSet = world.phys.bodies[b.body]
                        .colliders()
                        .iter()
                        .flat_map(|&c| touched_by_brute_force(&world, c))
                        .collect();
                    assert_eq!(
                        block.contacts, found,
                        "seed {seed}, step {i}: {}",
                        block.name
                    );
                    block_touches += found.len();
                }
            }
        }
        // Not a comparison of empty sets: the robot reached the desk and the blocks rested.
        assert!(
            robot_touches > 0 && block_touches > 0,
            "{robot_touches} {block_touches}"
        );
    }
}
