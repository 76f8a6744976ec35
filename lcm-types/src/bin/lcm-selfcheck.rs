//! `lcm-selfcheck`: sends every generated message type over LCM to an echo process (a child
//! `lcm-selfcheck --echo`) and checks that each comes back decoded and re-encoded intact.
//! Exit status 0 only if every message matched.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::{BufRead, BufReader, Write as _};
use std::process::{Child, Command, Stdio};
use std::rc::Rc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use cheetah_lcm::wire::SampleRng;
use cheetah_lcm::{for_each_lcm_type, Lcm, LcmMessage};
use clap::Parser;

const PING: &str = "selfcheck_ping_";
const PONG: &str = "selfcheck_pong_";
const STOP: &str = "selfcheck_stop";

/// LCM loopback self-check: every Mini Cheetah and cheetah-jump message type, both ways.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// LCM URL; empty means LCM_DEFAULT_URL or LCM's default udpm://239.255.76.67:7667?ttl=0.
    /// Multicast needs a route: run inside `scripts/demo`'s network namespace.
    #[arg(long, default_value = "")]
    url: String,
    /// Messages per type.
    #[arg(long, default_value_t = 5)]
    count: usize,
    /// How long to wait for each echo, in milliseconds.
    #[arg(long, default_value_t = 2000)]
    timeout_ms: u64,
    /// Seed of the pseudo-random message contents.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Echo mode: re-publish every ping as a pong (decoded and re-encoded) until a stop message
    /// or `--idle-exit-s` seconds without traffic.
    #[arg(long)]
    echo: bool,
    /// Echo mode: exit after this many seconds without any message.
    #[arg(long, default_value_t = 30)]
    idle_exit_s: u64,
    /// Echo in this process instead of a child process.
    #[arg(long)]
    in_process: bool,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

fn url_arg(url: &str) -> Option<&str> {
    (!url.is_empty()).then_some(url)
}

/// Echo: decode each ping as its type, re-encode, publish as pong.
fn subscribe_echo(lcm: &Rc<Lcm>, stop: &Rc<RefCell<bool>>) -> Result<()> {
    macro_rules! echo {
        ($t:ty) => {{
            let out = Rc::clone(lcm);
            let name = <$t as LcmMessage>::LCM_TYPE_NAME;
            let pong = format!("{PONG}{name}");
            lcm.subscribe(&format!("{PING}{name}"), move |_: &str, m: $t, _| {
                if let Err(e) = out.publish(&pong, &m) {
                    eprintln!("lcm-selfcheck --echo: {e}");
                }
            })?;
        }};
    }
    for_each_lcm_type!(echo);
    let s = Rc::clone(stop);
    lcm.subscribe_raw(STOP, move |_, _, _| *s.borrow_mut() = true)?;
    Ok(())
}

fn run_echo(args: &Args) -> Result<()> {
    let lcm = Rc::new(Lcm::new(url_arg(&args.url))?);
    let stop = Rc::new(RefCell::new(false));
    subscribe_echo(&lcm, &stop)?;
    println!("ready");
    let mut last = Instant::now();
    while !*stop.borrow() {
        if lcm.handle_timeout(Duration::from_millis(200))? {
            last = Instant::now();
        } else if last.elapsed() > Duration::from_secs(args.idle_exit_s) {
            bail!("no message for {} s, exiting", args.idle_exit_s);
        }
    }
    Ok(())
}

#[derive(Default)]
struct TypeReport {
    fingerprint: u64,
    sent: usize,
    matched: usize,
    mismatched: usize,
    rtt_us: Vec<f64>,
}

fn spawn_echo(args: &Args) -> Result<Child> {
    let exe = std::env::current_exe().context("locating lcm-selfcheck")?;
    let mut child = Command::new(exe)
        .args(["--echo", "--idle-exit-s", "20", "--url", &args.url])
        .stdout(Stdio::piped())
        .spawn()
        .context("starting the echo process")?;
    let stdout = child.stdout.take().context("echo stdout")?;
    let mut line = String::new();
    BufReader::new(stdout)
        .read_line(&mut line)
        .context("waiting for the echo process")?;
    if line.trim() != "ready" {
        let _ = child.kill();
        let _ = child.wait();
        bail!("echo process did not start (see its error above)");
    }
    Ok(child)
}

