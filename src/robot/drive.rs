//! The joint drives: what torque each joint can give at each rate, from the motor model of the
//! robot description. The planner's torque level uses a share of it (`scaled`,
//! `planner::model::PLANNING_TORQUE_FRACTION`); the simulator applies the full law
//! (sim/tests/drive_limit.rs compares the two).
use super::RobotDescription;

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

    /// The drive with `fraction` of its torque at every speed (the cap and the voltage's line).
    pub fn scaled(self, fraction: f64) -> Self {
        DriveLimit {
            cap_n_m: fraction * self.cap_n_m,
            stall_n_m: fraction * self.stall_n_m,
            slope_n_m_s_per_rad: fraction * self.slope_n_m_s_per_rad,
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A scaled drive gives `fraction` of the torque at every speed: at the cap (standing still),
    /// on the voltage's line (motoring fast) and braking.
    #[test]
    fn a_scaled_drive_gives_its_fraction_of_the_torque_at_every_speed() {
        let robot = RobotDescription::builtin("mini-cheetah").unwrap();
        for joint in 0..3 {
            let full = DriveLimit::new(&robot, joint);
            let part = full.scaled(0.85);
            let no_load = full.stall_n_m / full.slope_n_m_s_per_rad;
            for qd in [0.0, 0.5 * no_load, 0.9 * no_load, -0.5 * no_load] {
                // The torque available is where the excess is zero: `tau - excess(tau, qd)`.
                let available = |d: &DriveLimit| 1.0 - d.excess(1.0, qd);
                let (f, p) = (available(&full), available(&part));
                assert!(
                    (p - 0.85 * f).abs() < 1e-12,
                    "joint {joint} at {qd} rad/s: {p} vs 0.85 x {f}"
                );
            }
        }
    }
}
