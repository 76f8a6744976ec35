//! Physics of the simulator with the ground: a dropped robot on the analytic parabola until the
//! first contact, standing under joint PD at the height that the statics predict, and friction
//! that holds below the cone angle atan(mu) and lets the robot slide above it.
use cheetah_jump::robot::{side_sign, RobotDescription};
use cheetah_sim::world::Posture;
use cheetah_sim::{LegCommand, Simulator, World};
use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

fn robot() -> RobotDescription {
    RobotDescription::resolve("mini-cheetah").unwrap()
}

fn stand_command(r: &RobotDescription, kp: f64, kd: f64) -> LegCommand {
    let mut q = [0.0; 12];
    for (i, v) in q.iter_mut().enumerate() {
        *v = r.stand_q_rad[i % 3];
    }
    LegCommand::joint_pd(q, kp, kd)
}

#[test]
fn dropped_robot_follows_the_parabola_until_contact() {
    let r = robot();
    let mut w = World::flat();
    w.initial.posture = Posture::Standing;
    w.initial.height_m = Some(0.6);
    let mut sim = Simulator::new(&r, &w).unwrap();
    let mut s = sim.state.clone();
    let v0 = Vector3::new(0.4, -0.2, 1.5);
    s.twist_body[3] = v0.x;
    s.twist_body[4] = v0.y;
    s.twist_body[5] = v0.z;
    sim.set_state(s);
    sim.ws.update_kinematics(&sim.model, &sim.state);
    let c0 = sim.ws.com_world(&sim.model);
    let low0 = sim
        .model
        .points
        .iter()
        .map(|p| sim.ws.point_world(p.body, &p.offset_m).0.z)
        .fold(f64::INFINITY, f64::min);
    let g = sim.gravity();
    // First time the lowest point reaches z = 0: low0 + v0z t + gz t^2 / 2 = 0.
    let t_contact = (-v0.z - (v0.z * v0.z - 2.0 * g.z * low0).sqrt()) / g.z;
    assert!(t_contact > 0.3, "{t_contact}");
    let dt = sim.world.physics_dt_s;
    let mut first_contact = None;
    let mut worst = 0.0f64;
    while sim.time_s < t_contact + 0.05 {
        sim.step();
        if sim.contacts.iter().any(|c| c.in_contact) {
            first_contact.get_or_insert(sim.time_s - dt);
        }
        if sim.time_s <= t_contact {
            sim.ws.update_kinematics(&sim.model, &sim.state);
            let t = sim.time_s;
            let want = c0 + v0 * t + g * (0.5 * t * t);
            worst = worst.max((sim.ws.com_world(&sim.model) - want).norm());
        }
    }
    println!("drop: worst parabola error {worst:.2e} m");
    assert!(
        worst < 1e-9,
        "centre of mass off the parabola by {worst:e} m"
    );
    let tc = first_contact.expect("the robot must reach the ground");
    assert!(
        (tc - t_contact).abs() <= 2.0 * dt,
        "first contact at {tc} s, parabola says {t_contact} s"
    );
}

/// Test-side forward kinematics of a left front leg in the hip frame, written with active
/// rotation matrices (independently of the simulator's spatial algebra): the positions of the
/// foot and of every mass the hip and knee carry, as (mass, position).
fn leg_points(r: &RobotDescription, q: &Vector3<f64>) -> (Vector3<f64>, Vec<(f64, Vector3<f64>)>) {
    let s = side_sign(1);
    let rx = |a: f64| Matrix3::new(1.0, 0.0, 0.0, 0.0, a.cos(), -a.sin(), 0.0, a.sin(), a.cos());
    let ry = |a: f64| Matrix3::new(a.cos(), 0.0, a.sin(), 0.0, 1.0, 0.0, -a.sin(), 0.0, a.cos());
    let rz_pi = Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, 1.0));
    let g = &r.legs;
    let r_abad = rx(q[0]);
    let o_thigh = r_abad * Vector3::new(0.0, s * g.abad_link_m, 0.0);
    let r_thigh = r_abad * rz_pi * ry(q[1]);
    let o_shank = o_thigh + r_thigh * Vector3::new(0.0, 0.0, -g.hip_link_m);
    let r_shank = r_thigh * ry(q[2]);
    let foot = o_shank + r_shank * Vector3::new(0.0, -s * g.knee_offset_y_m, -g.knee_link_m);
    let v = |a: [f64; 3]| Vector3::new(a[0], s * a[1], a[2]);
    let masses = vec![
        (r.abad_link.mass_kg, r_abad * v(r.abad_link.com_link_m)),
        (r.rotors.mass_kg, r_abad * v(g.hip_rotor_abad_m)),
        (
            r.hip_link.mass_kg,
            o_thigh + r_thigh * v(r.hip_link.com_link_m),
        ),
        (
            r.rotors.mass_kg,
            o_thigh + r_thigh * v(g.knee_rotor_thigh_m),
        ),
        (
            r.knee_link.mass_kg,
            o_shank + r_shank * v(r.knee_link.com_link_m),
        ),
    ];
    (foot, masses)
}

