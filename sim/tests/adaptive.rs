//! The adaptive step mode: the implicit joint-loss solve against the mass matrix of the
//! composite-rigid-body algorithm, and the physics of the long steps against the fixed 0.5 ms
//! RK4 path.
use cheetah_jump::robot::RobotDescription;
use cheetah_sim::dynamics::{DofVec, JointVec, MassMatrix, State, Workspace};
use cheetah_sim::model::Model;
use nalgebra::{UnitQuaternion, Vector3, Vector6};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_state(rng: &mut ChaCha8Rng) -> State {
    let mut r = |a: f64| rng.random_range(-a..a);
    State {
        pos_world_m: Vector3::new(r(1.0), r(1.0), r(1.0)),
        rot_world_body: UnitQuaternion::from_euler_angles(r(3.0), r(1.5), r(3.0)),
        twist_body: Vector6::new(r(3.0), r(3.0), r(3.0), r(2.0), r(2.0), r(2.0)),
        q_rad: JointVec::from_fn(|_, _| r(2.5)),
        qd_rad_s: JointVec::from_fn(|_, _| r(10.0)),
    }
}

#[test]
fn joint_impulse_response_solves_the_mass_matrix_plus_the_diagonal() {
    let model = Model::new(&RobotDescription::resolve("mini-cheetah").unwrap());
    let mut ws = Workspace::default();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut worst = 0.0f64;
    for _ in 0..30 {
        let s = random_state(&mut rng);
        let impulse = JointVec::from_fn(|_, _| rng.random_range(-0.05..0.05));
        let extra = JointVec::from_fn(|_, _| rng.random_range(0.0..0.02));
        ws.update_kinematics(&model, &s);
        let h: MassMatrix = ws.crba(&model);
        let du = ws.joint_impulse_response(&model, &impulse, &extra);
        let mut a = h;
        for k in 0..12 {
            a[(6 + k, 6 + k)] += extra[k];
        }
        let mut rhs = DofVec::zeros();
        rhs.fixed_rows_mut::<12>(6).copy_from(&impulse);
        let want = a.cholesky().unwrap().solve(&rhs);
        let mut got = DofVec::zeros();
        got.fixed_rows_mut::<6>(0).copy_from(&du.base);
        got.fixed_rows_mut::<12>(6).copy_from(&du.qdd);
        worst = worst.max((got - want).norm() / want.norm());
    }
    println!("impulse solve: worst relative difference {worst:.2e}");
    assert!(worst < 1e-9, "{worst}");
}
