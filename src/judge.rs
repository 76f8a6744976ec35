//! The one judge of "landed": a planned jump against what the simulator (or a robot's ground truth)
//! did. `jump-library verify`, the survey, `jump-library judge` (the demo's summary) and the
//! closed-loop tests all hand their samples to [`judge`], so one set of limits ([`LIMITS`]) decides
//! everywhere. A jump has landed when it touched down within [`LandingLimits::position_m`] of the
//! task's target and [`LandingLimits::attitude_rad`] of the task's target attitude, no controller
//! fault happened, and at the end the robot stands upright, at rest, in the stand state.
use crate::trajectory::Trajectory;
use nalgebra::{Rotation3, Unit, Vector3};
use serde::Serialize;

/// The limits of "landed".
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LandingLimits {
    /// Touchdown position (x-y) within this distance of the target, m.
    pub position_m: f64,
    /// Change of attitude from the jump's start to touchdown within this angle of the target's, rad.
    pub attitude_rad: f64,
    /// At the end: body tilt from upright at most this, rad.
    pub tilt_at_rest_rad: f64,
    /// At the end: trunk speed at most this, m/s.
    pub speed_at_rest_m_s: f64,
    /// At the end: trunk angular speed at most this, rad/s.
    pub rate_at_rest_rad_s: f64,
}

/// The limits every caller uses (issue 10: 5 cm, 0.15 rad; upright and at rest).
pub const LIMITS: LandingLimits = LandingLimits {
    position_m: 0.05,
    attitude_rad: 0.15,
    tilt_at_rest_rad: 0.2,
    speed_at_rest_m_s: 0.05,
    rate_at_rest_rad_s: 0.2,
};

/// The fraction of the touchdown limits within which a landing proved in process also lands over
/// the network: the f32 wire and the two nodes' timing move the touchdown by millimetres and
/// hundredths of a radian, so a proof at the edge of a limit lands there half the time.
/// Refinement aims inside it; the udpm tests hold to landing the entries proved inside it.
pub const WIRE_MARGIN: f64 = 0.5;

/// The shortest time with every foot unloaded that counts as the jump's flight, s (10 control
/// ticks; the shortest planned flight, a 0.3 m front jump's, is about 75 ms). A push planned to
/// start near the feet's minimum force can unload them for a few milliseconds (the paper
/// robot's seed-5 front flip, for 4 ms at 6 ms into the push, with the flip's stiff ab/ad): that
/// hop is not the flight, and judging its end as the touchdown would read the whole flip as
/// missing.
pub const MIN_FLIGHT_S: f64 = 0.02;

impl LandingLimits {
    /// The larger of the touchdown errors over their limits (infinite for a missing error).
    pub fn worst_fraction(
        &self,
        touchdown_error_m: Option<f64>,
        rotation_error_rad: Option<f64>,
    ) -> f64 {
        let e = touchdown_error_m.unwrap_or(f64::INFINITY) / self.position_m;
        let r = rotation_error_rad.unwrap_or(f64::INFINITY) / self.attitude_rad;
        // NaN compares false: a NaN error is never within a margin.
        if e.is_nan() || r.is_nan() {
            return f64::INFINITY;
        }
        e.max(r)
    }

    /// Both touchdown errors within [`WIRE_MARGIN`] of the limits.
    pub fn within_wire_margin(
        &self,
        touchdown_error_m: Option<f64>,
        rotation_error_rad: Option<f64>,
    ) -> bool {
        self.worst_fraction(touchdown_error_m, rotation_error_rad) <= WIRE_MARGIN
    }
}

/// One sample of the ground truth, one per control tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthSample {
    pub t_s: f64,
    /// Trunk origin, world, m.
    pub pos_world_m: Vector3<f64>,
    pub vel_world_m_s: Vector3<f64>,
    pub rot_world_body: Rotation3<f64>,
    pub omega_world_rad_s: Vector3<f64>,
    /// Sum of the feet's pushing (positive vertical) contact forces, N.
    pub foot_load_n: f64,
}

