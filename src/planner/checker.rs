//! An independent checker of a trajectory file: it re-derives every constraint from the frames and
//! the robot description alone, with its own forward kinematics (written here from the link
//! lengths, not taken from `robot::kinematics`), its own Jacobian (central differences of that FK),
//! its own ground and obstacle geometry, the rigid-body dynamics between frames and the ballistic
//! landing. It shares no code with the fitness, so a bug there shows up as a disagreement here.
use crate::planner::task::{MotionPlane, ResolvedTask};
use crate::robot::RobotDescription;
use crate::trajectory::Trajectory;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::Serialize;

// The physical constant is shared; the checker's independence is in its formulas.
const G: f64 = crate::robot::GRAVITY_M_S2;
const FZ_MIN: f64 = 1.0;
const Z_MIN: f64 = 0.05;
/// A swing foot's clearance above the floor it left, m, required in the first half of its swing
/// at a rise of `SWING_RISE_M_S` from its lift-off (the planner's rule, re-checked here from the
/// file's frames).
const SWING_CLEARANCE_M: f64 = 0.01;
const SWING_RISE_M_S: f64 = 0.5;

/// One re-derived constraint or consistency check.
#[derive(Clone, Debug, Serialize)]
pub struct Check {
    pub name: &'static str,
    pub unit: &'static str,
    /// Largest violation (0 when met) or largest error of a consistency check.
    pub worst: f64,
    /// What the worst value may be for the check to pass.
    pub allowed: f64,
    /// Time of the worst frame, s.
    pub at_s: f64,
}

impl Check {
    pub fn passed(&self) -> bool {
        self.worst <= self.allowed
    }
}

/// The checker's findings.
#[derive(Clone, Debug, Serialize)]
pub struct CheckReport {
    pub checks: Vec<Check>,
    /// Landing errors from the ballistic extrapolation of the last flight frame.
    pub landing_position_error_m: f64,
    pub landing_angle_error_rad: f64,
    pub energy_j: f64,
}

impl CheckReport {
    pub fn passed(&self) -> bool {
        self.checks.iter().all(Check::passed)
    }
    pub fn failures(&self) -> Vec<&Check> {
        self.checks.iter().filter(|c| !c.passed()).collect()
    }
}

struct Tracker {
    check: Check,
}

impl Tracker {
    fn new(name: &'static str, unit: &'static str, allowed: f64) -> Self {
        Tracker {
            check: Check {
                name,
                unit,
                worst: 0.0,
                allowed,
                at_s: 0.0,
            },
        }
    }
    fn see(&mut self, v: f64, t: f64) {
        if v > self.check.worst {
            self.check.worst = v;
            self.check.at_s = t;
        }
    }
}

/// Hip pivot, knee and foot of a leg in its hip frame, by the chain ab/ad (about x) then hip and
/// knee (about the rotated y), with the lateral offsets l1 (to the hip) and l4 (to the knee).
fn chain(robot: &RobotDescription, leg: usize, q: [f64; 3]) -> [Vector3<f64>; 3] {
    let g = &robot.legs;
    let side = if leg % 2 == 0 { -1.0 } else { 1.0 };
    let rx = |a: f64| {
        let (s, c) = a.sin_cos();
        Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
    };
    let ry = |a: f64| {
        let (s, c) = a.sin_cos();
        Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
    };
    let r0 = rx(q[0]);
    let hip = r0 * Vector3::new(0.0, side * g.abad_link_m, 0.0);
    // Upstream's hip and knee turn the leg forward for positive angles: about -y.
    let r1 = r0 * ry(-q[1]);
    let knee = hip + r1 * Vector3::new(0.0, side * g.knee_offset_y_m, -g.hip_link_m);
    let r2 = r1 * ry(-q[2]);
    let foot = knee + r2 * Vector3::new(0.0, 0.0, -g.knee_link_m);
    [hip, knee, foot]
}

