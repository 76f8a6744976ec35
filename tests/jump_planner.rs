//! End-to-end jump planning: DE finds a feasible design (on seed 1, or within the seeds a test
//! names, as `jump-library plan --seeds N` searches them), the trajectory file round-trips, the
//! independent checker agrees with the planner, and the planned ground reaction forces replayed on
//! the single rigid body at 1 kHz land on the target.
use cheetah_jump::planner::checker;
use cheetah_jump::planner::constraints::planner_de_settings;
use cheetah_jump::planner::de::optimize;
use cheetah_jump::planner::model::{JumpProblem, Plan};
use cheetah_jump::planner::plan;
use cheetah_jump::planner::task::{MotionKind, Obstacle, Takeoff, Task};
use cheetah_jump::robot::{RobotDescription, GRAVITY_M_S2};
use cheetah_jump::srb::{Contact, SrbModel, SrbState};
use cheetah_jump::trajectory::Trajectory;
use nalgebra::{Rotation3, Unit, Vector3};

/// Plans `task` as `jump-library plan` does (`planner::plan`: the default DE settings and `seed`,
/// the default takeoff rule), then checks everything. Returns the takeoff the plan uses.
fn plan_and_check(robot_name: &str, task: Task, seed: u64) -> Takeoff {
    plan_within_seeds(
        &RobotDescription::builtin(robot_name).unwrap(),
        task,
        seed..=seed,
    )
}

/// As [`plan_and_check`], with the first of `seeds` that gives a feasible design (`plan --seeds`).
fn plan_within_seeds(
    robot: &RobotDescription,
    task: Task,
    seeds: std::ops::RangeInclusive<u64>,
) -> Takeoff {
    let robot_name = &robot.name;
    let found = seeds.clone().find_map(|seed| {
        let planned = plan::plan(robot, &task, &planner_de_settings(seed)).unwrap();
        planned.result.feasible().then_some(planned)
    });
    let Some(planned) = found else {
        panic!(
            "{:?} on {robot_name}: no feasible design on seeds {seeds:?}",
            task.motion
        );
    };
    let robot = robot.clone();
    let (problem, r) = (planned.problem, planned.result);
    // The file round-trips and the checker agrees.
    let traj = problem.trajectory(&r.best_x, r.best_eval.energy_j).unwrap();
    let dir =
        std::env::temp_dir().join(format!("jump-test-{}-{}", std::process::id(), task.motion));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("t.json");
    traj.save(&path).unwrap();
    let back = Trajectory::load(&path).unwrap();
    // Every f64 survives the file exactly (serde_json's float_roundtrip): what is checked and
    // played is what was planned.
    assert!(
        back == traj,
        "the trajectory file does not round-trip exactly"
    );
    let report = checker::check(&back, &robot);
    assert!(
        report.passed(),
        "checker disagrees: {:?}",
        report.failures()
    );
    assert!((report.energy_j - r.best_eval.energy_j).abs() < 1e-6 * r.best_eval.energy_j.max(1.0));
    srb_replay_lands(&problem, &r.best_x, &robot);
    assert_eq!(back.task.takeoff, problem.task.takeoff);
    problem.task.takeoff
}

