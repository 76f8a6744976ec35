//! The landing of a plan that carries its body motion, on the synthetic robot of
//! `controller_common::Rig`: a touchdown later than planned (during the plan's landing phase) is
//! detected when it happens, not at the trajectory's end; a body that comes down rolled from its
//! plan gets the feet of its raised side onto the ground (they reach for it) instead of standing
//! on one side; and the stand after the landing ramps from the measured joint angles.
mod controller_common;
use cheetah_jump::controller::playable::PlannedBody;
use cheetah_jump::controller::{
    ControllerConfig, Detail, JointTargets, Playable, PlaybackSample, RequestMotion, StateId,
};
use controller_common::*;
use nalgebra::{Rotation3, Vector3};

const STAND_Q: [f64; 3] = [0.0, -0.8, 1.6];
/// The plan's phases: all feet push until `TAKEOFF_S`, fly until `TOUCHDOWN_S`, land until the end.
const TAKEOFF_S: f64 = 0.2;
const TOUCHDOWN_S: f64 = 0.35;
const DURATION_S: f64 = 0.8;

/// A hop in place at the stand posture, with its body motion (so that the controller tracks it and
/// lands it with the balance controller, as it does the planner's trajectories).
#[derive(Clone)]
struct Hop {
    /// The trunk height at the stand posture, m (the rig's trunk stands on its lowest foot).
    stand_height_m: f64,
    weight_n: f64,
    /// The plan's roll from its touchdown on, rad, and whether that roll is its aim (a refined
    /// plan turned further than the robot is expected to).
    landing_roll_rad: f64,
    aimed: bool,
}

impl Hop {
    fn new() -> Self {
        let robot = robot();
        let kin = cheetah_jump::robot::LegKinematics::new(&robot);
        let foot = kin.foot_pos_hip(0, &Vector3::from(STAND_Q));
        Self {
            stand_height_m: -(robot.abad_pivot_body_m(0)[2] + foot.z),
            weight_n: robot.srb.mass_kg * 9.81,
            landing_roll_rad: 0.0,
            aimed: false,
        }
    }

    fn landing_rolled(roll_rad: f64, aimed: bool) -> Self {
        Self {
            landing_roll_rad: roll_rad,
            aimed,
            ..Self::new()
        }
    }
}

impl Playable for Hop {
    fn duration_s(&self) -> f64 {
        DURATION_S
    }
    fn sample(&self, t_s: f64, out: &mut PlaybackSample) {
        let down = !(TAKEOFF_S..TOUCHDOWN_S).contains(&t_s);
        out.joints = JointTargets {
            q_rad: std::array::from_fn(|i| STAND_Q[i % 3]),
            qd_rad_s: [0.0; 12],
            tau_n_m: [0.0; 12],
        };
        out.rot_world_body = if t_s >= TOUCHDOWN_S {
            Rotation3::from_axis_angle(&Vector3::x_axis(), self.landing_roll_rad)
        } else {
            Rotation3::identity()
        };
        out.contact = [down; 4];
        let share = if down { self.weight_n / 4.0 } else { 0.0 };
        out.body = Some(PlannedBody {
            com_pos_world_m: Vector3::new(0.0, 0.0, self.stand_height_m),
            com_vel_world_m_s: Vector3::zeros(),
            omega_body_rad_s: Vector3::zeros(),
            grf_world_n: [Vector3::new(0.0, 0.0, share); 4],
            held_inertia_axis: None,
        });
    }
    fn motion(&self) -> Option<RequestMotion> {
        None
    }
    fn landing_q_rad(&self) -> [f64; 12] {
        std::array::from_fn(|i| STAND_Q[i % 3])
    }
    fn aim_turn(&self) -> Rotation3<f64> {
        if self.aimed {
            Rotation3::from_axis_angle(&Vector3::x_axis(), self.landing_roll_rad)
        } else {
            Rotation3::identity()
        }
    }
}

/// A rig at the jump's first tick, the body in the air until `airborne_s` after the jump's start.
fn jumping(airborne_s: f64) -> Rig {
    jumping_with(ControllerConfig::default(), airborne_s)
}

fn jumping_with(cfg: ControllerConfig, airborne_s: f64) -> Rig {
    jumping_hop(cfg, Hop::new(), airborne_s)
}

fn jumping_hop(cfg: ControllerConfig, hop: Hop, airborne_s: f64) -> Rig {
    let mut rig = Rig::new(cfg, Some(hop));
    rig.run_until(StateId::Stand, 5.0);
    rig.request(1, RequestMotion::Loaded);
    rig.run_until(StateId::Jump, 3.0);
    rig.airborne_until_s = Some(airborne_s);
    rig
}

