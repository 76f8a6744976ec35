//! `cheetah-jump`: the jump controller node. A thin LCM edge around the pure state machine
//! (`cheetah_jump::controller`): it subscribes to `leg_control_data`, `state_estimator`,
//! `jump_request` and upstream's `interface_request` (`control_mode`), ticks the controller on
//! every `leg_control_data` (lock-step with the simulator) or on a wall-clock fallback when data
//! stop, and publishes `leg_control_command`, `jump_status` and one `interface_response` per
//! `interface_request`. The mapping between the wire types and the controller types, both request
//! channels included, is `cheetah_jump::controller::wire` (the in-process closed loop of
//! `jump-library verify` uses it too).
use anyhow::{bail, Context, Result};
use cheetah_jump::cli::{
    node_exit, signal_exit_status, signal_name, stop_note, Events, FloatRange, Stop,
};
use cheetah_jump::controller::compensation::compensate_feed_forward;
use cheetah_jump::controller::request::RequestSlot;
use cheetah_jump::controller::wire::{
    command_to_lcm, control_request_from_lcm, control_response_to_lcm, est_from_lcm, leg_from_lcm,
    reply_to_lcm, request_from_lcm, status_to_lcm,
};
use cheetah_jump::controller::{
    Controller, ControllerConfig, DatPlayback, JumpRequest, Playable, RequestMotion, StateId,
    Status, TickInput, TickOutput, TrajectoryRef,
};
use cheetah_jump::dat::DatPlan;
use cheetah_jump::library::runtime::{
    LibraryWorker, PlayOptions, Repertoire, ReplanSettings, DEFAULT_PLAY_WITHIN, DEFAULT_REACH,
};
use cheetah_jump::robot::RobotDescription;
use cheetah_jump::trajectory::Trajectory;
use cheetah_lcm::{
    ControlParameterRequestLcmt, JumpRequestLcmt, JumpStatusLcmt, Lcm, LegControlCommandLcmt,
    LegControlDataLcmt, StateEstimatorLcmt,
};
use clap::Parser;
use std::cell::RefCell;
use std::path::PathBuf;
use std::rc::Rc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

const CH_COMMAND: &str = "leg_control_command";
const CH_DATA: &str = "leg_control_data";
const CH_ESTIMATOR: &str = "state_estimator";
const CH_REQUEST: &str = "jump_request";
const CH_STATUS: &str = "jump_status";
const CH_INTERFACE_REQUEST: &str = "interface_request";
const CH_INTERFACE_RESPONSE: &str = "interface_response";

/// The ranges of the float flags (`cheetah_jump::cli::FloatRange`, the check every binary uses).
const RATE_HZ: FloatRange = FloatRange::closed(100.0, 10_000.0, "Hz");
const FALLBACK_MS: FloatRange = FloatRange::above(0.0, 10_000.0, "ms");
const AUTO_JUMP_DELAY_S: FloatRange = FloatRange::closed(0.0, 3600.0, "s");
const DURATION_S: FloatRange = FloatRange::above(0.0, 1e7, "s");
/// Library distances (`docs/library-format.md`, Selector: 0.1 m of travel counts 1).
const LIBRARY_DISTANCE: FloatRange = FloatRange::closed(0.0, 100.0, "(normalised distance)");
/// Messages handled at most between two ticks; a flood beyond it waits in liblcm's queue.
const MAX_MESSAGES_PER_TICK: usize = 4096;
/// liblcm's queue for each request channel (its default, 30, would drop a burst without a count).
const REQUEST_QUEUE: usize = 4096;