fn pivot(robot: &RobotDescription, leg: usize) -> Vector3<f64> {
    let p = robot.legs.abad_pivot_body_m;
    let fx = if leg < 2 { 1.0 } else { -1.0 };
    let sy = if leg % 2 == 0 { -1.0 } else { 1.0 };
    Vector3::new(fx * p[0], sy * p[1], p[2])
}

fn travel_axis(task: &ResolvedTask) -> usize {
    if task.motion.plane() == MotionPlane::Lateral {
        1
    } else {
        0
    }
}

fn ground_at(task: &ResolvedTask, p: &Vector3<f64>) -> f64 {
    if task.dz_m == 0.0 {
        return 0.0;
    }
    let s = p[travel_axis(task)];
    let travel = task.dx_m + task.dy_m;
    let beyond = if travel >= 0.0 {
        s >= task.platform_edge_m
    } else {
        s <= task.platform_edge_m
    };
    if beyond {
        task.dz_m
    } else {
        0.0
    }
}

fn intrusion(task: &ResolvedTask, p: &Vector3<f64>) -> f64 {
    let s = p[travel_axis(task)];
    let mut worst: f64 = 0.0;
    for o in &task.ground_obstacles {
        if (o.start_m - o.margin_m..=o.end_m + o.margin_m).contains(&s) {
            worst = worst.max(o.height_m + o.margin_m - p[2]);
        }
    }
    for o in &task.aerial_obstacles {
        if (o.start_m - o.margin_m..=o.end_m + o.margin_m).contains(&s) {
            worst = worst.max(p[2] - (o.height_m - o.margin_m));
        }
    }
    worst
}

/// How far the whole robot's flight may land from the frames' landing attitude, rad: the landing
/// level's 1 deg plus an allowance for what this re-derivation and the planner's differ by. The
/// planner integrates its turn over 9 nodes of the swing to the landing posture at the target
/// attitude; this check over the 2 ms frames to the posture the frames land in, from a take-off
/// rate carried on from the last stance frame. They differed by up to 0.005 rad over the plans
/// measured (the `mini-cheetah` seed-1 front flip's refined plan); the allowance is twice that.
pub const FLIGHT_TURN_TOL_RAD: f64 = crate::planner::model::LANDING_ANGLE_TOL_RAD + 0.01;

/// The flight re-derived from the whole robot: the momentum about the motion's axis the last
/// stance frame carries (its recorded stance inertia, else the rigid body's, times its rate) is
/// conserved, and over the flight frames the trunk turns at `(L - h(q, qd)) / I(q)` (the frames'
/// own joints; `robot::com::centroidal_body`, whose momentum agrees with the simulator's
/// multibody: `sim/tests/whole_body_com.rs`). Returns how far the take-off angle plus that turn
/// lands from the file's landing rotation, rad; `None` without a flight.
fn whole_body_flight_error(
    traj: &Trajectory,
    robot: &RobotDescription,
    stance_inertia: &dyn Fn(crate::planner::model::Phase) -> Matrix3<f64>,
) -> Option<f64> {
    use crate::planner::model::Phase;
    let frames = &traj.frames;
    let axis_world = Vector3::from(traj.rotation_axis_world);
    let rot_of = |f: &crate::trajectory::Frame| {
        let [w, x, y, z] = f.quat_wxyz;
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z))
    };
    let first = frames.iter().position(|f| f.phase == Phase::Flight)?;
    let last = frames.iter().rposition(|f| f.phase == Phase::Flight)?;
    let lift = frames.get(first.checked_sub(1)?)?;
    let before = frames.get(first.checked_sub(2)?)?;
    let axis_lift = rot_of(lift).inverse() * axis_world;
    let inertia = stance_inertia(lift.phase);
    // The rate at take-off: the last stance frame's, carried on to take-off at the rate it
    // changes over the last two frames (the push still turns the trunk up to the end).
    let rate_of = |f: &crate::trajectory::Frame| axis_lift.dot(&Vector3::from(f.omega_body_rad_s));
    let slope = if before.phase == lift.phase {
        (rate_of(lift) - rate_of(before)) / (lift.t_s - before.t_s)
    } else {
        0.0
    };
    let rate_to = rate_of(lift) + slope * (traj.phase_times.takeoff_s - lift.t_s);
    let l = axis_lift.dot(&(inertia * axis_lift)) * rate_to;
    let rate = |f: &crate::trajectory::Frame| {
        let axis = rot_of(f).inverse() * axis_world;
        let c = crate::robot::com::centroidal_body(robot, &f.q_rad, &f.qd_rad_s);
        (l - axis.dot(&c.ang_momentum_n_m_s)) / axis.dot(&(c.inertia_com_kg_m2 * axis))
    };
    let (t2, t3) = (traj.phase_times.takeoff_s, traj.phase_times.touchdown_s);
    let (fa, fb) = (&frames[first], &frames[last]);
    // The frames' angle at take-off, from the first flight frame back at its own rate.
    let rate_a = axis_world.dot(&(rot_of(fa) * Vector3::from(fa.omega_body_rad_s)));
    let th_to = fa.rotation_rad - rate_a * (fa.t_s - t2);
    let mut turn = rate(fa) * (fa.t_s - t2) + rate(fb) * (t3 - fb.t_s);
    for w in frames[first..=last].windows(2) {
        turn += 0.5 * (rate(&w[0]) + rate(&w[1])) * (w[1].t_s - w[0].t_s);
    }
    Some((th_to + turn - traj.landing_rotation_rad).abs())
}

