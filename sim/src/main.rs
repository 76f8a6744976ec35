//! `cheetah-sim`: the simulator node. It subscribes to `leg_control_command` and publishes
//! `leg_control_data`, `state_estimator` and `simulator_state` every control period, like a Mini
//! Cheetah bridge. Lock-step (one control period per command, deterministic) or real time (wall
//! clock, last command held, 50 ms watchdog). `--bench` runs headless without LCM.
use anyhow::{bail, Context, Result};
use cheetah_jump::cli::{
    node_exit, signal_exit_status, signal_name, stop_note, Events, FloatRange, Stop,
};
use cheetah_jump::controller::wire::leg_command_from_lcm;
use cheetah_jump::robot::RobotDescription;
use cheetah_lcm::log::LogWriter;
use cheetah_lcm::LegControlCommandLcmt;
use cheetah_sim::messages::{self, Noise, CH_COMMAND, CH_DATA, CH_ESTIMATOR, CH_SIMULATOR};
use cheetah_sim::{LegCommand, Simulator, World};
use clap::Parser;
use std::cell::Cell;
use std::cell::RefCell;
use std::collections::VecDeque;
use std::path::PathBuf;
use std::rc::Rc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Watchdog: with no valid command for this long the drives get zero torque.
const WATCHDOG: Duration = Duration::from_millis(50);

/// The ranges of the float flags (`cheetah_jump::cli::FloatRange`, the check every binary uses);
/// the rate must also be a whole number of the world's physics steps.
const RATE_HZ: FloatRange = FloatRange::closed(100.0, 10_000.0, "Hz");
const DURATION_S: FloatRange = FloatRange::above(0.0, 1e7, "s");

#[derive(Parser, Debug)]
#[command(
    name = "cheetah-sim",
    about = "Mini Cheetah simulator on the Mini Cheetah LCM channels (leg_control_command in; \
             leg_control_data, state_estimator, simulator_state out)",
    after_help = "Exit status: 0 at --duration, 1 on an error, 2 on a usage error (a flag unknown, \
                  missing or out of range), 128 + the signal when stopped by \
                  SIGINT (130) or SIGTERM (143), after the log is closed and the summary printed; \
                  a second signal ends it at once."
)]
struct Args {
    /// World file (YAML, see sim/worlds/); default: flat ground, friction 0.5, robot standing.
    #[arg(long, value_name = "FILE")]
    world: Option<PathBuf>,
    /// Robot: a built-in name (mini-cheetah, mini-cheetah-paper) or a description file.
    #[arg(long, value_name = "NAME|FILE", default_value = "mini-cheetah")]
    robot: String,
    /// LCM URL; default: $LCM_DEFAULT_URL or udpm://239.255.76.67:7667?ttl=0.
    #[arg(long, value_name = "URL")]
    lcm_url: Option<String>,
    /// Advance one control period per received command (deterministic, as fast as possible).
    #[arg(long, conflicts_with = "realtime")]
    lockstep: bool,
    /// Step on the wall clock and hold the last command (the default).
    #[arg(long)]
    realtime: bool,
    /// Control rate, Hz, 100 to 10000 (the publish rate; its period must be a whole number of
    /// the world's physics steps).
    #[arg(long, value_name = "HZ", default_value_t = 500.0, value_parser = RATE_HZ, allow_negative_numbers = true)]
    rate: f64,
    /// Write every message of the run (in and out) to this LCM log file.
    #[arg(long, value_name = "FILE")]
    log: Option<PathBuf>,
    /// Stop after this much simulated time, s, above 0 up to 1e7 (default: run until SIGINT or
    /// SIGTERM).
    #[arg(long, value_name = "S", value_parser = DURATION_S, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Headless benchmark: simulate --duration seconds (default 20) standing under joint PD at
    /// --rate, no LCM, and print simulated seconds per wall second.
    #[arg(long)]
    bench: bool,
    /// Take every physics step as RK4 at the world's physics_dt_s (0.5 ms by default), as the
    /// world field `step: fixed` does. Without it the world's `step` applies; the default,
    /// adaptive, takes each pair of steps as one 1 ms step with the joint losses implicit,
    /// where the stiffness detected from its stages keeps it stable (docs/simulator.md).
    #[arg(long)]
    fixed_step: bool,
    /// Events as JSON, one object per line on stdout [default: one `[event] text` line each on
    /// stdout].
    #[arg(long)]
    json: bool,
}

