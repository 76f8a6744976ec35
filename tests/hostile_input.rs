//! Hostile but fair input to the `cheetah-jump` node, as separate processes over udpm (issue 15):
//! a request flood must not delay a cancel and every request is answered or counted; a request
//! numbered `i64::MAX` is refused and locks nothing out (the automatic jump still goes); absurd
//! finite targets are refused naming the field and its range; SIGTERM and SIGINT end the run with
//! the summary and status 128 + the signal; bad float flags and config files are refused naming
//! the flag, the file and the field. The LCM ones need a multicast route (scripts/test or
//! scripts/lcm-sandbox); without one they fail when CHEETAH_REQUIRE_LCM=1 and are skipped (with
//! the reason printed) otherwise.
mod controller_common;
use cheetah_jump::controller::ControllerConfig;
use cheetah_lcm::{JumpRequestLcmt, JumpStatusLcmt, Lcm};
use controller_common::{is_reply, sim_binary, unavailable, upstream_data};
use std::cell::RefCell;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::rc::Rc;
use std::time::{Duration, Instant};

fn url(salt: u32) -> String {
    // A port of our own so that parallel runs in the same namespace do not cross.
    format!(
        "udpm://239.255.76.67:{}?ttl=0",
        8300 + (std::process::id() * 4 + salt) % 400
    )
}

fn node() -> Command {
    Command::new(env!("CARGO_BIN_EXE_cheetah-jump"))
}

fn flip() -> String {
    upstream_data()
        .join("mc_flip.dat")
        .to_string_lossy()
        .into_owned()
}

/// A simulator and a controller node on one URL, and a test client that hears `jump_status`.
struct Session {
    lcm: Lcm,
    statuses: Rc<RefCell<Vec<JumpStatusLcmt>>>,
    sim: Child,
    node: Child,
    /// The node's stdout, read as it comes (a full pipe would block the node).
    stdout: std::thread::JoinHandle<Vec<String>>,
}

impl Session {
    fn start(url: &str, sim_args: &[&str], node_args: &[&str]) -> Self {
        let lcm = Lcm::new(Some(url)).unwrap();
        let statuses: Rc<RefCell<Vec<JumpStatusLcmt>>> = Rc::default();
        let st = Rc::clone(&statuses);
        lcm.subscribe("jump_status", move |_, m: JumpStatusLcmt, _| {
            st.borrow_mut().push(m)
        })
        .unwrap();
        let sim = Command::new(sim_binary().unwrap())
            .args(["--json", "--lcm-url", url, "--duration", "120"])
            .args(sim_args)
            .stdout(Stdio::null())
            .spawn()
            .unwrap();
        let mut node = node()
            .args(["--json", "--lcm-url", url])
            .args(node_args)
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let out = BufReader::new(node.stdout.take().unwrap());
        let stdout = std::thread::spawn(move || out.lines().map_while(Result::ok).collect());
        Self {
            lcm,
            statuses,
            sim,
            node,
            stdout,
        }
    }

    /// Handles messages until `pred` holds for a received status (returns it) or `limit` passes.
    fn wait_for(
        &mut self,
        limit: Duration,
        pred: impl Fn(&JumpStatusLcmt) -> bool,
    ) -> Option<JumpStatusLcmt> {
        let t0 = Instant::now();
        let mut seen = 0;
        while t0.elapsed() < limit {
            if let Some(m) = self.statuses.borrow()[seen..].iter().find(|m| pred(m)) {
                return Some(m.clone());
            }
            seen = self.statuses.borrow().len();
            if self.node.try_wait().unwrap().is_some() {
                return None;
            }
            self.lcm.handle_timeout(Duration::from_millis(10)).unwrap();
        }
        None
    }

    fn standing(&mut self) {
        let s = self.wait_for(Duration::from_secs(60), |m| m.reason.starts_with("stand:"));
        assert!(s.is_some(), "the node never stood up");
    }

