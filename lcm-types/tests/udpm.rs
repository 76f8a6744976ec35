//! UDP multicast on loopback, inside the test network namespace only (see `common::multicast_sandbox`):
//! two processes exchange every message type; lcm-logger records Rust messages that Rust then
//! reads; lcm-logplayer replays a Rust-written log to a Rust subscriber; a missing route is a
//! clear error; the per-subscription queue capacity drops messages.

mod common;

use std::cell::RefCell;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::rc::Rc;
use std::time::{Duration, Instant};

use cheetah_lcm::log::{LogReader, LogWriter};
use cheetah_lcm::wire::{Sample, SampleRng};
use cheetah_lcm::*;
use common::udpm_url;

const SELFCHECK: &str = env!("CARGO_BIN_EXE_lcm-selfcheck");

/// Kills a child process we started if the test fails half-way.
struct Reap(Option<Child>);

impl Drop for Reap {
    fn drop(&mut self) {
        if let Some(c) = self.0.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn handle_until(lcm: &Lcm, deadline: Duration, mut done: impl FnMut() -> bool) {
    let end = Instant::now() + deadline;
    while !done() && Instant::now() < end {
        lcm.handle_timeout(Duration::from_millis(50)).unwrap();
    }
}

fn exchange<T: LcmMessage>(lcm: &Lcm, rng: &mut SampleRng) -> usize {
    let name = T::LCM_TYPE_NAME;
    let inbox: Rc<RefCell<Vec<T>>> = Rc::default();
    let i2 = Rc::clone(&inbox);
    let sub = lcm
        .subscribe(
            &format!("selfcheck_pong_{name}"),
            move |_: &str, m: T, _| i2.borrow_mut().push(m),
        )
        .unwrap();
    let sent: Vec<T> = (0..8).map(|_| T::sample(rng)).collect();
    for m in &sent {
        lcm.publish(&format!("selfcheck_ping_{name}"), m).unwrap();
        let want = inbox.borrow().len() + 1;
        handle_until(lcm, Duration::from_secs(3), || inbox.borrow().len() >= want);
    }
    assert_eq!(*inbox.borrow(), sent, "{name} via the echo process");
    assert_eq!(sub.decode_errors(), 0);
    lcm.unsubscribe(&sub).unwrap();
    sent.len()
}

#[test]
fn two_processes_exchange_every_message_type() {
    if !common::multicast_sandbox("two_processes_exchange_every_message_type") {
        return;
    }
    let url = udpm_url(7711);
    let mut child = Command::new(SELFCHECK)
        .args(["--echo", "--idle-exit-s", "20", "--url", &url])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert_eq!(line.trim(), "ready");
    let mut reap = Reap(Some(child));
    let lcm = Lcm::new(Some(&url)).unwrap();
    let mut rng = SampleRng::new(77);
    let mut n = 0;
    macro_rules! ex {
        ($t:ty) => {
            n += exchange::<$t>(&lcm, &mut rng);
        };
    }
    for_each_lcm_type!(ex);
    assert_eq!(n, 8 * ALL_TYPES.len());
    lcm.publish_raw("selfcheck_stop", b"").unwrap();
    let mut c = reap.0.take().unwrap();
    let end = Instant::now() + Duration::from_secs(5);
    while c.try_wait().unwrap().is_none() && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(20));
    }
    reap.0 = Some(c);
    let status = reap.0.as_mut().unwrap().try_wait().unwrap();
    assert!(
        status.is_some_and(|s| s.success()),
        "echo exits cleanly on stop"
    );
}

#[test]
fn the_selfcheck_tool_passes_and_reports_json() {
    if !common::multicast_sandbox("the_selfcheck_tool_passes_and_reports_json") {
        return;
    }
    let out = Command::new(SELFCHECK)
        .args(["--json", "--count", "3", "--url", &udpm_url(7712)])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["ok"], true);
    assert_eq!(v["matched"], 3 * ALL_TYPES.len());
    assert_eq!(v["mode"], "two processes");
}

fn sigint(child: &Child) {
    let _ = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status();
}

