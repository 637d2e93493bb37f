//! Questions about the desk's shape where it is now, for planners that must not hard-code a
//! desk: a link's collision boxes, and the first desk surface along a ray.

use rapier3d::parry::query::Ray;

use super::*;

/// An axis-aligned box in the world frame (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldBox {
    /// The lowest corner.
    pub min: [f32; 3],
    /// The highest corner.
    pub max: [f32; 3],
}

/// Where a ray meets the desk.
#[derive(Debug, Clone, PartialEq)]
pub struct DeskHit {
    /// Distance from the ray's origin along its (unit) direction, m.
    pub distance: f32,
    /// The point hit.
    pub point: [f32; 3],
    /// The desk link whose collider it hit.
    pub link: String,
}

impl World {
    /// The world-frame bounding boxes of desk link `link`'s colliders, where the link is now
    /// (empty for a link without colliders or a name the desk lacks).
    pub fn desk_link_boxes(&self, link: &str) -> Vec<WorldBox> {
        self.desk
            .urdf
            .colliders
            .get(link)
            .into_iter()
            .flatten()
            .filter_map(|h| self.phys.colliders.get(*h))
            .map(|c| {
                let b = c.compute_aabb();
                WorldBox {
                    min: b.mins.to_array(),
                    max: b.maxs.to_array(),
                }
            })
            .collect()
    }

    /// The desk link that carries frame `frame` (a frame-only link such as `door_handle` is
    /// carried by the door's `slide_link`), or `None` when the desk has no such frame.
    pub fn desk_frame_link(&self, frame: &str) -> Option<&str> {
        self.desk
            .urdf
            .frames
            .get(frame)
            .map(|(link, _)| link.as_str())
    }

    /// The first desk collider (any link, as it is now) a ray from `origin` along `dir` meets
    /// within `max` m (a ray starting inside a collider meets its boundary on the way out).
    /// `dir` need not be unit length.
    pub fn desk_ray(&self, origin: [f32; 3], dir: [f32; 3], max: f32) -> Option<DeskHit> {
        self.desk_ray_among(None, origin, dir, max)
    }

    /// Like [`World::desk_ray`], against the colliders of desk link `link` only (the fixed
    /// `base_link`, say, whatever the door and drawer are doing).
    pub fn desk_link_ray(
        &self,
        link: &str,
        origin: [f32; 3],
        dir: [f32; 3],
        max: f32,
    ) -> Option<DeskHit> {
        self.desk_ray_among(Some(link), origin, dir, max)
    }

    fn desk_ray_among(
        &self,
        only: Option<&str>,
        origin: [f32; 3],
        dir: [f32; 3],
        max: f32,
    ) -> Option<DeskHit> {
        let d = Vector::from(dir);
        let len = d.length();
        if !len.is_finite() || len <= 0.0 {
            return None;
        }
        let ray = Ray::new(Vector::from(origin), d / len);
        let mut best: Option<(f32, &str)> = None;
        for (link, handles) in &self.desk.urdf.colliders {
            if only.is_some_and(|o| o != link) {
                continue;
            }
            for h in handles {
                let Some(c) = self.phys.colliders.get(*h) else {
                    continue;
                };
                if let Some(t) = c.shape().cast_ray(c.position(), &ray, max, false) {
                    if best.is_none_or(|(b, _)| t < b) {
                        best = Some((t, link.as_str()));
                    }
                }
            }
        }
        best.map(|(t, link)| DeskHit {
            distance: t,
            point: ray.point_at(t).to_array(),
            link: link.to_string(),
        })
    }
}