/// Integrates the SRB at 1 kHz (RK4, forces sampled at the step midpoint) with the planned GRFs
/// at the stance feet, through the flight, until the CoM comes down to the landing height. A plan
/// with held stance feet turns the body in each stance phase against the inertia it gives that
/// phase about the motion's axis, and the momentum about the axis carries over each phase change.
fn srb_replay_lands(problem: &JumpProblem, x: &[f64], robot: &RobotDescription) {
    let mut plan = Plan::default();
    assert!(problem.decode(x, &mut plan));
    let rigid = SrbModel::from_description(robot);
    let axis_body = problem.plane.rotation_axis_index();
    let model_of = |t: f64| {
        let mut m = rigid;
        if let Some([four, two]) = plan.held_feet_inertia_kg_m2 {
            let i = if t < plan.t1 {
                four
            } else if t < plan.t2 {
                two
            } else {
                return m;
            };
            m.inertia_body_kg_m2[(axis_body, axis_body)] = i;
            m.inertia_body_inv = m.inertia_body_kg_m2.try_inverse().unwrap();
        }
        m
    };
    let mut s = SrbState::at_rest(Vector3::new(0.0, 0.0, plan.h0), Vector3::zeros());
    let dt: f64 = 0.001;
    let target = problem.landing_com_world();
    let mut t: f64 = 0.0;
    let mut contacts = Vec::with_capacity(4);
    let mut inertia_now = model_of(0.0).inertia_body_kg_m2[(axis_body, axis_body)];
    let axis = Unit::new_normalize(Vector3::from(problem.rotation_axis_world()));
    // At take-off: the attitude and the flight's turn of the whole robot over the planned swing
    // for the momentum the replay lifts off with (the rigid body's turn where the plan has none).
    let mut flight: Option<(Rotation3<f64>, f64)> = None;
    loop {
        // 1 kHz steps, cut at the contact changes (t1, t2) so no step straddles a force jump.
        let mut h = dt;
        for tb in [plan.t1, plan.t2] {
            if t < tb - 1e-12 && t + h > tb {
                h = tb - t;
            }
        }
        let b = problem.body_at(&plan, (t + 0.5 * h).min(plan.t3));
        contacts.clear();
        for leg in 0..4 {
            if b.contact[leg] {
                contacts.push(Contact {
                    foot_pos_world: plan.foot_world[leg],
                    force_world: b.grf_world[leg],
                });
            }
        }
        let model = model_of(t + 0.5 * h);
        // The momentum about the axis carries over into the next phase's inertia.
        let inertia = model.inertia_body_kg_m2[(axis_body, axis_body)];
        s.omega_body[axis_body] *= inertia_now / inertia;
        inertia_now = inertia;
        if flight.is_none() && t >= plan.t2 - 1e-12 {
            let rate = s.omega_body[axis_body] * problem.plane.rotation_axis()[axis_body];
            let turn = plan.flight_turn.map_or(rate * (plan.t3 - plan.t2), |ft| {
                ft.turn_rad(rate * inertia_now)
            });
            flight = Some((s.rot_world_body.to_rotation_matrix(), turn));
        }
        let prev = s;
        model.step_rk4(&mut s, &contacts, h);
        t += h;
        if t > plan.t2 && s.com_vel_world[2] < 0.0 && s.com_pos_world[2] <= target[2] {
            // Interpolate to the crossing of the landing height.
            let a =
                (prev.com_pos_world[2] - target[2]) / (prev.com_pos_world[2] - s.com_pos_world[2]);
            let p = prev.com_pos_world + a * (s.com_pos_world - prev.com_pos_world);
            let err = (p - Vector3::from(target)).norm();
            assert!(err < 0.02, "SRB replay lands {err} m from the target");
            let want = Rotation3::from_axis_angle(&axis, problem.theta_target_rad);
            let (at_takeoff, turn) = flight.expect("the replay took off");
            let got = Rotation3::from_axis_angle(&axis, turn) * at_takeoff;
            let ang = (want.inverse() * got).angle();
            assert!(ang < 2.0f64.to_radians(), "SRB replay lands {ang} rad off");
            return;
        }
        assert!(
            t < plan.t3 + 0.5,
            "the SRB replay never came down to the landing height"
        );
        assert!(s.com_pos_world[2] > -1.0 && GRAVITY_M_S2 > 0.0);
    }
}

// Seeds: DE is stochastic; each test uses a fixed seed. Success rates over seeds are in
// docs/benchmarks.md (the back flip is the hardest: it is not feasible for every seed).

/// Ground friction of a floor whose planning cone is the paper's mu = 0.7 (rubber feet on a mat):
/// a back flip, the window and the flip over the box are planned for it. On the default world's
/// 0.5 (cone 0.4) the window and the box flip are infeasible on seeds 1-10 of both robots
/// (`jump-library survey`, docs/controller.md); these tests keep the planner's reach on the
/// paper's floor under test.
const PAPER_FLOOR_FRICTION: f64 = 0.7 / cheetah_jump::planner::task::FRICTION_MARGIN;

/// `name` planned with upstream's lumped inertia diag(0.07, 0.26, 0.242) instead of the multibody's
/// composite one (0.073, 0.258, 0.297 for mini-cheetah): these tests keep the machinery of
/// upstream's model under test.
fn lumped_inertia(name: &str) -> RobotDescription {
    let mut r = RobotDescription::builtin(name).unwrap();
    r.srb.inertia_body_diag_kg_m2 = Some([0.07, 0.26, 0.242]);
    r
}

fn on_paper_floor(mut t: Task) -> Task {
    t.ground_friction = Some(PAPER_FLOOR_FRICTION);
    t
}