#[derive(Parser, Debug)]
#[command(
    name = "cheetah-jump",
    about = "Mini Cheetah jump controller: passive -> stand up -> stand -> (jump_request) crouch -> \
             jump playback -> soft landing -> stand, with safety checks on throughout. Subscribes \
             leg_control_data, state_estimator, jump_request and upstream's interface_request \
             (control_mode 0 passive, 1/3/6 stand, 9 back flip, 11 front jump; answered on \
             interface_response); publishes leg_control_command, \
             jump_status (see docs/controller.md, docs/lcm.md).",
    after_help = "Exit status: 0 at --duration, 1 on an error, 2 on a usage error (a flag unknown, \
                  missing or out of range), 128 + the signal when stopped by \
                  SIGINT (130) or SIGTERM (143), after the summary; a second signal ends it at once."
)]
struct Args {
    /// Robot: a built-in name (mini-cheetah, mini-cheetah-paper) or a description file (YAML).
    #[arg(long, value_name = "NAME|FILE", default_value = "mini-cheetah")]
    robot: String,
    /// LCM URL; default: $LCM_DEFAULT_URL or udpm://239.255.76.67:7667?ttl=0.
    #[arg(long, value_name = "URL")]
    lcm_url: Option<String>,
    /// Upstream offline plan to play (Cheetah-Software .dat: 22 float32 columns, 1 ms frames),
    /// with the stock timeline (back flip: frames 0..600; front jump: 0..610).
    #[arg(long, value_name = "FILE", conflicts_with = "trajectory")]
    dat: Option<PathBuf>,
    /// Play a .dat up to this frame instead of the stock hand-over frame (a frame of the file).
    #[arg(long, value_name = "FRAME", requires = "dat")]
    dat_end_frame: Option<usize>,
    /// Planner trajectory file (JSON, docs/task-format.md) to play.
    #[arg(long, value_name = "FILE", group = "planned")]
    trajectory: Option<PathBuf>,
    /// Pre-motion library to play (a directory from `jump-library build`, or its index.yaml):
    /// every entry is checked and compensated at start, before the first tick (a bad entry
    /// refuses the start, naming its file); each jump_request plays the nearest entry of its
    /// motion that clears its obstacles, is planned for on a worker thread when it lies between
    /// entries, or is refused beyond --library-reach (docs/controller.md, Library).
    #[arg(long, value_name = "DIR|FILE", group = "planned", conflicts_with_all = ["dat", "trajectory", "auto_jump"])]
    library: Option<PathBuf>,
    /// Library: the nearest entry within this distance is played as it is; farther, the request
    /// is planned for (0 to 100; distance 1 = 0.1 m of travel, 0.05 m of height or 30 deg).
    #[arg(long, value_name = "D", default_value_t = DEFAULT_PLAY_WITHIN, value_parser = LIBRARY_DISTANCE, requires = "library", allow_negative_numbers = true)]
    play_within: f64,
    /// Library: a request farther than this from every entry of its motion is refused with the
    /// nearest distance (FAULT_NO_TRAJECTORY), 0 to 100.
    #[arg(long, value_name = "D", default_value_t = DEFAULT_REACH, value_parser = LIBRARY_DISTANCE, requires = "library", allow_negative_numbers = true)]
    library_reach: f64,
    /// Library: never plan between entries; play the nearest entry within --library-reach.
    #[arg(long, requires = "library")]
    no_replan: bool,
    /// Library: threads of the planner between entries, 1 to 64 (the control loop keeps its own).
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=64), requires = "library")]
    plan_threads: u16,
    /// Play the trajectory's (or the library's) torques as planned, without adding what the
    /// planner's single-rigid-body model leaves out: the rotor and link inertia (gear^2 I_rotor
    /// qdd, link inertia about the joint), the joint losses, and the torque that carries the legs'
    /// own mass with the trunk against gravity (added to stance joints by default; N m).
    #[arg(long, requires = "planned")]
    no_ff_compensation: bool,
    /// Control rate, Hz, 100 to 10000: the controller clock advances 1/rate per tick.
    #[arg(long, value_name = "HZ", default_value_t = 500.0, value_parser = RATE_HZ, allow_negative_numbers = true)]
    rate: f64,
    /// Wall-clock fallback: tick anyway after this long without leg_control_data, ms, above 0 up
    /// to 10000 (this is what lets the watchdog fire when the robot goes silent).
    #[arg(long, value_name = "MS", default_value_t = 50.0, value_parser = FALLBACK_MS, allow_negative_numbers = true)]
    fallback_ms: f64,
    /// Controller configuration (YAML, every field of ControllerConfig; see --print-config; its
    /// dt_s must be 1 / --rate). Unknown fields and values out of range are refused.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Print the effective configuration as YAML and exit.
    #[arg(long)]
    print_config: bool,
    /// Jump once by itself after standing for --auto-jump-delay seconds (no jump_request needed).
    #[arg(long)]
    auto_jump: bool,
    /// Standing time before the automatic jump, s, 0 to 3600.
    #[arg(long, value_name = "S", default_value_t = 1.0, value_parser = AUTO_JUMP_DELAY_S, allow_negative_numbers = true)]
    auto_jump_delay: f64,
    /// Stop after this much controller time, s, above 0 up to 1e7 (default: run until SIGINT or
    /// SIGTERM).
    #[arg(long, value_name = "S", value_parser = DURATION_S, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Events as JSON, one object per line on stdout [default: one `[event] text` line each on
    /// stdout].
    #[arg(long)]
    json: bool,
}

