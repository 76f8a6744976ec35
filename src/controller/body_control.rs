//! Body control: the feedback that makes the trunk follow a reference pose and twist through the
//! feet on the ground. A PD law gives the body wrench (`m (Kp e_p + Kd e_v)`,
//! `I_world (Kp e_R + Kd e_w)`, e_R the rotation error as a world axis-angle vector), the force QP
//! (`force_qp`) distributes the desired wrench over the feet in contact inside their friction
//! pyramids, and the foot forces become joint torques through the legs' Jacobians
//! (`tau = J(q)^T (-R^T f)`, f the ground's force on the foot). The jump state adds the feedback to
//! the plan's own forces while feet push; the landing state holds the body at rest over its feet.
use super::force_qp::{ForceQp, QpWeights};
use super::{LegCommand, LegData};
use crate::robot::com::Centroidal;
use crate::robot::{LegKinematics, NUM_LEGS};
use nalgebra::{Matrix3, Rotation3, Vector3, Vector6};

/// Gains of one body controller and the weights of its QP. Gains are accelerations per error
/// (1/s^2 on position and angle, 1/s on velocity and rate), so that they do not depend on the
/// robot's mass and inertia, per axis of the frame the controller's motion is defined in: the
/// plan's axes turned to the heading the jump started at (x the plan's forward, y its left, z up),
/// the landing's heading in landing. A gain per world axis would act about another axis of the
/// motion once the robot faces elsewhere.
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

    /// The same state about the whole robot's CoM instead of the trunk origin: its position and
    /// velocity, and the feet relative to it, from the robot's centroidal state relative to its
    /// trunk (`robot::com::centroidal_body` of the measured joints) and the trunk's rate (trunk
    /// frame). The ground's forces turn the whole robot about that point, not about the trunk's.
    pub fn about_whole_body_com(&self, c: &Centroidal, omega_body_rad_s: &Vector3<f64>) -> Self {
        let r = self.rot_world_body;
        let com_rel_world_m = r * c.com_body_m;
        Self {
            pos_world_m: self.pos_world_m + com_rel_world_m,
            vel_world_m_s: self.vel_world_m_s
                + r * (omega_body_rad_s.cross(&c.com_body_m) + c.com_vel_body_m_s),
            foot_rel_world_m: self.foot_rel_world_m.map(|f| f - com_rel_world_m),
            ..*self
        }
    }
}

