//! The jump state machine on a synthetic robot: the whole sequence with the stock back flip, every
//! state's timed exit, faults (NaN, stale data, attitude, joint limits) with their commands,
//! request validation, the torque clamp, the landing filter against the analytic first-order
//! response, and never a NaN command over random inputs.
mod controller_common;
use cheetah_jump::controller::landing::LowPass;
use cheetah_jump::controller::{
    Controller, ControllerConfig, DatPlayback, Detail, FaultCode, JointTargets, JumpRequest,
    Playable, PlaybackSample, RequestMotion, StateId, TickInput, TickOutput, WireState,
};
use controller_common::*;
use nalgebra::{Rotation3, Vector3};
use proptest::prelude::*;

fn assert_zero_torque(out: &TickOutput) {
    let c = &out.command;
    for (name, a) in c.fields() {
        assert!(
            a.iter().all(|v| *v == 0.0 || name == "q_des"),
            "{name}: {a:?}"
        );
    }
}

#[test]
fn full_sequence_with_the_stock_backflip() {
    let mut rig = Rig::flip();
    let cfg = ControllerConfig::default();
    rig.tick();
    assert_eq!(rig.state(), StateId::Passive);
    assert_zero_torque(&rig.out);
    let t = rig.run_until(StateId::StandUp, 2.0);
    rig.assert_timed(t, cfg.passive_settle_s, "passive");
    // The ramp starts at the measured (lying) posture: no step.
    for i in 0..12 {
        assert!((rig.out.command.q_des_rad[i] - LYING_Q[i % 3]).abs() < 1e-3);
    }
    let t = rig.run_until(StateId::Stand, 5.0);
    rig.assert_timed(t, cfg.fold_s + cfg.fold_hold_s + cfg.stand_up_s, "stand up");
    rig.run_for(cfg.stand_ramp_s + 0.2);
    for i in 0..12 {
        assert!((rig.out.command.q_des_rad[i] - rig.robot.stand_q_rad[i % 3]).abs() < 1e-9);
    }
    assert_eq!(rig.out.status.wire_state, WireState::Idle);
    // Gravity feed-forward: the knee pushes (tau = J^T f with the foot pushing down).
    assert!(rig.out.command.tau_ff_n_m[2].abs() > 0.5);

    let out = *rig.request(1, RequestMotion::BackFlip);
    let reply = out.reply.expect("a reply");
    assert!(reply.accepted, "{}", reply.detail);
    assert_eq!(out.status.state, StateId::Crouch);
    assert_eq!(out.status.wire_state, WireState::Prepare);
    assert_eq!(out.status.request_number, 1);
    // Crouch ramps from the stand posture (the first crouch command is still there).
    assert!((out.command.q_des_rad[1] - rig.robot.stand_q_rad[1]).abs() < 1e-3);
    let t = rig.run_until(StateId::Jump, 3.0);
    rig.assert_timed(t, cfg.crouch_s + cfg.crouch_hold_s, "crouch");
    // First jump tick: frame 0, feed-forward 1.2 tau / 2 of frame 0.
    let plan = mc_flip();
    let f0 = plan.frame(0);
    assert!((rig.out.command.q_des_rad[1] - f0[3]).abs() < 1e-6);
    assert!((rig.out.command.q_des_rad[8] - f0[6]).abs() < 1e-6);
    assert!((rig.out.command.tau_ff_n_m[1] - 1.2 * f0[14] / 2.0).abs() < 1e-5);
    assert!((rig.out.command.tau_ff_n_m[7] - 1.2 * f0[16] / 2.0).abs() < 1e-5);
    // An upstream file plays with upstream's gains, not the planner trajectories' jump gains.
    assert_eq!(rig.out.command.kp_joint_n_m_rad[1], cfg.dat_gains.kp[1]);
    assert_eq!(rig.out.command.kd_joint_n_m_s_rad[1], cfg.dat_gains.kd[1]);
    assert_ne!(cfg.dat_gains.kp[1], cfg.jump_gains.kp[1]);
    let mut saw_flight = false;
    let t_jump = {
        let t0 = rig.input.t_s;
        while rig.state() == StateId::Jump {
            rig.tick();
            saw_flight |= rig.out.status.wire_state == WireState::Flight;
            assert!(rig.input.t_s - t0 < 1.0);
        }
        rig.input.t_s - t0
    };
    assert!(saw_flight, "the plan has a flight phase");
    assert_eq!(rig.state(), StateId::Landing);
    // The body floats during the planned flight in this rig: the landing comes at the plan's end.
    rig.assert_timed(t_jump, 0.6, "jump");
    assert!(matches!(
        rig.out.status.detail,
        Detail::Landing {
            by_contact: false,
            ..
        }
    ));
    assert_eq!(rig.out.command.kp_joint_n_m_rad[2], cfg.landing_gains.kp[2]);
    assert_eq!(rig.out.command.tau_ff_n_m, [0.0; 12]);
    // The recovery stand: fold and stand up again, then the stand says done.
    let t = rig.run_until(StateId::StandUp, 2.0);
    rig.assert_timed(t, cfg.landing_s, "landing");
    let t = rig.run_until(StateId::Stand, 5.0);
    rig.assert_timed(
        t,
        cfg.fold_s + cfg.fold_hold_s + cfg.stand_up_s,
        "recovery stand",
    );
    assert_eq!(rig.out.status.wire_state, WireState::Done);
    assert_eq!(rig.out.status.faults, 0);
    let states: Vec<StateId> = rig.history.iter().map(|h| h.1).collect();
    assert_eq!(
        states,
        [
            StateId::Passive,
            StateId::StandUp,
            StateId::Stand,
            StateId::Crouch,
            StateId::Jump,
            StateId::Landing,
            StateId::StandUp,
            StateId::Stand
        ]
    );
}

