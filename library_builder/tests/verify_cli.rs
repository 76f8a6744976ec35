//! `jump-library verify`: the in-process closed loop lands the plan that `scripts/demo` and
//! `tests/closed_loop_planned.rs` land over LCM (seed 2 of the `mini-cheetah` front jump), refuses
//! a plan whose push has been taken away, and names a trajectory planned for another robot.
use cheetah_jump::planner::constraints::planner_de_settings;
use cheetah_jump::planner::plan;
use cheetah_jump::planner::task::{MotionKind, Task};
use cheetah_jump::robot::RobotDescription;
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_jump-library"))
}

fn verify_json(path: &Path, extra: &[&str]) -> (i32, serde_json::Value) {
    let o = bin()
        .args(["verify", "--json", "--trajectory"])
        .arg(path)
        .args(extra)
        .output()
        .unwrap();
    let v = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "no JSON ({e}): {}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        )
    });
    (o.status.code().unwrap(), v)
}

/// The `mini-cheetah` front flip of seed 1 as `jump-library plan` writes it into `dir`: refined
/// against the closed loop, or (`refine` false) as DE found it.
fn planned_front_flip(dir: &Path, refine: bool) -> PathBuf {
    let path = dir.join("flip.traj.json");
    let mut cmd = bin();
    cmd.args([
        "plan",
        "--robot",
        "mini-cheetah",
        "--motion",
        "front-flip",
        "--seed",
        "1",
    ]);
    if !refine {
        cmd.arg("--no-refine");
    }
    let o = cmd.arg("--out").arg(&path).output().unwrap();
    assert!(path.exists(), "{}", String::from_utf8_lossy(&o.stderr));
    path
}

fn planned_front_jump(dir: &Path) -> PathBuf {
    let robot = RobotDescription::builtin("mini-cheetah").unwrap();
    let mut task = Task::new(MotionKind::FrontJump);
    task.dx_m = Some(0.3);
    let p = plan::plan(&robot, &task, &planner_de_settings(2)).unwrap();
    assert!(p.result.feasible());
    let traj = p
        .problem
        .trajectory(&p.result.best_x, p.result.best_eval.energy_j)
        .unwrap();
    let path = dir.join("front-jump.traj.json");
    traj.save(&path).unwrap();
    path
}

