//! The reduced jump model: a single rigid body pushed by paired legs through the phases four feet
//! (net wrench linear in time), two feet (pair force quadratic in time), flight (ballistic), then
//! landing. `design` holds the design vectors and their bounds, `body` the phases and the body's
//! motion a design decodes into, `legs` the per-sample leg state (IK, joint rates, `tau = J^T f`,
//! swing path to the landing posture) that both the fitness and the trajectory file use, and
//! `levels` the constraints' priority levels. The equations are in `docs/formulation.md`.
mod body;
mod design;
mod flight;
mod legs;
mod levels;

pub use body::{flight_time, BodySample, Phase, Plan};
pub use design::{AllFeetDesign, DesignKind, PlanarDesign, YawDesign};
pub use flight::{FlightTurn, FLIGHT_TURN_INTERVALS};
pub use legs::{Sample, SwingStart, Walker};
pub use levels::{Level, N_LEVELS};

use super::task::{MotionKind, MotionPlane, ResolvedTask, Task, TaskError};
use crate::robot::kinematics::{KneeDirection, LegKinematics};
use crate::robot::{DriveLimit, RobotDescription, GRAVITY_M_S2, JOINTS_PER_LEG, NUM_LEGS};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Minimum normal force of a foot in contact, N (the paper's f_zmin).
pub const F_Z_MIN_N: f64 = 1.0;
/// Minimum height of every joint but the feet above the local ground, m (the paper's z_min).
pub const JOINT_Z_MIN_M: f64 = 0.05;
/// Landing attitude tolerance, rad (1 deg: half the 2 deg the SRB replay must meet).
pub const LANDING_ANGLE_TOL_RAD: f64 = 1.0 * std::f64::consts::PI / 180.0;
/// Sample period of the fitness and of the trajectory file, s (500 Hz, the controller tick).
pub const SAMPLE_DT_S: f64 = 0.002;
/// Height a swing foot keeps above the floor it left in the first half of its swing (from its
/// lift-off to half way to touchdown), m, reached at [`SWING_FOOT_RISE_M_S`] from the lift-off: a
/// foot planned to skim the floor after lift-off stubs it in the closed loop, where the trunk is a
/// few millimetres off the plan (a front jump planned between library entries touched the floor
/// with 16 N 40 ms after lift-off, and the judge read that as its touchdown, 10 cm short). In the
/// second half the feet come down to land, and over a platform's top (a desk jump's feet pass
/// within a millimetre of it) they only have to stay above it.
pub const SWING_FOOT_CLEARANCE_M: f64 = 0.01;
/// Rate at which the swing foot's required clearance grows from lift-off, m/s (1 cm in 20 ms).
pub const SWING_FOOT_RISE_M_S: f64 = 0.5;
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
/// A sideways motion touches down no faster along its travel axis than puts its capture point
/// (`v sqrt(h / g)`, the linear inverted pendulum's) within this fraction of the landing feet's
/// half-width from the CoM. The two feet of the leading side are all a sideways landing has to
/// stop the body on; where the capture point lies beyond them (0.8 m/s at touchdown against
/// 0.68 m/s for `mini-cheetah`'s 0.115 m at 0.28 m) the body tips over them. The fraction is near
/// the best the survey measured (of 40 lateral jumps, bounds at 0.81 and 0.88 of it for
/// `mini-cheetah`, 0.75 and 0.82 for the paper robot, landed 28 and 27; 0.96 / 0.89 landed 18,
/// 0.66 / 0.62 16, no bound 3; this fraction 26, and 34 with the refinement keeping a sideways
/// jump's start feet: docs/formulation.md section 7).
pub const CAPTURE_FRACTION: f64 = 0.8;

/// A task could not be set up for this robot.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error(transparent)]
    Task(#[from] TaskError),
    #[error("robot `{robot}`: {reason}")]
    Robot { robot: String, reason: String },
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
    /// Where the swing's tuck toward `q_tuck` peaks ([`TuckPeak`]): at a third of the swing on
    /// flat ground, at a quarter for a task with an obstacle or a platform, whose front feet meet
    /// it soon after they lift: the window's pass its lower bar 0.18 of the way through their
    /// swing, before a third-peaked tuck has folded them, and the desk's cross its edge about as
    /// early (docs/controller.md, "Obstacles and platforms": the window is feasible with it, the
    /// desk lands with it).
    pub tuck_peak: TuckPeak,
    /// Largest vertical force one leg can hold at the start crouch within its torque limits, N.
    pub f_leg_max_n: f64,
    /// Upper bound of the takeoff speed the legs can produce, m/s.
    pub v_max_m_s: f64,
    /// The stance turns the trunk against the inertia of the whole robot with its feet held
    /// (`held_feet_inertias`) and the flight carries that momentum, instead of the rigid body's.
    pub held_feet_stance: bool,
    /// The fastest touchdown along the travel axis the landing can stop on its feet, m/s
    /// ([`CAPTURE_FRACTION`]; infinite outside the lateral plane).
    pub touchdown_speed_max_m_s: f64,
    /// Friction coefficient of the cone the contact forces stay in (`ResolvedTask::planning_friction`).
    pub mu: f64,
    /// The drive of each joint kind (ab/ad, hip, knee): the torque level's limit.
    pub drive: [DriveLimit; JOINTS_PER_LEG],
    /// The design vector searched, and its bounds and names (from the vector's table, in
    /// [`Self::set_bounds`]).
    pub design: DesignKind,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub names: &'static [&'static str],
    pub dt_s: f64,
}