/// Ticks the jump until it leaves; returns the time since the jump's start.
fn play_jump(rig: &mut Rig, roll_from_s: Option<(f64, f64)>) -> f64 {
    // The jump began at the last tick (the rig notes its start on the next one).
    let t0 = rig.jump_start_s.unwrap_or(rig.input.t_s);
    while rig.state() == StateId::Jump {
        if let Some((from_s, roll_rad)) = roll_from_s {
            if rig.input.t_s - t0 >= from_s {
                rig.attitude = Some(Rotation3::from_axis_angle(&Vector3::x_axis(), roll_rad));
            }
        }
        rig.tick();
        assert!(
            rig.input.t_s - t0 <= DURATION_S + 0.01,
            "{}",
            rig.out.status.detail
        );
    }
    rig.input.t_s - t0
}

#[test]
fn a_touchdown_later_than_planned_is_detected_when_it_happens() {
    // Planned touchdown at 0.35 s; the body comes down at 0.5 s, in the plan's landing phase.
    let mut rig = jumping(0.5);
    let t = play_jump(&mut rig, None);
    assert_eq!(rig.state(), StateId::Landing);
    assert!(
        matches!(
            rig.out.status.detail,
            Detail::Landing {
                by_contact: true,
                ..
            }
        ),
        "{}",
        rig.out.status.detail
    );
    // Within a few ticks of the touchdown, long before the trajectory's end (0.8 s).
    assert!(t > 0.5 && t < 0.5 + 0.02, "landing at {t} s");
}

#[test]
fn a_body_that_lands_rolled_gets_the_feet_of_its_raised_side_down() {
    // Rolled 0.2 rad from its plan before it comes down: only the feet of the low side touch.
    let mut rig = jumping(0.5);
    play_jump(&mut rig, Some((0.45, 0.2)));
    assert_eq!(rig.state(), StateId::Landing);
    let Detail::Landing { feet_down, .. } = rig.out.status.detail else {
        panic!("{}", rig.out.status.detail)
    };
    assert_eq!(feet_down, 2, "the low side alone touches down");
    // The raised side's legs reach for the ground (the filter's 0.05 s, then contact).
    rig.run_for(0.3);
    assert_eq!(rig.state(), StateId::Landing);
    let Detail::Landing { feet_down, .. } = rig.out.status.detail else {
        panic!("{}", rig.out.status.detail)
    };
    assert_eq!(feet_down, 4, "the raised side's feet did not come down");
}

/// An aimed plan lands as the plan without its aim: the legs that reach for the ground set their
/// feet for the attitude the robot is expected at (the plan's turned back by its aim), not for a
/// trunk turned by the aim. A plan rolled 0.3 rad at touchdown as its aim gives the raised side's
/// legs the targets of a level plan; the same roll planned as the target gives other ones.
#[test]
fn an_aimed_plan_reaches_for_the_ground_as_the_plan_without_its_aim() {
    let raised_side_targets = |hop: Hop| {
        let mut rig = jumping_hop(ControllerConfig::default(), hop, 0.5);
        play_jump(&mut rig, Some((0.45, 0.2)));
        assert_eq!(rig.state(), StateId::Landing);
        rig.run_for(0.02);
        assert_eq!(rig.state(), StateId::Landing);
        rig.out.command.q_des_rad
    };
    let level = raised_side_targets(Hop::new());
    let aimed = raised_side_targets(Hop::landing_rolled(0.3, true));
    let rolled = raised_side_targets(Hop::landing_rolled(0.3, false));
    let diff = |a: &[f64; 12], b: &[f64; 12]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    assert!(diff(&level, &aimed) < 1e-9, "{level:?} vs {aimed:?}");
    assert!(diff(&level, &rolled) > 1e-2, "{level:?} vs {rolled:?}");
}

/// What follows a landing starts at the measured angles, not at the landing's targets (the
/// balance controller holds the feet down by force, so its joint targets are not where the legs
/// are): the recovery stand's fold by default, the stand without it.
#[test]
fn the_stand_after_a_landing_ramps_from_the_measured_angles() {
    for (recovery, next) in [(true, StateId::StandUp), (false, StateId::Stand)] {
        let cfg = ControllerConfig {
            recovery_stand_after_landing: recovery,
            ..Default::default()
        };
        starts_at_the_measured_angles(jumping_with(cfg, 0.4), next);
    }
}

fn starts_at_the_measured_angles(mut rig: Rig, next: StateId) {
    play_jump(&mut rig, None);
    // The legs are not where the landing commands them: the knees 0.1 rad more bent.
    rig.track = false;
    while rig.state() == StateId::Landing {
        let c = rig.out.command.q_des_rad;
        rig.input.leg.q_rad = std::array::from_fn(|i| c[i] + if i % 3 == 2 { 0.1 } else { 0.0 });
        rig.tick();
    }
    assert_eq!(rig.state(), next);
    let measured = rig.input.leg.q_rad;
    let first = rig.out.command.q_des_rad;
    for i in 0..12 {
        assert!(
            (first[i] - measured[i]).abs() < 1e-3,
            "joint {i}: {next:?} starts at {} rad, the leg is at {} rad",
            first[i],
            measured[i]
        );
    }
}
