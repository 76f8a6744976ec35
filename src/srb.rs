//! Single-rigid-body (centroidal) dynamics of the planner, the seed paper's equations (5)-(6): the
//! whole robot is one rigid body of constant mass and constant body-frame inertia, pushed by the
//! ground reaction forces at the feet and pulled by gravity. The planner integrates it millions of
//! times, so everything here is on the stack: no allocation in `derivative` or the steps.
//!
//! Equations (docs/robot.md has the derivation and why the gyroscopic term is kept):
//! - m p'' = sum_i f_i + m g
//! - I_B w_B' + w_B x (I_B w_B) = R^T sum_i (p_i - p) x f_i
//! - `R' = R [w_B]x`, integrated as the unit quaternion `q' = q (0, w_B) / 2`.
use crate::robot::{
    rot_world_body_from_rpy, rpy_from_rot_world_body, RobotDescription, GRAVITY_M_S2,
};
use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

/// The lumped model: mass, body-frame inertia about the CoM (and its inverse), gravity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SrbModel {
    pub mass_kg: f64,
    pub inertia_body_kg_m2: Matrix3<f64>,
    pub inertia_body_inv: Matrix3<f64>,
    pub gravity_world_m_s2: Vector3<f64>,
}

/// The state of the body. The body frame's origin is the CoM.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SrbState {
    pub com_pos_world: Vector3<f64>,
    /// Orientation: maps body coordinates to world coordinates.
    pub rot_world_body: UnitQuaternion<f64>,
    pub com_vel_world: Vector3<f64>,
    /// Angular velocity in body coordinates, rad/s (upstream's `omegaBody`).
    pub omega_body: Vector3<f64>,
}

/// Time derivative of an [`SrbState`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SrbStateDot {
    /// d(com_pos_world)/dt, m/s.
    pub com_vel_world: Vector3<f64>,
    /// d(rot_world_body)/dt of the quaternion's coordinates, 1/s.
    pub quat_dot: Quaternion<f64>,
    /// d(com_vel_world)/dt, m/s^2.
    pub com_acc_world: Vector3<f64>,
    /// d(omega_body)/dt, rad/s^2.
    pub omega_dot_body: Vector3<f64>,
}

/// Net external wrench on the body without gravity: force (N) and torque about the CoM (N m),
/// both in world coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Wrench {
    pub force_world: Vector3<f64>,
    pub torque_world: Vector3<f64>,
}

/// A foot in contact: where it is and the force the ground applies on the robot there (the ground
/// reaction force; the foot pushes the ground with its negative).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Contact {
    pub foot_pos_world: Vector3<f64>,
    pub force_world: Vector3<f64>,
}

impl SrbState {
    /// At rest at `com_pos_world` with the orientation of ZYX angles `rpy` (roll, pitch, yaw), rad.
    pub fn at_rest(com_pos_world: Vector3<f64>, rpy: Vector3<f64>) -> Self {
        Self {
            com_pos_world,
            rot_world_body: UnitQuaternion::from_rotation_matrix(&rot_world_body_from_rpy(&rpy)),
            com_vel_world: Vector3::zeros(),
            omega_body: Vector3::zeros(),
        }
    }

    /// The orientation as a rotation matrix.
    #[inline]
    pub fn rot_world_body_matrix(&self) -> Rotation3<f64> {
        self.rot_world_body.to_rotation_matrix()
    }

    /// The paper's 12-vector x = (P_C, Theta, V_C, omega_B): CoM position (world), ZYX angles
    /// (roll, pitch, yaw), CoM velocity (world), angular velocity (body).
    pub fn to_array(&self) -> [f64; 12] {
        let rpy = rpy_from_rot_world_body(&self.rot_world_body_matrix());
        let (p, v, w) = (self.com_pos_world, self.com_vel_world, self.omega_body);
        [
            p[0], p[1], p[2], rpy[0], rpy[1], rpy[2], v[0], v[1], v[2], w[0], w[1], w[2],
        ]
    }

    /// Inverse of [`Self::to_array`].
    pub fn from_array(x: &[f64; 12]) -> Self {
        let rot = rot_world_body_from_rpy(&Vector3::new(x[3], x[4], x[5]));
        Self {
            com_pos_world: Vector3::new(x[0], x[1], x[2]),
            rot_world_body: UnitQuaternion::from_rotation_matrix(&rot),
            com_vel_world: Vector3::new(x[6], x[7], x[8]),
            omega_body: Vector3::new(x[9], x[10], x[11]),
        }
    }

