//! Feed-forward compensation of what the planner's single-rigid-body model leaves out of a joint
//! torque: the rotors' reflected inertia (gear^2 I_spin) and each link's own inertia about its
//! joint axis times the planned joint acceleration, plus the description's joint losses (viscous
//! damping and dry friction); and the torque that carries the legs' own mass with the trunk
//! against gravity (`compensate_leg_weight`). The planner's torques are J^T f of the stance feet
//! only, as if the legs were massless, so under
//! the soft playback gains the stance joints lag the plan and the push delivers too little
//! momentum. Applied once at load time to the planner's `Trajectory` (never to upstream's `.dat`,
//! whose torques come from another model), on stance legs only: at a lift-off the planned swing
//! rate steps, which is no acceleration the motor should be asked to follow in one frame.
use crate::robot::{LinkInertia, RobotDescription, NUM_LEGS};
use crate::trajectory::Trajectory;

/// Joint rate below which dry friction is ramped linearly (tanh smoothing), rad/s: the plan's
/// rate passes through zero at turnarounds, and a sign step there would be a torque step.
pub const DRY_FRICTION_SMOOTHING_RAD_S: f64 = 0.02;

/// Inertia of a link about its joint axis (0 = x for ab/ad, 1 = y for hip and knee), kg m^2:
/// the CoM inertia plus the parallel-axis term of the CoM's distance from the axis.
fn axis_inertia_kg_m2(l: &LinkInertia, axis: usize) -> f64 {
    let c = l.com_link_m;
    let d2 = c[0] * c[0] + c[1] * c[1] + c[2] * c[2] - c[axis] * c[axis];
    l.inertia_com_kg_m2[axis][axis] + l.mass_kg * d2
}

/// Per joint (ab/ad, hip, knee) the inertia the joint torque drives besides the SRB, kg m^2.
pub fn joint_inertia_kg_m2(robot: &RobotDescription) -> [f64; 3] {
    let links = [
        axis_inertia_kg_m2(&robot.abad_link, 0),
        axis_inertia_kg_m2(&robot.hip_link, 1),
        axis_inertia_kg_m2(&robot.knee_link, 1),
    ];
    let spin = robot.rotors.inertia_diag_kg_m2[2];
    let mut out = [0.0; 3];
    for j in 0..3 {
        let g = robot.rotors.gear_ratio[j];
        out[j] = g * g * spin + links[j];
    }
    out
}

/// Adds the unmodelled torque to every stance joint's feed-forward. `qdd` is the central
/// difference of the planned rates (one-sided at the ends and where the neighbouring frame is
/// not in stance). Returns the RMS added torque over the compensated samples, N m.
pub fn compensate_unmodelled_torque(traj: &mut Trajectory, robot: &RobotDescription) -> f64 {
    let n = traj.frames.len();
    let dt = traj.dt_s;
    if n < 2 || !(dt.is_finite() && dt > 0.0) {
        return 0.0;
    }
    let inertia = joint_inertia_kg_m2(robot);
    let damping = robot.motor.joint_damping_n_m_s;
    let friction = robot.motor.joint_dry_friction_n_m;
    // Accelerations from the unmodified rates (the loop changes torques only).
    let mut added = vec![[0.0; 12]; n];
    for (k, added_k) in added.iter_mut().enumerate() {
        for leg in 0..NUM_LEGS {
            if !traj.frames[k].contact[leg] {
                continue;
            }
            let prev = (k > 0 && traj.frames[k - 1].contact[leg]).then(|| k - 1);
            let next = (k + 1 < n && traj.frames[k + 1].contact[leg]).then_some(k + 1);
            let (a, b) = match (prev, next) {
                (Some(a), Some(b)) => (a, b),
                (None, Some(b)) => (k, b),
                (Some(a), None) => (a, k),
                (None, None) => continue,
            };
            let span = (b - a) as f64 * dt;
            for (j, inertia_j) in inertia.iter().enumerate() {
                let i = leg * 3 + j;
                let qdd = (traj.frames[b].qd_rad_s[i] - traj.frames[a].qd_rad_s[i]) / span;
                let qd = traj.frames[k].qd_rad_s[i];
                let u = inertia_j * qdd
                    + damping * qd
                    + friction * (qd / DRY_FRICTION_SMOOTHING_RAD_S).tanh();
                if u.is_finite() {
                    added_k[i] = u;
                }
            }
        }
    }
    add_torques(traj, &added)
}