fn travel(motion: MotionKind, dx: f64, dy: f64) -> Task {
    let mut t = Task::new(motion);
    if dx != 0.0 {
        t.dx_m = Some(dx);
    }
    if dy != 0.0 {
        t.dy_m = Some(dy);
    }
    t
}

#[test]
fn front_jump_0_3_m() {
    plan_and_check(
        "mini-cheetah-paper",
        travel(MotionKind::FrontJump, 0.3, 0.0),
        1,
    );
}

#[test]
fn rear_jump_0_2_m() {
    plan_and_check(
        "mini-cheetah-paper",
        travel(MotionKind::RearJump, -0.2, 0.0),
        1,
    );
}

#[test]
fn left_jump_0_2_m() {
    plan_and_check(
        "mini-cheetah-paper",
        travel(MotionKind::LeftJump, 0.0, 0.2),
        1,
    );
}

#[test]
fn right_jump_0_2_m() {
    plan_and_check(
        "mini-cheetah-paper",
        travel(MotionKind::RightJump, 0.0, -0.2),
        1,
    );
}

#[test]
fn yaw_spin_180_deg() {
    plan_and_check("mini-cheetah-paper", Task::new(MotionKind::YawSpin), 1);
}

#[test]
fn back_flip() {
    plan_within_seeds(
        &RobotDescription::builtin("mini-cheetah-paper").unwrap(),
        on_paper_floor(Task::new(MotionKind::BackFlip)),
        1..=10,
    );
}

/// `mini-cheetah`'s back flip on the default floor: the hierarchy's first run stops at the
/// knees' clearance on every seed, and the restart under Deb's rules finds it
/// (`planner::plan::RESTART_FITNESS`).
#[test]
fn mini_cheetah_back_flip_on_the_default_floor() {
    assert_eq!(
        plan_and_check("mini-cheetah", Task::new(MotionKind::BackFlip), 1),
        Takeoff::LastPair
    );
}

#[test]
fn front_flip() {
    plan_and_check("mini-cheetah-paper", Task::new(MotionKind::FrontFlip), 1);
}

#[test]
fn left_flip() {
    plan_and_check("mini-cheetah-paper", Task::new(MotionKind::LeftFlip), 1);
}

#[test]
fn right_flip() {
    plan_within_seeds(
        &RobotDescription::builtin("mini-cheetah-paper").unwrap(),
        Task::new(MotionKind::RightFlip),
        1..=10,
    );
}

#[test]
fn upstream_mini_cheetah_front_jump_0_3_m() {
    plan_and_check("mini-cheetah", travel(MotionKind::FrontJump, 0.3, 0.0), 1);
}

#[test]
fn upstream_mini_cheetah_back_flip() {
    plan_within_seeds(
        &lumped_inertia("mini-cheetah"),
        on_paper_floor(Task::new(MotionKind::BackFlip)),
        1..=10,
    );
}

/// A 27 cm box, 10 cm deep, half way along a 0.7 m left flip. (With 0.5 m of travel and the box at
/// 0.2-0.3 m no seed of 1-10 is feasible once the feet may not cross under the body; the one feasible
/// design of before stood on crossed legs. docs/formulation.md section 9.) With the flips' held-feet
/// stance no seed of 1-10 clears the box here, nor on the survey's floor for either robot (the
/// obstacle level stays 7-12 cm short on `mini-cheetah`'s seed 1): issue 10, docs/controller.md.
#[test]
#[ignore = "no feasible box flip on seeds 1-10 with the held-feet stance (issue 10)"]
fn left_flip_over_a_27_cm_box() {
    let mut t = travel(MotionKind::LeftFlip, 0.0, 0.7);
    t.ground_obstacles.push(obstacle(0.3, 0.4, 0.27));
    plan_within_seeds(
        &lumped_inertia("mini-cheetah-paper"),
        on_paper_floor(t),
        1..=10,
    );
}

/// The desk of the paper's figure: 27 cm high, its edge 0.3 m ahead, the CoM landing 0.5 m ahead,
/// with the default takeoff rule (the all-feet takeoff is what reaches it: with the paper's
/// last-pair takeoff no seed of 25 was feasible, docs/formulation.md section 9).
#[test]
fn jump_onto_a_27_cm_desk() {
    let mut t = travel(MotionKind::FrontJump, 0.5, 0.0);
    t.dz_m = Some(0.27);
    t.platform_edge_m = Some(0.3);
    plan_and_check("mini-cheetah-paper", t, 1);
}

