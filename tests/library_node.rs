//! Issue 11's "done when": `cheetah-jump --library DIR` against `cheetah-sim --lockstep`, separate
//! processes over udpm, driven by a C client built from nothing but `lcm-gen -c` output of this
//! repository's `jump_request_lcmt.lcm` and `jump_status_lcmt.lcm`. The library is built in the
//! test's directory by `jump-library build` from [`SPEC`] (front jumps of 0.3 and 0.4 m, a 90 deg
//! spin, a back flip), which keeps only the plans that land (a task without one is listed apart
//! and its request refused as the library's), and proved in process by `jump-library verify
//! --library` (the same judge).
//! The client sends, one after the other: a front jump of 0.3 m (an entry), one of 0.37 m (between
//! entries: planned on the node's worker), the 90 deg spin, the back flip, and a front jump of 1 m
//! (far outside the library). Asserted: every request gets its `jump_status` reply; the far one
//! a refusal (FAULT_NO_TRAJECTORY) with the reason and its distance from the nearest entry; each
//! accepted one names its entry (or plan) and distance and is played to the end (takeoff, then
//! landing). The simulator's ground truth is judged per jump by the one judge
//! (`cheetah_jump::judge`) in the jump's start frame: a jump whose entry `verify` proves, with the
//! index's errors inside the wire margin (`judge::WIRE_MARGIN`), must land over udpm too, and so
//! must the 0.37 m plan when the two entries it lies between do; the others are printed, and
//! `every_jump_of_the_sequence_lands` asserts them all. The back flip, played after three
//! landings, starts from the stance its proof started from: every landing is followed by the
//! recovery stand (fold, stand up; docs/controller.md, "A jump after a landing"). Needs a multicast
//! route (scripts/test or scripts/lcm-sandbox); without one it fails when CHEETAH_REQUIRE_LCM=1
//! and is skipped (with the reason) otherwise.
mod controller_common;
use cheetah_jump::controller::{JumpRequest, RequestMotion};
use cheetah_jump::judge::{judge, RunFacts, TruthSample, Verdict};
use cheetah_jump::library::runtime::{replan, ReplanSettings, RequestQuery};
use cheetah_jump::library::Library;
use cheetah_jump::robot::RobotDescription;
use cheetah_jump::trajectory::Trajectory;
use cheetah_lcm::{JumpStatusLcmt, Lcm, SimulatorLcmt};
use controller_common::{
    build_lcm_gen_client, is_reply, jump_library_binary, sim_binary, status_state, unavailable,
};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::rc::Rc;
use std::time::{Duration, Instant};

/// The test's library: the entries the sequence plays, and a back flip 0.3 m behind, which is an
/// entry when the build proves one and is otherwise listed apart with its reason.
const SPEC: &str = "robot: mini-cheetah
base_seed: 1
seeds_per_task: 2
families:
  - motion: front-jump
    dx_m: [0.3, 0.4]
  - motion: yaw-spin
    rotation_deg: [90]
  - motion: back-flip
    dx_m: [-0.3]
";

/// The back flip's entry name (when the build proves it).
const BACK_FLIP: &str = "back-flip_dx-0.300";

/// Whether the library holds the back flip (its request is played, else refused).
fn has_back_flip(run: &SequenceRun) -> bool {
    run.library
        .index
        .entries
        .iter()
        .any(|e| e.name == BACK_FLIP)
}

/// Whether request `n` was accepted (its reply carries no fault).
fn accepted(run: &SequenceRun, n: i64) -> bool {
    run.requests[&n]
        .reply
        .as_ref()
        .is_some_and(|r| r.fault_code == 0)
}

