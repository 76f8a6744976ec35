//! The jump controller: a pure state machine (no I/O, no clock, no allocation per tick) that turns
//! one tick of measurements (leg data, state estimate, an optional jump request, time) into a full
//! leg command and a status. The `cheetah-jump` node (src/main.rs) maps LCM messages to these types
//! at its edge. One FSM state per file, as in Cheetah-Software's `FSM_States`; the design and the
//! differences from upstream are in `docs/controller.md`.
pub mod body_control;
pub mod compensation;
pub mod contact;
pub mod crouch;
pub mod fault;
pub mod force_qp;
pub mod fsm;
pub mod jump;
pub mod landing;
pub mod passive;
pub mod playable;
pub mod request;
pub mod safety;
pub mod stand;
pub mod stand_up;
pub mod wire;

pub use fsm::{BeforeRequest, Controller, ControllerConfig, ControllerError, Gains};
pub use playable::{DatPlayback, Playable, PlaybackSample};

use crate::planner::task::MotionKind;
use std::fmt;

/// Joints of the robot (4 legs x 3 joints, index `leg * 3 + joint`).
pub const NUM_JOINTS: usize = 12;

/// Joint-space targets of one instant of a trajectory.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointTargets {
    pub q_rad: [f64; NUM_JOINTS],
    pub qd_rad_s: [f64; NUM_JOINTS],
    /// Feed-forward joint torque, N m (per joint, already mapped to this robot's legs).
    pub tau_n_m: [f64; NUM_JOINTS],
}

/// `leg_control_data` as the controller sees it (f64, SI).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LegData {
    pub q_rad: [f64; NUM_JOINTS],
    pub qd_rad_s: [f64; NUM_JOINTS],
    /// Foot position in the hip frame (body orientation, origin at the ab/ad pivot), m.
    pub foot_pos_hip_m: [f64; NUM_JOINTS],
    /// Foot velocity relative to the body, hip frame, m/s.
    pub foot_vel_hip_m_s: [f64; NUM_JOINTS],
    /// Joint torque the drives report (`leg_control_data.tau_est`), N m: what the contact
    /// estimate reads the ground force from.
    pub tau_est_n_m: [f64; NUM_JOINTS],
}

/// `state_estimator` as the controller sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateEstimate {
    /// Body origin, world frame, m.
    pub pos_world_m: [f64; 3],
    pub vel_world_m_s: [f64; 3],
    /// (roll, pitch, yaw) of the ZYX Euler angles, rad.
    pub rpy_rad: [f64; 3],
    pub omega_body_rad_s: [f64; 3],
    /// World-from-body quaternion (w, x, y, z).
    pub quat_wxyz: [f64; 4],
}

impl Default for StateEstimate {
    fn default() -> Self {
        Self {
            pos_world_m: [0.0; 3],
            vel_world_m_s: [0.0; 3],
            rpy_rad: [0.0; 3],
            omega_body_rad_s: [0.0; 3],
            quat_wxyz: [1.0, 0.0, 0.0, 0.0],
        }
    }
}

/// What a request asks for: a motion of `jump_request_lcmt::MOTION_*`, `Loaded` ("the trajectory
/// that is loaded, whatever it is", the node's `--auto-jump`), or one of upstream's `control_mode`
/// values as the node's wire layer maps them (`wire::control_request_from_lcm`): stand, passive,
/// or a mode this controller does not have.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RequestMotion {
    FrontJump,
    BackFlip,
    SideJump,
    SpinJump,
    Cancel,
    Loaded,
    /// Stand (upstream's stand-up, balance-stand and recovery-stand modes): from passive, stand
    /// up once the inputs allow it; from the crouch, back to stand.
    Stand,
    /// Zero torque, and stay there until a `Stand` request (upstream's passive mode).
    Passive,
    /// A code this controller does not know; the request is refused.
    Unknown(i8),
    /// An upstream `control_mode` this controller does not have (`name` is upstream's,
    /// `available` lists the modes it has); the request is refused.
    Unavailable {
        mode: i64,
        name: &'static str,
        available: &'static str,
    },
    /// A request the wire layer could not read as one (reason says which field); refused.
    Invalid {
        reason: &'static str,
    },
}

