//! The reduced jump model: a single rigid body pushed by paired legs through the phases four feet
//! (net wrench linear in time), two feet (pair force quadratic in time), flight (ballistic), then
//! landing; the design vector with physical bounds that decodes into GRF polynomials; and the
//! per-sample body and leg state (IK, joint rates, `tau = J^T f`, swing path to the landing
//! posture) that both the fitness and the trajectory file use. The equations are in
//! `docs/formulation.md`.
use super::grf::{linear_force, position_from_force, quadratic_force, Move1d, Poly};
use super::task::{MotionKind, MotionPlane, ResolvedTask, Takeoff, Task, TaskError};
use crate::robot::kinematics::{KneeDirection, LegKinematics};
use crate::robot::{RobotDescription, JOINTS_PER_LEG, NUM_LEGS};
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// Gravity, m/s^2.
pub const GRAVITY_M_S2: f64 = 9.81;
/// Minimum normal force of a foot in contact, N (the paper's f_zmin).
pub const F_Z_MIN_N: f64 = 1.0;
/// Minimum height of every joint but the feet above the local ground, m (the paper's z_min).
pub const JOINT_Z_MIN_M: f64 = 0.05;
/// Landing attitude tolerance, rad (1 deg: half the 2 deg the SRB replay must meet).
pub const LANDING_ANGLE_TOL_RAD: f64 = 1.0 * std::f64::consts::PI / 180.0;
/// Sample period of the fitness and of the trajectory file, s (500 Hz, the controller tick).
pub const SAMPLE_DT_S: f64 = 0.002;
/// Window before touchdown in which a swing foot reaching the floor counts as landing early (the
/// body still turns, so one side lands first), not as a collision, s (10 control ticks).
pub const LANDING_WINDOW_S: f64 = 0.02;
/// Height resolution of the plan, m: a flight apex this close below the landing height counts as
/// reaching it (touchdown at the apex). A nanometre is far below anything the robot can resolve
/// and far above the rounding of `vz^2 + 2 g dz` (about 1e-15 m at these magnitudes); it is
/// applied in one place, [`flight_time`].
pub const HEIGHT_RESOLUTION_M: f64 = 1e-9;
/// Duration of the landing hold appended to the trajectory file, s.
pub const LANDING_HOLD_S: f64 = 0.3;

/// What one joint's drive can give, from the motor model of the description (Cheetah-Software's
/// `ActuatorModel`, the law the simulator applies): the per-joint clamp, the motor's peak torque
/// through the gear, and the battery voltage against the back EMF. A motoring joint (torque and
/// rate of one sign) loses torque linearly with speed and has none left at the no-load speed; a
/// braking one is not limited by the voltage within that speed. The paper checks the torque and
/// the rate apart; a plan that needs 19 N m from a knee at 99 % of its no-load speed would pass
/// that and then fall short on the robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveLimit {
    /// min(joint clamp, gear x motor peak), N m.
    pub cap_n_m: f64,
    /// Joint torque at zero speed when the battery voltage alone limits it, N m.
    pub stall_n_m: f64,
    /// Torque lost per unit of motoring speed, N m s / rad.
    pub slope_n_m_s_per_rad: f64,
}

impl DriveLimit {
    /// The drive of joint `joint` (0 ab/ad, 1 hip, 2 knee).
    pub fn new(robot: &RobotDescription, joint: usize) -> Self {
        let m = &robot.motor;
        let gr = robot.rotors.gear_ratio[joint];
        // Upstream: tau_motor = 1.5 kt (V - bemf) / R, bemf = 2 kt gr qd.
        let per_volt = gr * 1.5 * m.kt_n_m_per_a / m.resistance_ohm;
        DriveLimit {
            cap_n_m: robot.joints.tau_max_n_m[joint].min(gr * m.motor_tau_max_n_m),
            stall_n_m: per_volt * m.battery_voltage_v,
            slope_n_m_s_per_rad: per_volt * 2.0 * m.kt_n_m_per_a * gr,
        }
    }

    /// How far `|tau|` at rate `qd` lies beyond what the drive gives, N m (<= 0 inside).
    #[inline]
    pub fn excess(&self, tau: f64, qd: f64) -> f64 {
        let motoring_qd = if tau >= 0.0 { qd } else { -qd };
        tau.abs()
            - self
                .cap_n_m
                .min(self.stall_n_m - self.slope_n_m_s_per_rad * motoring_qd)
    }
}

/// The phase a sample belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    FourFeet,
    TwoFeet,
    Flight,
    Landing,
}

/// Priority levels, highest first: (name, unit).
pub const LEVELS: [(&str, &str); 10] = [
    ("landing height", "m"),
    ("landing attitude", "rad"),
    ("contact force", "N"),
    ("friction cone", "N"),
    ("leg reach", "m"),
    ("joint angle", "rad"),
    ("joint velocity", "rad/s"),
    ("joint torque", "N m"),
    ("joint clearance", "m"),
    ("obstacle", "m"),
];
pub const L_LAND_HEIGHT: usize = 0;
pub const L_LAND_ATTITUDE: usize = 1;
pub const L_CONTACT: usize = 2;
pub const L_FRICTION: usize = 3;
pub const L_REACH: usize = 4;
pub const L_ANGLE: usize = 5;
pub const L_VELOCITY: usize = 6;
pub const L_TORQUE: usize = 7;
pub const L_CLEARANCE: usize = 8;
pub const L_OBSTACLE: usize = 9;
pub const N_LEVELS: usize = LEVELS.len();

/// Names of the design variables of the planar motions (sagittal and lateral).
pub const PLANAR_DESIGN: [&str; 17] = [
    "four_feet_duration_s",
    "two_feet_duration_s",
    "s_t1_m",
    "z_t1_m",
    "theta_t1_rad",
    "vs_t1_m_s",
    "vz_t1_m_s",
    "omega_t1_rad_s",
    "s_takeoff_m",
    "z_takeoff_m",
    "vz_takeoff_m_s",
    "fz_takeoff_pair_n",
    "friction_ratio_takeoff",
    "tuck",
    "start_height_m",
    "foot_offset_last_pair_m",
    "foot_offset_first_pair_m",
];
/// Names of the design variables of the flips (the angle at t1 as a fraction of omega1 t1).
pub const FLIP_DESIGN: [&str; 17] = [
    "four_feet_duration_s",
    "two_feet_duration_s",
    "s_t1_m",
    "z_t1_m",
    "theta_t1_over_omega_t1_t1",
    "vs_t1_m_s",
    "vz_t1_m_s",
    "omega_t1_rad_s",
    "s_takeoff_m",
    "z_takeoff_m",
    "vz_takeoff_m_s",
    "fz_takeoff_pair_n",
    "friction_ratio_takeoff",
    "tuck",
    "start_height_m",
    "foot_offset_last_pair_m",
    "foot_offset_first_pair_m",
];
/// Names of the design variables of the jumps that take off from all four feet
/// ([`Takeoff::AllFeet`]): 12, as many as the paper's vector.
pub const ALL_FEET_DESIGN: [&str; 12] = [
    "four_feet_duration_s",
    "s_takeoff_m",
    "z_takeoff_m",
    "theta_takeoff_rad",
    "vz_takeoff_m_s",
    "fz_takeoff_n",
    "friction_ratio_takeoff",
    "last_pair_share_takeoff",
    "tuck",
    "start_height_m",
    "foot_offset_last_pair_m",
    "foot_offset_first_pair_m",
];
/// Names of the design variables of the yaw spin.
pub const YAW_DESIGN: [&str; 6] = [
    "four_feet_duration_s",
    "z_takeoff_m",
    "vz_takeoff_m_s",
    "yaw_takeoff_rad",
    "tuck",
    "start_height_m",
];

/// A task could not be set up for this robot.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error(transparent)]
    Task(#[from] TaskError),
    #[error("robot `{robot}`: {reason}")]
    Robot { robot: String, reason: String },
}

/// The body at one instant, from the plan alone (no leg kinematics).
#[derive(Clone, Copy, Debug)]
pub struct BodySample {
    pub phase: Phase,
    pub com_pos_world: Vector3<f64>,
    pub com_vel_world: Vector3<f64>,
    /// Planar angle about the motion axis (unwrapped), rad, and its rate, rad/s.
    pub theta_rad: f64,
    pub omega_rad_s: f64,
    pub rot_world_body: Rotation3<f64>,
    pub omega_body: Vector3<f64>,
    /// Ground reaction force on each foot, world frame, N (zero when not in contact).
    pub grf_world: [Vector3<f64>; NUM_LEGS],
    pub contact: [bool; NUM_LEGS],
}

