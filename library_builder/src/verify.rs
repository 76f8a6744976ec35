//! The closed-loop proof of a trajectory, in process: the jump controller of
//! `cheetah_jump::controller` and the multibody simulator of `cheetah-sim`, in lock-step at the
//! control rate, exchanging exactly what the LCM wire carries (the message structs, with the wire's
//! f32 rounding, through the same conversions as the two nodes). It is the run of `scripts/demo`
//! and `tests/closed_loop_planned.rs` without the network, so a plan can be proved in a second of
//! CPU before anything is sent to a robot. Reports where the robot touched down against the plan,
//! and on request writes the run as an LCM log (`simulator_state` every tick, `jump_status` on every
//! state change, as the nodes publish them) for `jump-library plot`.
use anyhow::{bail, Context};
use cheetah_jump::controller::compensation::compensate_feed_forward;
use cheetah_jump::controller::wire::{
    command_to_lcm, est_from_lcm, leg_command_from_lcm, leg_from_lcm, status_to_lcm,
};
use cheetah_jump::controller::{
    Controller, ControllerConfig, JumpRequest, RequestMotion, StateId, TickInput, TickOutput,
};
use cheetah_jump::judge::{judge, RunFacts, TruthSample, Verdict};
use cheetah_jump::robot::RobotDescription;
use cheetah_jump::trajectory::Trajectory;
use cheetah_lcm::log::LogWriter;
use cheetah_lcm::{JumpStatusLcmt, LegControlCommandLcmt};
use cheetah_sim::messages::{self, Noise};
use cheetah_sim::{Simulator, World};

/// Standing time before the jump is requested, s (the node's `--auto-jump-delay`).
pub const STAND_BEFORE_JUMP_S: f64 = 1.0;
/// Time simulated after the trajectory ends, for the landing to settle, s.
pub const SETTLE_S: f64 = 2.0;
/// Longest stand-up allowed before the run counts as failed, s.
pub const STAND_UP_LIMIT_S: f64 = 6.0;
/// Longest crouch into the first frame allowed before the run counts as failed, s.
pub const CROUCH_LIMIT_S: f64 = 5.0;

/// One closed-loop run: the judge's verdict and the ground truth it rests on.
pub struct VerifyRun {
    /// The first jump's verdict.
    pub verdict: Verdict,
    /// The verdicts of the jumps played again, each from where the one before it landed
    /// (`jumps - 1` of them; fewer when a jump before did not end standing).
    pub repeats: Vec<Verdict>,
    /// One sample per control tick from the start of the run.
    pub samples: Vec<TruthSample>,
    /// Per jump played, the index of the sample the controller saw when it entered the jump (the
    /// start the judge measures from).
    pub jump_starts: Vec<usize>,
    /// The controller's state at each sample.
    pub states: Vec<StateId>,
    /// Compute time of each control tick (`Controller::tick` alone), us.
    pub tick_compute_us: Vec<f64>,
    /// The whole robot's angular momentum about its centre of mass at each sample, world,
    /// N m s: what flight conserves, so where it departs from the plan's tells a push that fell
    /// short from legs that took the trunk's rotation in flight.
    pub centroidal_ang_momentum_world: Vec<nalgebra::Vector3<f64>>,
    /// The whole robot's centre of mass (links and rotors) and its velocity at each sample,
    /// world, m and m/s: what the plan's CoM stands for (the trunk origin is not it once the legs
    /// move).
    pub com_world: Vec<(nalgebra::Vector3<f64>, nalgebra::Vector3<f64>)>,
}

impl VerifyRun {
    /// Every jump of the run landed (the first and each one played again).
    pub fn all_landed(&self) -> bool {
        self.verdict.landed && self.repeats.iter().all(|v| v.landed)
    }

