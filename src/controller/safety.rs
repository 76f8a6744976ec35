//! Safety checks that run on every tick in every state, the jump included (upstream switches its
//! checks off during a flip): finite inputs, a unit quaternion, the input watchdog, joint angles
//! against the robot description's limits, the body attitude against the planned envelope, and the
//! final guard that clamps every command to the robot's limits and never lets a NaN through.
use super::{Detail, LegCommand, Source, TickInput, NUM_JOINTS};
use crate::robot::{rot_world_body_from_quat_wxyz, RobotDescription};
use nalgebra::{Rotation3, Vector3};

/// Per-joint limits of the robot, expanded to the 12 joints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointBounds {
    pub q_min_rad: [f64; NUM_JOINTS],
    pub q_max_rad: [f64; NUM_JOINTS],
    pub qd_max_rad_s: [f64; NUM_JOINTS],
    pub tau_max_n_m: [f64; NUM_JOINTS],
}

impl JointBounds {
    pub fn from_robot(robot: &RobotDescription) -> Self {
        let j = &robot.joints;
        let per = |a: &[f64; 3]| std::array::from_fn(|i| a[i % 3]);
        Self {
            q_min_rad: per(&j.q_min_rad),
            q_max_rad: per(&j.q_max_rad),
            qd_max_rad_s: per(&j.qd_max_rad_s),
            tau_max_n_m: per(&j.tau_max_n_m),
        }
    }

    /// `q` clamped into the joint limits (a NaN becomes the lower limit: callers check finiteness
    /// first, this only keeps the result usable).
    pub fn clamp_q(&self, q: &[f64; NUM_JOINTS]) -> [f64; NUM_JOINTS] {
        std::array::from_fn(|i| {
            let v = q[i];
            if v.is_finite() {
                v.clamp(self.q_min_rad[i], self.q_max_rad[i])
            } else {
                self.q_min_rad[i]
            }
        })
    }
}

/// `v <= limit`, false for a NaN (so a NaN measurement always trips the check).
pub fn within(v: f64, limit: f64) -> bool {
    v <= limit
}

fn first_bad(a: &[f64], name: &'static str) -> Option<Detail> {
    a.iter()
        .position(|v| !v.is_finite())
        .map(|index| Detail::NonFiniteInput { field: name, index })
}

/// The first non-finite number of the tick's inputs (the request is validated separately).
pub fn non_finite_input(input: &TickInput) -> Option<Detail> {
    if !input.t_s.is_finite() {
        return Some(Detail::NonFiniteInput {
            field: "time",
            index: 0,
        });
    }
    let l = &input.leg;
    let e = &input.est;
    first_bad(&l.q_rad, "leg_control_data.q")
        .or_else(|| first_bad(&l.qd_rad_s, "leg_control_data.qd"))
        .or_else(|| first_bad(&l.foot_pos_hip_m, "leg_control_data.p"))
        .or_else(|| first_bad(&l.foot_vel_hip_m_s, "leg_control_data.v"))
        .or_else(|| first_bad(&l.tau_est_n_m, "leg_control_data.tau_est"))
        .or_else(|| first_bad(&e.pos_world_m, "state_estimator.p"))
        .or_else(|| first_bad(&e.vel_world_m_s, "state_estimator.vWorld"))
        .or_else(|| first_bad(&e.rpy_rad, "state_estimator.rpy"))
        .or_else(|| first_bad(&e.omega_body_rad_s, "state_estimator.omegaBody"))
        .or_else(|| first_bad(&e.quat_wxyz, "state_estimator.quat"))
}

/// The measured attitude, or why the quaternion is unusable.
pub fn measured_attitude(input: &TickInput) -> Result<Rotation3<f64>, Detail> {
    rot_world_body_from_quat_wxyz(&input.est.quat_wxyz)
        .map_err(|e| Detail::BadQuaternion { norm: e.norm })
}

/// The watchdog: an input older than its limit (NaN ages count as stale).
pub fn stale_input(input: &TickInput, leg_limit_s: f64, est_limit_s: f64) -> Option<Detail> {
    let check = |age_s: f64, limit_s: f64, source| {
        (!within(age_s, limit_s)).then_some(Detail::Stale {
            source,
            age_s,
            limit_s,
        })
    };
    check(input.leg_age_s, leg_limit_s, Source::LegData)
        .or_else(|| check(input.est_age_s, est_limit_s, Source::StateEstimate))
}