    /// Publishes `r` and waits for its reply.
    fn ask(&mut self, r: &JumpRequestLcmt) -> JumpStatusLcmt {
        self.lcm.publish("jump_request", r).unwrap();
        let n = r.request_number;
        self.wait_for(Duration::from_secs(20), |m| {
            m.request_number == n && is_reply(m)
        })
        .unwrap_or_else(|| panic!("no reply to request {n}"))
    }

    /// Waits for the node to end by its --duration (or, given a signal, sends it and expects the
    /// exit status 128 + the signal); stops the simulator; the node's JSON events.
    fn finish(mut self, signal: Option<(&str, i32)>) -> Vec<serde_json::Value> {
        if let Some((name, _)) = signal {
            let pid = self.node.id().to_string();
            let st = Command::new("kill")
                .args(["-s", name, &pid])
                .status()
                .unwrap();
            assert!(st.success());
        }
        let t0 = Instant::now();
        while self.node.try_wait().unwrap().is_none() {
            assert!(
                t0.elapsed() < Duration::from_secs(240),
                "cheetah-jump did not finish"
            );
            self.lcm.handle_timeout(Duration::from_millis(20)).unwrap();
        }
        let _ = self.sim.kill();
        let _ = self.sim.wait();
        let status = self.node.wait().unwrap();
        let want = signal.map_or(0, |s| s.1);
        assert_eq!(status.code(), Some(want), "cheetah-jump: {status:?}");
        let lines = self.stdout.join().unwrap();
        lines
            .iter()
            .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
            .collect()
    }
}

fn request(n: i64, motion: i8) -> JumpRequestLcmt {
    JumpRequestLcmt {
        request_number: n,
        motion,
        target_pitch_rad: -std::f32::consts::TAU,
        ..Default::default()
    }
}

fn end_event(events: &[serde_json::Value]) -> &serde_json::Value {
    events
        .iter()
        .find(|e| e["event"] == "end")
        .expect("an end event")
}

/// Every request the node received is answered, ignored as a repeat, dropped as superseded, or
/// (arrived after the last tick) unhandled: the counts add up.
fn assert_requests_accounted(end: &serde_json::Value) {
    let n = |k: &str| end[k].as_u64().unwrap_or_else(|| panic!("{k} in {end}"));
    assert_eq!(
        n("requests_received"),
        n("requests_answered")
            + n("requests_repeated")
            + n("requests_superseded")
            + n("requests_pending"),
        "{end}"
    );
}