/// The body and the legs at one instant.
#[derive(Clone, Copy, Debug)]
pub struct Sample {
    pub t_s: f64,
    pub body: BodySample,
    pub q: [Vector3<f64>; NUM_LEGS],
    pub qd: [Vector3<f64>; NUM_LEGS],
    pub tau: [Vector3<f64>; NUM_LEGS],
    /// World positions of the hip (thigh) pivot, knee and foot of each leg, m.
    pub hip_world: [Vector3<f64>; NUM_LEGS],
    pub knee_world: [Vector3<f64>; NUM_LEGS],
    pub foot_world: [Vector3<f64>; NUM_LEGS],
    /// Kinematics failed for this sample (IK out of reach or singular rates); values are stale.
    pub kinematics_failed: bool,
}

impl Default for Sample {
    fn default() -> Self {
        let z = Vector3::zeros();
        Sample {
            t_s: 0.0,
            body: BodySample {
                phase: Phase::FourFeet,
                com_pos_world: z,
                com_vel_world: z,
                theta_rad: 0.0,
                omega_rad_s: 0.0,
                rot_world_body: Rotation3::identity(),
                omega_body: z,
                grf_world: [z; NUM_LEGS],
                contact: [true; NUM_LEGS],
            },
            q: [z; NUM_LEGS],
            qd: [z; NUM_LEGS],
            tau: [z; NUM_LEGS],
            hip_world: [z; NUM_LEGS],
            knee_world: [z; NUM_LEGS],
            foot_world: [z; NUM_LEGS],
            kinematics_failed: false,
        }
    }
}

/// A decoded design vector: phase times and force/trajectory polynomials.
#[derive(Clone, Copy, Debug, Default)]
pub struct Plan {
    /// End of the four-feet phase, end of the two-feet phase (takeoff), touchdown, s.
    pub t1: f64,
    pub t2: f64,
    pub t3: f64,
    /// Four-feet phase: net force along s, z and net moment about the axis (linear), and the
    /// resulting CoM and angle polynomials with their derivatives.
    pub f1_s: Poly,
    pub f1_z: Poly,
    pub tau1: Poly,
    pub c1_s: Poly,
    pub c1_z: Poly,
    pub th1: Poly,
    pub v1_s: Poly,
    pub v1_z: Poly,
    pub om1: Poly,
    /// Two-feet phase (local time t - t1): the pair's force (quadratic), CoM, angle.
    pub f2_s: Poly,
    pub f2_z: Poly,
    pub c2_s: Poly,
    pub c2_z: Poly,
    pub th2: Poly,
    pub v2_s: Poly,
    pub v2_z: Poly,
    pub om2: Poly,
    /// Takeoff state.
    pub s_to: f64,
    pub z_to: f64,
    pub vs_to: f64,
    pub vz_to: f64,
    pub th_to: f64,
    pub om_to: f64,
    pub tuck: f64,
    /// CoM height of the start crouch, m.
    pub h0: f64,
    /// Stance foot positions, world, m (under the hips, shifted by the foot offsets).
    pub foot_world: [Vector3<f64>; NUM_LEGS],
    /// Landing attitude error, rad, and missing height if the flight never reaches the landing
    /// height, m.
    pub landing_angle_err_rad: f64,
    pub landing_height_short_m: f64,
}

/// Sines and cosines of a leg's ab/ad angle, hip angle and hip + knee angle, shared by the
/// Jacobian and the joint positions of one sample.
#[derive(Clone, Copy, Debug)]
pub struct LegTrig {
    pub s0: f64,
    pub c0: f64,
    pub s1: f64,
    pub c1: f64,
    pub s12: f64,
    pub c12: f64,
}

impl LegTrig {
    #[inline]
    pub fn new(q: &Vector3<f64>) -> Self {
        let (s0, c0) = q[0].sin_cos();
        let (s1, c1) = q[1].sin_cos();
        let (s12, c12) = (q[1] + q[2]).sin_cos();
        LegTrig {
            s0,
            c0,
            s1,
            c1,
            s12,
            c12,
        }
    }
}

/// A stance leg at one sample: joint angles, rates, torques, and the sines of the angles.
type StanceLeg = (Vector3<f64>, Vector3<f64>, Vector3<f64>, LegTrig);

/// Swing state of one leg: joint angles and rates at lift-off.
#[derive(Clone, Copy, Debug, Default)]
pub struct SwingStart {
    pub started: bool,
    pub t_lift: f64,
    pub q0: Vector3<f64>,
    pub v0: Vector3<f64>,
    /// Landing posture: the stand foot position, dropped onto the landing ground at the actual
    /// touchdown pose (so a landing within the attitude tolerance puts every foot exactly on the
    /// ground at touchdown, none below it before).
    pub q_land: Vector3<f64>,
}

/// Sequential state of a walk over the samples (IK branch tracking, swing starts).
#[derive(Clone, Copy, Debug, Default)]
pub struct Walker {
    pub q_prev: [Vector3<f64>; NUM_LEGS],
    pub swing: [SwingStart; NUM_LEGS],
}

/// The jump problem: a task on a robot, its design vector, its bounds and its model.
#[derive(Clone, Debug)]
pub struct JumpProblem {
    pub robot: RobotDescription,
    pub task: ResolvedTask,
    pub kin: LegKinematics,
    pub plane: MotionPlane,
    pub mass_kg: f64,
    /// Inertia about the motion's axis, kg m^2.
    pub inertia_axis_kg_m2: f64,
    /// The two legs of the pair that pushes last, and of the pair that lifts first at t1.
    pub last_pair: [usize; 2],
    pub first_pair: [usize; 2],
    /// Legs whose kinematics are computed; the others mirror them (see [`Self::mirror_of`]).
    pub computed_legs: &'static [usize],
    /// Stance foot positions, world, m.
    pub foot_stance_world: [Vector3<f64>; NUM_LEGS],
    /// Range of the start crouch height (a design variable unless the task fixes it), m.
    pub start_height_range_m: (f64, f64),
    /// CoM height above the landing ground at touchdown (the stand posture), m.
    pub land_height_m: f64,
    /// Where the plan lands along the travel axis, m, and at which planar angle, rad: the task's
    /// target plus `aim`.
    pub s_target_m: f64,
    pub theta_target_rad: f64,
    /// How far from the task's target the plan aims (refinement against the closed loop).
    pub aim: Aim,
    pub q_start: [Vector3<f64>; NUM_LEGS],
    pub q_land: [Vector3<f64>; NUM_LEGS],
    pub q_tuck: [Vector3<f64>; NUM_LEGS],
    /// Largest vertical force one leg can hold at the start crouch within its torque limits, N.
    pub f_leg_max_n: f64,
    /// Upper bound of the takeoff speed the legs can produce, m/s.
    pub v_max_m_s: f64,
    /// Friction coefficient of the cone the contact forces stay in (`ResolvedTask::planning_friction`).
    pub mu: f64,
    /// The drive of each joint kind (ab/ad, hip, knee): the torque level's limit.
    pub drive: [DriveLimit; JOINTS_PER_LEG],
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub names: &'static [&'static str],
    pub dt_s: f64,
}

/// An offset of the point a plan lands on from the task's target: the closed loop's error turned
/// back (`jump-library plan` refines a plan by aiming it where the robot then lands on the target).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Aim {
    /// Along the motion's travel axis, m (0 for the spin).
    pub travel_m: f64,
    /// About the motion's rotation axis, rad, in the planar angle's sense.
    pub rotation_rad: f64,
}

impl Aim {
    pub fn is_zero(&self) -> bool {
        self.travel_m == 0.0 && self.rotation_rad == 0.0
    }
}

fn rot_about(plane: MotionPlane, theta: f64) -> Rotation3<f64> {
    let (s, c) = theta.sin_cos();
    let m = match plane {
        // Pitch about +y.
        MotionPlane::Sagittal => Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c),
        // The planar angle is about -x: R_x(-theta).
        MotionPlane::Lateral => Matrix3::new(1.0, 0.0, 0.0, 0.0, c, s, 0.0, -s, c),
        MotionPlane::Yaw => Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
    };
    Rotation3::from_matrix_unchecked(m)
}