impl RequestMotion {
    /// From `jump_request_lcmt.motion` (0 front jump, 1 back flip, 2 side jump, 3 spin jump,
    /// 4 cancel).
    pub fn from_code(code: i8) -> Self {
        match code {
            0 => Self::FrontJump,
            1 => Self::BackFlip,
            2 => Self::SideJump,
            3 => Self::SpinJump,
            4 => Self::Cancel,
            c => Self::Unknown(c),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::FrontJump => "front jump",
            Self::BackFlip => "back flip",
            Self::SideJump => "side jump",
            Self::SpinJump => "spin jump",
            Self::Cancel => "cancel",
            Self::Loaded => "loaded trajectory",
            Self::Stand => "stand",
            Self::Passive => "passive",
            Self::Unknown(_) | Self::Unavailable { .. } | Self::Invalid { .. } => "unknown",
        }
    }
}

/// A jump request (`jump_request_lcmt` at the node's edge).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JumpRequest {
    pub request_number: i64,
    pub motion: RequestMotion,
    pub target_dx_m: f64,
    pub target_dy_m: f64,
    pub target_dz_m: f64,
    pub target_yaw_rad: f64,
    pub target_pitch_rad: f64,
    /// Every obstacle array had `num_obstacles` entries and the sizes were non-negative (checked
    /// at the edge, where the variable-length arrays live).
    pub obstacles_valid: bool,
    /// The largest |x|, |y|, length, width and height over the obstacles, m (NaN if any value
    /// was not finite; zeros without obstacles), for the range check of `request::RequestLimits`.
    pub obstacle_extent_m: [f64; 5],
    /// The first `num_obstacles` boxes (at most [`MAX_REQUEST_OBSTACLES`]; the wire layer refuses
    /// more), in the request's start frame: what the library's selector and the replanner read.
    pub obstacles: [RequestObstacle; MAX_REQUEST_OBSTACLES],
    pub num_obstacles: usize,
}

/// The most obstacles one `jump_request` may carry (a plan clears a handful of boxes; more would
/// only make the request's copy through the tick larger).
pub const MAX_REQUEST_OBSTACLES: usize = 4;

/// One obstacle box of a `jump_request`, start frame (x forward, y left), m.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RequestObstacle {
    pub x_m: f64,
    pub y_m: f64,
    pub length_m: f64,
    pub width_m: f64,
    pub height_m: f64,
}

impl JumpRequest {
    /// A request with zero targets.
    pub fn new(request_number: i64, motion: RequestMotion) -> Self {
        Self {
            request_number,
            motion,
            target_dx_m: 0.0,
            target_dy_m: 0.0,
            target_dz_m: 0.0,
            target_yaw_rad: 0.0,
            target_pitch_rad: 0.0,
            obstacles_valid: true,
            obstacle_extent_m: [0.0; 5],
            obstacles: [RequestObstacle::default(); MAX_REQUEST_OBSTACLES],
            num_obstacles: 0,
        }
    }
}

/// Everything one control tick sees.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TickInput {
    /// Controller time, s (monotonic; the node advances it by the control period per tick).
    pub t_s: f64,
    pub leg: LegData,
    /// Time since `leg` was received, s (0 when this tick was triggered by it; infinite if never).
    pub leg_age_s: f64,
    pub est: StateEstimate,
    /// Time since `est` was received, s.
    pub est_age_s: f64,
    pub request: Option<JumpRequest>,
}

/// A full leg command (`leg_control_command_lcmt`, f64, SI, index `leg * 3 + joint`; gains are the
/// diagonals of the 3x3 gain matrices): what the controller sends and the simulator's motor boards
/// apply. The leg law on the robot side is
/// `tau = tau_ff + J^T (f_ff + Kp_c (p_des - p) + Kd_c (v_des - v)) + Kp_j (q_des - q) + Kd_j (qd_des - qd)`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LegCommand {
    pub tau_ff_n_m: [f64; NUM_JOINTS],
    pub f_ff_n: [f64; NUM_JOINTS],
    pub q_des_rad: [f64; NUM_JOINTS],
    pub qd_des_rad_s: [f64; NUM_JOINTS],
    pub p_des_m: [f64; NUM_JOINTS],
    pub v_des_m_s: [f64; NUM_JOINTS],
    pub kp_cartesian_n_m: [f64; NUM_JOINTS],
    pub kd_cartesian_n_s_m: [f64; NUM_JOINTS],
    pub kp_joint_n_m_rad: [f64; NUM_JOINTS],
    pub kd_joint_n_m_s_rad: [f64; NUM_JOINTS],
}

