//! Jump: playback of the trajectory. Every tick samples it at the time since entry (linear
//! interpolation between frames, so any control rate works) and sends joint PD plus the
//! trajectory's feed-forward torque. While the plan has feet on the ground and carries its body
//! motion (the planner's trajectories), the stance feedback (`stance_control`) adds the torques of
//! the foot forces that correct the robot towards the plan's CoM and attitude: the feedback wrench
//! (about the whole robot's CoM and on its angular momentum, `stance_about_com`,
//! `stance_tracks_momentum`) plus the planned one, distributed over the stance feet by the force
//! QP, minus the planned forces the feed-forward already holds; the stance legs' joint PD is
//! `jump_stance_gains` then (by default no rate gain on the hip and knee: a stance leg's joints
//! move with the body, and a rate gain on them pushed against the push: the paper robot's seed-1
//! spin lost the load of a diagonal pair 14 ms before lift-off with the jump gains' 1 N m s/rad),
//! `flip_stance_gains` in a front or back flip (its ab/ad held stiff: the splay of a pair's legs
//! is a force the feedback wrench cannot see), and in a sideways plan `jump_gains` (its side
//! flips landed 1 of 36 without the rate gain, 8 with it: docs/controller.md). Leaves to landing at the
//! trajectory's end, or earlier on touchdown: after at least `min_flight_s` of planned flight (in
//! all, so a late touchdown during the plan's landing phase counts), at least `contact_min_feet`
//! feet down (`contact::feet_down`: near the landing ground and loaded). The safety checks stay on:
//! the body attitude is compared with the planned one, turned to the heading measured at entry,
//! within `attitude_tol_rad` plus the plan's aim.
use super::body_control::{
    add_foot_force_torques, distribute, feedback_wrench, wrench_of, BodyControl, BodyState,
    BodyTarget,
};
use super::contact;
use super::force_qp::ForceQp;
use super::fsm::{Ctx, Step};
use super::playable::PlaybackSample;
use super::safety::AttitudeRef;
use super::{Detail, LegCommand, StateId, TickInput};
use crate::robot::com::centroidal_body;
use crate::robot::{heading_rad, NUM_LEGS};
use nalgebra::{Rotation3, Vector3};

#[derive(Clone, Copy, Debug)]
pub struct Jump {
    pub t0_s: f64,
    /// Turns the plan's start frame to the measured heading.
    pub heading: Rotation3<f64>,
    /// The plan's start frame's origin in the world: the measured trunk at entry minus the plan's
    /// first CoM position (turned to the heading); None for a plan without its body motion.
    pub anchor_world_m: Option<Vector3<f64>>,
    /// The whole robot's CoM from the trunk origin at entry, world, m (zero when the stance
    /// feedback tracks the trunk origin).
    com_at_entry_world_m: Vector3<f64>,
    flight_s: f64,
    t_prev_s: f64,
    pub sample: PlaybackSample,
    pub t_play_s: f64,
    /// Set when leaving: touchdown detected (else the trajectory ended) and the feet down then.
    pub by_contact: bool,
    pub feet_down: [bool; NUM_LEGS],
}

impl Jump {
    pub(crate) fn enter(ctx: &Ctx, input: &TickInput) -> Self {
        let mut sample = PlaybackSample::default();
        if let Some(p) = ctx.playable {
            p.sample(0.0, &mut sample);
        }
        let heading = Rotation3::from_axis_angle(
            &Vector3::z_axis(),
            heading_rad(&ctx.rot) - heading_rad(&sample.rot_world_body),
        );
        let anchor_world_m = sample
            .body
            .map(|b| Vector3::from(input.est.pos_world_m) - heading * b.com_pos_world_m);
        // The stance feedback tracks the whole robot's CoM: the plan's path starts where it is.
        let com_at_entry_world_m = if ctx.cfg.stance_about_com {
            ctx.rot * crate::robot::com::com_body_m(ctx.robot, &input.leg.q_rad)
        } else {
            Vector3::zeros()
        };
        Self {
            t0_s: input.t_s,
            heading,
            anchor_world_m,
            com_at_entry_world_m,
            flight_s: 0.0,
            t_prev_s: input.t_s,
            sample,
            t_play_s: 0.0,
            by_contact: false,
            feet_down: [false; NUM_LEGS],
        }
    }

