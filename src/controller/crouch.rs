//! Crouch: a smooth ramp from the last commanded posture to the trajectory's first frame over
//! `crouch_s` (upstream steps there in one tick), then a hold of `crouch_hold_s` so that the body
//! settles before the push, with gravity feed-forward. Leaves to jump when the hold ends, or back to
//! stand on a cancel request.
use super::fsm::{Ctx, Step};
use super::safety::AttitudeRef;
use super::stand_up::ramp_command;
use super::{Detail, LegCommand, StateId, TickInput, NUM_JOINTS};

#[derive(Clone, Copy, Debug)]
pub struct Crouch {
    q_from_rad: [f64; NUM_JOINTS],
    q_to_rad: [f64; NUM_JOINTS],
    t0_s: f64,
}

impl Crouch {
    pub(crate) fn enter(
        ctx: &Ctx,
        input: &TickInput,
        last_q_des: &[f64; NUM_JOINTS],
        first_frame_q: &[f64; NUM_JOINTS],
    ) -> Self {
        Self {
            q_from_rad: ctx.bounds.clamp_q(last_q_des),
            q_to_rad: *first_frame_q,
            t0_s: input.t_s,
        }
    }

    pub(crate) fn run(&mut self, ctx: &Ctx, input: &TickInput, cmd: &mut LegCommand) -> Step {
        let elapsed = input.t_s - self.t0_s;
        let duration = ctx.cfg.crouch_s;
        let s = if duration > 0.0 {
            elapsed / duration
        } else {
            1.0
        };
        ramp_command(&self.q_from_rad, &self.q_to_rad, s, duration, cmd);
        ctx.cfg.crouch_gains.apply(cmd);
        let q = cmd.q_des_rad;
        super::stand::gravity_feed_forward(ctx, &q, 1.0, &mut cmd.tau_ff_n_m);
        if elapsed >= duration + ctx.cfg.crouch_hold_s {
            Step::go(StateId::Jump)
        } else {
            Step::stay(Detail::Crouching {
                fraction: (elapsed / (duration + ctx.cfg.crouch_hold_s)).clamp(0.0, 1.0),
            })
        }
    }

    pub(crate) fn attitude_reference(&self, ctx: &Ctx) -> AttitudeRef {
        AttitudeRef::Upright {
            limit_rad: ctx.cfg.tilt_limit_rad,
        }
    }
}
