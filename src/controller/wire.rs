//! The mapping between the Mini Cheetah's LCM messages and the controller's types, in one place:
//! the `cheetah-jump` node uses it on the network, and the in-process closed loop
//! (`jump-library verify`) uses it so that the controller sees exactly what the wire would carry.
//! Both request channels map here into the controller's one request type: `jump_request`, and
//! upstream's `interface_request` setting `control_mode` (Cheetah-Software's `FSM_State.h` modes).
use super::{
    JumpRequest, LegCommand, LegData, Reply, RequestMotion, RequestObstacle, StateEstimate, Status,
    TickOutput, MAX_REQUEST_OBSTACLES,
};
use cheetah_lcm::{
    ControlParameterRequestLcmt, ControlParameterResponesLcmt, JumpRequestLcmt, JumpStatusLcmt,
    LegControlCommandLcmt, LegControlDataLcmt, StateEstimatorLcmt,
};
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
        tau_est_n_m: f64s(&m.tau_est),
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
    *msg = leg_command_to_lcm(&out.command);
}

/// A leg command as the wire carries it (f32).
pub fn leg_command_to_lcm(c: &LegCommand) -> LegControlCommandLcmt {
    let f = |a: &[f64; 12]| a.map(|v| v as f32);
    LegControlCommandLcmt {
        tau_ff: f(&c.tau_ff_n_m),
        f_ff: f(&c.f_ff_n),
        q_des: f(&c.q_des_rad),
        qd_des: f(&c.qd_des_rad_s),
        p_des: f(&c.p_des_m),
        v_des: f(&c.v_des_m_s),
        kp_cartesian: f(&c.kp_cartesian_n_m),
        kd_cartesian: f(&c.kd_cartesian_n_s_m),
        kp_joint: f(&c.kp_joint_n_m_rad),
        kd_joint: f(&c.kd_joint_n_m_s_rad),
    }
}

/// The wire's leg command as f64 (what the simulator's motor boards apply). Non-finite values
/// pass through: [`LegCommand::is_finite`] and the simulator refuse them.
pub fn leg_command_from_lcm(m: &LegControlCommandLcmt) -> LegCommand {
    LegCommand {
        tau_ff_n_m: f64s(&m.tau_ff),
        f_ff_n: f64s(&m.f_ff),
        q_des_rad: f64s(&m.q_des),
        qd_des_rad_s: f64s(&m.qd_des),
        p_des_m: f64s(&m.p_des),
        v_des_m_s: f64s(&m.v_des),
        kp_cartesian_n_m: f64s(&m.kp_cartesian),
        kd_cartesian_n_s_m: f64s(&m.kd_cartesian),
        kp_joint_n_m_rad: f64s(&m.kp_joint),
        kd_joint_n_m_s_rad: f64s(&m.kd_joint),
    }
}

/// `jump_status.library_distance` when no library entry is involved.
pub const NO_LIBRARY_DISTANCE: f32 = -1.0;

/// The tick's status as a `jump_status` message, reason "state: detail", `trajectory_name` the
/// trajectory the request plays (`Controller::trajectory_name`, or the loaded file's name) and
/// `library_distance` the request's from its library entry (the message's strings are reused, so
/// a steady publisher does not allocate).
pub fn status_to_lcm(st: &Status, trajectory_name: &str, utime_us: i64, msg: &mut JumpStatusLcmt) {
    msg.utime = utime_us;
    msg.request_number = st.request_number;
    msg.state = st.wire_state as i8;
    msg.progress = st.progress as f32;
    msg.fault_code = st.fault_code as i8;
    if msg.trajectory_name != trajectory_name {
        msg.trajectory_name.clear();
        msg.trajectory_name.push_str(trajectory_name);
    }
    msg.library_distance = st
        .detail
        .library_distance()
        .or(st.library_distance)
        .map_or(NO_LIBRARY_DISTANCE, |d| d as f32);
    msg.reason.clear();
    let _ = write!(msg.reason, "{}: {}", st.state.name(), st.detail);
}