/// The stand-up's fold: from the measured angles to the fold posture (clamped to the robot's
/// limits) over `fold_s`, held with a quarter of the stand kp, then the rise from the fold
/// posture to the stand over `stand_up_s`, with no step at either seam.
#[test]
fn stand_up_folds_holds_softly_then_rises_from_the_fold() {
    // A knee beyond the limit (2.8 rad) is clamped to it.
    let cfg = ControllerConfig {
        fold_q_rad: [0.05, -1.1, 3.5],
        ..Default::default()
    };
    let mut rig = Rig::new(cfg.clone(), Some(DatPlayback::stock(mc_flip())));
    rig.run_until(StateId::StandUp, 2.0);
    let t0 = rig.input.t_s;
    let fold: [f64; 3] = [0.05, -1.1, rig.robot.joints.q_max_rad[2]];
    let mut last = rig.out.command.q_des_rad;
    let (mut saw_hold, mut saw_rise) = (false, false);
    while rig.state() == StateId::StandUp {
        rig.tick();
        let t = rig.input.t_s - t0;
        let c = &rig.out.command;
        // A cosine ramp moves a joint at most pi/2 (range / duration) a second.
        for (i, (q, q_last)) in c.q_des_rad.iter().zip(&last).enumerate() {
            assert!((q - q_last).abs() < 0.05, "a step at {t:.3} s, joint {i}");
        }
        last = c.q_des_rad;
        if rig.state() != StateId::StandUp {
            break;
        }
        if t > cfg.fold_s + 0.01 && t < cfg.fold_s + cfg.fold_hold_s - 0.01 {
            saw_hold = true;
            for i in 0..12 {
                assert!(
                    (c.q_des_rad[i] - fold[i % 3]).abs() < 1e-9,
                    "hold joint {i}"
                );
                assert_eq!(c.kp_joint_n_m_rad[i], 0.25 * cfg.stand_gains.kp[i % 3]);
            }
            assert_eq!(c.tau_ff_n_m, [0.0; 12], "no weight on folded legs");
        }
        if t > cfg.fold_s + cfg.fold_hold_s + 0.01 {
            saw_rise = true;
            assert_eq!(c.kp_joint_n_m_rad[1], cfg.stand_gains.kp[1]);
        }
    }
    assert!(saw_hold && saw_rise);
    assert_eq!(rig.state(), StateId::Stand);
    rig.assert_timed(
        rig.input.t_s - t0,
        cfg.fold_s + cfg.fold_hold_s + cfg.stand_up_s,
        "stand up",
    );
}

