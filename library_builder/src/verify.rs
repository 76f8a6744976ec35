//! The closed-loop proof of a trajectory, in process: the jump controller of
//! `cheetah_jump::controller` and the multibody simulator of `cheetah-sim`, in lock-step at the
//! control rate, exchanging exactly what the LCM wire carries (the message structs, with the wire's
//! f32 rounding, through the same conversions as the two nodes). It is the run of `scripts/demo`
//! and `tests/closed_loop_planned.rs` without the network, so a plan can be proved in a second of
//! CPU before anything is sent to a robot. Reports where the robot touched down against the plan,
//! and on request writes the run as an LCM log (`simulator_state` every tick, `jump_status` on every
//! state change, as the nodes publish them) for `jump-library plot`.
use anyhow::{bail, Context};
use cheetah_jump::controller::compensation::{compensate_leg_weight, compensate_unmodelled_torque};
use cheetah_jump::controller::wire::{command_to_lcm, est_from_lcm, leg_from_lcm, status_to_lcm};
use cheetah_jump::controller::{
    Controller, ControllerConfig, JumpRequest, RequestMotion, StateId, TickInput, TickOutput,
};
use cheetah_jump::robot::{rot_world_body_from_quat_wxyz, RobotDescription};
use cheetah_jump::trajectory::Trajectory;
use cheetah_lcm::log::LogWriter;
use cheetah_lcm::{JumpStatusLcmt, LegControlCommandLcmt};
use cheetah_sim::messages::{self, Noise};
use cheetah_sim::{Simulator, World};
use nalgebra::{Rotation3, Vector3};
use serde::Serialize;

/// Touchdown within this distance of the plan (x-y) counts as landed, m (as `scripts/demo`).
pub const LANDED_DISTANCE_M: f64 = 0.1;
/// And within this rotation of the planned touchdown attitude, rad (as `scripts/demo`).
pub const LANDED_ROTATION_RAD: f64 = 0.5;
/// Standing time before the jump is requested, s (the node's `--auto-jump-delay`).
pub const STAND_BEFORE_JUMP_S: f64 = 1.0;
/// Time simulated after the trajectory ends, for the landing to settle, s.
pub const SETTLE_S: f64 = 2.0;
/// Longest stand-up allowed before the run counts as failed, s.
pub const STAND_UP_LIMIT_S: f64 = 6.0;
/// Longest crouch into the first frame allowed before the run counts as failed, s.
pub const CROUCH_LIMIT_S: f64 = 5.0;

/// The outcome of one closed-loop run.
#[derive(Clone, Debug, Serialize)]
pub struct VerifyReport {
    /// Touched down within [`LANDED_DISTANCE_M`] and [`LANDED_ROTATION_RAD`] of the plan, no fault,
    /// standing upright at the end.
    pub landed: bool,
    /// Planned CoM displacement at touchdown (x, y) from the start, m.
    pub planned_displacement_m: [f64; 2],
    /// Simulated trunk displacement at touchdown (x, y) from the jump's start, m.
    pub touchdown_displacement_m: Option<[f64; 2]>,
    pub touchdown_error_m: Option<f64>,
    /// Angle between the simulated and the planned change of attitude from start to touchdown, rad.
    pub rotation_error_rad: Option<f64>,
    pub planned_flight_s: f64,
    pub flight_s: Option<f64>,
    /// The controller's state at the end, its fault count and the first fault's reason.
    pub final_state: String,
    pub faults: u32,
    pub first_fault: Option<String>,
    /// Body z axis . world z axis at the end (1 upright).
    pub upright_at_end: f64,
    /// Knee or trunk contacts (the simulator's collision events) after the jump started.
    pub collisions_after_jump_start: usize,
    /// Commands the simulator refused (non-finite values; must be 0).
    pub rejected_commands: usize,
    pub simulated_s: f64,
    /// Why `landed` is false, in words.
    pub problems: Vec<String>,
}

/// One sample of the simulator's ground truth.
struct Truth {
    pos_world_m: Vector3<f64>,
    rot_world_body: Rotation3<f64>,
    foot_load_n: f64,
    state: StateId,
}