/// A window: a 30 cm ground bar and the top bar's lower edge at 0.8 m, both 2 cm thick, 0.4 m
/// ahead (2 cm margins on every side); the CoM lands 0.9 m ahead.
fn window() -> Task {
    let mut t = travel(MotionKind::FrontJump, 0.9, 0.0);
    t.ground_obstacles.push(obstacle(0.4, 0.42, 0.3));
    t.aerial_obstacles.push(obstacle(0.4, 0.42, 0.8));
    t
}

/// `mini-cheetah`'s window on the default floor, with the swing's tuck peaking at a quarter of
/// the swing (`JumpProblem::tuck_peak`; at a third no seed of 1-10 was feasible, the front
/// feet 1.2 cm short of the lower bar's margin).
#[test]
fn jump_through_a_window_over_a_30_cm_bar() {
    plan_within_seeds(
        &RobotDescription::builtin("mini-cheetah").unwrap(),
        window(),
        1..=10,
    );
}

/// The paper robot's window: on the default floor the best design of seed 1 needs 3.9 N m more
/// joint torque than the 21.6 N m a plan may use (`PLANNING_TORQUE_FRACTION` of the drives' 24).
#[test]
#[ignore = "no feasible window on seeds 1-10 for the paper robot with a tenth of the drives' torque kept for the feedback (PLANNING_TORQUE_FRACTION; issue 10)"]
fn the_paper_robots_jump_through_a_window_over_a_30_cm_bar() {
    plan_within_seeds(
        &RobotDescription::builtin("mini-cheetah-paper").unwrap(),
        on_paper_floor(window()),
        1..=10,
    );
}

/// A jump takes off from all four feet by default, along x and sideways (what lands in the
/// closed loop, `planner::task::Task::takeoffs`); a takeoff the task names is the one planned.
#[test]
fn the_takeoff_rule_takes_the_takeoff_that_lands() {
    let fj = || travel(MotionKind::FrontJump, 0.3, 0.0);
    assert_eq!(
        plan_and_check("mini-cheetah-paper", fj(), 1),
        Takeoff::AllFeet
    );
    assert_eq!(
        plan_and_check(
            "mini-cheetah-paper",
            travel(MotionKind::LeftJump, 0.0, 0.2),
            1
        ),
        Takeoff::AllFeet
    );
    let mut t = fj();
    t.takeoff = Some(Takeoff::LastPair);
    assert_eq!(
        plan_and_check("mini-cheetah-paper", t, 1),
        Takeoff::LastPair
    );
}

/// A sideways jump touches down slowly enough to stop on its leading feet: its touchdown speed
/// puts the capture point `v sqrt(h / g)` within `CAPTURE_FRACTION` of the landing feet's
/// half-width, the limit the planner holds being the one the description's numbers give (half-width
/// 0.049 + 0.062 + 0.004 m, stand height (0.209 + 0.195) cos 0.8 m for `mini-cheetah`); the checker
/// passes the plan and refuses the same frames flying sideways a third faster.
#[test]
fn a_sideways_jump_touches_down_within_its_capture_limit() {
    use cheetah_jump::planner::model::{Phase, CAPTURE_FRACTION};
    let robot = RobotDescription::builtin("mini-cheetah").unwrap();
    let planned = plan::plan(
        &robot,
        &travel(MotionKind::LeftJump, 0.0, 0.2),
        &planner_de_settings(1),
    )
    .unwrap();
    assert!(planned.result.feasible());
    let (problem, r) = (planned.problem, planned.result);
    let half_width: f64 = 0.049 + 0.062 + 0.004;
    let height = (0.209 + 0.195) * 0.8f64.cos();
    let limit = CAPTURE_FRACTION * half_width * (GRAVITY_M_S2 / height).sqrt();
    assert!(
        (problem.touchdown_speed_max_m_s - limit).abs() < 1e-12,
        "{} against {limit}",
        problem.touchdown_speed_max_m_s
    );
    let traj = problem.trajectory(&r.best_x, r.best_eval.energy_j).unwrap();
    let touchdown = traj
        .frames
        .iter()
        .rfind(|f| f.phase == Phase::Flight)
        .unwrap()
        .com_vel_world_m_s[1];
    assert!(
        touchdown > 0.0 && touchdown <= limit + 1e-12,
        "touchdown at {touchdown} m/s, limit {limit}"
    );
    let name = "sideways touchdown capture point within the landing feet";
    let report = checker::check(&traj, &robot);
    assert!(report.passed(), "{:?}", report.failures());
    assert!(report.checks.iter().any(|c| c.name == name));
    let mut fast = traj.clone();
    for f in fast.frames.iter_mut().filter(|f| f.phase == Phase::Flight) {
        f.com_vel_world_m_s[1] *= 4.0 / 3.0;
    }
    let report = checker::check(&fast, &robot);
    assert!(
        report.failures().iter().any(|c| c.name == name),
        "{:?}",
        report.failures()
    );
}

