//! The one judge of "landed" on synthetic runs whose answers are known: a hop that lands exactly on
//! its target, one that lands long, one whose feet unload for a moment before the flight, one that
//! does not turn although a flip was asked for, the same flip facing another way, one that never
//! jumps, one that is still moving at the end and one with a fault; and the wire margin of a proof.
use cheetah_jump::judge::{judge, RunFacts, TruthSample, LIMITS, WIRE_MARGIN};
use cheetah_jump::planner::model::Phase;
use cheetah_jump::planner::task::{MotionKind, Task};
use cheetah_jump::trajectory::{
    Frame, PhaseTimes, Trajectory, TRAJECTORY_FORMAT, TRAJECTORY_VERSION,
};
use nalgebra::{Rotation3, Vector3};

const DT: f64 = 0.002;
const G: f64 = 9.81;

/// A plan of `motion` that starts at the origin, 0.28 m high, and lands `dx` ahead after turning by
/// `rotation_rad` about y. Only the fields the judge reads matter.
fn plan(motion: MotionKind, dx: f64, rotation_rad: f64) -> Trajectory {
    let mut task = Task::new(motion);
    if !motion.is_flip() {
        task.dx_m = Some(dx);
    }
    let frame = Frame {
        t_s: 0.0,
        phase: Phase::FourFeet,
        com_pos_world_m: [0.0, 0.0, 0.28],
        com_vel_world_m_s: [0.0; 3],
        quat_wxyz: [1.0, 0.0, 0.0, 0.0],
        rotation_rad: 0.0,
        omega_body_rad_s: [0.0; 3],
        q_rad: [0.0; 12],
        qd_rad_s: [0.0; 12],
        tau_n_m: [0.0; 12],
        grf_world_n: [[0.0; 3]; 4],
        contact: [true; 4],
    };
    Trajectory {
        format: TRAJECTORY_FORMAT.into(),
        version: TRAJECTORY_VERSION,
        robot: "mini-cheetah".into(),
        task: task.resolve(0.4).unwrap(),
        dt_s: DT,
        rotation_axis_world: [0.0, 1.0, 0.0],
        phase_times: PhaseTimes {
            four_feet_end_s: 0.1,
            takeoff_s: 0.2,
            touchdown_s: 0.5,
            end_s: 0.8,
        },
        design: vec![],
        design_names: vec![],
        energy_j: 1.0,
        landing_com_world_m: [dx, 0.0, 0.28],
        landing_rotation_rad: rotation_rad,
        aim: None,
        held_feet_inertia_kg_m2: None,
        frames: vec![frame],
    }
}

/// 0.2 s standing, a 0.3 s ballistic flight that covers `dx` while turning by `turn_rad` about y,
/// then standing at x = dx with the final speed `end_speed` (m/s, along x) in the last sample.
fn run(dx: f64, turn_rad: f64, end_speed: f64) -> Vec<TruthSample> {
    let mut s = Vec::new();
    let flight = 0.3;
    let vz0 = 0.5 * G * flight;
    let sample =
        |t: f64, p: Vector3<f64>, v: Vector3<f64>, angle: f64, w: f64, load: f64| TruthSample {
            t_s: t,
            pos_world_m: p,
            vel_world_m_s: v,
            rot_world_body: Rotation3::from_axis_angle(&Vector3::y_axis(), angle),
            omega_world_rad_s: Vector3::new(0.0, w, 0.0),
            foot_load_n: load,
        };
    let n_stand = 100;
    let n_flight = (flight / DT).round() as usize;
    for k in 0..n_stand {
        s.push(sample(
            k as f64 * DT,
            Vector3::new(0.0, 0.0, 0.28),
            Vector3::zeros(),
            0.0,
            0.0,
            87.0,
        ));
    }
    for k in 1..n_flight {
        let t = k as f64 * DT;
        let p = Vector3::new(dx * t / flight, 0.0, 0.28 + vz0 * t - 0.5 * G * t * t);
        let v = Vector3::new(dx / flight, 0.0, vz0 - G * t);
        s.push(sample(
            (n_stand + k) as f64 * DT,
            p,
            v,
            turn_rad * t / flight,
            turn_rad / flight,
            0.0,
        ));
    }
    for k in 0..150 {
        let t = (n_stand + n_flight + k) as f64 * DT;
        let v = if k == 149 { end_speed } else { 0.0 };
        s.push(sample(
            t,
            Vector3::new(dx, 0.0, 0.28),
            Vector3::new(v, 0.0, 0.0),
            turn_rad,
            0.0,
            87.0,
        ));
    }
    s
}