#[test]
fn lcm_logger_records_what_rust_publishes() {
    if !common::multicast_sandbox("lcm_logger_records_what_rust_publishes") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("logger.lcmlog");
    let url = udpm_url(7713);
    let logger = Command::new("lcm-logger")
        // Debian's 1.3.1 lcm-logger rejects the short `-l` it documents; the long form works.
        .args([
            "-f",
            "-q",
            &format!("--lcm-url={url}"),
            "--flush-interval=20",
        ])
        .arg(&path)
        .stdout(Stdio::null())
        .spawn()
        .expect("lcm-logger (Debian package liblcm-bin)");
    let reap = Reap(Some(logger));
    let lcm = Lcm::new(Some(&url)).unwrap();
    // Probe until the logger is listening (its file shows the probe), then send the real messages.
    let end = Instant::now() + Duration::from_secs(10);
    loop {
        lcm.publish_raw("probe", b"p").unwrap();
        std::thread::sleep(Duration::from_millis(100));
        if std::fs::metadata(&path)
            .map(|m| m.len() > 0)
            .unwrap_or(false)
        {
            break;
        }
        assert!(Instant::now() < end, "lcm-logger never wrote the probe");
    }
    // lcm-logger 1.3.1 flushes when the next message arrives, so the file is complete only once
    // it has exited (SIGINT closes the log).
    let mut rng = SampleRng::new(5);
    let sent: Vec<StateEstimatorLcmt> = (0..30)
        .map(|_| StateEstimatorLcmt::sample(&mut rng))
        .collect();
    for m in &sent {
        lcm.publish("state_estimator", m).unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(200));
    let mut reap = reap;
    let mut logger = reap.0.take().unwrap();
    sigint(&logger);
    let end = Instant::now() + Duration::from_secs(10);
    while logger.try_wait().unwrap().is_none() {
        assert!(Instant::now() < end, "lcm-logger did not exit on SIGINT");
        std::thread::sleep(Duration::from_millis(20));
    }
    let got: Vec<_> = LogReader::open(&path)
        .unwrap()
        .map(|e| e.expect("lcm-logger's file reads cleanly"))
        .collect();
    let decoded: Vec<StateEstimatorLcmt> = got
        .iter()
        .filter(|e| e.channel == "state_estimator")
        .map(|e| e.decode().unwrap())
        .collect();
    assert_eq!(decoded, sent);
    assert!(got
        .windows(2)
        .all(|w| w[1].event_number == w[0].event_number + 1));
    assert!(got
        .windows(2)
        .all(|w| w[1].timestamp_us >= w[0].timestamp_us));
}

#[test]
fn lcm_logplayer_replays_a_rust_log_to_a_rust_subscriber() {
    if !common::multicast_sandbox("lcm_logplayer_replays_a_rust_log_to_a_rust_subscriber") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rust.lcmlog");
    let mut rng = SampleRng::new(6);
    let sent: Vec<JumpRequestLcmt> = (0..20).map(|_| JumpRequestLcmt::sample(&mut rng)).collect();
    let mut w = LogWriter::create(&path).unwrap();
    let t0 = 1_765_000_000_000_000i64;
    for (i, m) in sent.iter().enumerate() {
        w.write_message(t0 + i as i64 * 5_000, "jump_request", m)
            .unwrap();
        w.write_event(t0 + i as i64 * 5_000 + 1, "other", b"ignored")
            .unwrap();
    }
    w.finish().unwrap();
    let url = udpm_url(7714);
    let lcm = Lcm::new(Some(&url)).unwrap();
    let got: Rc<RefCell<Vec<JumpRequestLcmt>>> = Rc::default();
    let g = Rc::clone(&got);
    let sub = lcm
        .subscribe("jump_request", move |_: &str, m: JumpRequestLcmt, _| {
            g.borrow_mut().push(m)
        })
        .unwrap();
    let player = Command::new("lcm-logplayer")
        .arg(format!("--lcm-url={url}"))
        .arg(&path)
        .stdout(Stdio::null())
        .spawn()
        .expect("lcm-logplayer (Debian package liblcm-bin)");
    let _reap = Reap(Some(player));
    handle_until(&lcm, Duration::from_secs(10), || {
        got.borrow().len() >= sent.len()
    });
    assert_eq!(*got.borrow(), sent);
    assert_eq!(sub.decode_errors(), 0);
}

#[test]
fn queue_capacity_limits_what_waits_for_handle() {
    if !common::multicast_sandbox("queue_capacity_limits_what_waits_for_handle") {
        return;
    }
    let url = udpm_url(7715);
    let lcm = Lcm::new(Some(&url)).unwrap();
    let got = Rc::new(RefCell::new(0usize));
    let g = Rc::clone(&got);
    let sub = lcm
        .subscribe_raw("q", move |_, _, _| *g.borrow_mut() += 1)
        .unwrap();
    lcm.set_queue_capacity(&sub, 3).unwrap();
    let publisher = Lcm::new(Some(&url)).unwrap();
    for _ in 0..40 {
        publisher.publish_raw("q", b"x").unwrap();
    }
    std::thread::sleep(Duration::from_millis(300));
    while lcm.handle_timeout(Duration::from_millis(100)).unwrap() {}
    let n = *got.borrow();
    assert!((1..=4).contains(&n), "capacity 3 delivered {n} of 40");
}

#[test]
fn no_multicast_route_is_a_clear_error() {
    if !common::multicast_sandbox("no_multicast_route_is_a_clear_error") {
        return;
    }
    // A nested namespace without the route (we are root inside the test namespace).
    let out = Command::new("unshare")
        .args(["--net", "--", SELFCHECK, "--url", &udpm_url(7716)])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("cannot create LCM instance")
            && err.contains("ip route add 224.0.0.0/4 dev lo"),
        "{err}"
    );
}
