//! Seeded variation of a scene (`[variation]`, `eval --vary`): block shades and sizes, desk
//! colours, light, fixed-camera jitter and distractor blocks, drawn from one seed in a fixed
//! order so that the same seed gives the same scene on every machine.

use crate::scene::*;

impl Scene {
    /// The scene as variation `seed` shows it (colours, light, fixed camera poses drawn from
    /// `[variation]`); the scene itself when it declares none. The same seed gives the same
    /// scene on every machine.
    pub fn varied(&self, seed: u64) -> Scene {
        use rand::{Rng, SeedableRng};
        let mut out = self.clone();
        let Some(v) = &self.variation else {
            return out;
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        // Draws in a fixed order: blocks, desk, light, cameras (by name).
        for b in &mut out.blocks {
            let f = if v.block_shade > 0.0 {
                rng.gen_range(1.0 - v.block_shade..=1.0 + v.block_shade)
            } else {
                1.0
            };
            b.color = b.color.map(|c| (c * f).clamp(0.0, 1.0));
        }
        if !v.desk_colors.is_empty() {
            let [body, front] = v.desk_colors[rng.gen_range(0..v.desk_colors.len())];
            out.desk.color = body;
            out.desk.front_color = front;
        }
        if v.light_angle_deg > 0.0 {
            let axis = rapier3d::math::Vector::new(
                rng.gen_range(-1.0f32..=1.0),
                rng.gen_range(-1.0f32..=1.0),
                rng.gen_range(-1.0f32..=1.0),
            );
            let angle = rng
                .gen_range(-v.light_angle_deg..=v.light_angle_deg)
                .to_radians();
            if let Some(axis) = axis.try_normalize() {
                let turn = rapier3d::math::Rotation::from_axis_angle(axis, angle);
                let l = rapier3d::math::Vector::from(out.lighting.toward_light);
                out.lighting.toward_light = (turn * l).to_array();
            }
        }
        if let Some([lo, hi]) = v.ambient {
            out.lighting.ambient = if hi > lo { rng.gen_range(lo..=hi) } else { lo };
        }
        if v.camera_shift > 0.0 {
            let d = v.camera_shift;
            for cam in out.cameras.values_mut() {
                for p in [&mut cam.eye, &mut cam.target].into_iter().flatten() {
                    for c in p.iter_mut() {
                        *c += rng.gen_range(-d..=d);
                    }
                }
            }
        }
        if let Some([lo, hi]) = v.block_scale {
            for b in &mut out.blocks {
                b.scale *= if hi > lo { rng.gen_range(lo..=hi) } else { lo };
            }
        }
        if let Some(d) = &v.distractors {
            out.distractors.extend(self.draw_distractors(d, &mut rng));
        }
        out
    }

    /// Distractors for one variation: each centre drawn in the region until it keeps the
    /// clearance from the evaluation positions and the distractors placed so far.
    fn draw_distractors(
        &self,
        d: &DistractorVariation,
        rng: &mut impl rand::Rng,
    ) -> Vec<DistractorConfig> {
        let [lo, hi] = d.count;
        let n = if hi > lo { rng.gen_range(lo..=hi) } else { lo };
        let mut taken: Vec<[f32; 3]> = self.distractors.iter().map(|x| x.position).collect();
        if let Some(e) = &self.eval {
            taken.extend([e.table[0], e.table[1], e.slider_left, e.slider_right]);
        }
        let mut out = Vec::new();
        for k in 0..n {
            let urdf = d.urdf[rng.gen_range(0..d.urdf.len())].clone();
            let color = d.colors[rng.gen_range(0..d.colors.len())];
            let yaw = rng.gen_range(-std::f32::consts::PI..=std::f32::consts::PI);
            let r = &d.region;
            for _ in 0..100 {
                let p = [0, 1, 2].map(|i| {
                    if r.max[i] > r.min[i] {
                        rng.gen_range(r.min[i]..=r.max[i])
                    } else {
                        r.min[i]
                    }
                });
                let clear = taken
                    .iter()
                    .all(|q| (p[0] - q[0]).hypot(p[1] - q[1]) >= d.clearance);
                if clear {
                    taken.push(p);
                    out.push(DistractorConfig {
                        name: format!("varied{k}"),
                        urdf,
                        color,
                        position: p,
                        yaw,
                        mass: default_block_mass(),
                        friction: default_block_friction(),
                        scale: 1.0,
                    });
                    break;
                }
            }
        }
        out
    }
}