/// Height of the trunk origin that the statics predict for a robot standing on four identical
/// legs under joint PD (gain `kp`) about `stand_q_rad`, each foot carrying a quarter of the weight,
/// feet held laterally by the tangential contact spring where they touched down, pressed into
/// the ground by weight / stiffness.
fn predicted_stand_height(r: &RobotDescription, w: &World, kp: f64) -> (f64, f64) {
    let q_des = Vector3::from(r.stand_q_rad);
    let fz = r.multibody_mass_kg() * 9.81 / 4.0;
    let kt = w.contact.tangential_stiffness_n_per_m;
    let y_anchor = leg_points(r, &q_des).0.y;
    let residual = |x: &Vector4<f64>| -> Vector4<f64> {
        let q = Vector3::new(x[0], x[1], x[2]);
        let force = Vector3::new(0.0, x[3], fz);
        let h = 1e-7;
        let mut tau = kp * (q_des - q);
        for j in 0..3 {
            let (mut qp, mut qm) = (q, q);
            qp[j] += h;
            qm[j] -= h;
            let (fp, mp) = leg_points(r, &qp);
            let (fm, mm) = leg_points(r, &qm);
            tau[j] += ((fp - fm) / (2.0 * h)).dot(&force);
            for ((m, a), (_, b)) in mp.iter().zip(mm.iter()) {
                tau[j] += ((a - b) / (2.0 * h)).dot(&Vector3::new(0.0, 0.0, -9.81 * m));
            }
        }
        let foot = leg_points(r, &q).0;
        Vector4::new(tau[0], tau[1], tau[2], foot.y - (y_anchor - x[3] / kt))
    };
    let mut x = Vector4::new(q_des[0], q_des[1], q_des[2], 0.0);
    for _ in 0..30 {
        let f0 = residual(&x);
        let mut jac = Matrix4::zeros();
        for k in 0..4 {
            let mut xp = x;
            let step = if k == 3 { 1e-4 } else { 1e-7 };
            xp[k] += step;
            jac.set_column(k, &((residual(&xp) - f0) / step));
        }
        x -= jac
            .lu()
            .solve(&f0)
            .expect("statics Jacobian must be regular");
    }
    let res = residual(&x).norm();
    assert!(res < 1e-6, "statics residual {res:e}");
    let foot = leg_points(r, &Vector3::new(x[0], x[1], x[2])).0;
    let depth = fz / w.contact.normal_stiffness_n_per_m;
    let pivot_z = r.legs.abad_pivot_body_m[2];
    let rigid = -leg_points(r, &q_des).0.z - pivot_z;
    (-depth - pivot_z - foot.z + r.legs.foot_radius_m, rigid)
}

#[test]
fn standing_under_joint_pd_holds_the_static_height() {
    let r = robot();
    let w = World::flat();
    let kp = 80.0;
    let mut sim = Simulator::new(&r, &w).unwrap();
    sim.set_command(&stand_command(&r, kp, 2.0)).unwrap();
    let (h_pred, h_rigid) = predicted_stand_height(&r, &w, kp);
    // The deflection must be large enough for the check to mean something.
    assert!(h_rigid - h_pred > 3e-3, "{h_rigid} {h_pred}");
    sim.advance(1.0, |_| {});
    let mut worst = 0.0f64;
    let n = (5.0 / w.physics_dt_s).round() as usize;
    for _ in 0..n {
        sim.step();
        worst = worst.max((sim.state.pos_world_m.z - h_pred).abs());
    }
    assert_eq!(sim.collision_count, 0, "knees or trunk touched the ground");
    println!(
        "stand: predicted {h_pred:.5} m (rigid legs {h_rigid:.5} m), worst error {worst:.2e} m"
    );
    assert!(
        worst < 2e-3,
        "trunk height off the statics ({h_pred:.5} m, rigid legs {h_rigid:.5} m) by up to {worst:.5} m, now {:.5} m",
        sim.state.pos_world_m.z
    );
}