impl LegCommand {
    /// Every field zero: no torque at all.
    pub fn zero_torque() -> Self {
        Self::default()
    }

    /// Joint PD to `q_des` with gains `kp` (N m/rad), `kd` (N m s/rad) on all joints, nothing else.
    pub fn joint_pd(q_des: [f64; NUM_JOINTS], kp: f64, kd: f64) -> Self {
        Self {
            q_des_rad: q_des,
            kp_joint_n_m_rad: [kp; NUM_JOINTS],
            kd_joint_n_m_s_rad: [kd; NUM_JOINTS],
            ..Self::default()
        }
    }

    /// True when every value is finite: a command with NaN or infinity is never applied.
    pub fn is_finite(&self) -> bool {
        self.first_non_finite().is_none()
    }

    /// True when the Cartesian terms of `leg` (`f_ff`, `kp_cartesian`, `kd_cartesian`) are not
    /// all zero. When they are, `J^T` multiplies an exact zero force, so the foot kinematics
    /// need not be evaluated.
    pub fn uses_cartesian(&self, leg: usize) -> bool {
        let o = leg * 3;
        (o..o + 3).any(|i| {
            self.f_ff_n[i] != 0.0
                || self.kp_cartesian_n_m[i] != 0.0
                || self.kd_cartesian_n_s_m[i] != 0.0
        })
    }

    /// Every field, in declaration order, with its name (for the final guard and tests).
    pub fn fields(&self) -> [(&'static str, &[f64; NUM_JOINTS]); 10] {
        [
            ("tau_ff", &self.tau_ff_n_m),
            ("f_ff", &self.f_ff_n),
            ("q_des", &self.q_des_rad),
            ("qd_des", &self.qd_des_rad_s),
            ("p_des", &self.p_des_m),
            ("v_des", &self.v_des_m_s),
            ("kp_cartesian", &self.kp_cartesian_n_m),
            ("kd_cartesian", &self.kd_cartesian_n_s_m),
            ("kp_joint", &self.kp_joint_n_m_rad),
            ("kd_joint", &self.kd_joint_n_m_s_rad),
        ]
    }

    /// The first non-finite element, as (field, index).
    pub fn first_non_finite(&self) -> Option<(&'static str, usize)> {
        for (name, a) in self.fields() {
            if let Some(i) = a.iter().position(|v| !v.is_finite()) {
                return Some((name, i));
            }
        }
        None
    }

    /// Joint torque the robot's leg law will produce for measurements `q`, `qd` (joint terms only:
    /// this controller never sets Cartesian gains).
    pub fn predicted_joint_torque(&self, i: usize, q: f64, qd: f64) -> f64 {
        self.tau_ff_n_m[i]
            + self.kp_joint_n_m_rad[i] * (self.q_des_rad[i] - q)
            + self.kd_joint_n_m_s_rad[i] * (self.qd_des_rad_s[i] - qd)
    }
}

/// The FSM states.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StateId {
    Passive,
    StandUp,
    Stand,
    Crouch,
    Jump,
    Landing,
    Fault,
}

impl StateId {
    pub fn name(self) -> &'static str {
        match self {
            Self::Passive => "passive",
            Self::StandUp => "stand_up",
            Self::Stand => "stand",
            Self::Crouch => "crouch",
            Self::Jump => "jump",
            Self::Landing => "landing",
            Self::Fault => "fault",
        }
    }
}

/// `jump_status_lcmt::STATE_*`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WireState {
    Idle = 0,
    Prepare = 1,
    Takeoff = 2,
    Flight = 3,
    Landing = 4,
    Done = 5,
    Fault = 6,
}

/// `jump_status_lcmt::FAULT_*`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultCode {
    None = 0,
    BadRequest = 1,
    NoTrajectory = 2,
    Busy = 3,
    StaleInput = 4,
    Limit = 5,
    Internal = 6,
}

/// Which input a staleness fault is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    LegData,
    StateEstimate,
}

