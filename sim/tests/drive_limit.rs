//! The planner's drive limit (`robot::DriveLimit`, a closed-form torque-speed line) against
//! the simulator's actuator law (`motor::actuator_torque`, upstream's voltage/back-EMF model): a
//! torque the planner accepts at a rate is delivered exactly by the simulated drive, and one it
//! refuses is not, on both built-in robots.
use cheetah_jump::robot::{DriveLimit, RobotDescription};
use cheetah_sim::motor::actuator_torque;

#[test]
fn the_planner_accepts_exactly_the_torques_the_simulated_drive_delivers() {
    for name in ["mini-cheetah", "mini-cheetah-paper"] {
        let robot = RobotDescription::builtin(name).unwrap();
        let (mut inside, mut outside) = (0, 0);
        for joint in 0..3 {
            let drive = DriveLimit::new(&robot, joint);
            let qd_max = robot.joints.qd_max_rad_s[joint];
            let tau_max = robot.joints.tau_max_n_m[joint];
            // A grid over both signs of torque and rate, up to the velocity limit.
            for i in -40..=40 {
                for k in -40..=40 {
                    let tau = 1.2 * tau_max * i as f64 / 40.0;
                    let qd = qd_max * k as f64 / 40.0;
                    let delivered = actuator_torque(&robot, joint, tau, qd);
                    let ex = drive.excess(tau, qd);
                    if ex < -1e-9 {
                        inside += 1;
                        assert!(
                            (delivered - tau).abs() < 1e-9,
                            "{name} joint {joint}: tau {tau} at {qd} rad/s accepted \
                             (excess {ex}) but the drive gives {delivered}"
                        );
                    } else if ex > 1e-9 {
                        outside += 1;
                        assert!(
                            (delivered.abs() - (tau.abs() - ex)).abs() < 1e-9,
                            "{name} joint {joint}: tau {tau} at {qd} rad/s: the planner's \
                             excess {ex} is not the shortfall {}",
                            tau.abs() - delivered.abs()
                        );
                    }
                }
            }
        }
        assert!(
            inside > 1000 && outside > 1000,
            "{name}: {inside} {outside}"
        );
    }
}