/// Stands the robot on ground of friction `mu`, then tilts gravity by `tilt_rad` about y and
/// returns the largest horizontal foot displacement and the trunk's displacement after `t_s`.
fn tilt_run(mu: f64, tilt_rad: f64, t_s: f64) -> (f64, f64) {
    let r = robot();
    let mut w = World::flat();
    w.ground_friction = mu;
    let mut sim = Simulator::new(&r, &w).unwrap();
    sim.set_command(&stand_command(&r, 80.0, 2.0)).unwrap();
    sim.advance(1.0, |_| {});
    let feet = |sim: &mut Simulator| -> [Vector3<f64>; 4] {
        sim.ws.update_kinematics(&sim.model, &sim.state);
        std::array::from_fn(|leg| {
            let p = sim.model.points[leg];
            sim.ws.point_world(p.body, &p.offset_m).0
        })
    };
    sim.set_gravity(9.81 * Vector3::new(tilt_rad.sin(), 0.0, -tilt_rad.cos()));
    // Let the legs take the new load before measuring foot slip.
    sim.advance(0.3, |_| {});
    let f0 = feet(&mut sim);
    let x0 = sim.state.pos_world_m;
    sim.advance(t_s, |_| {});
    let f1 = feet(&mut sim);
    let slip = (0..4)
        .map(|l| (f1[l] - f0[l]).xy().norm())
        .fold(0.0, f64::max);
    assert_eq!(sim.collision_count, 0, "the robot fell over");
    (slip, (sim.state.pos_world_m - x0).xy().norm())
}

#[test]
fn friction_holds_below_the_cone_and_slides_above() {
    let mu: f64 = 0.3;
    let cone = mu.atan();
    let (slip, travel) = tilt_run(mu, 0.8 * cone, 2.0);
    println!("tilt 0.8 atan(mu): foot slip {slip:.2e} m, trunk travel {travel:.2e} m");
    assert!(slip < 1e-3, "feet slipped {slip} m at 0.8 atan(mu)");
    let (slip, travel) = tilt_run(mu, 1.2 * cone, 2.0);
    println!("tilt 1.2 atan(mu): foot slip {slip:.3} m, trunk travel {travel:.3} m");
    // Sliding at a = g (sin - mu cos) would cover about 1.2 m in 2 s.
    assert!(
        slip > 0.3 && travel > 0.3,
        "slip {slip} m, travel {travel} m at 1.2 atan(mu)"
    );
}

/// The broad phase skips a box when the trunk origin is farther from it than the model's reach:
/// no contact point may ever be farther than that, at any joint angles (a sharp bound: the
/// legs stretched reach at least 90 % of it).
#[test]
fn contact_points_stay_within_the_reach_of_the_broad_phase() {
    use cheetah_sim::dynamics::JointVec;
    use rand::{RngExt, SeedableRng};
    let r = robot();
    let mut sim = Simulator::new(&r, &World::flat()).unwrap();
    let reach = sim.model.reach_m;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut farthest: f64 = 0.0;
    for trial in 0..2000 {
        let mut s = sim.state.clone();
        s.q_rad = if trial == 0 {
            JointVec::zeros()
        } else {
            JointVec::from_fn(|_, _| rng.random_range(-3.2..3.2))
        };
        sim.set_state(s);
        let o = sim.ws.pos_world[0];
        for p in sim.model.points.iter() {
            let d = (sim.ws.point_world(p.body, &p.offset_m).0 - o).norm() + p.radius_m;
            assert!(d <= reach, "{d} > reach {reach}");
            farthest = farthest.max(d);
        }
    }
    assert!(
        farthest > 0.9 * reach,
        "reach {reach} is loose: farthest {farthest}"
    );
}
