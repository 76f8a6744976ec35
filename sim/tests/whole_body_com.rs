//! The root crate's whole-body CoM (`cheetah_jump::robot::com`, written for the controller and the
//! planner from the description's frame conventions) against the simulator's multibody model,
//! which builds its frames independently: at random joint angles and trunk poses they agree.
use cheetah_jump::robot::com::com_body_m;
use cheetah_jump::robot::RobotDescription;
use cheetah_sim::{Simulator, World};
use nalgebra::{UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn the_root_crates_com_equals_the_simulators() {
    for name in ["mini-cheetah", "mini-cheetah-paper"] {
        let r = RobotDescription::builtin(name).unwrap();
        let mut sim = Simulator::new(&r, &World::flat()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut worst: f64 = 0.0;
        for _ in 0..200 {
            let mut s = sim.state.clone();
            let mut q = [0.0; 12];
            for (i, qi) in q.iter_mut().enumerate() {
                *qi = rng.random_range(-2.5..2.5);
                s.q_rad[i] = *qi;
            }
            s.pos_world_m = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(0.0..1.0),
            );
            s.rot_world_body = UnitQuaternion::from_euler_angles(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-3.0..3.0),
            );
            sim.set_state(s.clone());
            sim.ws.update_kinematics(&sim.model, &sim.state);
            let want = sim.ws.com_world(&sim.model);
            let got = s.pos_world_m + s.rot_world_body * com_body_m(&r, &q);
            worst = worst.max((got - want).norm());
        }
        assert!(worst < 1e-12, "{name}: CoM differs by {worst} m");
    }
}
