//! The root crate's whole-body CoM (`cheetah_jump::robot::com`, written for the controller and the
//! planner from the description's frame conventions) against the simulator's multibody model,
//! which builds its frames independently: at random joint angles and trunk poses they agree.
use cheetah_jump::robot::com::com_body_m;
use cheetah_jump::robot::RobotDescription;
use cheetah_sim::{Simulator, World};
use nalgebra::{UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Random joint angles (within +-2.5 rad) and rates (+-20 rad/s), trunk twist (+-5 per component)
/// and attitude (roll and pitch within 1 rad).
fn random_moving_state(rng: &mut ChaCha8Rng, s: &mut cheetah_sim::State) {
    for i in 0..12 {
        s.q_rad[i] = rng.random_range(-2.5..2.5);
        s.qd_rad_s[i] = rng.random_range(-20.0..20.0);
    }
    for k in 0..6 {
        s.twist_body[k] = rng.random_range(-5.0..5.0);
    }
    s.rot_world_body = UnitQuaternion::from_euler_angles(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-3.0..3.0),
    );
}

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

/// The root crate's composite inertia (the robot as one rigid body with its joints locked) against
/// the simulator's: the base block of its composite-rigid-body mass matrix is the same body's
/// spatial inertia at the trunk origin, [[I_c + m [c]x [c]x^T, m [c]x], [m [c]x^T, m 1]].
#[test]
fn the_root_crates_composite_inertia_equals_the_simulators() {
    use cheetah_jump::robot::com::composite_inertia_body;
    for name in ["mini-cheetah", "mini-cheetah-paper"] {
        let r = RobotDescription::builtin(name).unwrap();
        let mut sim = Simulator::new(&r, &World::flat()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut worst: f64 = 0.0;
        for _ in 0..100 {
            let mut s = sim.state.clone();
            let mut q = [0.0; 12];
            for (i, qi) in q.iter_mut().enumerate() {
                *qi = rng.random_range(-2.5..2.5);
                s.q_rad[i] = *qi;
            }
            sim.set_state(s);
            sim.ws.update_kinematics(&sim.model, &sim.state);
            let h = sim.ws.crba(&sim.model);
            let m = h[(3, 3)];
            // m [c]x is the upper right block.
            let mc = h.fixed_view::<3, 3>(0, 3);
            let c = Vector3::new(mc[(2, 1)], mc[(0, 2)], mc[(1, 0)]) / m;
            let i_origin = h.fixed_view::<3, 3>(0, 0).into_owned();
            let want =
                i_origin - m * (nalgebra::Matrix3::identity() * c.dot(&c) - c * c.transpose());
            let (mass, com, got) = composite_inertia_body(&r, &q);
            worst = worst
                .max((mass - m).abs())
                .max((com - c).norm())
                .max((got - want).norm());
        }
        assert!(worst < 1e-9, "{name}: composite inertia differs by {worst}");
    }
}

/// The root crate's centroidal momentum (`com::leg_mass_sums`: the legs' bodies differentiated
/// along the joint rates, the rotors' spin added) against the simulator's spatial momentum of the
/// whole tree: at random joint angles and rates and a random trunk twist, the angular momentum
/// about the CoM and the CoM's velocity agree.
#[test]
fn the_root_crates_centroidal_momentum_equals_the_simulators() {
    use cheetah_jump::robot::com::{leg_mass_sums, MassSums};
    for name in ["mini-cheetah", "mini-cheetah-paper"] {
        let r = RobotDescription::builtin(name).unwrap();
        let mut sim = Simulator::new(&r, &World::flat()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let (mut worst_l, mut worst_v): (f64, f64) = (0.0, 0.0);
        let mut largest_l: f64 = 0.0;
        for _ in 0..100 {
            let mut s = sim.state.clone();
            random_moving_state(&mut rng, &mut s);
            let mut sums = MassSums::trunk(&r);
            for leg in 0..4 {
                let q = Vector3::new(s.q_rad[leg * 3], s.q_rad[leg * 3 + 1], s.q_rad[leg * 3 + 2]);
                let qd = Vector3::new(
                    s.qd_rad_s[leg * 3],
                    s.qd_rad_s[leg * 3 + 1],
                    s.qd_rad_s[leg * 3 + 2],
                );
                sums.add(&leg_mass_sums(&r, leg, &q, &qd));
            }
            sim.set_state(s.clone());
            sim.ws.update_kinematics(&sim.model, &sim.state);
            let h = sim.ws.momentum_world(&sim.model);
            let com = sim.ws.com_world(&sim.model);
            let lin = Vector3::new(h[3], h[4], h[5]);
            let want_l = Vector3::new(h[0], h[1], h[2]) - com.cross(&lin);
            let want_v = lin / sums.mass_kg;
            let c = sums.about_com();
            let w = Vector3::new(s.twist_body[0], s.twist_body[1], s.twist_body[2]);
            let v = Vector3::new(s.twist_body[3], s.twist_body[4], s.twist_body[5]);
            let got_l = s.rot_world_body * (c.inertia_com_kg_m2 * w + c.ang_momentum_n_m_s);
            let got_v = s.rot_world_body * (v + w.cross(&c.com_body_m) + c.com_vel_body_m_s);
            worst_l = worst_l.max((got_l - want_l).norm());
            worst_v = worst_v.max((got_v - want_v).norm());
            largest_l = largest_l.max(want_l.norm());
        }
        assert!(
            largest_l > 0.5,
            "{name}: the states barely move ({largest_l} N m s)"
        );
        assert!(
            worst_l < 1e-6,
            "{name}: angular momentum differs by {worst_l} N m s"
        );
        assert!(
            worst_v < 1e-6,
            "{name}: CoM velocity differs by {worst_v} m/s"
        );
    }
}

/// The root crate's leg inverse dynamics (`cheetah_jump::robot::com::leg_inverse_dynamics`, by
/// virtual work over the description's bodies, for the controller's feed-forward) against the
/// simulator's: at random trunk twists and accelerations and random joint angles, rates and
/// accelerations, the joint torques each leg needs with no force on its foot are the leg rows of
/// `H [a_base; qdd] + C` (composite-rigid-body mass matrix and recursive Newton-Euler bias,
/// gravity included).
#[test]
fn the_root_crates_leg_inverse_dynamics_equals_the_simulators() {
    use cheetah_jump::robot::com::{leg_inverse_dynamics, LegMotion};
    use nalgebra::SVector;
    for name in ["mini-cheetah", "mini-cheetah-paper"] {
        let r = RobotDescription::builtin(name).unwrap();
        let mut sim = Simulator::new(&r, &World::flat()).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let (mut worst, mut largest): (f64, f64) = (0.0, 0.0);
        for _ in 0..100 {
            let mut s = sim.state.clone();
            random_moving_state(&mut rng, &mut s);
            let mut u_dot = SVector::<f64, 18>::zeros();
            for (k, a) in u_dot.iter_mut().enumerate() {
                *a = if k < 6 {
                    rng.random_range(-50.0..50.0)
                } else {
                    rng.random_range(-300.0..300.0)
                };
            }
            sim.set_state(s.clone());
            sim.ws.update_kinematics(&sim.model, &sim.state);
            sim.ws.clear_forces();
            let h = sim.ws.crba(&sim.model);
            let c = sim.ws.rnea_bias(
                &sim.model,
                &Vector3::new(0.0, 0.0, -cheetah_jump::robot::GRAVITY_M_S2),
            );
            let want = h * u_dot + c;
            // The base's generalised acceleration is the rate of the body-frame twist: the origin's
            // acceleration in the world is R (v_dot + w x v).
            let rot = *s.rot_world_body.to_rotation_matrix().matrix();
            let w = Vector3::new(s.twist_body[0], s.twist_body[1], s.twist_body[2]);
            let v = Vector3::new(s.twist_body[3], s.twist_body[4], s.twist_body[5]);
            let w_dot = Vector3::new(u_dot[0], u_dot[1], u_dot[2]);
            let v_dot = Vector3::new(u_dot[3], u_dot[4], u_dot[5]);
            for leg in 0..4 {
                let at = |x: &dyn Fn(usize) -> f64| {
                    Vector3::new(x(leg * 3), x(leg * 3 + 1), x(leg * 3 + 2))
                };
                let m = LegMotion {
                    rot_world_body: rot,
                    omega_body_rad_s: w,
                    omega_dot_body_rad_s2: w_dot,
                    origin_accel_world_m_s2: rot * (v_dot + w.cross(&v)),
                    q_rad: at(&|i| s.q_rad[i]),
                    qd_rad_s: at(&|i| s.qd_rad_s[i]),
                    qdd_rad_s2: at(&|i| u_dot[6 + i]),
                };
                let got = leg_inverse_dynamics(&r, leg, &m);
                for j in 0..3 {
                    let tw = want[6 + leg * 3 + j];
                    worst = worst.max((got[j] - tw).abs());
                    largest = largest.max(tw.abs());
                }
            }
        }
        assert!(
            largest > 5.0,
            "{name}: the motions barely load the legs ({largest} N m)"
        );
        assert!(
            worst < 1e-4 * largest,
            "{name}: leg torques differ by {worst} N m (largest {largest})"
        );
    }
}
