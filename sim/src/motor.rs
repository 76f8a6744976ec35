//! The motor boards: the Cheetah leg law evaluated at the physics rate from the latest command,
//! Cheetah-Software's `ActuatorModel` torque-speed curve, the per-joint clamp of the robot
//! description, then the joint's viscous damping and (smoothed) dry friction.
use cheetah_jump::controller::LegCommand;
use cheetah_jump::robot::RobotDescription;
use nalgebra::{Matrix3, Vector3};

/// The leg law for one leg: `tau = tau_ff + J^T (f_ff + Kp_c (p_des - p) + Kd_c (v_des - v)) +
/// Kp_j (q_des - q) + Kd_j (qd_des - qd)`, with `p`, `v`, `J` in the hip frame.
pub fn leg_law(
    cmd: &LegCommand,
    leg: usize,
    q: &Vector3<f64>,
    qd: &Vector3<f64>,
    p_hip: &Vector3<f64>,
    v_hip: &Vector3<f64>,
    jac: &Matrix3<f64>,
) -> Vector3<f64> {
    let o = leg * 3;
    let v3 = |a: &[f64; 12]| Vector3::new(a[o], a[o + 1], a[o + 2]);
    let force = v3(&cmd.f_ff_n)
        + v3(&cmd.kp_cartesian_n_m).component_mul(&(v3(&cmd.p_des_m) - p_hip))
        + v3(&cmd.kd_cartesian_n_s_m).component_mul(&(v3(&cmd.v_des_m_s) - v_hip));
    v3(&cmd.tau_ff_n_m)
        + jac.transpose() * force
        + v3(&cmd.kp_joint_n_m_rad).component_mul(&(v3(&cmd.q_des_rad) - q))
        + v3(&cmd.kd_joint_n_m_s_rad).component_mul(&(v3(&cmd.qd_des_rad_s) - qd))
}

/// The drive: torque-speed curve of the motor model (battery voltage, back EMF, winding
/// resistance, motor torque limit) then the per-joint clamp. `joint` is 0 ab/ad, 1 hip, 2 knee.
#[inline]
pub fn actuator_torque(robot: &RobotDescription, joint: usize, tau_des: f64, qd: f64) -> f64 {
    let m = &robot.motor;
    let gr = robot.rotors.gear_ratio[joint];
    let tau_des_motor = tau_des / gr;
    let i_des = tau_des_motor / (m.kt_n_m_per_a * 1.5);
    let bemf = qd * gr * m.kt_n_m_per_a * 2.0;
    let v_des = i_des * m.resistance_ohm + bemf;
    let v_act = v_des.clamp(-m.battery_voltage_v, m.battery_voltage_v);
    let tau_act_motor = 1.5 * m.kt_n_m_per_a * (v_act - bemf) / m.resistance_ohm;
    let tau = gr * tau_act_motor.clamp(-m.motor_tau_max_n_m, m.motor_tau_max_n_m);
    let lim = robot.joints.tau_max_n_m[joint];
    tau.clamp(-lim, lim)
}

/// [`actuator_torque`] with one joint's constants worked out once, for the adaptive mode's long
/// steps: no division per call, and below the voltage limit the motor torque is the desired one
/// itself (the curve gives it back up to rounding there). The same torque to rounding (test
/// `drive_model_matches_the_actuator_torque`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriveModel {
    gear: f64,
    inv_gear: f64,
    /// Winding voltage per motor-side torque, `R / (1.5 kt)`, V/(N m).
    volt_per_motor_n_m: f64,
    /// Back EMF per joint speed, `2 kt gear`, V s/rad.
    bemf_per_rad_s: f64,
    /// Motor-side torque per winding voltage, `1.5 kt / R`, N m/V.
    motor_n_m_per_volt: f64,
    battery_v: f64,
    motor_tau_max_n_m: f64,
    tau_max_n_m: f64,
}

