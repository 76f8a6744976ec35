//! The kino-dynamic constraint levels of a candidate, in the paper's priority order (preceded by the
//! landing levels of the planner notes), and the joint energy: the [`Objective`] that DE searches.
//! The cheap levels (landing, contact force, friction, reach) need only the force and body
//! polynomials and are checked first; the IK pass runs only when they hold or when the fitness
//! needs every level. No allocation: all state lives in [`JumpScratch`].
use super::de::{Evaluation, Objective, MAX_LEVELS};
use super::model::*;
use crate::robot::{JOINTS_PER_LEG, NUM_LEGS};

/// Samples of the leg pass between two early-rejection checks: a check costs about one fitness
/// scalar (tens of nanoseconds), a sample two legs of kinematics (about a microsecond).
pub const REJECT_CHECK_SAMPLES: usize = 16;

/// Per-thread buffers of one evaluation.
#[derive(Clone, Debug, Default)]
pub struct JumpScratch {
    pub plan: Plan,
    pub walker: Walker,
    pub sample: Sample,
    /// The bodies of the stance samples of the force pass, reused by the leg pass (capacity kept
    /// from one evaluation to the next: no allocation once it has grown).
    pub bodies: Vec<BodySample>,
}

/// Running max and sum of the excess of one level.
#[derive(Clone, Copy, Default)]
struct Acc {
    max: f64,
    sum: f64,
}

impl Acc {
    #[inline]
    fn add(&mut self, excess: f64) {
        if excess > 0.0 {
            self.sum += excess;
            if excess > self.max {
                self.max = excess;
            }
        }
    }
    /// Violation of a level: the worst sample plus the mean over the samples, so that both the
    /// peak and the duration of a violation guide the search.
    fn value(&self, n: usize) -> f64 {
        self.max + self.sum / n.max(1) as f64
    }
}

impl JumpProblem {
    /// Evaluates a candidate; `worst` receives the largest single excess of every level (in the
    /// level's unit), for reports. `shortcut`: stop after the first violated level.
    pub fn evaluate_detailed(
        &self,
        x: &[f64],
        scratch: &mut JumpScratch,
        shortcut: bool,
        out: &mut Evaluation,
        worst: &mut [f64; N_LEVELS],
    ) {
        self.evaluate_checked(x, scratch, shortcut, None, out, worst);
    }