/// The answer to a request as a `jump_status` message: the request's number, the reply's code and
/// reason, the controller's state and progress after it; `library_distance` the request's from
/// the library entry the reply is about (the chosen one, or the nearest of a refusal), and
/// `trajectory_name` empty for a refusal.
pub fn reply_to_lcm(
    reply: &Reply,
    st: &Status,
    trajectory_name: &str,
    utime_us: i64,
    msg: &mut JumpStatusLcmt,
) {
    status_to_lcm(
        st,
        if reply.accepted { trajectory_name } else { "" },
        utime_us,
        msg,
    );
    msg.request_number = reply.request_number;
    msg.fault_code = reply.code as i8;
    msg.library_distance = reply
        .detail
        .library_distance()
        .map_or(NO_LIBRARY_DISTANCE, |d| d as f32);
    msg.reason.clear();
    let _ = write!(msg.reason, "{}", reply.detail);
}

/// `jump_request` as the controller's request. The variable-length obstacle arrays stay here:
/// they are reduced to whether their lengths agree with `num_obstacles` (and the sizes are not
/// negative), to their largest magnitudes, which the controller checks against its ranges, and to
/// the first [`MAX_REQUEST_OBSTACLES`] boxes; a request with more is refused (`Invalid`).
pub fn request_from_lcm(m: &JumpRequestLcmt) -> JumpRequest {
    let n = m.num_obstacles;
    let arrays = [
        &m.obstacle_x_m,
        &m.obstacle_y_m,
        &m.obstacle_length_m,
        &m.obstacle_width_m,
        &m.obstacle_height_m,
    ];
    let obstacles_valid = n >= 0
        && arrays.iter().all(|a| a.len() == n as usize)
        && arrays[2..].iter().all(|a| a.iter().all(|v| *v >= 0.0));
    // NaN wins over any number, so that a non-finite value is never hidden by a larger one.
    let extent = |a: &Vec<f32>| {
        a.iter().fold(0.0_f64, |acc, v| {
            let v = (*v as f64).abs();
            if v.is_nan() || acc.is_nan() {
                f64::NAN
            } else {
                acc.max(v)
            }
        })
    };
    let count = if obstacles_valid { n as usize } else { 0 };
    let mut obstacles = [RequestObstacle::default(); MAX_REQUEST_OBSTACLES];
    for (k, o) in obstacles.iter_mut().enumerate().take(count) {
        *o = RequestObstacle {
            x_m: m.obstacle_x_m[k] as f64,
            y_m: m.obstacle_y_m[k] as f64,
            length_m: m.obstacle_length_m[k] as f64,
            width_m: m.obstacle_width_m[k] as f64,
            height_m: m.obstacle_height_m[k] as f64,
        };
    }
    let motion = if count > MAX_REQUEST_OBSTACLES {
        RequestMotion::Invalid {
            reason: "jump_request.num_obstacles: at most 4 obstacles per request",
        }
    } else {
        RequestMotion::from_code(m.motion)
    };
    JumpRequest {
        request_number: m.request_number,
        motion,
        target_dx_m: m.target_dx_m as f64,
        target_dy_m: m.target_dy_m as f64,
        target_dz_m: m.target_dz_m as f64,
        target_yaw_rad: m.target_yaw_rad as f64,
        target_pitch_rad: m.target_pitch_rad as f64,
        obstacles_valid,
        obstacle_extent_m: arrays.map(extent),
        obstacles,
        num_obstacles: count.min(MAX_REQUEST_OBSTACLES),
    }
}

/// The parameter upstream's robot program switches its state machine with.
pub const CONTROL_MODE: &str = "control_mode";
/// `ControlParameterRequestKind::SET_ROBOT_PARAM_BY_NAME` (Cheetah-Software).
pub const SET_ROBOT_PARAM_BY_NAME: i8 = 1;
/// `ControlParameterValueKind::DOUBLE`: `control_mode` is a double.
pub const PARAMETER_KIND_DOUBLE: i8 = 1;

