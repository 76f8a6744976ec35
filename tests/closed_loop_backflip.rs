//! `cheetah-sim` (lock-step) and `cheetah-jump` as separate processes over udpm: the controller
//! stands the simulated robot up, holds, plays upstream's stock back flip (`mc_flip.dat`) and
//! lands; the test listens to the simulator's ground truth. A second run stops the simulator
//! under a standing robot: the controller's watchdog must fault. Needs a multicast route (run
//! inside the namespace of scripts/test or scripts/lcm-sandbox); without one it fails
//! when CHEETAH_REQUIRE_LCM=1 and is skipped (with the reason printed) otherwise.
mod controller_common;
use cheetah_jump::robot::rot_world_body_from_quat_wxyz;
use cheetah_lcm::{JumpRequestLcmt, JumpStatusLcmt, Lcm, SimulatorLcmt};
use controller_common::{sim_binary, unavailable, upstream_data};
use nalgebra::Vector3;
use std::cell::RefCell;
use std::process::{Child, Command, Stdio};
use std::rc::Rc;
use std::time::{Duration, Instant};

fn url(salt: u32) -> String {
    // A port of our own so that parallel runs in the same namespace do not cross.
    format!(
        "udpm://239.255.76.67:{}?ttl=0",
        7900 + (std::process::id() * 2 + salt) % 400
    )
}

/// Ground truth sample: (time s, unwrapped rotation about -y rad, height m, body z . world z).
type Truth = (f64, f64, f64, f64);

struct Run {
    /// Node JSON events.
    events: Vec<serde_json::Value>,
    /// Ground truth: (time, unwrapped rotation about -y, height, body z axis . world z).
    truth: Vec<Truth>,
    statuses: Vec<JumpStatusLcmt>,
}

/// Handles messages until the node exits. A lock-step simulator cannot finish without commands:
/// it is stopped once the node is done (its own --duration is longer).
/// `requests` are published once the node reports standing.
fn wait_node(
    lcm: &Lcm,
    node: &mut Child,
    sim: &mut Child,
    limit: Duration,
    statuses: &RefCell<Vec<JumpStatusLcmt>>,
    requests: &[JumpRequestLcmt],
) {
    let start = Instant::now();
    let mut sent = requests.is_empty();
    loop {
        lcm.handle_timeout(Duration::from_millis(20)).unwrap();
        if !sent
            && statuses
                .borrow()
                .iter()
                .any(|m| m.reason.starts_with("stand:"))
        {
            for r in requests {
                lcm.publish("jump_request", r).unwrap();
            }
            sent = true;
        }
        if node.try_wait().unwrap().is_some() {
            // Drain what is still queued.
            while lcm.handle_timeout(Duration::from_millis(50)).unwrap() {}
            let _ = sim.kill();
            let _ = sim.wait();
            return;
        }
        if start.elapsed() > limit {
            let _ = node.kill();
            let _ = sim.kill();
            panic!("cheetah-jump did not finish within {limit:?}");
        }
    }
}

fn run(url: &str, sim_s: f64, node_s: f64, node_args: &[&str]) -> Run {
    run_with_requests(url, sim_s, node_s, node_args, &[])
}