/// `fold_s: 0` rises straight from the measured angles; `recovery_stand_after_landing: false`
/// goes from the landing straight to the stand, which says done.
#[test]
fn without_the_fold_the_stand_up_rises_from_where_the_legs_are_and_a_landing_goes_to_stand() {
    let cfg = ControllerConfig {
        fold_s: 0.0,
        recovery_stand_after_landing: false,
        ..Default::default()
    };
    let mut rig = Rig::new(cfg.clone(), Some(DatPlayback::stock(mc_flip())));
    rig.run_until(StateId::StandUp, 2.0);
    let t = rig.run_until(StateId::Stand, 5.0);
    rig.assert_timed(t, cfg.stand_up_s, "stand up without a fold");
    rig.run_for(cfg.stand_ramp_s + 0.2);
    rig.request(1, RequestMotion::BackFlip);
    rig.run_until(StateId::Landing, 5.0);
    let t = rig.run_until(StateId::Stand, 2.0);
    rig.assert_timed(t, cfg.landing_s, "landing");
    assert_eq!(rig.out.status.wire_state, WireState::Done);
    let states: Vec<StateId> = rig.history.iter().map(|h| h.1).collect();
    assert_eq!(
        &states[states.len() - 2..],
        [StateId::Landing, StateId::Stand]
    );
}

/// A request while the recovery stand folds and rises is refused as not ready, naming the state.
#[test]
fn a_request_during_the_recovery_stand_is_refused() {
    let mut rig = Rig::flip();
    rig.run_until(StateId::Stand, 5.0);
    rig.run_for(0.6);
    rig.request(1, RequestMotion::BackFlip);
    rig.run_until(StateId::Landing, 5.0);
    rig.run_until(StateId::StandUp, 2.0);
    rig.run_for(0.5);
    let out = *rig.request(2, RequestMotion::BackFlip);
    let reply = out.reply.expect("a reply");
    assert!(!reply.accepted);
    assert_eq!(reply.code, FaultCode::Busy);
    assert!(
        matches!(
            reply.detail,
            Detail::NotReady {
                state: StateId::StandUp
            }
        ),
        "{}",
        reply.detail
    );
    assert_eq!(out.status.state, StateId::StandUp);
}

#[test]
fn touchdown_detection_switches_to_landing_early() {
    let mut rig = Rig::flip();
    rig.run_until(StateId::Stand, 5.0);
    rig.request(1, RequestMotion::Loaded);
    rig.run_until(StateId::Jump, 3.0);
    // Float through the planned flight, then put the feet on the ground 0.55 s into the jump.
    let t0 = rig.input.t_s;
    while rig.state() == StateId::Jump {
        let t = rig.input.t_s - t0;
        rig.float_in_flight = t <= 0.55;
        rig.tick();
    }
    let t = rig.input.t_s - t0;
    assert!(t > 0.55 && t < 0.6 - 0.01, "landing at {t}");
    assert!(matches!(
        rig.out.status.detail,
        Detail::Landing {
            by_contact: true,
            ..
        }
    ));
}

#[test]
fn landing_filter_matches_the_first_order_step_response() {
    let tau = 0.05;
    let y0 = [0.3; 12];
    let x = [1.0; 12];
    let mut f = LowPass::new(y0, tau, 0.0);
    // Uneven ticks: the exact discretisation does not care.
    let mut t = 0.0;
    for k in 0..300 {
        t += if k % 3 == 0 { 0.001 } else { 0.0025 };
        f.update(&x, t);
        let expect = 1.0 + (0.3 - 1.0) * (-t / tau).exp();
        assert!(
            (f.y[0] - expect).abs() < 1e-12,
            "t {t}: {} vs {expect}",
            f.y[0]
        );
        let mut r = [0.0; 12];
        f.rate(&x, &mut r);
        // The derivative of the analytic response.
        let dexpect = (1.0 - 0.3) / tau * (-t / tau).exp();
        assert!((r[5] - dexpect).abs() < 1e-9);
    }
}

#[test]
fn landing_state_command_follows_the_analytic_response() {
    // A `.dat` plan lands by the filter alone (the balance controller needs the plan's body).
    let mut rig = Rig::flip();
    rig.run_until(StateId::Stand, 5.0);
    rig.request(1, RequestMotion::BackFlip);
    rig.run_until(StateId::Landing, 3.0);
    let cfg = ControllerConfig::default();
    let t0 = rig.input.t_s;
    let y0 = rig.input.leg.q_rad;
    rig.track = false;
    let target = DatPlayback::stock(mc_flip()).landing_q_rad();
    while rig.state() == StateId::Landing {
        let t = rig.input.t_s - t0;
        for i in 0..12 {
            let expect = target[i] + (y0[i] - target[i]) * (-t / cfg.landing_filter_tau_s).exp();
            assert!(
                (rig.out.command.q_des_rad[i] - expect).abs() < 1e-9,
                "joint {i} t {t}"
            );
        }
        rig.tick();
    }
}