fn now_us() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as i64)
}

/// What the LCM handlers leave for the loop.
#[derive(Default)]
struct Inbox {
    leg: Option<LegControlDataLcmt>,
    leg_new: bool,
    est: Option<StateEstimatorLcmt>,
    est_new: bool,
    /// This period's requests of both channels, reduced to the one the next tick acts on (the
    /// rest counted); the tag is the index of an `interface_request` in `interface`.
    requests: RequestSlot<Option<usize>>,
    /// This period's `interface_request`s: each is answered on `interface_response` at the tick,
    /// acted on or not, as upstream's robot program answers every one.
    interface: Vec<ControlParameterRequestLcmt>,
}

fn load_playable(
    args: &Args,
    robot: &RobotDescription,
) -> Result<(Option<Box<dyn Playable>>, String)> {
    if let Some(p) = &args.dat {
        let plan = DatPlan::load(p).with_context(|| format!("--dat {}", p.display()))?;
        let mut pb = DatPlayback::stock(plan);
        if let Some(k) = args.dat_end_frame {
            let n = pb.plan().len();
            if k >= n {
                bail!(
                    "--dat-end-frame {k}: {} has frames 0 to {}",
                    p.display(),
                    n.saturating_sub(1)
                );
            }
            pb = pb.with_end_frame(k);
        }
        let name = p
            .file_name()
            .map_or("dat".into(), |s| s.to_string_lossy().into_owned());
        return Ok((Some(Box::new(pb)), name));
    }
    if let Some(p) = &args.trajectory {
        let mut t = Trajectory::load(p).with_context(|| format!("--trajectory {}", p.display()))?;
        if !args.no_ff_compensation {
            compensate_feed_forward(&mut t, robot);
        }
        let name = p
            .file_name()
            .map_or("trajectory".into(), |s| s.to_string_lossy().into_owned());
        return Ok((Some(Box::new(t)), name));
    }
    Ok((None, String::new()))
}

/// The name `jump_status` carries for the trajectory a status is about: a library entry's or a
/// plan's (the controller's), the loaded file's (the node's), or none.
fn trajectory_name<'a>(ctrl: &'a Controller, st: &Status, loaded: &'a str) -> &'a str {
    match st.trajectory {
        TrajectoryRef::Loaded => loaded,
        other => ctrl.trajectory_name(other).unwrap_or(""),
    }
}

fn main() -> std::process::ExitCode {
    node_exit("cheetah-jump", run())
}