impl DriveModel {
    /// The drive of joint `joint` (0 ab/ad, 1 hip, 2 knee).
    pub fn new(robot: &RobotDescription, joint: usize) -> Self {
        let m = &robot.motor;
        let gear = robot.rotors.gear_ratio[joint];
        Self {
            gear,
            inv_gear: 1.0 / gear,
            volt_per_motor_n_m: m.resistance_ohm / (1.5 * m.kt_n_m_per_a),
            bemf_per_rad_s: 2.0 * m.kt_n_m_per_a * gear,
            motor_n_m_per_volt: 1.5 * m.kt_n_m_per_a / m.resistance_ohm,
            battery_v: m.battery_voltage_v,
            motor_tau_max_n_m: m.motor_tau_max_n_m,
            tau_max_n_m: robot.joints.tau_max_n_m[joint],
        }
    }

    /// The joint torque for the desired torque `tau_des` (N m) at joint speed `qd` (rad/s).
    #[inline(always)]
    pub fn torque(&self, tau_des: f64, qd: f64) -> f64 {
        let tau_motor = tau_des * self.inv_gear;
        let bemf = qd * self.bemf_per_rad_s;
        let v_des = tau_motor * self.volt_per_motor_n_m + bemf;
        let tau_act_motor = if v_des.abs() <= self.battery_v {
            tau_motor
        } else {
            (v_des.clamp(-self.battery_v, self.battery_v) - bemf) * self.motor_n_m_per_volt
        };
        let lim = self.motor_tau_max_n_m;
        let tau = self.gear * tau_act_motor.clamp(-lim, lim);
        tau.clamp(-self.tau_max_n_m, self.tau_max_n_m)
    }
}

/// Joint speed below which dry friction is scaled down smoothly, rad/s: a hard sign would chatter
/// at rest with an explicit integrator.
pub const DRY_FRICTION_SMOOTHING_RAD_S: f64 = 0.02;