    /// True when every number of the state is finite.
    pub fn is_finite(&self) -> bool {
        let q = self.rot_world_body.quaternion();
        self.com_pos_world.iter().all(|x| x.is_finite())
            && self.com_vel_world.iter().all(|x| x.is_finite())
            && self.omega_body.iter().all(|x| x.is_finite())
            && q.coords.iter().all(|x| x.is_finite())
    }
}

/// The RK4 stage state: the quaternion is carried unnormalised between stages.
#[derive(Clone, Copy)]
struct Raw {
    p: Vector3<f64>,
    q: Quaternion<f64>,
    v: Vector3<f64>,
    w: Vector3<f64>,
}

impl Raw {
    #[inline]
    fn add(&self, d: &SrbStateDot, h: f64) -> Raw {
        Raw {
            p: self.p + d.com_vel_world * h,
            q: self.q + d.quat_dot * h,
            v: self.v + d.com_acc_world * h,
            w: self.w + d.omega_dot_body * h,
        }
    }
}

impl SrbModel {
    /// The lumped model of `robot` (`srb.mass_kg`, `srb_inertia_body_diag_kg_m2()`), standard gravity
    /// along -z. The description is validated, so the inertia is positive definite.
    pub fn from_description(robot: &RobotDescription) -> Self {
        let d = robot.srb_inertia_body_diag_kg_m2();
        Self::new(
            robot.srb.mass_kg,
            Matrix3::from_diagonal(&Vector3::new(d[0], d[1], d[2])),
            Vector3::new(0.0, 0.0, -GRAVITY_M_S2),
        )
    }

    /// A model with a full body inertia. `inertia_body_kg_m2` must be symmetric positive definite
    /// (not checked here: descriptions are validated when loaded); a singular inertia gives a
    /// non-finite inverse.
    pub fn new(
        mass_kg: f64,
        inertia_body_kg_m2: Matrix3<f64>,
        gravity_world_m_s2: Vector3<f64>,
    ) -> Self {
        let inertia_body_inv = inertia_body_kg_m2
            .try_inverse()
            .unwrap_or_else(|| Matrix3::from_element(f64::NAN));
        Self {
            mass_kg,
            inertia_body_kg_m2,
            inertia_body_inv,
            gravity_world_m_s2,
        }
    }

    /// The net contact wrench about the CoM at `com_pos_world`: sum f_i and sum (p_i - p) x f_i.
    #[inline]
    pub fn wrench_from_contacts(contacts: &[Contact], com_pos_world: &Vector3<f64>) -> Wrench {
        let mut w = Wrench::default();
        for c in contacts {
            w.force_world += c.force_world;
            w.torque_world += (c.foot_pos_world - com_pos_world).cross(&c.force_world);
        }
        w
    }

    /// The state derivative under the wrench `w` (about the CoM, without gravity).
    #[inline]
    pub fn derivative(&self, s: &SrbState, w: &Wrench) -> SrbStateDot {
        self.derivative_raw(
            &s.rot_world_body.to_rotation_matrix(),
            s.rot_world_body.quaternion(),
            &s.com_vel_world,
            &s.omega_body,
            w,
        )
    }

    #[inline]
    fn derivative_raw(
        &self,
        rot: &Rotation3<f64>,
        q: &Quaternion<f64>,
        v: &Vector3<f64>,
        omega_body: &Vector3<f64>,
        w: &Wrench,
    ) -> SrbStateDot {
        let torque_body = rot.inverse_transform_vector(&w.torque_world);
        let l_body = self.inertia_body_kg_m2 * omega_body;
        let omega_dot_body = self.inertia_body_inv * (torque_body - omega_body.cross(&l_body));
        let omega_quat = Quaternion::new(0.0, omega_body[0], omega_body[1], omega_body[2]);
        SrbStateDot {
            com_vel_world: *v,
            quat_dot: (q * omega_quat) * 0.5,
            com_acc_world: w.force_world / self.mass_kg + self.gravity_world_m_s2,
            omega_dot_body,
        }
    }

