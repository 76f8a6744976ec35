//! The adaptive step mode: the implicit joint-loss solve against the mass matrix of the
//! composite-rigid-body algorithm, and the physics of the long steps against the fixed 0.5 ms
//! RK4 path.
use cheetah_jump::robot::RobotDescription;
use cheetah_sim::dynamics::{DofVec, JointVec, MassMatrix, State, Workspace};
use cheetah_sim::model::{Model, PointKind};
use cheetah_sim::playback::{Plan, StockBackflip, STOCK_CONTROL_DT_S};
use cheetah_sim::world::{BoxObstacle, StepMode};
use cheetah_sim::{LegCommand, Simulator, World};
use nalgebra::{UnitQuaternion, Vector3, Vector6};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use std::path::PathBuf;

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
fn the_inlined_root_solve_gives_the_articulated_body_result() {
    let model = Model::new(&RobotDescription::resolve("mini-cheetah").unwrap());
    let mut ws = Workspace::default();
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let g = Vector3::new(0.3, -0.2, -9.81);
    let mut worst = 0.0f64;
    for _ in 0..30 {
        let s = random_state(&mut rng);
        let tau = JointVec::from_fn(|_, _| rng.random_range(-20.0..20.0));
        ws.update_kinematics(&model, &s);
        ws.clear_forces();
        let a = ws.aba(&model, &tau, &g);
        let b = ws.aba_fast_root(&model, &tau, &g);
        let scale = a.base.norm() + a.qdd.norm();
        worst = worst.max(((a.base - b.base).norm() + (a.qdd - b.qdd).norm()) / scale);
    }
    println!("inlined root solve: worst relative difference {worst:.2e}");
    assert!(worst < 1e-12, "{worst}");
}

