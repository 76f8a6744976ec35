//! Landing: a soft landing by a first-order low-pass filter on the joint targets, from the joint
//! angles measured at entry towards the trajectory's landing posture, with the (softer) landing
//! gains and no feed-forward. The filter is the exact discretisation of tau y' + y = x,
//! `y_k = x + (y_{k-1} - x) exp(-dt / tau)` with the measured dt, so its step response is
//! `x + (y_0 - x) exp(-t / tau)` at every tick whatever the rate; qd_des is its derivative
//! `(x - y) / tau`. Leaves to stand after `landing_s`. The attitude must stay near the plan's
//! (continued past the playback, the body may still be turning in the air) or near upright.
use super::fsm::{Ctx, Step};
use super::safety::AttitudeRef;
use super::{Detail, LegCommand, StateId, TickInput, NUM_JOINTS};
use nalgebra::Rotation3;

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
    t_now_s: f64,
    /// The plan's attitude continues past the playback (see `Playable::planned_attitude`): the
    /// jump's start time and heading turn it into this run's frame.
    plan_t0_s: f64,
    heading: Rotation3<f64>,
    by_contact: bool,
    feet_down: u8,
}

impl Landing {
    pub(crate) fn enter(
        ctx: &Ctx,
        input: &TickInput,
        plan_t0_s: f64,
        heading: Rotation3<f64>,
        by_contact: bool,
        feet_down: u8,
    ) -> Self {
        let target_rad = ctx.playable.map_or(ctx.stand_q_rad, |p| p.landing_q_rad());
        Self {
            filter: LowPass::new(
                ctx.bounds.clamp_q(&input.leg.q_rad),
                ctx.cfg.landing_filter_tau_s,
                input.t_s,
            ),
            target_rad: ctx.bounds.clamp_q(&target_rad),
            t0_s: input.t_s,
            t_now_s: input.t_s,
            plan_t0_s,
            heading,
            by_contact,
            feet_down,
        }
    }

    pub(crate) fn run(&mut self, ctx: &Ctx, input: &TickInput, cmd: &mut LegCommand) -> Step {
        *cmd = LegCommand::zero_torque();
        self.t_now_s = input.t_s;
        self.filter.update(&self.target_rad, input.t_s);
        cmd.q_des_rad = self.filter.y;
        self.filter.rate(&self.target_rad, &mut cmd.qd_des_rad_s);
        ctx.cfg.landing_gains.apply(cmd);
        if input.t_s - self.t0_s >= ctx.cfg.landing_s {
            return Step::go(StateId::Stand);
        }
        Step::stay(Detail::Landing {
            by_contact: self.by_contact,
            feet_down: self.feet_down,
        })
    }

    pub(crate) fn attitude_reference(&self, ctx: &Ctx) -> AttitudeRef {
        let rot = ctx.playable.map_or_else(Rotation3::identity, |p| {
            self.heading * p.planned_attitude(self.t_now_s - self.plan_t0_s)
        });
        AttitudeRef::PlannedOrUpright {
            rot,
            limit_rad: ctx.cfg.landing_tilt_limit_rad,
        }
    }
}
