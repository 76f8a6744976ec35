//! Frame transforms between a leg's hip frame, the body frame and the world frame, and the attitude
//! conversions of Cheetah-Software's `state_estimator_lcmt` (rpy = ZYX Euler angles (roll, pitch,
//! yaw), quaternion ordered (w, x, y, z)).
//!
//! Frames: the *body* frame is the trunk frame (x forward, y left, z up); the single-rigid-body model
//! puts its origin at the CoM, so the world helpers take `com_pos_world` as the body origin. A leg's
//! *hip* frame has the body's orientation and its origin at that leg's ab/ad pivot.
//! `rot_world_body` maps body coordinates to world coordinates (upstream's `rBody` is its transpose).
use super::description::RobotDescription;
use nalgebra::{Quaternion, Rotation3, UnitQuaternion, Vector3};

/// A hip-frame point of `leg` in the body frame, m.
#[inline]
pub fn hip_to_body(robot: &RobotDescription, leg: usize, p_hip: &Vector3<f64>) -> Vector3<f64> {
    p_hip + Vector3::from(robot.abad_pivot_body_m(leg))
}

/// A body-frame point in the hip frame of `leg`, m.
#[inline]
pub fn body_to_hip(robot: &RobotDescription, leg: usize, p_body: &Vector3<f64>) -> Vector3<f64> {
    p_body - Vector3::from(robot.abad_pivot_body_m(leg))
}

/// A body-frame point in the world frame, m.
#[inline]
pub fn body_to_world(
    com_pos_world: &Vector3<f64>,
    rot_world_body: &Rotation3<f64>,
    p_body: &Vector3<f64>,
) -> Vector3<f64> {
    com_pos_world + rot_world_body * p_body
}

/// A world-frame point in the body frame, m.
#[inline]
pub fn world_to_body(
    com_pos_world: &Vector3<f64>,
    rot_world_body: &Rotation3<f64>,
    p_world: &Vector3<f64>,
) -> Vector3<f64> {
    rot_world_body.inverse_transform_vector(&(p_world - com_pos_world))
}

/// A hip-frame point of `leg` in the world frame, m.
#[inline]
pub fn hip_to_world(
    robot: &RobotDescription,
    leg: usize,
    com_pos_world: &Vector3<f64>,
    rot_world_body: &Rotation3<f64>,
    p_hip: &Vector3<f64>,
) -> Vector3<f64> {
    body_to_world(
        com_pos_world,
        rot_world_body,
        &hip_to_body(robot, leg, p_hip),
    )
}

/// A world-frame point in the hip frame of `leg`, m (for example a stance foot, for the IK).
#[inline]
pub fn world_to_hip(
    robot: &RobotDescription,
    leg: usize,
    com_pos_world: &Vector3<f64>,
    rot_world_body: &Rotation3<f64>,
    p_world: &Vector3<f64>,
) -> Vector3<f64> {
    body_to_hip(
        robot,
        leg,
        &world_to_body(com_pos_world, rot_world_body, p_world),
    )
}

/// Velocity of a point relative to the (moving) body frame, in body = hip coordinates, m/s: what
/// `v = J qd` must produce. `foot_pos_body` is the point in the body frame, `foot_vel_world` its
/// world velocity; the body moves with `com_vel_world` and `omega_body`.
/// v_rel = R^T (v_foot - v_com) - omega_body x p_body.
#[inline]
pub fn foot_vel_world_to_hip(
    rot_world_body: &Rotation3<f64>,
    com_vel_world: &Vector3<f64>,
    omega_body: &Vector3<f64>,
    foot_pos_body: &Vector3<f64>,
    foot_vel_world: &Vector3<f64>,
) -> Vector3<f64> {
    rot_world_body.inverse_transform_vector(&(foot_vel_world - com_vel_world))
        - omega_body.cross(foot_pos_body)
}

/// The world velocity of a point that moves with `foot_vel_hip` relative to the body (inverse of
/// [`foot_vel_world_to_hip`]), m/s.
#[inline]
pub fn foot_vel_hip_to_world(
    rot_world_body: &Rotation3<f64>,
    com_vel_world: &Vector3<f64>,
    omega_body: &Vector3<f64>,
    foot_pos_body: &Vector3<f64>,
    foot_vel_hip: &Vector3<f64>,
) -> Vector3<f64> {
    com_vel_world + rot_world_body * (foot_vel_hip + omega_body.cross(foot_pos_body))
}

/// The heading of `rot_world_body`: the angle of the trunk's x axis about the world's z from the
/// world's x, rad, in (-pi, pi] (the ZYX yaw but at gimbal lock). The controller plays a plan
/// turned to the heading at the jump's start, and the judge measures the run in that frame.
#[inline]
pub fn heading_rad(rot_world_body: &Rotation3<f64>) -> f64 {
    let x = rot_world_body * Vector3::x();
    x.y.atan2(x.x)
}

