//! The layout's geometry checked on a built world: eval positions inside the desk or
//! overlapping, a robot inside the desk. Part of scene validation (`crate::validate`).

use rapier3d::math::Pose;
use rapier3d::prelude::*;

use crate::math::quat_from_euler;
use crate::world::block_box;
use crate::World;

impl World {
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
                // Each block as a reset puts it there: its own size, 2 mm smaller, lifted by
                // its rest lift (a block scaled by [variation] rests higher or lower than the
                // spot, which is for CALVIN's size).
                let inside = self.blocks.iter().find_map(|b| {
                    let h = b.half_extents.map(|e| e - 0.002);
                    let lifted = [p[0], p[1], p[2] + b.rest_lift];
                    hits(&pose(lifted), &Cuboid::new(Vector::new(h[0], h[1], h[2])))
                });
                if let Some(link) = inside {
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
}