/// The PD wrench (force, moment about the trunk origin; world) that pulls `state` to `target`,
/// the gains per axis of `gain_axes` (world from the frame they are given in, a turn about z: see
/// [`BodyControl`]). With `ang_momentum_error_world` (target minus measured whole-body angular
/// momentum about the CoM, N m s) the moment's rate term acts on it, `Kd e_L`, instead of on the
/// trunk's rate, `I Kd e_w`: with its feet on the ground the robot's legs do not turn with the
/// trunk, so a trunk that follows the planned rate carries less momentum than the rigid body it
/// was planned as.
pub fn feedback_wrench(
    gains: &BodyControl,
    mass_kg: f64,
    inertia_body_kg_m2: &Matrix3<f64>,
    target: &BodyTarget,
    state: &BodyState,
    ang_momentum_error_world: Option<&Vector3<f64>>,
    gain_axes: &Rotation3<f64>,
) -> Vector6<f64> {
    let e_p = target.pos_world_m - state.pos_world_m;
    let e_v = target.vel_world_m_s - state.vel_world_m_s;
    let e_r = (target.rot_world_body * state.rot_world_body.inverse()).scaled_axis();
    let e_w = target.omega_world_rad_s - state.omega_world_rad_s;
    let gain = |k: &[f64; 3], e: &Vector3<f64>| {
        let e = gain_axes.inverse_transform_vector(e);
        gain_axes * Vector3::new(k[0] * e.x, k[1] * e.y, k[2] * e.z)
    };
    let force = mass_kg * (gain(&gains.kp_pos_1_s2, &e_p) + gain(&gains.kd_vel_1_s, &e_v));
    let r = state.rot_world_body.matrix();
    let inertia_world = r * inertia_body_kg_m2 * r.transpose();
    let moment = match ang_momentum_error_world {
        Some(e_l) => {
            inertia_world * gain(&gains.kp_rot_1_s2, &e_r) + gain(&gains.kd_omega_1_s, e_l)
        }
        None => inertia_world * (gain(&gains.kp_rot_1_s2, &e_r) + gain(&gains.kd_omega_1_s, &e_w)),
    };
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::com::{centroidal_body, com_body_m, composite_inertia_body};
    use crate::robot::RobotDescription;

    fn robot() -> RobotDescription {
        RobotDescription::builtin("mini-cheetah").unwrap()
    }

    /// An asymmetric posture (a lateral push) and joint rates, index leg * 3 + joint.
    fn posture() -> ([f64; 12], [f64; 12]) {
        let q = [
            0.02, -0.78, 1.61, 0.23, -0.69, 1.42, 0.05, -0.9, 1.7, 0.3, -0.6, 1.3,
        ];
        let qd = [
            0.4, -1.0, 2.0, -0.7, 0.5, -1.5, 0.2, 1.1, -0.3, 0.9, -0.4, 0.8,
        ];
        (q, qd)
    }

    fn state_at(robot: &RobotDescription, rot: &Rotation3<f64>, q: &[f64; 12]) -> BodyState {
        let kin = LegKinematics::new(robot);
        let mut leg = LegData {
            q_rad: *q,
            ..LegData::default()
        };
        for l in 0..NUM_LEGS {
            let p = kin.foot_pos_hip(l, &Vector3::new(q[l * 3], q[l * 3 + 1], q[l * 3 + 2]));
            leg.foot_pos_hip_m[l * 3..l * 3 + 3].copy_from_slice(p.as_slice());
        }
        let pivots = std::array::from_fn(|l| robot.abad_pivot_body_m(l));
        BodyState::measure(
            &[0.1, -0.2, 0.3],
            &[0.5, 0.2, -0.1],
            rot,
            &[0.3, -0.8, 1.2],
            &leg,
            &pivots,
        )
    }

    /// Moving the reference point to the whole-body CoM leaves the feet where they are in the
    /// world, and the CoM's velocity is the derivative of its position: the trunk's motion
    /// (translation, and rotation at the trunk's rate) plus the legs' (central differences of
    /// `com_body_m` along the joint rates).
    #[test]
    fn the_whole_body_com_state_is_the_com_and_its_derivative() {
        let r = robot();
        let (q, qd) = posture();
        let rot = Rotation3::from_euler_angles(0.2, -0.3, 0.7);
        let omega_body = Vector3::new(0.3, -0.8, 1.2);
        let trunk = state_at(&r, &rot, &q);
        let com = trunk.about_whole_body_com(&centroidal_body(&r, &q, &qd), &omega_body);
        let c = com_body_m(&r, &q);
        assert!((com.pos_world_m - (trunk.pos_world_m + rot * c)).norm() < 1e-12);
        for l in 0..NUM_LEGS {
            let foot = |s: &BodyState| s.pos_world_m + s.foot_rel_world_m[l];
            assert!((foot(&com) - foot(&trunk)).norm() < 1e-12, "leg {l}");
        }
        // d/dt (p + R c(q)) with R' = R [w]x.
        let h = 1e-6;
        let at = |s: f64| std::array::from_fn(|i| q[i] + s * qd[i]);
        let c_rate = (com_body_m(&r, &at(h)) - com_body_m(&r, &at(-h))) / (2.0 * h);
        let want = trunk.vel_world_m_s + rot * (omega_body.cross(&c) + c_rate);
        assert!(
            (com.vel_world_m_s - want).norm() < 1e-7,
            "{:?} vs {want:?}",
            com.vel_world_m_s
        );
    }

    /// The composite inertia at posture `q`, a tilted robot standing at it, and a target off it
    /// in every component.
    fn off_target(r: &RobotDescription, q: &[f64; 12]) -> (Matrix3<f64>, BodyState, BodyTarget) {
        let (_, _, inertia) = composite_inertia_body(r, q);
        let rot = Rotation3::from_euler_angles(0.1, 0.2, -0.4);
        let state = state_at(r, &rot, q);
        let target = BodyTarget {
            pos_world_m: state.pos_world_m + Vector3::new(0.01, -0.02, 0.03),
            vel_world_m_s: Vector3::new(0.2, 0.1, 0.4),
            rot_world_body: Rotation3::from_euler_angles(0.15, 0.1, -0.35),
            omega_world_rad_s: Vector3::new(-0.5, 2.0, 0.7),
        };
        (inertia, state, target)
    }

    /// With the momentum error the moment's rate term is `Kd e_L`; for a robot whose joints are
    /// still and whose planned inertia is its composite inertia at the posture, the measured
    /// momentum is `I w`, so that form gives the moment of the rate form, `I Kd e_w`.
    #[test]
    fn the_momentum_form_is_the_rate_form_for_a_robot_with_still_joints() {
        let r = robot();
        let (q, _) = posture();
        let (inertia, state, target) = off_target(&r, &q);
        // The stance gains, different per axis on the attitude.
        let gains = BodyControl {
            kp_rot_1_s2: [80.0, 60.0, 40.0],
            kd_omega_1_s: [12.0, 9.0, 6.0],
            ..crate::controller::ControllerConfig::default().stance_control
        };
        let r_m = state.rot_world_body.matrix();
        let inertia_world = r_m * inertia * r_m.transpose();
        let measured_l = centroidal_body(&r, &q, &[0.0; 12]).ang_momentum_world(
            r_m,
            &(state.rot_world_body.inverse() * state.omega_world_rad_s),
        );
        assert!((measured_l - inertia_world * state.omega_world_rad_s).norm() < 1e-12);
        let e_l = inertia_world * target.omega_world_rad_s - measured_l;
        let wrench = |g: &BodyControl, e_l: Option<&Vector3<f64>>| {
            feedback_wrench(
                g,
                8.9,
                &inertia,
                &target,
                &state,
                e_l,
                &Rotation3::identity(),
            )
        };
        // The rate form with the same world inertia is the momentum form here.
        let rate = wrench(&gains, None);
        let momentum = wrench(&gains, Some(&e_l));
        for i in 0..3 {
            assert_eq!(rate[i], momentum[i], "force {i}");
        }
        // The rate form applies the gains per world axis after the inertia, the momentum form
        // before it; with equal gains per axis they agree.
        let uniform = BodyControl {
            kd_omega_1_s: [12.0; 3],
            ..gains
        };
        let rate = wrench(&uniform, None);
        let momentum = wrench(&uniform, Some(&e_l));
        assert!(
            (rate.fixed_rows::<3>(3) - momentum.fixed_rows::<3>(3)).norm() < 1e-9,
            "{rate:?} vs {momentum:?}"
        );
    }

    /// The gains act per axis of the frame they are given in: a robot turned about z by the
    /// heading, with its target, errors and the gains' frame turned alike, gets the same wrench
    /// turned alike; with the gains left on the world's axes it gets another one (the gains differ
    /// per axis, so the test can tell the frames apart).
    #[test]
    fn the_gains_act_per_axis_of_their_frame_and_turn_with_it() {
        let r = robot();
        let (q, _) = posture();
        let (inertia, state, target) = off_target(&r, &q);
        let gains = BodyControl {
            kp_pos_1_s2: [100.0, 140.0, 120.0],
            kd_vel_1_s: [15.0, 25.0, 20.0],
            kp_rot_1_s2: [200.0, 300.0, 250.0],
            kd_omega_1_s: [25.0, 100.0, 25.0],
            ..crate::controller::ControllerConfig::default().stance_control
        };
        let e_l = Vector3::new(0.05, -0.3, 0.1);
        let yaw = Rotation3::from_axis_angle(&Vector3::z_axis(), 1.1);
        let turned_state = BodyState {
            pos_world_m: yaw * state.pos_world_m,
            vel_world_m_s: yaw * state.vel_world_m_s,
            rot_world_body: yaw * state.rot_world_body,
            omega_world_rad_s: yaw * state.omega_world_rad_s,
            foot_rel_world_m: state.foot_rel_world_m.map(|f| yaw * f),
        };
        let turned_target = BodyTarget {
            pos_world_m: yaw * target.pos_world_m,
            vel_world_m_s: yaw * target.vel_world_m_s,
            rot_world_body: yaw * target.rot_world_body,
            omega_world_rad_s: yaw * target.omega_world_rad_s,
        };
        let turned_e_l = yaw * e_l;
        for momentum in [None, Some(&e_l)] {
            let turned_momentum = momentum.map(|_| &turned_e_l);
            let w = feedback_wrench(
                &gains,
                8.9,
                &inertia,
                &target,
                &state,
                momentum,
                &Rotation3::identity(),
            );
            let want = Vector6::from_iterator(
                (yaw * w.fixed_rows::<3>(0))
                    .iter()
                    .chain((yaw * w.fixed_rows::<3>(3)).iter())
                    .copied(),
            );
            let turned = |axes: &Rotation3<f64>| {
                feedback_wrench(
                    &gains,
                    8.9,
                    &inertia,
                    &turned_target,
                    &turned_state,
                    turned_momentum,
                    axes,
                )
            };
            let in_its_frame = turned(&yaw);
            assert!(
                (in_its_frame - want).norm() < 1e-9 * want.norm(),
                "{in_its_frame:?} vs {want:?}"
            );
            let on_world_axes = turned(&Rotation3::identity());
            assert!(
                (on_world_axes - want).norm() > 1e-3 * want.norm(),
                "{on_world_axes:?} vs {want:?}"
            );
        }
    }
}