    /// One classical Runge-Kutta step of `dt_s` with a wrench that depends on the stage's CoM
    /// position (the contact torque arms change as the CoM moves; the feet and forces do not).
    #[inline]
    fn rk4_with(&self, s: &mut SrbState, dt_s: f64, wrench_at: impl Fn(&Vector3<f64>) -> Wrench) {
        let x0 = Raw {
            p: s.com_pos_world,
            q: *s.rot_world_body.quaternion(),
            v: s.com_vel_world,
            w: s.omega_body,
        };
        let f = |x: &Raw| {
            // The quaternion of a stage is off unit norm by O(dt^2); the rotation uses its
            // normalisation, the quaternion rate its raw value.
            let rot = UnitQuaternion::new_normalize(x.q).to_rotation_matrix();
            self.derivative_raw(&rot, &x.q, &x.v, &x.w, &wrench_at(&x.p))
        };
        let k1 = f(&x0);
        let k2 = f(&x0.add(&k1, 0.5 * dt_s));
        let k3 = f(&x0.add(&k2, 0.5 * dt_s));
        let k4 = f(&x0.add(&k3, dt_s));
        let h6 = dt_s / 6.0;
        s.com_pos_world +=
            (k1.com_vel_world + 2.0 * (k2.com_vel_world + k3.com_vel_world) + k4.com_vel_world)
                * h6;
        s.com_vel_world +=
            (k1.com_acc_world + 2.0 * (k2.com_acc_world + k3.com_acc_world) + k4.com_acc_world)
                * h6;
        s.omega_body +=
            (k1.omega_dot_body + 2.0 * (k2.omega_dot_body + k3.omega_dot_body) + k4.omega_dot_body)
                * h6;
        let q = x0.q + (k1.quat_dot + (k2.quat_dot + k3.quat_dot) * 2.0 + k4.quat_dot) * h6;
        s.rot_world_body = UnitQuaternion::new_normalize(q);
    }

    /// One RK4 step of `dt_s` with the contact forces held constant over the step (zero-order
    /// hold) at fixed feet; the torque about the moving CoM is re-evaluated at every stage.
    pub fn step_rk4(&self, s: &mut SrbState, contacts: &[Contact], dt_s: f64) {
        // sum (p_i - p) x f_i = sum p_i x f_i - p x F: two sums once, a cross product per stage.
        let mut force = Vector3::zeros();
        let mut moment_origin = Vector3::zeros();
        for c in contacts {
            force += c.force_world;
            moment_origin += c.foot_pos_world.cross(&c.force_world);
        }
        self.rk4_with(s, dt_s, |p| Wrench {
            force_world: force,
            torque_world: moment_origin - p.cross(&force),
        });
    }

    /// One RK4 step of `dt_s` under a constant wrench about the CoM (world force and torque).
    pub fn step_rk4_wrench(&self, s: &mut SrbState, w: &Wrench, dt_s: f64) {
        self.rk4_with(s, dt_s, |_| *w);
    }

    /// Linear momentum m v, kg m/s.
    pub fn linear_momentum_world(&self, s: &SrbState) -> Vector3<f64> {
        self.mass_kg * s.com_vel_world
    }

    /// Angular momentum about the CoM in world coordinates, R I_B w_B, kg m^2/s.
    pub fn angular_momentum_world(&self, s: &SrbState) -> Vector3<f64> {
        s.rot_world_body * (self.inertia_body_kg_m2 * s.omega_body)
    }