/// A measured joint angle more than `margin_rad` outside the robot's limits.
pub fn joint_out_of_limits(
    q: &[f64; NUM_JOINTS],
    bounds: &JointBounds,
    margin_rad: f64,
) -> Option<Detail> {
    (0..NUM_JOINTS).find_map(|i| {
        let (lo, hi) = (
            bounds.q_min_rad[i] - margin_rad,
            bounds.q_max_rad[i] + margin_rad,
        );
        (!(q[i] >= lo && q[i] <= hi)).then_some(Detail::JointLimit {
            index: i,
            q_rad: q[i],
            min_rad: lo,
            max_rad: hi,
        })
    })
}

/// Angle between the body z axes of two attitudes, rad: the tilt of one relative to the other,
/// blind to a heading difference (yaw drift in a flip is harmless; tipping over is not).
pub fn tilt_between(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    let za = a * Vector3::z();
    let zb = b * Vector3::z();
    za.dot(&zb).clamp(-1.0, 1.0).acos()
}

/// Tilt of the body from upright, rad.
pub fn tilt_from_upright(rot: &Rotation3<f64>) -> f64 {
    tilt_between(rot, &Rotation3::identity())
}

/// What the body attitude is compared with in a state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AttitudeRef {
    /// Not checked (passive, fault).
    None,
    /// Upright within `limit_rad`.
    Upright { limit_rad: f64 },
    /// The planned attitude (already turned to the measured start heading) within `limit_rad`.
    Planned { rot: Rotation3<f64>, limit_rad: f64 },
    /// Within `limit_rad` of either the planned end attitude or upright (a landing flip settles
    /// from the one to the other).
    PlannedOrUpright { rot: Rotation3<f64>, limit_rad: f64 },
}

/// The attitude fault, if any.
pub fn attitude_violation(reference: &AttitudeRef, measured: &Rotation3<f64>) -> Option<Detail> {
    let (error_rad, limit_rad, reference) = match *reference {
        AttitudeRef::None => return None,
        AttitudeRef::Upright { limit_rad } => (tilt_from_upright(measured), limit_rad, "upright"),
        AttitudeRef::Planned { rot, limit_rad } => {
            (tilt_between(&rot, measured), limit_rad, "planned attitude")
        }
        AttitudeRef::PlannedOrUpright { rot, limit_rad } => (
            tilt_between(&rot, measured).min(tilt_from_upright(measured)),
            limit_rad,
            "planned landing attitude and upright",
        ),
    };
    (!within(error_rad, limit_rad)).then_some(Detail::Attitude {
        error_rad,
        limit_rad,
        reference,
    })
}

/// Clamps the command to the robot: q_des into the joint limits, qd_des to the speed limit,
/// tau_ff to the torque limit, gains to >= 0. Cartesian terms are not used by this controller and
/// are forced to zero. Returns how many feed-forward torques were clamped, or the first non-finite
/// element (the command is then replaced by zero torque: NaN never reaches a motor).
pub fn guard_command(
    cmd: &mut LegCommand,
    bounds: &JointBounds,
) -> Result<usize, (&'static str, usize)> {
    if let Some(bad) = cmd.first_non_finite() {
        *cmd = LegCommand::zero_torque();
        return Err(bad);
    }
    let mut clamped = 0;
    for i in 0..NUM_JOINTS {
        cmd.q_des_rad[i] = cmd.q_des_rad[i].clamp(bounds.q_min_rad[i], bounds.q_max_rad[i]);
        let qd = bounds.qd_max_rad_s[i];
        cmd.qd_des_rad_s[i] = cmd.qd_des_rad_s[i].clamp(-qd, qd);
        let t = bounds.tau_max_n_m[i];
        let tau = cmd.tau_ff_n_m[i].clamp(-t, t);
        if tau != cmd.tau_ff_n_m[i] {
            clamped += 1;
        }
        cmd.tau_ff_n_m[i] = tau;
        cmd.kp_joint_n_m_rad[i] = cmd.kp_joint_n_m_rad[i].max(0.0);
        cmd.kd_joint_n_m_s_rad[i] = cmd.kd_joint_n_m_s_rad[i].max(0.0);
    }
    cmd.f_ff_n = [0.0; NUM_JOINTS];
    cmd.p_des_m = [0.0; NUM_JOINTS];
    cmd.v_des_m_s = [0.0; NUM_JOINTS];
    cmd.kp_cartesian_n_m = [0.0; NUM_JOINTS];
    cmd.kd_cartesian_n_s_m = [0.0; NUM_JOINTS];
    Ok(clamped)
}