/// Joint losses: viscous damping and smoothed dry friction, as a torque opposing `qd`, N m.
#[inline]
pub fn joint_losses(robot: &RobotDescription, qd: f64) -> f64 {
    let m = &robot.motor;
    m.joint_damping_n_m_s * qd
        + m.joint_dry_friction_n_m * (qd / DRY_FRICTION_SMOOTHING_RAD_S).tanh()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unsaturated_drive_passes_the_torque_through() {
        let r = RobotDescription::builtin("mini-cheetah").unwrap();
        let t = actuator_torque(&r, 1, 5.0, 0.0);
        assert!((t - 5.0).abs() < 1e-12, "{t}");
        // The back EMF cancels while the voltage is below the battery's.
        let t = actuator_torque(&r, 1, 5.0, 3.0);
        assert!((t - 5.0).abs() < 1e-12, "{t}");
    }

    #[test]
    fn clamps_and_voltage_limit() {
        let r = RobotDescription::builtin("mini-cheetah").unwrap();
        assert_eq!(actuator_torque(&r, 2, 100.0, 0.0), 26.0);
        assert_eq!(actuator_torque(&r, 0, -100.0, 0.0), -17.0);
        // At the no-load speed V / (2 kt gr) the drive can give no torque in the direction of
        // motion.
        let gr = r.rotors.gear_ratio[1];
        let w0 = r.motor.battery_voltage_v / (2.0 * r.motor.kt_n_m_per_a * gr);
        assert!(actuator_torque(&r, 1, 10.0, w0).abs() < 1e-9);
        // Halfway there the available torque is half the stall torque at full voltage,
        // 1.5 kt V / (2 R) * gr, or the clamp.
        let t = actuator_torque(&r, 1, 1e3, 0.5 * w0);
        let expect = (1.5 * r.motor.kt_n_m_per_a * r.motor.battery_voltage_v
            / (2.0 * r.motor.resistance_ohm))
            .min(r.motor.motor_tau_max_n_m)
            * gr;
        assert!((t - expect.min(17.0)).abs() < 1e-9, "{t} {expect}");
        // Braking above the no-load speed: the curve allows more than the desired direction.
        let t = actuator_torque(&r, 1, 0.0, 2.0 * w0);
        assert!(t.abs() < 1e-9 || t < 0.0);
    }

    #[test]
    fn drive_model_matches_the_actuator_torque() {
        let r = RobotDescription::builtin("mini-cheetah").unwrap();
        let mut saturated = 0;
        for joint in 0..3 {
            let d = DriveModel::new(&r, joint);
            for i in -40..=40 {
                for k in -30..=30 {
                    let (tau_des, qd) = (i as f64 * 0.9, k as f64 * 1.7);
                    let want = actuator_torque(&r, joint, tau_des, qd);
                    let got = d.torque(tau_des, qd);
                    assert!(
                        (got - want).abs() <= 1e-12 * want.abs().max(1.0),
                        "{got} {want}"
                    );
                    if (want - tau_des).abs() > 1e-9 {
                        saturated += 1;
                    }
                }
            }
        }
        // The grid reaches the voltage limit and the clamps, not only the pass-through.
        assert!(saturated > 1000, "{saturated}");
    }

    #[test]
    fn leg_law_matches_hand_computation() {
        let mut c = LegCommand::default();
        let leg = 2;
        for j in 0..3 {
            c.tau_ff_n_m[6 + j] = 0.1 * j as f64;
            c.f_ff_n[6 + j] = 1.0 + j as f64;
            c.p_des_m[6 + j] = 0.01 * j as f64;
            c.kp_cartesian_n_m[6 + j] = 100.0;
            c.kd_cartesian_n_s_m[6 + j] = 2.0;
            c.q_des_rad[6 + j] = 0.5;
            c.kp_joint_n_m_rad[6 + j] = 10.0;
            c.kd_joint_n_m_s_rad[6 + j] = 1.0;
        }
        let q = Vector3::new(0.1, -0.8, 1.6);
        let qd = Vector3::new(0.0, 1.0, -1.0);
        let p = Vector3::new(0.0, -0.06, -0.3);
        let v = Vector3::new(0.1, 0.0, 0.2);
        let j = Matrix3::new(0.0, 0.3, 0.2, 0.3, 0.0, 0.0, 0.06, 0.1, 0.1);
        let tau = leg_law(&c, leg, &q, &qd, &p, &v, &j);
        for k in 0..3 {
            let mut f = [0.0; 3];
            for (r, fr) in f.iter_mut().enumerate() {
                *fr = (1.0 + r as f64) + 100.0 * (0.01 * r as f64 - p[r]) + 2.0 * (0.0 - v[r]);
            }
            let jt_f: f64 = (0..3).map(|r| j[(r, k)] * f[r]).sum();
            let want = 0.1 * k as f64 + jt_f + 10.0 * (0.5 - q[k]) + 1.0 * (0.0 - qd[k]);
            assert!((tau[k] - want).abs() < 1e-12);
        }
    }

    #[test]
    fn without_cartesian_terms_the_kinematics_do_not_matter() {
        let mut c = LegCommand::joint_pd([0.3; 12], 80.0, 2.0);
        c.tau_ff_n_m[4] = 1.5;
        c.p_des_m[4] = 0.2;
        c.v_des_m_s[5] = -1.0;
        let q = Vector3::new(0.1, -0.8, 1.6);
        let qd = Vector3::new(0.4, 1.0, -1.0);
        let p = Vector3::new(0.0, -0.06, -0.3);
        let v = Vector3::new(0.1, 0.0, 0.2);
        let j = Matrix3::new(0.0, 0.3, 0.2, 0.3, 0.0, 0.0, 0.06, 0.1, 0.1);
        let z = Vector3::zeros();
        for leg in 0..4 {
            assert!(!c.uses_cartesian(leg));
            let full = leg_law(&c, leg, &q, &qd, &p, &v, &j);
            let skipped = leg_law(&c, leg, &q, &qd, &z, &z, &Matrix3::zeros());
            assert_eq!(full, skipped);
        }
        for field in 0..3 {
            let mut d = c;
            let a = [
                &mut d.f_ff_n,
                &mut d.kp_cartesian_n_m,
                &mut d.kd_cartesian_n_s_m,
            ];
            a.into_iter().nth(field).unwrap()[7] = 1.0;
            assert!(d.uses_cartesian(2) && !d.uses_cartesian(1) && !d.uses_cartesian(3));
        }
    }
}