#[test]
fn nan_input_is_a_zero_torque_fault_that_times_out_to_passive() {
    let mut rig = Rig::flip();
    rig.run_until(StateId::Stand, 5.0);
    rig.input.leg.qd_rad_s[4] = f64::NAN;
    rig.track = false;
    rig.tick();
    assert_eq!(rig.state(), StateId::Fault);
    assert_eq!(rig.out.status.wire_state, WireState::Fault);
    assert_eq!(rig.out.status.fault_code, FaultCode::Internal);
    assert_eq!(
        rig.out.status.detail,
        Detail::NonFiniteInput {
            field: "leg_control_data.qd",
            index: 4
        }
    );
    assert_eq!(rig.out.command.kd_joint_n_m_s_rad, [0.0; 12]);
    assert_zero_torque(&rig.out);
    assert!(rig.out.command.first_non_finite().is_none());
    rig.input.leg.qd_rad_s[4] = 0.0;
    let t = rig.run_until(StateId::Passive, 5.0);
    let cfg = ControllerConfig::default();
    rig.assert_timed(t, cfg.fault_hold_s, "fault");
    // Inputs good again: it stands up once more.
    rig.track = true;
    rig.run_until(StateId::Stand, 5.0);
    assert_eq!(rig.out.status.faults, 1);
}

#[test]
fn bad_quaternion_and_nan_time_are_faults_too() {
    let mut rig = Rig::flip();
    rig.run_until(StateId::StandUp, 3.0);
    rig.attitude = None;
    rig.tick();
    rig.input.est.quat_wxyz = [0.5, 0.0, 0.0, 0.0];
    // tick() rewrites the quaternion: call the controller directly.
    let mut inp = rig.input;
    inp.t_s += rig.dt_s;
    rig.ctrl.tick(&inp, &mut rig.out);
    assert!(matches!(
        rig.out.status.detail,
        Detail::BadQuaternion { .. }
    ));
    assert_zero_torque(&rig.out);
    let mut inp2 = inp;
    inp2.t_s = f64::NAN;
    inp2.est.quat_wxyz = [1.0, 0.0, 0.0, 0.0];
    rig.ctrl.tick(&inp2, &mut rig.out);
    assert_eq!(rig.out.status.state, StateId::Fault);
    assert!(rig.out.command.first_non_finite().is_none());
}

#[test]
fn stale_leg_data_in_stand_is_a_damping_fault() {
    let mut rig = Rig::flip();
    rig.run_until(StateId::Stand, 5.0);
    let cfg = ControllerConfig::default();
    rig.input.leg_age_s = cfg.leg_stale_s * 0.9;
    rig.tick();
    assert_eq!(rig.state(), StateId::Stand);
    rig.input.leg_age_s = cfg.leg_stale_s * 1.1;
    rig.tick();
    assert_eq!(rig.state(), StateId::Fault);
    assert_eq!(rig.out.status.fault_code, FaultCode::StaleInput);
    let c = &rig.out.command;
    assert_eq!(c.kp_joint_n_m_rad, [0.0; 12]);
    assert_eq!(c.tau_ff_n_m, [0.0; 12]);
    assert!(c.kd_joint_n_m_s_rad.iter().all(|&k| k == cfg.fault_kd[0]));
    // In passive, no data is no fault: it waits.
    let mut rig = Rig::flip();
    rig.input.leg_age_s = f64::INFINITY;
    rig.run_for(2.0);
    assert_eq!(rig.state(), StateId::Passive);
    assert!(matches!(
        rig.out.status.detail,
        Detail::PassiveWaiting { .. }
    ));
    rig.input.est_age_s = f64::INFINITY;
    rig.input.leg_age_s = 0.0;
    rig.run_for(1.0);
    assert_eq!(rig.state(), StateId::Passive);
}

#[test]
fn stale_estimate_during_the_jump_is_a_fault() {
    let mut rig = Rig::flip();
    rig.run_until(StateId::Stand, 5.0);
    rig.request(1, RequestMotion::BackFlip);
    rig.run_until(StateId::Jump, 3.0);
    rig.run_for(0.1);
    rig.input.est_age_s = 1.0;
    rig.tick();
    assert_eq!(rig.state(), StateId::Fault);
    assert_eq!(rig.out.status.fault_code, FaultCode::StaleInput);
}