    /// Kinetic energy (translation and rotation), J.
    pub fn kinetic_energy_j(&self, s: &SrbState) -> f64 {
        0.5 * self.mass_kg * s.com_vel_world.norm_squared()
            + 0.5 * s.omega_body.dot(&(self.inertia_body_kg_m2 * s.omega_body))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> SrbModel {
        SrbModel::from_description(&RobotDescription::builtin("mini-cheetah-paper").unwrap())
    }

    fn run(m: &SrbModel, s: &mut SrbState, contacts: &[Contact], dt: f64, steps: usize) {
        for _ in 0..steps {
            m.step_rk4(s, contacts, dt);
        }
    }

    fn tumbling() -> SrbState {
        SrbState {
            com_pos_world: Vector3::new(0.1, -0.2, 0.4),
            rot_world_body: UnitQuaternion::from_euler_angles(0.3, -0.2, 0.7),
            com_vel_world: Vector3::new(1.2, -0.3, 2.5),
            omega_body: Vector3::new(1.5, 0.4, 2.0),
        }
    }

    #[test]
    fn free_flight_follows_the_parabola() {
        let m = model();
        let s0 = tumbling();
        let mut s = s0;
        let (dt, steps) = (1e-3, 600);
        run(&m, &mut s, &[], dt, steps);
        let t = dt * steps as f64;
        let g = m.gravity_world_m_s2;
        let p = s0.com_pos_world + s0.com_vel_world * t + 0.5 * g * t * t;
        let v = s0.com_vel_world + g * t;
        assert!(
            (s.com_pos_world - p).amax() < 1e-12,
            "{} vs {p}",
            s.com_pos_world
        );
        assert!((s.com_vel_world - v).amax() < 1e-12);
        // Linear momentum changes only by the impulse of gravity.
        let dp = m.linear_momentum_world(&s) - m.linear_momentum_world(&s0);
        assert!((dp - m.mass_kg * g * t).amax() < 1e-11);
    }

    /// Torque-free tumbling about a non-principal axis: the body rate changes (so the gyroscopic
    /// term is at work), the world angular momentum R I w and the kinetic energy stay, and the
    /// drift shrinks with dt^4.
    #[test]
    fn tumbling_conserves_angular_momentum() {
        let m = model();
        let s0 = tumbling();
        let l0 = m.angular_momentum_world(&s0);
        let e0 = m.kinetic_energy_j(&s0) - 0.5 * m.mass_kg * s0.com_vel_world.norm_squared();
        let drift = |dt: f64| {
            let mut s = s0;
            let steps = (3.0 / dt).round() as usize;
            run(&m, &mut s, &[], dt, steps);
            assert!(
                (s.omega_body - s0.omega_body).norm() > 0.5,
                "{}",
                s.omega_body
            );
            let e = m.kinetic_energy_j(&s) - 0.5 * m.mass_kg * s.com_vel_world.norm_squared();
            assert!(((e - e0) / e0).abs() < 1e-9, "energy {e} vs {e0}");
            (m.angular_momentum_world(&s) - l0).norm() / l0.norm()
        };
        let coarse = drift(2e-3);
        let fine = drift(1e-3);
        assert!(fine < 1e-11, "relative drift {fine}");
        assert!(coarse / fine > 10.0, "order: {coarse} / {fine}");
    }

    #[test]
    fn constant_force_gives_quadratic_motion() {
        let m = model();
        let s0 = tumbling();
        let w = Wrench {
            force_world: Vector3::new(20.0, -5.0, 150.0),
            torque_world: Vector3::zeros(),
        };
        let mut s = s0;
        let (dt, steps) = (2e-3, 250);
        for _ in 0..steps {
            m.step_rk4_wrench(&mut s, &w, dt);
        }
        let t = dt * steps as f64;
        let a = w.force_world / m.mass_kg + m.gravity_world_m_s2;
        let p = s0.com_pos_world + s0.com_vel_world * t + 0.5 * a * t * t;
        assert!((s.com_pos_world - p).amax() < 1e-12);
        assert!((s.com_vel_world - (s0.com_vel_world + a * t)).amax() < 1e-12);
    }

    /// A constant torque about a principal axis of a body at rest spins it up about that axis:
    /// w = tau / I t, angle = tau / (2 I) t^2; the axis stays fixed in the world.
    #[test]
    fn constant_torque_about_principal_axis() {
        let m = model();
        let rot0 = UnitQuaternion::from_euler_angles(0.2, 0.5, -1.0);
        for axis in 0..3 {
            let tau = 0.5;
            let e = Vector3::ith(axis, 1.0);
            let w = Wrench {
                force_world: -m.mass_kg * m.gravity_world_m_s2,
                torque_world: rot0 * (tau * e),
            };
            let mut s = SrbState {
                com_pos_world: Vector3::zeros(),
                rot_world_body: rot0,
                com_vel_world: Vector3::zeros(),
                omega_body: Vector3::zeros(),
            };
            let (dt, steps) = (1e-3, 1000);
            for _ in 0..steps {
                m.step_rk4_wrench(&mut s, &w, dt);
            }
            let t = dt * steps as f64;
            let inertia = m.inertia_body_kg_m2[(axis, axis)];
            let omega = tau / inertia * t;
            assert!(
                (s.omega_body - omega * e).amax() < 1e-12,
                "{}",
                s.omega_body
            );
            let expect = rot0 * UnitQuaternion::from_scaled_axis(0.5 * tau / inertia * t * t * e);
            assert!(s.rot_world_body.angle_to(&expect) < 1e-10);
            assert!(s.com_pos_world.amax() < 1e-15);
        }
    }

    /// Contacts: in zero gravity with fixed feet and constant forces, the angular momentum about
    /// the world origin, m p x v + R I w, grows by exactly sum p_i x f_i per second; this checks
    /// the torque arms that follow the moving CoM.
    #[test]
    fn contact_forces_change_momentum_by_their_impulse() {
        let mut m = model();
        m.gravity_world_m_s2 = Vector3::zeros();
        let contacts = [
            Contact {
                foot_pos_world: Vector3::new(0.2, -0.15, 0.0),
                force_world: Vector3::new(5.0, 2.0, 40.0),
            },
            Contact {
                foot_pos_world: Vector3::new(-0.2, 0.15, 0.0),
                force_world: Vector3::new(-3.0, 1.0, 60.0),
            },
        ];
        let s0 = SrbState::at_rest(Vector3::new(0.0, 0.0, 0.28), Vector3::new(0.05, -0.1, 0.2));
        let h = |s: &SrbState| {
            m.mass_kg * s.com_pos_world.cross(&s.com_vel_world) + m.angular_momentum_world(s)
        };
        let mut s = s0;
        let (dt, steps) = (1e-3, 300);
        run(&m, &mut s, &contacts, dt, steps);
        let t = dt * steps as f64;
        let force: Vector3<f64> = contacts.iter().map(|c| c.force_world).sum();
        let moment: Vector3<f64> = contacts
            .iter()
            .map(|c| c.foot_pos_world.cross(&c.force_world))
            .sum();
        assert!((m.linear_momentum_world(&s) - force * t).amax() < 1e-11);
        let dh = h(&s) - h(&s0);
        assert!(
            (dh - moment * t).norm() < 1e-9 * moment.norm(),
            "{dh} vs {}",
            moment * t
        );
    }

    #[test]
    fn force_through_the_com_does_not_rotate() {
        let m = model();
        let mut s = SrbState::at_rest(Vector3::new(0.0, 0.0, 0.3), Vector3::new(0.0, 0.0, 0.4));
        let contacts = [Contact {
            foot_pos_world: Vector3::new(0.0, 0.0, 0.0),
            force_world: -2.0 * m.mass_kg * m.gravity_world_m_s2,
        }];
        run(&m, &mut s, &contacts, 1e-3, 200);
        let t = 0.2;
        assert!(s.omega_body.amax() < 1e-15);
        assert!((s.com_pos_world[2] - (0.3 + 0.5 * GRAVITY_M_S2 * t * t)).abs() < 1e-12);
    }

    #[test]
    fn wrench_about_the_com() {
        let c = [Contact {
            foot_pos_world: Vector3::new(0.2, 0.1, 0.0),
            force_world: Vector3::new(0.0, 0.0, 50.0),
        }];
        let w = SrbModel::wrench_from_contacts(&c, &Vector3::new(0.0, 0.0, 0.3));
        // r = (0.2, 0.1, -0.3), r x (0, 0, 50) = (0.1 * 50, -0.2 * 50, 0)
        assert!((w.torque_world - Vector3::new(5.0, -10.0, 0.0)).amax() < 1e-12);
        assert_eq!(w.force_world, c[0].force_world);
    }

    #[test]
    fn flat_state_round_trips() {
        let s = tumbling();
        let x = s.to_array();
        let back = SrbState::from_array(&x);
        assert!(back.rot_world_body.angle_to(&s.rot_world_body) < 1e-14);
        assert_eq!(back.com_pos_world, s.com_pos_world);
        assert_eq!(back.omega_body, s.omega_body);
        assert!(s.is_finite());
        let mut bad = s;
        bad.omega_body[1] = f64::NAN;
        assert!(!bad.is_finite());
    }
}