fn run_with_requests(
    url: &str,
    sim_s: f64,
    node_s: f64,
    node_args: &[&str],
    requests: &[JumpRequestLcmt],
) -> Run {
    let lcm = Lcm::new(Some(url)).unwrap();
    let truth: Rc<RefCell<Vec<Truth>>> = Rc::default();
    let tr = Rc::clone(&truth);
    let mut last_angle: Option<f64> = None;
    let mut turns = 0.0;
    lcm.subscribe("simulator_state", move |_, m: SimulatorLcmt, _| {
        let Ok(r) = rot_world_body_from_quat_wxyz(&m.quat) else {
            return;
        };
        let x = r * Vector3::x();
        let z = r * Vector3::z();
        // Rotation about the world y axis, positive nose down (a back flip goes negative).
        let a = (-x.z).atan2(x.x);
        if let Some(prev) = last_angle {
            let mut d = a - prev;
            while d > std::f64::consts::PI {
                d -= std::f64::consts::TAU;
            }
            while d < -std::f64::consts::PI {
                d += std::f64::consts::TAU;
            }
            turns += d;
        } else {
            turns = a;
        }
        last_angle = Some(a);
        tr.borrow_mut().push((m.time, turns, m.p[2], z.z));
    })
    .unwrap();
    let statuses: Rc<RefCell<Vec<JumpStatusLcmt>>> = Rc::default();
    let st = Rc::clone(&statuses);
    lcm.subscribe("jump_status", move |_, m: JumpStatusLcmt, _| {
        st.borrow_mut().push(m)
    })
    .unwrap();
    let mut sim = Command::new(sim_binary().unwrap())
        .args(["--lockstep", "--json", "--lcm-url", url])
        .args(["--duration", &sim_s.to_string()])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut node = Command::new(env!("CARGO_BIN_EXE_cheetah-jump"))
        .args(["--json", "--lcm-url", url])
        .args(["--duration", &node_s.to_string()])
        .args(node_args)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    wait_node(
        &lcm,
        &mut node,
        &mut sim,
        Duration::from_secs(240),
        &statuses,
        requests,
    );
    let out = node.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "cheetah-jump failed: {:?}",
        out.status
    );
    let events = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    let truth = truth.borrow().clone();
    let statuses = statuses.borrow().clone();
    Run {
        events,
        truth,
        statuses,
    }
}

fn states(r: &Run) -> Vec<String> {
    r.events
        .iter()
        .filter(|e| e["event"] == "state")
        .map(|e| e["state"].as_str().unwrap().to_string())
        .collect()
}

#[test]
fn stand_up_hold_and_stock_backflip_in_the_simulator() {
    if unavailable().is_some() {
        return;
    }
    let dat = upstream_data().join("mc_flip.dat");
    let r = run(
        &url(0),
        9.0,
        8.0,
        &["--dat", dat.to_str().unwrap(), "--auto-jump"],
    );
    for e in &r.events {
        println!("{e}");
    }
    assert_eq!(
        states(&r),
        ["stand_up", "stand", "crouch", "jump", "landing", "stand"],
        "state sequence"
    );
    let end = r.events.iter().find(|e| e["event"] == "end").unwrap();
    assert_eq!(end["faults"], 0);
    assert_eq!(end["state"], "stand");
    // Ground truth: a full backward turn, a real flight, and upright and standing at the end.
    let (t_end, turns, z_end, up_end) = *r.truth.last().unwrap();
    let apex = r.truth.iter().map(|s| s.2).fold(f64::MIN, f64::max);
    let min_up = r.truth.iter().map(|s| s.3).fold(f64::MAX, f64::min);
    println!(
        "simulated {t_end:.3} s: rotation {turns:.3} rad, apex {apex:.3} m, final height {z_end:.3} m, final up {up_end:.3}, lowest up {min_up:.3}"
    );
    assert!(
        (turns + std::f64::consts::TAU).abs() < 0.5,
        "a back flip turns by -2 pi: {turns}"
    );
    assert!(min_up < -0.9, "upside down in the air: {min_up}");
    assert!(up_end > 0.95, "upright at the end: {up_end}");
    assert!(z_end > 0.2, "standing at the end: {z_end} m");
    assert!(apex > z_end + 0.15, "a flight: apex {apex} m");
    // jump_status went through the wire states of a jump and ended done.
    let wire: Vec<i8> = r.statuses.iter().map(|s| s.state).collect();
    for s in [
        JumpStatusLcmt::STATE_PREPARE,
        JumpStatusLcmt::STATE_TAKEOFF,
        JumpStatusLcmt::STATE_FLIGHT,
        JumpStatusLcmt::STATE_LANDING,
    ] {
        assert!(wire.contains(&s), "jump_status state {s} never sent");
    }
    let last = r.statuses.last().unwrap();
    assert_eq!(last.state, JumpStatusLcmt::STATE_DONE, "{}", last.reason);
    assert_eq!(last.trajectory_name, "mc_flip.dat");
    assert_eq!(last.request_number, 1);
}