#[test]
fn verify_lands_the_plan_the_lcm_closed_loop_lands_and_refuses_a_push_taken_away() {
    let dir = std::env::temp_dir().join(format!("jump-verify-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = planned_front_jump(&dir);
    let (code, v) = verify_json(&path, &[]);
    assert_eq!(code, 0, "{v}");
    assert_eq!(v["landed"], true);
    let err = v["touchdown_error_m"].as_f64().unwrap();
    // tests/closed_loop_planned.rs gets 0.025 m short over udpm for this plan, with a 0.040 m
    // tolerance from the push the model leaves out.
    assert!(err < 0.04, "touchdown error {err} m");
    let dx = v["touchdown_displacement_m"][0].as_f64().unwrap();
    assert!((dx - 0.3).abs() < 0.04, "{dx}");
    assert_eq!(v["final_state"], "stand");
    assert_eq!(v["faults"], 0);
    assert_eq!(v["rejected_commands"], 0);
    let flight = v["flight_s"].as_f64().unwrap();
    let planned = v["planned_flight_s"].as_f64().unwrap();
    assert!(
        (flight - planned).abs() < 0.03,
        "flight {flight} s, planned {planned} s"
    );

    // Without its stance torques the open-loop playback cannot jump: with the stance feedback off
    // and upstream's playback gains (kp 10, kd 1; the default's kp 40 tracks the planned joints
    // stiffly enough to jump this plan on them alone), not landed, exit 5, and said why.
    let mut t = cheetah_jump::trajectory::Trajectory::load(&path).unwrap();
    let takeoff = t.phase_times.takeoff_s;
    for f in t.frames.iter_mut().filter(|f| f.t_s <= takeoff) {
        f.tau_n_m = [0.0; 12];
    }
    let weak = dir.join("no-push.traj.json");
    t.save(&weak).unwrap();
    let mut open_loop = cheetah_jump::controller::ControllerConfig::default();
    open_loop.stance_control.enabled = false;
    open_loop.jump_gains = cheetah_jump::controller::Gains::uniform(10.0, 1.0);
    let config = dir.join("open-loop.yaml");
    cheetah_jump::yaml::save(&open_loop, &config).unwrap();
    let (code, v) = verify_json(&weak, &["--config", config.to_str().unwrap()]);
    assert_eq!(code, 5, "{v}");
    assert_eq!(v["landed"], false);
    assert!(!v["problems"].as_array().unwrap().is_empty(), "{v}");
    // The stance feedback alone makes the planned forces from the body's error: the plan lands
    // without its feed-forward torques.
    let (code, v) = verify_json(&weak, &[]);
    assert_eq!(code, 0, "{v}");

    // A trajectory of one robot is not played on another.
    let o = bin()
        .args(["verify", "--robot", "mini-cheetah-paper", "--trajectory"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let msg = String::from_utf8_lossy(&o.stderr);
    assert!(
        msg.contains("mini-cheetah-paper") && msg.contains("planned for"),
        "{msg}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `plan --seeds N --verify` keeps the first seed whose plan lands in the closed loop: the seeds it
/// passed over are reported as infeasible or not landing, the one it kept as landing.
#[test]
fn plan_with_verify_keeps_the_first_seed_that_lands() {
    let dir = std::env::temp_dir().join(format!("jump-plan-verify-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("fj.traj.json");
    let o = bin()
        .args([
            "plan",
            "--robot",
            "mini-cheetah",
            "--motion",
            "front-jump",
            "--dx",
            "0.3",
            "--seeds",
            "4",
            "--verify",
            "--json",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["verify"]["landed"], true, "{v}");
    let seed = v["seed"].as_u64().unwrap();
    let tried = v["seeds_tried"].as_array().unwrap();
    assert_eq!(tried.last().unwrap()["seed"].as_u64(), Some(seed));
    for t in &tried[..tried.len() - 1] {
        assert!(t["feasible"] == false || t["landed"] == false, "{t}");
    }
    // The file written is the plan that was proved.
    let (code, again) = verify_json(&out, &[]);
    assert_eq!(code, 0);
    assert_eq!(again["touchdown_error_m"], v["verify"]["touchdown_error_m"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `verify --library DIR` verifies every entry of a built library and counts them per motion; the
/// exit status says whether every entry landed.
#[test]
fn verify_library_reports_every_entry() {
    let dir = std::env::temp_dir().join(format!("jump-verify-lib-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("spec.yaml");
    std::fs::write(
        &spec,
        "robot: mini-cheetah\nbase_seed: 2\nseeds_per_task: 1\nfamilies:\n  - motion: front-jump\n    dx_m: 0.3\n  - motion: yaw-spin\n",
    )
    .unwrap();
    let lib = dir.join("lib");
    let o = bin()
        .args(["build", "--quiet", "--spec"])
        .arg(&spec)
        .arg("--out")
        .arg(&lib)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = bin()
        .args(["verify", "--json", "--library"])
        .arg(&lib)
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let entries = v["entries"].as_u64().unwrap();
    let landed = v["landed"].as_u64().unwrap();
    assert_eq!(entries, 2, "{v}");
    assert_eq!(v["results"].as_array().unwrap().len() as u64, entries);
    let per: u64 = v["per_motion"]
        .as_object()
        .unwrap()
        .values()
        .map(|c| c["landed"].as_u64().unwrap())
        .sum();
    assert_eq!(per, landed);
    // The seed-2 front jump lands (as in the test above); each result is a full report.
    let fj = v["results"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"].as_str().unwrap().starts_with("front-jump"))
        .unwrap();
    assert_eq!(fj["report"]["landed"], true, "{fj}");
    assert_eq!(o.status.code(), Some(if landed == entries { 0 } else { 5 }));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `verify --trace`: one row per tick with the plan's and the simulated robot's angular momentum
/// about the motion's axis; in flight (no foot load) the simulated robot's is conserved, as
/// gravity has no moment about the CoM, which checks the column against physics.
#[test]
fn the_trace_holds_the_simulated_angular_momentum_which_flight_conserves() {
    let dir = std::env::temp_dir().join(format!("jump-trace-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = planned_front_jump(&dir);
    let trace = dir.join("run.csv");
    let (code, v) = verify_json(&path, &["--trace", trace.to_str().unwrap()]);
    assert_eq!(code, 0, "{v}");
    let (header, rows, states) = read_trace(&trace);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (load, l_sim, l_plan) = (
        col("foot_load_n"),
        col("sim_ang_momentum_n_m_s"),
        col("plan_ang_momentum_n_m_s"),
    );
    let flight = &rows[flight_rows(&rows, &states, load)];
    assert!(flight.len() > 50, "flight of {} ticks", flight.len());
    let l0 = flight[0][l_sim];
    let spread = flight
        .iter()
        .map(|r| (r[l_sim] - l0).abs())
        .fold(0.0, f64::max);
    assert!(
        spread < 1e-3,
        "the simulated angular momentum moved by {spread} N m s in flight"
    );
    assert!(flight.iter().all(|r| r[l_plan].is_finite()));
}

/// The trace's header, its rows as numbers (the state column read as 0) and the state of each row.
fn read_trace(path: &Path) -> (Vec<String>, Vec<Vec<f64>>, Vec<String>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let (mut rows, mut states) = (Vec::new(), Vec::new());
    for l in lines {
        states.push(l.split(',').nth(1).unwrap().to_string());
        rows.push(
            l.split(',')
                .enumerate()
                .map(|(i, x)| if i == 1 { 0.0 } else { x.parse().unwrap() })
                .collect(),
        );
    }
    (header, rows, states)
}

/// The longest run of rows of the jump state without foot load (the flight), less a row at each
/// end where a contact may act within the tick.
fn flight_rows(rows: &[Vec<f64>], states: &[String], load: usize) -> std::ops::Range<usize> {
    let (mut best, mut start) = ((0, 0), None);
    for (i, r) in rows.iter().enumerate() {
        match (r[load] == 0.0 && states[i] == "jump", start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                if i - s > best.1 - best.0 {
                    best = (s, i);
                }
                start = None;
            }
            _ => {}
        }
    }
    best.0 + 1..best.1 - 1
}

/// The simulated robot's flight against the planner's model of it: its whole-body CoM falls
/// freely (the trace's CoM columns against gravity), and its trunk turns as the whole robot's
/// conserved momentum over the planned swing says, `(L - h(q, qd)) / I(q)` along the plan's joint
/// frames (docs/formulation.md section 3, "Flight"), not as a rigid body with the stand posture's inertia
/// would. Seed 1 of the `mini-cheetah` front flip, unrefined: a flip swings its legs furthest.
#[test]
fn a_planned_flips_flight_turns_as_the_whole_robot_over_its_swing() {
    let dir = tempfile::tempdir().unwrap();
    let path = planned_front_flip(dir.path(), false);
    let trace = dir.path().join("run.csv");
    let (_, v) = verify_json(&path, &["--trace", trace.to_str().unwrap()]);
    let traj = cheetah_jump::trajectory::Trajectory::load(&path).unwrap();
    let robot = RobotDescription::builtin("mini-cheetah").unwrap();
    let (header, rows, states) = read_trace(&trace);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let flight = flight_rows(&rows, &states, col("foot_load_n"));
    assert!(flight.len() > 100, "flight of {} ticks: {v}", flight.len());
    let rows = &rows[flight];
    // Free fall of the whole-body CoM.
    let (vx, vz, t) = (col("sim_com_vx_m_s"), col("sim_com_vz_m_s"), col("t_s"));
    let (a, b) = (&rows[0], &rows[rows.len() - 1]);
    let fall = (b[vz] - a[vz]) / (b[t] - a[t]);
    assert!((fall + 9.81).abs() < 0.05, "CoM falls at {fall} m/s^2");
    assert!((b[vx] - a[vx]).abs() < 1e-3, "{} {}", a[vx], b[vx]);
    // The turn: the robot's, the whole robot's over the plan's swing, the rigid body's.
    let (l_col, rot) = (col("sim_ang_momentum_n_m_s"), col("sim_rotation_rad"));
    let l = a[l_col];
    let axis = nalgebra::Vector3::new(0.0, 1.0, 0.0);
    let mut whole = 0.0;
    for w in rows.windows(2) {
        let rate = |r: &Vec<f64>| {
            let k = ((r[t] / traj.dt_s).round() as usize).min(traj.frames.len() - 1);
            let f = &traj.frames[k];
            let c = cheetah_jump::robot::com::centroidal_body(&robot, &f.q_rad, &f.qd_rad_s);
            (l - axis.dot(&c.ang_momentum_n_m_s)) / axis.dot(&(c.inertia_com_kg_m2 * axis))
        };
        whole += 0.5 * (rate(&w[0]) + rate(&w[1])) * (w[1][t] - w[0][t]);
    }
    let sim = b[rot] - a[rot];
    let rigid = l / robot.srb_inertia_body_diag_kg_m2()[1] * (b[t] - a[t]);
    // Measured: 4.14 rad against 4.24 and 4.56. The whole robot's model reads the plan's joints;
    // the robot's legs follow them through the jump state's soft joint PD (kp 10), a little late.
    // Within the judge's attitude limit, the model's error is one a plan can be aimed by.
    let limit = cheetah_jump::judge::LIMITS.attitude_rad;
    assert!(
        (sim - whole).abs() < 0.3 * (sim - rigid).abs() && (sim - whole).abs() < limit,
        "flight turn {sim} rad: the whole robot's model {whole}, the rigid body's {rigid}"
    );
}

/// `verify --jumps 2`: the plan played again from where it landed, as a node plays a sequence of
/// requests. The `mini-cheetah` front flip of seed 1, refined as `plan` writes it, lands both
/// times, and the two touchdowns agree: every stand-up folds first (the recovery stand after a
/// landing), so the second jump starts from the stance the first did (docs/controller.md, "A
/// jump after a landing: the recovery stand"). Without the fold a flip's two jumps touched down
/// a median 0.25 rad and 10 cm apart. Each jump is judged from its own start, the second after the
/// first's recovery stand.
#[test]
fn a_flip_played_again_from_its_landing_lands_again_where_the_first_did() {
    let dir = tempfile::tempdir().unwrap();
    let path = planned_front_flip(dir.path(), true);
    let trace = dir.path().join("run.csv");
    let (code, v) = verify_json(&path, &["--jumps", "2", "--trace", trace.to_str().unwrap()]);
    assert_eq!(code, 0, "{v}");
    assert_eq!(v["landed"], true, "{v}");
    assert_eq!(v["all_landed"], true, "{v}");
    let again = &v["repeats"][0];
    assert_eq!(v["repeats"].as_array().map(Vec::len), Some(1), "{v}");
    assert_eq!(again["landed"], true, "{again}");
    let f = |x: &serde_json::Value, k: &str| x[k].as_f64().unwrap_or_else(|| panic!("{k}: {x}"));
    // After the first jump's flight, landing and recovery stand (at least 4 s of it).
    assert!(
        f(again, "jump_start_s") > f(&v, "jump_start_s") + f(&v, "planned_flight_s") + 4.0,
        "{v}"
    );
    assert!(
        (f(again, "rotation_error_rad") - f(&v, "rotation_error_rad")).abs() < 0.05,
        "{v}"
    );
    assert!(
        (f(again, "touchdown_error_m") - f(&v, "touchdown_error_m")).abs() < 0.02,
        "{v}"
    );
    // The trace holds both jumps, each from its own start.
    let (header, rows, _) = read_trace(&trace);
    let (jump, t) = (
        header.iter().position(|h| h == "jump").unwrap(),
        header.iter().position(|h| h == "t_s").unwrap(),
    );
    for n in [1.0, 2.0] {
        let first = rows
            .iter()
            .find(|r| r[jump] == n)
            .expect("rows of each jump");
        assert_eq!(first[t], 0.0, "jump {n} starts at its own time 0");
    }
}

/// `--jumps` above 1 needs a task on flat ground without obstacles: a jump onto a desk played
/// again would have no desk to land on. Refused before anything runs, naming the flag.
#[test]
fn jumps_again_onto_a_platform_are_refused_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let path = planned_front_jump(dir.path());
    let mut traj = cheetah_jump::trajectory::Trajectory::load(&path).unwrap();
    traj.task.dz_m = 0.27;
    traj.task.platform_edge_m = 0.2;
    traj.save(&path).unwrap();
    let o = bin()
        .args(["verify", "--jumps", "2", "--trajectory"])
        .arg(&path)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--jumps") && err.contains("flat ground"),
        "{err}"
    );
}