impl TruthSample {
    /// The ground truth of one `simulator_state` message: its time, the trunk's pose and twist,
    /// and the feet's pushing load (compliant contact can pull briefly, which is no load).
    pub fn from_simulator_state(
        m: &cheetah_lcm::SimulatorLcmt,
    ) -> Result<Self, crate::robot::QuaternionError> {
        Ok(Self {
            t_s: m.time,
            pos_world_m: Vector3::from(m.p),
            vel_world_m_s: Vector3::from(m.v),
            rot_world_body: crate::robot::rot_world_body_from_quat_wxyz(&m.quat)?,
            omega_world_rad_s: Vector3::from(m.omega),
            foot_load_n: m.f_foot.iter().map(|f| f[2].max(0.0)).sum(),
        })
    }
}

/// What the run did besides the trunk's motion.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunFacts {
    /// Index of the sample the controller saw when it entered the jump (None: it never did).
    pub jump_start: Option<usize>,
    /// The controller's state at the end (`StateId::name`).
    pub final_state: String,
    pub faults: u32,
    pub first_fault: Option<String>,
    /// Knee or trunk contacts (collision events) from the jump's start to the end of its landing
    /// (the recovery stand after it lays the knees and trunk down on purpose).
    pub collisions_in_jump_and_landing: usize,
    /// Commands the plant refused (non-finite values; must be 0).
    pub rejected_commands: usize,
}

/// The verdict on one run, with the figures it rests on.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verdict {
    pub landed: bool,
    pub limits: LandingLimits,
    /// Target CoM displacement at touchdown (x, y) from the start, m.
    pub planned_displacement_m: [f64; 2],
    /// Time of the sample the controller saw when it entered the jump (the run's clock, s): the
    /// start every figure below is measured from.
    pub jump_start_s: Option<f64>,
    /// Simulated trunk displacement at touchdown (x, y) from the jump's start, m, in the start's
    /// heading frame (x forward).
    pub touchdown_displacement_m: Option<[f64; 2]>,
    pub touchdown_error_m: Option<f64>,
    /// Target rotation about the motion's axis, rad, and the simulated one at touchdown (the world
    /// angular velocity about that axis integrated from the jump's start).
    pub planned_rotation_rad: f64,
    pub touchdown_rotation_rad: Option<f64>,
    /// The larger of the angle between the simulated and the target change of attitude at
    /// touchdown and the difference of the unwrapped turns about the motion's axis, rad.
    pub rotation_error_rad: Option<f64>,
    pub planned_flight_s: f64,
    pub flight_s: Option<f64>,
    /// Trunk height at touchdown and at the end, m.
    pub touchdown_height_m: Option<f64>,
    pub apex_m: Option<f64>,
    pub final_state: String,
    pub faults: u32,
    pub first_fault: Option<String>,
    /// Body tilt from upright, trunk speed and angular speed at the end.
    pub tilt_at_end_rad: f64,
    pub speed_at_end_m_s: f64,
    pub rate_at_end_rad_s: f64,
    /// Trunk displacement (x, y) from the jump's start at the end, m, in the start's heading frame.
    pub rest_displacement_m: Option<[f64; 2]>,
    /// Knee or trunk contacts in the jump and its landing (reported, not judged).
    pub collisions_in_jump_and_landing: usize,
    pub rejected_commands: usize,
    /// Why `landed` is false, in words (empty when it landed).
    pub problems: Vec<String>,
}

impl Verdict {
    /// The larger of the touchdown errors over their limits ([`LandingLimits::worst_fraction`]).
    pub fn worst_fraction(&self) -> f64 {
        self.limits
            .worst_fraction(self.touchdown_error_m, self.rotation_error_rad)
    }