/// Why the controller is where it is, with numbers; formatted only at the node's edge so that a
/// tick never allocates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Detail {
    None,
    PassiveWaiting {
        reason: &'static str,
    },
    PassiveSettling {
        remaining_s: f64,
    },
    TooManyFaults {
        faults: u32,
    },
    StandingUp {
        fraction: f64,
    },
    Standing,
    Crouching {
        fraction: f64,
    },
    Playing {
        t_s: f64,
        duration_s: f64,
    },
    Landing {
        by_contact: bool,
        feet_down: u8,
    },
    Done,
    // Faults.
    NonFiniteInput {
        field: &'static str,
        index: usize,
    },
    BadQuaternion {
        norm: f64,
    },
    Stale {
        source: Source,
        age_s: f64,
        limit_s: f64,
    },
    JointLimit {
        index: usize,
        q_rad: f64,
        min_rad: f64,
        max_rad: f64,
    },
    Attitude {
        error_rad: f64,
        limit_rad: f64,
        reference: &'static str,
    },
    NonFiniteCommand {
        field: &'static str,
        index: usize,
    },
    // Replies to requests.
    Accepted {
        motion: RequestMotion,
    },
    UnknownMotion {
        code: i8,
    },
    NonFiniteTarget {
        field: &'static str,
    },
    TargetOutOfRange {
        field: &'static str,
        value: f64,
        max: f64,
    },
    RequestNumberRefused {
        number: i64,
        last: i64,
    },
    NoTrajectoryLoaded,
    MotionMismatch {
        requested: RequestMotion,
        loaded: Option<RequestMotion>,
    },
    NotReady {
        state: StateId,
    },
    Cancelled,
    NothingToCancel {
        state: StateId,
    },
    ModeUnavailable {
        mode: i64,
        name: &'static str,
        available: &'static str,
    },
    InvalidRequest {
        reason: &'static str,
    },
    PassiveRequested,
    PassiveHeld,
    StandRequested,
    AlreadyStanding {
        state: StateId,
    },
    // The library (`--library`): the choice runs on its worker thread (`library::runtime`).
    /// Standing while the library's worker picks the entry for the request.
    Choosing,
    /// Standing while a trajectory between entries is planned; `nearest` is the nearest entry
    /// (index in the library), `distance` the request's from it (`library::select::distance`).
    Planning {
        nearest: u32,
        distance: f64,
    },
    /// The request is played with library entry `entry`, `distance` from the request.
    LibraryEntry {
        motion: RequestMotion,
        entry: u32,
        distance: f64,
    },
    /// Planning between entries failed (`why`), so the nearest entry is played.
    NearestAfterFailedPlan {
        motion: RequestMotion,
        entry: u32,
        distance: f64,
        why: &'static str,
    },
    /// The request is played with a trajectory planned for it, warm-started from entry `nearest`
    /// (`distance` from the request), in `plan_s` seconds.
    PlannedForRequest {
        motion: RequestMotion,
        nearest: u32,
        distance: f64,
        plan_s: f64,
    },
    /// No entry within `limit` of the request: the nearest is `nearest`, `distance` away.
    TooFarFromLibrary {
        motion: MotionKind,
        nearest: u32,
        distance: f64,
        limit: f64,
    },
    /// The library has no entry of `motion` (`with_obstacles`: none that clears the requested
    /// obstacles).
    NoEntryForMotion {
        motion: MotionKind,
        with_obstacles: bool,
    },
    /// The library's worker could not take the request (queue full, thread gone) or failed on it.
    LibraryUnavailable,
}

impl Detail {
    /// The request's distance from the library entry this detail is about (the chosen one, or
    /// the nearest of a refusal), for `jump_status.library_distance`.
    pub fn library_distance(&self) -> Option<f64> {
        match *self {
            Detail::Planning { distance, .. }
            | Detail::LibraryEntry { distance, .. }
            | Detail::NearestAfterFailedPlan { distance, .. }
            | Detail::PlannedForRequest { distance, .. }
            | Detail::TooFarFromLibrary { distance, .. } => Some(distance),
            _ => Option::None,
        }
    }
}