/// Central-difference step for the derivative of a leg's mass moment, rad.
const MOMENT_DIFF_STEP_RAD: f64 = 1e-6;

/// Adds to every stance joint's feed-forward the torque that moves the leg's own links (and the
/// rotors they carry) with the trunk against gravity, which `J^T f` leaves out: the planner's
/// forces act on the whole body's mass, but `J^T f` treats the legs as massless, as if all of the
/// ground force passed through them to the trunk. A point mass m of the leg at trunk-frame
/// position p(q) moving with the trunk has the acceleration `a + omega_dot x p + omega x (omega
/// x p)` (a: the plan's CoM acceleration, the trunk origin's to first order; omega: the trunk's
/// rate, body frame), so together with gravity the joints must supply
/// `tau_j = sum_i m_i (dp_i/dq_j) . (R^T (g e_z + a) + omega_dot x p_i + omega x (omega x p_i))`.
/// Stance legs only, like [`compensate_unmodelled_torque`], which covers the legs' motion
/// relative to the trunk (joint accelerations). Returns the RMS added torque over the compensated
/// samples, N m.
pub fn compensate_leg_weight(traj: &mut Trajectory, robot: &RobotDescription) -> f64 {
    use crate::robot::com::leg_mass_points_body;
    use crate::robot::rot_world_body_from_quat_wxyz;
    use nalgebra::Vector3;
    let n = traj.frames.len();
    let dt = traj.dt_s;
    if n < 2 || !(dt.is_finite() && dt > 0.0) {
        return 0.0;
    }
    let g = crate::robot::GRAVITY_M_S2;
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
        let accel =
            (Vector3::from(fb.com_vel_world_m_s) - Vector3::from(fa.com_vel_world_m_s)) / span;
        let omega = Vector3::from(f.omega_body_rad_s);
        let omega_dot =
            (Vector3::from(fb.omega_body_rad_s) - Vector3::from(fa.omega_body_rad_s)) / span;
        let linear_body = rot.inverse() * (Vector3::new(0.0, 0.0, g) + accel);
        let field =
            |p: &Vector3<f64>| linear_body + omega_dot.cross(p) + omega.cross(&omega.cross(p));
        for leg in (0..NUM_LEGS).filter(|&l| f.contact[l]) {
            let q = Vector3::new(f.q_rad[leg * 3], f.q_rad[leg * 3 + 1], f.q_rad[leg * 3 + 2]);
            let here = leg_mass_points_body(robot, leg, &q);
            for j in 0..3 {
                let mut qp = q;
                let mut qm = q;
                qp[j] += MOMENT_DIFF_STEP_RAD;
                qm[j] -= MOMENT_DIFF_STEP_RAD;
                let (plus, minus) = (
                    leg_mass_points_body(robot, leg, &qp),
                    leg_mass_points_body(robot, leg, &qm),
                );
                let mut u = 0.0;
                for i in 0..here.len() {
                    let dp = (plus[i].1 - minus[i].1) / (2.0 * MOMENT_DIFF_STEP_RAD);
                    u += here[i].0 * dp.dot(&field(&here[i].1));
                }
                if u.is_finite() {
                    added_k[leg * 3 + j] = u;
                }
            }
        }
    }
    add_torques(traj, &added)
}

/// Both compensations, as every planner trajectory the controller plays gets them (`--trajectory`,
/// each library entry, each plan made for a request): [`compensate_unmodelled_torque`], then
/// [`compensate_leg_weight`].
pub fn compensate_feed_forward(traj: &mut Trajectory, robot: &RobotDescription) {
    compensate_unmodelled_torque(traj, robot);
    compensate_leg_weight(traj, robot);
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