#[test]
fn a_request_flood_does_not_delay_a_cancel() {
    if unavailable().is_some() {
        return;
    }
    // A crouch of 4 s: the flood below (about 1 s; its 5000 requests one per tick would take
    // 10 s) fits in it.
    let dir = std::env::temp_dir().join(format!("hostile-flood-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg_path = dir.join("crouch.yaml");
    let cfg = ControllerConfig {
        crouch_s: 4.0,
        ..ControllerConfig::default()
    };
    cheetah_jump::yaml::save(&cfg, &cfg_path).unwrap();
    let url = url(0);
    let mut s = Session::start(
        &url,
        &["--realtime"],
        &[
            "--dat",
            &flip(),
            "--duration",
            "120",
            "--config",
            cfg_path.to_str().unwrap(),
        ],
    );
    s.standing();
    let r = s.ask(&request(1, JumpRequestLcmt::MOTION_BACK_FLIP));
    assert_eq!(r.state, JumpStatusLcmt::STATE_PREPARE, "{}", r.reason);
    // 5000 more back flips at about 5 kHz: busy, each one.
    let t0 = Instant::now();
    let flood = 5000;
    for k in 0..flood {
        s.lcm
            .publish(
                "jump_request",
                &request(2 + k, JumpRequestLcmt::MOTION_BACK_FLIP),
            )
            .unwrap();
        while t0.elapsed() < Duration::from_micros(200 * (k as u64 + 1)) {
            std::hint::spin_loop();
        }
        if k % 100 == 0 {
            while s.lcm.handle_timeout(Duration::ZERO).unwrap() {}
        }
    }
    let flood_s = t0.elapsed().as_secs_f64();
    let sent = Instant::now();
    let cancel = s.ask(&request(2 + flood, JumpRequestLcmt::MOTION_CANCEL));
    let answered_ms = sent.elapsed().as_secs_f64() * 1e3;
    println!(
        "flood of {flood} in {flood_s:.3} s; the cancel answered after {answered_ms:.1} ms: {}",
        cancel.reason
    );
    assert!(
        cancel.reason.contains("cancelled"),
        "the cancel must reach the crouch: {}",
        cancel.reason
    );
    let events = s.finish(Some(("TERM", 143)));
    let end = end_event(&events);
    println!("{end}");
    assert_requests_accounted(end);
    assert!(end["requests_superseded"].as_u64().unwrap() > 0, "{end}");
    let states: Vec<&str> = events
        .iter()
        .filter(|e| e["event"] == "state")
        .map(|e| e["state"].as_str().unwrap())
        .collect();
    assert_eq!(states, ["stand_up", "stand", "crouch", "stand"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn request_number_i64_max_is_refused_and_locks_nothing_out() {
    if unavailable().is_some() {
        return;
    }
    let url = url(1);
    let mut s = Session::start(
        &url,
        &["--lockstep"],
        &[
            "--dat",
            &flip(),
            "--auto-jump",
            "--auto-jump-delay",
            "2",
            "--duration",
            "9",
        ],
    );
    s.standing();
    let r = s.ask(&request(i64::MAX, JumpRequestLcmt::MOTION_FRONT_JUMP));
    assert_eq!(
        r.fault_code,
        JumpStatusLcmt::FAULT_BAD_REQUEST,
        "{}",
        r.reason
    );
    assert!(r.reason.contains("request_number"), "{}", r.reason);
    let events = s.finish(None);
    // The automatic jump came after it, numbered 1, and was played.
    let auto = events
        .iter()
        .find(|e| e["event"] == "reply" && e["accepted"] == true)
        .expect("the automatic jump was accepted");
    assert_eq!(auto["request_number"], 1);
    let states: Vec<&str> = events
        .iter()
        .filter(|e| e["event"] == "state")
        .map(|e| e["state"].as_str().unwrap())
        .collect();
    assert!(states.contains(&"jump"), "{states:?}");
    let replies = events
        .iter()
        .filter(|e| e["event"] == "reply" && e["request_number"] == i64::MAX)
        .count();
    assert_eq!(replies, 1);
    assert_requests_accounted(end_event(&events));
}

#[test]
fn absurd_targets_get_bad_request_with_the_range() {
    if unavailable().is_some() {
        return;
    }
    let url = url(2);
    let mut s = Session::start(
        &url,
        &["--lockstep"],
        &["--dat", &flip(), "--duration", "8"],
    );
    s.standing();
    let mut dx = request(1, JumpRequestLcmt::MOTION_BACK_FLIP);
    dx.target_dx_m = 1e30;
    let mut dz = request(2, JumpRequestLcmt::MOTION_BACK_FLIP);
    dz.target_dz_m = -1e30;
    let mut pitch = request(3, JumpRequestLcmt::MOTION_BACK_FLIP);
    pitch.target_pitch_rad = 3e38;
    let mut height = request(4, JumpRequestLcmt::MOTION_BACK_FLIP);
    height.num_obstacles = 1;
    height.obstacle_x_m = vec![-0.1];
    height.obstacle_y_m = vec![0.0];
    height.obstacle_length_m = vec![0.05];
    height.obstacle_width_m = vec![1.0];
    height.obstacle_height_m = vec![1e30];
    for (r, field, range) in [
        (&dx, "target_dx_m", "[-1.2, 1.2]"),
        (&dz, "target_dz_m", "[-0.5, 0.5]"),
        (&pitch, "target_pitch_rad", "[-6.98"),
        (&height, "obstacle_height_m", "[-0.4, 0.4]"),
    ] {
        let reply = s.ask(r);
        assert_eq!(
            reply.fault_code,
            JumpStatusLcmt::FAULT_BAD_REQUEST,
            "{}",
            reply.reason
        );
        assert!(
            reply.reason.contains(field) && reply.reason.contains(range),
            "{field}: {}",
            reply.reason
        );
    }
    // A plain back flip is still accepted.
    let ok = s.ask(&request(5, JumpRequestLcmt::MOTION_BACK_FLIP));
    assert!(ok.reason.contains("accepted"), "{}", ok.reason);
    let events = s.finish(None);
    assert_requests_accounted(end_event(&events));
}

/// Starts the node without a simulator, waits for its start line, sends `signal` (`kill -s`).
fn signalled(signal: &str, url: &str) -> (Option<i32>, Vec<serde_json::Value>) {
    let mut child = node()
        .args(["--json", "--lcm-url", url])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut first = String::new();
    stdout.read_line(&mut first).unwrap();
    assert!(first.contains("\"start\""), "{first}");
    let pid = child.id().to_string();
    let st = Command::new("kill")
        .args(["-s", signal, &pid])
        .status()
        .unwrap();
    assert!(st.success());
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "no exit after {signal}"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    let events = std::iter::once(first)
        .chain(stdout.lines().map(|l| l.unwrap()))
        .map(|l| serde_json::from_str(&l).unwrap())
        .collect();
    (status.code(), events)
}

#[test]
fn sigterm_and_sigint_end_the_node_with_its_summary() {
    if unavailable().is_some() {
        return;
    }
    for (signal, code) in [("TERM", 143), ("INT", 130)] {
        let (status, events) = signalled(signal, &url(3));
        assert_eq!(status, Some(code), "{signal}");
        let end = end_event(&events);
        assert_eq!(end["stopped_by"], format!("SIG{signal}"));
        assert_eq!(end["exit_status"], code);
    }
}

/// `cheetah-jump ARGS` must fail before it starts, naming `what`.
fn refused(args: &[&str], what: &[&str]) {
    let o = node().args(args).arg("--print-config").output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{args:?} was accepted");
    assert_ne!(o.status.code(), Some(101), "{args:?} panicked: {err}");
    for w in what {
        assert!(err.contains(w), "{args:?}: `{w}` not in: {err}");
    }
}

#[test]
fn float_flags_out_of_range_are_refused_naming_the_flag() {
    refused(
        &["--fallback-ms", "1e30"],
        &["--fallback-ms", "(0, 10000] ms"],
    );
    refused(&["--duration", "nan"], &["--duration", "(0, 10000000] s"]);
    refused(&["--duration", "-1"], &["--duration"]);
    refused(&["--rate", "1e-9"], &["--rate", "[100, 10000] Hz"]);
    refused(&["--auto-jump-delay", "inf"], &["--auto-jump-delay"]);
    // Refused when the file is read, before any LCM: a frame the file does not have.
    let o = node()
        .args(["--dat", &flip(), "--dat-end-frame", "1000000000"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--dat-end-frame 1000000000") && err.contains("frames 0 to 759"),
        "{err}"
    );
    // The same flags in range are accepted (--print-config exits at once).
    let o = node()
        .args(["--rate", "1000", "--fallback-ms", "20", "--print-config"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("dt_s: 0.001"));
}

#[test]
fn config_files_with_unknown_fields_or_bad_values_are_refused() {
    let dir = std::env::temp_dir().join(format!("hostile-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = cheetah_jump::yaml::to_string(
        &ControllerConfig::default(),
        std::path::Path::new("<config>"),
    )
    .unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_string_lossy().into_owned()
    };
    let unknown = write("unknown.yaml", &format!("{good}crouch_speed: 2.0\n"));
    refused(&["--config", &unknown], &["unknown.yaml", "crouch_speed"]);
    let dt0 = write("dt0.yaml", &good.replace("dt_s: 0.002", "dt_s: 0.0"));
    refused(&["--config", &dt0], &["dt0.yaml", "dt_s"]);
    let rate = write("rate.yaml", &good);
    refused(
        &["--config", &rate, "--rate", "1000"],
        &["rate.yaml", "dt_s", "--rate"],
    );
    let o = node()
        .args(["--config", &rate, "--print-config"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}
