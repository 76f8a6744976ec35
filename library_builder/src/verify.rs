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
    BeforeRequest, Controller, ControllerConfig, JumpRequest, RequestMotion, StateId, TickInput,
    TickOutput,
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
    /// How far the world's boxes were moved (x, y), m: to the robot's whole-body CoM where it
    /// stood when its first jump was requested, in a world whose boxes are measured from there
    /// (`World::boxes_from_standing_robot`, a task's world). None: they stayed where the world put them.
    pub boxes_moved_m: Option<[f64; 2]>,
    /// The run stopped at its touchdown ([`Shortcuts::stop_at_touchdown_beyond`]): the verdict's
    /// touchdown figures are the whole run's, its end (state, rest, and so `landed`) the
    /// touchdown's. Beyond the limits ([`Verdict::missed_touchdown`]) the whole run would not
    /// have landed either; inside them, whether it would have is not known.
    pub cut_short: bool,
}

/// What a proof may leave out without changing what the judge says of the touchdown.
#[derive(Clone, Copy, Default)]
pub struct Shortcuts<'a> {
    /// Resume from the stand-up kept here when it was simulated for the same robot, world and
    /// controller configuration, and keep this run's stand-up here when none is.
    pub stand_up: Option<&'a StandUpStart>,
    /// Stop at a touchdown whose larger error over its limit ([`Verdict::worst_fraction`]) is
    /// above this fraction: its touchdown figures are final ([`VerifyRun::cut_short`]); above 1
    /// the jump has not landed whatever follows. A single jump only.
    pub stop_at_touchdown_beyond: Option<f64>,
}

/// The stand-up that every run of one robot, world and controller configuration begins with, up to
/// the tick its jump is requested at: simulated by the first run given this, resumed by every later
/// one. The controller reads no trajectory before a request (`Controller::before_request`), so a
/// resumed run is tick for tick the run from the start (`a_run_resumed_from_the_stand_up_is_the_run_from_the_start`);
/// a proof's stand-up is a third of its simulated time.
#[derive(Default)]
pub struct StandUpStart {
    kept: std::sync::Mutex<Option<std::sync::Arc<Standing>>>,
}

/// A run's state at the top of the tick its first jump is requested at.
struct Standing {
    world: World,
    k: usize,
    t_s: f64,
    stand_since: Option<f64>,
    sim: Simulator,
    noise: Noise,
    ctrl: BeforeRequest,
    truth: Vec<TruthSample>,
    states: Vec<StateId>,
    tick_compute_us: Vec<f64>,
    centroidal: Vec<nalgebra::Vector3<f64>>,
    com: Vec<(nalgebra::Vector3<f64>, nalgebra::Vector3<f64>)>,
}

