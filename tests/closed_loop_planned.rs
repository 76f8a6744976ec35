//! The planner's own trajectories in the closed loop: a 0.3 m front jump and a half-turn yaw spin
//! for `mini-cheetah`, the paper robot's front flip, its jump onto the 27 cm desk and
//! `mini-cheetah`'s jump through the window over the 30 cm bar, each in the world the task makes
//! (`jump-library world`), are planned by `jump-library plan` (seed 1, its defaults, refinement
//! included; no seed is picked to pass), and each is played by `cheetah-jump --trajectory FILE
//! --auto-jump` against `cheetah-sim --lockstep`, as separate processes over udpm. The
//! simulator's ground truth is read from its `--log` and handed with the node's own account
//! (states, faults) to the one judge of "landed" (`cheetah_jump::judge`), the one `jump-library
//! verify` and the survey use. The flip is the paper robot's seed-1 front flip: of the seven
//! feasible seed-1 flips of the survey (four flips, two robots; `mini-cheetah` has no feasible
//! back flip) five land, it among them, 0.094 rad from its target attitude against the limit's
//! 0.15 (docs/controller.md, "Which plans land"). Needs a multicast route (run inside the namespace of scripts/test or
//! scripts/lcm-sandbox); without one it fails when CHEETAH_REQUIRE_LCM=1 and is skipped (with the
//! reason) otherwise.
mod controller_common;
use cheetah_jump::judge::{judge, RunFacts, TruthSample};
use cheetah_jump::trajectory::Trajectory;
use cheetah_lcm::log::LogReader;
use cheetah_lcm::{JumpStatusLcmt, Lcm, LegControlCommandLcmt, SimulatorLcmt};
use controller_common::{jump_library_binary, sim_binary, unavailable};
use std::cell::Cell;
use std::ffi::OsStr;
use std::process::{Command, Stdio};
use std::rc::Rc;
use std::time::{Duration, Instant};

fn url(test: u32) -> String {
    // A port of our own (other closed-loop tests use 7900..8300) so parallel runs do not cross.
    format!(
        "udpm://239.255.76.67:{}?ttl=0",
        8400 + 2 * (std::process::id() % 150) + test
    )
}

/// The DE seed of the plan this test plays: the first, as every closed-loop test.
const SEED: &str = "1";

#[test]
fn planned_front_jump_lands_on_its_target_in_the_simulator() {
    if unavailable().is_some() {
        return;
    }
    play("mini-cheetah", "front-jump", &["--dx", "0.3"], 0);
}

#[test]
fn planned_yaw_spin_lands_on_its_target_in_the_simulator() {
    if unavailable().is_some() {
        return;
    }
    play("mini-cheetah", "yaw-spin", &[], 1);
}

/// The desk of the paper's figure (27 cm high, its edge 0.3 m ahead, the CoM landing 0.5 m ahead),
/// for the paper's robot (the mini-cheetah's landing feet would overlap the edge), played in the
/// world its task makes.
#[test]
fn planned_jump_onto_the_27_cm_desk_lands_on_it_in_the_simulator() {
    if unavailable().is_some() {
        return;
    }
    play(
        "mini-cheetah-paper",
        "front-jump",
        &["--dx", "0.5", "--dz", "0.27", "--platform-edge", "0.3"],
        2,
    );
}

/// The window of the paper's figure (a 30 cm ground bar and a top bar at 0.8 m, both 2 cm thick,
/// 0.4 m ahead; the CoM lands 0.9 m ahead), for `mini-cheetah` (the paper robot's needs more
/// knee torque than a plan may use), played in the world its task makes: its rear knees pass the
/// lower bar with 2 cm to spare, so a bar where the robot does not expect it (the world's origin
/// instead of where it stands) is hit.
#[test]
fn planned_jump_through_the_window_lands_beyond_it_in_the_simulator() {
    if unavailable().is_some() {
        return;
    }
    play(
        "mini-cheetah",
        "front-jump",
        &[
            "--dx",
            "0.9",
            "--ground-obstacle",
            "start=0.4,end=0.42,height=0.3",
            "--aerial-obstacle",
            "start=0.4,end=0.42,height=0.8",
        ],
        4,
    );
}