fn facts() -> RunFacts {
    RunFacts {
        jump_start: Some(50),
        final_state: "stand".into(),
        ..RunFacts::default()
    }
}

#[test]
fn a_hop_onto_its_target_lands() {
    let v = judge(
        &plan(MotionKind::FrontJump, 0.3, 0.0),
        &run(0.3, 0.0, 0.0),
        &facts(),
    );
    assert!(v.landed, "{:?}", v.problems);
    assert!(v.touchdown_error_m.unwrap() < 0.002, "{v:?}");
    assert!((v.flight_s.unwrap() - 0.298).abs() < 1e-9, "{v:?}");
}

#[test]
fn a_hop_past_the_limit_does_not_land_and_says_why() {
    let long = 0.3 + LIMITS.position_m + 0.01;
    let v = judge(
        &plan(MotionKind::FrontJump, 0.3, 0.0),
        &run(long, 0.0, 0.0),
        &facts(),
    );
    assert!(!v.landed);
    assert!(
        v.problems[0].contains("from the target"),
        "{:?}",
        v.problems
    );
    // Inside the limit it lands.
    let near = 0.3 + LIMITS.position_m - 0.01;
    assert!(
        judge(
            &plan(MotionKind::FrontJump, 0.3, 0.0),
            &run(near, 0.0, 0.0),
            &facts()
        )
        .landed
    );
}

#[test]
fn a_few_unloaded_milliseconds_in_the_push_are_not_the_flight() {
    use cheetah_jump::judge::MIN_FLIGHT_S;
    let p = plan(MotionKind::FrontJump, 0.3, 0.0);
    // The feet unload for a moment early in the push (sample 60, 20 ms after the jump's start):
    // the flight is still the 0.3 s one, and the touchdown its end.
    let hop = |ticks: usize| {
        let mut r = run(0.3, 0.0, 0.0);
        for s in &mut r[60..60 + ticks] {
            s.foot_load_n = 0.0;
        }
        judge(&p, &r, &facts())
    };
    let brief = ((MIN_FLIGHT_S / DT).round() as usize) - 1;
    let v = hop(brief);
    assert!(v.landed, "{:?}", v.problems);
    assert!((v.flight_s.unwrap() - 0.298).abs() < 1e-9, "{v:?}");
    // Unloaded for as long as the shortest flight, it is the flight: the robot came down where
    // it started, 0.3 m short.
    let v = hop(brief + 2);
    assert!(!v.landed);
    assert!((v.touchdown_error_m.unwrap() - 0.3).abs() < 1e-9, "{v:?}");
}

