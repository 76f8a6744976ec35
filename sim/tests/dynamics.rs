//! Rigid-body checks of the simulator's dynamics against independent computations: the
//! articulated-body accelerations against the mass-matrix solution, foot positions against
//! Cheetah-Software's closed-form leg kinematics, the Jacobian against finite differences, and
//! conservation of energy and momentum in free flight.
use cheetah_jump::robot::{side_sign, RobotDescription};
use cheetah_sim::dynamics::{DofVec, JointVec, State, Workspace};
use cheetah_sim::model::{Model, NUM_DOF};
use cheetah_sim::{Simulator, World};
use nalgebra::{UnitQuaternion, Vector3, Vector6};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn robot() -> RobotDescription {
    RobotDescription::resolve("mini-cheetah").unwrap()
}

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
fn aba_equals_mass_matrix_solution_at_random_states() {
    let model = Model::new(&robot());
    let mut ws = Workspace::default();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let g = Vector3::new(0.3, -0.2, -9.81);
    for _ in 0..50 {
        let s = random_state(&mut rng);
        let tau = JointVec::from_fn(|_, _| rng.random_range(-20.0..20.0));
        ws.update_kinematics(&model, &s);
        ws.clear_forces();
        // External forces on a few bodies exercise the f_ext path of both algorithms.
        for b in [0usize, 3, 7, 12] {
            let p = ws.pos_world[b] + Vector3::new(0.01, -0.02, 0.03);
            let f = Vector3::new(
                rng.random_range(-50.0..50.0),
                rng.random_range(-50.0..50.0),
                rng.random_range(0.0..80.0),
            );
            ws.add_point_force(b, &p, &f);
        }
        let acc = ws.aba(&model, &tau, &g);
        let h = ws.crba(&model);
        let c = ws.rnea_bias(&model, &g);
        assert!((h - h.transpose()).norm() < 1e-12 * h.norm());
        let mut rhs = DofVec::zeros();
        rhs.fixed_rows_mut::<12>(6).copy_from(&tau);
        let x = h
            .cholesky()
            .expect("mass matrix must be positive definite")
            .solve(&(rhs - c));
        let mut y = DofVec::zeros();
        y.fixed_rows_mut::<6>(0).copy_from(&acc.base);
        y.fixed_rows_mut::<12>(6).copy_from(&acc.qdd);
        let rel = (x - y).norm() / x.norm();
        assert!(rel < 1e-9, "relative difference {rel:e}");
    }
}

#[test]
fn kinetic_energy_is_half_u_h_u() {
    // A check of the mass matrix that does not go through the recursions: 0.5 u^T H u against the
    // sum over bodies and rotors.
    let model = Model::new(&robot());
    let mut ws = Workspace::default();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for _ in 0..10 {
        let s = random_state(&mut rng);
        ws.update_kinematics(&model, &s);
        let h = ws.crba(&model);
        let u = s.velocity();
        let (ke, _) = ws.energy(&model, &Vector3::zeros());
        let ke_h = 0.5 * (u.transpose() * h * u)[0];
        assert!((ke - ke_h).abs() < 1e-10 * ke, "{ke} {ke_h}");
    }
    assert_eq!(NUM_DOF, 18);
}

/// Cheetah-Software's `computeLegJacobianAndPosition` position formula.
fn upstream_foot(r: &RobotDescription, leg: usize, q: [f64; 3]) -> Vector3<f64> {
    let (l1, l2, l3, l4) = (
        r.legs.abad_link_m,
        r.legs.hip_link_m,
        r.legs.knee_link_m,
        r.legs.knee_offset_y_m,
    );
    let s = side_sign(leg);
    let (s1, c1) = q[0].sin_cos();
    let (s2, c2) = q[1].sin_cos();
    let (s23, c23) = (q[1] + q[2]).sin_cos();
    Vector3::new(
        l3 * s23 + l2 * s2,
        (l1 + l4) * s * c1 + l3 * (s1 * c23) + l2 * c2 * s1,
        (l1 + l4) * s * s1 - l3 * (c1 * c23) - l2 * c1 * c2,
    )
}