/// A received message kept for the log: receive time (us) and bytes.
type RawEvent = (i64, Vec<u8>);

/// Counters of a run.
#[derive(Default, Debug)]
struct Stats {
    commands: u64,
    rejected: u64,
    decode_errors: u64,
    /// Periods in which a drive clamped the commanded torque (absurd but finite commands land here).
    clamped_periods: u64,
    watchdog_trips: u64,
    collisions: u64,
    periods: u64,
}

fn now_us() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_micros() as i64)
        .unwrap_or(0)
}

fn stand_command(robot: &RobotDescription) -> LegCommand {
    let mut q = [0.0; 12];
    for (i, v) in q.iter_mut().enumerate() {
        *v = robot.stand_q_rad[i % 3];
    }
    LegCommand::joint_pd(q, 80.0, 2.0)
}

fn main() -> std::process::ExitCode {
    node_exit("cheetah-sim", run())
}

/// The simulator; returns the signal that stopped it, if one did.
fn run() -> Result<Option<i32>> {
    let args = Args::parse();
    let out = Events { json: args.json };
    let robot = RobotDescription::resolve(&args.robot)
        .with_context(|| format!("--robot {}", args.robot))?;
    let mut world = match &args.world {
        Some(p) => World::load(p).with_context(|| format!("--world {}", p.display()))?,
        None => World::flat(),
    };
    if args.fixed_step {
        world.step = cheetah_sim::world::StepMode::Fixed;
    }
    let period = 1.0 / args.rate;
    let steps = period / world.physics_dt_s;
    if (steps - steps.round()).abs() > 1e-9 || steps.round() < 1.0 {
        bail!(
            "--rate {} Hz: the control period {period} s is not a whole number of physics steps of {} s (world physics_dt_s)",
            args.rate,
            world.physics_dt_s
        );
    }
    let mut sim = Simulator::new(&robot, &world)?;
    if args.bench {
        bench(
            &mut sim,
            &robot,
            period,
            args.duration.unwrap_or(20.0),
            &out,
        )?;
        return Ok(None);
    }
    let stop = Stop::install().context("installing the SIGINT and SIGTERM handlers")?;
    run_node(&args, &out, &mut sim, &world, period, &stop)
}

fn bench(
    sim: &mut Simulator,
    robot: &RobotDescription,
    period: f64,
    duration: f64,
    out: &Events,
) -> Result<()> {
    let cmd = stand_command(robot);
    let n = (duration / period).round() as u64;
    let start = Instant::now();
    for _ in 0..n {
        sim.set_command(&cmd).ok();
        sim.advance(period, |_| {});
    }
    let wall = start.elapsed().as_secs_f64();
    let ratio = sim.time_s / wall;
    out.event(
        "bench",
        &format!(
            "simulated {:.3} s in {wall:.3} s wall at {:.0} Hz control, physics step {} s ({:?}: {} long steps, {} fallback pairs): {ratio:.1}x real time",
            sim.time_s,
            1.0 / period,
            sim.world.physics_dt_s,
            sim.world.step,
            sim.long_steps,
            sim.fallback_pairs
        ),
        serde_json::json!({
            "simulated_s": sim.time_s, "wall_s": wall, "real_time_factor": ratio,
            "control_hz": 1.0 / period, "physics_dt_s": sim.world.physics_dt_s,
            "trunk_height_m": sim.state.pos_world_m.z,
            "step": format!("{:?}", sim.world.step).to_lowercase(),
            "long_steps": sim.long_steps, "fallback_pairs": sim.fallback_pairs,
        }),
    );
    Ok(())
}