    /// [`Self::evaluate_detailed`] with the early rejection of [`Objective::evaluate_or_reject`]:
    /// after the force pass and every `REJECT_CHECK_SAMPLES` samples of the leg pass, `reject`
    /// sees the levels so far (each a lower bound of its final value: maxima and sums only grow,
    /// and the mean divides by the final sample count) and may stop the evaluation. Returns true
    /// when it did; `out` then has `evaluated_levels` = the levels that were complete.
    fn evaluate_checked(
        &self,
        x: &[f64],
        scratch: &mut JumpScratch,
        shortcut: bool,
        reject: Option<&dyn Fn(&Evaluation) -> bool>,
        out: &mut Evaluation,
        worst: &mut [f64; N_LEVELS],
    ) -> bool {
        out.violation = [0.0; MAX_LEVELS];
        out.n_levels = N_LEVELS;
        out.energy_j = 0.0;
        out.evaluated_levels = 0;
        *worst = [0.0; N_LEVELS];
        let plan = &mut scratch.plan;
        if x.len() != self.lower.len() || x.iter().any(|v| !v.is_finite()) || !self.decode(x, plan)
        {
            out.violation[Level::LandingHeight.index()] = 1.0e3;
            worst[Level::LandingHeight.index()] = 1.0e3;
            out.evaluated_levels = 1;
            return false;
        }
        out.violation[Level::LandingHeight.index()] = plan.landing_height_short_m;
        worst[Level::LandingHeight.index()] = plan.landing_height_short_m;
        out.evaluated_levels = 1;
        if plan.landing_height_short_m > 0.0 {
            // Without a touchdown there is no flight time and no trajectory to check.
            return false;
        }
        let att = (plan.landing_angle_err_rad - LANDING_ANGLE_TOL_RAD).max(0.0);
        out.violation[Level::LandingAttitude.index()] = att;
        worst[Level::LandingAttitude.index()] = att;
        out.evaluated_levels = 2;
        if shortcut && att > 0.0 {
            return false;
        }
        // The touchdown's speed along the travel axis is the takeoff's (ballistic flight). Its
        // level is the last; set now, it is final, and counts once every level is evaluated.
        let capture = (plan.vs_to.abs() - self.touchdown_speed_max_m_s).max(0.0);
        out.violation[Level::TouchdownCapture.index()] = capture;
        worst[Level::TouchdownCapture.index()] = capture;
        let plan = &scratch.plan;
        let n = self.n_samples(plan);
        let dt = self.dt_s;
        // Pass A: forces and reach from the polynomials.
        let (mut contact, mut friction, mut reach) =
            (Acc::default(), Acc::default(), Acc::default());
        scratch.bodies.clear();
        for k in 0..n {
            let t = k as f64 * dt;
            let body = self.body_at(plan, t);
            if body.phase == Phase::Flight {
                break;
            }
            scratch.bodies.push(body);
            for leg in 0..NUM_LEGS {
                if !body.contact[leg] {
                    continue;
                }
                let f = body.grf_world[leg];
                contact.add(F_Z_MIN_N - f[2]);
                // Inside the cone by a relative margin far above hypot's rounding, the excess is
                // negative and adds nothing: skip the (slow) hypot; near or outside it, the
                // excess is computed exactly as always.
                let lim = self.mu * f[2].max(0.0);
                if f[0] * f[0] + f[1] * f[1] >= lim * lim * (1.0 - 1e-9) {
                    friction.add(f[0].hypot(f[1]) - lim);
                }
                if self.mirror_of(leg).is_none() {
                    let (p, _) = self.stance_foot_hip(plan, &body, leg);
                    reach.add(self.reach_excess(leg, &p));
                }
            }
            if let Some(reject) = reject {
                if k % REJECT_CHECK_SAMPLES == REJECT_CHECK_SAMPLES - 1 {
                    let mut partial = *out;
                    partial.violation[Level::ContactForce.index()] = contact.value(n);
                    partial.violation[Level::FrictionCone.index()] = friction.value(n);
                    partial.violation[Level::LegReach.index()] = reach.value(n);
                    partial.evaluated_levels = N_LEVELS;
                    if reject(&partial) {
                        return true;
                    }
                }
            }
        }
        let levels_a = [
            (Level::ContactForce, contact),
            (Level::FrictionCone, friction),
            (Level::LegReach, reach),
        ];
        for (lvl, acc) in levels_a {
            out.violation[lvl.index()] = acc.value(n);
            worst[lvl.index()] = acc.max;
            out.evaluated_levels = lvl.index() + 1;
            if shortcut && acc.max > 0.0 {
                return false;
            }
        }
        if let Some(reject) = reject {
            let mut partial = *out;
            partial.evaluated_levels = N_LEVELS;
            if reject(&partial) {
                return true;
            }
        }
        // Pass B: the legs.
        let jl = &self.robot.joints;
        let (mut angle, mut vel, mut torque, mut clear, mut obst) = (
            Acc::default(),
            Acc::default(),
            Acc::default(),
            Acc::default(),
            Acc::default(),
        );
        let mut energy = 0.0;
        scratch.walker = Walker {
            q_prev: self.q_start,
            swing: Default::default(),
        };
        let task = &self.task;
        for k in 0..n {
            let t = k as f64 * dt;
            let body = match scratch.bodies.get(k) {
                Some(b) => *b,
                None => self.body_at(&scratch.plan, t),
            };
            self.sample_with_body(
                &scratch.plan,
                t,
                body,
                &mut scratch.walker,
                &mut scratch.sample,
            );
            if let Some(reject) = reject {
                if k % REJECT_CHECK_SAMPLES == REJECT_CHECK_SAMPLES - 1 {
                    let mut partial = *out;
                    for (lvl, acc) in [
                        (Level::JointAngle, angle),
                        (Level::JointVelocity, vel),
                        (Level::JointTorque, torque),
                        (Level::JointClearance, clear),
                        (Level::Obstacle, obst),
                    ] {
                        partial.violation[lvl.index()] = acc.value(n);
                    }
                    partial.energy_j = energy;
                    partial.evaluated_levels = N_LEVELS;
                    if reject(&partial) {
                        return true;
                    }
                }
            }
            let s = &scratch.sample;
            if s.kinematics_failed {
                angle.add(1.0);
            }
            for leg in 0..NUM_LEGS {
                for j in 0..JOINTS_PER_LEG {
                    let (q, qd, tau) = (s.q[leg][j], s.qd[leg][j], s.tau[leg][j]);
                    angle.add((jl.q_min_rad[j] - q).max(q - jl.q_max_rad[j]));
                    vel.add(qd.abs() - jl.qd_max_rad_s[j]);
                    torque.add(self.drive[j].excess(tau, qd));
                    energy += (tau * qd).abs() * dt;
                }
                for p in [&s.hip_world[leg], &s.knee_world[leg]] {
                    clear.add(JOINT_Z_MIN_M - (p[2] - self.ground_height(self.travel_coord(p))));
                }
                if !s.body.contact[leg] && t < scratch.plan.t3 - LANDING_WINDOW_S {
                    let p = &s.foot_world[leg];
                    let sw = &scratch.walker.swing[leg];
                    let ground = self.ground_height(self.travel_coord(p));
                    // Over the floor it left, in the first half of its swing.
                    let rising =
                        sw.started && ground == 0.0 && t < 0.5 * (sw.t_lift + scratch.plan.t3);
                    let margin = if rising {
                        SWING_FOOT_CLEARANCE_M.min(SWING_FOOT_RISE_M_S * (t - sw.t_lift))
                    } else {
                        0.0
                    };
                    clear.add(margin - (p[2] - ground));
                }
            }
            if !(task.ground_obstacles.is_empty() && task.aerial_obstacles.is_empty()) {
                let corners = self.trunk_corners(&s.body);
                let pts = s
                    .hip_world
                    .iter()
                    .chain(s.knee_world.iter())
                    .chain(s.foot_world.iter())
                    .chain(corners.iter());
                for p in pts {
                    obst.add(obstacle_excess(task, self.travel_coord(p), p[2]));
                }
            }
        }
        out.energy_j = energy;
        let levels_b = [
            (Level::JointAngle, angle),
            (Level::JointVelocity, vel),
            (Level::JointTorque, torque),
            (Level::JointClearance, clear),
            (Level::Obstacle, obst),
        ];
        for (lvl, acc) in levels_b {
            out.violation[lvl.index()] = acc.value(n);
            worst[lvl.index()] = acc.max;
        }
        out.evaluated_levels = N_LEVELS;
        false
    }
}