/// Upstream's `control_mode` values (`K_*` of Cheetah-Software's `FSM_State.h`), their names and
/// what this controller does for each (`None`: it does not have that mode).
pub const CONTROL_MODES: [(i64, &str, Option<RequestMotion>); 11] = [
    (0, "passive", Some(RequestMotion::Passive)),
    (1, "stand up", Some(RequestMotion::Stand)),
    (3, "balance stand", Some(RequestMotion::Stand)),
    (4, "locomotion", None),
    (5, "locomotion test", None),
    (6, "recovery stand", Some(RequestMotion::Stand)),
    (8, "vision", None),
    (9, "back flip", Some(RequestMotion::BackFlip)),
    (11, "front jump", Some(RequestMotion::FrontJump)),
    (51, "joint PD", None),
    (52, "impedance control", None),
];

/// The modes of [`CONTROL_MODES`] this controller has, in words (for the refusal's reason).
pub const AVAILABLE_CONTROL_MODES: &str =
    "passive 0, stand 1, 3 and 6, back flip 9 (the loaded back flip), front jump 11";

/// The `name` of a control-parameter message up to its first NUL (all 64 bytes without one).
fn parameter_name(name: &[i8; 64]) -> impl Iterator<Item = u8> + '_ {
    name.iter().map(|b| *b as u8).take_while(|b| *b != 0)
}

/// An `interface_request` as the controller's request: `control_mode` set to one of upstream's
/// modes, mapped by [`CONTROL_MODES`]; any other parameter, request kind, value kind or a value
/// that is not a whole number becomes a request the controller refuses with the reason.
pub fn control_request_from_lcm(m: &ControlParameterRequestLcmt) -> JumpRequest {
    JumpRequest::new(m.request_number, control_mode_motion(m))
}

fn control_mode_motion(m: &ControlParameterRequestLcmt) -> RequestMotion {
    let invalid = |reason| RequestMotion::Invalid { reason };
    if !parameter_name(&m.name).eq(CONTROL_MODE.bytes()) {
        return invalid(
            "interface_request.name: only `control_mode` can be set on this controller",
        );
    }
    if m.request_kind != SET_ROBOT_PARAM_BY_NAME {
        return invalid("interface_request.requestKind: must be 1 (SET_ROBOT_PARAM_BY_NAME)");
    }
    if m.parameter_kind != PARAMETER_KIND_DOUBLE {
        return invalid("interface_request.parameterKind: control_mode is a double (kind 1)");
    }
    // The double in host (little-endian) byte order in value[0..8], as upstream's memcpy.
    let bytes: [u8; 8] = std::array::from_fn(|i| m.value[i] as u8);
    let v = f64::from_le_bytes(bytes);
    if !(v.is_finite() && v.fract() == 0.0 && v.abs() <= 1e6) {
        return invalid("interface_request.value: control_mode is not a whole number");
    }
    let mode = v as i64;
    match CONTROL_MODES.iter().find(|(k, _, _)| *k == mode) {
        Some((_, _, Some(motion))) => *motion,
        Some((_, name, None)) => RequestMotion::Unavailable {
            mode,
            name,
            available: AVAILABLE_CONTROL_MODES,
        },
        None => RequestMotion::Unavailable {
            mode,
            name: "not an upstream mode",
            available: AVAILABLE_CONTROL_MODES,
        },
    }
}

/// The `interface_response` to a request, upstream's fields as its robot program fills them: the
/// request number, name, value, parameter kind and request kind echoed. Whether the controller
/// took the request, and why not, is on `jump_status` under the same request number.
pub fn control_response_to_lcm(m: &ControlParameterRequestLcmt) -> ControlParameterResponesLcmt {
    ControlParameterResponesLcmt {
        name: m.name,
        request_number: m.request_number,
        value: m.value,
        parameter_kind: m.parameter_kind,
        request_kind: m.request_kind,
    }
}