/// When no takeoff gives a feasible design, `planner::plan` tries them all again with
/// `RESTART_POPULATION_FACTOR` times the population, and reports the deepest run; a time budget
/// spent by the first run leaves no restart.
#[test]
fn an_infeasible_first_run_is_restarted_with_a_larger_population() {
    let robot = RobotDescription::builtin("mini-cheetah-paper").unwrap();
    // The initial population alone (no generation) of 4 individuals: no flip design is feasible
    // there (the first feasible flips of section 9 of docs/formulation.md take thousands of
    // evaluations).
    let settings = cheetah_jump::planner::de::DeSettings {
        population: 4,
        max_generations: 0,
        ..planner_de_settings(1)
    };
    let task = Task::new(MotionKind::BackFlip);
    let planned = plan::plan(&robot, &task, &settings).unwrap();
    let pops: Vec<usize> = planned.attempts.iter().map(|a| a.population).collect();
    assert_eq!(pops, vec![4, 4 * plan::RESTART_POPULATION_FACTOR]);
    assert!(planned.attempts.iter().all(|a| !a.feasible));
    assert_eq!(
        planned.attempts.iter().map(|a| a.evaluations).sum::<u64>(),
        4 + 4 * plan::RESTART_POPULATION_FACTOR as u64
    );
    // The result is the run that got furthest down the levels.
    let deepest = planned
        .attempts
        .iter()
        .map(|a| a.first_violated.unwrap())
        .max()
        .unwrap();
    assert_eq!(planned.result.best_eval.first_violated(), Some(deepest));
    // A jump tries its two takeoffs at each population, in order.
    let planned = plan::plan(&robot, &travel(MotionKind::FrontJump, 0.3, 0.0), &settings).unwrap();
    let runs: Vec<(Takeoff, usize)> = planned
        .attempts
        .iter()
        .map(|a| (a.takeoff, a.population))
        .collect();
    let big = 4 * plan::RESTART_POPULATION_FACTOR;
    assert_eq!(
        runs,
        vec![
            (Takeoff::AllFeet, 4),
            (Takeoff::LastPair, 4),
            (Takeoff::AllFeet, big),
            (Takeoff::LastPair, big)
        ]
    );
    // A budget the first run spends leaves no restart.
    let budget = cheetah_jump::planner::de::DeSettings {
        time_budget: Some(std::time::Duration::ZERO),
        ..settings
    };
    let planned = plan::plan(&robot, &task, &budget).unwrap();
    assert_eq!(planned.attempts.len(), 1);
}

fn obstacle(start_m: f64, end_m: f64, height_m: f64) -> Obstacle {
    Obstacle {
        start_m,
        end_m,
        height_m,
        margin_m: 0.02,
    }
}

