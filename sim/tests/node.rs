//! `cheetah-sim` as a separate process in lock-step over udpm on the loopback, driven by a small
//! test client: the initial state arrives first, every command is answered by exactly one period
//! of data, a NaN command is rejected and counted while the simulation keeps running, and the
//! log file holds the run; undecodable commands are counted, absurd finite ones counted as
//! clamped; SIGTERM and SIGINT close the log and print the summary; bad float flags are refused. Needs a multicast route (scripts/test runs the tests inside a network
//! namespace that has one, or use scripts/lcm-sandbox).
use cheetah_jump::controller::wire::leg_command_to_lcm;
use cheetah_lcm::log::LogReader;
use cheetah_lcm::{Lcm, LegControlDataLcmt, StateEstimatorLcmt};
use cheetah_sim::messages::{CH_COMMAND, CH_DATA, CH_ESTIMATOR};
use cheetah_sim::LegCommand;
use std::cell::RefCell;
use std::process::{Command, Stdio};
use std::rc::Rc;
use std::time::{Duration, Instant};

/// True when the routing table has a route for 224.0.0.0/4 (LCM's udpm needs one).
fn multicast_route() -> bool {
    let Ok(t) = std::fs::read_to_string("/proc/net/route") else {
        return false;
    };
    // Destination and mask are little-endian hex: 224.0.0.0 = 000000E0, /4 = 000000F0.
    t.lines().skip(1).any(|l| {
        let f: Vec<&str> = l.split_whitespace().collect();
        f.len() > 7 && f[1] == "000000E0" && f[7] == "000000F0"
    })
}

/// False (after printing why) when the test must be skipped; panics instead when
/// `CHEETAH_REQUIRE_LCM=1`.
fn lcm_available() -> bool {
    if multicast_route() {
        return true;
    }
    let why = "no multicast route (224.0.0.0/4) in this network namespace; run inside \
               scripts/lcm-sandbox";
    if std::env::var("CHEETAH_REQUIRE_LCM").as_deref() == Ok("1") {
        panic!("CHEETAH_REQUIRE_LCM=1 but {why}");
    }
    println!("skipped: {why}");
    false
}

fn stand_q() -> [f64; 12] {
    let robot = cheetah_jump::robot::RobotDescription::resolve("mini-cheetah").unwrap();
    let mut q = [0.0; 12];
    for (i, v) in q.iter_mut().enumerate() {
        *v = robot.stand_q_rad[i % 3];
    }
    q
}

/// JSON lines of the node's stdout.
fn json_lines(stdout: &[u8]) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(stdout)
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .collect()
}