/// R_world_body = Rz(yaw) Ry(pitch) Rx(roll) from rpy = (roll, pitch, yaw), rad.
#[inline]
pub fn rot_world_body_from_rpy(rpy: &Vector3<f64>) -> Rotation3<f64> {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    #[rustfmt::skip]
    let m = nalgebra::Matrix3::new(
        cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
        sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
        -sp,     cp * sr,                cp * cr,
    );
    Rotation3::from_matrix_unchecked(m)
}

/// The ZYX angles (roll, pitch, yaw) of `rot_world_body`, rad: roll, yaw in (-pi, pi], pitch in
/// [-pi/2, pi/2]. At pitch = +-pi/2 (gimbal lock) roll is set to 0 and yaw carries the rest.
pub fn rpy_from_rot_world_body(rot_world_body: &Rotation3<f64>) -> Vector3<f64> {
    let m = rot_world_body.matrix();
    let sp = (-m[(2, 0)]).clamp(-1.0, 1.0);
    let pitch = sp.asin();
    let cp = m[(2, 1)].hypot(m[(2, 2)]);
    if cp > 1e-12 {
        Vector3::new(
            m[(2, 1)].atan2(m[(2, 2)]),
            pitch,
            m[(1, 0)].atan2(m[(0, 0)]),
        )
    } else {
        // R = Rz(yaw) Ry(+-pi/2): the (0,1), (1,1) entries give yaw -+ roll; take roll = 0.
        Vector3::new(0.0, pitch, (-m[(0, 1)]).atan2(m[(1, 1)]))
    }
}

/// Upstream's quaternion order (w, x, y, z) of `rot_world_body`, with w >= 0.
pub fn quat_wxyz_from_rot_world_body(rot_world_body: &Rotation3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(rot_world_body);
    let q = if q.w < 0.0 {
        -q.into_inner()
    } else {
        q.into_inner()
    };
    [q.w, q.i, q.j, q.k]
}

/// A quaternion (w, x, y, z) that is not a rotation.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("quaternion (w, x, y, z) = {quat_wxyz:?} is not finite or not of unit norm (norm {norm})")]
pub struct QuaternionError {
    pub quat_wxyz: [f64; 4],
    pub norm: f64,
}

/// `rot_world_body` from upstream's quaternion (w, x, y, z). The quaternion must be finite with a norm
/// within 1e-3 of 1 (float32 on the wire); it is then normalised.
pub fn rot_world_body_from_quat_wxyz(
    quat_wxyz: &[f64; 4],
) -> Result<Rotation3<f64>, QuaternionError> {
    let [w, x, y, z] = *quat_wxyz;
    let q = Quaternion::new(w, x, y, z);
    let norm = q.norm();
    if !(norm.is_finite() && (norm - 1.0).abs() < 1e-3) {
        return Err(QuaternionError {
            quat_wxyz: *quat_wxyz,
            norm,
        });
    }
    Ok(UnitQuaternion::from_quaternion(q).to_rotation_matrix())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rpy_matches_nalgebra_and_round_trips() {
        for &(r, p, y) in &[(0.1, -0.4, 2.5), (-2.9, 1.2, -0.3), (0.0, 0.0, 0.0)] {
            let rpy = Vector3::new(r, p, y);
            let m = rot_world_body_from_rpy(&rpy);
            let n = Rotation3::from_euler_angles(r, p, y);
            assert!((m.matrix() - n.matrix()).norm() < 1e-15);
            assert!((rpy_from_rot_world_body(&m) - rpy).norm() < 1e-12);
            let q = quat_wxyz_from_rot_world_body(&m);
            let back = rot_world_body_from_quat_wxyz(&q).unwrap();
            assert!((back.matrix() - m.matrix()).norm() < 1e-14);
        }
    }

    #[test]
    fn heading_is_the_yaw_whatever_the_pitch_and_roll() {
        for (roll, pitch, yaw) in [(0.3, -0.4, 2.5), (-0.2, 1.2, -3.0), (0.0, -1.5, 0.7)] {
            let r = rot_world_body_from_rpy(&Vector3::new(roll, pitch, yaw));
            assert!(
                (heading_rad(&r) - yaw).abs() < 1e-12,
                "{roll} {pitch} {yaw}"
            );
        }
    }

    #[test]
    fn bad_quaternion_is_refused() {
        assert!(rot_world_body_from_quat_wxyz(&[0.0; 4]).is_err());
        assert!(rot_world_body_from_quat_wxyz(&[f64::NAN, 0.0, 0.0, 0.0]).is_err());
    }

    #[test]
    fn hip_world_round_trip() {
        let robot = RobotDescription::builtin("mini-cheetah").unwrap();
        let com = Vector3::new(0.3, -0.2, 0.25);
        let rot = rot_world_body_from_rpy(&Vector3::new(0.2, -0.5, 1.0));
        let p = Vector3::new(0.01, 0.07, -0.3);
        for leg in 0..4 {
            let w = hip_to_world(&robot, leg, &com, &rot, &p);
            assert!((world_to_hip(&robot, leg, &com, &rot, &w) - p).norm() < 1e-15);
        }
    }
}