/// The sequence: (request number, motion code, dx, yaw, pitch), what it is.
const SEQUENCE: [(i64, i8, f32, f32, f32, &str); 5] = [
    (1, 0, 0.3, 0.0, 0.0, "front jump 0.3 m (an entry)"),
    (2, 0, 0.37, 0.0, 0.0, "front jump 0.37 m (between entries)"),
    (
        3,
        3,
        0.0,
        std::f32::consts::FRAC_PI_2,
        0.0,
        "spin 90 deg (an entry)",
    ),
    (
        4,
        1,
        -0.3,
        0.0,
        -std::f32::consts::TAU,
        "back flip (an entry)",
    ),
    (
        5,
        0,
        1.0,
        0.0,
        0.0,
        "front jump 1 m (far outside the library)",
    ),
];

/// A port of our own per sequence so that parallel runs in the same namespace do not cross.
fn url(run: u32) -> String {
    format!(
        "udpm://239.255.76.67:{}?ttl=0",
        8800 + (std::process::id() * 2 + run) % 400
    )
}

/// A C client: `client URL SETTLE_S TIMEOUT_S N,MOTION,DX,DY,DZ,YAW,PITCH ...` publishes each
/// request on jump_request once the previous one is finished (its jump_status says done, or a
/// fault code), the robot stood for SETTLE_S and reports standing again ("stand: "), and prints
/// every distinct jump_status of each request number:
/// `status N state=S fault=F distance=D name=NAME reason=REASON`.
const CLIENT_C: &str = r#"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/time.h>
#include <lcm/lcm.h>
#include "jump_request_lcmt.h"
#include "jump_status_lcmt.h"
static int64_t want; static int finished; static int standing; static char last[4096];
static double now(void) { struct timeval t; gettimeofday(&t, NULL); return t.tv_sec + 1e-6 * t.tv_usec; }
static void on_status(const lcm_recv_buf_t *rb, const char *ch, const jump_status_lcmt *m, void *u) {
    (void)rb; (void)ch; (void)u;
    standing = strncmp(m->reason, "stand: ", 7) == 0;
    if (m->request_number != want) return;
    char line[4096];
    snprintf(line, sizeof line, "status %lld state=%d fault=%d distance=%.4f name=%s reason=%s",
             (long long)m->request_number, m->state, m->fault_code, m->library_distance,
             m->trajectory_name, m->reason);
    /* The playing status carries the time played: print a line per state, name and fault. */
    char key[4096];
    snprintf(key, sizeof key, "%d %d %s %.40s", m->state, m->fault_code, m->trajectory_name, m->reason);
    if (strcmp(key, last) != 0) { printf("%s\n", line); fflush(stdout); strcpy(last, key); }
    if (m->state == JUMP_STATUS_LCMT_STATE_DONE || m->fault_code != JUMP_STATUS_LCMT_FAULT_NONE)
        finished = 1;
}
static void wait_for(lcm_t *lcm, int *flag, double timeout) {
    double t0 = now();
    while (!*flag && now() - t0 < timeout) lcm_handle_timeout(lcm, 20);
}
int main(int argc, char **argv) {
    if (argc < 5) return 2;
    lcm_t *lcm = lcm_create(argv[1]); if (!lcm) return 2;
    double settle = atof(argv[2]), timeout = atof(argv[3]);
    jump_status_lcmt_subscribe(lcm, "jump_status", on_status, NULL);
    for (int k = 4; k < argc; k++) {
        jump_request_lcmt r; memset(&r, 0, sizeof r);
        long long n; int motion;
        if (sscanf(argv[k], "%lld,%d,%f,%f,%f,%f,%f", &n, &motion, &r.target_dx_m, &r.target_dy_m,
                   &r.target_dz_m, &r.target_yaw_rad, &r.target_pitch_rad) != 7) return 2;
        r.request_number = n; r.motion = (int8_t)motion; r.num_obstacles = 0;
        r.utime = (int64_t)(now() * 1e6);
        want = n; finished = 0; last[0] = 0;
        jump_request_lcmt_publish(lcm, "jump_request", &r);
        wait_for(lcm, &finished, timeout);
        if (!finished) printf("timeout %lld\n", n);
        double t0 = now();
        while (now() - t0 < settle) lcm_handle_timeout(lcm, 20);
        standing = 0;
        wait_for(lcm, &standing, timeout);
        if (!standing) printf("not standing after %lld\n", n);
        fflush(stdout);
    }
    lcm_destroy(lcm);
    return 0;
}
"#;