#[test]
fn attitude_follows_the_planned_flip_but_trips_off_it() {
    // The rig feeds the planned attitude during the jump: a full back flip and no fault.
    let mut rig = Rig::flip();
    rig.run_until(StateId::Stand, 5.0);
    rig.request(1, RequestMotion::BackFlip);
    rig.run_until(StateId::Jump, 3.0);
    rig.run_for(0.55);
    assert_eq!(rig.state(), StateId::Jump);
    // The plan is past -pi/2 here; an upright robot is far off the plan.
    rig.attitude = Some(Rotation3::identity());
    rig.tick();
    assert_eq!(rig.state(), StateId::Fault);
    assert_eq!(rig.out.status.fault_code, FaultCode::Limit);
    match rig.out.status.detail {
        Detail::Attitude {
            error_rad,
            limit_rad,
            ..
        } => assert!(error_rad > limit_rad && error_rad > 2.0, "{error_rad}"),
        d => panic!("{d:?}"),
    }
    // Standing tilted beyond the limit is a fault; within it is not.
    let mut rig = Rig::flip();
    rig.run_until(StateId::Stand, 5.0);
    let lim = ControllerConfig::default().tilt_limit_rad;
    rig.attitude = Some(Rotation3::from_axis_angle(&Vector3::x_axis(), 0.9 * lim));
    rig.run_for(0.1);
    assert_eq!(rig.state(), StateId::Stand);
    // Heading does not matter.
    rig.attitude = Some(Rotation3::from_axis_angle(&Vector3::z_axis(), 2.5));
    rig.run_for(0.1);
    assert_eq!(rig.state(), StateId::Stand);
    rig.attitude = Some(Rotation3::from_axis_angle(&Vector3::y_axis(), -1.1 * lim));
    rig.tick();
    assert_eq!(rig.state(), StateId::Fault);
    assert!(rig.out.command.kd_joint_n_m_s_rad[0] > 0.0, "damping mode");
}

#[test]
fn joint_far_outside_its_limits_is_a_fault() {
    let mut rig = Rig::flip();
    rig.run_until(StateId::Stand, 5.0);
    rig.track = false;
    let cfg = ControllerConfig::default();
    let hi = rig.robot.joints.q_max_rad[2];
    rig.input.leg.q_rad[5] = hi + 0.5 * cfg.joint_limit_margin_rad;
    rig.tick();
    assert_eq!(rig.state(), StateId::Stand);
    rig.input.leg.q_rad[5] = hi + 1.5 * cfg.joint_limit_margin_rad;
    rig.tick();
    assert_eq!(rig.state(), StateId::Fault);
    assert!(matches!(
        rig.out.status.detail,
        Detail::JointLimit { index: 5, .. }
    ));
}

#[test]
fn repeated_faults_leave_the_robot_passive() {
    let mut rig = Rig::flip();
    let cfg = ControllerConfig::default();
    for n in 1..=cfg.max_faults {
        rig.run_until(StateId::StandUp, 10.0);
        rig.input.leg.q_rad[0] = f64::NAN;
        rig.track = false;
        rig.tick();
        assert_eq!(rig.out.status.faults, n);
        rig.input.leg.q_rad[0] = 0.0;
        rig.track = true;
        rig.run_until(StateId::Passive, 5.0);
    }
    rig.run_for(3.0);
    assert_eq!(rig.state(), StateId::Passive);
    assert!(matches!(
        rig.out.status.detail,
        Detail::TooManyFaults { .. }
    ));
}

