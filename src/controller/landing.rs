//! Landing: a soft landing by a first-order low-pass filter on the joint targets, from the joint
//! angles measured at entry towards the trajectory's landing posture, with the (softer) landing
//! gains and no feed-forward; with the balance controller on (`landing_control`, for plans that
//! carry their body motion), every leg whose foot has come down (`contact::feet_down`) is
//! force-controlled instead: the force QP's ground forces for a body brought to rest, level, at the
//! stand height over the feet that are down, with a soft joint PD besides; the legs not down yet
//! reach for the ground (`reach_for_the_ground`). The filter is the exact discretisation of tau y' + y = x,
//! `y_k = x + (y_{k-1} - x) exp(-dt / tau)` with the measured dt, so its step response is
//! `x + (y_0 - x) exp(-t / tau)` at every tick whatever the rate; qd_des is its derivative
//! `(x - y) / tau`. Leaves after `landing_s`: to the recovery stand (fold and stand up,
//! `recovery_stand_after_landing`), else to stand. The attitude must stay near the plan's
//! (continued past the playback, the body may still be turning in the air) or near upright.
use super::body_control::{
    add_foot_force_torques, distribute, feedback_wrench, BodyState, BodyTarget,
};
use super::contact;
use super::force_qp::ForceQp;
use super::fsm::{Ctx, Step};
use super::safety::AttitudeRef;
use super::{Detail, LegCommand, StateId, TickInput, NUM_JOINTS};
use crate::robot::GRAVITY_M_S2;
use crate::robot::NUM_LEGS;
use nalgebra::{Rotation3, Vector3, Vector6};

/// A first-order low-pass filter per joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LowPass {
    pub y: [f64; NUM_JOINTS],
    pub tau_s: f64,
    t_last_s: f64,
}

impl LowPass {
    pub fn new(y0: [f64; NUM_JOINTS], tau_s: f64, t0_s: f64) -> Self {
        Self {
            y: y0,
            tau_s,
            t_last_s: t0_s,
        }
    }

    /// Advances to time `t_s` towards `target` (held since the last update).
    pub fn update(&mut self, target: &[f64; NUM_JOINTS], t_s: f64) {
        let dt = (t_s - self.t_last_s).max(0.0);
        self.t_last_s = self.t_last_s.max(t_s);
        let a = if self.tau_s > 0.0 {
            (-dt / self.tau_s).exp()
        } else {
            0.0
        };
        for (y, x) in self.y.iter_mut().zip(target) {
            *y = x + (*y - x) * a;
        }
    }