#[test]
fn the_watchdog_faults_when_the_simulator_stops() {
    if unavailable().is_some() {
        return;
    }
    let r = run(&url(1), 3.0, 5.0, &[]);
    let s = states(&r);
    assert_eq!(&s[..3], ["stand_up", "stand", "fault"], "{s:?}");
    let fault = r
        .events
        .iter()
        .find(|e| e["event"] == "state" && e["state"] == "fault")
        .unwrap();
    assert_eq!(fault["fault_code"], JumpStatusLcmt::FAULT_STALE_INPUT);
    assert!(fault["reason"]
        .as_str()
        .unwrap()
        .contains("leg_control_data stale"));
    let f = r
        .statuses
        .iter()
        .find(|m| m.state == JumpStatusLcmt::STATE_FAULT)
        .unwrap();
    assert_eq!(f.fault_code, JumpStatusLcmt::FAULT_STALE_INPUT);
}

#[test]
fn bad_requests_over_lcm_get_fault_replies() {
    if unavailable().is_some() {
        return;
    }
    let req = |n: i64, motion: i8| JumpRequestLcmt {
        request_number: n,
        motion,
        ..Default::default()
    };
    let mut nan = req(2, JumpRequestLcmt::MOTION_BACK_FLIP);
    nan.target_pitch_rad = f32::NAN;
    let mut obstacle = req(4, JumpRequestLcmt::MOTION_BACK_FLIP);
    obstacle.num_obstacles = 1;
    obstacle.obstacle_x_m = vec![0.2];
    obstacle.obstacle_y_m = vec![0.0];
    obstacle.obstacle_length_m = vec![-0.1];
    obstacle.obstacle_width_m = vec![0.3];
    obstacle.obstacle_height_m = vec![0.1];
    let requests = [
        req(1, 9),
        nan,
        req(3, JumpRequestLcmt::MOTION_FRONT_JUMP),
        obstacle,
        // Acted on once: the same number again gets no second reply.
        req(3, JumpRequestLcmt::MOTION_FRONT_JUMP),
    ];
    let dat = upstream_data().join("mc_flip.dat");
    let r = run_with_requests(
        &url(2),
        5.0,
        4.0,
        &["--dat", dat.to_str().unwrap()],
        &requests,
    );
    let reply = |n: i64| {
        let v: Vec<&JumpStatusLcmt> = r
            .statuses
            .iter()
            .filter(|m| m.request_number == n && m.fault_code != JumpStatusLcmt::FAULT_NONE)
            .collect();
        assert_eq!(v.len(), 1, "request {n}: {v:?}");
        v[0].clone()
    };
    let r1 = reply(1);
    assert_eq!(r1.fault_code, JumpStatusLcmt::FAULT_BAD_REQUEST);
    assert!(r1.reason.contains("unknown motion code 9"), "{}", r1.reason);
    let r2 = reply(2);
    assert_eq!(r2.fault_code, JumpStatusLcmt::FAULT_BAD_REQUEST);
    assert!(r2.reason.contains("target_pitch_rad"), "{}", r2.reason);
    let r3 = reply(3);
    assert_eq!(r3.fault_code, JumpStatusLcmt::FAULT_NO_TRAJECTORY);
    assert!(r3.reason.contains("back flip"), "{}", r3.reason);
    assert_eq!(reply(4).fault_code, JumpStatusLcmt::FAULT_BAD_REQUEST);
    // None of it moved the robot: still standing, no fault.
    assert_eq!(states(&r), ["stand_up", "stand"]);
    let end = r.events.iter().find(|e| e["event"] == "end").unwrap();
    assert_eq!(end["faults"], 0);
}