#[test]
fn requests_are_validated_and_acted_on_once() {
    let mut rig = Rig::flip();
    rig.run_until(StateId::StandUp, 3.0);
    let r = rig.request(1, RequestMotion::BackFlip).reply.unwrap();
    assert!(!r.accepted);
    assert_eq!(r.code, FaultCode::Busy);
    rig.run_until(StateId::Stand, 5.0);
    // The same number again is ignored (acted on once), even now that it could be accepted.
    assert!(rig.request(1, RequestMotion::BackFlip).reply.is_none());
    let r = rig.request(2, RequestMotion::Unknown(9)).reply.unwrap();
    assert_eq!((r.accepted, r.code), (false, FaultCode::BadRequest));
    assert_eq!(r.detail, Detail::UnknownMotion { code: 9 });
    let mut req = JumpRequest::new(3, RequestMotion::BackFlip);
    req.target_pitch_rad = f64::NAN;
    let r = rig.tick_with(Some(req)).reply.unwrap();
    assert_eq!(r.code, FaultCode::BadRequest);
    assert_eq!(
        r.detail,
        Detail::NonFiniteTarget {
            field: "target_pitch_rad"
        }
    );
    let mut req = JumpRequest::new(4, RequestMotion::BackFlip);
    req.obstacles_valid = false;
    assert_eq!(
        rig.tick_with(Some(req)).reply.unwrap().code,
        FaultCode::BadRequest
    );
    let r = rig.request(5, RequestMotion::FrontJump).reply.unwrap();
    assert_eq!(r.code, FaultCode::NoTrajectory);
    assert_eq!(rig.state(), StateId::Stand);
    let r = rig.request(6, RequestMotion::Cancel).reply.unwrap();
    assert!(!r.accepted);
    assert_eq!(rig.state(), StateId::Stand);
    // Accept, then cancel in the crouch: back to stand.
    assert!(
        rig.request(7, RequestMotion::BackFlip)
            .reply
            .unwrap()
            .accepted
    );
    rig.run_for(0.3);
    assert_eq!(rig.state(), StateId::Crouch);
    let busy = rig.request(8, RequestMotion::BackFlip).reply.unwrap();
    assert_eq!(busy.code, FaultCode::Busy);
    let r = rig.request(9, RequestMotion::Cancel).reply.unwrap();
    assert!(r.accepted);
    assert_eq!(rig.state(), StateId::Stand);
    // No trajectory loaded at all.
    let mut rig = Rig::new(ControllerConfig::default(), None::<DatPlayback>);
    rig.run_until(StateId::Stand, 5.0);
    let r = rig.request(1, RequestMotion::Loaded).reply.unwrap();
    assert_eq!(
        (r.code, r.detail),
        (FaultCode::NoTrajectory, Detail::NoTrajectoryLoaded)
    );
    assert!(!format!("{}", r.detail).is_empty());
}

/// Upstream's modes through the wire layer into the one request handler: passive holds until a
/// stand, stand stands up (and cancels a crouch), 9 starts the loaded back flip, 11 is refused
/// with the loaded motion named, a mode we do not have and a malformed request are refused with
/// the reason, and every request number is acted on once.
#[test]
fn upstream_control_modes_map_to_our_states() {
    use cheetah_jump::controller::wire::{control_mode_request, control_request_from_lcm};
    let mode = |n: i64, m: f64| control_request_from_lcm(&control_mode_request(n, m));
    let mut rig = Rig::flip();
    rig.run_until(StateId::Stand, 5.0);
    // 0: passive, and it stays passive although the inputs are good and the body upright.
    let r = rig.tick_with(Some(mode(1, 0.0))).reply.unwrap();
    assert!(r.accepted, "{}", r.detail);
    assert_eq!(rig.state(), StateId::Passive);
    assert_zero_torque(&rig.out);
    rig.run_for(2.0);
    assert_eq!(rig.state(), StateId::Passive);
    assert_eq!(rig.out.status.detail, Detail::PassiveHeld);
    // 3 (balance stand): stands up after the settle time, as passive does by itself.
    assert!(rig.tick_with(Some(mode(2, 3.0))).reply.unwrap().accepted);
    rig.run_until(StateId::Stand, 5.0);
    // 1 (stand up) while standing: accepted, nothing changes.
    let r = rig.tick_with(Some(mode(3, 1.0))).reply.unwrap();
    assert_eq!(
        (r.accepted, r.detail),
        (
            true,
            Detail::AlreadyStanding {
                state: StateId::Stand
            }
        )
    );
    // 4 (locomotion): refused, named.
    let r = rig.tick_with(Some(mode(4, 4.0))).reply.unwrap();
    assert_eq!((r.accepted, r.code), (false, FaultCode::BadRequest));
    let text = r.detail.to_string();
    assert!(text.contains("control_mode 4 (locomotion)"), "{text}");
    // Not a whole number, and another parameter: refused with the field.
    let r = rig.tick_with(Some(mode(5, 9.5))).reply.unwrap();
    assert_eq!(r.code, FaultCode::BadRequest);
    assert!(r.detail.to_string().contains("interface_request.value"));
    let mut other = control_mode_request(6, 9.0);
    other.name[0] = b'x' as i8;
    let r = rig
        .tick_with(Some(control_request_from_lcm(&other)))
        .reply
        .unwrap();
    assert!(r.detail.to_string().contains("interface_request.name"));
    // 11: the loaded trajectory is a back flip.
    let r = rig.tick_with(Some(mode(7, 11.0))).reply.unwrap();
    assert_eq!(r.code, FaultCode::NoTrajectory);
    // 9: the back flip; 6 (recovery stand) in the crouch goes back to stand.
    let r = rig.tick_with(Some(mode(8, 9.0))).reply.unwrap();
    assert!(r.accepted, "{}", r.detail);
    assert_eq!(rig.state(), StateId::Crouch);
    assert!(rig.tick_with(Some(mode(9, 6.0))).reply.unwrap().accepted);
    assert_eq!(rig.state(), StateId::Stand);
    // Acted on once: number 9 again is ignored.
    assert!(rig.tick_with(Some(mode(9, 9.0))).reply.is_none());
    assert_eq!(rig.state(), StateId::Stand);
    // 9 again under a new number: the flip plays, and a stand request in the jump is refused.
    assert!(rig.tick_with(Some(mode(10, 9.0))).reply.unwrap().accepted);
    rig.run_until(StateId::Jump, 3.0);
    let r = rig.tick_with(Some(mode(11, 1.0))).reply.unwrap();
    assert_eq!((r.accepted, r.code), (false, FaultCode::Busy));
    assert_eq!(rig.state(), StateId::Jump);
}

