//! The mapping between the Mini Cheetah's f32 LCM messages and the controller's f64 types, in one
//! place: the `cheetah-jump` node uses it on the network, and the in-process closed loop
//! (`jump-library verify`) uses it so that the controller sees exactly what the wire would carry.
use super::{LegData, Reply, StateEstimate, Status, TickOutput};
use cheetah_lcm::{JumpStatusLcmt, LegControlCommandLcmt, LegControlDataLcmt, StateEstimatorLcmt};
use std::fmt::Write as _;

fn f64s<const N: usize>(a: &[f32; N]) -> [f64; N] {
    a.map(|v| v as f64)
}

/// `leg_control_data` as the controller's leg data.
pub fn leg_from_lcm(m: &LegControlDataLcmt) -> LegData {
    LegData {
        q_rad: f64s(&m.q),
        qd_rad_s: f64s(&m.qd),
        foot_pos_hip_m: f64s(&m.p),
        foot_vel_hip_m_s: f64s(&m.v),
    }
}

/// `state_estimator` as the controller's state estimate.
pub fn est_from_lcm(m: &StateEstimatorLcmt) -> StateEstimate {
    StateEstimate {
        pos_world_m: f64s(&m.p),
        vel_world_m_s: f64s(&m.v_world),
        rpy_rad: f64s(&m.rpy),
        omega_body_rad_s: f64s(&m.omega_body),
        quat_wxyz: f64s(&m.quat),
    }
}

/// The tick's command into a `leg_control_command` message.
pub fn command_to_lcm(out: &TickOutput, msg: &mut LegControlCommandLcmt) {
    let c = &out.command;
    let f = |a: &[f64; 12]| a.map(|v| v as f32);
    msg.tau_ff = f(&c.tau_ff_n_m);
    msg.f_ff = f(&c.f_ff_n);
    msg.q_des = f(&c.q_des_rad);
    msg.qd_des = f(&c.qd_des_rad_s);
    msg.p_des = f(&c.p_des_m);
    msg.v_des = f(&c.v_des_m_s);
    msg.kp_cartesian = f(&c.kp_cartesian_n_m);
    msg.kd_cartesian = f(&c.kd_cartesian_n_s_m);
    msg.kp_joint = f(&c.kp_joint_n_m_rad);
    msg.kd_joint = f(&c.kd_joint_n_m_s_rad);
}

/// The tick's status as a `jump_status` message, reason "state: detail" (the message's strings are
/// reused, so a steady publisher does not allocate).
pub fn status_to_lcm(st: &Status, utime_us: i64, msg: &mut JumpStatusLcmt) {
    msg.utime = utime_us;
    msg.request_number = st.request_number;
    msg.state = st.wire_state as i8;
    msg.progress = st.progress as f32;
    msg.fault_code = st.fault_code as i8;
    msg.reason.clear();
    let _ = write!(msg.reason, "{}: {}", st.state.name(), st.detail);
}

/// The answer to a request as a `jump_status` message: the request's number, the reply's code and
/// reason, the controller's state and progress after it.
pub fn reply_to_lcm(reply: &Reply, st: &Status, utime_us: i64, msg: &mut JumpStatusLcmt) {
    status_to_lcm(st, utime_us, msg);
    msg.request_number = reply.request_number;
    msg.fault_code = reply.code as i8;
    msg.reason.clear();
    let _ = write!(msg.reason, "{}", reply.detail);
}