#[test]
fn a_run_is_judged_in_its_start_heading_frame() {
    // The same back flip run with the robot facing 1.2 rad left, and facing backwards: the
    // controller plays the plan turned to the heading at the start, so the verdict is the same.
    let two_pi = std::f64::consts::TAU;
    let flip = plan(MotionKind::BackFlip, -0.2, -two_pi);
    let straight = judge(&flip, &run(-0.2, -two_pi, 0.0), &facts());
    assert!(straight.landed, "{:?}", straight.problems);
    for yaw in [1.2, std::f64::consts::PI] {
        let turn = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
        let p0 = run(-0.2, -two_pi, 0.0)[50].pos_world_m;
        let turned: Vec<TruthSample> = run(-0.2, -two_pi, 0.0)
            .into_iter()
            .map(|s| TruthSample {
                pos_world_m: p0 + turn * (s.pos_world_m - p0),
                vel_world_m_s: turn * s.vel_world_m_s,
                rot_world_body: turn * s.rot_world_body,
                omega_world_rad_s: turn * s.omega_world_rad_s,
                ..s
            })
            .collect();
        let v = judge(&flip, &turned, &facts());
        assert!(v.landed, "yaw {yaw}: {:?}", v.problems);
        let close = |a: Option<f64>, b: Option<f64>| (a.unwrap() - b.unwrap()).abs() < 1e-9;
        assert!(
            close(v.touchdown_error_m, straight.touchdown_error_m)
                && close(v.rotation_error_rad, straight.rotation_error_rad)
                && close(v.touchdown_rotation_rad, straight.touchdown_rotation_rad),
            "yaw {yaw}: {v:?} against {straight:?}"
        );
    }
}

#[test]
fn a_flip_that_does_not_turn_is_not_a_flip() {
    let two_pi = std::f64::consts::TAU;
    // The attitude after a full turn is the start's: only the unwrapped turn tells them apart.
    let flip = plan(MotionKind::BackFlip, -0.2, -two_pi);
    let v = judge(&flip, &run(-0.2, 0.0, 0.0), &facts());
    assert!(!v.landed);
    assert!(v.rotation_error_rad.unwrap() > 6.0, "{v:?}");
    let v = judge(&flip, &run(-0.2, -two_pi, 0.0), &facts());
    // The trapezoid over 2 ms samples misses part of the last sample's turn (the synthetic rate
    // steps to zero at touchdown): 2 pi / 150 / 2.
    assert!(v.landed && v.rotation_error_rad.unwrap() < 0.025, "{v:?}");
}

#[test]
fn no_jump_a_fault_or_motion_at_the_end_is_not_landed() {
    let p = plan(MotionKind::FrontJump, 0.3, 0.0);
    let never = RunFacts {
        jump_start: None,
        ..facts()
    };
    assert!(judge(&p, &run(0.3, 0.0, 0.0), &never).problems[0].contains("never started"));
    let moving = judge(&p, &run(0.3, 0.0, 2.0 * LIMITS.speed_at_rest_m_s), &facts());
    assert!(!moving.landed && moving.problems.iter().any(|m| m.contains("not at rest")));
    let faulted = RunFacts {
        faults: 1,
        first_fault: Some("joint 2 at 3.0 rad".into()),
        final_state: "passive".into(),
        ..facts()
    };
    let v = judge(&p, &run(0.3, 0.0, 0.0), &faulted);
    assert!(
        !v.landed && v.problems.iter().any(|m| m.contains("joint 2")),
        "{:?}",
        v.problems
    );
}

#[test]
fn the_wire_margin_holds_errors_inside_its_fraction_of_the_limits_and_never_a_missing_or_nan_one() {
    let l = LIMITS;
    let m = WIRE_MARGIN;
    // Each error alone decides: the worse of the two fractions.
    assert!(l.within_wire_margin(Some(0.99 * m * l.position_m), Some(0.0)));
    assert!(!l.within_wire_margin(Some(1.01 * m * l.position_m), Some(0.0)));
    assert!(!l.within_wire_margin(Some(0.0), Some(1.01 * m * l.attitude_rad)));
    let f = l.worst_fraction(Some(0.5 * l.position_m), Some(0.25 * l.attitude_rad));
    assert!((f - 0.5).abs() < 1e-12, "{f}");
    // A proof without a touchdown, or with a NaN error, is never inside the margin.
    assert!(!l.within_wire_margin(None, Some(0.0)));
    assert!(!l.within_wire_margin(Some(f64::NAN), Some(0.0)));
    assert!(!l.within_wire_margin(Some(0.0), Some(f64::NAN)));
}
