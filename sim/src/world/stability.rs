//! Blow-up detection: after every control step the world is checked for states no real play
//! table reaches. A solver that went unstable (too stiff a scene, slamming actions) does not
//! then score silently on NaN or on a block thrown across the room: the evaluation ends that
//! chain (a rollout stops) with the step and the body named.

use super::*;

/// The thresholds of [`World::check_stable`], with their defaults. The scripted expert's 1000
/// chains trip none of them. Uniform random relative actions sometimes do (the gripper camera
/// at 16.5 m/s in 1 of 4 chains): playtable's arm has no joint speed cap yet (CALVIN's motors
/// have one), so such a transient is a real artifact of the simulator, and it is reported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StabilityLimits {
    /// Largest linear speed of any body, m/s (default 10: five times a real Panda's top
    /// Cartesian speed; the arm moves at most 0.6 m/s under relative actions, and absolute
    /// targets jumped across the desk every step reach 8 m/s before anything breaks).
    pub max_speed: f32,
    /// Largest angular speed of any body, rad/s (default 100).
    pub max_angular_speed: f32,
    /// How far any body may be from the robot's base, m (default 5: the desk is 2 m wide).
    pub max_distance: f32,
    /// How far an arm joint may be past its limit, rad (default 0.3).
    pub max_joint_overrun: f32,
    /// How deep a moving body (robot, block, distractor) may be inside the desk or the
    /// floor, m (default 0.02: rapier's soft contacts let a hand pressing on the desk sink a
    /// few millimetres; slamming actions pushed it 4.8 cm in). Fingers squeezing into a held
    /// block are not checked: that is the gripper's contact model.
    pub max_penetration: f32,
}

impl Default for StabilityLimits {
    fn default() -> Self {
        StabilityLimits {
            max_speed: 10.0,
            max_angular_speed: 100.0,
            max_distance: 5.0,
            max_joint_overrun: 0.3,
            max_penetration: 0.02,
        }
    }
}

/// What went wrong, and where.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("unstable physics after control step {step}: {body} {what}")]
pub struct Unstable {
    /// Control steps since the world was built.
    pub step: u64,
    /// The body (`robot/panda_link7`, `block/red`, `desk/drawer_link`) or joint.
    pub body: String,
    /// What is out of bounds, with the value and the limit.
    pub what: String,
}

impl World {
    /// Checks the current state against `limits`: every body's pose and velocities finite,
    /// speeds and distance from the robot's base within bounds, arm joints within their
    /// limits plus the allowed overrun. The first problem found, in a fixed order (robot
    /// links, desk links, blocks, distractors, then joints), is returned.
    pub fn check_stable(&self, limits: &StabilityLimits) -> Result<(), Unstable> {
        let base = Vector::from(self.scene.robot.base_position);
        let fail = |body: String, what: String| Unstable {
            step: self.steps,
            body,
            what,
        };
        if let Some(message) = &self.engine_failure {
            return Err(fail(
                "physics engine".into(),
                format!("failed (rapier: {message}); the world stopped there"),
            ));
        }
        // Names are made only for a failure: this runs after every control step of an
        // evaluation, and formatting ~20 names each time was most of its cost.
        let named = self
            .robot_urdf
            .bodies
            .iter()
            .map(|(l, h)| ("robot", l.as_str(), *h))
            .chain(
                self.desk
                    .urdf
                    .bodies
                    .iter()
                    .map(|(l, h)| ("desk", l.as_str(), *h)),
            )
            .chain(
                self.blocks
                    .iter()
                    .zip(&self.scene.blocks)
                    .map(|(b, c)| ("block", c.name.as_str(), b.body)),
            )
            .chain(
                self.distractors
                    .iter()
                    .zip(&self.scene.distractors)
                    .map(|(b, c)| ("distractor", c.name.as_str(), b.body)),
            );
        for (kind, link, handle) in named {
            let name = || format!("{kind}/{link}");
            let Some(b) = self.phys.bodies.get(handle) else {
                continue;
            };
            let p = b.position();
            let (v, w) = (b.linvel(), b.angvel());
            let finite = p.translation.is_finite()
                && p.rotation.to_array().iter().all(|x| x.is_finite())
                && v.is_finite()
                && w.is_finite();
            if !finite {
                return Err(fail(name(), "has a non-finite pose or velocity".into()));
            }
            if v.length() > limits.max_speed {
                return Err(fail(
                    name(),
                    format!(
                        "moves at {:.2} m/s (limit {} m/s)",
                        v.length(),
                        limits.max_speed
                    ),
                ));
            }
            if w.length() > limits.max_angular_speed {
                return Err(fail(
                    name(),
                    format!(
                        "spins at {:.1} rad/s (limit {} rad/s)",
                        w.length(),
                        limits.max_angular_speed
                    ),
                ));
            }
            let d = (p.translation - base).length();
            if d > limits.max_distance {
                return Err(fail(
                    name(),
                    format!(
                        "is {d:.2} m from the robot's base (limit {} m)",
                        limits.max_distance
                    ),
                ));
            }
        }
        let q = self.robot.joint_positions(&self.phys);
        let c = &self.scene.robot.control;
        for (i, (name, q)) in c.arm_joints.iter().zip(q).enumerate() {
            let over = (c.ik_lower[i] - q).max(q - c.ik_upper[i]);
            if over > limits.max_joint_overrun {
                return Err(fail(
                    format!("joint {name}"),
                    format!(
                        "is at {q:.3} rad, {over:.3} rad past its limits [{}, {}] (allowed {})",
                        c.ik_lower[i], c.ik_upper[i], limits.max_joint_overrun
                    ),
                ));
            }
        }
        self.check_penetration(limits, &fail)
    }

