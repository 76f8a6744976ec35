//! Stand up: a smooth (cosine) ramp from the joint angles measured on entry to the robot's stand
//! posture over `stand_up_s`, with gravity feed-forward growing along the ramp. Leaves to stand
//! when the ramp ends. A robot lying collapsed may have joints beyond the description's limits (a
//! folded knee at 3.4 rad): the ramp starts there anyway (no step), the joint-limit check is off in
//! this state, and the final guard lets q_des lie between that start and the limits.
use super::fsm::{Ctx, Step};
use super::safety::AttitudeRef;
use super::{smooth_ramp, Detail, LegCommand, StateId, TickInput, NUM_JOINTS};

#[derive(Clone, Copy, Debug)]
pub struct StandUp {
    q_start_rad: [f64; NUM_JOINTS],
    t0_s: f64,
}

impl StandUp {
    pub(crate) fn enter(ctx: &Ctx, input: &TickInput) -> Self {
        let q = &input.leg.q_rad;
        Self {
            q_start_rad: std::array::from_fn(|i| {
                if q[i].is_finite() {
                    q[i]
                } else {
                    ctx.stand_q_rad[i]
                }
            }),
            t0_s: input.t_s,
        }
    }

    pub(crate) fn run(&mut self, ctx: &Ctx, input: &TickInput, cmd: &mut LegCommand) -> Step {
        let duration = ctx.cfg.stand_up_s;
        let s = (input.t_s - self.t0_s) / duration;
        ramp_command(&self.q_start_rad, &ctx.stand_q_rad, s, duration, cmd);
        ctx.cfg.stand_gains.apply(cmd);
        let (w, _) = smooth_ramp(s);
        let q = cmd.q_des_rad;
        super::stand::gravity_feed_forward(ctx, &q, w, &mut cmd.tau_ff_n_m);
        if s >= 1.0 {
            Step::go(StateId::Stand)
        } else {
            Step::stay(Detail::StandingUp {
                fraction: s.clamp(0.0, 1.0),
            })
        }
    }

    /// Where the ramp started, rad.
    pub fn q_start_rad(&self) -> &[f64; NUM_JOINTS] {
        &self.q_start_rad
    }

    pub(crate) fn attitude_reference(&self, ctx: &Ctx) -> AttitudeRef {
        AttitudeRef::Upright {
            limit_rad: ctx.cfg.tilt_limit_rad,
        }
    }
}

/// q_des, qd_des of a cosine ramp from `from` to `to` at fraction `s` of a `duration_s` ramp; the
/// other fields are zeroed.
pub(crate) fn ramp_command(
    from: &[f64; NUM_JOINTS],
    to: &[f64; NUM_JOINTS],
    s: f64,
    duration_s: f64,
    cmd: &mut LegCommand,
) {
    *cmd = LegCommand::zero_torque();
    let (w, dw) = smooth_ramp(s);
    let moving = s < 1.0 && duration_s > 0.0;
    for i in 0..NUM_JOINTS {
        cmd.q_des_rad[i] = from[i] + w * (to[i] - from[i]);
        cmd.qd_des_rad_s[i] = if moving {
            dw / duration_s * (to[i] - from[i])
        } else {
            0.0
        };
    }
}