fn build_client(dir: &Path) -> PathBuf {
    let lcm_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("lcm-types/lcm");
    let files = [
        lcm_dir.join("jump_request_lcmt.lcm"),
        lcm_dir.join("jump_status_lcmt.lcm"),
    ];
    build_lcm_gen_client(dir, &files, CLIENT_C)
}

/// What one request got: the client's lines for it, its reply, the node's statuses.
#[derive(Debug, Default)]
struct RequestRun {
    client_lines: Vec<String>,
    /// The first jump_status of the request that is not a state status.
    reply: Option<JumpStatusLcmt>,
    statuses: Vec<JumpStatusLcmt>,
    /// Sample index when its first takeoff status arrived, and when its first status did.
    jump_start: Option<usize>,
    first_status: Option<usize>,
}

struct SequenceRun {
    dir: PathBuf,
    library: Library,
    robot: RobotDescription,
    /// Entry name -> whether `jump-library verify --library` saw it land.
    proved: BTreeMap<String, bool>,
    requests: BTreeMap<i64, RequestRun>,
    samples: Vec<TruthSample>,
    node_events: Vec<serde_json::Value>,
}

fn run_sequence() -> Option<SequenceRun> {
    if unavailable().is_some() {
        return None;
    }
    // One sequence at a time (with --include-ignored both tests run), each with its own URL and
    // directory.
    static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());
    static RUNS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let k = RUNS.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    let planner = jump_library_binary().expect("jump-library is built next to cheetah-jump");
    let dir = std::env::temp_dir().join(format!("cheetah-library-node-{}-{k}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("spec.yaml");
    std::fs::write(&spec, SPEC).unwrap();
    let lib_dir = dir.join("library");
    let out = Command::new(&planner)
        .args(["build", "--quiet", "--json", "--spec"])
        .arg(&spec)
        .arg("--out")
        .arg(&lib_dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "jump-library build: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let library = Library::load(&lib_dir).unwrap();
    let names: Vec<&str> = library
        .index
        .entries
        .iter()
        .map(|e| e.name.as_str())
        .collect();
    println!("library: {names:?}");
    for want in [
        "front-jump_dx0.300",
        "front-jump_dx0.400",
        "yaw-spin_rot90.0",
    ] {
        assert!(
            names.contains(&want),
            "the build planned no {want}: {names:?}"
        );
    }
    // The build keeps only plans that land: the back flip is an entry or listed apart with the
    // reason, as not landed (a plan that did not land: issue 10) or as failed (no feasible plan).
    if !names.contains(&BACK_FLIP) {
        let not_landed = library
            .index
            .not_landed
            .iter()
            .find(|e| e.name == BACK_FLIP);
        let failed = library.index.failed.iter().find(|e| e.name == BACK_FLIP);
        match (not_landed, failed) {
            (Some(n), None) => {
                assert!(!n.reason.is_empty(), "{BACK_FLIP}: no reason given");
                println!("{BACK_FLIP} not landed: {}", n.reason);
            }
            (None, Some(f)) => {
                assert!(!f.level_name.is_empty(), "{BACK_FLIP}: no level named");
                println!("{BACK_FLIP} failed: level {} ({})", f.level, f.level_name);
            }
            other => panic!("{BACK_FLIP} is not an entry and not listed once apart: {other:?}"),
        }
    }
    // The in-process proof of every entry, by the same judge.
    let out = Command::new(&planner)
        .args(["verify", "--json", "--library"])
        .arg(&lib_dir)
        .output()
        .unwrap();
    let verified: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "verify --json: {e}: {}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    let proved: BTreeMap<String, bool> = verified["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            (
                r["name"].as_str().unwrap().to_string(),
                r["report"]["landed"].as_bool().unwrap_or(false),
            )
        })
        .collect();
    println!("jump-library verify --library: {proved:?}");
    let client = build_client(&dir);
    let robot = RobotDescription::builtin("mini-cheetah").unwrap();

    let u = url(k);
    let lcm = Lcm::new(Some(&u)).unwrap();
    let samples: Rc<RefCell<Vec<TruthSample>>> = Rc::default();
    let s = Rc::clone(&samples);
    lcm.subscribe("simulator_state", move |_, m: SimulatorLcmt, _| {
        if let Ok(t) = TruthSample::from_simulator_state(&m) {
            s.borrow_mut().push(t);
        }
    })
    .unwrap();
    let requests: Rc<RefCell<BTreeMap<i64, RequestRun>>> = Rc::default();
    let standing = Rc::new(std::cell::Cell::new(false));
    let (r, s, st) = (
        Rc::clone(&requests),
        Rc::clone(&samples),
        Rc::clone(&standing),
    );
    lcm.subscribe("jump_status", move |_, m: JumpStatusLcmt, _| {
        if m.reason.starts_with("stand: ") {
            st.set(true);
        }
        let k = s.borrow().len().saturating_sub(1);
        let mut all = r.borrow_mut();
        let run = all.entry(m.request_number).or_default();
        run.first_status.get_or_insert(k);
        if m.state == JumpStatusLcmt::STATE_TAKEOFF {
            run.jump_start.get_or_insert(k);
        }
        if run.reply.is_none() && is_reply(&m) {
            run.reply = Some(m.clone());
        }
        run.statuses.push(m);
    })
    .unwrap();
    let mut sim = Command::new(sim_binary().unwrap())
        .args([
            "--lockstep",
            "--json",
            "--robot",
            "mini-cheetah",
            "--lcm-url",
            &u,
        ])
        .args(["--duration", "900"])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut node = Command::new(env!("CARGO_BIN_EXE_cheetah-jump"))
        .args(["--json", "--robot", "mini-cheetah", "--lcm-url", &u])
        .args(["--duration", "900", "--library"])
        .arg(&lib_dir)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = node.stdout.take().unwrap();
    let node_out = std::thread::spawn(move || {
        BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
            .collect::<Vec<String>>()
    });
    let t0 = Instant::now();
    while !standing.get() {
        lcm.handle_timeout(Duration::from_millis(20)).unwrap();
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the node never stood"
        );
        assert!(node.try_wait().unwrap().is_none(), "cheetah-jump exited");
    }
    let args: Vec<String> = SEQUENCE
        .iter()
        .map(|(n, m, dx, yaw, pitch, _)| format!("{n},{m},{dx},0,0,{yaw},{pitch}"))
        .collect();
    let mut c = Command::new(&client)
        .args([u.as_str(), "1.0", "30"])
        .args(&args)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while c.try_wait().unwrap().is_none() {
        lcm.handle_timeout(Duration::from_millis(20)).unwrap();
        if t0.elapsed() > Duration::from_secs(400) {
            let _ = c.kill();
            let _ = node.kill();
            let _ = sim.kill();
            panic!("the client did not finish the sequence within 400 s");
        }
    }
    let client_out = c.wait_with_output().unwrap();
    // Stop the node as a user would (SIGTERM: summary, exit 143), then the lock-step simulator.
    let pid = node.id().to_string();
    assert!(Command::new("kill")
        .args(["-s", "TERM", &pid])
        .status()
        .unwrap()
        .success());
    let t1 = Instant::now();
    while node.try_wait().unwrap().is_none() {
        lcm.handle_timeout(Duration::from_millis(20)).unwrap();
        assert!(
            t1.elapsed() < Duration::from_secs(20),
            "no exit after SIGTERM"
        );
    }
    let _ = sim.kill();
    let _ = sim.wait();
    let node_events: Vec<serde_json::Value> = node_out
        .join()
        .unwrap()
        .iter()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    let mut requests = requests.take();
    for line in String::from_utf8_lossy(&client_out.stdout).lines() {
        println!("client: {line}");
        let n = line
            .split_whitespace()
            .nth(1)
            .or_else(|| line.split_whitespace().last())
            .and_then(|w| w.parse::<i64>().ok());
        if let Some(n) = n {
            requests
                .entry(n)
                .or_default()
                .client_lines
                .push(line.to_string());
        }
    }
    let samples = samples.take();
    Some(SequenceRun {
        dir,
        library,
        robot,
        proved,
        requests,
        samples,
        node_events,
    })
}