impl StandUpStart {
    fn get(&self) -> Option<std::sync::Arc<Standing>> {
        self.kept.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    fn keep(&self, standing: Standing) {
        let mut kept = self.kept.lock().unwrap_or_else(|e| e.into_inner());
        if kept.is_none() {
            *kept = Some(std::sync::Arc::new(standing));
        }
    }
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

/// A plan's proof: [`verify`] with the node's feed-forward compensation, no log, and `shortcuts`.
pub fn prove(
    traj: &Trajectory,
    robot: &RobotDescription,
    world: &World,
    config: ControllerConfig,
    shortcuts: Shortcuts,
) -> anyhow::Result<VerifyRun> {
    run(traj, robot, world, config, true, None, 1, shortcuts)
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
    config: ControllerConfig,
    compensate: bool,
    log: Option<&std::path::Path>,
    jumps: usize,
) -> anyhow::Result<VerifyRun> {
    run(
        traj,
        robot,
        world,
        config,
        compensate,
        log,
        jumps,
        Shortcuts::default(),
    )
}

/// Whether a run asks for its next jump at a tick the controller starts in `state`: standing for
/// [`STAND_BEFORE_JUMP_S`] (`stand_since`: since when, when it stood at the tick before), no fault,
/// no request pending, and the settling time after the last trajectory past.
fn ready_for_request(
    state: StateId,
    stand_since: Option<f64>,
    t_s: f64,
    next_request_s: f64,
    nothing_pending: bool,
) -> bool {
    state == StateId::Stand
        && nothing_pending
        && t_s - stand_since.unwrap_or(t_s) >= STAND_BEFORE_JUMP_S
        && t_s >= next_request_s
}

#[allow(clippy::too_many_arguments)]
fn run(
    traj: &Trajectory,
    robot: &RobotDescription,
    world: &World,
    mut config: ControllerConfig,
    compensate: bool,
    log: Option<&std::path::Path>,
    jumps: usize,
    shortcuts: Shortcuts,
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
    // A log needs the stand-up's messages: such a run simulates its own.
    let stand_up = shortcuts.stand_up.filter(|_| log.is_none());
    let kept = stand_up.and_then(|s| s.get());
    // The first run given the cache keeps its stand-up there.
    let keep_into = stand_up.filter(|_| kept.is_none());
    let mut first_k = 0;
    if let Some(standing) = kept.filter(|s| s.world == *world) {
        if ctrl.resume(&standing.ctrl).is_ok() {
            sim = standing.sim.clone();
            noise = standing.noise.clone();
            truth.extend_from_slice(&standing.truth);
            states.extend_from_slice(&standing.states);
            tick_compute_us.extend_from_slice(&standing.tick_compute_us);
            centroidal.extend_from_slice(&standing.centroidal);
            com.extend_from_slice(&standing.com);
            t_s = standing.t_s;
            stand_since = standing.stand_since;
            first_k = standing.k;
        }
    }
    let mut cut_short = false;
    let mut boxes_moved_m = None;
    for k in first_k.. {
        // The tick the first jump is requested at: where a later run can resume.
        if let (Some(keep), 0) = (keep_into, request_ticks.len()) {
            let since = if ctrl.state() == StateId::Stand {
                stand_since
            } else {
                None
            };
            // Nothing a resumed run would not start with: no fault, no refused command (the
            // run's counts, not kept), no collision (counted in the jump only).
            let clean = first_fault.is_none() && rejected == 0 && collisions.is_empty();
            if ready_for_request(ctrl.state(), since, t_s, next_request_s, clean) {
                if let Some(saved) = ctrl.before_request() {
                    keep.keep(Standing {
                        world: world.clone(),
                        k,
                        t_s,
                        stand_since,
                        sim: sim.clone(),
                        noise: noise.clone(),
                        ctrl: saved,
                        truth: truth.clone(),
                        states: states.clone(),
                        tick_compute_us: tick_compute_us.clone(),
                        centroidal: centroidal.clone(),
                        com: com.clone(),
                    });
                }
            }
        }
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
        if ctrl.state() == StateId::Stand {
            stand_since.get_or_insert(t_s);
        } else {
            stand_since = None;
        }
        let ready = ready_for_request(
            ctrl.state(),
            stand_since,
            t_s,
            next_request_s,
            request_ticks.len() == jump_ticks.len() && first_fault.is_none(),
        );
        if ready && request_ticks.len() == jumps {
            break;
        }
        if ready {
            if request_ticks.is_empty()
                && sim.world.boxes_from_standing_robot
                && !sim.world.boxes.is_empty()
            {
                // The task's boxes, measured from the robot as it stands when the jump is asked.
                let (com_world_m, _) = com_world(&sim);
                let by_m = [com_world_m.x, com_world_m.y];
                sim.world.move_boxes(by_m);
                boxes_moved_m = Some(by_m);
            }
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
        // A touchdown (the feet loaded again after the jump's start): its figures are final.
        if let (Some(beyond), 1, Some(&j), Some(&[before, now])) = (
            shortcuts.stop_at_touchdown_beyond,
            jumps,
            jump_ticks.first(),
            truth.last_chunk::<2>(),
        ) {
            if k > j && before.foot_load_n <= 0.0 && now.foot_load_n > 0.0 {
                let facts = RunFacts {
                    jump_start: Some(j.saturating_sub(1)),
                    ..RunFacts::default()
                };
                let v = judge(traj, &truth, &facts);
                if v.touchdown_error_m.is_some() && v.worst_fraction() > beyond {
                    cut_short = true;
                    break;
                }
            }
        }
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
        boxes_moved_m,
        cut_short,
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

#[cfg(test)]
mod tests {
    use super::*;
    use cheetah_jump::planner::constraints::planner_de_settings;
    use cheetah_jump::planner::plan::plan;
    use cheetah_jump::planner::task::{MotionKind, Task};

    /// The seed-1 plan of `motion` on `mini-cheetah`, as DE found it (no refinement).
    fn planned(robot: &RobotDescription, motion: MotionKind) -> Trajectory {
        let p = plan(robot, &Task::new(motion), &planner_de_settings(1)).unwrap();
        assert!(p.result.feasible(), "{motion}");
        p.problem
            .trajectory(&p.result.best_x, p.result.best_eval.energy_j)
            .unwrap()
    }

    /// Everything a run reports but the tick compute times (wall clock).
    fn assert_same_run(a: &VerifyRun, b: &VerifyRun, what: &str) {
        assert_eq!(a.verdict, b.verdict, "{what}");
        assert_eq!(a.samples, b.samples, "{what}");
        assert_eq!(a.states, b.states, "{what}");
        assert_eq!(a.jump_starts, b.jump_starts, "{what}");
        assert_eq!(
            a.centroidal_ang_momentum_world, b.centroidal_ang_momentum_world,
            "{what}"
        );
        assert_eq!(a.com_world, b.com_world, "{what}");
        assert_eq!(a.cut_short, b.cut_short, "{what}");
    }

    /// A proof that keeps its stand-up, and a proof of another plan that resumes from it, are
    /// tick for tick the runs from the start; a world other than the kept one simulates its own.
    #[test]
    fn a_run_resumed_from_the_stand_up_is_the_run_from_the_start() {
        let robot = RobotDescription::builtin("mini-cheetah").unwrap();
        let world = World::flat();
        let config = ControllerConfig::default();
        let jump = planned(&robot, MotionKind::FrontJump);
        let spin = planned(&robot, MotionKind::YawSpin);
        let start = StandUpStart::default();
        let shortcuts = Shortcuts {
            stand_up: Some(&start),
            stop_at_touchdown_beyond: None,
        };
        let keeping = prove(&jump, &robot, &world, config.clone(), shortcuts).unwrap();
        let kept = start.get().expect("the first proof keeps its stand-up");
        assert!(kept.k > 0 && kept.states.last() == Some(&StateId::Stand));
        let fresh = verify(&jump, &robot, &world, config.clone(), true, None).unwrap();
        assert_same_run(&keeping, &fresh, "the run that kept the stand-up");
        let resumed = prove(&spin, &robot, &world, config.clone(), shortcuts).unwrap();
        let fresh = verify(&spin, &robot, &world, config.clone(), true, None).unwrap();
        assert_same_run(&resumed, &fresh, "another plan resumed from it");
        // The resumed run did not simulate the stand-up again: its first samples are the kept
        // ones, bit for bit, and the kept stand-up is still the first run's.
        assert_eq!(resumed.samples[..kept.k], kept.truth[..]);
        assert!(std::sync::Arc::ptr_eq(&kept, &start.get().unwrap()));
        let mut slippery = world.clone();
        slippery.ground_friction *= 0.8;
        let own = prove(&spin, &robot, &slippery, config.clone(), shortcuts).unwrap();
        let fresh = verify(&spin, &robot, &slippery, config, true, None).unwrap();
        assert_same_run(&own, &fresh, "another world");
    }

    /// A task's boxes are measured from the robot where it stands when the jump is requested: a
    /// world that says so has them moved there at the request, by the whole-body CoM the
    /// simulator has at that tick, which the stand-up leaves away from the origin the robot was
    /// placed at; a world file's stay where it puts them. Far behind the robot, the box changes
    /// nothing else of the run.
    #[test]
    fn a_tasks_boxes_are_measured_from_the_standing_robot() {
        let robot = RobotDescription::builtin("mini-cheetah").unwrap();
        let config = ControllerConfig::default();
        let jump = planned(&robot, MotionKind::FrontJump);
        let mut file = World::flat();
        file.boxes.push(cheetah_sim::world::BoxObstacle {
            name: "behind".into(),
            min_m: [-3.0, -0.5, 0.0],
            max_m: [-2.9, 0.5, 0.05],
            friction: None,
        });
        let mut task = file.clone();
        task.boxes_from_standing_robot = true;
        let placed = verify(&jump, &robot, &file, config.clone(), true, None).unwrap();
        let moved = verify(&jump, &robot, &task, config, true, None).unwrap();
        assert_eq!(placed.boxes_moved_m, None);
        // The request's tick: the controller leaves its stand for the crouch there.
        let request = moved
            .states
            .iter()
            .position(|s| *s == StateId::Crouch)
            .expect("a crouch");
        assert_eq!(moved.states[request - 1], StateId::Stand);
        let (com, _) = moved.com_world[request];
        assert_eq!(moved.boxes_moved_m, Some([com.x, com.y]));
        assert!(
            com.x.abs() > 1e-3,
            "the robot stands {} m from the origin",
            com.x
        );
        assert_same_run(&placed, &moved, "a box far behind");
    }

    /// A proof stopped at a missed touchdown has the whole run's touchdown (position, rotation,
    /// flight) and its samples up to there; a plan that touches down inside the limits is not
    /// stopped, and its run is the whole one.
    #[test]
    fn a_run_cut_short_at_its_touchdown_has_the_whole_runs_touchdown() {
        let robot = RobotDescription::builtin("mini-cheetah").unwrap();
        let world = World::flat();
        let config = ControllerConfig::default();
        let stop = Shortcuts {
            stand_up: None,
            stop_at_touchdown_beyond: Some(1.0),
        };
        let flip = planned(&robot, MotionKind::LeftFlip);
        let whole = verify(&flip, &robot, &world, config.clone(), true, None).unwrap();
        assert!(
            whole.verdict.missed_touchdown(),
            "the unrefined left flip misses its touchdown: {:?}",
            whole.verdict.problems
        );
        let cut = prove(&flip, &robot, &world, config.clone(), stop).unwrap();
        assert!(cut.cut_short && !whole.cut_short);
        let (c, w) = (&cut.verdict, &whole.verdict);
        assert!(!c.landed && c.missed_touchdown());
        assert_eq!(c.touchdown_displacement_m, w.touchdown_displacement_m);
        assert_eq!(c.touchdown_error_m, w.touchdown_error_m);
        assert_eq!(c.touchdown_rotation_rad, w.touchdown_rotation_rad);
        assert_eq!(c.rotation_error_rad, w.rotation_error_rad);
        assert_eq!(c.flight_s, w.flight_s);
        assert_eq!(c.touchdown_height_m, w.touchdown_height_m);
        assert_eq!(c.worst_fraction(), w.worst_fraction());
        // It ends at the touchdown: the feet loaded again after its flight, the landing (and
        // the stand after it) not simulated.
        let n = cut.samples.len();
        assert!(cut.samples[n - 2].foot_load_n <= 0.0 && cut.samples[n - 1].foot_load_n > 0.0);
        assert!(matches!(
            cut.states.last(),
            Some(StateId::Jump | StateId::Landing)
        ));
        assert!(whole.states[n..].contains(&StateId::Stand));
        assert_eq!(cut.samples[..], whole.samples[..n]);
        let jump = planned(&robot, MotionKind::FrontJump);
        let whole = verify(&jump, &robot, &world, config.clone(), true, None).unwrap();
        assert!(!whole.verdict.missed_touchdown(), "{:?}", whole.verdict);
        let not_cut = prove(&jump, &robot, &world, config.clone(), stop).unwrap();
        assert_same_run(&not_cut, &whole, "a touchdown inside the limits");
        // Stopped at any touchdown: the figures of the same touchdown, landed not known.
        let any = Shortcuts {
            stand_up: None,
            stop_at_touchdown_beyond: Some(0.0),
        };
        let cut = prove(&jump, &robot, &world, config, any).unwrap();
        let (c, w) = (&cut.verdict, &whole.verdict);
        assert!(cut.cut_short && w.landed && !c.missed_touchdown());
        assert_eq!(c.touchdown_displacement_m, w.touchdown_displacement_m);
        assert_eq!(c.rotation_error_rad, w.rotation_error_rad);
        assert_eq!(cut.samples[..], whole.samples[..cut.samples.len()]);
    }
}