#[test]
fn foot_positions_match_the_upstream_formula_and_jacobian_matches_finite_differences() {
    let r = robot();
    let model = Model::new(&r);
    let mut ws = Workspace::default();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..20 {
        let s = random_state(&mut rng);
        ws.update_kinematics(&model, &s);
        for leg in 0..4 {
            let q = [s.q_rad[leg * 3], s.q_rad[leg * 3 + 1], s.q_rad[leg * 3 + 2]];
            let k = ws.leg_foot_hip(&model, leg);
            let want = upstream_foot(&r, leg, q);
            assert!(
                (k.pos_hip - want).norm() < 1e-12,
                "leg {leg}: {} vs {want}",
                k.pos_hip
            );
            let h = 1e-6;
            for j in 0..3 {
                let (mut qp, mut qm) = (q, q);
                qp[j] += h;
                qm[j] -= h;
                let fd = (upstream_foot(&r, leg, qp) - upstream_foot(&r, leg, qm)) / (2.0 * h);
                assert!((k.jac.column(j) - fd).norm() < 1e-8, "leg {leg} joint {j}");
            }
        }
    }
    // The upstream stance: foot below the hip, right legs at -y.
    let q0 = [0.0, 0.0, 0.0];
    let p = upstream_foot(&r, 0, q0);
    assert!(p.y < 0.0 && (p.z + r.legs.hip_link_m + r.legs.knee_link_m).abs() < 1e-12);
}

fn free_flight_sim(gravity: Vector3<f64>) -> Simulator {
    let mut r = robot();
    r.motor.joint_damping_n_m_s = 0.0;
    r.motor.joint_dry_friction_n_m = 0.0;
    let mut sim = Simulator::new(&r, &World::flat()).unwrap();
    sim.set_gravity(gravity);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut s = random_state(&mut rng);
    s.pos_world_m = Vector3::new(0.0, 0.0, 100.0);
    s.twist_body = Vector6::new(1.0, -2.0, 0.5, 0.5, 0.3, 2.0);
    s.qd_rad_s = JointVec::from_fn(|_, _| rng.random_range(-3.0..3.0));
    sim.set_state(s);
    sim
}

#[test]
fn free_flight_conserves_energy() {
    let g = Vector3::new(0.0, 0.0, -9.81);
    let mut sim = free_flight_sim(g);
    sim.ws.update_kinematics(&sim.model, &sim.state);
    let (ke0, pe0) = sim.ws.energy(&sim.model, &g);
    let e0 = ke0 + pe0;
    let mut worst = 0.0f64;
    for _ in 0..(1.0 / sim.world.physics_dt_s).round() as usize {
        sim.step();
        sim.ws.update_kinematics(&sim.model, &sim.state);
        let (ke, pe) = sim.ws.energy(&sim.model, &g);
        // Relative to the kinetic energy: the potential energy's zero is arbitrary.
        worst = worst.max(((ke + pe) - e0).abs() / ke0);
    }
    assert!(sim.contacts.iter().all(|c| !c.in_contact));
    println!("free flight: energy drift {worst:.2e} of the kinetic energy over 1 s");
    assert!(worst < 1e-3, "energy drift {worst:e} of the kinetic energy");
}

#[test]
fn free_flight_conserves_momentum() {
    let mut sim = free_flight_sim(Vector3::zeros());
    sim.ws.update_kinematics(&sim.model, &sim.state);
    let h0 = sim.ws.momentum_world(&sim.model);
    let mut worst = 0.0f64;
    for _ in 0..(1.0 / sim.world.physics_dt_s).round() as usize {
        sim.step();
        sim.ws.update_kinematics(&sim.model, &sim.state);
        let h = sim.ws.momentum_world(&sim.model);
        let ang0 = h0.fixed_rows::<3>(0).norm();
        let lin0 = h0.fixed_rows::<3>(3).norm();
        let da = (h.fixed_rows::<3>(0) - h0.fixed_rows::<3>(0)).norm() / ang0;
        let dl = (h.fixed_rows::<3>(3) - h0.fixed_rows::<3>(3)).norm() / lin0;
        worst = worst.max(da).max(dl);
    }
    println!("free flight: momentum drift {worst:.2e} over 1 s");
    assert!(worst < 1e-3, "momentum drift {worst:e}");
}

#[test]
fn momentum_changes_by_the_gravity_impulse() {
    // With gravity the linear momentum grows by m g t exactly and the angular momentum about the
    // centre of mass stays put: checks that gravity acts on every body's mass once.
    let g = Vector3::new(0.0, 0.0, -9.81);
    let mut sim = free_flight_sim(g);
    sim.ws.update_kinematics(&sim.model, &sim.state);
    let p0 = sim
        .ws
        .momentum_world(&sim.model)
        .fixed_rows::<3>(3)
        .into_owned();
    let n = (0.5 / sim.world.physics_dt_s).round() as usize;
    for _ in 0..n {
        sim.step();
    }
    sim.ws.update_kinematics(&sim.model, &sim.state);
    let p1 = sim
        .ws
        .momentum_world(&sim.model)
        .fixed_rows::<3>(3)
        .into_owned();
    let want = p0 + g * sim.model.total_mass_kg * sim.time_s;
    assert!((p1 - want).norm() < 1e-6 * want.norm(), "{p1} vs {want}");
}