/// The samples of one jump, from its start to the next request's first status (or the end); the
/// judge measures them in the jump's start frame.
fn jump_samples(run: &SequenceRun, n: i64) -> (Vec<TruthSample>, RunFacts) {
    let r = &run.requests[&n];
    let start = r.jump_start.expect("the jump never took off");
    let end = run
        .requests
        .range(n + 1..)
        .find_map(|(_, later)| later.first_status)
        .unwrap_or(run.samples.len())
        .max(start + 1)
        .min(run.samples.len());
    let window = run.samples[start..end].to_vec();
    // The request's own statuses: faults while it ran, and the state it ended in.
    let faults = r
        .statuses
        .windows(2)
        .filter(|w| w[1].state == JumpStatusLcmt::STATE_FAULT && w[0].state != w[1].state)
        .count() as u32;
    let first_fault = r
        .statuses
        .iter()
        .find(|m| m.state == JumpStatusLcmt::STATE_FAULT)
        .map(|m| m.reason.clone());
    let final_state = r
        .statuses
        .last()
        .and_then(status_state)
        .unwrap_or("?")
        .to_string();
    let facts = RunFacts {
        jump_start: Some(0),
        final_state,
        faults,
        first_fault,
        ..RunFacts::default()
    };
    (window, facts)
}