/// How far a point at travel coordinate `s` and height `z` intrudes into the obstacles (with
/// their margins), m.
pub fn obstacle_excess(task: &super::task::ResolvedTask, s: f64, z: f64) -> f64 {
    let mut ex: f64 = 0.0;
    for o in &task.ground_obstacles {
        if s >= o.start_m - o.margin_m && s <= o.end_m + o.margin_m {
            ex = ex.max(o.height_m + o.margin_m - z);
        }
    }
    for o in &task.aerial_obstacles {
        if s >= o.start_m - o.margin_m && s <= o.end_m + o.margin_m {
            ex = ex.max(z - (o.height_m - o.margin_m));
        }
    }
    ex
}

impl Objective for JumpProblem {
    type Scratch = JumpScratch;

    fn dim(&self) -> usize {
        self.lower.len()
    }
    fn lower(&self) -> &[f64] {
        &self.lower
    }
    fn upper(&self) -> &[f64] {
        &self.upper
    }
    fn new_scratch(&self) -> JumpScratch {
        // The longest stance at the sample rate.
        let stance_s = self.max_stance_duration_s();
        JumpScratch {
            bodies: Vec::with_capacity((stance_s / self.dt_s) as usize + 2),
            ..JumpScratch::default()
        }
    }
    fn evaluate(&self, x: &[f64], scratch: &mut JumpScratch, shortcut: bool, out: &mut Evaluation) {
        let mut worst = [0.0; N_LEVELS];
        self.evaluate_detailed(x, scratch, shortcut, out, &mut worst);
    }
    fn evaluate_or_reject(
        &self,
        x: &[f64],
        scratch: &mut JumpScratch,
        shortcut: bool,
        reject: &dyn Fn(&Evaluation) -> bool,
        out: &mut Evaluation,
    ) -> bool {
        let mut worst = [0.0; N_LEVELS];
        self.evaluate_checked(x, scratch, shortcut, Some(reject), out, &mut worst)
    }
}

/// The DE settings `jump-library plan` uses by default: best/1/bin, with the other settings at
/// the optimizer's defaults. On the nine motions of both robots (seeds 1-3) it found a feasible
/// design in all 54 runs, jDE in 46 (no back flip at this population), at an equal or lower
/// energy in most and about half jDE's time for the jumps and the spin: jDE's rand/1 base keeps
/// exploring long after the design is feasible, and the energy settles slowly
/// (docs/benchmarks.md, "DE strategy: best/1/bin against jDE").
pub fn planner_de_settings(seed: u64) -> super::de::DeSettings {
    super::de::DeSettings {
        strategy: super::de::Strategy::BestOneBin,
        seed,
        ..super::de::DeSettings::default()
    }
}
