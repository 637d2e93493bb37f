//! Seeded random block layouts (spec 1.7): each block on a uniformly chosen surface, uniform
//! position in its box, uniform yaw, resampled until no two blocks touch.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::math::{Pose, Vector};
use rapier3d::parry::query;
use rapier3d::parry::shape::Cuboid;

use crate::error::{Result, SimError};
use crate::math::quat_from_euler;
use crate::scene::Scene;

/// Gap (m) kept between sampled blocks, so they do not touch after settling.
const CLEARANCE: f32 = 0.005;
/// Tries before giving up, as CALVIN.
pub const MAX_TRIES: usize = 1000;

/// One sampled block pose: surface name, position, yaw.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockPlacement {
    /// The surface it was sampled on.
    pub surface: String,
    /// Centre position.
    pub position: [f32; 3],
    /// Yaw (rad).
    pub yaw: f32,
}

/// Samples a collision-free layout for blocks of the given half extents, clear of fixed
/// `obstacles` (pose, half extents): the scene's distractors.
pub fn sample(
    scene: &Scene,
    half_extents: &[[f32; 3]],
    obstacles: &[(Pose, [f32; 3])],
    seed: u64,
) -> Result<Vec<BlockPlacement>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let names: Vec<&String> = scene.surfaces.keys().collect();
    if names.is_empty() {
        return Err(SimError::LayoutFailed(0));
    }
    for _ in 0..MAX_TRIES {
        let mut out = Vec::with_capacity(half_extents.len());
        for _ in half_extents {
            let name = names[rng.gen_range(0..names.len())];
            let s = &scene.surfaces[name];
            // x, then y, then z: `map` calls in order, so the draws are the same on every run.
            let p = [0, 1, 2].map(|k| {
                if s.max[k] > s.min[k] {
                    rng.gen_range(s.min[k]..=s.max[k])
                } else {
                    s.min[k]
                }
            });
            let yaw = rng.gen_range(-std::f32::consts::PI..=std::f32::consts::PI);
            out.push(BlockPlacement {
                surface: name.clone(),
                position: p,
                yaw,
            });
        }
        if !any_overlap(&out, half_extents) && !hits_obstacle(&out, half_extents, obstacles) {
            return Ok(out);
        }
    }
    Err(SimError::LayoutFailed(MAX_TRIES))
}

fn shape(h: &[f32; 3]) -> Cuboid {
    Cuboid::new(Vector::new(h[0] + CLEARANCE, h[1] + CLEARANCE, h[2]))
}

fn pose(b: &BlockPlacement) -> Pose {
    Pose::from_parts(Vector::from(b.position), quat_from_euler([0.0, 0.0, b.yaw]))
}

fn hits_obstacle(
    placements: &[BlockPlacement],
    half_extents: &[[f32; 3]],
    obstacles: &[(Pose, [f32; 3])],
) -> bool {
    placements.iter().zip(half_extents).any(|(b, h)| {
        obstacles.iter().any(|(at, oh)| {
            query::intersection_test(&pose(b), &shape(h), at, &shape(oh))
                .map(|r| r.intersecting)
                .unwrap_or(true)
        })
    })
}

fn any_overlap(placements: &[BlockPlacement], half_extents: &[[f32; 3]]) -> bool {
    for i in 0..placements.len() {
        for j in 0..i {
            let hit = query::intersection_test(
                &pose(&placements[i]),
                &shape(&half_extents[i]),
                &pose(&placements[j]),
                &shape(&half_extents[j]),
            )
            .map(|r| r.intersecting)
            .unwrap_or(true);
            if hit {
                return true;
            }
        }
    }
    false
}
