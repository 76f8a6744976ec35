//! Body control: the feedback that makes the trunk follow a reference pose and twist through the
//! feet on the ground. A PD law gives the body wrench (`m (Kp e_p + Kd e_v)`,
//! `I_world (Kp e_R + Kd e_w)`, e_R the rotation error as a world axis-angle vector), the force QP
//! (`force_qp`) distributes the desired wrench over the feet in contact inside their friction
//! pyramids, and the foot forces become joint torques through the legs' Jacobians
//! (`tau = J(q)^T (-R^T f)`, f the ground's force on the foot). The jump state adds the feedback to
//! the plan's own forces while feet push; the landing state holds the body at rest over its feet.
use super::force_qp::{ForceQp, QpWeights};
use super::{LegCommand, LegData};
use crate::robot::{LegKinematics, NUM_LEGS};
use nalgebra::{Matrix3, Rotation3, Vector3, Vector6};

/// Gains of one body controller and the weights of its QP. Gains are accelerations per error
/// (1/s^2 on position and angle, 1/s on velocity and rate), per world axis, so that they do not
/// depend on the robot's mass and inertia.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyControl {
    pub enabled: bool,
    pub kp_pos_1_s2: [f64; 3],
    pub kd_vel_1_s: [f64; 3],
    pub kp_rot_1_s2: [f64; 3],
    pub kd_omega_1_s: [f64; 3],
    /// Largest normal force of one foot, N.
    pub fz_max_n: f64,
    pub weights: QpWeights,
}

impl BodyControl {
    /// Every gain and weight, for validation.
    pub fn numbers(&self) -> impl Iterator<Item = f64> + '_ {
        self.kp_pos_1_s2
            .iter()
            .chain(&self.kd_vel_1_s)
            .chain(&self.kp_rot_1_s2)
            .chain(&self.kd_omega_1_s)
            .chain(&self.weights.force)
            .chain(&self.weights.moment)
            .chain(std::iter::once(&self.weights.regularization))
            .copied()
    }
}

/// Where the body should be and how it should move (world frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyTarget {
    pub pos_world_m: Vector3<f64>,
    pub vel_world_m_s: Vector3<f64>,
    pub rot_world_body: Rotation3<f64>,
    pub omega_world_rad_s: Vector3<f64>,
}

/// The measured body and feet (world frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyState {
    pub pos_world_m: Vector3<f64>,
    pub vel_world_m_s: Vector3<f64>,
    pub rot_world_body: Rotation3<f64>,
    pub omega_world_rad_s: Vector3<f64>,
    /// Each foot relative to the trunk origin, world axes, m.
    pub foot_rel_world_m: [Vector3<f64>; NUM_LEGS],
}

impl BodyState {
    /// The body of this tick's measurements.
    pub(crate) fn of_tick(ctx: &super::fsm::Ctx, input: &super::TickInput) -> Self {
        Self::measure(
            &input.est.pos_world_m,
            &input.est.vel_world_m_s,
            &ctx.rot,
            &input.est.omega_body_rad_s,
            &input.leg,
            &ctx.pivots_body_m,
        )
    }

    /// From the state estimate (trunk pose and twist) and the legs' foot positions.
    pub fn measure(
        pos_world_m: &[f64; 3],
        vel_world_m_s: &[f64; 3],
        rot_world_body: &Rotation3<f64>,
        omega_body_rad_s: &[f64; 3],
        leg: &LegData,
        pivots_body_m: &[[f64; 3]; NUM_LEGS],
    ) -> Self {
        let foot_rel_world_m = std::array::from_fn(|l| {
            let o = l * 3;
            let p = &leg.foot_pos_hip_m;
            let piv = &pivots_body_m[l];
            rot_world_body * Vector3::new(piv[0] + p[o], piv[1] + p[o + 1], piv[2] + p[o + 2])
        });
        Self {
            pos_world_m: Vector3::from(*pos_world_m),
            vel_world_m_s: Vector3::from(*vel_world_m_s),
            rot_world_body: *rot_world_body,
            omega_world_rad_s: rot_world_body * Vector3::from(*omega_body_rad_s),
            foot_rel_world_m,
        }
    }
}