/// An `interface_request` setting `control_mode` to `mode` (what upstream's GUI sends).
pub fn control_mode_request(request_number: i64, mode: f64) -> ControlParameterRequestLcmt {
    let mut m = ControlParameterRequestLcmt {
        request_number,
        parameter_kind: PARAMETER_KIND_DOUBLE,
        request_kind: SET_ROBOT_PARAM_BY_NAME,
        ..Default::default()
    };
    for (d, s) in m.name.iter_mut().zip(CONTROL_MODE.bytes()) {
        *d = s as i8;
    }
    for (d, s) in m.value.iter_mut().zip(mode.to_le_bytes()) {
        *d = s as i8;
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obstacles_reach_the_request_and_more_than_four_are_refused() {
        let mut m = JumpRequestLcmt {
            request_number: 3,
            motion: JumpRequestLcmt::MOTION_FRONT_JUMP,
            num_obstacles: 2,
            obstacle_x_m: vec![0.2, 0.4],
            obstacle_y_m: vec![0.0, 0.1],
            obstacle_length_m: vec![0.05, 0.1],
            obstacle_width_m: vec![1.0, 2.0],
            obstacle_height_m: vec![0.1, 0.15],
            ..Default::default()
        };
        let r = request_from_lcm(&m);
        assert_eq!((r.motion, r.num_obstacles), (RequestMotion::FrontJump, 2));
        assert_eq!(r.obstacles[1].x_m, 0.4f32 as f64);
        assert_eq!(r.obstacles[1].height_m, 0.15f32 as f64);
        let five = |v: f32| vec![v; 5];
        m.num_obstacles = 5;
        m.obstacle_x_m = five(0.2);
        m.obstacle_y_m = five(0.0);
        m.obstacle_length_m = five(0.05);
        m.obstacle_width_m = five(1.0);
        m.obstacle_height_m = five(0.1);
        assert!(matches!(
            request_from_lcm(&m).motion,
            RequestMotion::Invalid { reason } if reason.contains("num_obstacles")
        ));
    }

    #[test]
    fn the_response_echoes_upstreams_fields() {
        let req = control_mode_request(42, 9.0);
        let r = control_response_to_lcm(&req);
        assert_eq!(r.request_number, 42);
        assert_eq!((r.parameter_kind, r.request_kind), (1, 1));
        assert_eq!(r.name, req.name);
        let v: [u8; 8] = std::array::from_fn(|i| r.value[i] as u8);
        assert_eq!(f64::from_le_bytes(v), 9.0);
    }

    #[test]
    fn every_upstream_mode_maps_as_the_table_says() {
        for (mode, name, motion) in CONTROL_MODES {
            let got = control_request_from_lcm(&control_mode_request(1, mode as f64)).motion;
            match motion {
                Some(m) => assert_eq!(got, m, "mode {mode}"),
                None => assert_eq!(
                    got,
                    RequestMotion::Unavailable {
                        mode,
                        name,
                        available: AVAILABLE_CONTROL_MODES
                    }
                ),
            }
        }
        let nan = control_request_from_lcm(&control_mode_request(1, f64::NAN)).motion;
        assert!(matches!(nan, RequestMotion::Invalid { .. }));
        let mut get = control_mode_request(1, 9.0);
        get.request_kind = 0;
        assert!(matches!(
            control_request_from_lcm(&get).motion,
            RequestMotion::Invalid { reason } if reason.contains("requestKind")
        ));
        // A name of 64 bytes without a NUL is read whole, not past the array.
        let mut long = control_mode_request(1, 9.0);
        long.name = [b'a' as i8; 64];
        assert!(matches!(
            control_request_from_lcm(&long).motion,
            RequestMotion::Invalid { .. }
        ));
    }
}
