//! Feed-forward compensation of what the planner's single-rigid-body model leaves out of a joint
//! torque: the rotors' reflected inertia (gear^2 I_spin) and each link's own inertia about its
//! joint axis times the planned joint acceleration, plus the description's joint losses (viscous
//! damping and dry friction). The planner's torques are J^T f of the stance feet only, so under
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
    let (mut sum_sq, mut count) = (0.0, 0usize);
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
                    sum_sq += u * u;
                    count += 1;
                }
            }
        }
    }
    for (f, u) in traj.frames.iter_mut().zip(&added) {
        for (tau, du) in f.tau_n_m.iter_mut().zip(u) {
            *tau += du;
        }
    }
    if count == 0 {
        0.0
    } else {
        (sum_sq / count as f64).sqrt()
    }
}
