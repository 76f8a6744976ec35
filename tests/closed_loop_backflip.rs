//! `cheetah-sim` (lock-step) and `cheetah-jump` as separate processes over udpm: the controller
//! stands the simulated robot up, holds, plays upstream's stock back flip (`mc_flip.dat`) and
//! lands; the test listens to the simulator's ground truth. The same flip started as upstream's
//! robot is, by `control_mode` 9 on `interface_request` from a C client built only from
//! `lcm-gen -c` output of upstream's field lists, and answered on `interface_response`. A run
//! stops the simulator under a standing robot: the controller's watchdog must fault. Needs a
//! multicast route (run
//! inside the namespace of scripts/test or scripts/lcm-sandbox); without one it fails
//! when CHEETAH_REQUIRE_LCM=1 and is skipped (with the reason printed) otherwise.
mod controller_common;
use cheetah_jump::controller::ControllerConfig;
use cheetah_jump::robot::rot_world_body_from_quat_wxyz;
use cheetah_lcm::{JumpRequestLcmt, JumpStatusLcmt, Lcm, SimulatorLcmt};
use controller_common::{build_lcm_gen_client, is_reply, sim_binary, unavailable, upstream_data};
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
/// `on_standing` runs once, when the node first reports standing.
fn wait_node(
    lcm: &Lcm,
    node: &mut Child,
    sim: &mut Child,
    limit: Duration,
    statuses: &RefCell<Vec<JumpStatusLcmt>>,
    mut on_standing: Option<&mut dyn FnMut(&Lcm)>,
) {
    let start = Instant::now();
    loop {
        lcm.handle_timeout(Duration::from_millis(20)).unwrap();
        if on_standing.is_some()
            && statuses
                .borrow()
                .iter()
                .any(|m| m.reason.starts_with("stand:"))
        {
            if let Some(f) = on_standing.take() {
                f(lcm);
            }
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

/// The fold of the node's default stand-up (the ramp and its hold), s: every stand-up takes it
/// before the rise.
fn fold_s() -> f64 {
    let c = ControllerConfig::default();
    c.fold_s + c.fold_hold_s
}

/// The recovery stand after a landing (the fold and the rise), s.
fn recovery_stand_s() -> f64 {
    fold_s() + ControllerConfig::default().stand_up_s
}

fn run(url: &str, sim_s: f64, node_s: f64, node_args: &[&str]) -> Run {
    run_with(url, sim_s, node_s, node_args, None)
}

fn run_with_requests(
    url: &str,
    sim_s: f64,
    node_s: f64,
    node_args: &[&str],
    requests: &[JumpRequestLcmt],
) -> Run {
    // One at a time, the next after the reply to the previous one (or 300 ms without one, for a
    // request that gets none): the node acts on one request per period and drops (and counts)
    // the others of the same period.
    let mut send = |lcm: &Lcm| {
        let answered: Rc<std::cell::Cell<i64>> = Rc::default();
        let a = Rc::clone(&answered);
        let sub = lcm
            .subscribe("jump_status", move |_, m: JumpStatusLcmt, _| {
                if is_reply(&m) {
                    a.set(m.request_number);
                }
            })
            .unwrap();
        for r in requests {
            answered.set(i64::MIN);
            lcm.publish("jump_request", r).unwrap();
            let t0 = Instant::now();
            while answered.get() != r.request_number && t0.elapsed() < Duration::from_millis(300) {
                lcm.handle_timeout(Duration::from_millis(5)).unwrap();
            }
        }
        lcm.unsubscribe(&sub).unwrap();
    };
    run_with(url, sim_s, node_s, node_args, Some(&mut send))
}

/// Runs the simulator and the node; `on_standing` runs once the node stands.
fn run_with(
    url: &str,
    sim_s: f64,
    node_s: f64,
    node_args: &[&str],
    on_standing: Option<&mut dyn FnMut(&Lcm)>,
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
        on_standing,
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
    let extra = fold_s() + recovery_stand_s();
    let r = run(
        &url(0),
        9.0 + extra,
        8.0 + extra,
        &["--dat", dat.to_str().unwrap(), "--auto-jump"],
    );
    assert_flipped_and_landed(&r, 1);
}

/// The stock back flip's run: the states, a full backward turn, a flight, upright and standing at
/// the end, the wire states of a jump, done under request `request_number`.
fn assert_flipped_and_landed(r: &Run, request_number: i64) {
    for e in &r.events {
        println!("{e}");
    }
    assert_eq!(
        states(r),
        ["stand_up", "stand", "crouch", "jump", "landing", "stand_up", "stand"],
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
    assert_eq!(last.request_number, request_number);
}

/// Upstream's field lists of `control_parameter_request_lcmt` and `control_parameter_respones_lcmt`
/// (Cheetah-Software's `lcm-types/*.lcm`), written here rather than taken from this repository's
/// `.lcm` files: the client knows nothing of this project.
const UPSTREAM_REQUEST_LCM: &str = "struct control_parameter_request_lcmt\n{\n  int8_t name[64];\n  int64_t requestNumber;\n  int8_t value[64];\n  int8_t parameterKind;\n  int8_t requestKind;\n}\n";
const UPSTREAM_RESPONSE_LCM: &str = "struct control_parameter_respones_lcmt\n{\n  int8_t name[64];\n  int64_t requestNumber;\n  int8_t value[64];\n  int8_t parameterKind;\n  int8_t requestKind;\n}\n";

/// A C program, as upstream's GUI sends a mode: `client URL NUMBER MODE TIMEOUT_S` publishes
/// `control_mode` = MODE (a double, requestKind 1 SET_ROBOT_PARAM_BY_NAME, parameterKind 1 DOUBLE)
/// on interface_request and prints the interface_response with that number, or exits 1.
const CLIENT_C: &str = r#"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <lcm/lcm.h>
#include "control_parameter_request_lcmt.h"
#include "control_parameter_respones_lcmt.h"
static int64_t want; static int got;
static void on_response(const lcm_recv_buf_t *rb, const char *ch,
                        const control_parameter_respones_lcmt *m, void *u) {
    (void)rb; (void)ch; (void)u;
    if (m->requestNumber != want) return;
    double v; memcpy(&v, m->value, sizeof v);
    char name[65]; memcpy(name, m->name, 64); name[64] = 0;
    printf("response requestNumber=%lld name=%s value=%g parameterKind=%d requestKind=%d\n",
           (long long)m->requestNumber, name, v, m->parameterKind, m->requestKind);
    got = 1;
}
int main(int argc, char **argv) {
    if (argc != 5) return 2;
    lcm_t *lcm = lcm_create(argv[1]); if (!lcm) return 2;
    want = atoll(argv[2]); double mode = atof(argv[3]); double timeout = atof(argv[4]);
    control_parameter_respones_lcmt_subscribe(lcm, "interface_response", on_response, NULL);
    control_parameter_request_lcmt req; memset(&req, 0, sizeof req);
    strcpy((char *)req.name, "control_mode");
    req.requestNumber = want; memcpy(req.value, &mode, sizeof mode);
    req.parameterKind = 1; req.requestKind = 1;
    control_parameter_request_lcmt_publish(lcm, "interface_request", &req);
    for (double waited = 0; !got && waited < timeout; waited += 0.05) lcm_handle_timeout(lcm, 50);
    lcm_destroy(lcm);
    return got ? 0 : 1;
}
"#;

/// Builds the client from `lcm-gen -c` of upstream's field lists and `CLIENT_C`.
fn build_client(dir: &std::path::Path) -> std::path::PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let req = dir.join("control_parameter_request_lcmt.lcm");
    let resp = dir.join("control_parameter_respones_lcmt.lcm");
    std::fs::write(&req, UPSTREAM_REQUEST_LCM).unwrap();
    std::fs::write(&resp, UPSTREAM_RESPONSE_LCM).unwrap();
    build_lcm_gen_client(dir, &[req, resp], CLIENT_C)
}

/// Runs the simulator and the node with `mc_flip.dat` loaded (no --auto-jump); once the node
/// stands, the C client sends `control_mode` = `mode` as request 1. Returns the run and the
/// client's output (its exit status says whether the response arrived).
fn run_mode_client(salt: u32, mode: &str, sim_s: f64, node_s: f64) -> (Run, std::process::Output) {
    let dir = std::env::temp_dir().join(format!("cheetah-mode-{salt}-{}", std::process::id()));
    let client = build_client(&dir);
    let u = url(salt);
    let mut answer: Option<std::process::Child> = None;
    let mut send = |_: &Lcm| {
        answer = Some(
            Command::new(&client)
                .args([u.as_str(), "1", mode, "5"])
                .stdout(Stdio::piped())
                .spawn()
                .unwrap(),
        );
    };
    let dat = upstream_data().join("mc_flip.dat");
    let r = run_with(
        &u,
        sim_s,
        node_s,
        &["--dat", dat.to_str().unwrap()],
        Some(&mut send),
    );
    let out = answer
        .expect("the node never stood")
        .wait_with_output()
        .unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    (r, out)
}

#[test]
fn upstreams_control_mode_9_from_an_lcm_gen_client_starts_the_back_flip() {
    if unavailable().is_some() {
        return;
    }
    let (r, out) = run_mode_client(
        3,
        "9",
        9.0 + fold_s() + recovery_stand_s(),
        8.0 + fold_s() + recovery_stand_s(),
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "no interface_response: {text}");
    assert_eq!(
        text.trim(),
        "response requestNumber=1 name=control_mode value=9 parameterKind=1 requestKind=1"
    );
    assert_flipped_and_landed(&r, 1);
    let accepted = r
        .statuses
        .iter()
        .find(|m| m.request_number == 1 && m.reason.contains("request accepted"))
        .expect("no jump_status reply to the request");
    assert!(accepted.reason.contains("back flip"), "{}", accepted.reason);
}

#[test]
fn a_control_mode_we_do_not_have_is_answered_and_refused_with_the_reason() {
    if unavailable().is_some() {
        return;
    }
    let (r, out) = run_mode_client(4, "4", 5.0 + fold_s(), 4.0 + fold_s());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "no interface_response: {text}");
    assert!(
        text.contains("requestNumber=1 name=control_mode value=4"),
        "{text}"
    );
    let refused: Vec<&JumpStatusLcmt> = r
        .statuses
        .iter()
        .filter(|m| m.request_number == 1 && m.fault_code == JumpStatusLcmt::FAULT_BAD_REQUEST)
        .collect();
    assert_eq!(
        refused.len(),
        1,
        "{:?}",
        r.statuses.iter().map(|m| &m.reason).collect::<Vec<_>>()
    );
    assert!(
        refused[0].reason.contains("control_mode 4 (locomotion)"),
        "{}",
        refused[0].reason
    );
    assert_eq!(states(&r), ["stand_up", "stand"], "the robot did not move");
}

#[test]
fn the_watchdog_faults_when_the_simulator_stops() {
    if unavailable().is_some() {
        return;
    }
    let r = run(&url(1), 3.0 + fold_s(), 5.0 + fold_s(), &[]);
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
        obstacle.clone(),
        // Acted on once: the same number again gets no second reply.
        obstacle,
        // An older number is refused (not acted on again), with a reply that says which to send.
        req(3, JumpRequestLcmt::MOTION_FRONT_JUMP),
    ];
    let dat = upstream_data().join("mc_flip.dat");
    let r = run_with_requests(
        &url(2),
        11.0 + fold_s(),
        10.0 + fold_s(),
        &["--dat", dat.to_str().unwrap()],
        &requests,
    );
    let replies = |n: i64| -> Vec<JumpStatusLcmt> {
        r.statuses
            .iter()
            .filter(|m| m.request_number == n && m.fault_code != JumpStatusLcmt::FAULT_NONE)
            .cloned()
            .collect()
    };
    let reply = |n: i64| {
        let v = replies(n);
        assert_eq!(v.len(), 1, "request {n}: {v:?}");
        v[0].clone()
    };
    let r1 = reply(1);
    assert_eq!(r1.fault_code, JumpStatusLcmt::FAULT_BAD_REQUEST);
    assert!(r1.reason.contains("unknown motion code 9"), "{}", r1.reason);
    let r2 = reply(2);
    assert_eq!(r2.fault_code, JumpStatusLcmt::FAULT_BAD_REQUEST);
    assert!(r2.reason.contains("target_pitch_rad"), "{}", r2.reason);
    let r3 = replies(3);
    assert_eq!(r3.len(), 2, "{r3:?}");
    assert_eq!(r3[0].fault_code, JumpStatusLcmt::FAULT_NO_TRAJECTORY);
    assert!(r3[0].reason.contains("back flip"), "{}", r3[0].reason);
    assert_eq!(r3[1].fault_code, JumpStatusLcmt::FAULT_BAD_REQUEST);
    assert!(
        r3[1].reason.contains("request_number 3 refused: send 5"),
        "{}",
        r3[1].reason
    );
    assert_eq!(reply(4).fault_code, JumpStatusLcmt::FAULT_BAD_REQUEST);
    // None of it moved the robot: still standing, no fault.
    assert_eq!(states(&r), ["stand_up", "stand"]);
    let end = r.events.iter().find(|e| e["event"] == "end").unwrap();
    assert_eq!(end["faults"], 0);
}