    /// Height of the ground the plan lands on, world, m.
    pub(crate) fn landing_ground_z_m(&self, ctx: &Ctx) -> f64 {
        self.anchor_world_m.map_or(0.0, |a| a.z)
            + ctx.playable.map_or(0.0, |p| p.landing_ground_m())
    }

    pub(crate) fn run(
        &mut self,
        ctx: &Ctx,
        input: &TickInput,
        cmd: &mut LegCommand,
        qp: &mut ForceQp,
    ) -> Step {
        *cmd = LegCommand::zero_torque();
        let Some(p) = ctx.playable else {
            // Not reachable: requests are refused without a trajectory. Land in place.
            return Step::go(StateId::Landing);
        };
        let duration = p.duration_s();
        self.t_play_s = (input.t_s - self.t0_s).max(0.0);
        p.sample(self.t_play_s, &mut self.sample);
        let j = &self.sample.joints;
        cmd.q_des_rad = j.q_rad;
        cmd.qd_des_rad_s = j.qd_rad_s;
        cmd.tau_ff_n_m = j.tau_n_m;
        // A plan with its body motion plays with the jump gains, an upstream `.dat` (none) as
        // upstream plays it.
        if self.sample.body.is_some() {
            ctx.cfg.jump_gains.apply(cmd);
        } else {
            ctx.cfg.dat_gains.apply(cmd);
        }
        self.stance_feedback(ctx, input, cmd, qp);

        let dt = (input.t_s - self.t_prev_s).max(0.0);
        self.t_prev_s = input.t_s;
        // Planned flight adds up and is never reset: a robot that comes down later than planned
        // is still in the air when the plan's landing phase (feet planned down) begins, and its
        // touchdown must still be detected then, not only at the trajectory's end.
        if !self.sample.contact.iter().any(|&c| c) {
            self.flight_s += dt;
        }
        self.feet_down = contact::feet_down(ctx, input, self.landing_ground_z_m(ctx));
        if self.flight_s >= ctx.cfg.min_flight_s
            && contact::count(&self.feet_down) >= ctx.cfg.contact_min_feet
        {
            self.by_contact = true;
            return Step::go(StateId::Landing);
        }
        if self.t_play_s >= duration {
            return Step::go(StateId::Landing);
        }
        Step::stay(Detail::Playing {
            t_s: self.t_play_s,
            duration_s: duration,
        })
    }