fn check_type<T: LcmMessage>(
    lcm: &Lcm,
    args: &Args,
    rng: &mut SampleRng,
    report: &mut BTreeMap<&'static str, TypeReport>,
) -> Result<()> {
    let name = T::LCM_TYPE_NAME;
    let inbox: Rc<RefCell<Vec<T>>> = Rc::default();
    let i2 = Rc::clone(&inbox);
    let sub = lcm.subscribe(&format!("{PONG}{name}"), move |_: &str, m: T, _| {
        i2.borrow_mut().push(m)
    })?;
    let r = report.entry(name).or_default();
    r.fingerprint = T::FINGERPRINT;
    for _ in 0..args.count {
        let msg = T::sample(rng);
        let t0 = Instant::now();
        lcm.publish(&format!("{PING}{name}"), &msg)?;
        r.sent += 1;
        let deadline = t0 + Duration::from_millis(args.timeout_ms);
        while inbox.borrow().is_empty() && Instant::now() < deadline {
            lcm.handle_timeout(deadline.saturating_duration_since(Instant::now()))?;
        }
        if let Some(back) = inbox.borrow_mut().pop() {
            r.rtt_us.push(t0.elapsed().as_secs_f64() * 1e6);
            if back == msg {
                r.matched += 1;
            } else {
                r.mismatched += 1;
            }
        }
        inbox.borrow_mut().clear();
    }
    if sub.decode_errors() > 0 {
        r.mismatched += sub.decode_errors() as usize;
    }
    lcm.unsubscribe(&sub)?;
    Ok(())
}

fn main() -> Result<()> {
    let args = Args::parse();
    if args.echo {
        return run_echo(&args);
    }
    let lcm = Rc::new(Lcm::new(url_arg(&args.url))?);
    let stop = Rc::new(RefCell::new(false));
    let mut child = None;
    if args.in_process {
        subscribe_echo(&lcm, &stop)?;
    } else {
        child = Some(spawn_echo(&args)?);
    }
    let mut rng = SampleRng::new(args.seed);
    let mut report = BTreeMap::new();
    let mut result = Ok(());
    macro_rules! check {
        ($t:ty) => {
            if result.is_ok() {
                result = check_type::<$t>(&lcm, &args, &mut rng, &mut report);
            }
        };
    }
    for_each_lcm_type!(check);
    if let Some(mut c) = child {
        let _ = lcm.publish_raw(STOP, b"");
        let deadline = Instant::now() + Duration::from_secs(3);
        while c.try_wait()?.is_none() {
            if Instant::now() > deadline {
                let _ = c.kill();
                let _ = c.wait();
                break;
            }
            let _ = lcm.publish_raw(STOP, b"");
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    result?;

    let ok = report.values().all(|r| r.matched == r.sent && r.sent > 0);
    let total_sent: usize = report.values().map(|r| r.sent).sum();
    let total_matched: usize = report.values().map(|r| r.matched).sum();
    let mut out = String::new();
    let mode = if args.in_process {
        "in-process"
    } else {
        "two processes"
    };
    if args.json {
        let types: Vec<_> = report
            .iter()
            .map(|(name, r)| {
                let mean = r.rtt_us.iter().sum::<f64>() / r.rtt_us.len().max(1) as f64;
                let [p50, p99] = percentiles(&r.rtt_us, [0.5, 0.99]);
                serde_json::json!({
                    "type": name,
                    "fingerprint": format!("0x{:016x}", r.fingerprint),
                    "sent": r.sent,
                    "matched": r.matched,
                    "mismatched": r.mismatched,
                    "mean_round_trip_us": mean,
                    "p50_round_trip_us": p50,
                    "p99_round_trip_us": p99,
                })
            })
            .collect();
        let doc = serde_json::json!({
            "url": lcm.url(),
            "mode": mode,
            "ok": ok,
            "sent": total_sent,
            "matched": total_matched,
            "types": types,
        });
        out.push_str(&serde_json::to_string_pretty(&doc)?);
        out.push('\n');
    } else {
        let _ = writeln!(out, "LCM self-check on {} ({mode})", lcm.url());
        let _ = writeln!(
            out,
            "{:<34} {:>18} {:>5} {:>8} {:>14}",
            "type", "fingerprint", "sent", "matched", "mean RTT (us)"
        );
        for (name, r) in &report {
            let mean = r.rtt_us.iter().sum::<f64>() / r.rtt_us.len().max(1) as f64;
            let _ = writeln!(
                out,
                "{name:<34} 0x{:016x} {:>5} {:>8} {:>14.0}",
                r.fingerprint, r.sent, r.matched, mean
            );
        }
        let _ = writeln!(
            out,
            "{}: {total_matched} of {total_sent} messages came back intact",
            if ok { "OK" } else { "FAILED" }
        );
    }
    // A closed pipe (`| head`) is not an error worth a panic.
    let _ = std::io::stdout().write_all(out.as_bytes());
    if !ok {
        std::process::exit(1);
    }
    Ok(())
}

/// Nearest-rank quantiles of the round trips (NaN when none came back), as verify's tick times.
fn percentiles<const N: usize>(values: &[f64], q: [f64; N]) -> [f64; N] {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    q.map(|q| {
        v.get(((v.len() as f64 - 1.0) * q).round() as usize)
            .copied()
            .unwrap_or(f64::NAN)
    })
}