    /// The deepest contact of a moving body with the desk or the floor against
    /// `max_penetration`.
    fn check_penetration(
        &self,
        limits: &StabilityLimits,
        fail: &dyn Fn(String, String) -> Unstable,
    ) -> Result<(), Unstable> {
        let name = |c: &ColliderHandle| {
            self.owners.get(c).map(|o| match o.body {
                BodyRef::Robot => format!("robot/{}", o.link),
                BodyRef::Desk => format!("desk/{}", o.link),
                BodyRef::Block(i) => format!("block/{}", self.scene.blocks[i].name),
                BodyRef::Distractor(i) => format!("distractor/{}", self.scene.distractors[i].name),
                BodyRef::Floor => "floor".to_string(),
            })
        };
        for pair in self.phys.narrow_phase.contact_pairs() {
            let (a, b) = (pair.collider1, pair.collider2);
            // Against the desk and the floor only: how deep the fingers squeeze into a held
            // block is the gripper's contact model (2-2.5 cm at times in the expert's play,
            // a fidelity matter), not a blow-up.
            let fixed = |c: &ColliderHandle| {
                self.owners
                    .get(c)
                    .is_some_and(|o| matches!(o.body, BodyRef::Desk | BodyRef::Floor))
            };
            if fixed(&a) == fixed(&b) {
                continue;
            }
            let deepest = pair
                .manifolds()
                .iter()
                .flat_map(|m| m.points.iter())
                .map(|p| -p.dist)
                .fold(0.0f32, f32::max);
            if deepest <= limits.max_penetration {
                continue;
            }
            // Manifold points can be stale (fingers closing on a block kept points 2-2.5 cm
            // "deep" while the shapes were not); the exact depth decides.
            let (ca, cb) = (&self.phys.colliders[a], &self.phys.colliders[b]);
            let depth = rapier3d::parry::query::contact(
                ca.position(),
                ca.shape(),
                cb.position(),
                cb.shape(),
                0.0,
            )
            .ok()
            .flatten()
            .map_or(0.0, |c| -c.dist);
            if depth > limits.max_penetration {
                let (na, nb) = (name(&a), name(&b));
                return Err(fail(
                    na.unwrap_or_else(|| "a body".into()),
                    format!(
                        "is {:.1} cm inside {} (limit {} cm)",
                        depth * 100.0,
                        nb.unwrap_or_else(|| "another body".into()),
                        limits.max_penetration * 100.0
                    ),
                ));
            }
        }
        Ok(())
    }
}
