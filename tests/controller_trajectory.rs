//! The planner's trajectory file as the controller plays it (`Playable for Trajectory`): time
//! interpolation of joints and attitude, planned contacts, the landing posture, the motion a
//! request must name, a save/load round trip into a running controller, and refusal of a plan
//! outside the joint limits.
mod controller_common;
use cheetah_jump::controller::{
    Controller, ControllerConfig, Playable, PlaybackSample, RequestMotion, StateId,
};
use cheetah_jump::planner::model::Phase;
use cheetah_jump::planner::task::{MotionKind, Task};
use cheetah_jump::trajectory::{
    Frame, PhaseTimes, Trajectory, TRAJECTORY_FORMAT, TRAJECTORY_VERSION,
};
use controller_common::*;
use nalgebra::{UnitQuaternion, Vector3};

const DT: f64 = 0.01;

/// Frames k = 0..n: the body pitches back linearly to -pi over the file, joints move linearly
/// from the crouch to the stand posture, contact until the middle.
fn synthetic(motion: MotionKind, n: usize) -> Trajectory {
    let crouch = [0.0, -1.2, 2.3];
    let stand = [0.0, -0.8, 1.6];
    let frames = (0..=n)
        .map(|k| {
            let s = k as f64 / n as f64;
            let q = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::PI * s);
            let qv = q.into_inner();
            Frame {
                t_s: k as f64 * DT,
                phase: if 2 * k < n {
                    Phase::FourFeet
                } else {
                    Phase::Flight
                },
                com_pos_world_m: [0.0, 0.0, 0.2],
                com_vel_world_m_s: [0.0; 3],
                quat_wxyz: [qv.w, qv.i, qv.j, qv.k],
                rotation_rad: -std::f64::consts::PI * s,
                // The pitch rate that turns it by -pi over the file (the loader checks it).
                omega_body_rad_s: [0.0, -std::f64::consts::PI / (n as f64 * DT), 0.0],
                q_rad: std::array::from_fn(|i| crouch[i % 3] + s * (stand[i % 3] - crouch[i % 3])),
                qd_rad_s: std::array::from_fn(|i| (stand[i % 3] - crouch[i % 3]) / (n as f64 * DT)),
                tau_n_m: std::array::from_fn(|i| i as f64 * s),
                grf_world_n: [[0.0; 3]; 4],
                contact: [2 * k < n; 4],
            }
        })
        .collect();
    Trajectory {
        format: TRAJECTORY_FORMAT.into(),
        version: TRAJECTORY_VERSION,
        robot: "mini-cheetah".into(),
        task: Task::new(motion).resolve(0.4).unwrap(),
        dt_s: DT,
        rotation_axis_world: [0.0, -1.0, 0.0],
        phase_times: PhaseTimes {
            four_feet_end_s: 0.5 * n as f64 * DT,
            takeoff_s: 0.5 * n as f64 * DT,
            touchdown_s: n as f64 * DT,
            end_s: n as f64 * DT,
        },
        design: vec![],
        design_names: vec![],
        energy_j: 1.0,
        landing_com_world_m: [0.0, 0.0, 0.2],
        landing_rotation_rad: -std::f64::consts::PI,
        aim: None,
        held_feet_inertia_kg_m2: None,
        frames,
    }
}

#[test]
fn samples_interpolate_joints_and_attitude() {
    let t = synthetic(MotionKind::BackFlip, 10);
    t.validate("synthetic").unwrap();
    assert!((t.duration_s() - 0.1).abs() < 1e-12);
    assert_eq!(t.motion(), Some(RequestMotion::BackFlip));
    assert_eq!(
        synthetic(MotionKind::FrontFlip, 10).motion(),
        None,
        "no request code for a front flip"
    );
    assert_eq!(
        synthetic(MotionKind::RearJump, 10).motion(),
        Some(RequestMotion::FrontJump)
    );
    assert_eq!(t.landing_q_rad(), t.frames[10].q_rad);
    let mut s = PlaybackSample::default();
    // A quarter into frame 3 -> 4.
    t.sample(0.0325, &mut s);
    for i in 0..12 {
        let a = t.frames[3].q_rad[i];
        let b = t.frames[4].q_rad[i];
        assert!((s.joints.q_rad[i] - (a + 0.25 * (b - a))).abs() < 1e-12);
        let ta = t.frames[3].tau_n_m[i];
        let tb = t.frames[4].tau_n_m[i];
        assert!((s.joints.tau_n_m[i] - (ta + 0.25 * (tb - ta))).abs() < 1e-12);
    }
    // Attitude: between the frames' pitches (-0.3 pi and -0.4 pi), nearer the first.
    let x = s.rot_world_body * Vector3::x();
    let pitch = (-x.z).atan2(x.x);
    let p3 = -0.3 * std::f64::consts::PI;
    let p4 = -0.4 * std::f64::consts::PI;
    assert!(pitch < p3 && pitch > p4, "{pitch}");
    assert!((pitch - (p3 + 0.25 * (p4 - p3))).abs() < 1e-3);
    assert_eq!(s.contact, [true; 4]);
    t.sample(0.07, &mut s);
    assert_eq!(s.contact, [false; 4]);
    // Outside the file: clamped to the ends.
    t.sample(-1.0, &mut s);
    assert_eq!(s.joints.q_rad, t.frames[0].q_rad);
    t.sample(9.0, &mut s);
    assert_eq!(s.joints.q_rad, t.frames[10].q_rad);
}