/// The PD wrench (force, moment about the trunk origin; world) that pulls `state` to `target`.
pub fn feedback_wrench(
    gains: &BodyControl,
    mass_kg: f64,
    inertia_body_kg_m2: &Matrix3<f64>,
    target: &BodyTarget,
    state: &BodyState,
) -> Vector6<f64> {
    let e_p = target.pos_world_m - state.pos_world_m;
    let e_v = target.vel_world_m_s - state.vel_world_m_s;
    let e_r = (target.rot_world_body * state.rot_world_body.inverse()).scaled_axis();
    let e_w = target.omega_world_rad_s - state.omega_world_rad_s;
    let gain = |k: &[f64; 3], e: &Vector3<f64>| Vector3::new(k[0] * e.x, k[1] * e.y, k[2] * e.z);
    let force = mass_kg * (gain(&gains.kp_pos_1_s2, &e_p) + gain(&gains.kd_vel_1_s, &e_v));
    let r = state.rot_world_body.matrix();
    let inertia_world = r * inertia_body_kg_m2 * r.transpose();
    let moment = inertia_world * (gain(&gains.kp_rot_1_s2, &e_r) + gain(&gains.kd_omega_1_s, &e_w));
    Vector6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z)
}

/// The wrench (force, moment about the trunk origin; world) of foot forces `f` on the feet of
/// `state`.
pub fn wrench_of(state: &BodyState, f: &[Vector3<f64>; NUM_LEGS]) -> Vector6<f64> {
    let mut w = Vector6::zeros();
    for (r, fi) in state.foot_rel_world_m.iter().zip(f) {
        let m = r.cross(fi);
        for d in 0..3 {
            w[d] += fi[d];
            w[3 + d] += m[d];
        }
    }
    w
}

/// Distributes `wrench` over the feet in `contact` (pulled towards `f_ref`) with the QP.
/// Returns false (and `out` = `f_ref` on the feet in contact) when it cannot.
pub fn distribute(
    qp: &mut ForceQp,
    gains: &BodyControl,
    state: &BodyState,
    contact: [bool; NUM_LEGS],
    wrench: &Vector6<f64>,
    f_ref: &[Vector3<f64>; NUM_LEGS],
    out: &mut [Vector3<f64>; NUM_LEGS],
) -> bool {
    qp.solve(
        &state.foot_rel_world_m,
        contact,
        wrench,
        f_ref,
        gains.fz_max_n,
        &gains.weights,
        out,
    )
}

/// Adds to `cmd.tau_ff_n_m` the joint torques that make the feet in `legs` push with ground
/// forces `f` (world, from the ground on the foot): `J(q)^T (-R^T f)` per leg.
pub fn add_foot_force_torques(
    kin: &LegKinematics,
    leg_data: &LegData,
    rot_world_body: &Rotation3<f64>,
    legs: [bool; NUM_LEGS],
    f: &[Vector3<f64>; NUM_LEGS],
    cmd: &mut LegCommand,
) {
    for leg in (0..NUM_LEGS).filter(|&l| legs[l]) {
        let o = leg * 3;
        let q = Vector3::new(
            leg_data.q_rad[o],
            leg_data.q_rad[o + 1],
            leg_data.q_rad[o + 2],
        );
        let f_foot_hip = -(rot_world_body.inverse() * f[leg]);
        let tau = kin.joint_torque_from_foot_force(leg, &q, &f_foot_hip);
        for j in 0..3 {
            cmd.tau_ff_n_m[o + j] += tau[j];
        }
    }
}

/// The vertical ground force on each foot that the drives' torques imply for a massless leg
/// (`f = -R J^-T tau`), N; NaN where the leg's Jacobian is singular.
pub fn estimated_vertical_grf_n(
    kin: &LegKinematics,
    leg_data: &LegData,
    rot_world_body: &Rotation3<f64>,
) -> [f64; NUM_LEGS] {
    std::array::from_fn(|leg| {
        let o = leg * 3;
        let q = Vector3::new(
            leg_data.q_rad[o],
            leg_data.q_rad[o + 1],
            leg_data.q_rad[o + 2],
        );
        let tau = Vector3::new(
            leg_data.tau_est_n_m[o],
            leg_data.tau_est_n_m[o + 1],
            leg_data.tau_est_n_m[o + 2],
        );
        match kin.foot_jacobian_hip(leg, &q).transpose().try_inverse() {
            Some(jt_inv) => -(rot_world_body * (jt_inv * tau)).z,
            None => f64::NAN,
        }
    })
}
