//! The planner's own trajectory in the closed loop: a 0.3 m front jump for `mini-cheetah` is
//! planned in-process (seed 2, the planner's default DE settings), written to a file, and
//! played by `cheetah-jump --trajectory FILE --auto-jump` against `cheetah-sim --lockstep`, as
//! separate processes over udpm. The test reads the simulator's ground truth from its `--log` and checks that
//! the robot lands upright near the planned target and ends standing with no fault. Needs a
//! multicast route (run inside the namespace of scripts/test or scripts/lcm-sandbox);
//! without one it fails when CHEETAH_REQUIRE_LCM=1 and is skipped (with the reason) otherwise.
mod controller_common;
use cheetah_jump::planner::constraints::planner_de_settings;
use cheetah_jump::planner::de::optimize;
use cheetah_jump::planner::model::{JumpProblem, Phase};
use cheetah_jump::planner::task::{MotionKind, Task};
use cheetah_jump::robot::{rot_world_body_from_quat_wxyz, LegKinematics, RobotDescription};
use cheetah_jump::trajectory::Trajectory;
use cheetah_lcm::log::LogReader;
use cheetah_lcm::{JumpStatusLcmt, Lcm, LegControlCommandLcmt, SimulatorLcmt};
use controller_common::{sim_binary, unavailable};
use nalgebra::Vector3;
use std::cell::Cell;
use std::process::{Command, Stdio};
use std::rc::Rc;
use std::time::{Duration, Instant};

fn url() -> String {
    // A port of our own (other closed-loop tests use 7900..8300) so parallel runs do not cross.
    format!(
        "udpm://239.255.76.67:{}?ttl=0",
        8400 + std::process::id() % 300
    )
}

/// One ground-truth sample of the simulator.
#[derive(Clone, Copy)]
struct Truth {
    time_s: f64,
    pos_world_m: Vector3<f64>,
    /// Body z axis . world z.
    up: f64,
    /// Angular velocity, world, rad/s.
    omega_world: Vector3<f64>,
    /// Sum of the vertical foot forces, N.
    foot_load_n: f64,
    /// Trunk velocity, world, m/s.
    vel_world_m_s: Vector3<f64>,
    /// Foot positions, world, m.
    foot_world_m: [[f64; 3]; 4],
}

const ROBOT: &str = "mini-cheetah";
/// The DE seed of the plan this test plays (see the test).
const SEED: u64 = 2;

/// The unmodelled fraction of the push: joint torque the planner's feed-forward does not contain
/// (the rotors' reflected inertia gear^2 I_spin qdd and the links' own inertia about their joint,
/// viscous damping and dry friction of the description's joint losses), relative to the
/// feed-forward itself, RMS over the stance samples of the push. The
/// controller has no feedback on the body, only joint PD at kp 10 N m/rad, so the push delivers
/// about (1 - eps) of the planned momentum change and the landing misses by about eps of the
/// travel.
fn unmodelled_push_fraction(traj: &Trajectory, robot: &RobotDescription) -> f64 {
    let push: Vec<_> = traj
        .frames
        .iter()
        .filter(|f| matches!(f.phase, Phase::FourFeet | Phase::TwoFeet))
        .collect();
    // The link's own inertia about its joint axis (parallel-axis term from its CoM): the SRB
    // carries the legs' mass on the trunk but not their rotation. Ab/ad turns about x, the hip
    // and knee about y.
    let axis_inertia = |l: &cheetah_jump::robot::LinkInertia, axis: usize| {
        let c = l.com_link_m;
        let d2 = c[0] * c[0] + c[1] * c[1] + c[2] * c[2] - c[axis] * c[axis];
        l.inertia_com_kg_m2[axis][axis] + l.mass_kg * d2
    };
    let link_inertia = [
        axis_inertia(&robot.abad_link, 0),
        axis_inertia(&robot.hip_link, 1),
        axis_inertia(&robot.knee_link, 1),
    ];
    let (mut sum_u, mut sum_ff) = (0.0, 0.0);
    for w in push.windows(2) {
        let (a, b) = (w[0], w[1]);
        let dt = b.t_s - a.t_s;
        for i in 0..12 {
            let j = i % 3;
            // Stance samples only: at a lift-off the swing's rate steps, which is no push.
            if !(a.contact[i / 3] && b.contact[i / 3]) {
                continue;
            }
            let g = robot.rotors.gear_ratio[j];
            let refl = g * g * robot.rotors.inertia_diag_kg_m2[2] + link_inertia[j];
            let qdd = (b.qd_rad_s[i] - a.qd_rad_s[i]) / dt;
            let qd = a.qd_rad_s[i];
            let loss = robot.motor.joint_damping_n_m_s * qd
                + robot.motor.joint_dry_friction_n_m * (qd / 0.02).tanh();
            let u = refl * qdd + loss;
            sum_u += u * u;
            sum_ff += a.tau_n_m[i] * a.tau_n_m[i];
        }
    }
    (sum_u / sum_ff).sqrt()
}