impl JumpProblem {
    /// Sets up `task` on `robot`.
    pub fn new(robot: &RobotDescription, task: &Task) -> Result<Self, SetupError> {
        let kin = LegKinematics::new(robot);
        let leg_len = kin.l2_m + kin.l3_m;
        let task = task.resolve(leg_len)?;
        let m = task.motion;
        let plane = m.plane();
        let mass = robot.srb.mass_kg;
        let inertia = robot.srb_inertia_body_diag_kg_m2();
        let inertia_axis = match plane {
            MotionPlane::Sagittal => inertia[1],
            MotionPlane::Lateral => inertia[0],
            MotionPlane::Yaw => inertia[2],
        };
        let bad = |reason: String| SetupError::Robot {
            robot: robot.name.clone(),
            reason,
        };
        let h_range = match task.start_height_m {
            Some(h) => (h, h),
            None => (0.4 * leg_len, 0.7 * leg_len),
        };
        // The reference crouch for the IK seed and the force capacity: the middle of the range.
        let h0 = 0.5 * (h_range.0 + h_range.1);
        let mut q_start = [Vector3::zeros(); NUM_LEGS];
        let mut q_land = [Vector3::zeros(); NUM_LEGS];
        let mut q_tuck = [Vector3::zeros(); NUM_LEGS];
        let mut foot_stance_world = [Vector3::zeros(); NUM_LEGS];
        let stand = Vector3::from(robot.stand_q_rad);
        let land_foot = kin.foot_pos_hip(1, &stand);
        let land_height = -land_foot[2];
        // Tucked posture: knee folded to 90 % of its range, foot under the hip.
        let qk = robot.joints.q_min_rad[2]
            + 0.9 * (robot.joints.q_max_rad[2] - robot.joints.q_min_rad[2]);
        let qh = -(kin.l3_m * qk.sin()).atan2(kin.l2_m + kin.l3_m * qk.cos());
        let mut f_leg_max = f64::INFINITY;
        for leg in 0..NUM_LEGS {
            let lat = crate::robot::side_sign(leg) * (kin.l1_m + kin.l4_m);
            let p = Vector3::new(0.0, lat, -h0);
            let q = kin
                .inverse_kinematics(leg, &p, KneeDirection::Backward)
                .map_err(|e| bad(format!("start crouch at {h0} m is not reachable: {e}")))?;
            q_start[leg] = q;
            let pivot = Vector3::from(robot.abad_pivot_body_m(leg));
            foot_stance_world[leg] = Vector3::new(0.0, 0.0, h0) + pivot + p;
            foot_stance_world[leg][2] = 0.0;
            q_land[leg] = stand;
            q_tuck[leg] = Vector3::new(0.0, qh, qk);
            let j = kin.foot_jacobian_hip(leg, &q);
            for jt in 0..JOINTS_PER_LEG {
                let jz = j[(2, jt)].abs();
                if jz > 1e-9 {
                    f_leg_max = f_leg_max.min(robot.joints.tau_max_n_m[jt] / jz);
                }
            }
        }
        let g = GRAVITY_M_S2;
        let stroke = 0.95 * leg_len - h0;
        let accel = 4.0 * f_leg_max / mass - g;
        if accel <= 0.0 {
            return Err(bad(format!(
                "the legs cannot lift the robot: 4 x {f_leg_max:.1} N < m g = {:.1} N",
                mass * g
            )));
        }
        let v_max = (2.0 * accel * stroke).sqrt();
        let travel = task.travel_m();
        let dir = if travel > 0.0 {
            1.0
        } else if travel < 0.0 {
            -1.0
        } else {
            0.0
        };
        if task.dz_m != 0.0 && plane != MotionPlane::Yaw {
            // The start feet stand on the start floor and the landing feet on the platform, so
            // the edge must lie beyond the leading start feet and short of the trailing landing
            // feet. The foot offsets only move start feet back from the edge, and the landing
            // posture puts the feet where the stand posture does.
            let along = |v: &Vector3<f64>| match plane {
                MotionPlane::Sagittal => v[0],
                _ => v[1],
            };
            let lead = foot_stance_world
                .iter()
                .map(|f| dir * along(f))
                .fold(f64::MIN, f64::max);
            let trail = (0..NUM_LEGS)
                .map(|leg| {
                    let p =
                        Vector3::from(robot.abad_pivot_body_m(leg)) + kin.foot_pos_hip(leg, &stand);
                    -dir * along(&p)
                })
                .fold(f64::MIN, f64::max);
            let edge = dir * task.platform_edge_m;
            if !(edge > lead && dir * travel - edge > trail) {
                return Err(SetupError::Task(TaskError {
                    field: "platform_edge_m".into(),
                    reason: format!(
                        "the platform edge at {} m must lie beyond the start feet ({:.3} m from \
                         the start CoM) and short of the landing feet ({:.3} m before the landing \
                         CoM at {travel} m)",
                        task.platform_edge_m,
                        dir * lead,
                        trail
                    ),
                }));
            }
        }
        let theta_target = m.rotation_sign() * task.rotation_deg.to_radians();
        // Pairs: the pair that pushes last is the trailing one for jumps and the one the body
        // rotates over for flips.
        let (last_pair, first_pair) = match m {
            MotionKind::FrontJump | MotionKind::BackFlip => ([2, 3], [0, 1]),
            MotionKind::RearJump | MotionKind::FrontFlip => ([0, 1], [2, 3]),
            MotionKind::LeftJump | MotionKind::RightFlip => ([0, 2], [1, 3]),
            MotionKind::RightJump | MotionKind::LeftFlip => ([1, 3], [0, 2]),
            MotionKind::YawSpin => ([0, 1], [2, 3]),
        };
        let computed_legs: &'static [usize] = match plane {
            MotionPlane::Sagittal => &[0, 2],
            MotionPlane::Lateral => &[0, 1],
            MotionPlane::Yaw => &[0, 1, 2, 3],
        };
        let mu = task.planning_friction();
        let mut p = JumpProblem {
            mu,
            robot: robot.clone(),
            task,
            kin,
            plane,
            mass_kg: mass,
            inertia_axis_kg_m2: inertia_axis,
            last_pair,
            first_pair,
            computed_legs,
            foot_stance_world,
            start_height_range_m: h_range,
            land_height_m: land_height,
            s_target_m: travel,
            theta_target_rad: theta_target,
            aim: Aim::default(),
            q_start,
            q_land,
            q_tuck,
            f_leg_max_n: f_leg_max,
            v_max_m_s: v_max,
            drive: [0, 1, 2].map(|j| DriveLimit::new(robot, j)),
            lower: Vec::new(),
            upper: Vec::new(),
            names: &PLANAR_DESIGN,
            dt_s: SAMPLE_DT_S,
        };
        p.set_bounds(dir);
        Ok(p)
    }

    /// The same problem aiming at the task's target plus `aim` (the design vector and its bounds
    /// are unchanged).
    pub fn with_aim(&self, aim: Aim) -> JumpProblem {
        let mut p = self.clone();
        let travel = self.plane.travel_axis().map_or(0.0, |_| aim.travel_m);
        p.s_target_m = self.s_target_m - self.aim.travel_m + travel;
        p.theta_target_rad = self.theta_target_rad - self.aim.rotation_rad + aim.rotation_rad;
        p.aim = Aim {
            travel_m: travel,
            rotation_rad: aim.rotation_rad,
        };
        p
    }

    /// Bounds of every design variable from the robot and the motion (see docs/formulation.md).
    fn set_bounds(&mut self, dir: f64) {
        let l = self.kin.l2_m + self.kin.l3_m;
        let (h_lo, h_hi) = self.start_height_range_m;
        let h0 = h_lo;
        let vmax = self.v_max_m_s;
        let mg = self.mass_kg * GRAVITY_M_S2;
        let flip = self.task.motion.is_flip();
        let rdir = self.theta_target_rad.signum();
        let dur = (0.05, 0.4);
        if self.plane == MotionPlane::Yaw {
            self.names = &YAW_DESIGN;
            let yaw_lim = 0.5;
            let (ylo, yhi) = if rdir >= 0.0 {
                (0.0, yaw_lim)
            } else {
                (-yaw_lim, 0.0)
            };
            self.lower = vec![dur.0, h_hi, 0.3, ylo, 0.0, h_lo];
            self.upper = vec![dur.1, 0.95 * l, vmax, yhi, 1.0, h_hi];
            return;
        }
        if flip {
            self.names = &FLIP_DESIGN;
        }
        let signed = |d: f64, lo: f64, hi: f64| if d >= 0.0 { (lo, hi) } else { (-hi, -lo) };
        let s1 = if dir == 0.0 {
            (-0.4 * l, 0.4 * l)
        } else {
            signed(dir, -0.1 * l, 0.4 * l)
        };
        // Flips: the angle at t1 as the fraction theta1 / (omega1 t1), which lies in [1/3, 2/3]
        // exactly when the linear moment from rest never turns the body backwards (see
        // docs/formulation.md); jumps may counter-rotate and keep the angle itself.
        let th1 = if flip {
            (1.0 / 3.0, 2.0 / 3.0)
        } else {
            (-0.5, 0.5)
        };
        let vs1 = if dir == 0.0 {
            (-0.5 * vmax, 0.5 * vmax)
        } else {
            signed(dir, -0.5, 0.5 * vmax)
        };
        let om1 = if flip {
            signed(rdir, 0.0, 10.0)
        } else {
            (-4.0, 4.0)
        };
        let s_last = self.stance_s(self.last_pair[0]);
        // Lever of a foot from the CoM across the motion plane's long side.
        let lever = match self.plane {
            MotionPlane::Sagittal => self.robot.legs.abad_pivot_body_m[0],
            _ => self.foot_stance_world[1][1],
        };
        // Feet may be placed behind their hips (never ahead: the knee bends backward, so a foot
        // ahead of its hip lowers the knee toward the floor), as far as the leg reaches at 80 %
        // of its length from the deepest crouch.
        let foot_reach = ((0.8 * l).powi(2) - h_lo * h_lo).max(0.0).sqrt();
        // Lateral motions move the feet across the travel axis, where "behind the hip" has no
        // meaning: outward (widening the stance) as far as the leg reaches, inward by at most half
        // the nominal half-width, so that the feet never cross under the body (the legs would
        // collide, which no level checks, and the crouch into such a stance rolls the robot over).
        let (off_lo, off_hi) = if self.plane == MotionPlane::Lateral {
            let half_width = self.foot_stance_world[1][1];
            (-0.5 * half_width, foot_reach)
        } else {
            (-foot_reach, 0.0)
        };
        if self.task.takeoff == Takeoff::AllFeet {
            // The two phases' variables collapse into one push: its duration spans both phases'
            // ranges; the takeoff state is bounded like the four-feet state at t1 (all feet down:
            // legs not straight, the pitch the stroke allows), the CoM along the travel axis like
            // the last pair's takeoff; the takeoff force is the whole body's, shared between the
            // pairs by `last_pair_share_takeoff`.
            self.names = &ALL_FEET_DESIGN;
            let (a, b) = signed(dir, -0.15, 0.8 * l + lever);
            let s2 = (s_last + a, s_last + b);
            self.lower = vec![
                dur.0,
                s2.0,
                0.5 * l,
                th1.0,
                0.3,
                4.0 * 2.0 * F_Z_MIN_N,
                -self.mu,
                0.0,
                0.0,
                h_lo,
                off_lo,
                off_lo,
            ];
            self.upper = vec![
                dur.1 + dur.1,
                s2.1,
                0.95 * l,
                th1.1,
                vmax,
                mg,
                self.mu,
                1.0,
                1.0,
                h_hi,
                off_hi,
                off_hi,
            ];
            return;
        }
        let s2 = if flip {
            (s_last - 0.5 * l, s_last + 0.5 * l)
        } else {
            let (a, b) = signed(dir, -0.15, 0.8 * l + lever);
            (s_last + a, s_last + b)
        };
        self.lower = vec![
            dur.0,
            dur.0,
            s1.0,
            h0 - 0.1 * l,
            th1.0,
            vs1.0,
            -0.5,
            om1.0,
            s2.0,
            0.5 * l,
            0.3,
            2.0 * F_Z_MIN_N,
            -self.mu,
            0.0,
            h_lo,
            off_lo,
            off_lo,
        ];
        self.upper = vec![
            dur.1,
            dur.1,
            s1.1,
            0.95 * l,
            th1.1,
            vs1.1,
            0.6 * vmax,
            om1.1,
            s2.1,
            l + lever,
            vmax,
            mg,
            self.mu,
            1.0,
            h_hi,
            off_hi,
            off_hi,
        ];
    }

    /// The planar coordinate along the travel axis of a stance foot of a plan.
    #[inline]
    pub fn plan_s(&self, plan: &Plan, leg: usize) -> f64 {
        match self.plane {
            MotionPlane::Sagittal => plan.foot_world[leg][0],
            MotionPlane::Lateral => plan.foot_world[leg][1],
            MotionPlane::Yaw => 0.0,
        }
    }

    /// The planar coordinate along the travel axis of a nominal stance foot (under its hip).
    pub fn stance_s(&self, leg: usize) -> f64 {
        match self.plane {
            MotionPlane::Sagittal => self.foot_stance_world[leg][0],
            MotionPlane::Lateral => self.foot_stance_world[leg][1],
            MotionPlane::Yaw => 0.0,
        }
    }

    /// Coordinate along the travel axis of a world point.
    #[inline]
    pub fn travel_coord(&self, p: &Vector3<f64>) -> f64 {
        match self.plane {
            MotionPlane::Lateral => p[1],
            _ => p[0],
        }
    }

    /// Height of the ground under a point at travel coordinate `s` (the platform of `dz`).
    #[inline]
    pub fn ground_height(&self, s: f64) -> f64 {
        let t = &self.task;
        if t.dz_m == 0.0 {
            return 0.0;
        }
        let beyond = if t.travel_m() >= 0.0 {
            s >= t.platform_edge_m
        } else {
            s <= t.platform_edge_m
        };
        if beyond {
            t.dz_m
        } else {
            0.0
        }
    }

    /// For a leg not in `computed_legs`: the computed leg it copies, and whether it mirrors
    /// left/right (sagittal: legs 1, 3 mirror 0, 2) or front/back (lateral: legs 2, 3 copy 0, 1).
    pub fn mirror_of(&self, leg: usize) -> Option<usize> {
        match self.plane {
            MotionPlane::Sagittal => match leg {
                1 => Some(0),
                3 => Some(2),
                _ => None,
            },
            MotionPlane::Lateral => match leg {
                2 => Some(0),
                3 => Some(1),
                _ => None,
            },
            MotionPlane::Yaw => None,
        }
    }

    /// Decodes a design vector into `plan` (landing levels included). Returns false if a
    /// phase duration is not positive (never within bounds).
    pub fn decode(&self, x: &[f64], plan: &mut Plan) -> bool {
        let g = GRAVITY_M_S2;
        let m = self.mass_kg;
        let ia = self.inertia_axis_kg_m2;
        if self.plane == MotionPlane::Yaw {
            let (d1, z1, vz1, psi1, tuck, h0) = (x[0], x[1], x[2], x[3], x[4], x[5]);
            plan.h0 = h0;
            plan.foot_world = self.foot_stance_world;
            if d1 <= 0.0 {
                return false;
            }
            plan.t1 = d1;
            plan.t2 = d1;
            let (a, b) = linear_force(
                m,
                -g,
                d1,
                Move1d {
                    p0: h0,
                    v0: 0.0,
                    p1: z1,
                    v1: vz1,
                },
            );
            plan.f1_z = Poly::from_coeffs(&[a, b]);
            plan.c1_z = position_from_force(&plan.f1_z, m, -g, h0, 0.0);
            plan.f1_s = Poly::ZERO;
            plan.c1_s = Poly::ZERO;
            let Some(tf) = self.flight_to_landing(plan, z1, vz1) else {
                return true;
            };
            let om1 = (self.theta_target_rad - psi1) / tf;
            let (ta, tb) = linear_force(
                ia,
                0.0,
                d1,
                Move1d {
                    p0: 0.0,
                    v0: 0.0,
                    p1: psi1,
                    v1: om1,
                },
            );
            plan.tau1 = Poly::from_coeffs(&[ta, tb]);
            plan.th1 = position_from_force(&plan.tau1, ia, 0.0, 0.0, 0.0);
            plan.v1_s = Poly::ZERO;
            plan.v1_z = plan.c1_z.derivative();
            plan.om1 = plan.th1.derivative();
            plan.s_to = 0.0;
            plan.z_to = z1;
            plan.vs_to = 0.0;
            plan.vz_to = vz1;
            plan.th_to = psi1;
            plan.om_to = om1;
            plan.t3 = d1 + tf;
            plan.tuck = tuck;
            plan.landing_angle_err_rad = (psi1 + om1 * tf - self.theta_target_rad).abs();
            return true;
        }
        if self.task.takeoff == Takeoff::AllFeet {
            return self.decode_all_feet(x, plan);
        }
        let (d1, d2) = (x[0], x[1]);
        let (s1, z1, vs1, vz1, om1) = (x[2], x[3], x[5], x[6], x[7]);
        let th1 = if self.task.motion.is_flip() {
            x[4] * om1 * d1
        } else {
            x[4]
        };
        let (s2, z2, vz2, fz_end, kappa, tuck) = (x[8], x[9], x[10], x[11], x[12], x[13]);
        let h0 = x[14];
        plan.h0 = h0;
        self.place_feet(plan, x[15], x[16]);
        if d1 <= 0.0 || d2 <= 0.0 {
            return false;
        }
        plan.t1 = d1;
        plan.t2 = d1 + d2;
        plan.tuck = tuck;
        // Four feet: the net planar wrench is linear; each coordinate is a 2x2 solve.
        let (a, b) = linear_force(
            m,
            0.0,
            d1,
            Move1d {
                p0: 0.0,
                v0: 0.0,
                p1: s1,
                v1: vs1,
            },
        );
        plan.f1_s = Poly::from_coeffs(&[a, b]);
        let (a, b) = linear_force(
            m,
            -g,
            d1,
            Move1d {
                p0: h0,
                v0: 0.0,
                p1: z1,
                v1: vz1,
            },
        );
        plan.f1_z = Poly::from_coeffs(&[a, b]);
        let (a, b) = linear_force(
            ia,
            0.0,
            d1,
            Move1d {
                p0: 0.0,
                v0: 0.0,
                p1: th1,
                v1: om1,
            },
        );
        plan.tau1 = Poly::from_coeffs(&[a, b]);
        self.four_feet_motion(plan, h0);
        // Flight time from the takeoff height and vertical speed to the landing height; the
        // takeoff speed along the travel axis then lands the CoM exactly on the target.
        let Some(tf) = self.flight_to_landing(plan, z2, vz2) else {
            return true;
        };
        let vs2 = (self.s_target_m - s2) / tf;
        // Two feet: quadratic pair force with its takeoff value given.
        plan.f2_s = quadratic_force(
            m,
            0.0,
            d2,
            Move1d {
                p0: s1,
                v0: vs1,
                p1: s2,
                v1: vs2,
            },
            kappa * fz_end,
        );
        plan.f2_z = quadratic_force(
            m,
            -g,
            d2,
            Move1d {
                p0: z1,
                v0: vz1,
                p1: z2,
                v1: vz2,
            },
            fz_end,
        );
        plan.c2_s = position_from_force(&plan.f2_s, m, 0.0, s1, vs1);
        plan.c2_z = position_from_force(&plan.f2_z, m, -g, z1, vz1);
        plan.v2_s = plan.c2_s.derivative();
        plan.v2_z = plan.c2_z.derivative();
        // Moment about the axis of the pair force at the pair's feet: r_z f_s - r_s f_z, with
        // r = foot - CoM; the pitch follows by integration (not imposed: one contact line is
        // underactuated in pitch).
        let s_foot = self.plan_s(plan, self.last_pair[0]);
        let r_z = plan.c2_z.scale(-1.0);
        let r_s = Poly::from_coeffs(&[s_foot]).add(&plan.c2_s.scale(-1.0));
        let tau2 = r_z.mul(&plan.f2_s).add(&r_s.mul(&plan.f2_z).scale(-1.0));
        plan.om2 = tau2.scale(1.0 / ia).integral(om1);
        plan.th2 = plan.om2.integral(th1);
        plan.s_to = s2;
        plan.z_to = z2;
        plan.vs_to = vs2;
        plan.vz_to = vz2;
        plan.th_to = plan.th2.eval(d2);
        plan.om_to = plan.om2.eval(d2);
        plan.t3 = plan.t2 + tf;
        plan.landing_angle_err_rad = (plan.th_to + plan.om_to * tf - self.theta_target_rad).abs();
        true
    }

    /// The ballistic flight from a takeoff at height `z` rising at `vz` to the landing height:
    /// its duration, or `None` when the apex stays below (the missing height goes into
    /// `plan.landing_height_short_m`, the landing level).
    fn flight_to_landing(&self, plan: &mut Plan, z: f64, vz: f64) -> Option<f64> {
        match flight_time(z, vz, self.land_height_m + self.task.dz_m) {
            Ok(tf) => {
                plan.landing_height_short_m = 0.0;
                Some(tf)
            }
            Err(short) => {
                plan.landing_height_short_m = short;
                plan.landing_angle_err_rad = 0.0;
                None
            }
        }
    }

    /// Places the stance feet of a planar plan by the foot offsets of the last and first pair.
    fn place_feet(&self, plan: &mut Plan, off_last: f64, off_first: f64) {
        plan.foot_world = self.foot_stance_world;
        let axis = if self.plane == MotionPlane::Lateral {
            1
        } else {
            0
        };
        for (pair, off) in [(self.last_pair, off_last), (self.first_pair, off_first)] {
            for leg in pair {
                // Lateral: positive offsets widen the stance (outward of each side).
                let sign = if axis == 1 {
                    crate::robot::side_sign(leg)
                } else {
                    1.0
                };
                plan.foot_world[leg][axis] += sign * off;
            }
        }
    }

    /// The CoM and angle of the four-feet phase from rest at (0, h0, 0) under its net wrench.
    fn four_feet_motion(&self, plan: &mut Plan, h0: f64) {
        let (m, ia) = (self.mass_kg, self.inertia_axis_kg_m2);
        plan.c1_s = position_from_force(&plan.f1_s, m, 0.0, 0.0, 0.0);
        plan.c1_z = position_from_force(&plan.f1_z, m, -GRAVITY_M_S2, h0, 0.0);
        plan.th1 = position_from_force(&plan.tau1, ia, 0.0, 0.0, 0.0);
        plan.v1_s = plan.c1_s.derivative();
        plan.v1_z = plan.c1_z.derivative();
        plan.om1 = plan.th1.derivative();
    }

    /// [`Self::decode`] for [`Takeoff::AllFeet`]: one four-feet push from rest to the takeoff
    /// state, the net wrench quadratic in time with its takeoff values given (docs/formulation.md
    /// section 3), then flight. Both contact lines stay down, so the angle is imposed like the
    /// CoM: the takeoff angle is a design variable and the takeoff rate lands on the target angle.
    fn decode_all_feet(&self, x: &[f64], plan: &mut Plan) -> bool {
        let g = GRAVITY_M_S2;
        let m = self.mass_kg;
        let ia = self.inertia_axis_kg_m2;
        let (d1, s2, z2, th2, vz2) = (x[0], x[1], x[2], x[3], x[4]);
        let (fz_end, kappa, share, tuck, h0) = (x[5], x[6], x[7], x[8], x[9]);
        plan.h0 = h0;
        self.place_feet(plan, x[10], x[11]);
        if d1 <= 0.0 {
            return false;
        }
        plan.t1 = d1;
        plan.t2 = d1;
        plan.tuck = tuck;
        plan.f2_s = Poly::ZERO;
        plan.f2_z = Poly::ZERO;
        let Some(tf) = self.flight_to_landing(plan, z2, vz2) else {
            return true;
        };
        let vs2 = (self.s_target_m - s2) / tf;
        let om2 = (self.theta_target_rad - th2) / tf;
        let fs_end = kappa * fz_end;
        plan.f1_s = quadratic_force(
            m,
            0.0,
            d1,
            Move1d {
                p0: 0.0,
                v0: 0.0,
                p1: s2,
                v1: vs2,
            },
            fs_end,
        );
        plan.f1_z = quadratic_force(
            m,
            -g,
            d1,
            Move1d {
                p0: h0,
                v0: 0.0,
                p1: z2,
                v1: vz2,
            },
            fz_end,
        );
        // The takeoff moment that gives the last pair `share` of the vertical force: the inverse
        // of the split in `body_at` at the takeoff state.
        let ra = self.plan_s(plan, self.last_pair[0]) - s2;
        let rb = self.plan_s(plan, self.first_pair[0]) - s2;
        let fza = share * fz_end;
        let tau_end = -(fza * (ra - rb) + rb * fz_end) - z2 * fs_end;
        plan.tau1 = quadratic_force(
            ia,
            0.0,
            d1,
            Move1d {
                p0: 0.0,
                v0: 0.0,
                p1: th2,
                v1: om2,
            },
            tau_end,
        );
        self.four_feet_motion(plan, h0);
        plan.s_to = s2;
        plan.z_to = z2;
        plan.vs_to = vs2;
        plan.vz_to = vz2;
        plan.th_to = th2;
        plan.om_to = om2;
        plan.t3 = d1 + tf;
        plan.landing_angle_err_rad = (th2 + om2 * tf - self.theta_target_rad).abs();
        true
    }

    /// The body at time `t` (0 <= t <= t3).
    pub fn body_at(&self, plan: &Plan, t: f64) -> BodySample {
        let zero = Vector3::zeros();
        let mut grf = [zero; NUM_LEGS];
        let mut contact = [false; NUM_LEGS];
        let (phase, s, z, vs, vz, th, om);
        if t < plan.t1 {
            phase = Phase::FourFeet;
            s = plan.c1_s.eval(t);
            z = plan.c1_z.eval(t);
            vs = plan.v1_s.eval(t);
            vz = plan.v1_z.eval(t);
            th = plan.th1.eval(t);
            om = plan.om1.eval(t);
            contact = [true; NUM_LEGS];
            let fs = plan.f1_s.eval(t);
            let fz = plan.f1_z.eval(t);
            let tau = plan.tau1.eval(t);
            if self.plane == MotionPlane::Yaw {
                for (leg, f) in grf.iter_mut().enumerate() {
                    let r = plan.foot_world[leg];
                    let rh = r[0].hypot(r[1]);
                    let ft = tau / (4.0 * rh);
                    *f = Vector3::new(-r[1] / rh * ft, r[0] / rh * ft, fz / 4.0);
                }
            } else {
                // Split the net wrench between the pairs: vertical split from the moment, the
                // horizontal force in proportion to the vertical (equal friction ratio).
                let (a, b) = (self.last_pair[0], self.first_pair[0]);
                let ra = self.plan_s(plan, a) - s;
                let rb = self.plan_s(plan, b) - s;
                let mom = -tau - z * fs;
                let fza = (mom - rb * fz) / (ra - rb);
                let fzb = fz - fza;
                let (fsa, fsb) = if fz.abs() > 1e-9 {
                    (fs * fza / fz, fs * fzb / fz)
                } else {
                    (fs / 2.0, fs / 2.0)
                };
                for (pair, fs_p, fz_p) in [(self.last_pair, fsa, fza), (self.first_pair, fsb, fzb)]
                {
                    for leg in pair {
                        grf[leg] = self.planar_vec(fs_p / 2.0, fz_p / 2.0);
                    }
                }
            }
        } else if t < plan.t2 {
            phase = Phase::TwoFeet;
            let tl = t - plan.t1;
            s = plan.c2_s.eval(tl);
            z = plan.c2_z.eval(tl);
            vs = plan.v2_s.eval(tl);
            vz = plan.v2_z.eval(tl);
            th = plan.th2.eval(tl);
            om = plan.om2.eval(tl);
            let fs = plan.f2_s.eval(tl);
            let fz = plan.f2_z.eval(tl);
            for leg in self.last_pair {
                contact[leg] = true;
                grf[leg] = self.planar_vec(fs / 2.0, fz / 2.0);
            }
        } else {
            phase = Phase::Flight;
            let tl = t - plan.t2;
            s = plan.s_to + plan.vs_to * tl;
            z = plan.z_to + plan.vz_to * tl - 0.5 * GRAVITY_M_S2 * tl * tl;
            vs = plan.vs_to;
            vz = plan.vz_to - GRAVITY_M_S2 * tl;
            th = plan.th_to + plan.om_to * tl;
            om = plan.om_to;
        }
        let (pos, vel, omega_body) = match self.plane {
            MotionPlane::Sagittal => (
                Vector3::new(s, 0.0, z),
                Vector3::new(vs, 0.0, vz),
                Vector3::new(0.0, om, 0.0),
            ),
            MotionPlane::Lateral => (
                Vector3::new(0.0, s, z),
                Vector3::new(0.0, vs, vz),
                Vector3::new(-om, 0.0, 0.0),
            ),
            MotionPlane::Yaw => (
                Vector3::new(0.0, 0.0, z),
                Vector3::new(0.0, 0.0, vz),
                Vector3::new(0.0, 0.0, om),
            ),
        };
        BodySample {
            phase,
            com_pos_world: pos,
            com_vel_world: vel,
            theta_rad: th,
            omega_rad_s: om,
            rot_world_body: rot_about(self.plane, th),
            omega_body,
            grf_world: grf,
            contact,
        }
    }

    #[inline]
    fn planar_vec(&self, fs: f64, fz: f64) -> Vector3<f64> {
        match self.plane {
            MotionPlane::Lateral => Vector3::new(0.0, fs, fz),
            _ => Vector3::new(fs, 0.0, fz),
        }
    }

    /// A stance foot in the hip frame and its velocity relative to the body, from the body pose.
    #[inline]
    pub fn stance_foot_hip(
        &self,
        plan: &Plan,
        body: &BodySample,
        leg: usize,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let rel_world = plan.foot_world[leg] - body.com_pos_world;
        let p_body = body.rot_world_body.inverse_transform_vector(&rel_world);
        let v_rel = body
            .rot_world_body
            .inverse_transform_vector(&(-body.com_vel_world))
            - body.omega_body.cross(&p_body);
        (
            p_body - Vector3::from(self.robot.abad_pivot_body_m(leg)),
            v_rel,
        )
    }

    /// How far a hip-frame foot target lies outside the leg's reach, m (0 inside).
    #[inline]
    pub fn reach_excess(&self, leg: usize, p: &Vector3<f64>) -> f64 {
        let lat = self.kin.l1_m + self.kin.l4_m;
        let radial = p[1].hypot(p[2]);
        let mut ex = (lat - radial).max(0.0);
        let a_sq = (radial * radial - lat * lat).max(0.0);
        let d = (p[0] * p[0] + a_sq).sqrt();
        let (l2, l3) = (self.kin.l2_m, self.kin.l3_m);
        ex += (d - (l2 + l3)).max(0.0) + ((l2 - l3).abs() - d).max(0.0);
        let _ = leg;
        ex
    }

    /// Everything at time `t`: body, joint angles by IK (tracking the branch of the previous
    /// sample), rates, torques and joint positions. `walker` carries the sequential state.
    pub fn sample(&self, plan: &Plan, t: f64, walker: &mut Walker, out: &mut Sample) {
        self.sample_with_body(plan, t, self.body_at(plan, t), walker, out);
    }

    /// [`Self::sample`] with the body at `t` already known (`body == self.body_at(plan, t)`): the
    /// fitness reuses the bodies of its force pass.
    pub fn sample_with_body(
        &self,
        plan: &Plan,
        t: f64,
        body: BodySample,
        walker: &mut Walker,
        out: &mut Sample,
    ) {
        out.t_s = t;
        out.body = body;
        out.kinematics_failed = false;
        for &leg in self.computed_legs {
            let mut trig = None;
            let (q, qd, tau) = if out.body.contact[leg] {
                match self.stance_leg(plan, &out.body, leg, &walker.q_prev[leg]) {
                    Some((q, qd, tau, tr)) => {
                        trig = Some(tr);
                        (q, qd, tau)
                    }
                    None => {
                        out.kinematics_failed = true;
                        (walker.q_prev[leg], Vector3::zeros(), Vector3::zeros())
                    }
                }
            } else {
                if !walker.swing[leg].started {
                    let t_lift = if self.first_pair.contains(&leg) && self.plane != MotionPlane::Yaw
                    {
                        plan.t1
                    } else {
                        plan.t2
                    };
                    // Lift-off state: the stance kinematics at the lift-off instant.
                    let mut b = self.body_at(plan, t_lift.min(t));
                    b.contact[leg] = true;
                    // The swing starts from the lift-off angles at rest: carrying the stance rates
                    // on would keep the foot moving down relative to the body, into the floor as
                    // soon as the body decelerates in flight; frozen joints lift it with the body.
                    let q0 = match self.stance_leg(plan, &b, leg, &walker.q_prev[leg]) {
                        Some((q, _, _, _)) => q,
                        None => {
                            out.kinematics_failed = true;
                            walker.q_prev[leg]
                        }
                    };
                    let v0 = Vector3::zeros();
                    let q_land = match self.landing_posture(plan, leg) {
                        Some(q) => q,
                        None => {
                            out.kinematics_failed = true;
                            self.q_land[leg]
                        }
                    };
                    walker.swing[leg] = SwingStart {
                        started: true,
                        t_lift,
                        q0,
                        v0,
                        q_land,
                    };
                }
                let (q, qd) = self.swing_leg(plan, leg, &walker.swing[leg], t);
                (q, qd, Vector3::zeros())
            };
            walker.q_prev[leg] = q;
            out.q[leg] = q;
            out.qd[leg] = qd;
            out.tau[leg] = tau;
            let body = out.body;
            let trig = trig.unwrap_or_else(|| LegTrig::new(&q));
            self.joint_positions(&body, leg, &trig, out);
        }
        for leg in 0..NUM_LEGS {
            if let Some(src) = self.mirror_of(leg) {
                let (q, qd, tau) = (out.q[src], out.qd[src], out.tau[src]);
                let (hip, knee, foot) =
                    (out.hip_world[src], out.knee_world[src], out.foot_world[src]);
                match self.plane {
                    MotionPlane::Sagittal => {
                        out.q[leg] = Vector3::new(-q[0], q[1], q[2]);
                        out.qd[leg] = Vector3::new(-qd[0], qd[1], qd[2]);
                        out.tau[leg] = Vector3::new(-tau[0], tau[1], tau[2]);
                        let my = |v: Vector3<f64>| Vector3::new(v[0], -v[1], v[2]);
                        out.hip_world[leg] = my(hip);
                        out.knee_world[leg] = my(knee);
                        out.foot_world[leg] = my(foot);
                    }
                    _ => {
                        out.q[leg] = q;
                        out.qd[leg] = qd;
                        out.tau[leg] = tau;
                        let mx = |v: Vector3<f64>| Vector3::new(-v[0], v[1], v[2]);
                        out.hip_world[leg] = mx(hip);
                        out.knee_world[leg] = mx(knee);
                        out.foot_world[leg] = mx(foot);
                    }
                }
                walker.q_prev[leg] = out.q[leg];
            }
        }
    }

    fn stance_leg(
        &self,
        plan: &Plan,
        body: &BodySample,
        leg: usize,
        q_ref: &Vector3<f64>,
    ) -> Option<StanceLeg> {
        let (p, v) = self.stance_foot_hip(plan, body, leg);
        // The closed-form branch with the foot below the hip is the usual one; only when the
        // body has turned far (a flip) is the branch nearest the previous sample searched.
        let q = match self
            .kin
            .inverse_kinematics(leg, &p, KneeDirection::Backward)
        {
            Ok(q) if (q - q_ref).amax() < 0.5 => q,
            _ => self.kin.inverse_kinematics_near(leg, &p, q_ref).ok()?,
        };
        // One Jacobian for both the rates and the torques, and one set of sines for it and the
        // joint positions.
        let trig = LegTrig::new(&q);
        let j = self.foot_jacobian_hip(leg, &trig);
        let det = j.determinant();
        let scale = self.kin.l2_m * self.kin.l3_m * (self.kin.l2_m + self.kin.l3_m);
        if det.abs() <= 1e-9 * scale {
            return None;
        }
        let qd = j.try_inverse()? * v;
        let f_foot_hip = -body
            .rot_world_body
            .inverse_transform_vector(&body.grf_world[leg]);
        let tau = j.tr_mul(&f_foot_hip);
        Some((q, qd, tau, trig))
    }

    /// Swing path: a quintic from the lift-off angles and rates to the landing posture at rest at
    /// touchdown, plus a tuck bump 27/4 u (1-u)^2 toward the folded posture.
    pub fn swing_leg(
        &self,
        plan: &Plan,
        leg: usize,
        sw: &SwingStart,
        t: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let d = (plan.t3 - sw.t_lift).max(1e-6);
        let tau = (t - sw.t_lift).clamp(0.0, d);
        let u = tau / d;
        // w = 27/4 u (1-u)^2: starts retracting at once (so a lifted foot leaves the floor even
        // while the body still sinks), peaks at u = 1/3, arrives with zero value and slope.
        let w = 6.75 * u * (1.0 - u) * (1.0 - u);
        let wd = 6.75 * (1.0 - u) * (1.0 - 3.0 * u) / d;
        let mut q = Vector3::zeros();
        let mut qd = Vector3::zeros();
        // The powers once per leg, not per joint (the same values, so the same results).
        let (d3, d4, d5) = (d.powi(3), d.powi(4), d.powi(5));
        let (tau3, tau4, tau5) = (tau.powi(3), tau.powi(4), tau.powi(5));
        for j in 0..3 {
            let (q0, v0, ql) = (sw.q0[j], sw.v0[j], sw.q_land[j]);
            let h = ql - q0;
            let a3 = (10.0 * h - 6.0 * v0 * d) / d3;
            let a4 = (-15.0 * h + 8.0 * v0 * d) / d4;
            let a5 = (6.0 * h - 3.0 * v0 * d) / d5;
            let bump = plan.tuck * (self.q_tuck[leg][j] - ql);
            q[j] = q0 + v0 * tau + a3 * tau3 + a4 * tau4 + a5 * tau5 + bump * w;
            qd[j] = v0 + 3.0 * a3 * tau * tau + 4.0 * a4 * tau3 + 5.0 * a5 * tau4 + bump * wd;
        }
        (q, qd)
    }

    /// Joint angles that put the foot of `leg` on the landing ground below where the stand posture
    /// would put it, at the touchdown pose of `plan`.
    pub fn landing_posture(&self, plan: &Plan, leg: usize) -> Option<Vector3<f64>> {
        let body = self.body_at(plan, plan.t3);
        let pivot = Vector3::from(self.robot.abad_pivot_body_m(leg));
        let stand = self.kin.foot_pos_hip(leg, &self.q_land[leg]);
        let mut foot = body.com_pos_world + body.rot_world_body * (pivot + stand);
        foot[2] = self.ground_height(self.travel_coord(&foot));
        let p = body
            .rot_world_body
            .inverse_transform_vector(&(foot - body.com_pos_world))
            - pivot;
        self.kin
            .inverse_kinematics_near(leg, &p, &self.q_land[leg])
            .ok()
    }

    /// The kinematics module's foot Jacobian (`LegKinematics::foot_pos_and_jacobian_hip`, the
    /// same expressions, so the same bits) from sines already computed.
    #[inline]
    fn foot_jacobian_hip(&self, leg: usize, tr: &LegTrig) -> Matrix3<f64> {
        let k = &self.kin;
        let l = crate::robot::side_sign(leg) * (k.l1_m + k.l4_m);
        let (s1, c1) = (tr.s0, tr.c0);
        let (s2, c2) = (tr.s1, tr.c1);
        let (s23, c23) = (tr.s12, tr.c12);
        let a = k.l3_m * c23 + k.l2_m * c2;
        let b = k.l3_m * s23 + k.l2_m * s2;
        let l3s23 = k.l3_m * s23;
        let l3c23 = k.l3_m * c23;
        #[rustfmt::skip]
        let j = Matrix3::new(
            0.0,               a,       l3c23,
            c1 * a - l * s1,  -s1 * b, -s1 * l3s23,
            s1 * a + l * c1,   c1 * b,  c1 * l3s23,
        );
        j
    }

    fn joint_positions(&self, body: &BodySample, leg: usize, tr: &LegTrig, out: &mut Sample) {
        // The kinematics module's hip, knee and foot formulas, sharing one set of sines.
        let k = &self.kin;
        let side = crate::robot::side_sign(leg);
        let LegTrig {
            s0,
            c0,
            s1,
            c1,
            s12,
            c12,
        } = *tr;
        let l = side * (k.l1_m + k.l4_m);
        let l1 = side * k.l1_m;
        let in_plane =
            |a: f64, b: f64, lat: f64| Vector3::new(b, lat * c0 + s0 * a, lat * s0 - c0 * a);
        let hip = Vector3::new(0.0, l1 * c0, l1 * s0);
        let knee = in_plane(k.l2_m * c1, k.l2_m * s1, l);
        let foot = in_plane(k.l3_m * c12 + k.l2_m * c1, k.l3_m * s12 + k.l2_m * s1, l);
        let pivot = Vector3::from(self.robot.abad_pivot_body_m(leg));
        let to_world =
            |p_hip: Vector3<f64>| body.com_pos_world + body.rot_world_body * (p_hip + pivot);
        out.hip_world[leg] = to_world(hip);
        out.knee_world[leg] = to_world(knee);
        out.foot_world[leg] = to_world(foot);
    }

    /// Number of samples up to touchdown: t_k = k dt for k in 0..n, t_k <= t3.
    pub fn n_samples(&self, plan: &Plan) -> usize {
        (plan.t3 / self.dt_s).floor() as usize + 1
    }

    /// World-frame corners of the trunk box in the motion plane (for obstacle checks), m.
    pub fn trunk_corners(&self, body: &BodySample) -> [Vector3<f64>; 4] {
        let [lx, ly, lz] = self.robot.body_size_m;
        let (hx, hy, hz) = (lx / 2.0, ly / 2.0, lz / 2.0);
        let pts = match self.plane {
            MotionPlane::Lateral => [
                Vector3::new(0.0, hy, hz),
                Vector3::new(0.0, -hy, hz),
                Vector3::new(0.0, hy, -hz),
                Vector3::new(0.0, -hy, -hz),
            ],
            _ => [
                Vector3::new(hx, 0.0, hz),
                Vector3::new(-hx, 0.0, hz),
                Vector3::new(hx, 0.0, -hz),
                Vector3::new(-hx, 0.0, -hz),
            ],
        };
        pts.map(|p| body.com_pos_world + body.rot_world_body * p)
    }
}

