//! What is read off the world: CALVIN's observation vectors, contact snapshots, state hashes.

use rapier3d::parry::bounding_volume::{Aabb, BoundingVolume};

use super::owners::Placed;

use super::*;

/// The distance the contact rule reads between two colliders: parry's query both ways round,
/// the smaller. For two boxes the query depends on which comes first (it measures from the
/// first box's side of the separating axis: chain 25's unstack read 1.48 mm one way and
/// 0.50 mm the other), and a contact is a pair, as pybullet's contact points are: one order
/// alone made a block touch another that did not touch it. Both readings are distances
/// between points of the two shapes, so the smaller is the nearer to the true distance.
/// `None` for a pair parry has no query for.
pub(crate) fn pair_distance(a: &Collider, b: &Collider) -> Option<f32> {
    use rapier3d::parry::query;
    let one = query::distance(a.position(), a.shape(), b.position(), b.shape()).ok()?;
    let other = query::distance(b.position(), b.shape(), a.position(), a.shape()).ok()?;
    Some(one.distance.min(other.distance))
}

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
    /// own links for the robot's contacts), among `placed`: every owned collider with its box
    /// where it is now (`Owners::placed`).
    ///
    /// Every collider whose box comes within the threshold of one of `colliders`' boxes gets
    /// parry's distance query both ways round (`pair_distance`), where everything is now
    /// (for two boxes not exact near an
    /// edge: it read a pair 0.55 mm apart as 1.25 mm; README, "Physics choices"). The narrow
    /// phase's pairs are not the candidates: they are made at the start of a physics step,
    /// before the solver moves the bodies, so a body that moved fast in the last step could
    /// touch a collider it has no pair with yet (a finger at the floor, a falling block at
    /// the floor: 17 contacts in 11 938 fast-moving steps that a search of every collider
    /// found and the pairs did not). And their manifold points can be stale: a block resting
    /// still on the shelf kept points 1.0-1.6 mm away while the shapes touched (0 mm, 5 µm
    /// deep).
    pub(crate) fn contacts_of(
        &self,
        colliders: &[ColliderHandle],
        skip: Option<&BodyRef>,
        placed: &[Placed<'_>],
    ) -> ContactSet {
        let threshold = self.scene.physics.contact_distance;
        // Twice the threshold: a box carried by a pose is computed in f32, and a wider box
        // only asks for more exact queries.
        let near: Vec<(ColliderHandle, Aabb)> = colliders
            .iter()
            .filter_map(|c| {
                let b = self.owners.placed_box(c, &self.phys.colliders)?;
                Some((*c, b.loosened(2.0 * threshold)))
            })
            .collect();
        // What is near any of them first (one test per collider of the world), then per
        // collider.
        let Some(all) = near.iter().map(|(_, b)| *b).reduce(|a, b| a.merged(&b)) else {
            return ContactSet::new();
        };
        let candidates: Vec<&Placed<'_>> = placed
            .iter()
            .filter(|p| skip != Some(&p.owner.body) && all.intersects(&p.aabb))
            .collect();
        let mut out = BTreeSet::new();
        for (c, b) in &near {
            let a = &self.phys.colliders[*c];
            for p in &candidates {
                if p.handle == *c || !b.intersects(&p.aabb) || out.contains(p.owner) {
                    continue;
                }
                let other = &self.phys.colliders[p.handle];
                if pair_distance(a, other).is_some_and(|d| d < threshold) {
                    out.insert(p.owner.clone());
                }
            }
        }
        out
    }

    /// The contact snapshot the task checks compare.
    pub fn snapshot(&self) -> Snapshot {
        let placed = self.owners.placed(&self.phys.colliders);
        let mut robot_cols = Vec::new();
        for cols in self.robot_urdf.colliders.values() {
            robot_cols.extend_from_slice(cols);
        }
        let robot_contacts = self.contacts_of(&robot_cols, Some(&BodyRef::Robot), &placed);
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
                    contacts: self.contacts_of(&cols, None, &placed),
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

    /// Block-block contacts are pairs: `i` touches `j` exactly when `j` touches `i`.
    fn assert_block_pairs_symmetric(snap: &Snapshot, at: &str) {
        for (i, block) in snap.blocks.iter().enumerate() {
            for (j, other) in snap.blocks.iter().enumerate() {
                let touches =
                    |s: &ContactSet, k: usize| s.iter().any(|c| c.body == BodyRef::Block(k));
                assert_eq!(
                    touches(&block.contacts, j),
                    touches(&other.contacts, i),
                    "{at}: blocks {i} and {j}"
                );
            }
        }
    }

    #[test]
    fn two_boxes_read_the_same_distance_both_ways_round() {
        // Chain 25 of CALVIN's list during its unstack (blue slid off red): parry's query read
        // 1.48 mm from red's side and 0.50 mm from blue's.
        use rapier3d::math::Rotation;
        use rapier3d::parry::query;
        let red = ColliderBuilder::cuboid(0.028, 0.02, 0.02)
            .position(Pose::from_parts(
                Vector::new(0.002_449_721_3, -0.111_067_13, 0.500_459_2),
                Rotation::from_xyzw(
                    -0.000_583_860_03,
                    -0.000_157_089_55,
                    0.996_708_9,
                    0.081_062_4,
                ),
            ))
            .build();
        let blue = ColliderBuilder::cuboid(0.02, 0.02, 0.02)
            .position(Pose::from_parts(
                Vector::new(0.049_825_33, -0.120_281_77, 0.459_995_66),
                Rotation::from_xyzw(1.092_589_4e-7, -1.922_152_3e-7, 0.672_395_77, 0.740_191_9),
            ))
            .build();
        let one_way = |a: &Collider, b: &Collider| {
            query::distance(a.position(), a.shape(), b.position(), b.shape())
                .expect("boxes")
                .distance
        };
        let (from_red, from_blue) = (one_way(&red, &blue), one_way(&blue, &red));
        assert!(
            from_red > 0.001 && from_blue < 0.001,
            "{from_red} {from_blue}"
        );
        for d in [pair_distance(&red, &blue), pair_distance(&blue, &red)] {
            assert_eq!(d, Some(from_blue));
        }
    }

    /// What `collider` touches, by brute force: the distance query to every other collider
    /// of the world with an owner, with no help from the narrow phase.
    fn touched_by_brute_force(world: &World, collider: ColliderHandle) -> ContactSet {
        let threshold = world.scene.physics.contact_distance;
        let a = &world.phys.colliders[collider];
        world
            .phys
            .colliders
            .iter()
            .filter(|(h, _)| *h != collider)
            .filter_map(|(h, b)| {
                let owner = world.owners.get(&h)?;
                (pair_distance(a, b)? < threshold).then(|| owner.clone())
            })
            .collect()
    }

    /// The snapshot's contacts against a search of every collider of the world; returns how
    /// many the robot and the blocks touch.
    fn compare_with_brute_force(world: &World, at: &str) -> (usize, usize) {
        let snap = world.snapshot();
        let robot: ContactSet = world
            .robot_urdf
            .colliders
            .values()
            .flatten()
            .flat_map(|&c| touched_by_brute_force(world, c))
            .filter(|c| c.body != BodyRef::Robot)
            .collect();
        assert_eq!(snap.robot_contacts, robot, "{at}: robot");
        let mut block_touches = 0;
        for (b, block) in world.blocks.iter().zip(&snap.blocks) {
            let found: ContactSet = world.phys.bodies[b.body]
                .colliders()
                .iter()
                .flat_map(|&c| touched_by_brute_force(world, c))
                .collect();
            assert_eq!(block.contacts, found, "{at}: {}", block.name);
            block_touches += found.len();
        }
        (robot.len(), block_touches)
    }

    #[test]
    fn snapshot_contacts_are_what_a_brute_force_search_finds() {
        let scene = Scene::load("D").expect("bundled scene");
        let (mut robot_touches, mut block_touches) = (0, 0);
        // A slow sweep down toward the desk and its blocks, the gripper toggling; then the
        // arm at full speed up and down, where a finger or a knocked block reaches the floor
        // or the desk within one physics step (the narrow phase's pairs, made before the
        // step, missed such contacts in these worlds: seed 15, step 71; seed 22, steps 30
        // and 125; seed 14, step 116).
        let runs: [(u64, usize, bool); 7] = [
            (0, 150, false),
            (1, 150, false),
            (2, 150, false),
            (14, 130, true),
            (15, 80, true),
            (17, 130, true),
            (22, 130, true),
        ];
        for (seed, steps, fast) in runs {
            let mut world = World::new(&scene).expect("world");
            world.reset_random(seed).expect("reset");
            for i in 0..steps {
                let action = if fast {
                    let t = i as f32 * 0.11 + seed as f32;
                    let z = if (i / 50) % 2 == 0 { -1.0 } else { 0.6 };
                    let grip = if (i / 25) % 2 == 0 { 1.0 } else { -1.0 };
                    [t.sin(), (t * 0.7).cos(), z, 0.0, 0.0, 0.3 * t.cos(), grip]
                } else {
                    let t = i as f32 * 0.07 + seed as f32;
                    let grip = if (i / 40) % 2 == 0 { 1.0 } else { -1.0 };
                    [
                        t.sin() * 0.6,
                        (t * 0.7).cos() * 0.6,
                        -0.4,
                        0.0,
                        0.0,
                        0.0,
                        grip,
                    ]
                };
                world.step(&Action::CartesianRel(action));
                world
                    .check_stable(&crate::StabilityLimits::default())
                    .expect("a stable world");
                let at = format!("seed {seed}, step {i}");
                let (r, b) = compare_with_brute_force(&world, &at);
                assert_block_pairs_symmetric(&world.snapshot(), &at);
                robot_touches += r;
                block_touches += b;
            }
        }
        // Not a comparison of empty sets: the robot reached the desk and the blocks rested.
        assert!(
            robot_touches > 0 && block_touches > 0,
            "{robot_touches} {block_touches}"
        );
    }

    #[test]
    fn two_boxes_near_an_edge_read_farther_apart_than_they_are() {
        // The ruler as it is (README, "Physics choices"): chain 25 of CALVIN's list, the step
        // its unstack check passed, blue slid past red's end and pitched in the grip. The
        // contact distance reads the pair 1.017 mm apart (both ways round); one of blue's
        // bottom corners is 0.76 mm from red. Should a parry release measure it truly,
        // verdicts move: this test says so.
        use rapier3d::math::Rotation;
        let red = Pose::from_parts(
            Vector::new(0.229_942_83, -0.120_182_4, 0.459_995_12),
            Rotation::from_xyzw(1.083_154_5e-7, -3.279_080_3e-9, 0.790_036_7, 0.613_059_5),
        );
        let blue = Pose::from_parts(
            Vector::new(0.211_767_51, -0.075_123_765, 0.501_063_7),
            Rotation::from_xyzw(0.006_854_687, -0.006_864_719, 0.784_786_34, 0.619_690_54),
        );
        let (half_red, half_blue) = (Vector::new(0.028, 0.02, 0.02), Vector::splat(0.02));
        let box_at = |half: Vector, pose: Pose| {
            ColliderBuilder::cuboid(half.x, half.y, half.z)
                .position(pose)
                .build()
        };
        let read = pair_distance(&box_at(half_blue, blue), &box_at(half_red, red)).expect("boxes");
        // A corner of blue's trailing bottom edge, and its distance to red's box (exact:
        // the point clamped into the box in red's frame).
        let corner = blue * Vector::new(-half_blue.x, -half_blue.y, -half_blue.z);
        let local = red.inverse_transform_point(corner);
        let corner_to_red = (local - local.clamp(-half_red, half_red)).length();
        let threshold = Scene::load("D").expect("scene").physics.contact_distance;
        assert!(
            corner_to_red < threshold,
            "the corner is {corner_to_red} m from red"
        );
        assert!(read > threshold, "the contact distance reads {read} m");
    }
}