/// A plan with a constant, excessive feed-forward torque.
struct Heavy;
impl Playable for Heavy {
    fn duration_s(&self) -> f64 {
        0.2
    }
    fn sample(&self, _t_s: f64, out: &mut PlaybackSample) {
        out.joints = JointTargets {
            q_rad: std::array::from_fn(|i| [0.0, -0.8, 1.6][i % 3]),
            qd_rad_s: [0.0; 12],
            tau_n_m: std::array::from_fn(|i| if i % 2 == 0 { 100.0 } else { -100.0 }),
        };
        out.rot_world_body = Rotation3::identity();
        out.contact = [true; 4];
    }
    fn motion(&self) -> Option<RequestMotion> {
        None
    }
    fn landing_q_rad(&self) -> [f64; 12] {
        std::array::from_fn(|i| [0.0, -0.8, 1.6][i % 3])
    }
}

#[test]
fn feed_forward_is_clamped_to_the_robot_torque_limit() {
    let robot = robot();
    let mut ctrl =
        Controller::new(&robot, ControllerConfig::default(), Some(Box::new(Heavy))).unwrap();
    let mut out = TickOutput::default();
    let mut inp = TickInput::default();
    inp.leg.q_rad = std::array::from_fn(|i| [0.0, -0.8, 1.6][i % 3]);
    let dt = ControllerConfig::default().dt_s;
    let mut n = 1;
    let mut saw_jump = false;
    for k in 0..3000 {
        inp.t_s = k as f64 * dt;
        inp.est.pos_world_m[2] = 0.3;
        inp.request = (ctrl.state() == StateId::Stand).then(|| {
            n += 1;
            JumpRequest::new(n, RequestMotion::Loaded)
        });
        ctrl.tick(&inp, &mut out);
        if out.status.state == StateId::Jump {
            saw_jump = true;
            for i in 0..12 {
                let lim = robot.joints.tau_max_n_m[i % 3];
                assert_eq!(out.command.tau_ff_n_m[i].abs(), lim);
            }
        }
    }
    assert!(saw_jump);
    assert!(out.status.torque_clamps > 0);
}

#[test]
fn a_trajectory_outside_the_joint_limits_is_refused() {
    struct Bad;
    impl Playable for Bad {
        fn duration_s(&self) -> f64 {
            0.1
        }
        fn sample(&self, t_s: f64, out: &mut PlaybackSample) {
            out.joints.q_rad = std::array::from_fn(|i| [0.0, -0.8, 1.6][i % 3]);
            out.joints.q_rad[2] = if t_s > 0.05 { 3.5 } else { 1.0 };
        }
        fn motion(&self) -> Option<RequestMotion> {
            None
        }
        fn landing_q_rad(&self) -> [f64; 12] {
            [
                0.0, -0.8, 1.6, 0.0, -0.8, 1.6, 0.0, -0.8, 1.6, 0.0, -0.8, 1.6,
            ]
        }
    }
    let e = Controller::new(&robot(), ControllerConfig::default(), Some(Box::new(Bad)))
        .err()
        .expect("refused");
    assert!(e.to_string().contains("joint 2"), "{e}");
    let cfg = ControllerConfig {
        landing_filter_tau_s: f64::NAN,
        ..Default::default()
    };
    let e = Controller::new(&robot(), cfg, None).err().expect("refused");
    assert!(e.to_string().contains("landing_filter_tau_s"), "{e}");
}