/// Flight time from takeoff (z0, vz0) down to the landing height z1 (the later root), or the
/// height the apex is short of z1, m.
pub fn flight_time(z0: f64, vz0: f64, z1: f64) -> Result<f64, f64> {
    let g = GRAVITY_M_S2;
    let mut disc = vz0 * vz0 + 2.0 * g * (z0 - z1);
    if disc < 0.0 {
        let short = -disc / (2.0 * g);
        if short > HEIGHT_RESOLUTION_M {
            return Err(short);
        }
        // An apex within the height resolution of the landing height touches down at the apex:
        // the residue is rounding in vz0^2 + 2 g (z0 - z1), not a missed landing.
        disc = 0.0;
    }
    let tf = (vz0 + disc.sqrt()) / g;
    if tf <= 0.0 {
        return Err(z1 - z0);
    }
    Ok(tf)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A platform edge under the start feet or under the landing feet is refused with the field
    /// named (a start foot would stand on the platform's face); the desk of the issue is accepted.
    #[test]
    fn a_platform_edge_under_the_feet_is_refused() {
        let robot = RobotDescription::builtin("mini-cheetah-paper").unwrap();
        let task = |dx: f64, dz: f64, edge: Option<f64>| {
            let mut t = Task::new(MotionKind::FrontJump);
            t.dx_m = Some(dx);
            t.dz_m = Some(dz);
            t.platform_edge_m = edge;
            t
        };
        for (dx, dz, edge) in [
            (0.05, -0.1, None),
            (0.5, 0.27, Some(0.1)),
            (0.5, 0.27, Some(0.45)),
        ] {
            match JumpProblem::new(&robot, &task(dx, dz, edge)) {
                Err(SetupError::Task(e)) => assert_eq!(e.field, "platform_edge_m", "{e}"),
                other => panic!("dx {dx} edge {edge:?}: accepted ({:?})", other.is_ok()),
            }
        }
        assert!(JumpProblem::new(&robot, &task(0.5, 0.27, Some(0.3))).is_ok());
        let mut side = Task::new(MotionKind::LeftJump);
        side.dy_m = Some(0.5);
        side.dz_m = Some(0.1);
        assert!(JumpProblem::new(&robot, &side).is_ok());
        side.platform_edge_m = Some(0.05);
        assert!(JumpProblem::new(&robot, &side).is_err());
    }

    #[test]
    fn flight_time_at_the_apex_is_the_rise_time() {
        // Takeoff speeds that put the apex exactly at the landing height analytically; in floats
        // the discriminant lands a few 1e-15 either side of 0, which must not count as a miss.
        let g = GRAVITY_M_S2;
        for (z0, z1) in [(0.3, 0.556), (0.41, 0.586), (0.2, 0.2 + 1.0 / 3.0)] {
            let vz0 = (2.0 * g * (z1 - z0)).sqrt();
            let tf = flight_time(z0, vz0, z1).expect("the apex reaches the landing height");
            assert!((tf - vz0 / g).abs() < 1e-6, "{tf} vs {}", vz0 / g);
        }
        // A real miss, far above the resolution, is reported with its height.
        let vz0 = (2.0 * g * 0.2).sqrt();
        let short = flight_time(0.3, vz0, 0.51).unwrap_err();
        assert!((short - 0.01).abs() < 1e-12, "{short}");
    }

    /// The all-feet push reaches the takeoff state of the design, ends on the takeoff forces it
    /// names (the last pair's share included), and the flight lands on the target CoM and angle,
    /// for designs spread over the bounds of a sagittal desk jump and a lateral jump.
    #[test]
    fn the_all_feet_push_meets_its_takeoff_values_and_lands_on_target() {
        let robot = RobotDescription::builtin("mini-cheetah-paper").unwrap();
        let mut desk = Task::new(MotionKind::FrontJump);
        desk.dx_m = Some(0.5);
        desk.dz_m = Some(0.27);
        desk.platform_edge_m = Some(0.3);
        desk.takeoff = Some(Takeoff::AllFeet);
        let mut side = Task::new(MotionKind::RightJump);
        side.dy_m = Some(-0.2);
        side.takeoff = Some(Takeoff::AllFeet);
        let mut checked = 0;
        for task in [desk, side] {
            let p = JumpProblem::new(&robot, &task).unwrap();
            assert_eq!(p.lower.len(), ALL_FEET_DESIGN.len());
            let mut plan = Plan::default();
            for k in 0..40 {
                // A deterministic spread over the box (golden-ratio sequence per coordinate).
                let x: Vec<f64> = (0..p.lower.len())
                    .map(|i| {
                        let u = ((k as f64 + 1.0) * (0.618_033_988_75 + 0.1 * i as f64)).fract();
                        p.lower[i] + u * (p.upper[i] - p.lower[i])
                    })
                    .collect();
                assert!(p.decode(&x, &mut plan));
                if plan.landing_height_short_m > 0.0 {
                    continue;
                }
                checked += 1;
                let d1 = x[0];
                assert_eq!(plan.t1, plan.t2, "no two-feet phase");
                let start = p.body_at(&plan, 0.0);
                assert!((start.com_pos_world[2] - x[9]).abs() < 1e-12);
                assert!(start.com_vel_world.norm() < 1e-12 && start.omega_rad_s.abs() < 1e-12);
                let near = |a: f64, b: f64, tol: f64, what: &str| {
                    assert!((a - b).abs() < tol, "{}: {what} {a} vs {b}", task.motion)
                };
                // The takeoff state, from the phase's polynomials at its end.
                near(plan.c1_s.eval(d1), x[1], 1e-9, "s at takeoff");
                near(plan.c1_z.eval(d1), x[2], 1e-9, "z at takeoff");
                near(plan.th1.eval(d1), x[3], 1e-9, "angle at takeoff");
                near(plan.v1_z.eval(d1), x[4], 1e-8, "vz at takeoff");
                near(plan.v1_s.eval(d1), plan.vs_to, 1e-8, "vs at takeoff");
                near(plan.om1.eval(d1), plan.om_to, 1e-8, "omega at takeoff");
                // The takeoff forces, summed over the feet of `body_at` just before takeoff.
                let b = p.body_at(&plan, d1 * (1.0 - 1e-12));
                assert_eq!(b.phase, Phase::FourFeet);
                let axis = if p.plane == MotionPlane::Lateral {
                    1
                } else {
                    0
                };
                let fz: f64 = b.grf_world.iter().map(|f| f[2]).sum();
                let fs: f64 = b.grf_world.iter().map(|f| f[axis]).sum();
                let fz_last: f64 = p.last_pair.iter().map(|&l| b.grf_world[l][2]).sum();
                near(fz, x[5], 1e-6, "vertical force at takeoff");
                near(fs, x[6] * x[5], 1e-6, "horizontal force at takeoff");
                near(
                    fz_last,
                    x[7] * x[5],
                    1e-6,
                    "last pair's vertical force at takeoff",
                );
                // Ballistic flight onto the target.
                let tf = plan.t3 - plan.t2;
                let z_land = p.land_height_m + p.task.dz_m;
                near(plan.s_to + plan.vs_to * tf, p.s_target_m, 1e-9, "landing s");
                near(
                    plan.z_to + plan.vz_to * tf - 0.5 * GRAVITY_M_S2 * tf * tf,
                    z_land,
                    1e-6,
                    "landing z",
                );
                near(
                    plan.th_to + plan.om_to * tf,
                    p.theta_target_rad,
                    1e-12,
                    "landing angle",
                );
            }
        }
        assert!(
            checked > 20,
            "only {checked} designs reached the landing height"
        );
    }
}