/// The node; returns the signal that stopped it, if one did.
fn run() -> Result<Option<i32>> {
    let args = Args::parse();
    let out = Events { json: args.json };
    let period_s = 1.0 / args.rate;
    let cfg = match &args.config {
        Some(p) => {
            let cfg =
                ControllerConfig::load(p).with_context(|| format!("--config {}", p.display()))?;
            if (cfg.dt_s - period_s).abs() > 1e-12 {
                bail!(
                    "--config {}: field `dt_s` is {} s but --rate {} Hz ticks every {period_s} s (set dt_s to 1 / rate)",
                    p.display(),
                    cfg.dt_s,
                    args.rate
                );
            }
            cfg
        }
        None => ControllerConfig {
            dt_s: period_s,
            ..ControllerConfig::default()
        },
    };
    if args.print_config {
        print!(
            "{}",
            cheetah_jump::yaml::to_string(&cfg, std::path::Path::new("<config>"))?
        );
        return Ok(None);
    }
    let stop = Stop::install().context("installing the SIGINT and SIGTERM handlers")?;
    let robot = RobotDescription::resolve(&args.robot)
        .with_context(|| format!("--robot {}", args.robot))?;
    let (playable, traj_name) = load_playable(&args, &robot)?;
    let duration = playable.as_ref().map(|p| p.duration_s());
    let mut ctrl = match &args.library {
        None => Controller::new(&robot, cfg, playable).context("building the controller")?,
        Some(path) => {
            let t0 = Instant::now();
            let compensate = !args.no_ff_compensation;
            let repertoire = Repertoire::load(path, &robot, compensate)
                .with_context(|| format!("--library {}", path.display()))?;
            let opts = PlayOptions {
                play_within: args.play_within,
                reach: args.library_reach,
                replan: (!args.no_replan).then(|| ReplanSettings {
                    threads: usize::from(args.plan_threads),
                    ..ReplanSettings::default()
                }),
            };
            if opts.play_within > opts.reach {
                bail!(
                    "--play-within {} is beyond --library-reach {}: nothing would be planned for",
                    opts.play_within,
                    opts.reach
                );
            }
            let worker = LibraryWorker::spawn(
                repertoire.library.clone(),
                robot.clone(),
                opts.clone(),
                compensate,
            )
            .with_context(|| format!("--library {}", path.display()))?;
            let entries = repertoire.library.index.entries.len();
            let ctrl = Controller::with_library(&robot, cfg, repertoire, worker)
                .with_context(|| format!("--library {}", path.display()))?;
            out.event(
                "library",
                &format!(
                    "{} with {entries} entries, each checked and compensated in {:.3} s; plays the nearest entry within {}, {} up to {}, refuses beyond",
                    path.display(),
                    t0.elapsed().as_secs_f64(),
                    opts.play_within,
                    if opts.replan.is_some() { "plans between entries" } else { "plays the nearest" },
                    opts.reach
                ),
                serde_json::json!({"path": path, "entries": entries,
                                   "load_s": t0.elapsed().as_secs_f64(),
                                   "play_within": opts.play_within, "reach": opts.reach,
                                   "replan": opts.replan.is_some()}),
            );
            ctrl
        }
    };

    let lcm = Lcm::new(args.lcm_url.as_deref())?;
    let inbox: Rc<RefCell<Inbox>> = Rc::default();
    let ib = Rc::clone(&inbox);
    let sub_data = lcm.subscribe(CH_DATA, move |_, m: LegControlDataLcmt, _| {
        let mut b = ib.borrow_mut();
        b.leg = Some(m);
        b.leg_new = true;
    })?;
    let ib = Rc::clone(&inbox);
    let sub_est = lcm.subscribe(CH_ESTIMATOR, move |_, m: StateEstimatorLcmt, _| {
        let mut b = ib.borrow_mut();
        b.est = Some(m);
        b.est_new = true;
    })?;
    let ib = Rc::clone(&inbox);
    let sub_req = lcm.subscribe(CH_REQUEST, move |_, m: JumpRequestLcmt, _| {
        ib.borrow_mut().requests.offer(request_from_lcm(&m), None);
    })?;
    let ib = Rc::clone(&inbox);
    let sub_iface = lcm.subscribe(
        CH_INTERFACE_REQUEST,
        move |_, m: ControlParameterRequestLcmt, _| {
            let mut b = ib.borrow_mut();
            let k = b.interface.len();
            b.requests.offer(control_request_from_lcm(&m), Some(k));
            b.interface.push(m);
        },
    )?;
    for sub in [&sub_req, &sub_iface] {
        lcm.set_queue_capacity(sub, REQUEST_QUEUE)?;
    }
    out.event(
        "start",
        &format!(
            "robot {} on {}, {:.0} Hz, trajectory {} ({})",
            robot.name,
            lcm.url(),
            args.rate,
            if traj_name.is_empty() {
                "none"
            } else {
                &traj_name
            },
            duration.map_or("-".into(), |d| format!("{d:.3} s")),
        ),
        serde_json::json!({"robot": robot.name, "url": lcm.url(), "rate_hz": args.rate,
                           "trajectory": traj_name, "trajectory_duration_s": duration}),
    );

    let fallback = Duration::from_secs_f64(args.fallback_ms / 1000.0);
    let mut t_s = 0.0_f64;
    let mut leg_t_s = f64::NEG_INFINITY;
    let mut est_t_s = f64::NEG_INFINITY;
    let mut last_tick = Instant::now();
    let mut output = TickOutput::default();
    let mut cmd_msg = LegControlCommandLcmt::default();
    let mut status_msg = JumpStatusLcmt {
        trajectory_name: traj_name.clone(),
        ..Default::default()
    };
    let mut last_status_s = f64::NEG_INFINITY;
    let mut ticks: u64 = 0;
    let (mut tick_total_s, mut tick_max_s) = (0.0_f64, 0.0_f64);
    let mut fallback_ticks: u64 = 0;
    let mut stand_since: Option<f64> = None;
    let mut auto_sent = false;
    let (mut replies, mut repeats) = (0_u64, 0_u64);
    let mut interface: Vec<ControlParameterRequestLcmt> = Vec::new();
    loop {
        if args.duration.is_some_and(|d| t_s >= d - 1e-9) || stop.signal().is_some() {
            break;
        }
        // Wait for leg data (and, in the same period, the state estimate), or the fallback.
        let deadline = last_tick + fallback;
        let mut data_tick = false;
        loop {
            let now = Instant::now();
            if inbox.borrow().leg_new {
                // The simulator publishes state_estimator right after leg_control_data: wait
                // briefly for it so that both are of the same period.
                let wait_until = now + Duration::from_millis(2);
                while !inbox.borrow().est_new && Instant::now() < wait_until {
                    stop.handle(&lcm, wait_until - Instant::now())?;
                }
                data_tick = true;
                break;
            }
            if now >= deadline || stop.signal().is_some() {
                break;
            }
            stop.handle(&lcm, deadline - now)?;
        }
        // Everything that has arrived is handled before the tick, so that a request flood
        // neither queues behind this period nor holds back the leg data of the next one.
        for _ in 0..MAX_MESSAGES_PER_TICK {
            if !stop.handle(&lcm, Duration::ZERO)? {
                break;
            }
        }
        // The controller clock: one period per data tick, the wall time on a fallback tick.
        let wall = last_tick.elapsed().as_secs_f64();
        last_tick = Instant::now();
        t_s += if data_tick {
            period_s
        } else {
            wall.max(period_s)
        };
        if !data_tick {
            fallback_ticks += 1;
        }
        let mut input = TickInput {
            t_s,
            ..Default::default()
        };
        {
            let mut b = inbox.borrow_mut();
            if b.leg_new {
                leg_t_s = t_s;
                b.leg_new = false;
            }
            if b.est_new {
                est_t_s = t_s;
                b.est_new = false;
            }
            if let Some(m) = &b.leg {
                input.leg = leg_from_lcm(m);
            }
            if let Some(m) = &b.est {
                input.est = est_from_lcm(m);
            }
            // Kept for this tick's answers; the inbox starts the next period empty.
            std::mem::swap(&mut interface, &mut b.interface);
            b.interface.clear();
        }
        input.leg_age_s = t_s - leg_t_s;
        input.est_age_s = t_s - est_t_s;
        // Automatic jump: once, after standing for the delay, numbered after the last request
        // the controller acted on (an out-of-range number it refused is not one).
        if ctrl.state() == StateId::Stand {
            let since = *stand_since.get_or_insert(t_s);
            if args.auto_jump && !auto_sent && t_s - since >= args.auto_jump_delay {
                auto_sent = true;
                let n = ctrl.last_request_number().unwrap_or(0).saturating_add(1);
                let auto = JumpRequest::new(n, RequestMotion::Loaded);
                inbox.borrow_mut().requests.offer(auto, None);
            }
        } else {
            stand_since = None;
        }
        // One request per tick: the period's newest that stops or holds, else its newest.
        let taken = inbox.borrow_mut().requests.take();
        input.request = taken.map(|(r, _)| r);
        let answer = taken.and_then(|(_, k)| k);
        let t_compute = Instant::now();
        ctrl.tick(&input, &mut output);
        let tick_s = t_compute.elapsed().as_secs_f64();
        tick_total_s += tick_s;
        tick_max_s = tick_max_s.max(tick_s);
        ticks += 1;
        command_to_lcm(&output, &mut cmd_msg);
        lcm.publish(CH_COMMAND, &cmd_msg)?;

        let st = &output.status;
        // A library request is answered when the worker's answer comes (a later tick).
        if let Some(r) = &input.request {
            let replied = output
                .reply
                .is_some_and(|p| p.request_number == r.request_number);
            if replied || ctrl.pending_request() == Some(r.request_number) {
                replies += 1;
            } else {
                repeats += 1;
            }
        }
        if let Some(reply) = &output.reply {
            let name = trajectory_name(&ctrl, st, &traj_name);
            reply_to_lcm(reply, st, name, now_us(), &mut status_msg);
            lcm.publish(CH_STATUS, &status_msg)?;
            out.event(
                "reply",
                &format!(
                    "request {}: {}{}",
                    reply.request_number,
                    status_msg.reason,
                    if status_msg.trajectory_name.is_empty() {
                        String::new()
                    } else {
                        format!(" [{}]", status_msg.trajectory_name)
                    }
                ),
                serde_json::json!({"t_s": t_s, "request_number": reply.request_number,
                                   "accepted": reply.accepted, "fault_code": reply.code as i8,
                                   "reason": status_msg.reason,
                                   "trajectory_name": status_msg.trajectory_name,
                                   "library_distance": reply.detail.library_distance()}),
            );
        }
        // Every interface_request is answered, as upstream's robot program does, once the
        // controller has handled it: the one acted on (a repeated number is answered again but not
        // acted on) and those its period dropped (counted; no line on stdout for them, so that a
        // flood does not flood the output).
        for (k, m) in interface.iter().enumerate() {
            lcm.publish(CH_INTERFACE_RESPONSE, &control_response_to_lcm(m))?;
            if answer == Some(k) {
                out.event(
                    "interface_response",
                    &format!("interface_request {} answered", m.request_number),
                    serde_json::json!({"t_s": t_s, "request_number": m.request_number,
                                       "acted_on": output.reply.is_some(),
                                       "accepted": output.reply.as_ref().is_some_and(|r| r.accepted)}),
                );
            }
        }
        interface.clear();
        // On a change of state or of wire state (takeoff and flight are both the jump state), and
        // at 10 Hz.
        let wire_changed = st.wire_state as i8 != status_msg.state;
        if output.state_changed || wire_changed || t_s - last_status_s >= 0.1 - 1e-9 {
            last_status_s = t_s;
            status_to_lcm(
                st,
                trajectory_name(&ctrl, st, &traj_name),
                now_us(),
                &mut status_msg,
            );
            lcm.publish(CH_STATUS, &status_msg)?;
            if output.state_changed {
                out.event(
                    "state",
                    &format!("t {t_s:.3} s: {}", status_msg.reason),
                    serde_json::json!({"t_s": t_s, "state": st.state.name(),
                                       "wire_state": st.wire_state as i8,
                                       "fault_code": st.fault_code as i8, "reason": status_msg.reason,
                                       "body_pos_world_m": input.est.pos_world_m,
                                       "body_rpy_rad": input.est.rpy_rad}),
                );
            }
        }
    }
    let st = &output.status;
    let slot = inbox.borrow().requests;
    let decode_errors = sub_data.decode_errors()
        + sub_est.decode_errors()
        + sub_req.decode_errors()
        + sub_iface.decode_errors();
    let signal = stop.signal();
    let stopped = stop_note(signal);
    out.event(
        "end",
        &format!(
            "{ticks} ticks ({fallback_ticks} on the fallback clock), {:.3} s, tick compute mean {:.2} us max {:.2} us, final state {}, {} faults, {} ticks with clamped feed-forward, data decode errors {decode_errors}; requests: {} received, {replies} answered, {} dropped for a newer one of the same period, {repeats} repeats ignored, {} unhandled at the end{stopped}",
            t_s,
            1e6 * tick_total_s / ticks.max(1) as f64,
            1e6 * tick_max_s,
            st.state.name(),
            st.faults,
            st.torque_clamps,
            slot.offered,
            slot.superseded,
            slot.pending(),
        ),
        serde_json::json!({"ticks": ticks, "fallback_ticks": fallback_ticks, "t_s": t_s,
                           "tick_compute_mean_us": 1e6 * tick_total_s / ticks.max(1) as f64,
                           "tick_compute_max_us": 1e6 * tick_max_s,
                           "state": st.state.name(), "faults": st.faults,
                           "torque_clamp_ticks": st.torque_clamps,
                           "decode_errors": decode_errors,
                           "requests_received": slot.offered, "requests_answered": replies,
                           "requests_superseded": slot.superseded, "requests_repeated": repeats,
                           "requests_pending": slot.pending(),
                           "stopped_by": signal.map(signal_name),
                           "exit_status": signal.map_or(0, signal_exit_status)}),
    );
    Ok(signal)
}