/// A saved trajectory loads into a controller and plays; the rig's attitude stays upright while
/// the plan turns by -pi, so the envelope check trips once the plan is more than
/// `attitude_tol_rad` away, plus the plan's aim when it has one (an aimed plan turns further than
/// the robot is expected to, by its aim, either sign).
#[test]
fn a_saved_trajectory_plays_in_the_controller() {
    use cheetah_jump::planner::model::Aim;
    let dir = std::env::temp_dir().join(format!("ctrl-traj-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("flip.traj.json");
    let robot = robot();
    let tol = ControllerConfig::default().attitude_tol_rad;
    for aim_rad in [None, Some(0.3), Some(-0.3)] {
        let mut plan = synthetic(MotionKind::BackFlip, 50);
        plan.aim = aim_rad.map(|rotation_rad| Aim {
            travel_m: 0.0,
            rotation_rad,
        });
        plan.save(&path).unwrap();
        let t = Trajectory::load(&path).unwrap();
        assert_eq!(t.aim, plan.aim);
        let mut rig = Rig::new(ControllerConfig::default(), None::<Trajectory>);
        rig.ctrl = Controller::new(
            &robot,
            ControllerConfig::default(),
            Some(Box::new(t.clone())),
        )
        .unwrap();
        rig.run_until(StateId::Stand, 5.0);
        assert!(
            rig.request(1, RequestMotion::BackFlip)
                .reply
                .unwrap()
                .accepted
        );
        rig.run_until(StateId::Jump, 3.0);
        assert!((rig.out.command.q_des_rad[1] - t.frames[0].q_rad[1]).abs() < 1e-9);
        let t0 = rig.input.t_s;
        while rig.state() == StateId::Jump {
            rig.tick();
        }
        let t_trip = rig.input.t_s - t0;
        assert_eq!(rig.state(), StateId::Fault);
        // The plan's pitch reaches -limit at t = limit / pi * 0.5 s.
        let limit = tol + aim_rad.map_or(0.0, f64::abs);
        let expect = limit / std::f64::consts::PI * 0.5;
        assert!(
            (t_trip - expect).abs() < 0.01,
            "aim {aim_rad:?}: tripped at {t_trip} s, expected {expect} s"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The aim's turn takes the task's target attitude (the judge's) to the plan's landing attitude:
/// turned back by it, an aimed plan lands where the judge expects the robot.
#[test]
fn the_aim_turn_is_the_plans_landing_attitude_past_the_target() {
    use cheetah_jump::planner::model::Aim;
    let mut t = synthetic(MotionKind::BackFlip, 10);
    assert_eq!(t.aim_turn(), nalgebra::Rotation3::identity());
    let axis = nalgebra::Unit::new_normalize(Vector3::from(t.rotation_axis_world));
    for aim_rad in [0.3, -0.45] {
        t.aim = Some(Aim {
            travel_m: 0.02,
            rotation_rad: aim_rad,
        });
        let landing = nalgebra::Rotation3::from_axis_angle(&axis, t.landing_rotation_rad);
        let target = cheetah_jump::judge::target_turn(&t);
        assert!((t.aim_turn() * target).angle_to(&landing) < 1e-12);
        assert!((t.aim_turn().angle() - aim_rad.abs()).abs() < 1e-12);
        assert!(target.angle_to(&landing) > 0.29);
    }
}

/// An aim that is not a number is refused by the file's check, which names the field (the
/// envelope above widens by it).
#[test]
fn a_trajectory_with_a_non_finite_aim_is_refused() {
    use cheetah_jump::planner::model::Aim;
    for aim in [
        Aim {
            travel_m: 0.0,
            rotation_rad: f64::NAN,
        },
        Aim {
            travel_m: f64::INFINITY,
            rotation_rad: 0.1,
        },
    ] {
        let mut t = synthetic(MotionKind::BackFlip, 10);
        assert!(t.validate("flip.traj.json").is_ok());
        t.aim = Some(aim);
        let e = t.validate("flip.traj.json").expect_err("refused");
        assert!(e.to_string().contains("aim"), "{e}");
        assert!(e.to_string().contains("flip.traj.json"), "{e}");
    }
}

#[test]
fn a_trajectory_outside_the_joint_limits_is_refused() {
    let mut t = synthetic(MotionKind::BackFlip, 10);
    t.frames[7].q_rad[2] = 3.3;
    let e = Controller::new(&robot(), ControllerConfig::default(), Some(Box::new(t)))
        .err()
        .expect("refused");
    assert!(e.to_string().contains("joint 2"), "{e}");
}

/// The feed-forward compensation of the planner's trajectory adds the joint losses at the planned
/// rate (the same plan compensated on a robot without losses differs by exactly them) and leaves
/// flight frames as planned.
#[test]
fn compensation_adds_the_losses_on_stance_joints_and_leaves_flight_alone() {
    use cheetah_jump::controller::compensation::{compensate_feed_forward, joint_loss_n_m};
    let robot = cheetah_jump::robot::RobotDescription::builtin("mini-cheetah").unwrap();
    let mut lossless = robot.clone();
    lossless.motor.joint_damping_n_m_s = 0.0;
    lossless.motor.joint_dry_friction_n_m = 0.0;
    let qdd = [3.0, -20.0, 40.0];
    let mut t = synthetic(MotionKind::FrontJump, 20);
    for f in &mut t.frames {
        f.qd_rad_s = std::array::from_fn(|i| qdd[i % 3] * f.t_s - 0.1);
    }
    let before = t.clone();
    let mut without = t.clone();
    let rms = compensate_feed_forward(&mut t, &robot);
    assert!(rms > 0.0 && rms.is_finite());
    compensate_feed_forward(&mut without, &lossless);
    assert!(robot.motor.joint_damping_n_m_s > 0.0 && robot.motor.joint_dry_friction_n_m > 0.0);
    for ((a, b), c) in before.frames.iter().zip(&t.frames).zip(&without.frames) {
        for i in 0..12 {
            if !a.contact[i / 3] {
                assert_eq!(
                    b.tau_n_m[i], a.tau_n_m[i],
                    "flight frame at {} s changed",
                    a.t_s
                );
                continue;
            }
            let loss = joint_loss_n_m(&robot, a.qd_rad_s[i]);
            let du = b.tau_n_m[i] - c.tau_n_m[i];
            assert!(
                (du - loss).abs() < 1e-9,
                "joint {i} at {} s: {du} vs {loss}",
                a.t_s
            );
        }
    }
}

/// The legs' dynamics in the compensation against the analytic leg Jacobian: with all of a leg's
/// mass in one point at the foot, still joints and no losses, the added stance torque is
/// `J^T m (R^T (g e_z + a) + omega x (omega x p))` (the planner's `J`, an independent formula); in
/// free fall without rotation it is zero. (The joints' own motion is checked against the
/// simulator's inverse dynamics in `sim/tests/whole_body_com.rs`.)
#[test]
fn the_legs_dynamics_compensation_is_j_transpose_of_the_effective_weight() {
    use cheetah_jump::controller::compensation::compensate_feed_forward;
    use cheetah_jump::robot::{LegKinematics, RobotDescription};
    let mut robot = RobotDescription::builtin("mini-cheetah").unwrap();
    robot.motor.joint_damping_n_m_s = 0.0;
    robot.motor.joint_dry_friction_n_m = 0.0;
    let kin = LegKinematics::new(&robot);
    let tilt = UnitQuaternion::from_euler_angles(0.1, -0.3, 0.2);
    let accel = Vector3::new(2.0, -1.0, 4.0);
    let omega = Vector3::new(0.5, -3.0, 1.0);
    let build = |accel: Vector3<f64>, omega: Vector3<f64>| {
        let mut t = synthetic(MotionKind::FrontJump, 20);
        for f in &mut t.frames {
            f.quat_wxyz = [tilt.w, tilt.i, tilt.j, tilt.k];
            f.com_vel_world_m_s = (accel * f.t_s).into();
            f.omega_body_rad_s = omega.into();
            f.contact = [true; 4];
            f.qd_rad_s = [0.0; 12];
        }
        // Still joints: every frame at the first frame's angles.
        let q0 = t.frames[0].q_rad;
        for f in &mut t.frames {
            f.q_rad = q0;
        }
        t
    };
    // One point mass at the foot: the shank's CoM moved there, everything else massless.
    let m = 1.3;
    robot.abad_link.mass_kg = 0.0;
    robot.hip_link.mass_kg = 0.0;
    robot.rotors.mass_kg = 0.0;
    robot.knee_link.mass_kg = m;
    robot.knee_link.com_link_m = [0.0, -robot.legs.knee_offset_y_m, -robot.legs.knee_link_m];
    robot.abad_link.inertia_com_kg_m2 = [[0.0; 3]; 3];
    robot.hip_link.inertia_com_kg_m2 = [[0.0; 3]; 3];
    robot.knee_link.inertia_com_kg_m2 = [[0.0; 3]; 3];
    robot.rotors.inertia_diag_kg_m2 = [0.0; 3];
    let before = build(accel, omega);
    let mut t = before.clone();
    let rms = compensate_feed_forward(&mut t, &robot);
    assert!(rms > 0.1, "{rms}");
    let rot = tilt.to_rotation_matrix();
    let field_world = Vector3::new(0.0, 0.0, 9.81) + accel;
    for (a, b) in before.frames.iter().zip(&t.frames) {
        for leg in 0..4 {
            let q = Vector3::new(a.q_rad[leg * 3], a.q_rad[leg * 3 + 1], a.q_rad[leg * 3 + 2]);
            let p = Vector3::from(robot.abad_pivot_body_m(leg)) + kin.foot_pos_hip(leg, &q);
            let e = rot.inverse() * field_world + omega.cross(&omega.cross(&p));
            let want = kin.foot_jacobian_hip(leg, &q).transpose() * (e * m);
            for j in 0..3 {
                let got = b.tau_n_m[leg * 3 + j] - a.tau_n_m[leg * 3 + j];
                assert!(
                    (got - want[j]).abs() < 1e-6,
                    "leg {leg} joint {j} at {} s: {got} vs {}",
                    a.t_s,
                    want[j]
                );
            }
        }
    }
    // Free fall, no rotation: the links need no torque to follow the trunk.
    let robot = RobotDescription::builtin("mini-cheetah").unwrap();
    let mut lossless = robot.clone();
    lossless.motor.joint_damping_n_m_s = 0.0;
    lossless.motor.joint_dry_friction_n_m = 0.0;
    let before = build(Vector3::new(0.0, 0.0, -9.81), Vector3::zeros());
    let mut t = before.clone();
    let rms = compensate_feed_forward(&mut t, &lossless);
    assert!(rms < 1e-6, "{rms}");
}

#[test]
fn a_file_whose_content_contradicts_itself_is_refused_naming_the_field() {
    let dir = std::env::temp_dir().join(format!("traj-contradict-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = synthetic(MotionKind::BackFlip, 10);
    good.validate("synthetic").unwrap();
    type Edit = fn(&mut Trajectory);
    let cases: [(&str, Edit); 11] = [
        ("phase_times", |t| t.phase_times.touchdown_s = 0.01),
        ("phase_times.end_s", |t| t.phase_times.end_s = 100.0),
        ("energy_j", |t| t.energy_j = -5.0),
        ("design", |t| t.design = vec![0.1, 0.2]),
        ("frames[4].quat_wxyz", |t| t.frames[4].quat_wxyz = [0.0; 4]),
        ("frames[4].quat_wxyz", |t| {
            t.frames[4].quat_wxyz = [1.0, 0.5, 0.0, 0.0]
        }),
        ("frames[5].q_rad[4]", |t| t.frames[5].q_rad[4] += 2.0),
        ("frames[5].rotation_rad", |t| {
            t.frames[5].rotation_rad += 2.0
        }),
        ("rotation_axis_world", |t| t.rotation_axis_world = [0.0; 3]),
        ("held_feet_inertia_kg_m2", |t| {
            t.held_feet_inertia_kg_m2 = Some([0.2, -1.0])
        }),
        ("held_feet_inertia_kg_m2", |t| {
            t.held_feet_inertia_kg_m2 = Some([0.0, 0.2])
        }),
    ];
    for (field, edit) in cases {
        let mut t = good.clone();
        edit(&mut t);
        // Through the file, as the node and `verify` read it.
        let path = dir.join("t.json");
        std::fs::write(&path, serde_json::to_string(&t).unwrap()).unwrap();
        let e = Trajectory::load(&path).unwrap_err().to_string();
        assert!(e.contains(&format!("field `{field}`")), "{field}: {e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A plan with held stance feet hands the stance feedback the inertia its model turns the trunk
/// against in the phase played (about the pitch axis for a back flip), and none in flight or for a
/// rigid body's plan.
#[test]
fn a_held_feet_plan_names_its_stance_inertia_per_phase() {
    let mut t = synthetic(MotionKind::BackFlip, 10);
    let mut out = PlaybackSample::default();
    t.sample(0.01, &mut out);
    assert_eq!(out.body.unwrap().held_inertia_axis, None);
    t.held_feet_inertia_kg_m2 = Some([0.2, 0.22]);
    t.validate("synthetic").unwrap();
    t.sample(0.01, &mut out);
    assert_eq!(out.body.unwrap().held_inertia_axis, Some((1, 0.2)));
    t.sample(0.08, &mut out);
    assert_eq!(out.body.unwrap().held_inertia_axis, None);
}

/// While the stance feedback pushes through a stance leg, the leg's joint PD is
/// `jump_stance_gains`, a front or back flip's `flip_stance_gains`; in the planned flight every
/// leg keeps `jump_gains`, and a sideways plan keeps them in stance too. (Every plan of the test
/// starts on all four feet; the flip lifts its first pair before the rest.)
#[test]
fn stance_legs_under_the_feedback_take_the_stance_gains() {
    use cheetah_jump::controller::{Gains, WireState};
    use cheetah_jump::planner::{constraints::planner_de_settings, plan};
    let cfg = ControllerConfig {
        jump_gains: Gains::uniform(10.0, 1.0),
        jump_stance_gains: Gains::uniform(7.0, 0.3),
        flip_stance_gains: Gains::uniform(9.0, 0.6),
        ..ControllerConfig::default()
    };
    let planned = |task: &Task| {
        let p = plan::plan(&robot(), task, &planner_de_settings(1)).unwrap();
        assert!(p.result.feasible(), "{:?}", task.motion);
        p.problem
            .trajectory(&p.result.best_x, p.result.best_eval.energy_j)
            .unwrap()
    };
    let mut left = Task::new(MotionKind::LeftJump);
    left.dy_m = Some(0.2);
    let sideways = planned(&left);
    let flip = planned(&Task::new(MotionKind::FrontFlip));
    for (traj, stance_gains) in [
        (front_jump().clone(), (7.0, 0.3)),
        (sideways, (10.0, 1.0)),
        (flip, (9.0, 0.6)),
    ] {
        assert!(traj.frames[0].contact.iter().all(|&c| c));
        let mut rig = Rig::new(cfg.clone(), Some(traj.clone()));
        rig.run_until(StateId::Stand, 5.0);
        rig.request(1, RequestMotion::Loaded);
        rig.run_until(StateId::Jump, 3.0);
        let entered_s = rig.input.t_s;
        // Whether `leg` stands in the plan at `t_s` after the jump's start.
        let stands = |leg: usize, t_s: f64| {
            let mut s = PlaybackSample::default();
            traj.sample(t_s, &mut s);
            s.contact[leg]
        };
        let (mut stance, mut flight) = (0, 0);
        while rig.state() == StateId::Jump {
            let cmd = rig.out.command;
            let t = rig.input.t_s - entered_s;
            for leg in 0..4 {
                let want = match rig.out.status.wire_state {
                    WireState::Flight => {
                        flight += 1;
                        (10.0, 1.0)
                    }
                    // A leg that lifts before the others (a flip's first pair) swings on the
                    // jump gains; the tick next to its lift-off is left out.
                    _ if stands(leg, t - rig.dt_s) != stands(leg, t + rig.dt_s) => continue,
                    _ if !stands(leg, t) => (10.0, 1.0),
                    _ => {
                        stance += 1;
                        stance_gains
                    }
                };
                for i in leg * 3..leg * 3 + 3 {
                    let got = (cmd.kp_joint_n_m_rad[i], cmd.kd_joint_n_m_s_rad[i]);
                    assert_eq!(
                        got, want,
                        "joint {i} at {t} s in {:?}",
                        rig.out.status.wire_state
                    );
                }
            }
            rig.tick();
        }
        assert!(
            stance > 200 && flight > 200,
            "{stance} stance and {flight} flight leg ticks"
        );
    }
}
