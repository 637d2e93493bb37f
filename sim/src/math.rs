//! Pose helpers in CALVIN's conventions: Euler angles are extrinsic x, then y, then z
//! (R = Rz·Ry·Rx, pybullet's `getQuaternionFromEuler`), quaternions are written (x, y, z, w).

use rapier3d::math::{Pose, Rotation, Vector};

/// The rotation of CALVIN Euler angles `[rx, ry, rz]`.
pub fn quat_from_euler(e: [f32; 3]) -> Rotation {
    let [rx, ry, rz] = e.map(f64::from);
    let (sx, cx) = (rx * 0.5).sin_cos();
    let (sy, cy) = (ry * 0.5).sin_cos();
    let (sz, cz) = (rz * 0.5).sin_cos();
    // q = qz * qy * qx
    let x = sx * cy * cz - cx * sy * sz;
    let y = cx * sy * cz + sx * cy * sz;
    let z = cx * cy * sz - sx * sy * cz;
    let w = cx * cy * cz + sx * sy * sz;
    Rotation::from_xyzw(x as f32, y as f32, z as f32, w as f32).normalize()
}

/// CALVIN Euler angles `[rx, ry, rz]` of a rotation (ry in [-π/2, π/2]).
pub fn euler_from_quat(q: Rotation) -> [f32; 3] {
    let (x, y, z, w) = (q.x as f64, q.y as f64, q.z as f64, q.w as f64);
    let sinp = 2.0 * (w * y - z * x);
    let ry = sinp.clamp(-1.0, 1.0).asin();
    let rx = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let rz = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    [rx as f32, ry as f32, rz as f32]
}

/// A pose from a URDF `<origin xyz rpy>` (URDF rpy is the same extrinsic x-y-z convention).
pub fn pose_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Pose {
    Pose::from_parts(
        Vector::new(xyz[0] as f32, xyz[1] as f32, xyz[2] as f32),
        quat_from_euler([rpy[0] as f32, rpy[1] as f32, rpy[2] as f32]),
    )
}

/// Wraps an angle into [-π, π).
pub fn wrap_angle(a: f32) -> f32 {
    let tau = std::f32::consts::TAU;
    let w = (a + std::f32::consts::PI).rem_euclid(tau) - std::f32::consts::PI;
    if w >= std::f32::consts::PI {
        w - tau
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_round_trip() {
        for e in [
            [0.1, -0.2, 0.3],
            [3.0905, -0.0291, 1.5001],
            [-1.0, 1.2, -2.5],
        ] {
            let back = euler_from_quat(quat_from_euler(e));
            for k in 0..3 {
                assert!((back[k] - e[k]).abs() < 1e-5, "{e:?} -> {back:?}");
            }
        }
    }

    #[test]
    fn euler_is_extrinsic_xyz() {
        // A 90° yaw after a 90° roll: x axis must end along +y.
        let q = quat_from_euler([
            std::f32::consts::FRAC_PI_2,
            0.0,
            std::f32::consts::FRAC_PI_2,
        ]);
        let x = q * Vector::X;
        assert!((x - Vector::Y).length() < 1e-6, "{x:?}");
        // The y axis goes to +z under the roll, and the yaw leaves z alone.
        let y = q * Vector::Y;
        assert!((y - Vector::Z).length() < 1e-6, "{y:?}");
    }

    #[test]
    fn wrap() {
        assert!((wrap_angle(3.5) - (3.5 - std::f32::consts::TAU)).abs() < 1e-6);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-6);
    }
}