fn any_age() -> impl Strategy<Value = f64> {
    prop_oneof![
        30 => Just(0.0),
        1 => 0.0..0.1f64,
        1 => Just(f64::NAN),
    ]
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -5.0..5.0f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => -1e30..1e30f64,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    /// Whatever arrives, every command is finite, inside the robot's limits, and zero torque when
    /// the inputs were not finite.
    #[test]
    fn commands_are_never_nan(
        seq in prop::collection::vec(
            (prop::collection::vec(any_f64(), 12), 0usize..12, any_f64(), 0u8..40, any_f64(), any_age()),
            200..2000),
    ) {
        let robot = robot();
        let mut ctrl = Controller::new(
            &robot,
            ControllerConfig { passive_settle_s: 0.0, stand_up_s: 0.05, crouch_s: 0.05, ..Default::default() },
            Some(Box::new(DatPlayback::stock(mc_flip()))),
        ).unwrap();
        let mut out = TickOutput::default();
        let mut inp = TickInput::default();
        let mut t = 0.0;
        for (k, (q, bad_i, bad_v, req, target, age)) in seq.iter().enumerate() {
            t += 0.002;
            inp.t_s = t;
            for (i, (qi, qr)) in inp.leg.q_rad.iter_mut().zip(q).enumerate() {
                // Near the stand posture, so that the machine gets past passive and jumps.
                let stand = robot.stand_q_rad[i % 3];
                *qi = stand + if qr.is_finite() { 0.02 * qr.clamp(-5.0, 5.0) } else { 0.0 };
            }
            // Now and then one bad number somewhere.
            if k % 97 == 50 {
                match bad_i % 4 {
                    0 => inp.leg.q_rad[*bad_i] = *bad_v,
                    1 => inp.leg.qd_rad_s[*bad_i] = *bad_v,
                    2 => inp.est.pos_world_m[bad_i % 3] = *bad_v,
                    _ => inp.est.quat_wxyz[bad_i % 4] = *bad_v,
                }
            } else {
                inp.leg.qd_rad_s = [0.0; 12];
                inp.est.pos_world_m = [0.0, 0.0, 0.3];
                inp.est.quat_wxyz = [1.0, 0.0, 0.0, 0.0];
            }
            inp.leg_age_s = *age;
            inp.est_age_s = *age;
            inp.request = (*req < 6 && k % 50 == 0).then(|| {
                let mut r = JumpRequest::new(k as i64, RequestMotion::from_code(*req as i8 - 1));
                r.target_dx_m = *target;
                r
            });
            let finite_in = inp.leg.q_rad.iter().chain(&inp.leg.qd_rad_s)
                .chain(&inp.est.pos_world_m).chain(&inp.est.quat_wxyz).all(|v| v.is_finite());
            ctrl.tick(&inp, &mut out);
            let c = &out.command;
            prop_assert!(c.first_non_finite().is_none(), "{:?}", c.first_non_finite());
            for i in 0..12 {
                prop_assert!(c.tau_ff_n_m[i].abs() <= robot.joints.tau_max_n_m[i % 3]);
                prop_assert!(c.q_des_rad[i] >= robot.joints.q_min_rad[i % 3]);
                prop_assert!(c.q_des_rad[i] <= robot.joints.q_max_rad[i % 3]);
                prop_assert!(c.kp_joint_n_m_rad[i] >= 0.0 && c.kd_joint_n_m_s_rad[i] >= 0.0);
            }
            if !finite_in {
                prop_assert_eq!(out.status.state, StateId::Fault);
                prop_assert!(c.tau_ff_n_m.iter().chain(&c.kp_joint_n_m_rad).chain(&c.kd_joint_n_m_s_rad).all(|v| *v == 0.0));
            }
        }
    }
}

#[test]
fn stands_up_from_a_collapsed_pose_beyond_the_joint_limits() {
    let mut rig = Rig::flip();
    // Knees folded past the description's 2.8 rad limit (and past the margin), as in the
    // simulator after half a second of zero torque.
    for leg in 0..4 {
        rig.input.leg.q_rad[leg * 3 + 2] = 3.43;
    }
    rig.run_until(StateId::StandUp, 2.0);
    assert!(
        (rig.out.command.q_des_rad[2] - 3.43).abs() < 1e-3,
        "no step at the start"
    );
    rig.run_until(StateId::Stand, 5.0);
    assert_eq!(rig.out.status.faults, 0);
    // Once standing, the limits hold again.
    rig.track = false;
    rig.input.leg.q_rad[2] = 3.43;
    rig.tick();
    assert_eq!(rig.state(), StateId::Fault);
}