#[test]
fn planned_front_jump_lands_near_its_target_in_the_simulator() {
    if unavailable().is_some() {
        return;
    }
    // Plan in-process: the same settings `jump-library plan` uses, seed 2. Not every feasible plan
    // lands: of seeds 1-6, the plans of 2, 5 and 6 touch down within 0.1 m in the simulator and
    // those of 1, 3 and 4 land 0.15-0.25 m short (docs/controller.md, "Which planned front jumps
    // land"). This test guards the closed loop on one plan that does; the survey is what says how
    // often that is.
    let robot = RobotDescription::builtin(ROBOT).unwrap();
    let mut task = Task::new(MotionKind::FrontJump);
    task.dx_m = Some(0.3);
    let problem = JumpProblem::new(&robot, &task).unwrap();
    let r = optimize(&problem, &planner_de_settings(SEED));
    assert!(
        r.feasible(),
        "no feasible front jump: {:?}",
        r.best_eval.violation
    );
    let traj = problem.trajectory(&r.best_x, r.best_eval.energy_j).unwrap();
    let dir = std::env::temp_dir().join(format!("closed-loop-planned-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("front-jump.traj.json");
    traj.save(&path).unwrap();

    let url = url();
    let lcm = Lcm::new(Some(&url)).unwrap();
    // The ground truth is read afterwards from the simulator's own log (`--log`), which has every
    // sample: a live subscriber on a loaded machine can miss UDP datagrams, and a gap here is the
    // observer's, not the robot's. Live, the test only notes the simulated time of the last sample
    // it had seen when the controller reported the jump's start.
    let last_time: Rc<Cell<f64>> = Rc::new(Cell::new(f64::NAN));
    let lt = Rc::clone(&last_time);
    lcm.subscribe("simulator_state", move |_, m: SimulatorLcmt, _| {
        lt.set(m.time);
    })
    .unwrap();
    let jump_time: Rc<Cell<Option<f64>>> = Rc::default();
    let (ja, lt2) = (Rc::clone(&jump_time), Rc::clone(&last_time));
    lcm.subscribe("jump_status", move |_, m: JumpStatusLcmt, _| {
        if m.state == JumpStatusLcmt::STATE_TAKEOFF && ja.get().is_none() {
            ja.set(Some(lt2.get()));
        }
    })
    .unwrap();
    let sim_log = dir.join("sim.lcmlog");
    // Controller time: passive and stand-up ~2.1 s, auto-jump delay 1 s, crouch 1.3 s, the
    // trajectory, landing 1 s, 1.5 s standing.
    let node_s = 4.5 + traj.phase_times.end_s + 2.5;
    let mut sim = Command::new(sim_binary().unwrap())
        .args(["--lockstep", "--robot", ROBOT, "--lcm-url", &url])
        .args(["--duration", &(node_s + 0.5).to_string()])
        .arg("--log")
        .arg(&sim_log)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut node = Command::new(env!("CARGO_BIN_EXE_cheetah-jump"))
        .args(["--json", "--robot", ROBOT, "--lcm-url", &url, "--auto-jump"])
        .args(["--trajectory", path.to_str().unwrap()])
        .args(["--duration", &node_s.to_string()])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        lcm.handle_timeout(Duration::from_millis(20)).unwrap();
        if node.try_wait().unwrap().is_some() {
            while lcm.handle_timeout(Duration::from_millis(50)).unwrap() {}
            break;
        }
        if start.elapsed() > Duration::from_secs(240) {
            let _ = node.kill();
            let _ = sim.kill();
            panic!("cheetah-jump did not finish within 240 s");
        }
    }
    // A lock-step simulator waits for commands: feed it zero commands until it reaches its
    // duration and exits by itself, closing its log.
    let idle = LegControlCommandLcmt::default();
    let feed_start = Instant::now();
    while sim.try_wait().unwrap().is_none() {
        lcm.publish("leg_control_command", &idle).unwrap();
        lcm.handle_timeout(Duration::from_millis(2)).unwrap();
        if feed_start.elapsed() > Duration::from_secs(60) {
            let _ = sim.kill();
            panic!("cheetah-sim did not reach its --duration within 60 s");
        }
    }
    let out = node.wait_with_output().unwrap();
    let mut truth = Vec::new();
    let mut reader = LogReader::open(&sim_log).unwrap();
    while let Some(ev) = reader.next_event().unwrap() {
        if ev.channel != "simulator_state" {
            continue;
        }
        let m: SimulatorLcmt = ev.decode().unwrap();
        // What follows the controller's run is the zero-command feed above.
        if m.time > node_s {
            break;
        }
        let rot = rot_world_body_from_quat_wxyz(&m.quat).unwrap();
        truth.push(Truth {
            time_s: m.time,
            pos_world_m: Vector3::from(m.p),
            up: (rot * Vector3::z()).z,
            omega_world: Vector3::from(m.omega),
            foot_load_n: m.f_foot.iter().map(|f| f[2].max(0.0)).sum(),
            foot_world_m: m.p_foot,
            vel_world_m_s: Vector3::from(m.v),
        });
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(out.status.success(), "cheetah-jump: {:?}", out.status);
    let events: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    let states: Vec<&str> = events
        .iter()
        .filter(|e| e["event"] == "state")
        .map(|e| e["state"].as_str().unwrap())
        .collect();
    let end = events.iter().find(|e| e["event"] == "end").unwrap();

    let t_jump = jump_time
        .get()
        .expect("the controller never started the jump");
    // One past the sample the controller saw when it started the jump.
    let k0 = truth
        .iter()
        .position(|s| s.time_s == t_jump)
        .expect("the jump's sample is in the simulator's log")
        + 1;
    assert!(k0 > 0 && k0 < truth.len());
    // The state the controller saw when it started the jump.
    let j = &truth[k0 - 1..];
    for w in j.windows(2) {
        let dt = w[1].time_s - w[0].time_s;
        assert!((dt - traj.dt_s).abs() < 1e-9, "lost a sample: dt {dt} s");
    }
    let lift = j
        .iter()
        .position(|s| s.foot_load_n == 0.0)
        .expect("never left the ground");
    let td = lift
        + j[lift..]
            .iter()
            .position(|s| s.foot_load_n > 0.0)
            .expect("never came down");
    // Pitch change about the plan's axis, the world angular velocity integrated (trapezoid).
    let axis = Vector3::from(traj.rotation_axis_world);
    let rotation_rad: f64 = j[..=td]
        .windows(2)
        .map(|w| 0.5 * axis.dot(&(w[0].omega_world + w[1].omega_world)) * traj.dt_s)
        .sum();
    let disp = j[td].pos_world_m - j[0].pos_world_m;
    let rest = j.last().unwrap().pos_world_m - j[0].pos_world_m;
    let planned =
        Vector3::from(traj.landing_com_world_m) - Vector3::from(traj.frames[0].com_pos_world_m);
    let err_x = disp.x - planned.x;
    let err_y = disp.y - planned.y;
    let err_rot = rotation_rad - traj.landing_rotation_rad;
    let flight_sim = j[td].time_s - j[lift].time_s;
    let flight_plan = traj.phase_times.touchdown_s - traj.phase_times.takeoff_s;

    // Tolerance on the touchdown position along x: the unmodelled share of the push times the
    // planned travel, plus the touchdown instant (first foot force here, the CoM reaching the
    // landing height in the plan) known to two ticks at the takeoff speed.
    let eps = unmodelled_push_fraction(&traj, &robot);
    let takeoff = traj
        .frames
        .iter()
        .find(|f| f.phase == Phase::Flight)
        .unwrap();
    // The controller tracks joint angles, so in the last stance the trunk sits where the feet
    // put it: a foot of the last pushing pair standing off its planned place (relative to the
    // trunk at the jump's start; the stand-up, not the plan, placed the feet) moves the trunk
    // by as much.
    let last_push = traj
        .frames
        .iter()
        .rev()
        .find(|f| f.phase == Phase::TwoFeet)
        .unwrap();
    let f0 = &traj.frames[0];
    let kin = LegKinematics::new(&robot);
    let rot0 = rot_world_body_from_quat_wxyz(&f0.quat_wxyz).unwrap();
    let mut foot_off_x: f64 = 0.0;
    for leg in (0..4).filter(|&l| last_push.contact[l]) {
        let q = Vector3::new(
            f0.q_rad[leg * 3],
            f0.q_rad[leg * 3 + 1],
            f0.q_rad[leg * 3 + 2],
        );
        let planned_rel =
            rot0 * (Vector3::from(robot.abad_pivot_body_m(leg)) + kin.foot_pos_hip(leg, &q));
        let sim_rel = Vector3::from(j[0].foot_world_m[leg]) - j[0].pos_world_m;
        foot_off_x = foot_off_x.max((sim_rel.x - planned_rel.x).abs());
    }
    let tol_x =
        eps * planned.x.abs() + foot_off_x + 2.0 * traj.dt_s * takeoff.com_vel_world_m_s[0].abs();
    // Sideways and in pitch nothing is planned; the mirror-symmetric push gives no sideways
    // impulse, so 1 cm; pitch: eps of the planned pitch excursion in the push.
    let max_pitch_plan = traj
        .frames
        .iter()
        .map(|f| f.rotation_rad.abs())
        .fold(0.0, f64::max);
    let tol_rot = eps * max_pitch_plan + 0.02;
    println!(
        "states {states:?}; end {end}\n\
         planned dx {:.3} m; simulated touchdown dx {:.3} m (error {err_x:+.3} m, tolerance {tol_x:.3} m, \
         unmodelled push fraction {eps:.3}, last-pair foot offset {foot_off_x:.4} m), dy {:+.4} m, rotation {rotation_rad:+.3} rad \
         (planned {:+.3}, tolerance {tol_rot:.3}, planned pitch excursion {max_pitch_plan:.3}); \
         flight {flight_sim:.3} s (planned {flight_plan:.3}); at rest dx {:.3} m dy {:+.3} m, up {:.4}",
        planned.x,
        disp.x,
        disp.y,
        traj.landing_rotation_rad,
        rest.x,
        rest.y,
        j.last().unwrap().up
    );
    // Where the error comes from: the trunk at lift-off against the plan's first flight frame.
    let lift_dp = j[lift].pos_world_m - j[0].pos_world_m;
    let plan_dp = Vector3::from(takeoff.com_pos_world_m) - Vector3::from(f0.com_pos_world_m);
    println!(
        "lift-off after {:.3} s (planned {:.3}): displacement x {:.4} z {:.4} m (planned {:.4}, {:.4}), \
         velocity x {:.3} z {:.3} m/s (planned {:.3}, {:.3})",
        j[lift].time_s - j[0].time_s,
        takeoff.t_s,
        lift_dp.x,
        lift_dp.z,
        plan_dp.x,
        plan_dp.z,
        j[lift].vel_world_m_s.x,
        j[lift].vel_world_m_s.z,
        takeoff.com_vel_world_m_s[0],
        takeoff.com_vel_world_m_s[2]
    );
    assert_eq!(
        states,
        ["stand_up", "stand", "crouch", "jump", "landing", "stand"],
        "state sequence"
    );
    assert_eq!(end["faults"], 0);
    assert!(
        err_x.abs() <= tol_x,
        "touchdown {:.3} m along x, planned {:.3} m: error {err_x:+.3} m > {tol_x:.3} m",
        disp.x,
        planned.x
    );
    assert!(err_y.abs() <= 0.01, "sideways {err_y:+.4} m");
    assert!(
        err_rot.abs() <= tol_rot,
        "pitch at touchdown {rotation_rad:+.3} rad, planned {:+.3}: off by more than {tol_rot:.3}",
        traj.landing_rotation_rad
    );
    assert!(j[td].up > 0.95, "upright at touchdown: {}", j[td].up);
    assert!(j.last().unwrap().up > 0.99, "upright at rest");
}
