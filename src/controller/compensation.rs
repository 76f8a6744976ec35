//! Feed-forward compensation of what the planner's single-rigid-body model leaves out of a stance
//! joint's torque: the leg's own rigid-body dynamics (its links and rotors carried by the trunk's
//! motion and moved by the joints', against gravity: `robot::com::leg_inverse_dynamics`) and the
//! description's joint losses (viscous damping and dry friction). The planner's torques are
//! `J^T f` of the stance feet, as if the legs were massless, and the soft playback gains would
//! leave the difference to the joints' tracking error. Applied once at load time to the
//! planner's `Trajectory` (never to upstream's `.dat`, whose torques come from another model), on
//! stance legs only: at a lift-off the planned swing rate steps, which is no acceleration the
//! motor should be asked to follow in one frame.
use crate::robot::com::{leg_inverse_dynamics, LegMotion};
use crate::robot::{rot_world_body_from_quat_wxyz, RobotDescription, NUM_LEGS};
use crate::trajectory::Trajectory;
use nalgebra::Vector3;

/// Joint rate below which dry friction is ramped linearly (tanh smoothing), rad/s: the plan's
/// rate passes through zero at turnarounds, and a sign step there would be a torque step.
pub const DRY_FRICTION_SMOOTHING_RAD_S: f64 = 0.02;

/// The torque a joint's losses take at rate `qd`, N m.
pub fn joint_loss_n_m(robot: &RobotDescription, qd: f64) -> f64 {
    robot.motor.joint_damping_n_m_s * qd
        + robot.motor.joint_dry_friction_n_m * (qd / DRY_FRICTION_SMOOTHING_RAD_S).tanh()
}

/// Adds to every stance joint's feed-forward the torque of its leg's own dynamics and of its
/// losses. The accelerations are central differences of the planned rates: the trunk's and its
/// origin's over the neighbouring frames, a leg's joints' over the neighbouring frames in which
/// the leg stands (one-sided at the ends of its stance). Returns the RMS added torque over the
/// compensated samples, N m.
pub fn compensate_feed_forward(traj: &mut Trajectory, robot: &RobotDescription) -> f64 {
    let n = traj.frames.len();
    let dt = traj.dt_s;
    if n < 2 || !(dt.is_finite() && dt > 0.0) {
        return 0.0;
    }
    let mut added = vec![[0.0; 12]; n];
    for (k, added_k) in added.iter_mut().enumerate() {
        let f = &traj.frames[k];
        if !f.contact.iter().any(|&c| c) {
            continue;
        }
        let Ok(rot) = rot_world_body_from_quat_wxyz(&f.quat_wxyz) else {
            continue;
        };
        let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
        let span = (b - a) as f64 * dt;
        let (fa, fb) = (&traj.frames[a], &traj.frames[b]);
        let origin_accel =
            (Vector3::from(fb.com_vel_world_m_s) - Vector3::from(fa.com_vel_world_m_s)) / span;
        let omega_dot =
            (Vector3::from(fb.omega_body_rad_s) - Vector3::from(fa.omega_body_rad_s)) / span;
        for leg in (0..NUM_LEGS).filter(|&l| f.contact[l]) {
            let prev = (k > 0 && traj.frames[k - 1].contact[leg]).then(|| k - 1);
            let next = (k + 1 < n && traj.frames[k + 1].contact[leg]).then_some(k + 1);
            let (a, b) = match (prev, next) {
                (Some(a), Some(b)) => (a, b),
                (None, Some(b)) => (k, b),
                (Some(a), None) => (a, k),
                (None, None) => continue,
            };
            let leg_span = (b - a) as f64 * dt;
            let at = |v: &[f64; 12]| Vector3::new(v[leg * 3], v[leg * 3 + 1], v[leg * 3 + 2]);
            let (qd_a, qd_b) = (at(&traj.frames[a].qd_rad_s), at(&traj.frames[b].qd_rad_s));
            let motion = LegMotion {
                rot_world_body: *rot.matrix(),
                omega_body_rad_s: Vector3::from(f.omega_body_rad_s),
                omega_dot_body_rad_s2: omega_dot,
                origin_accel_world_m_s2: origin_accel,
                q_rad: at(&f.q_rad),
                qd_rad_s: at(&f.qd_rad_s),
                qdd_rad_s2: (qd_b - qd_a) / leg_span,
            };
            let tau = leg_inverse_dynamics(robot, leg, &motion);
            for j in 0..3 {
                let u = tau[j] + joint_loss_n_m(robot, f.qd_rad_s[leg * 3 + j]);
                if u.is_finite() {
                    added_k[leg * 3 + j] = u;
                }
            }
        }
    }
    add_torques(traj, &added)
}

/// Adds `added` (per frame, per joint; 0 where nothing is added) to the frames' torques and
/// returns the RMS of the nonzero additions, N m.
fn add_torques(traj: &mut Trajectory, added: &[[f64; 12]]) -> f64 {
    let (mut sum_sq, mut count) = (0.0, 0usize);
    for (f, u) in traj.frames.iter_mut().zip(added) {
        for (tau, du) in f.tau_n_m.iter_mut().zip(u) {
            *tau += du;
            if *du != 0.0 {
                sum_sq += du * du;
                count += 1;
            }
        }
    }
    if count == 0 {
        0.0
    } else {
        (sum_sq / count as f64).sqrt()
    }
}