/// The trajectory request `n` played: its library entry's file, or for a plan made for it the
/// same replan in process (DE is reproducible for a seed; the node's default settings).
fn played_trajectory(run: &SequenceRun, n: i64) -> Trajectory {
    let name = played_name(run, n);
    if let Some(e) = run.library.index.entries.iter().find(|e| e.name == name) {
        return run.library.trajectory(e).unwrap();
    }
    assert!(name.starts_with("planned:"), "unknown trajectory `{name}`");
    let (_, motion, dx, yaw, pitch, _) = SEQUENCE.iter().find(|s| s.0 == n).unwrap();
    let mut req = JumpRequest::new(n, RequestMotion::from_code(*motion));
    req.target_dx_m = *dx as f64;
    req.target_yaw_rad = *yaw as f64;
    req.target_pitch_rad = *pitch as f64;
    let q = RequestQuery::of(&req).unwrap();
    let lib = &run.library;
    let query = q.query();
    let (nearest, _) = lib.select_with_distance(&query).unwrap();
    let i = lib
        .index
        .entries
        .iter()
        .position(|e| e.name == nearest.name)
        .unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let plan = replan(
        &run.robot,
        lib,
        &q,
        i,
        &ReplanSettings::default(),
        false,
        &pool,
    )
    .expect("the replan the node made");
    assert_eq!(plan.name, name, "the same plan as the node's");
    plan.trajectory
}

/// The name of the trajectory request `n` took off with (its reply names none while it plans).
fn played_name(run: &SequenceRun, n: i64) -> &str {
    run.requests[&n]
        .statuses
        .iter()
        .find(|m| m.state == JumpStatusLcmt::STATE_TAKEOFF)
        .map_or("", |m| m.trajectory_name.as_str())
}