fn run_node(
    args: &Args,
    out: &Events,
    sim: &mut Simulator,
    world: &World,
    period: f64,
    stop: &Stop,
) -> Result<Option<i32>> {
    let lcm = cheetah_lcm::Lcm::new(args.lcm_url.as_deref()).context("--lcm-url")?;
    let inbox: Rc<RefCell<VecDeque<LegControlCommandLcmt>>> =
        Rc::new(RefCell::new(VecDeque::with_capacity(64)));
    let raw_log: Rc<RefCell<Vec<RawEvent>>> = Rc::new(RefCell::new(Vec::new()));
    let logging = args.log.is_some();
    let undecodable: Rc<Cell<u64>> = Rc::default();
    let (ib, rl, ud) = (
        Rc::clone(&inbox),
        Rc::clone(&raw_log),
        Rc::clone(&undecodable),
    );
    // Raw, so that the log keeps every message as received, decodable or not; those that do not
    // decode (random bytes, another type's fingerprint, truncated) are counted here.
    let sub = lcm
        .subscribe_raw(CH_COMMAND, move |_, data, info| {
            if logging {
                rl.borrow_mut().push((info.recv_utime, data.to_vec()));
            }
            match LegControlCommandLcmt::decode(data) {
                Ok(m) => ib.borrow_mut().push_back(m),
                Err(_) => ud.set(ud.get() + 1),
            }
        })
        .context("subscribe leg_control_command")?;
    let mut log = match &args.log {
        Some(p) => Some(LogWriter::create(p).with_context(|| format!("--log {}", p.display()))?),
        None => None,
    };
    let mut noise = Noise::new(&world.sensor_noise);
    let mut stats = Stats::default();
    let mut timesteps: i64 = 0;
    let steps_per_period = (period / world.physics_dt_s).round() as i64;
    let lockstep = args.lockstep;
    out.event(
        "start",
        &format!(
            "{} on {} ({}), {:.0} Hz, robot {}",
            if lockstep { "lock-step" } else { "real time" },
            lcm.url(),
            args.world
                .as_ref()
                .map_or("flat".into(), |p| p.display().to_string()),
            1.0 / period,
            sim.model.robot.name
        ),
        serde_json::json!({"url": lcm.url(), "lockstep": lockstep, "rate_hz": 1.0 / period}),
    );
    let mut publish =
        |sim: &mut Simulator, timesteps: i64, log: &mut Option<LogWriter>| -> Result<()> {
            let data = messages::leg_data(sim, &mut noise);
            let est = messages::state_estimator(sim, &mut noise);
            let truth = messages::simulator_state(sim, timesteps);
            lcm.publish(CH_DATA, &data)?;
            lcm.publish(CH_ESTIMATOR, &est)?;
            lcm.publish(CH_SIMULATOR, &truth)?;
            if let Some(l) = log.as_mut() {
                let t = now_us();
                l.write_message(t, CH_DATA, &data)?;
                l.write_message(t, CH_ESTIMATOR, &est)?;
                l.write_message(t, CH_SIMULATOR, &truth)?;
            }
            Ok(())
        };
    publish(sim, timesteps, &mut log)?;
    let start = Instant::now();
    let mut last_cmd = Instant::now();
    let mut watchdog_tripped = false;
    let mut have_cmd = false;
    let mut next_tick = start + Duration::from_secs_f64(period);
    loop {
        if args.duration.is_some_and(|d| sim.time_s >= d - 1e-9) || stop.signal().is_some() {
            break;
        }
        // Wait for input: in lock-step until a command arrives, in real time until the tick.
        let mut got = false;
        if lockstep {
            while inbox.borrow().is_empty() && stop.signal().is_none() {
                stop.handle(&lcm, Duration::from_millis(100))?;
            }
        } else {
            loop {
                let now = Instant::now();
                if now >= next_tick || stop.signal().is_some() {
                    break;
                }
                stop.handle(&lcm, next_tick - now)?;
            }
            next_tick += Duration::from_secs_f64(period);
        }
        if stop.signal().is_some() {
            break;
        }
        if let Some(l) = log.as_mut() {
            for (t, d) in raw_log.borrow_mut().drain(..) {
                l.write_event(t, CH_COMMAND, &d)?;
            }
        }
        // In lock-step each command is one period; in real time the newest one wins.
        let mut taken = 0;
        loop {
            let next = if lockstep && taken == 1 {
                None
            } else {
                inbox.borrow_mut().pop_front()
            };
            let Some(m) = next else { break };
            taken += 1;
            stats.commands += 1;
            let cmd = leg_command_from_lcm(&m);
            match sim.set_command(&cmd) {
                Ok(()) => {
                    got = true;
                    have_cmd = true;
                }
                Err(e) => {
                    stats.rejected += 1;
                    out.event(
                        "rejected",
                        &format!("{e} (rejected so far: {})", stats.rejected),
                        serde_json::json!({"rejected": stats.rejected, "time_s": sim.time_s}),
                    );
                }
            }
        }
        if got {
            last_cmd = Instant::now();
            if watchdog_tripped {
                watchdog_tripped = false;
                out.event(
                    "watchdog_clear",
                    "commands again: drives on",
                    serde_json::json!({"time_s": sim.time_s}),
                );
            }
        } else if !lockstep && have_cmd && last_cmd.elapsed() > WATCHDOG && !watchdog_tripped {
            watchdog_tripped = true;
            stats.watchdog_trips += 1;
            sim.drive = cheetah_sim::Drive::ZeroTorque;
            out.event(
                "watchdog",
                "no command for 50 ms: zero torque",
                serde_json::json!({"time_s": sim.time_s}),
            );
        }
        let mut collisions = Vec::new();
        sim.drive_clamped = false;
        sim.advance(period, |e| collisions.push(*e));
        stats.clamped_periods += u64::from(sim.drive_clamped);
        for e in collisions {
            stats.collisions += 1;
            out.event(
                "collision",
                &format!("{:?} touched {:?} at {:.3} s", e.point, e.surface, e.time_s),
                serde_json::json!({"point": format!("{:?}", e.point), "surface": format!("{:?}", e.surface), "time_s": e.time_s}),
            );
        }
        timesteps += steps_per_period;
        stats.periods += 1;
        if !sim.state.is_finite() {
            bail!(
                "the simulation diverged at t = {:.4} s (state not finite)",
                sim.time_s
            );
        }
        publish(sim, timesteps, &mut log)?;
    }
    stats.decode_errors = undecodable.get();
    let _ = lcm.unsubscribe(&sub);
    // What arrived after the last period still goes into the log.
    if let Some(l) = log.as_mut() {
        for (t, d) in raw_log.borrow_mut().drain(..) {
            l.write_event(t, CH_COMMAND, &d)?;
        }
    }
    if let Some(l) = log {
        let p = l.finish()?;
        out.event(
            "log",
            &format!("log written to {}", p.display()),
            serde_json::json!({"path": p}),
        );
    }
    let signal = stop.signal();
    let stopped = stop_note(signal);
    out.event(
        "summary",
        &format!(
            "simulated {:.3} s in {:.3} s wall: {} periods, {} commands ({} rejected as not finite, {} undecodable), {} periods with a clamped drive torque, {} watchdog trips, {} collisions{stopped}",
            sim.time_s,
            start.elapsed().as_secs_f64(),
            stats.periods,
            stats.commands,
            stats.rejected,
            stats.decode_errors,
            stats.clamped_periods,
            stats.watchdog_trips,
            stats.collisions
        ),
        serde_json::json!({
            "simulated_s": sim.time_s, "wall_s": start.elapsed().as_secs_f64(),
            "periods": stats.periods, "commands": stats.commands, "rejected": stats.rejected,
            "decode_errors": stats.decode_errors, "clamped_periods": stats.clamped_periods,
            "watchdog_trips": stats.watchdog_trips,
            "collisions": stats.collisions, "trunk_height_m": sim.state.pos_world_m.z,
            "stopped_by": signal.map(signal_name),
            "exit_status": signal.map_or(0, signal_exit_status),
        }),
    );
    Ok(signal)
}