#[test]
fn lockstep_over_udpm_with_a_test_client() {
    if !lcm_available() {
        return;
    }
    // A port of our own so that parallel runs in the same namespace do not cross.
    let url = format!(
        "udpm://239.255.76.67:{}?ttl=0",
        7700 + std::process::id() % 200
    );
    let lcm = Lcm::new(Some(&url)).unwrap();
    let data: Rc<RefCell<Vec<LegControlDataLcmt>>> = Rc::default();
    let est: Rc<RefCell<Vec<StateEstimatorLcmt>>> = Rc::default();
    let d = Rc::clone(&data);
    lcm.subscribe(CH_DATA, move |_, m: LegControlDataLcmt, _| {
        d.borrow_mut().push(m)
    })
    .unwrap();
    let e = Rc::clone(&est);
    lcm.subscribe(CH_ESTIMATOR, move |_, m: StateEstimatorLcmt, _| {
        e.borrow_mut().push(m)
    })
    .unwrap();
    let dir = std::env::temp_dir().join(format!("cheetah-sim-node-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("run.lcmlog");
    let periods = 100usize;
    let rate = 500.0;
    let child = Command::new(env!("CARGO_BIN_EXE_cheetah-sim"))
        .args(["--lockstep", "--json", "--rate", "500", "--lcm-url", &url])
        .args(["--duration", &format!("{}", periods as f64 / rate)])
        .arg("--log")
        .arg(&log)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let q = stand_q();
    let good = leg_command_to_lcm(&LegCommand::joint_pd(q, 80.0, 2.0));
    let mut nan = good.clone();
    nan.q_des[4] = f32::NAN;
    let wait_for = |n: usize| {
        let t0 = Instant::now();
        while data.borrow().len() < n {
            assert!(
                t0.elapsed() < Duration::from_secs(20),
                "no reply {n} from cheetah-sim"
            );
            lcm.handle_timeout(Duration::from_millis(100)).unwrap();
        }
    };
    wait_for(1);
    for k in 0..periods {
        let cmd = if k == 10 { &nan } else { &good };
        lcm.publish(CH_COMMAND, cmd).unwrap();
        wait_for(k + 2);
        assert_eq!(data.borrow().len(), k + 2, "one reply per command");
    }
    let output = child.wait_with_output().unwrap();
    assert!(
        output.status.success(),
        "cheetah-sim failed: {:?}",
        output.status
    );
    let summary = json_lines(&output.stdout)
        .into_iter()
        .find(|v| v["event"] == "summary")
        .expect("a JSON summary line");
    println!("{summary}");
    assert_eq!(summary["commands"], periods as u64);
    assert_eq!(summary["rejected"], 1);
    assert_eq!(summary["periods"], periods as u64);
    // Standing under PD needs no more torque than the drives have.
    assert_eq!(summary["clamped_periods"], 0);
    // Standing under PD: the published joint angles stay near the command, the estimator is
    // consistent with a standing robot.
    let last = data.borrow().last().unwrap().clone();
    for (i, (got, want)) in last.q.iter().zip(q.iter()).enumerate() {
        assert!((*got as f64 - want).abs() < 0.1, "q[{i}] = {got}");
    }
    let e = est.borrow().last().unwrap().clone();
    assert!(e.p[2] > 0.2 && e.p[2] < 0.3, "trunk height {}", e.p[2]);
    let qn: f32 = e.quat.iter().map(|v| v * v).sum();
    assert!((qn - 1.0).abs() < 1e-5);
    // The log holds every command and every published message.
    let mut reader = LogReader::open(&log).unwrap();
    let (mut n_cmd, mut n_data) = (0, 0);
    while let Some(ev) = reader.next_event().unwrap() {
        match ev.channel.as_str() {
            CH_COMMAND => n_cmd += 1,
            CH_DATA => n_data += 1,
            _ => {}
        }
    }
    assert_eq!((n_cmd, n_data), (periods, periods + 1));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn realtime_watchdog_zeroes_the_torque_once_commands_stop() {
    if !lcm_available() {
        return;
    }
    let url = format!(
        "udpm://239.255.76.67:{}?ttl=0",
        7900 + std::process::id() % 90
    );
    let lcm = Lcm::new(Some(&url)).unwrap();
    let data: Rc<RefCell<Vec<LegControlDataLcmt>>> = Rc::default();
    let d = Rc::clone(&data);
    lcm.subscribe(CH_DATA, move |_, m: LegControlDataLcmt, _| {
        d.borrow_mut().push(m)
    })
    .unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_cheetah-sim"))
        .args(["--realtime", "--json", "--rate", "500", "--lcm-url", &url])
        .args(["--duration", "0.8"])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let cmd = leg_command_to_lcm(&LegCommand::joint_pd(stand_q(), 80.0, 2.0));
    // Answer every published period with a command for 0.2 s of wall time, then go silent.
    let t0 = Instant::now();
    let mut answered = 0;
    let mut first = None;
    while t0.elapsed() < Duration::from_secs(20) {
        lcm.handle_timeout(Duration::from_millis(20)).unwrap();
        let n = data.borrow().len();
        if n > 0 && first.is_none() {
            first = Some(Instant::now());
        }
        if let Some(f) = first {
            if f.elapsed() > Duration::from_millis(200) {
                break;
            }
        }
        while answered < n {
            lcm.publish(CH_COMMAND, &cmd).unwrap();
            answered += 1;
        }
    }
    assert!(answered > 10, "only {answered} periods published in 0.2 s");
    let output = child.wait_with_output().unwrap();
    assert!(output.status.success());
    let lines = json_lines(&output.stdout);
    let trips: Vec<_> = lines.iter().filter(|v| v["event"] == "watchdog").collect();
    assert_eq!(
        trips.len(),
        1,
        "the watchdog must trip exactly once: {lines:?}"
    );
    let summary = lines.iter().find(|v| v["event"] == "summary").unwrap();
    assert_eq!(summary["watchdog_trips"], 1);
    assert!(summary["commands"].as_u64().unwrap() > 10);
    println!("{summary}");
}

/// A port of our own for each test (parallel runs in one namespace must not cross).
fn own_url(base: u32) -> String {
    format!(
        "udpm://239.255.76.67:{}?ttl=0",
        base + std::process::id() % 90
    )
}

#[test]
fn undecodable_commands_are_counted_and_absurd_ones_clamped() {
    if !lcm_available() {
        return;
    }
    let url = own_url(8100);
    let lcm = Lcm::new(Some(&url)).unwrap();
    let data: Rc<RefCell<Vec<LegControlDataLcmt>>> = Rc::default();
    let d = Rc::clone(&data);
    lcm.subscribe(CH_DATA, move |_, m: LegControlDataLcmt, _| {
        d.borrow_mut().push(m)
    })
    .unwrap();
    let periods = 90usize;
    let child = Command::new(env!("CARGO_BIN_EXE_cheetah-sim"))
        .args(["--lockstep", "--json", "--lcm-url", &url])
        .args(["--duration", &format!("{}", periods as f64 / 500.0)])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let good = leg_command_to_lcm(&LegCommand::joint_pd(stand_q(), 80.0, 2.0));
    let mut absurd = good.clone();
    absurd.tau_ff = [1e30; 12];
    absurd.kp_joint = [3.4e38; 12];
    let good_bytes = good.encode_to_vec().unwrap();
    // Three kinds of junk: random bytes, another type's message (wrong fingerprint), truncated.
    let junk = |k: usize| -> Vec<u8> {
        match k % 3 {
            0 => (0..97).map(|i| (i * 31 + k * 7) as u8).collect(),
            1 => LegControlDataLcmt::default().encode_to_vec().unwrap(),
            _ => good_bytes[..good_bytes.len() - 1 - k % 40].to_vec(),
        }
    };
    let wait_for = |n: usize| {
        let t0 = Instant::now();
        while data.borrow().len() < n {
            assert!(t0.elapsed() < Duration::from_secs(20), "no reply {n}");
            lcm.handle_timeout(Duration::from_millis(100)).unwrap();
        }
    };
    wait_for(1);
    let (mut n_junk, mut n_absurd) = (0u64, 0u64);
    for k in 0..periods {
        // A few junk messages before every command: none of them may advance the simulation.
        for j in 0..3 {
            lcm.publish_raw(CH_COMMAND, &junk(k * 3 + j)).unwrap();
            n_junk += 1;
        }
        let cmd = if (30..50).contains(&k) {
            n_absurd += 1;
            &absurd
        } else {
            &good
        };
        lcm.publish(CH_COMMAND, cmd).unwrap();
        wait_for(k + 2);
        assert_eq!(
            data.borrow().len(),
            k + 2,
            "one reply per decodable command"
        );
    }
    let output = child.wait_with_output().unwrap();
    assert!(output.status.success(), "{:?}", output.status);
    let summary = json_lines(&output.stdout)
        .into_iter()
        .find(|v| v["event"] == "summary")
        .unwrap();
    println!("{summary}");
    assert_eq!(summary["decode_errors"], n_junk);
    assert_eq!(summary["commands"], periods as u64);
    assert_eq!(summary["rejected"], 0, "finite commands are applied");
    let clamped = summary["clamped_periods"].as_u64().unwrap();
    assert!(
        clamped >= n_absurd && clamped < periods as u64,
        "{clamped} periods clamped, {n_absurd} absurd commands"
    );
    assert!(summary["trunk_height_m"].as_f64().unwrap().is_finite());
}

#[test]
fn sigterm_closes_the_log_and_prints_the_summary() {
    if !lcm_available() {
        return;
    }
    let url = own_url(8200);
    let lcm = Lcm::new(Some(&url)).unwrap();
    let data: Rc<RefCell<Vec<LegControlDataLcmt>>> = Rc::default();
    let d = Rc::clone(&data);
    lcm.subscribe(CH_DATA, move |_, m: LegControlDataLcmt, _| {
        d.borrow_mut().push(m)
    })
    .unwrap();
    let dir = std::env::temp_dir().join(format!("cheetah-sim-term-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (signal, code) in [("TERM", 143), ("INT", 130)] {
        let log = dir.join(format!("{signal}.lcmlog"));
        data.borrow_mut().clear();
        // No --duration: a signal is the only way this run ends.
        let child = Command::new(env!("CARGO_BIN_EXE_cheetah-sim"))
            .args(["--lockstep", "--json", "--lcm-url", &url, "--log"])
            .arg(&log)
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let cmd = leg_command_to_lcm(&LegCommand::joint_pd(stand_q(), 80.0, 2.0));
        let t0 = Instant::now();
        let mut sent = 0;
        while sent < 20 {
            assert!(t0.elapsed() < Duration::from_secs(20), "no reply");
            lcm.handle_timeout(Duration::from_millis(50)).unwrap();
            if data.borrow().len() > sent {
                lcm.publish(CH_COMMAND, &cmd).unwrap();
                sent += 1;
            }
        }
        while data.borrow().len() <= sent {
            lcm.handle_timeout(Duration::from_millis(50)).unwrap();
        }
        let st = Command::new("kill")
            .args(["-s", signal, &child.id().to_string()])
            .status()
            .unwrap();
        assert!(st.success());
        let output = child.wait_with_output().unwrap();
        assert_eq!(output.status.code(), Some(code), "{signal}");
        let lines = json_lines(&output.stdout);
        let summary = lines.iter().find(|v| v["event"] == "summary").unwrap();
        assert_eq!(summary["stopped_by"], format!("SIG{signal}"));
        assert_eq!(summary["exit_status"], code);
        assert_eq!(summary["commands"], 20);
        // The log was closed and renamed: no .tmp left, and it holds the whole run.
        let mut tmp = log.clone().into_os_string();
        tmp.push(".tmp");
        assert!(!std::path::Path::new(&tmp).exists(), "{tmp:?} left behind");
        let mut reader = LogReader::open(&log).unwrap();
        let (mut n_cmd, mut n_data) = (0, 0);
        while let Some(ev) = reader.next_event().unwrap() {
            match ev.channel.as_str() {
                CH_COMMAND => n_cmd += 1,
                CH_DATA => n_data += 1,
                _ => {}
            }
        }
        assert_eq!((n_cmd, n_data), (20, 21), "{signal}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn float_flags_out_of_range_are_refused_naming_the_flag() {
    for (args, what) in [
        (&["--duration", "nan"][..], "--duration"),
        (&["--duration", "-1"], "--duration"),
        (&["--rate", "1e-9"], "--rate"),
        (&["--rate", "inf"], "--rate"),
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_cheetah-sim"))
            .args(["--bench"])
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(what) && err.contains("is not a number in"),
            "{err}"
        );
    }
}