/// The checker is not a rubber stamp: corrupting a feasible file in the ways a planner bug would is
/// caught by the matching check.
#[test]
fn checker_catches_corrupted_trajectories() {
    let robot = RobotDescription::builtin("mini-cheetah-paper").unwrap();
    let problem = JumpProblem::new(&robot, &Task::new(MotionKind::YawSpin)).unwrap();
    let r = optimize(&problem, &planner_de_settings(1));
    assert!(r.feasible());
    let good = problem.trajectory(&r.best_x, r.best_eval.energy_j).unwrap();
    assert!(checker::check(&good, &robot).passed());
    let failing = |t: &Trajectory| -> Vec<&'static str> {
        checker::check(t, &robot)
            .failures()
            .iter()
            .map(|c| c.name)
            .collect()
    };
    let mut t = good.clone();
    t.frames[10].tau_n_m[2] = robot.joints.tau_max_n_m[2] + 1.0;
    let f = failing(&t);
    assert!(
        f.contains(&"joint torque limits") && f.contains(&"tau = J^T f consistency"),
        "{f:?}"
    );
    let mut t = good.clone();
    t.frames[20].q_rad[4] += 0.05;
    assert!(failing(&t).contains(&"stance feet fixed on the ground"));
    let mut t = good.clone();
    t.frames[5].grf_world_n[0][0] = 10.0 * t.frames[5].grf_world_n[0][2];
    assert!(failing(&t).contains(&"friction cone"));
    let mut t = good.clone();
    t.energy_j *= 0.5;
    assert!(failing(&t).contains(&"energy integral |tau qd| dt matches the header"));
    let mut t = good.clone();
    t.landing_rotation_rad += 0.1;
    assert!(failing(&t).contains(&"landing attitude error"));
    // An ab/ad angle that steps by 0.2 rad from one frame on (a switch of IK branch), which the
    // trajectory file refuses to load: the checker refuses it too.
    let mut t = good.clone();
    for f in &mut t.frames[30..] {
        f.q_rad[0] += 0.2;
    }
    assert!(t.validate("stepped").is_err());
    assert!(failing(&t).contains(&"joint angle steps between frames beyond their rates"));
    // A swing foot 5 mm above the floor 40 ms after the takeoff (the trunk lowered in that frame
    // alone): above the floor, but under the 1 cm a swing foot keeps by then (in the first half
    // of its swing: the spin's flight is about 0.2 s).
    let mut t = good.clone();
    let k = t
        .frames
        .iter()
        .position(|f| f.t_s >= t.phase_times.takeoff_s + 0.04)
        .unwrap();
    let kin = cheetah_jump::robot::LegKinematics::new(&robot);
    let f = &t.frames[k];
    assert!(f.contact.iter().all(|c| !c), "in flight at {} s", f.t_s);
    let rot = cheetah_jump::robot::rot_world_body_from_quat_wxyz(&f.quat_wxyz).unwrap();
    let lowest = (0..4)
        .map(|leg| {
            let q = Vector3::new(f.q_rad[leg * 3], f.q_rad[leg * 3 + 1], f.q_rad[leg * 3 + 2]);
            let p = Vector3::from(robot.abad_pivot_body_m(leg)) + kin.foot_pos_hip(leg, &q);
            f.com_pos_world_m[2] + (rot * p).z
        })
        .fold(f64::INFINITY, f64::min);
    assert!(lowest > 0.01, "the plan's lowest foot at {lowest} m");
    t.frames[k].com_pos_world_m[2] -= lowest - 0.005;
    assert!(
        failing(&t).iter().any(
            |n| n.starts_with("joints >= 0.05 m above ground, feet in flight above it, 0.01 m")
        ),
        "{:?}",
        failing(&t)
    );
    // A knee motoring at 95 % of its no-load speed with 10 N m: inside the torque clamp and the
    // rate limit, beyond what the battery voltage leaves (about 4.8 N m there).
    let mut t = good.clone();
    let qd_knee = 0.95 * robot.joints.qd_max_rad_s[2];
    t.frames[10].qd_rad_s[2] = qd_knee;
    t.frames[10].tau_n_m[2] = 10.0;
    let f = failing(&t);
    assert!(
        f.contains(&"drive voltage R i + back EMF <= battery")
            && !f.contains(&"joint torque limits")
            && !f.contains(&"joint velocity limits"),
        "{f:?}"
    );
}