#[test]
fn stage_kinematics_match_the_direct_ones() {
    // The long steps' stages take the joint angles' cosines and sines from the step's start by
    // the angle sum; against sin_cos of the angles themselves, for increments up to and past the
    // 0.1 rad where the series gives way to sin_cos.
    let model = Model::new(&RobotDescription::resolve("mini-cheetah").unwrap());
    let (mut near, mut direct) = (Workspace::default(), Workspace::default());
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let mut worst = 0.0f64;
    for scale in [1e-9, 1e-4, 0.01, 0.05, 0.0999, 0.3] {
        for _ in 0..20 {
            let s0 = random_state(&mut rng);
            let dq = JointVec::from_fn(|_, _| rng.random_range(-scale..scale));
            let mut s = s0.clone();
            s.q_rad += dq;
            near.update_kinematics(&model, &s0);
            let base = *near.joint_cos_sin();
            near.update_kinematics_near(&model, &s, &base, &dq);
            direct.update_kinematics(&model, &s);
            for i in 1..13 {
                let (a, b) = (near.joint_cos_sin()[i], direct.joint_cos_sin()[i]);
                worst = worst.max((a.0 - b.0).abs()).max((a.1 - b.1).abs());
                worst = worst.max((near.xup[i].e - direct.xup[i].e).norm());
                worst = worst.max((near.rot_world[i] - direct.rot_world[i]).norm());
                worst = worst.max((near.pos_world[i] - direct.pos_world[i]).norm());
                worst = worst.max((near.v[i] - direct.v[i]).norm() / 10.0);
            }
        }
    }
    println!("stage kinematics: worst difference {worst:.2e}");
    assert!(worst < 2e-15, "{worst}");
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

fn robot() -> RobotDescription {
    RobotDescription::resolve("mini-cheetah").unwrap()
}

fn world(step: StepMode) -> World {
    let mut w = World::flat();
    w.step = step;
    w
}

fn stand_command(r: &RobotDescription) -> LegCommand {
    let mut q = [0.0; 12];
    for (i, v) in q.iter_mut().enumerate() {
        *v = r.stand_q_rad[i % 3];
    }
    LegCommand::joint_pd(q, 80.0, 2.0)
}

/// Standing under joint PD (the bench's task) for `t_s` at 1 kHz; the largest joint speed of the
/// last second.
fn stand(step: StepMode, t_s: f64) -> (Simulator, f64) {
    let r = robot();
    let mut sim = Simulator::new(&r, &world(step)).unwrap();
    let cmd = stand_command(&r);
    let n = (t_s * 1000.0).round() as usize;
    let mut max_qd = 0.0f64;
    for i in 0..n {
        sim.set_command(&cmd).unwrap();
        sim.advance(1e-3, |_| {});
        if i + 1000 >= n {
            max_qd = max_qd.max(sim.state.qd_rad_s.amax());
        }
    }
    (sim, max_qd)
}

#[test]
fn long_steps_stand_like_the_fixed_steps_without_chatter() {
    let (fixed, fixed_qd) = stand(StepMode::Fixed, 5.0);
    let (adaptive, adaptive_qd) = stand(StepMode::Adaptive, 5.0);
    let dz = (adaptive.state.pos_world_m - fixed.state.pos_world_m).norm();
    let dq = (adaptive.state.q_rad - fixed.state.q_rad).amax();
    println!(
        "stand 5 s: trunk {dz:.2e} m and joints {dq:.2e} rad from the fixed path; largest joint \
         speed over the last second {adaptive_qd:.2e} (fixed {fixed_qd:.2e}) rad/s; {} long \
         steps, {} fallback pairs",
        adaptive.long_steps, adaptive.fallback_pairs
    );
    // Every 1 ms period but the first few is one long step: the stand is not stiff for them.
    assert!(adaptive.long_steps >= 4990, "{}", adaptive.long_steps);
    assert!(dz < 1e-5 && dq < 1e-4, "{dz} {dq}");
    // Plain RK4 at 1 ms chatters here at 1.8e-2 rad/s (docs/simulator.md); the long steps settle
    // like the fixed 0.5 ms steps.
    assert!(adaptive_qd < 1e-5, "joint speeds chatter: {adaptive_qd}");
}

#[test]
fn adaptive_runs_are_deterministic() {
    let (a, _) = stand(StepMode::Adaptive, 0.3);
    let (b, _) = stand(StepMode::Adaptive, 0.3);
    assert_eq!(a.state, b.state);
    assert_eq!(a.long_steps, b.long_steps);
}

#[test]
fn the_loss_step_keeps_the_momentum_and_only_dissipates() {
    // Free flight without gravity, motors off, joints spinning: the joint losses are internal
    // torques, so the total momentum must stay, and the kinetic energy may only fall.
    let r = robot();
    let mut w = world(StepMode::Adaptive);
    w.gravity_m_s2 = [0.0; 3];
    w.initial.height_m = Some(2.0);
    let mut sim = Simulator::new(&r, &w).unwrap();
    let mut s = sim.state.clone();
    s.twist_body = Vector6::new(0.5, -1.0, 0.3, 0.2, 0.1, -0.1);
    s.qd_rad_s = JointVec::from_fn(|i, _| 3.0 * ((i as f64) * 1.3).sin());
    sim.set_state(s);
    sim.ws.update_kinematics(&sim.model, &sim.state);
    let h0 = sim.ws.momentum_world(&sim.model);
    let (mut ke, _) = sim.ws.energy(&sim.model, &sim.gravity());
    let ke0 = ke;
    let mut worst = 0.0f64;
    for _ in 0..300 {
        sim.advance(1e-3, |_| {});
        sim.ws.update_kinematics(&sim.model, &sim.state);
        let h = sim.ws.momentum_world(&sim.model);
        worst = worst.max((h - h0).norm() / h0.norm());
        let (k, _) = sim.ws.energy(&sim.model, &sim.gravity());
        assert!(
            k <= ke * (1.0 + 1e-9),
            "kinetic energy rose from {ke} to {k} J"
        );
        ke = k;
    }
    println!(
        "loss steps: momentum drift {worst:.2e}, kinetic energy {ke0:.4} -> {ke:.4} J, {} long steps",
        sim.long_steps
    );
    assert_eq!(sim.long_steps, 300);
    assert!(worst < 1e-9, "{worst}");
    assert!(ke < 0.9 * ke0, "the losses must dissipate: {ke0} -> {ke}");
}

/// Upstream's stock backflip through `advance` (2 ms ticks): total rotation about y (unwrapped
/// from the trunk's x axis, rad), apex (m), landing time after the playback start (s), trunk
/// z·z at the end, feet down at the end, trunk-corner events after the start.
fn flip(step: StepMode) -> (f64, f64, Option<f64>, f64, usize, usize, Simulator) {
    let dat =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/cheetah-software/mc_flip.dat");
    let plan = Plan::load(&dat).unwrap();
    let r = robot();
    let mut sim = Simulator::new(&r, &world(step)).unwrap();
    let mut q_entry = [0.0; 12];
    for (i, q) in q_entry.iter_mut().enumerate() {
        *q = r.stand_q_rad[i % 3];
    }
    sim.set_command(&LegCommand::joint_pd(q_entry, 20.0, 2.0))
        .unwrap();
    sim.advance(0.5, |_| {});
    let flip = StockBackflip::new(plan, q_entry);
    let start = flip.playback_start_tick();
    let end = start + (1.5 / STOCK_CONTROL_DT_S) as usize;
    let pitch_of = |sim: &Simulator| {
        let x = sim.state.rot_world_body * Vector3::x();
        x.z.atan2(x.x)
    };
    let (mut pitch, mut last, mut apex) = (0.0, 0.0, 0.0f64);
    let (mut landing, mut airborne, mut trunk_hits) = (None, false, 0);
    for tick in 0..end {
        sim.set_command(&flip.command(tick)).unwrap();
        let mut corners = 0;
        sim.advance(STOCK_CONTROL_DT_S, |e| {
            if matches!(e.point, PointKind::Corner(_)) {
                corners += 1;
            }
        });
        let p = pitch_of(&sim);
        if tick < start {
            last = p;
            continue;
        }
        trunk_hits += corners;
        let mut d = p - last;
        d -= (d / (2.0 * PI)).round() * 2.0 * PI;
        // Rotation about world y is minus the angle of x towards z.
        pitch -= d;
        last = p;
        apex = apex.max(sim.state.pos_world_m.z);
        let feet_down = sim.contacts[..4].iter().any(|c| c.in_contact);
        if !feet_down {
            airborne = true;
        } else if airborne && landing.is_none() {
            landing = Some((tick - start) as f64 * STOCK_CONTROL_DT_S);
        }
    }
    let upright = (sim.state.rot_world_body * Vector3::z()).z;
    let feet = sim.contacts[..4].iter().filter(|c| c.in_contact).count();
    (pitch, apex, landing, upright, feet, trunk_hits, sim)
}

#[test]
fn the_stock_backflip_with_long_steps_matches_the_fixed_steps() {
    let (p_f, apex_f, land_f, _, _, _, _) = flip(StepMode::Fixed);
    let (p_a, apex_a, land_a, upright, feet, trunk_hits, sim) = flip(StepMode::Adaptive);
    println!(
        "flip: rotation {p_a:.4} rad (fixed {p_f:.4}), apex {apex_a:.4} m (fixed {apex_f:.4}), \
         landing {land_a:?} s (fixed {land_f:?}); {} long steps, {} fallback pairs, {} rejected",
        sim.long_steps, sim.fallback_pairs, sim.rejected_long_steps
    );
    let full = -2.0 * PI;
    assert!((p_a - full).abs() < 0.35, "rotated {p_a}");
    assert!(upright > 0.95 && feet == 4 && trunk_hits == 0);
    assert!((p_a - p_f).abs() < 0.05, "{p_a} vs {p_f}");
    assert!((apex_a - apex_f).abs() < 0.01, "{apex_a} vs {apex_f}");
    let (la, lf) = (land_a.unwrap(), land_f.unwrap());
    assert!((la - lf).abs() <= 2.0 * STOCK_CONTROL_DT_S, "{la} vs {lf}");
    // The push-off on the rear feet and the landing are stiffer than a long step allows
    // (docs/simulator.md): the detection must have sent some of them back to fixed steps, and
    // the flight must have been taken in long steps.
    assert!(sim.rejected_long_steps > 0 && sim.fallback_pairs > 0);
    assert!(sim.long_steps > 500, "{}", sim.long_steps);
}

#[test]
fn a_foot_striking_a_box_side_stays_bounded_and_follows_the_fixed_steps() {
    // Standing 2 cm behind a wall, the trunk pushed forward at 0.6 m/s: the front feet strike
    // the wall's side face (normal -x) and the robot bounces off.
    let run = |step: StepMode| {
        let r = robot();
        let mut w = world(step);
        w.boxes.push(BoxObstacle {
            name: "wall".into(),
            min_m: [0.0, -1.0, 0.0],
            max_m: [0.3, 1.0, 0.5],
            friction: None,
        });
        let mut sim = Simulator::new(&r, &w).unwrap();
        let front_x = sim.model.points[0..2]
            .iter()
            .map(|p| sim.ws.point_pos_world(p.body, &p.offset_m).x + p.radius_m)
            .fold(f64::MIN, f64::max);
        let mut s = sim.state.clone();
        s.pos_world_m.x -= front_x + 0.02;
        s.twist_body[3] = 0.6;
        sim.set_state(s);
        let cmd = stand_command(&r);
        let mut worst_speed = 0.0f64;
        let mut box_contact_ms = 0;
        for _ in 0..400 {
            sim.set_command(&cmd).unwrap();
            sim.advance(1e-3, |_| {});
            assert!(sim.state.is_finite());
            worst_speed = worst_speed.max(sim.state.qd_rad_s.amax());
            if sim.contacts[..2]
                .iter()
                .any(|c| c.in_contact && c.force_world_n.x < -1.0)
            {
                box_contact_ms += 1;
            }
        }
        (sim, worst_speed, box_contact_ms)
    };
    let (fixed, fixed_speed, fixed_ms) = run(StepMode::Fixed);
    let (adaptive, speed, ms) = run(StepMode::Adaptive);
    let dx = (adaptive.state.pos_world_m - fixed.state.pos_world_m).norm();
    println!(
        "box side: {ms} ms in contact with the side face (fixed {fixed_ms}), largest joint speed \
         {speed:.3} rad/s (fixed {fixed_speed:.3}), trunk {dx:.2e} m from the fixed path after \
         0.4 s; {} long steps, {} fallback pairs",
        adaptive.long_steps, adaptive.fallback_pairs
    );
    assert!(ms > 5, "the feet must strike the side face");
    assert!(speed < 2.0 * fixed_speed + 1.0, "{speed} vs {fixed_speed}");
    assert!(dx < 2e-3, "{dx}");
}
