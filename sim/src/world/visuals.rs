//! The world as a renderer and a recording see it: placed visuals and named body poses.

use super::*;

impl World {
    /// The world pose of every URDF link and movable body, named for a transform tree:
    /// `robot/LINK`, `desk/LINK`, `block/NAME` and `distractor/NAME`, in a fixed order (robot
    /// links, desk links, each by name; blocks, distractors, each in scene order). Links welded
    /// to a body (the hand, the LED) and frame-only links (the TCP) are placed through their
    /// body.
    pub fn body_poses(&self) -> Vec<(String, Pose)> {
        let mut out = Vec::new();
        for (prefix, u) in [("robot", &self.robot_urdf), ("desk", &self.desk.urdf)] {
            for (link, (body_link, body_from_link)) in &u.frames {
                out.push((
                    format!("{prefix}/{link}"),
                    *self.phys.bodies[u.bodies[body_link]].position() * *body_from_link,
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
            fixed: true,
            moving: false,
        }];
        let all = self
            .robot_urdf
            .visuals
            .iter()
            .map(|v| (v, Owner::Robot))
            .chain(self.desk.urdf.visuals.iter().map(|v| (v, Owner::Desk)))
            .chain(self.block_visuals.iter().map(|v| (v, Owner::Block)));
        for ((body, v), owner) in all {
            let is_desk = owner == Owner::Desk;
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
            let b = &self.phys.bodies[*body];
            let fixed = b.is_fixed();
            let fast = b.linvel().length() >= RESTING_SPEED || b.angvel().length() >= RESTING_SPIN;
            out.push(PlacedVisual {
                geometry: v.geometry.clone(),
                world_from_visual: *b.position() * v.body_from_visual,
                rgba,
                finish,
                fixed,
                moving: !fixed && (owner == Owner::Robot || fast),
            });
        }
        out
    }

    pub(crate) fn desk_child_link(&self, joint: &str) -> Option<String> {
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
}

/// Whose visual: the robot's, the desk's, a block's or distractor's.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Owner {
    Robot,
    Desk,
    Block,
}