/// Every flip design the planner can decode gives joint angles that load: the stance IK follows
/// one ab/ad branch from sample to sample (near the ab/ad axis the closed form's two ab/ad
/// branches meet, and a switch between them was a 0.2 rad step at a flip's lift-off that the file
/// refuses). Random designs inside the bounds of every flip on both robots, feasible or not.
#[test]
fn decoded_designs_make_loadable_trajectories() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut qualified = 0;
    for name in ["mini-cheetah", "mini-cheetah-paper"] {
        let robot = RobotDescription::builtin(name).unwrap();
        for motion in [
            MotionKind::FrontFlip,
            MotionKind::BackFlip,
            MotionKind::LeftFlip,
            MotionKind::RightFlip,
        ] {
            let mut task = Task::new(motion);
            task.ground_friction = Some(0.5);
            let problem = JumpProblem::new(&robot, &task).unwrap();
            for _ in 0..400 {
                let x: Vec<f64> = problem
                    .lower
                    .iter()
                    .zip(&problem.upper)
                    .map(|(lo, hi)| rng.random_range(*lo..=*hi))
                    .collect();
                let Some(traj) = problem.trajectory(&x, 0.0) else {
                    continue;
                };
                // Random designs miss their targets (the landing hold's rotation then steps,
                // which a feasible plan's does not) and many have no stance IK (the planner
                // holds the last angles then and calls the design infeasible), so only the
                // designs whose stance kinematics hold are asked the joint angles' rule.
                let report = checker::check(&traj, &robot);
                let check = |name: &str| report.checks.iter().find(|c| c.name == name).unwrap();
                if !(check("stance feet fixed on the ground").passed()
                    && check("joint angle limits").passed())
                {
                    continue;
                }
                qualified += 1;
                let steps = check("joint angle steps between frames beyond their rates");
                assert!(
                    steps.passed(),
                    "{name} {motion:?}: design {x:?}: a joint steps by {:.3} rad at {:.3} s",
                    steps.worst,
                    steps.at_s
                );
            }
        }
    }
    // Enough designs qualify that the loop tested something.
    assert!(qualified > 60, "only {qualified} designs qualified");
}

/// The held-feet stance carries the momentum of the plan's own legs: over the frames of the
/// two-feet phase of a left and a back flip, the whole robot's angular momentum about the motion
/// axis from the frames' trunk rate, joint angles and rates (`robot::com`) is nearer the momentum
/// the planner's model gives the trunk (its recorded inertia times the rate) than the rigid
/// body's (the composite inertia times the rate), which is what the robot lacked at lift-off.
#[test]
fn the_held_feet_stance_carries_the_momentum_of_the_plans_own_legs() {
    use cheetah_jump::planner::model::Phase;
    use cheetah_jump::robot::com::centroidal_body;
    let robot = RobotDescription::builtin("mini-cheetah-paper").unwrap();
    for task in [
        Task::new(MotionKind::LeftFlip),
        on_paper_floor(Task::new(MotionKind::BackFlip)),
    ] {
        let planned = (1..=10)
            .map(|seed| plan::plan(&robot, &task, &planner_de_settings(seed)).unwrap())
            .find(|p| p.result.feasible())
            .expect("a feasible flip on seeds 1-10");
        let (problem, r) = (planned.problem, planned.result);
        let traj = problem.trajectory(&r.best_x, r.best_eval.energy_j).unwrap();
        let [_, two] = traj.held_feet_inertia_kg_m2.expect("a flip holds its feet");
        let axis = Vector3::from(traj.rotation_axis_world);
        let rigid = problem.inertia_axis_kg_m2;
        let (mut err_held, mut err_rigid) = (Vec::new(), Vec::new());
        for f in traj.frames.iter().filter(|f| f.phase == Phase::TwoFeet) {
            let [w, x, y, z] = f.quat_wxyz;
            let rot =
                nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z))
                    .to_rotation_matrix();
            let omega_body = Vector3::from(f.omega_body_rad_s);
            let rate = (rot * omega_body).dot(&axis);
            if rate.abs() < 2.0 {
                continue;
            }
            let l = centroidal_body(&robot, &f.q_rad, &f.qd_rad_s)
                .ang_momentum_world(rot.matrix(), &omega_body)
                .dot(&axis);
            err_held.push(((two * rate - l) / l).abs());
            err_rigid.push(((rigid * rate - l) / l).abs());
        }
        assert!(
            err_held.len() > 10,
            "{}: {} frames",
            task.motion,
            err_held.len()
        );
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let (held, rigid) = (median(&mut err_held), median(&mut err_rigid));
        assert!(
            held < rigid,
            "{}: held {held} vs rigid {rigid}",
            task.motion
        );
        // The checker turns the stance with the inertia the file records: read as a rigid body's
        // plan, the same frames break the rotational dynamics, and the momentum they lift off
        // with no longer turns the whole robot's flight onto the landing attitude.
        assert!(checker::check(&traj, &robot).passed());
        let mut rigid_read = traj.clone();
        rigid_read.held_feet_inertia_kg_m2 = None;
        let report = checker::check(&rigid_read, &robot);
        let failed: Vec<&str> = report.failures().iter().map(|c| c.name).collect();
        assert_eq!(
            failed,
            [
                "whole-body flight turn (conserved momentum over the swing) lands the attitude",
                "angular acceleration = I^-1 sum (p - c) x f"
            ],
            "{}",
            task.motion
        );
    }
}
