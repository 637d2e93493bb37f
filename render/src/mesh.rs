//! Triangle meshes of the primitive shapes, with per-vertex normals.

use bytemuck::{Pod, Zeroable};

/// One vertex: position and normal.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct Vertex {
    /// Position.
    pub position: [f32; 3],
    /// Unit normal.
    pub normal: [f32; 3],
}

/// An indexed triangle mesh (counter-clockwise triangles seen from outside).
#[derive(Debug, Clone, Default)]
pub struct MeshData {
    /// Vertices.
    pub vertices: Vec<Vertex>,
    /// Triangle indices.
    pub indices: Vec<u32>,
}

impl MeshData {
    fn push(&mut self, position: [f32; 3], normal: [f32; 3]) -> u32 {
        self.vertices.push(Vertex { position, normal });
        (self.vertices.len() - 1) as u32
    }

    /// A unit cube centred at the origin (extent 1 on every axis).
    pub fn unit_box() -> MeshData {
        let mut m = MeshData::default();
        for axis in 0..3 {
            for sign in [-1.0f32, 1.0] {
                let mut n = [0.0; 3];
                n[axis] = sign;
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                let mut corners = Vec::new();
                for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                    let mut p = [0.0f32; 3];
                    p[axis] = 0.5 * sign;
                    p[u] = 0.5 * a;
                    p[v] = 0.5 * b;
                    corners.push(m.push(p, n));
                }
                let (i0, i1, i2, i3) = (corners[0], corners[1], corners[2], corners[3]);
                if sign > 0.0 {
                    m.indices.extend_from_slice(&[i0, i1, i2, i0, i2, i3]);
                } else {
                    m.indices.extend_from_slice(&[i0, i2, i1, i0, i3, i2]);
                }
            }
        }
        m
    }

    /// A cylinder of radius 1 and length 1 along z, centred at the origin.
    pub fn unit_cylinder(segments: u32) -> MeshData {
        let mut m = MeshData::default();
        let ring = |i: u32| {
            let a = std::f32::consts::TAU * i as f32 / segments as f32;
            (a.cos(), a.sin())
        };
        for i in 0..segments {
            let (c0, s0) = ring(i);
            let (c1, s1) = ring(i + 1);
            let a = m.push([c0, s0, -0.5], [c0, s0, 0.0]);
            let b = m.push([c1, s1, -0.5], [c1, s1, 0.0]);
            let c = m.push([c1, s1, 0.5], [c1, s1, 0.0]);
            let d = m.push([c0, s0, 0.5], [c0, s0, 0.0]);
            m.indices.extend_from_slice(&[a, b, c, a, c, d]);
        }
        for (z, nz) in [(0.5f32, 1.0f32), (-0.5, -1.0)] {
            let centre = m.push([0.0, 0.0, z], [0.0, 0.0, nz]);
            for i in 0..segments {
                let (c0, s0) = ring(i);
                let (c1, s1) = ring(i + 1);
                let a = m.push([c0, s0, z], [0.0, 0.0, nz]);
                let b = m.push([c1, s1, z], [0.0, 0.0, nz]);
                if nz > 0.0 {
                    m.indices.extend_from_slice(&[centre, a, b]);
                } else {
                    m.indices.extend_from_slice(&[centre, b, a]);
                }
            }
        }
        m
    }

    /// A sphere of radius 1 (or a capsule: two hemispheres of `radius` joined by a cylinder of
    /// `length` along z, when `length` > 0).
    pub fn capsule(radius: f32, length: f32, stacks: u32, slices: u32) -> MeshData {
        let mut m = MeshData::default();
        let half = length / 2.0;
        // Rings from the north pole to the south pole; the equator ring is doubled for a capsule.
        let mut rings = Vec::new();
        for i in 0..=stacks {
            let phi = std::f32::consts::PI * i as f32 / stacks as f32;
            let z_off = if i * 2 <= stacks { half } else { -half };
            rings.push((phi, z_off));
            if length > 0.0 && i * 2 == stacks {
                rings.push((phi, -half));
            }
        }
        let cols = slices + 1;
        for (phi, z_off) in &rings {
            for j in 0..=slices {
                let theta = std::f32::consts::TAU * j as f32 / slices as f32;
                let n = [phi.sin() * theta.cos(), phi.sin() * theta.sin(), phi.cos()];
                m.push([radius * n[0], radius * n[1], radius * n[2] + z_off], n);
            }
        }
        for r in 0..(rings.len() as u32 - 1) {
            for j in 0..slices {
                let a = r * cols + j;
                let b = a + cols;
                m.indices.extend_from_slice(&[a, b, a + 1, a + 1, b, b + 1]);
            }
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_outward(m: &MeshData) {
        for t in m.indices.chunks(3) {
            let p = [t[0], t[1], t[2]].map(|i| glam::Vec3::from(m.vertices[i as usize].position));
            let n = (p[1] - p[0]).cross(p[2] - p[0]);
            if n.length() < 1e-6 {
                continue;
            }
            let centroid = (p[0] + p[1] + p[2]) / 3.0;
            assert!(n.dot(centroid) > 0.0, "inward triangle {t:?}");
        }
    }

    #[test]
    fn primitives_wind_outward() {
        check_outward(&MeshData::unit_box());
        check_outward(&MeshData::unit_cylinder(16));
        check_outward(&MeshData::capsule(1.0, 0.0, 8, 16));
        check_outward(&MeshData::capsule(0.5, 1.0, 8, 16));
        assert_eq!(MeshData::unit_box().indices.len(), 36);
    }
}