    /// Median, 99th percentile and largest tick compute time, us, of the ticks the controller
    /// ended in one of `states` (all ticks when empty).
    pub fn tick_percentiles_us(&self, states: &[StateId]) -> [f64; 3] {
        let mut t: Vec<f64> = self
            .tick_compute_us
            .iter()
            .zip(&self.states)
            .filter(|(_, s)| states.is_empty() || states.contains(s))
            .map(|(t, _)| *t)
            .collect();
        t.sort_by(f64::total_cmp);
        let at = |q: f64| {
            t.get(((t.len() as f64 - 1.0) * q).round() as usize)
                .copied()
        };
        [at(0.5), at(0.99), t.last().copied()].map(|v| v.unwrap_or(f64::NAN))
    }
}

/// Plays `traj` on `robot` in `world` with the controller configuration `config` (its `dt_s` is
/// set to the trajectory's sample period) and reports the landing. `compensate`: add the
/// feed-forward terms the node adds by default (`--no-ff-compensation` turns them off there).
/// `log`: write the run there as an LCM log (simulator time as the events' timestamps).
pub fn verify(
    traj: &Trajectory,
    robot: &RobotDescription,
    world: &World,
    config: ControllerConfig,
    compensate: bool,
    log: Option<&std::path::Path>,
) -> anyhow::Result<VerifyRun> {
    verify_jumps(traj, robot, world, config, compensate, log, 1)
}