    /// The touchdown is outside the limits (by the same comparisons as `landed`): the jump has not
    /// landed, whatever the run does after it. False without a touchdown.
    pub fn missed_touchdown(&self) -> bool {
        match (self.touchdown_error_m, self.rotation_error_rad) {
            (Some(e), Some(r)) => {
                !within(e, self.limits.position_m) || !within(r, self.limits.attitude_rad)
            }
            _ => false,
        }
    }

    /// Landed with both touchdown errors inside [`WIRE_MARGIN`] of the limits: a proof in process
    /// that also holds over the network.
    pub fn settled(&self) -> bool {
        self.landed && self.worst_fraction() <= WIRE_MARGIN
    }
}

/// The task's target change of attitude from the start to touchdown, in the start's body frame:
/// `landing_rotation_rad` about the motion's axis (the plan starts level, heading +x).
pub fn target_turn(traj: &Trajectory) -> Rotation3<f64> {
    let axis = Vector3::from(traj.rotation_axis_world);
    match Unit::try_new(axis, 1e-9) {
        Some(a) => Rotation3::from_axis_angle(&a, traj.target().1),
        None => Rotation3::identity(),
    }
}

/// The jump's flight in `run`: the sample indices of its lift-off (the first with every foot
/// unloaded) and of its touchdown (the first loaded again), for the first such interval that
/// lasts at least [`MIN_FLIGHT_S`].
fn flight(run: &[TruthSample]) -> Option<(usize, usize)> {
    let mut from = 0;
    while let Some(l) = run[from..].iter().position(|s| s.foot_load_n <= 0.0) {
        let l = from + l;
        let td = l + run[l..].iter().position(|s| s.foot_load_n > 0.0)?;
        if run[td].t_s - run[l].t_s >= MIN_FLIGHT_S {
            return Some((l, td));
        }
        from = td;
    }
    None
}

/// `value` is at most `limit`; a NaN is not.
fn within(value: f64, limit: f64) -> bool {
    value <= limit
}