/// A full turn forward, 0.2 m ahead (the flips' default), planned with held feet in stance and
/// its flight turned by the whole robot (docs/formulation.md section 3).
#[test]
fn planned_front_flip_lands_on_its_target_in_the_simulator() {
    if unavailable().is_some() {
        return;
    }
    play("mini-cheetah-paper", "front-flip", &[], 3);
}

/// Runs `jump-library` with `args` and asserts that it succeeded.
fn jump_library(args: &[&OsStr]) {
    let planner = jump_library_binary().expect("jump-library is built next to cheetah-jump");
    let o = Command::new(planner).args(args).output().unwrap();
    assert!(
        o.status.success(),
        "jump-library {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Plans `motion` for `robot` with `jump-library plan` (its defaults: the closed-loop refinement
/// included), plays the written plan over udpm in the world of its task (`jump-library world`) and
/// asserts that the judge says it landed.
fn play(robot: &str, motion: &str, task_args: &[&str], test: u32) {
    let dir = std::env::temp_dir().join(format!(
        "closed-loop-planned-{}-{test}-{motion}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{motion}.traj.json"));
    let flags = ["plan", "--robot", robot, "--motion", motion, "--seed", SEED];
    let plan: Vec<&OsStr> = flags
        .iter()
        .chain(task_args)
        .map(OsStr::new)
        .chain([OsStr::new("--out"), path.as_os_str()])
        .collect();
    jump_library(&plan);
    let traj = Trajectory::load(&path).unwrap();
    let world = dir.join("world.yaml");
    jump_library(&[
        OsStr::new("world"),
        OsStr::new("--trajectory"),
        path.as_os_str(),
        OsStr::new("--out"),
        world.as_os_str(),
    ]);

    let url = url(test);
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
    // Controller time: passive and stand-up (the fold, the rise), auto-jump delay 1 s, crouch
    // 1.3 s, the trajectory, landing 1 s, the recovery stand, 1.5 s standing.
    let c = cheetah_jump::controller::ControllerConfig::default();
    let stand_up_s = c.fold_s + c.fold_hold_s + c.stand_up_s;
    let node_s = 3.0 + stand_up_s + traj.phase_times.end_s + c.landing_s + stand_up_s + 1.5;
    let mut sim = Command::new(sim_binary().unwrap())
        .args(["--lockstep", "--robot", robot, "--lcm-url", &url])
        .arg("--world")
        .arg(&world)
        .args(["--duration", &(node_s + 0.5).to_string()])
        .arg("--log")
        .arg(&sim_log)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut node = Command::new(env!("CARGO_BIN_EXE_cheetah-jump"))
        .args(["--json", "--robot", robot, "--lcm-url", &url, "--auto-jump"])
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
    // The simulated time of the controller's last command: in lock-step the simulator stands still
    // between the node's exit and the zero-command feed below, so the last state seen live is the
    // last one the controller commanded.
    let end_time = last_time.get();
    assert!(end_time.is_finite(), "no simulator_state seen live");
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
        if m.time > end_time {
            break;
        }
        truth.push(TruthSample::from_simulator_state(&m).unwrap());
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
    // The sample the controller saw when it started the jump.
    let jump_start = truth
        .iter()
        .position(|s| s.t_s == t_jump)
        .expect("the jump's sample is in the simulator's log");
    for w in truth[jump_start..].windows(2) {
        let dt = w[1].t_s - w[0].t_s;
        assert!((dt - traj.dt_s).abs() < 1e-9, "lost a sample: dt {dt} s");
    }
    let facts = RunFacts {
        jump_start: Some(jump_start),
        final_state: end["state"].as_str().unwrap_or("?").to_string(),
        faults: end["faults"].as_u64().unwrap_or(u64::MAX) as u32,
        first_fault: events
            .iter()
            .find(|e| e["event"] == "state" && e["state"] == "fault")
            .map(|e| e["reason"].to_string()),
        collisions_in_jump_and_landing: 0,
        rejected_commands: 0,
    };
    let verdict = judge(&traj, &truth, &facts);
    println!("states {states:?}; end {end}\nverdict {verdict:?}");
    assert_eq!(
        states,
        ["stand_up", "stand", "crouch", "jump", "landing", "stand_up", "stand"],
        "state sequence"
    );
    assert!(verdict.landed, "did not land: {:?}", verdict.problems);
}