/// Plays `traj` on `robot` in `world` with the controller configuration `config` (its `dt_s` is
/// set to the trajectory's sample period) and reports the landing. `compensate`: add the
/// feed-forward terms the node adds by default (`--no-ff-compensation` turns them off there).
/// `log`: write the run there as an LCM log (simulator time as the events' timestamps).
pub fn verify(
    traj: &Trajectory,
    robot: &RobotDescription,
    world: &World,
    mut config: ControllerConfig,
    compensate: bool,
    log: Option<&std::path::Path>,
) -> anyhow::Result<VerifyReport> {
    if traj.robot != robot.name {
        bail!(
            "the trajectory was planned for `{}`, not for `{}`",
            traj.robot,
            robot.name
        );
    }
    let period_s = traj.dt_s;
    config.dt_s = period_s;
    let mut playable = traj.clone();
    if compensate {
        compensate_unmodelled_torque(&mut playable, robot);
        compensate_leg_weight(&mut playable, robot);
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
    let max_ticks =
        ((STAND_UP_LIMIT_S + STAND_BEFORE_JUMP_S + CROUCH_LIMIT_S + duration_s + SETTLE_S)
            / period_s)
            .ceil() as usize
            + 1;
    let mut truth = Vec::with_capacity(max_ticks);
    let mut collisions = Vec::new();
    let mut rejected = 0;
    let mut t_s = 0.0;
    let mut stand_since: Option<f64> = None;
    let mut requested = false;
    let mut jump_tick: Option<usize> = None;
    let mut first_fault = None;
    let mut end_s = f64::INFINITY;
    // From start to the jump at most: stand-up, the stand before the request, a crouch.
    let max_wait_s = STAND_UP_LIMIT_S + STAND_BEFORE_JUMP_S + CROUCH_LIMIT_S;
    for k in 0.. {
        let data = messages::leg_data(&mut sim, &mut noise);
        let est = messages::state_estimator(&sim, &mut noise);
        let gt = messages::simulator_state(&mut sim, k as i64);
        let mut input = TickInput {
            t_s,
            leg: leg_from_lcm(&data),
            leg_age_s: 0.0,
            est: est_from_lcm(&est),
            est_age_s: 0.0,
            request: None,
        };
        if ctrl.state() == StateId::Stand {
            let since = *stand_since.get_or_insert(t_s);
            if !requested && t_s - since >= STAND_BEFORE_JUMP_S {
                requested = true;
                input.request = Some(JumpRequest::new(1, RequestMotion::Loaded));
            }
        } else {
            stand_since = None;
        }
        let utime_us = (t_s * 1e6).round() as i64;
        if let Some(w) = log.as_mut() {
            w.write_message(utime_us, "simulator_state", &gt)?;
        }
        ctrl.tick(&input, &mut output);
        // On every change of state or of wire state (the jump's takeoff and flight are one state).
        let wire = output.status.wire_state as i8;
        if let (Some(w), true) = (
            log.as_mut(),
            output.state_changed || k == 0 || wire != status_msg.state,
        ) {
            status_to_lcm(&output.status, utime_us, &mut status_msg);
            w.write_message(utime_us, "jump_status", &status_msg)?;
        }
        let state = output.status.state;
        if first_fault.is_none() && state == StateId::Fault {
            first_fault = Some(output.status.detail.to_string());
        }
        if jump_tick.is_none() && state == StateId::Jump {
            jump_tick = Some(k);
            end_s = t_s + duration_s + SETTLE_S;
        }
        let rot = rot_world_body_from_quat_wxyz(&gt.quat)
            .map_err(|e| anyhow::anyhow!("simulator_state.quat at {t_s:.3} s: {e}"))?;
        truth.push(Truth {
            pos_world_m: Vector3::from(gt.p),
            rot_world_body: rot,
            // Compliant contact can pull briefly (damping); only pushing counts as load.
            foot_load_n: gt.f_foot.iter().map(|f| f[2].max(0.0)).sum(),
            state,
        });
        command_to_lcm(&output, &mut msg);
        if sim.set_command(&messages::command_from_lcm(&msg)).is_err() {
            rejected += 1;
        }
        let jumped = jump_tick.is_some();
        sim.advance(period_s, |e| {
            if jumped {
                collisions.push(*e)
            }
        });
        t_s += period_s;
        let gave_up = !requested && t_s > STAND_UP_LIMIT_S + STAND_BEFORE_JUMP_S;
        // A request the controller refuses leaves it standing: stop after what a crouch takes.
        let refused = requested && jump_tick.is_none() && t_s > max_wait_s;
        if t_s >= end_s || gave_up || refused || (jump_tick.is_none() && state == StateId::Fault) {
            break;
        }
    }
    if let Some(w) = log {
        w.finish()?;
    }
    let last = truth.last().context("the run produced no sample")?;
    let final_state = last.state;
    let upright = last.rot_world_body[(2, 2)];
    let planned_start = Vector3::from(traj.frames[0].com_pos_world_m);
    let planned_land = Vector3::from(traj.landing_com_world_m);
    let planned_disp = [
        planned_land[0] - planned_start[0],
        planned_land[1] - planned_start[1],
    ];
    let pt = &traj.phase_times;
    let mut report = VerifyReport {
        landed: false,
        planned_displacement_m: planned_disp,
        touchdown_displacement_m: None,
        touchdown_error_m: None,
        rotation_error_rad: None,
        planned_flight_s: pt.touchdown_s - pt.takeoff_s,
        flight_s: None,
        final_state: final_state.name().to_string(),
        faults: output.status.faults,
        first_fault,
        upright_at_end: upright,
        collisions_after_jump_start: collisions.len(),
        rejected_commands: rejected,
        simulated_s: t_s,
        problems: Vec::new(),
    };
    let Some(j0) = jump_tick else {
        report.problems.push(format!(
            "the controller never started the jump (ended in {final_state:?})"
        ));
        return Ok(report);
    };
    // The state the controller saw when it started the jump is the sample before.
    let start = &truth[j0.saturating_sub(1)];
    let lift = truth[j0..].iter().position(|s| s.foot_load_n == 0.0);
    let touchdown = lift.and_then(|l| {
        truth[j0 + l..]
            .iter()
            .position(|s| s.foot_load_n > 0.0)
            .map(|d| (l, j0 + l + d))
    });
    match touchdown {
        None => report
            .problems
            .push("the robot never left the ground and came down".into()),
        Some((l, td)) => {
            let s = &truth[td];
            let disp = s.pos_world_m - start.pos_world_m;
            let err =
                ((disp[0] - planned_disp[0]).powi(2) + (disp[1] - planned_disp[1]).powi(2)).sqrt();
            let plan_rot = |t: f64| {
                let f = traj
                    .frames
                    .iter()
                    .find(|f| f.t_s >= t - 1e-9)
                    .unwrap_or(&traj.frames[traj.frames.len() - 1]);
                rot_world_body_from_quat_wxyz(&f.quat_wxyz)
            };
            let planned_turn = plan_rot(0.0)
                .and_then(|r0| plan_rot(pt.touchdown_s).map(|r1| r0.inverse() * r1))
                .map_err(|e| anyhow::anyhow!("trajectory quaternion: {e}"))?;
            let sim_turn = start.rot_world_body.inverse() * s.rot_world_body;
            let rot_err = (planned_turn.inverse() * sim_turn).angle();
            report.touchdown_displacement_m = Some([disp[0], disp[1]]);
            report.touchdown_error_m = Some(err);
            report.rotation_error_rad = Some(rot_err);
            report.flight_s = Some((td - (j0 + l)) as f64 * period_s);
            if err > LANDED_DISTANCE_M {
                report.problems.push(format!(
                    "touched down {err:.3} m from the plan (limit {LANDED_DISTANCE_M} m)"
                ));
            }
            if rot_err > LANDED_ROTATION_RAD {
                report.problems.push(format!(
                    "touched down {rot_err:.3} rad from the planned attitude (limit \
                     {LANDED_ROTATION_RAD} rad)"
                ));
            }
        }
    }
    if report.faults > 0 {
        report.problems.push(format!(
            "{} controller fault(s), the first: {}",
            report.faults,
            report.first_fault.as_deref().unwrap_or("?")
        ));
    }
    if final_state != StateId::Stand {
        report
            .problems
            .push(format!("ended in {}, not stand", final_state.name()));
    }
    if upright < 0.9 {
        report.problems.push(format!(
            "not upright at the end (body z . world z = {upright:.3})"
        ));
    }
    if rejected > 0 {
        report
            .problems
            .push(format!("the simulator refused {rejected} command(s)"));
    }
    report.landed = report.problems.is_empty();
    Ok(report)
}