/// Judges one run of `traj` from its samples (one per control tick) and `facts`.
pub fn judge(traj: &Trajectory, samples: &[TruthSample], facts: &RunFacts) -> Verdict {
    let lim = LIMITS;
    let planned_start = Vector3::from(traj.frames[0].com_pos_world_m);
    let (target_com, target_rotation) = traj.target();
    let planned_land = Vector3::from(target_com);
    let planned_disp = [
        planned_land[0] - planned_start[0],
        planned_land[1] - planned_start[1],
    ];
    let pt = &traj.phase_times;
    let last = samples.last();
    let tilt = last.map_or(f64::INFINITY, |s| {
        s.rot_world_body[(2, 2)].clamp(-1.0, 1.0).acos()
    });
    let mut v = Verdict {
        landed: false,
        limits: lim,
        planned_displacement_m: planned_disp,
        jump_start_s: None,
        touchdown_displacement_m: None,
        touchdown_error_m: None,
        planned_rotation_rad: target_rotation,
        touchdown_rotation_rad: None,
        rotation_error_rad: None,
        planned_flight_s: pt.touchdown_s - pt.takeoff_s,
        flight_s: None,
        touchdown_height_m: None,
        apex_m: None,
        final_state: facts.final_state.clone(),
        faults: facts.faults,
        first_fault: facts.first_fault.clone(),
        tilt_at_end_rad: tilt,
        speed_at_end_m_s: last.map_or(f64::INFINITY, |s| s.vel_world_m_s.norm()),
        rate_at_end_rad_s: last.map_or(f64::INFINITY, |s| s.omega_world_rad_s.norm()),
        rest_displacement_m: None,
        collisions_in_jump_and_landing: facts.collisions_in_jump_and_landing,
        rejected_commands: facts.rejected_commands,
        problems: Vec::new(),
    };
    let Some(j0) = facts.jump_start.filter(|&j| j < samples.len()) else {
        v.problems.push(format!(
            "the controller never started the jump (ended in {})",
            facts.final_state
        ));
        return v;
    };
    let run = &samples[j0..];
    let start = &run[0];
    v.jump_start_s = Some(start.t_s);
    // The controller plays the plan turned to the heading it measures at the jump's start (a
    // plan's x is the robot's forward), so the run is judged in that frame: the displacements
    // turned back by the start's heading, the rotation axis turned with it.
    let heading = Rotation3::from_axis_angle(
        &Vector3::z_axis(),
        crate::robot::heading_rad(&start.rot_world_body),
    );
    let in_start_frame = |d: Vector3<f64>| heading.inverse() * d;
    let axis = heading * Vector3::from(traj.rotation_axis_world);
    v.apex_m = run.iter().map(|s| s.pos_world_m.z).reduce(f64::max);
    v.rest_displacement_m = last.map(|s| {
        let d = in_start_frame(s.pos_world_m - start.pos_world_m);
        [d.x, d.y]
    });
    let touchdown = flight(run);
    match touchdown {
        None => v.problems.push(format!(
            "the robot never left the ground for {MIN_FLIGHT_S} s and came down"
        )),
        Some((l, td)) => {
            let s = &run[td];
            let disp = in_start_frame(s.pos_world_m - start.pos_world_m);
            let err =
                ((disp[0] - planned_disp[0]).powi(2) + (disp[1] - planned_disp[1]).powi(2)).sqrt();
            let sim_turn = start.rot_world_body.inverse() * s.rot_world_body;
            let turned: f64 = run[..=td]
                .windows(2)
                .map(|w| {
                    0.5 * axis.dot(&(w[0].omega_world_rad_s + w[1].omega_world_rad_s))
                        * (w[1].t_s - w[0].t_s)
                })
                .sum();
            // The attitude alone cannot tell a flip from no turn at all (2 pi is the identity), so
            // the unwrapped turn about the axis counts too.
            let rot_err = (target_turn(traj).inverse() * sim_turn)
                .angle()
                .max((turned - target_rotation).abs());
            v.touchdown_displacement_m = Some([disp[0], disp[1]]);
            v.touchdown_error_m = Some(err);
            v.touchdown_rotation_rad = Some(turned);
            v.rotation_error_rad = Some(rot_err);
            v.touchdown_height_m = Some(s.pos_world_m.z);
            v.flight_s = Some(s.t_s - run[l].t_s);
            if !within(err, lim.position_m) {
                v.problems.push(format!(
                    "touched down {err:.3} m from the target (limit {} m)",
                    lim.position_m
                ));
            }
            if !within(rot_err, lim.attitude_rad) {
                v.problems.push(format!(
                    "touched down {rot_err:.3} rad from the target attitude (limit {} rad)",
                    lim.attitude_rad
                ));
            }
        }
    }
    if facts.faults > 0 {
        v.problems.push(format!(
            "{} controller fault(s), the first: {}",
            facts.faults,
            facts.first_fault.as_deref().unwrap_or("?")
        ));
    }
    if facts.final_state != "stand" {
        v.problems
            .push(format!("ended in {}, not stand", facts.final_state));
    }
    if !within(v.tilt_at_end_rad, lim.tilt_at_rest_rad) {
        v.problems.push(format!(
            "not upright at the end: tilted {:.3} rad (limit {} rad)",
            v.tilt_at_end_rad, lim.tilt_at_rest_rad
        ));
    }
    if !(within(v.speed_at_end_m_s, lim.speed_at_rest_m_s)
        && within(v.rate_at_end_rad_s, lim.rate_at_rest_rad_s))
    {
        v.problems.push(format!(
            "not at rest at the end: {:.3} m/s, {:.3} rad/s (limits {}, {})",
            v.speed_at_end_m_s, v.rate_at_end_rad_s, lim.speed_at_rest_m_s, lim.rate_at_rest_rad_s
        ));
    }
    if facts.rejected_commands > 0 {
        v.problems.push(format!(
            "the plant refused {} command(s)",
            facts.rejected_commands
        ));
    }
    v.landed = v.problems.is_empty();
    v
}