/// Where a swing's tuck bump w(u) = c u (1-u)^b (u the swing's fraction, c making its peak 1)
/// peaks: at u = 1/(1+b).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TuckPeak {
    /// b = 2: 27/4 u (1-u)^2.
    Third,
    /// b = 3: 256/27 u (1-u)^3.
    Quarter,
}

impl TuckPeak {
    /// The bump w at `u` and its time derivative over a swing of `duration_s`, 1/s. It starts
    /// retracting at once (so a lifted foot leaves the floor even while the body still sinks)
    /// and arrives with zero value and slope.
    #[inline]
    pub fn bump(self, u: f64, duration_s: f64) -> (f64, f64) {
        let d = duration_s;
        match self {
            TuckPeak::Third => (
                6.75 * u * (1.0 - u) * (1.0 - u),
                6.75 * (1.0 - u) * (1.0 - 3.0 * u) / d,
            ),
            TuckPeak::Quarter => {
                const C: f64 = 256.0 / 27.0;
                (
                    C * u * (1.0 - u).powi(3),
                    C * (1.0 - u).powi(2) * (1.0 - 4.0 * u) / d,
                )
            }
        }
    }
}

/// The share of each drive's torque (at every speed) a plan may use; the rest is the stance
/// feedback's and the feed-forward's (the legs' dynamics, the drive's losses). A plan at the full
/// limit rides it through its push (the mini-cheetah seed-4 front flip held its hips at the cap
/// for 0.2 s), and the feedback then has nothing left to correct with.
pub const PLANNING_TORQUE_FRACTION: f64 = 0.9;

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
        let tuck_peak = if task.on_flat_ground() {
            TuckPeak::Third
        } else {
            TuckPeak::Quarter
        };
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
            // feet. The start feet are where the stand leaves them, and the landing posture
            // puts the feet where the stand posture does (moved further onto the platform where
            // that is within the judge's position limit of the edge, `keep_off_the_edge`).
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
        let design = DesignKind::of(plane, m.is_flip(), task.takeoff);
        // Sideways, the landing stands on feet `half_width` from the CoM (the stand posture's).
        let touchdown_speed_max = if plane == MotionPlane::Lateral {
            let half_width = (robot.abad_pivot_body_m(1)[1] + land_foot[1]).abs();
            CAPTURE_FRACTION * half_width * (GRAVITY_M_S2 / land_height).sqrt()
        } else {
            f64::INFINITY
        };
        let mut p = JumpProblem {
            // Flips and the sideways all-feet push plan their stance with the feet held; the
            // jumps along x, the last-pair jumps and the spin keep the rigid body (what lands:
            // docs/formulation.md section 3).
            held_feet_stance: design == DesignKind::Flip
                || (design == DesignKind::AllFeet && plane == MotionPlane::Lateral),
            touchdown_speed_max_m_s: touchdown_speed_max,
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
            tuck_peak,
            f_leg_max_n: f_leg_max,
            v_max_m_s: v_max,
            drive: [0, 1, 2].map(|j| DriveLimit::new(robot, j).scaled(PLANNING_TORQUE_FRACTION)),
            design,
            lower: Vec::new(),
            upper: Vec::new(),
            names: &[],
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

    /// The sense of travel along the travel axis: 1 forward (or no travel), -1 backward.
    #[inline]
    pub fn travel_sign(&self) -> f64 {
        if self.task.travel_m() >= 0.0 {
            1.0
        } else {
            -1.0
        }
    }

    /// How far travel coordinate `s` lies beyond the platform's edge in the direction of travel,
    /// m (negative: short of it, over the start floor).
    #[inline]
    pub fn beyond_edge_m(&self, s: f64) -> f64 {
        self.travel_sign() * (s - self.task.platform_edge_m)
    }

    /// Height of the ground under a point at travel coordinate `s` (the platform of `dz`).
    #[inline]
    pub fn ground_height(&self, s: f64) -> f64 {
        let t = &self.task;
        if t.dz_m != 0.0 && self.beyond_edge_m(s) >= 0.0 {
            t.dz_m
        } else {
            0.0
        }
    }

    /// Number of samples up to touchdown: t_k = k dt for k in 0..n, t_k <= t3.
    pub fn n_samples(&self, plan: &Plan) -> usize {
        (plan.t3 / self.dt_s).floor() as usize + 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The swing path (`swing_leg`) on flat ground and off it: its rates are its angles' time
    /// derivative (central differences), it starts at the lift-off angles and rates and arrives at
    /// the landing posture at rest, and from a lift-off at the landing posture at rest its
    /// departure is the tuck alone, largest (the whole tuck) at a third of the swing on flat ground
    /// and at a quarter with an obstacle or a platform.
    #[test]
    fn the_swing_tucks_by_its_bump_and_its_rates_are_its_derivative() {
        let robot = RobotDescription::builtin("mini-cheetah-paper").unwrap();
        let mut window = Task::new(MotionKind::FrontJump);
        window.dx_m = Some(0.9);
        window
            .ground_obstacles
            .push(crate::planner::task::Obstacle {
                start_m: 0.4,
                end_m: 0.42,
                height_m: 0.3,
                margin_m: 0.02,
            });
        let mut desk = Task::new(MotionKind::FrontJump);
        desk.dx_m = Some(0.5);
        desk.dz_m = Some(0.27);
        desk.platform_edge_m = Some(0.3);
        let (t_lift, t3) = (0.2, 0.6);
        let plan = Plan {
            t3,
            tuck: 0.7,
            ..Plan::default()
        };
        for (task, peak_u) in [
            (Task::new(MotionKind::FrontJump), 1.0 / 3.0),
            (window, 0.25),
            (desk, 0.25),
        ] {
            let p = JumpProblem::new(&robot, &task).unwrap();
            let leg = 0;
            let moving = legs::SwingStart {
                started: true,
                t_lift,
                q0: Vector3::new(0.05, -0.6, 1.2),
                v0: Vector3::new(0.3, -2.0, 4.0),
                q_land: p.q_land[leg],
            };
            let (q_start, qd_start) = p.swing_leg(&plan, leg, &moving, t_lift);
            assert!((q_start - moving.q0).amax() < 1e-12);
            // At lift-off the bump's slope adds to the lift-off rates: w'(0) = (1 + b)^(1+b) / b^b / D.
            let bump = plan.tuck * (p.q_tuck[leg] - p.q_land[leg]);
            let b: f64 = match p.tuck_peak {
                TuckPeak::Third => 2.0,
                TuckPeak::Quarter => 3.0,
            };
            let slope = (1.0 + b).powf(1.0 + b) / b.powf(b) / (t3 - t_lift);
            assert!(
                (qd_start - moving.v0 - bump * slope).amax() < 1e-9,
                "{qd_start}"
            );
            let (q_end, qd_end) = p.swing_leg(&plan, leg, &moving, t3);
            assert!(
                (q_end - moving.q_land).amax() < 1e-12,
                "{q_end} {}",
                moving.q_land
            );
            assert!(qd_end.amax() < 1e-9, "{qd_end}");
            let h = 1e-6;
            for k in 1..40 {
                let t = t_lift + (t3 - t_lift) * k as f64 / 40.0;
                let (_, qd) = p.swing_leg(&plan, leg, &moving, t);
                let (qa, _) = p.swing_leg(&plan, leg, &moving, t - h);
                let (qb, _) = p.swing_leg(&plan, leg, &moving, t + h);
                let fd = (qb - qa) / (2.0 * h);
                assert!((fd - qd).amax() < 1e-6, "t {t}: {qd} against {fd}");
            }
            // From the landing posture at rest: q - q_land = tuck (q_tuck - q_land) w(u).
            let resting = legs::SwingStart {
                q0: p.q_land[leg],
                v0: Vector3::zeros(),
                ..moving
            };
            let j = bump.iamax();
            let w = |u: f64| {
                let (q, _) = p.swing_leg(&plan, leg, &resting, t_lift + u * (t3 - t_lift));
                (q[j] - p.q_land[leg][j]) / bump[j]
            };
            assert!(
                (w(peak_u) - 1.0).abs() < 1e-12,
                "w at its peak {}",
                w(peak_u)
            );
            for du in [-0.02, 0.02] {
                assert!(w(peak_u + du) < 1.0, "u {}", peak_u + du);
            }
        }
    }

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
}