    /// The body feedback of the stance phases (see the module's text).
    fn stance_feedback(
        &mut self,
        ctx: &Ctx,
        input: &TickInput,
        cmd: &mut LegCommand,
        qp: &mut ForceQp,
    ) {
        // A sideways plan's pitch is off its motion's axis: its own momentum gains.
        let sideways = ctx.playable.is_some_and(|p| p.sideways());
        let gains = &BodyControl {
            kd_omega_1_s: if sideways {
                ctx.cfg.sideways_kd_omega_1_s
            } else {
                ctx.cfg.stance_control.kd_omega_1_s
            },
            ..ctx.cfg.stance_control
        };
        let contact = self.sample.contact;
        let (Some(body), Some(anchor)) = (self.sample.body, self.anchor_world_m) else {
            return;
        };
        if !gains.enabled || !ctx.inputs_fresh || !contact.iter().any(|&c| c) {
            return;
        }
        // The stance legs push under force control from here on (module text); a sideways push
        // keeps the jump gains, a front or back flip holds its ab/ad stiff.
        let g = match ctx.playable {
            Some(p) if p.sideways() => &ctx.cfg.jump_gains,
            Some(p) if p.sagittal_flip() => &ctx.cfg.flip_stance_gains,
            _ => &ctx.cfg.jump_stance_gains,
        };
        for leg in (0..NUM_LEGS).filter(|&l| contact[l]) {
            for j in 0..3 {
                cmd.kp_joint_n_m_rad[leg * 3 + j] = g.kp[j];
                cmd.kd_joint_n_m_s_rad[leg * 3 + j] = g.kd[j];
            }
        }
        let mut state = BodyState::of_tick(ctx, input);
        // The whole robot about its CoM, once per tick for both readings of the feedback.
        let omega_body = Vector3::from(input.est.omega_body_rad_s);
        let whole = (ctx.cfg.stance_about_com || ctx.cfg.stance_tracks_momentum)
            .then(|| centroidal_body(ctx.robot, &input.leg.q_rad, &input.leg.qd_rad_s));
        if let (true, Some(c)) = (ctx.cfg.stance_about_com, &whole) {
            state = state.about_whole_body_com(c, &omega_body);
        }
        let rot = self.heading * self.sample.rot_world_body;
        let target = BodyTarget {
            pos_world_m: anchor + self.com_at_entry_world_m + self.heading * body.com_pos_world_m,
            vel_world_m_s: self.heading * body.com_vel_world_m_s,
            rot_world_body: rot,
            omega_world_rad_s: rot * body.omega_body_rad_s,
        };
        let planned: [Vector3<f64>; NUM_LEGS] = std::array::from_fn(|leg| {
            if contact[leg] {
                self.heading * body.grf_world_n[leg]
            } else {
                Vector3::zeros()
            }
        });
        // The momentum the plan carries (its rigid body's inertia turned with the planned
        // attitude; about the motion's axis, a held-feet plan's inertia for the phase) against the
        // whole robot's, legs included.
        let momentum_error = whole.filter(|_| ctx.cfg.stance_tracks_momentum).map(|c| {
            let mut inertia = ctx.inertia_body_kg_m2;
            if let Some((axis, i)) = body.held_inertia_axis {
                inertia[(axis, axis)] = i;
            }
            rot.matrix() * inertia * body.omega_body_rad_s
                - c.ang_momentum_world(ctx.rot.matrix(), &omega_body)
        });
        let wrench = wrench_of(&state, &planned)
            + feedback_wrench(
                gains,
                ctx.mass_kg,
                &ctx.inertia_body_kg_m2,
                &target,
                &state,
                momentum_error.as_ref(),
                &self.heading,
            );
        let mut forces = [Vector3::zeros(); NUM_LEGS];
        // A QP that does not solve keeps the plan's forces (the feed-forward as it is).
        if !distribute(qp, gains, &state, contact, &wrench, &planned, &mut forces) {
            return;
        }
        let delta: [Vector3<f64>; NUM_LEGS] = std::array::from_fn(|l| forces[l] - planned[l]);
        add_foot_force_torques(ctx.kin, &input.leg, &ctx.rot, contact, &delta, cmd);
    }

    /// Planned attitude of this tick in the measured heading.
    pub fn planned_rot(&self) -> Rotation3<f64> {
        self.heading * self.sample.rot_world_body
    }

    /// The attitude envelope: the planned attitude within `attitude_tol_rad`, widened by the
    /// plan's aim (an aimed plan turns further than the robot is expected to: a side flip aimed
    /// 0.63 rad past its turn trailed it by 1.004 rad 4 ms before touchdown, and the envelope's
    /// fault put it into damping in mid-air; with the aim counted it lands 0.078 rad off).
    pub(crate) fn attitude_reference(&self, ctx: &Ctx) -> AttitudeRef {
        AttitudeRef::Planned {
            rot: self.planned_rot(),
            limit_rad: ctx.cfg.attitude_tol_rad
                + ctx.playable.map_or(0.0, |p| p.aim_turn().angle()),
        }
    }

    /// Planned flight now (no planned contact).
    pub fn in_planned_flight(&self) -> bool {
        !self.sample.contact.iter().any(|&c| c)
    }
}