/// Per accepted request: its verdict by the one judge.
fn verdicts(run: &SequenceRun) -> BTreeMap<i64, Verdict> {
    let mut out = BTreeMap::new();
    for (n, _, _, _, _, what) in SEQUENCE.iter().take(4) {
        if !accepted(run, *n) {
            println!("request {n} ({what}): refused, not played");
            continue;
        }
        let traj = played_trajectory(run, *n);
        let (samples, facts) = jump_samples(run, *n);
        let v = judge(&traj, &samples, &facts);
        println!(
            "request {n} ({what}): {} landed={} touchdown error {:?} m, rotation error {:?} rad, problems {:?}",
            played_name(run, *n),
            v.landed,
            v.touchdown_error_m,
            v.rotation_error_rad,
            v.problems
        );
        out.insert(*n, v);
    }
    out
}

#[test]
fn a_library_node_answers_plays_and_refuses_a_sequence_over_udpm() {
    let Some(run) = run_sequence() else { return };
    for e in &run.node_events {
        if e["event"] != "state" {
            println!("node: {e}");
        }
    }
    // Every request got its reply.
    for (n, _, _, _, _, what) in SEQUENCE {
        let r = run
            .requests
            .get(&n)
            .unwrap_or_else(|| panic!("request {n} ({what}): no jump_status at all"));
        let reply = r
            .reply
            .as_ref()
            .unwrap_or_else(|| panic!("request {n} ({what}): no reply"));
        println!(
            "request {n} ({what}): reply fault {} distance {} name `{}`: {}",
            reply.fault_code, reply.library_distance, reply.trajectory_name, reply.reason
        );
        assert!(
            r.client_lines.iter().any(|l| l.contains(&reply.reason)),
            "request {n}: the lcm-gen client did not get the reply: {:?}",
            r.client_lines
        );
        assert!(
            !r.client_lines.iter().any(|l| l.starts_with("timeout")),
            "request {n}: the client timed out: {:?}",
            r.client_lines
        );
    }
    let reply = |n: i64| run.requests[&n].reply.clone().unwrap();
    // Each reply: its fault code, a piece of its reason, the trajectory it names, its distance.
    let expect = |n: i64, code: i8, reason: &str, name: &str, distance: f32| {
        let r = reply(n);
        let what = format!("request {n}: {} [{}]", r.reason, r.trajectory_name);
        assert_eq!(r.fault_code, code, "{what}");
        assert!(r.reason.contains(reason), "{what}");
        assert_eq!(r.trajectory_name, name, "{what}");
        assert!(
            (r.library_distance - distance).abs() < 1e-3,
            "{what}: {}",
            r.library_distance
        );
    };
    // The entries, at their distances (0: the request is the entry's task).
    expect(1, 0, "library entry", "front-jump_dx0.300", 0.0);
    expect(3, 0, "library entry", "yaw-spin_rot90.0", 0.0);
    if has_back_flip(&run) {
        expect(4, 0, "library entry", BACK_FLIP, 0.0);
    } else {
        let r = reply(4);
        assert_eq!(r.fault_code, 2, "request 4: {}", r.reason);
        assert!(
            r.reason.contains("the library has no back-flip entry"),
            "request 4: {}",
            r.reason
        );
    }
    // Between entries: planned (the worker says so first, naming no trajectory yet), 0.03 m from
    // the 0.4 m entry = 0.3.
    expect(2, 0, "planning between library entries", "", 0.3);
    // Far outside: refused, with the reason and the nearest entry's distance (0.6 m = 6).
    expect(5, 2, "no trajectory in the library fits", "", 6.0);
    let played = run.requests[&2]
        .statuses
        .iter()
        .find(|m| m.reason.contains("planned for the request"))
        .unwrap_or_else(|| {
            panic!(
                "request 2 was not played from a plan: {:?}",
                run.requests[&2].client_lines
            )
        });
    assert!(
        played
            .trajectory_name
            .starts_with("planned:front-jump_dx0.370"),
        "{}",
        played.trajectory_name
    );
    assert!(
        run.requests[&5]
            .statuses
            .iter()
            .all(|m| m.state != JumpStatusLcmt::STATE_TAKEOFF),
        "the refused request moved the robot"
    );
    // Each accepted jump is played to the end: takeoff, then the landing state.
    for n in (1..=4).filter(|&n| n != 4 || has_back_flip(&run)) {
        let wire: Vec<i8> = run.requests[&n].statuses.iter().map(|m| m.state).collect();
        let takeoff = wire
            .iter()
            .position(|&s| s == JumpStatusLcmt::STATE_TAKEOFF);
        let landing = wire
            .iter()
            .position(|&s| s == JumpStatusLcmt::STATE_LANDING);
        assert!(
            matches!((takeoff, landing), (Some(t), Some(l)) if t < l),
            "request {n}: not played to the end (wire states {wire:?}): {:?}",
            run.requests[&n].client_lines
        );
    }
    // Landing, by the one judge: what the library proves lands inside the wire margin (the
    // index's recorded errors, `judge::WIRE_MARGIN`) must land over udpm too; an entry proved at
    // the edge of a limit is printed.
    let verdicts = verdicts(&run);
    let proved_inside_margin = |name: &str| {
        run.proved.get(name) == Some(&true)
            && run
                .library
                .index
                .entries
                .iter()
                .find(|e| e.name == name)
                .is_some_and(|e| {
                    cheetah_jump::judge::LIMITS
                        .within_wire_margin(e.touchdown_error_m, e.rotation_error_rad)
                })
    };
    for (n, v) in &verdicts {
        let name = played_name(&run, *n).to_string();
        // The back flip too, played fourth: every landing is followed by the recovery stand, so
        // it starts from the stance its proof started from.
        if proved_inside_margin(&name) {
            assert!(
                v.landed,
                "request {n}: entry {name} lands in `jump-library verify` but not over udpm: {:?}",
                v.problems
            );
        } else if name.starts_with("planned:")
            && ["front-jump_dx0.300", "front-jump_dx0.400"]
                .iter()
                .all(|e| proved_inside_margin(e))
        {
            // Planned on the node between two entries that land, aimed as they are
            // (`runtime::warm_start_centre`): it must land as they do.
            assert!(
                v.landed,
                "request {n}: {name}, planned between two entries that land, does not land over udpm: {:?}",
                v.problems
            );
        } else {
            println!(
                "request {n}: {name} is not proved by verify inside the wire margin (landing not asserted here; see every_jump_of_the_sequence_lands): landed = {}",
                v.landed
            );
        }
    }
    let end = run
        .node_events
        .iter()
        .find(|e| e["event"] == "end")
        .unwrap();
    assert_eq!(end["exit_status"], 143, "{end}");
    let _ = std::fs::remove_dir_all(&run.dir);
}

#[test]
#[ignore = "asserts the entries proved at the edge of a limit too, where the wire's f32 and the nodes' timing can move a touchdown across it (judge::WIRE_MARGIN): run with --include-ignored"]
fn every_jump_of_the_sequence_lands() {
    let Some(run) = run_sequence() else { return };
    let verdicts = verdicts(&run);
    let mut failed: Vec<String> = (1..=4)
        .filter(|n| !verdicts.contains_key(n))
        .map(|n| {
            format!(
                "request {n}: refused: {}",
                run.requests[&n]
                    .reply
                    .as_ref()
                    .map_or("", |r| r.reason.as_str())
            )
        })
        .collect();
    failed.extend(
        verdicts
            .iter()
            .filter(|(_, v)| !v.landed)
            .map(|(n, v)| format!("request {n}: {:?}", v.problems)),
    );
    let _ = std::fs::remove_dir_all(&run.dir);
    assert!(failed.is_empty(), "not landed: {failed:?}");
}