impl fmt::Display for Detail {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use Detail::*;
        match *self {
            None => Ok(()),
            PassiveWaiting { reason } => write!(f, "passive (zero torque): waiting for {reason}"),
            PassiveSettling { remaining_s } => {
                write!(f, "passive (zero torque): inputs good, standing up in {remaining_s:.2} s")
            }
            TooManyFaults { faults } => write!(
                f,
                "passive (zero torque) after {faults} faults: restart the controller to stand up again"
            ),
            StandingUp { fraction } => write!(f, "standing up: {:.0} %", 100.0 * fraction),
            Standing => write!(f, "standing, ready for a request"),
            Crouching { fraction } => write!(f, "crouching to the first frame: {:.0} %", 100.0 * fraction),
            Playing { t_s, duration_s } => write!(f, "playing the trajectory: {t_s:.3} of {duration_s:.3} s"),
            Landing { by_contact, feet_down } => {
                if by_contact {
                    write!(f, "landing: touchdown detected ({feet_down} feet down), soft landing filter")
                } else {
                    write!(f, "landing: trajectory ended ({feet_down} feet down), soft landing filter")
                }
            }
            Done => write!(f, "landed, standing; the next request may be sent"),
            NonFiniteInput { field, index } => {
                write!(f, "non-finite input {field}[{index}]: zero torque")
            }
            BadQuaternion { norm } => write!(
                f,
                "state_estimator.quat is not a unit quaternion (norm {norm}): zero torque"
            ),
            Stale { source, age_s, limit_s } => {
                let what = match source {
                    Source::LegData => "leg_control_data",
                    Source::StateEstimate => "state_estimator",
                };
                write!(f, "{what} stale: last received {age_s:.3} s ago (limit {limit_s:.3} s): damping")
            }
            JointLimit { index, q_rad, min_rad, max_rad } => write!(
                f,
                "joint {index} (leg {}, joint {}) at {q_rad:.3} rad, outside [{min_rad:.3}, {max_rad:.3}] rad with margin: damping",
                index / 3,
                index % 3
            ),
            Attitude { error_rad, limit_rad, reference } => write!(
                f,
                "body attitude {error_rad:.3} rad away from the {reference} (limit {limit_rad:.3} rad): damping"
            ),
            NonFiniteCommand { field, index } => write!(
                f,
                "computed command {field}[{index}] is not finite (controller bug): zero torque"
            ),
            Accepted { motion } => write!(f, "request accepted: {}", motion.name()),
            UnknownMotion { code } => write!(f, "unknown motion code {code} (known: 0..4)"),
            NonFiniteTarget { field } => write!(f, "request field {field} is not finite or out of range"),
            TargetOutOfRange { field, value, max } => write!(
                f,
                "request field {field} = {value} is outside [-{max}, {max}] (the reach of the robot and the planner)"
            ),
            RequestNumberRefused { number, last } => write!(
                f,
                "request_number {number} refused: send {} to {} (the last one acted on plus 1 up to plus {})",
                last.saturating_add(1),
                last.saturating_add(request::REQUEST_NUMBER_WINDOW),
                request::REQUEST_NUMBER_WINDOW
            ),
            NoTrajectoryLoaded => write!(f, "no trajectory loaded (start with --dat or --trajectory)"),
            MotionMismatch { requested, loaded } => match loaded {
                Some(l) => write!(
                    f,
                    "requested {} but the loaded trajectory is a {}",
                    requested.name(),
                    l.name()
                ),
                Option::None => write!(
                    f,
                    "requested {} but the loaded trajectory's motion has no request code (use --auto-jump)",
                    requested.name()
                ),
            },
            NotReady { state } => write!(f, "not ready for a jump in state {}", state.name()),
            Cancelled => write!(f, "request cancelled before takeoff; standing"),
            NothingToCancel { state } => {
                write!(f, "nothing to cancel in state {} (no effect once the jump started)", state.name())
            }
            ModeUnavailable { mode, name, available } => write!(
                f,
                "control_mode {mode} ({name}) is not a mode of this controller; it has {available}"
            ),
            InvalidRequest { reason } => write!(f, "request refused: {reason}"),
            PassiveRequested => write!(f, "request accepted: passive (zero torque until a stand request)"),
            PassiveHeld => write!(f, "passive (zero torque) by request: waiting for a stand request"),
            StandRequested => write!(f, "request accepted: stand (standing up once the inputs are good)"),
            AlreadyStanding { state } => {
                write!(f, "request accepted: stand (already in {})", state.name())
            }
            Choosing => write!(f, "standing, choosing the library entry for the request"),
            Planning { nearest, distance } => write!(
                f,
                "request accepted: planning between library entries (nearest: entry {nearest}, {distance:.3} away); standing meanwhile"
            ),
            LibraryEntry { motion, entry, distance } => write!(
                f,
                "request accepted: {}: library entry {entry} (trajectory_name), {distance:.3} from the request",
                motion.name()
            ),
            NearestAfterFailedPlan { motion, entry, distance, why } => write!(
                f,
                "request accepted: {}: planning between entries failed ({why}), playing the nearest library entry {entry} (trajectory_name), {distance:.3} from the request",
                motion.name()
            ),
            PlannedForRequest { motion, nearest, distance, plan_s } => write!(
                f,
                "request accepted: {}: planned for the request in {:.0} ms (trajectory_name), warm-started from library entry {nearest}, {distance:.3} from the request",
                motion.name(),
                1e3 * plan_s
            ),
            TooFarFromLibrary { motion, nearest, distance, limit } => write!(
                f,
                "no trajectory in the library fits: the nearest {motion} entry ({nearest}) is {distance:.3} from the request, beyond the library's reach of {limit:.3} (distance: 0.1 m of travel, 0.05 m of height and 30 deg count 1 each)"
            ),
            NoEntryForMotion { motion, with_obstacles } => {
                if with_obstacles {
                    write!(f, "no trajectory in the library fits: no {motion} entry clears the requested obstacles")
                } else {
                    write!(f, "no trajectory in the library fits: the library has no {motion} entry")
                }
            }
            LibraryUnavailable => write!(
                f,
                "the library's worker could not take or answer the request (its queue full, a failure in planning, or gone)"
            ),
        }
    }
}