/// [`verify`], with the jump requested `jumps` times: each again from where the one before landed,
/// once the robot has stood for [`STAND_BEFORE_JUMP_S`] and [`SETTLE_S`] have passed since that
/// trajectory's end. The first jump starts from the stance the stand-up leaves, every later one
/// from where the one before landed (after the recovery stand, with the controller's defaults), as
/// a node playing a sequence of requests does. Only for a task on flat ground without obstacles (a
/// second jump onto a desk has no desk).
pub fn verify_jumps(
    traj: &Trajectory,
    robot: &RobotDescription,
    world: &World,
    mut config: ControllerConfig,
    compensate: bool,
    log: Option<&std::path::Path>,
    jumps: usize,
) -> anyhow::Result<VerifyRun> {
    if traj.robot != robot.name {
        bail!(
            "the trajectory was planned for `{}`, not for `{}`",
            traj.robot,
            robot.name
        );
    }
    if jumps == 0 {
        bail!("jumps: 0; give at least 1");
    }
    let task = &traj.task;
    if jumps > 1 && !task.on_flat_ground() {
        bail!(
            "jumps: {jumps}; a jump played again needs a task on flat ground without obstacles \
             (this one lands {} m up with {} obstacle(s))",
            task.dz_m,
            task.ground_obstacles.len() + task.aerial_obstacles.len()
        );
    }
    let period_s = traj.dt_s;
    config.dt_s = period_s;
    let mut playable = traj.clone();
    if compensate {
        compensate_feed_forward(&mut playable, robot);
    }
    let duration_s = traj.frames.last().map_or(0.0, |f| f.t_s);
    let mut ctrl = Controller::new(robot, config, Some(Box::new(playable)))
        .context("building the controller")?;
    let mut sim = Simulator::new(robot, world).context("building the simulator")?;
    let mut noise = Noise::new(&world.sensor_noise);
    let mut output = TickOutput::default();
    let mut msg = LegControlCommandLcmt::default();
    let mut log = log
        .map(|p| LogWriter::create(p).with_context(|| format!("--log {}", p.display())))
        .transpose()?;
    let mut status_msg = JumpStatusLcmt::default();
    // One sample a tick, for at most the whole run: no reallocation inside the loop.
    let per_jump_s =
        STAND_BEFORE_JUMP_S + CROUCH_LIMIT_S + duration_s + SETTLE_S + STAND_UP_LIMIT_S;
    let max_ticks = ((STAND_UP_LIMIT_S + jumps as f64 * per_jump_s) / period_s).ceil() as usize + 1;
    let mut truth = Vec::with_capacity(max_ticks);
    let mut states = Vec::with_capacity(max_ticks);
    let mut tick_compute_us = Vec::with_capacity(max_ticks);
    let mut centroidal = Vec::with_capacity(max_ticks);
    let mut com = Vec::with_capacity(max_ticks);
    let mut collisions = Vec::new();
    let mut rejected = 0;
    let mut t_s = 0.0;
    let mut stand_since: Option<f64> = None;
    // Per jump: the tick it was requested at and the tick the controller entered the jump.
    let mut request_ticks: Vec<usize> = Vec::with_capacity(jumps);
    let mut jump_ticks: Vec<usize> = Vec::with_capacity(jumps);
    // Collisions counted when each jump started, so that each jump is judged on its own.
    let mut collisions_at_jump: Vec<usize> = Vec::with_capacity(jumps);
    let mut first_fault = None;
    // No request before this time: the last trajectory's end plus the settling time.
    let mut next_request_s = 0.0;
    // From the last request to its jump at most: what a crouch takes.
    let mut request_deadline_s = STAND_UP_LIMIT_S + STAND_BEFORE_JUMP_S + CROUCH_LIMIT_S;
    for k in 0.. {
        let data = messages::leg_data(&mut sim, &mut noise);
        let est = messages::state_estimator(&sim, &mut noise);
        let gt = messages::simulator_state(&mut sim, k as i64);
        centroidal.push(centroidal_ang_momentum_world(&sim));
        com.push(com_world(&sim));
        let mut input = TickInput {
            t_s,
            leg: leg_from_lcm(&data),
            leg_age_s: 0.0,
            est: est_from_lcm(&est),
            est_age_s: 0.0,
            request: None,
        };
        // Ready for the next jump (or, after the last, done): standing for STAND_BEFORE_JUMP_S,
        // and SETTLE_S past the last trajectory's end.
        let mut ready = false;
        if ctrl.state() == StateId::Stand {
            let since = *stand_since.get_or_insert(t_s);
            ready = request_ticks.len() == jump_ticks.len()
                && first_fault.is_none()
                && t_s - since >= STAND_BEFORE_JUMP_S
                && t_s >= next_request_s;
        } else {
            stand_since = None;
        }
        if ready && request_ticks.len() == jumps {
            break;
        }
        if ready {
            request_ticks.push(k);
            request_deadline_s = t_s + CROUCH_LIMIT_S;
            let id = request_ticks.len() as i64;
            input.request = Some(JumpRequest::new(id, RequestMotion::Loaded));
        }
        let utime_us = (t_s * 1e6).round() as i64;
        if let Some(w) = log.as_mut() {
            w.write_message(utime_us, "simulator_state", &gt)?;
        }
        let tick_start = std::time::Instant::now();
        ctrl.tick(&input, &mut output);
        tick_compute_us.push(tick_start.elapsed().as_secs_f64() * 1e6);
        // On every change of state or of wire state (the jump's takeoff and flight are one state).
        let wire = output.status.wire_state as i8;
        if let (Some(w), true) = (
            log.as_mut(),
            output.state_changed || k == 0 || wire != status_msg.state,
        ) {
            status_to_lcm(&output.status, "", utime_us, &mut status_msg);
            w.write_message(utime_us, "jump_status", &status_msg)?;
        }
        let state = output.status.state;
        if first_fault.is_none() && state == StateId::Fault {
            first_fault = Some(output.status.detail.to_string());
        }
        if jump_ticks.len() < request_ticks.len() && state == StateId::Jump {
            jump_ticks.push(k);
            collisions_at_jump.push(collisions.len());
            next_request_s = t_s + duration_s + SETTLE_S;
        }
        truth.push(
            TruthSample::from_simulator_state(&gt)
                .map_err(|e| anyhow::anyhow!("simulator_state.quat at {t_s:.3} s: {e}"))?,
        );
        states.push(state);
        command_to_lcm(&output, &mut msg);
        if sim.set_command(&leg_command_from_lcm(&msg)).is_err() {
            rejected += 1;
        }
        // The jump's own knee and trunk contacts: a recovery stand's fold lays the trunk down.
        let jumping = matches!(state, StateId::Jump | StateId::Landing);
        sim.advance(period_s, |e| {
            if jumping {
                collisions.push(*e)
            }
        });
        t_s += period_s;
        let gave_up = request_ticks.is_empty() && t_s > STAND_UP_LIMIT_S + STAND_BEFORE_JUMP_S;
        // A request the controller refuses leaves it standing: stop after what a crouch takes.
        let pending = jump_ticks.len() < request_ticks.len();
        let refused = pending && t_s > request_deadline_s;
        // A jump that did not end standing (a fault, a fall) is not played again.
        let stopped = !jump_ticks.is_empty()
            && request_ticks.len() == jump_ticks.len()
            && t_s >= next_request_s + STAND_UP_LIMIT_S + STAND_BEFORE_JUMP_S;
        if gave_up || refused || stopped || (jump_ticks.is_empty() && state == StateId::Fault) {
            break;
        }
    }
    if let Some(w) = log {
        w.finish()?;
    }
    if states.is_empty() {
        bail!("the run produced no sample");
    }
    // Jump i is judged on the samples up to the next jump's request (the whole run for the last),
    // its collisions from its start to there.
    let mut verdicts = Vec::with_capacity(jumps);
    for i in 0..jump_ticks.len().max(1) {
        let end = request_ticks.get(i + 1).copied().unwrap_or(states.len());
        let first = collisions_at_jump.get(i).copied().unwrap_or(0);
        let last = collisions_at_jump
            .get(i + 1)
            .copied()
            .unwrap_or(collisions.len());
        // A fault stops the requests, so every jump but the last had none.
        let last_jump = i + 1 >= jump_ticks.len();
        let facts = RunFacts {
            // The state the controller saw when it started the jump is the sample before.
            jump_start: jump_ticks.get(i).map(|j| j.saturating_sub(1)),
            final_state: states[end - 1].name().to_string(),
            faults: if last_jump { output.status.faults } else { 0 },
            first_fault: if last_jump { first_fault.clone() } else { None },
            collisions_in_jump_and_landing: last - first,
            rejected_commands: rejected,
        };
        verdicts.push(judge(traj, &truth[..end], &facts));
    }
    let verdict = verdicts.remove(0);
    Ok(VerifyRun {
        verdict,
        repeats: verdicts,
        samples: truth,
        jump_starts: jump_ticks.iter().map(|j| j.saturating_sub(1)).collect(),
        states,
        tick_compute_us,
        centroidal_ang_momentum_world: centroidal,
        com_world: com,
    })
}

/// The whole robot's centre of mass and its velocity (total linear momentum over total mass),
/// world, m and m/s (the kinematics must be current).
fn com_world(sim: &Simulator) -> (nalgebra::Vector3<f64>, nalgebra::Vector3<f64>) {
    let h = sim.ws.momentum_world(&sim.model);
    let mass_kg = sim.model.robot.multibody_mass_kg();
    (
        sim.ws.com_world(&sim.model),
        nalgebra::Vector3::new(h[3], h[4], h[5]) / mass_kg,
    )
}

/// The whole robot's angular momentum about its centre of mass, world, N m s (the kinematics must
/// be current, as `messages::simulator_state` leaves them).
fn centroidal_ang_momentum_world(sim: &Simulator) -> nalgebra::Vector3<f64> {
    let h = sim.ws.momentum_world(&sim.model);
    let com = sim.ws.com_world(&sim.model);
    let ang = nalgebra::Vector3::new(h[0], h[1], h[2]);
    let lin = nalgebra::Vector3::new(h[3], h[4], h[5]);
    ang - com.cross(&lin)
}
