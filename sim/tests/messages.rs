//! The published messages: measurements equal the state when sensor noise is off (the default)
//! and scatter with the configured standard deviation when it is on; the estimator's fields are
//! consistent with each other.
use cheetah_jump::robot::RobotDescription;
use cheetah_sim::messages::{leg_data, simulator_state, state_estimator, Noise};
use cheetah_sim::{Simulator, World};
use nalgebra::{UnitQuaternion, Vector3};

fn sim_with(world: &World) -> Simulator {
    let r = RobotDescription::resolve("mini-cheetah").unwrap();
    let mut sim = Simulator::new(&r, world).unwrap();
    let mut s = sim.state.clone();
    s.rot_world_body = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.7);
    s.twist_body = nalgebra::Vector6::new(0.3, -0.1, 0.2, 0.5, 0.1, -0.2);
    s.qd_rad_s[4] = 1.5;
    sim.set_state(s);
    sim
}

#[test]
fn noise_off_publishes_the_state() {
    let w = World::flat();
    assert!(w.sensor_noise.is_off());
    let mut sim = sim_with(&w);
    let mut noise = Noise::new(&w.sensor_noise);
    let d = leg_data(&mut sim, &mut noise);
    for i in 0..12 {
        assert_eq!(d.q[i], sim.state.q_rad[i] as f32);
        assert_eq!(d.qd[i], sim.state.qd_rad_s[i] as f32);
    }
    let e = state_estimator(&sim, &mut noise);
    let (roll, pitch, yaw) = (e.rpy[0] as f64, e.rpy[1] as f64, e.rpy[2] as f64);
    assert!((roll - 0.1).abs() < 1e-6 && (pitch + 0.2).abs() < 1e-6 && (yaw - 0.7).abs() < 1e-6);
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        e.quat[0] as f64,
        e.quat[1] as f64,
        e.quat[2] as f64,
        e.quat[3] as f64,
    ));
    assert!(
        q.angle_to(&sim.state.rot_world_body) < 1e-6,
        "quaternion must be (w, x, y, z)"
    );
    let vb = Vector3::new(e.v_body[0] as f64, e.v_body[1] as f64, e.v_body[2] as f64);
    let vw = Vector3::new(
        e.v_world[0] as f64,
        e.v_world[1] as f64,
        e.v_world[2] as f64,
    );
    assert!((sim.state.rot_world_body * vb - vw).norm() < 1e-6);
    let truth = simulator_state(&mut sim, 7);
    assert_eq!(truth.timesteps, 7);
    assert_eq!(truth.q[1][1], sim.state.q_rad[4]);
}

#[test]
fn noise_on_scatters_with_the_configured_deviation() {
    let mut w = World::flat();
    w.sensor_noise.q_rad = 0.01;
    w.sensor_noise.seed = 42;
    let mut sim = sim_with(&w);
    let mut noise = Noise::new(&w.sensor_noise);
    let n = 2000;
    let (mut sum, mut sum2) = (0.0, 0.0);
    for _ in 0..n {
        let d = leg_data(&mut sim, &mut noise);
        let err = d.q[4] as f64 - sim.state.q_rad[4];
        sum += err;
        sum2 += err * err;
    }
    let mean = sum / n as f64;
    let std = (sum2 / n as f64 - mean * mean).sqrt();
    // 2000 samples: the standard error of the mean is 2.2e-4, of the deviation about 1.6e-4.
    assert!(mean.abs() < 1e-3, "mean {mean}");
    assert!((std - 0.01).abs() < 1e-3, "std {std}");
}