/// What the controller reports every tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Status {
    pub state: StateId,
    pub wire_state: WireState,
    /// The request this status is about (0 before any).
    pub request_number: i64,
    /// Fraction of the trajectory played, 0..1.
    pub progress: f64,
    pub fault_code: FaultCode,
    pub detail: Detail,
    /// Faults since start.
    pub faults: u32,
    /// Ticks whose feed-forward torque was clamped to the robot's limit, since start.
    pub torque_clamps: u64,
    /// The trajectory the request is played with (`Controller::trajectory_name` names it).
    pub trajectory: TrajectoryRef,
    /// The request's distance from the library entry it is played with (None: no library
    /// entry involved).
    pub library_distance: Option<f64>,
}

/// Which trajectory a status is about.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TrajectoryRef {
    /// None yet (a library before its first request).
    #[default]
    None,
    /// The one trajectory the controller was built with (`--trajectory`, `--dat`).
    Loaded,
    /// Library entry `i` (index in the index's entries).
    Entry(u32),
    /// The trajectory planned for the request of this number.
    Planned(i64),
}

/// The answer to a request that arrived this tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reply {
    pub request_number: i64,
    pub accepted: bool,
    pub code: FaultCode,
    pub detail: Detail,
}

/// The result of one tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickOutput {
    pub command: LegCommand,
    pub status: Status,
    pub reply: Option<Reply>,
    /// The state changed this tick.
    pub state_changed: bool,
}

impl Default for TickOutput {
    fn default() -> Self {
        Self {
            command: LegCommand::zero_torque(),
            status: Status {
                state: StateId::Passive,
                wire_state: WireState::Idle,
                request_number: 0,
                progress: 0.0,
                fault_code: FaultCode::None,
                detail: Detail::None,
                faults: 0,
                torque_clamps: 0,
                trajectory: TrajectoryRef::None,
                library_distance: Option::None,
            },
            reply: None,
            state_changed: false,
        }
    }
}

/// Cosine ramp from 0 to 1 over `s` in [0, 1]: (weight, d weight / d s). Zero slope at both ends,
/// so a ramped target starts and stops without a velocity step.
pub fn smooth_ramp(s: f64) -> (f64, f64) {
    let s = s.clamp(0.0, 1.0);
    let w = 0.5 * (1.0 - (std::f64::consts::PI * s).cos());
    let dw = 0.5 * std::f64::consts::PI * (std::f64::consts::PI * s).sin();
    (w, dw)
}