/// Checks `traj` against `robot`.
pub fn check(traj: &Trajectory, robot: &RobotDescription) -> CheckReport {
    let task = &traj.task;
    let jl = &robot.joints;
    let m = robot.srb.mass_kg;
    let inertia = Matrix3::from_diagonal(&Vector3::from(robot.srb_inertia_body_diag_kg_m2()));
    // A plan with held stance feet turns its trunk in stance against the inertia it records
    // (taken from the file, not re-derived here) about the motion's axis.
    let stance_inertia = |phase| {
        let mut i = inertia;
        if let Some((axis, held)) = traj.held_inertia_axis(phase) {
            i[(axis, axis)] = held;
        }
        i
    };
    let dt = traj.dt_s;
    let mut contact = Tracker::new("contact force f_z >= 1 N", "N", 0.0);
    // The planner's cone: the task's ground friction with the planning margin.
    let mu = task.planning_friction();
    let mut friction = Tracker::new("friction cone", "N", 1e-9);
    let mut angle = Tracker::new("joint angle limits", "rad", 1e-9);
    let mut vel = Tracker::new("joint velocity limits", "rad/s", 1e-9);
    let mut torque = Tracker::new("joint torque limits", "N m", 1e-9);
    // The drive in its electrical form: the winding voltage the torque and rate need,
    // `R i + bemf` with `i = tau / (1.5 kt gr)` and `bemf = 2 kt gr qd`, within the battery's.
    let mut voltage = Tracker::new("drive voltage R i + back EMF <= battery", "V", 1e-9);
    let motor = &robot.motor;
    let mut clear = Tracker::new(
        "joints >= 0.05 m above ground, feet in flight above it, 0.01 m above the floor in their swing's first half",
        "m",
        1e-9,
    );
    let mut obst = Tracker::new("obstacle avoidance (hip, knee, foot, trunk)", "m", 1e-9);
    let mut stance_fixed = Tracker::new("stance feet fixed on the ground", "m", 1e-6);
    let mut tau_jt = Tracker::new("tau = J^T f consistency", "N m", 1e-4);
    let mut rate_ok = Tracker::new("stance joint rates keep the foot still", "m/s", 1e-5);
    let mut dyn_lin = Tracker::new("CoM acceleration = sum f / m - g", "m/s^2", 0.05);
    let mut dyn_ang = Tracker::new(
        "angular acceleration = I^-1 sum (p - c) x f",
        "rad/s^2",
        0.5,
    );
    let mut landing_pos = Tracker::new("landing position error", "m", 0.01);
    let mut landing_ang = Tracker::new("landing attitude error", "rad", 1.0f64.to_radians() + 1e-6);
    // Sideways, the touchdown's capture point `v sqrt(h / g)` within CAPTURE_FRACTION of the
    // half-width of the stand posture's feet (this checker's own FK) from the CoM. The fraction is
    // the planner's rule, not physics.
    let mut capture = Tracker::new(
        "sideways touchdown capture point within the landing feet",
        "m",
        1e-9,
    );
    let mut energy_ck = Tracker::new("energy integral |tau qd| dt matches the header", "J", 1e-6);
    // The trajectory file's own rule (`Trajectory::validate`), so that a plan the checker passes
    // also loads: a joint moves between two frames by no more than its rates explain, plus a
    // small step. Not re-derived: it is the format's rule, not physics.
    let mut continuity = Tracker::new(
        "joint angle steps between frames beyond their rates",
        "rad",
        crate::trajectory::MAX_FRAME_STEP_RAD,
    );
    for w in traj.frames.windows(2) {
        for i in 0..w[0].q_rad.len() {
            let step = crate::trajectory::unexplained_joint_step_rad(&w[0], &w[1], i, dt);
            continuity.see(step, w[1].t_s);
        }
    }

    let mut anchor: [Option<Vector3<f64>>; 4] = [None; 4];
    // The last frame each foot was on the ground and the first it was off it: the lift-off lies
    // between them, and the swing rule below takes whichever of the two is the more lenient.
    let mut on_ground_s: [f64; 4] = [0.0; 4];
    let mut lifted_s: [Option<f64>; 4] = [None; 4];
    let mut energy = 0.0;
    let mut last_flight = None;
    let body_size = robot.body_size_m;
    let frames = &traj.frames;
    for (k, f) in frames.iter().enumerate() {
        let t = f.t_s;
        let landing = f.phase == crate::planner::model::Phase::Landing;
        let c = Vector3::from(f.com_pos_world_m);
        let [w, x, y, z] = f.quat_wxyz;
        let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        let rmat = rot.to_rotation_matrix();
        let omega_b = Vector3::from(f.omega_body_rad_s);
        let v_c = Vector3::from(f.com_vel_world_m_s);
        #[allow(clippy::needless_range_loop)] // leg indexes frames, anchors and the robot alike
        for leg in 0..4 {
            let q = [f.q_rad[leg * 3], f.q_rad[leg * 3 + 1], f.q_rad[leg * 3 + 2]];
            let qd = Vector3::new(
                f.qd_rad_s[leg * 3],
                f.qd_rad_s[leg * 3 + 1],
                f.qd_rad_s[leg * 3 + 2],
            );
            let tau = Vector3::new(
                f.tau_n_m[leg * 3],
                f.tau_n_m[leg * 3 + 1],
                f.tau_n_m[leg * 3 + 2],
            );
            for j in 0..3 {
                angle.see((jl.q_min_rad[j] - q[j]).max(q[j] - jl.q_max_rad[j]), t);
                vel.see(qd[j].abs() - jl.qd_max_rad_s[j], t);
                let gr = robot.rotors.gear_ratio[j];
                torque.see(tau[j].abs() - jl.tau_max_n_m[j], t);
                torque.see(tau[j].abs() - gr * motor.motor_tau_max_n_m, t);
                let current_a = tau[j] / (gr * 1.5 * motor.kt_n_m_per_a);
                let bemf_v = 2.0 * motor.kt_n_m_per_a * gr * qd[j];
                let volts = current_a * motor.resistance_ohm + bemf_v;
                voltage.see(volts.abs() - motor.battery_voltage_v, t);
                if !landing {
                    energy += (tau[j] * qd[j]).abs() * dt;
                }
            }
            let pts_hip = chain(robot, leg, q);
            let pv = pivot(robot, leg);
            let world: Vec<Vector3<f64>> = pts_hip.iter().map(|p| c + rmat * (pv + p)).collect();
            let grf = Vector3::from(f.grf_world_n[leg]);
            // Numerical Jacobian of the foot in the hip frame.
            let mut jac = Matrix3::zeros();
            let h = 1e-6;
            for j in 0..3 {
                let (mut qp, mut qm) = (q, q);
                qp[j] += h;
                qm[j] -= h;
                let d = (chain(robot, leg, qp)[2] - chain(robot, leg, qm)[2]) / (2.0 * h);
                jac.set_column(j, &d);
            }
            let f_foot_hip = -(rmat.inverse() * grf);
            tau_jt.see((jac.transpose() * f_foot_hip - tau).amax(), t);
            if f.contact[leg] {
                lifted_s[leg] = None;
                on_ground_s[leg] = t;
                contact.see(FZ_MIN - grf[2], t);
                friction.see(grf[0].hypot(grf[1]) - mu * grf[2].max(0.0), t);
                if !landing {
                    let foot = world[2];
                    let a = *anchor[leg].get_or_insert(foot);
                    stance_fixed.see((foot - a).norm(), t);
                    stance_fixed.see((foot[2] - ground_at(task, &foot)).abs(), t);
                    // Foot world velocity = v_c + R (omega x p_body + J qd): zero in stance.
                    let p_body = pv + pts_hip[2];
                    let v_foot = v_c + rmat * (omega_b.cross(&p_body) + jac * qd);
                    rate_ok.see(v_foot.norm(), t);
                }
            } else {
                anchor[leg] = None;
                let lift = *lifted_s[leg].get_or_insert(t);
                // A foot reaching the floor in the last 20 ms before touchdown has landed early.
                if !landing && t < traj.phase_times.touchdown_s - 0.02 {
                    let ground = ground_at(task, &world[2]);
                    let rising = ground == 0.0
                        && t < 0.5 * (on_ground_s[leg] + traj.phase_times.touchdown_s);
                    let margin = if rising {
                        SWING_CLEARANCE_M.min(SWING_RISE_M_S * (t - lift))
                    } else {
                        0.0
                    };
                    clear.see(margin - (world[2][2] - ground), t);
                }
            }
            if !landing {
                for p in &world[..2] {
                    clear.see(Z_MIN - (p[2] - ground_at(task, p)), t);
                }
                for p in &world {
                    obst.see(intrusion(task, p), t);
                }
            }
        }
        if !landing {
            let (hx, hy, hz) = (body_size[0] / 2.0, body_size[1] / 2.0, body_size[2] / 2.0);
            for sx in [-1.0, 1.0] {
                for sz in [-1.0, 1.0] {
                    let corner = if travel_axis(task) == 1 {
                        Vector3::new(0.0, sx * hy, sz * hz)
                    } else {
                        Vector3::new(sx * hx, 0.0, sz * hz)
                    };
                    obst.see(intrusion(task, &(c + rmat * corner)), t);
                }
            }
            if f.phase == crate::planner::model::Phase::Flight {
                last_flight = Some(k);
            }
        }
        // Rigid-body dynamics between this frame and the next, within one phase.
        if let Some(nf) = frames.get(k + 1) {
            if nf.phase == f.phase && !landing && nf.contact == f.contact {
                let sum_f = |fr: &crate::trajectory::Frame| {
                    fr.grf_world_n
                        .iter()
                        .fold(Vector3::zeros(), |a, g| a + Vector3::from(*g))
                };
                let acc_model = (sum_f(f) + sum_f(nf)) / (2.0 * m) - Vector3::new(0.0, 0.0, G);
                let acc_fd = (Vector3::from(nf.com_vel_world_m_s) - v_c) / dt;
                dyn_lin.see((acc_fd - acc_model).amax(), t);
                let moment = |fr: &crate::trajectory::Frame| {
                    let cc = Vector3::from(fr.com_pos_world_m);
                    let [w, x, y, z] = fr.quat_wxyz;
                    let r = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
                    let mut mo = Vector3::zeros();
                    for leg in 0..4 {
                        if fr.contact[leg] {
                            let qv = [
                                fr.q_rad[leg * 3],
                                fr.q_rad[leg * 3 + 1],
                                fr.q_rad[leg * 3 + 2],
                            ];
                            let foot = cc + r * (pivot(robot, leg) + chain(robot, leg, qv)[2]);
                            mo += (foot - cc).cross(&Vector3::from(fr.grf_world_n[leg]));
                        }
                    }
                    // Body-frame angular acceleration for a body turning about one principal axis.
                    stance_inertia(fr.phase)
                        .try_inverse()
                        .unwrap_or_else(Matrix3::zeros)
                        * (r.inverse() * mo)
                };
                let alpha_model = (moment(f) + moment(nf)) / 2.0;
                let alpha_fd = (Vector3::from(nf.omega_body_rad_s) - omega_b) / dt;
                dyn_ang.see((alpha_fd - alpha_model).amax(), t);
            }
        }
    }
    // Landing: extrapolate the last flight frame ballistically to the landing height.
    let (mut pos_err, mut ang_err) = (f64::INFINITY, f64::INFINITY);
    if let Some(k) = last_flight {
        let f = &frames[k];
        let z_land = traj.landing_com_world_m[2];
        let (z0, vz) = (f.com_pos_world_m[2], f.com_vel_world_m_s[2]);
        let disc = vz * vz + 2.0 * G * (z0 - z_land);
        if disc >= 0.0 {
            let tau = (vz + disc.sqrt()) / G;
            let axis = Vector3::from(traj.rotation_axis_world);
            let om_world = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                f.quat_wxyz[0],
                f.quat_wxyz[1],
                f.quat_wxyz[2],
                f.quat_wxyz[3],
            )) * Vector3::from(f.omega_body_rad_s);
            let ang = f.rotation_rad + om_world.dot(&axis) * tau;
            let land = Vector3::new(
                f.com_pos_world_m[0] + f.com_vel_world_m_s[0] * tau,
                f.com_pos_world_m[1] + f.com_vel_world_m_s[1] * tau,
                z_land,
            );
            pos_err = (land - Vector3::from(traj.landing_com_world_m)).norm();
            ang_err = (ang - traj.landing_rotation_rad).abs();
        }
        if task.motion.plane() == MotionPlane::Lateral {
            let stand = robot.stand_q_rad;
            let half_width = (pivot(robot, 1) + chain(robot, 1, stand)[2])[1].abs();
            let landing = Vector3::from(traj.landing_com_world_m);
            let height = landing[2] - ground_at(task, &landing);
            let capture_point = f.com_vel_world_m_s[1].abs() * (height / G).sqrt();
            capture.see(
                capture_point - crate::planner::model::CAPTURE_FRACTION * half_width,
                traj.phase_times.touchdown_s,
            );
        }
    }
    landing_pos.see(pos_err, traj.phase_times.touchdown_s);
    landing_ang.see(ang_err, traj.phase_times.touchdown_s);
    let mut flight_turn = Tracker::new(
        "whole-body flight turn (conserved momentum over the swing) lands the attitude",
        "rad",
        FLIGHT_TURN_TOL_RAD,
    );
    if let Some(err) = whole_body_flight_error(traj, robot, &stance_inertia) {
        flight_turn.see(err, traj.phase_times.touchdown_s);
    }
    energy_ck.see(
        (energy - traj.energy_j).abs() / traj.energy_j.abs().max(1.0),
        0.0,
    );
    CheckReport {
        checks: vec![
            landing_pos.check,
            landing_ang.check,
            flight_turn.check,
            capture.check,
            contact.check,
            friction.check,
            angle.check,
            vel.check,
            torque.check,
            voltage.check,
            clear.check,
            obst.check,
            stance_fixed.check,
            tau_jt.check,
            rate_ok.check,
            dyn_lin.check,
            dyn_ang.check,
            energy_ck.check,
            continuity.check,
        ],
        landing_position_error_m: pos_err,
        landing_angle_error_rad: ang_err,
        energy_j: energy,
    }
}