    /// dy/dt of the continuous filter now.
    pub fn rate(&self, target: &[f64; NUM_JOINTS], out: &mut [f64; NUM_JOINTS]) {
        for ((r, x), y) in out.iter_mut().zip(target).zip(&self.y) {
            *r = if self.tau_s > 0.0 {
                (x - y) / self.tau_s
            } else {
                0.0
            };
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub struct Landing {
    pub filter: LowPass,
    target_rad: [f64; NUM_JOINTS],
    t0_s: f64,
    /// The plan's attitude now (continued past the playback), in this run's frame: the reaching
    /// legs and the attitude check both use it; None for no trajectory (upright).
    rot_plan: Option<Rotation3<f64>>,
    /// The plan's attitude continues past the playback (see `Playable::planned_attitude`): the
    /// jump's start time, and the heading turned back by the plan's aim, turn it into this run's
    /// frame without the aim (see `planned_now`).
    plan_t0_s: f64,
    heading: Rotation3<f64>,
    by_contact: bool,
    /// Feet that have come down since the landing began (once down, held by force control).
    pub feet_down: [bool; NUM_LEGS],
    /// Height of the ground landed on, world, m.
    ground_z_m: f64,
    /// Heading at entry: the balance controller levels the body about it.
    yaw_rad: f64,
    /// The balance controller may run (plans that carry their body motion; upstream's `.dat`
    /// plans land as upstream lands them, by the filter alone).
    balance: bool,
    /// The landing posture's feet, body frame, m: where the plan puts them relative to the trunk.
    landing_foot_body_m: [Vector3<f64>; NUM_LEGS],
}

impl Landing {
    pub(crate) fn enter(
        ctx: &Ctx,
        input: &TickInput,
        plan_t0_s: f64,
        heading: Rotation3<f64>,
        by_contact: bool,
        feet_down: [bool; NUM_LEGS],
        ground_z_m: f64,
    ) -> Self {
        let target_rad = ctx
            .bounds
            .clamp_q(&ctx.playable.map_or(ctx.stand_q_rad, |p| p.landing_q_rad()));
        let landing_foot_body_m = std::array::from_fn(|leg| {
            let q = Vector3::new(
                target_rad[leg * 3],
                target_rad[leg * 3 + 1],
                target_rad[leg * 3 + 2],
            );
            Vector3::from(ctx.pivots_body_m[leg]) + ctx.kin.foot_pos_hip(leg, &q)
        });
        // The run's heading with the plan's aim turned back: the frame of `planned_now`.
        let heading = heading
            * ctx
                .playable
                .map_or(Rotation3::identity(), |p| p.aim_turn().inverse());
        Self {
            filter: LowPass::new(
                ctx.bounds.clamp_q(&input.leg.q_rad),
                ctx.cfg.landing_filter_tau_s,
                input.t_s,
            ),
            target_rad,
            t0_s: input.t_s,
            rot_plan: planned_now(ctx, heading, input.t_s - plan_t0_s),
            plan_t0_s,
            heading,
            by_contact,
            feet_down,
            ground_z_m,
            yaw_rad: crate::robot::heading_rad(&ctx.rot),
            balance: true,
            landing_foot_body_m,
        }
    }

    /// The landing by the low-pass filter alone, whatever `landing_control` says.
    pub(crate) fn filter_only(mut self) -> Self {
        self.balance = false;
        self
    }

    pub(crate) fn run(
        &mut self,
        ctx: &Ctx,
        input: &TickInput,
        cmd: &mut LegCommand,
        qp: &mut ForceQp,
    ) -> Step {
        *cmd = LegCommand::zero_torque();
        self.rot_plan = planned_now(ctx, self.heading, input.t_s - self.plan_t0_s);
        let balance = self.balance && ctx.cfg.landing_control.enabled && ctx.inputs_fresh;
        if balance {
            self.reach_for_the_ground(ctx, input);
        }
        self.filter.update(&self.target_rad, input.t_s);
        cmd.q_des_rad = self.filter.y;
        self.filter.rate(&self.target_rad, &mut cmd.qd_des_rad_s);
        ctx.cfg.landing_gains.apply(cmd);
        if balance {
            self.balance(ctx, input, cmd, qp);
        }
        if input.t_s - self.t0_s >= ctx.cfg.landing_s {
            return Step::go(if ctx.cfg.recovery_stand_after_landing {
                StateId::StandUp
            } else {
                StateId::Stand
            });
        }
        Step::stay(Detail::Landing {
            by_contact: self.by_contact,
            feet_down: contact::count(&self.feet_down),
        })
    }

    /// The legs whose feet are not down yet reach for the ground: each one's joint target puts its
    /// foot where the plan's landing posture puts it about the trunk (horizontally, turned by the
    /// plan's attitude now, as the plan expected the body to arrive), at the ground's height
    /// `contact_height_m` deep (so that it loads and counts as down), from the measured trunk
    /// height and attitude. Without this a body that lands turned from its plan (a lateral jump
    /// that rolls less than planned) comes down on the feet of one side, with the others in the
    /// air at the plan's posture, and falls over them. A target out of reach keeps the last one.
    fn reach_for_the_ground(&mut self, ctx: &Ctx, input: &TickInput) {
        let Some(rot_plan) = self.rot_plan else {
            return;
        };
        let trunk_z_m = input.est.pos_world_m[2];
        if !trunk_z_m.is_finite() {
            return;
        }
        let foot_z_rel_m =
            self.ground_z_m + ctx.foot_radius_m - ctx.cfg.contact_height_m - trunk_z_m;
        let rot_body_world = ctx.rot.inverse();
        for leg in (0..NUM_LEGS).filter(|&l| !self.feet_down[l]) {
            let planned_rel = rot_plan * self.landing_foot_body_m[leg];
            let want_rel_world = Vector3::new(planned_rel.x, planned_rel.y, foot_z_rel_m);
            let want_hip = rot_body_world * want_rel_world - Vector3::from(ctx.pivots_body_m[leg]);
            let o = leg * 3;
            let q_ref = Vector3::new(self.filter.y[o], self.filter.y[o + 1], self.filter.y[o + 2]);
            if let Ok(q) = ctx.kin.inverse_kinematics_near(leg, &want_hip, &q_ref) {
                if q.iter().all(|v| v.is_finite()) {
                    self.target_rad[o..o + 3].copy_from_slice(q.as_slice());
                }
            }
        }
        self.target_rad = ctx.bounds.clamp_q(&self.target_rad);
    }

    /// The balance controller: the feet that are down push with the QP's forces for a body at
    /// rest over them, level at the stand height above them; their joints keep a soft PD towards
    /// the filter's target.
    fn balance(&mut self, ctx: &Ctx, input: &TickInput, cmd: &mut LegCommand, qp: &mut ForceQp) {
        let now = contact::feet_down(ctx, input, self.ground_z_m);
        for (held, down) in self.feet_down.iter_mut().zip(now) {
            *held |= down;
        }
        let n = contact::count(&self.feet_down);
        if n == 0 {
            return;
        }
        let gains = &ctx.cfg.landing_control;
        let state = BodyState::of_tick(ctx, input);
        let mut support = Vector3::zeros();
        for leg in (0..NUM_LEGS).filter(|&l| self.feet_down[l]) {
            support += state.pos_world_m + state.foot_rel_world_m[leg];
        }
        support /= f64::from(n);
        let target = BodyTarget {
            pos_world_m: Vector3::new(support.x, support.y, support.z + ctx.stand_height_m),
            vel_world_m_s: Vector3::zeros(),
            rot_world_body: Rotation3::from_axis_angle(&Vector3::z_axis(), self.yaw_rad),
            omega_world_rad_s: Vector3::zeros(),
        };
        let weight = ctx.mass_kg * GRAVITY_M_S2;
        let share = Vector3::new(0.0, 0.0, weight / f64::from(n));
        let f_ref: [Vector3<f64>; NUM_LEGS] = std::array::from_fn(|l| {
            if self.feet_down[l] {
                share
            } else {
                Vector3::zeros()
            }
        });
        let wrench = Vector6::new(0.0, 0.0, weight, 0.0, 0.0, 0.0)
            + feedback_wrench(
                gains,
                ctx.mass_kg,
                &ctx.inertia_body_kg_m2,
                &target,
                &state,
                None,
                &target.rot_world_body,
            );
        let mut forces = [Vector3::zeros(); NUM_LEGS];
        if !distribute(
            qp,
            gains,
            &state,
            self.feet_down,
            &wrench,
            &f_ref,
            &mut forces,
        ) {
            // The legs keep the filter's joint targets this tick.
            return;
        }
        for leg in (0..NUM_LEGS).filter(|&l| self.feet_down[l]) {
            for j in 0..3 {
                let i = leg * 3 + j;
                cmd.tau_ff_n_m[i] = 0.0;
                cmd.kp_joint_n_m_rad[i] = ctx.cfg.landing_stance_kp[j];
                cmd.kd_joint_n_m_s_rad[i] = ctx.cfg.landing_stance_kd[j];
                cmd.qd_des_rad_s[i] = 0.0;
            }
        }
        add_foot_force_torques(ctx.kin, &input.leg, &ctx.rot, self.feet_down, &forces, cmd);
    }

    pub(crate) fn attitude_reference(&self, ctx: &Ctx) -> AttitudeRef {
        let rot = self.rot_plan.unwrap_or_else(Rotation3::identity);
        AttitudeRef::PlannedOrUpright {
            rot,
            limit_rad: ctx.cfg.landing_tilt_limit_rad,
        }
    }
}

/// The plan's attitude `t_since_jump_s` after the jump's start in the frame `heading_unaimed`
/// (the run's heading times the plan's aim turned back, `Landing::enter`): without its aim, the
/// attitude the robot is expected to land at, as the planner's landing posture is for the pose
/// without the aim (None without a trajectory). With the aim, the legs reaching for the ground set
/// their feet for a trunk turned by it: a left flip aimed 0.28 rad past its turn came to rest
/// rolled 0.40 rad on its second play and fell in the recovery stand's fold.
fn planned_now(
    ctx: &Ctx,
    heading_unaimed: Rotation3<f64>,
    t_since_jump_s: f64,
) -> Option<Rotation3<f64>> {
    ctx.playable
        .map(|p| heading_unaimed * p.planned_attitude(t_since_jump_s))
}
