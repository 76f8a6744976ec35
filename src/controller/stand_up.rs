//! Stand up, in two parts. The fold: a smooth (cosine) ramp from the joint angles measured on
//! entry to the fold posture (`fold_q_rad`) over `fold_s`, then a hold of `fold_hold_s` with a
//! quarter of the stand gains' kp, so that the trunk rests on the ground and the feet hang free
//! of it. The rise: a ramp from there to the robot's stand posture over `stand_up_s`, with
//! gravity feed-forward growing along it. Leaves to stand when the rise ends. Entered from passive
//! and, as the recovery stand, after a landing (`recovery_stand_after_landing`).
//!
//! Why the fold: a robot rises on the feet that friction holds where they touched. Risen from a
//! collapsed passive robot without it, the feet stood 2.5 cm inside the stand posture's; after a
//! landing, where the touchdown left them, 1-2 cm wider fore and aft. A flip turns on the lever
//! arm of the pair that pushes last, so each start flipped differently (docs/controller.md, "A
//! jump after a landing"). Folded first, every rise starts from the same posture with its feet
//! off the ground, and every jump from the same stance.
//!
//! A robot lying collapsed may have joints beyond the description's limits (a folded knee at 3.4
//! rad): the ramp starts there anyway (no step), the joint-limit check is off in this state, and
//! the final guard lets q_des lie between that start and the limits.
use super::fsm::{Ctx, Step};
use super::safety::AttitudeRef;
use super::{smooth_ramp, Detail, LegCommand, StateId, TickInput, NUM_JOINTS};

#[derive(Clone, Copy, Debug)]
pub struct StandUp {
    q_start_rad: [f64; NUM_JOINTS],
    t0_s: f64,
    /// The fold posture of every leg, inside the robot's limits (once, at entry).
    fold_rad: [f64; NUM_JOINTS],
    /// Entered after a landing (the recovery stand): the stand after it says done.
    pub after_jump: bool,
}

impl StandUp {
    pub(crate) fn enter(ctx: &Ctx, input: &TickInput, after_jump: bool) -> Self {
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
            fold_rad: ctx
                .bounds
                .clamp_q(&std::array::from_fn(|i| ctx.cfg.fold_q_rad[i % 3])),
            after_jump,
        }
    }

    pub(crate) fn run(&mut self, ctx: &Ctx, input: &TickInput, cmd: &mut LegCommand) -> Step {
        let cfg = ctx.cfg;
        let t = input.t_s - self.t0_s;
        let (fold_s, hold_s) = if cfg.fold_s > 0.0 {
            (cfg.fold_s, cfg.fold_hold_s)
        } else {
            (0.0, 0.0)
        };
        let total = fold_s + hold_s + cfg.stand_up_s;
        let fraction = (t / total).clamp(0.0, 1.0);
        if t < fold_s {
            ramp_command(&self.q_start_rad, &self.fold_rad, t / fold_s, fold_s, cmd);
            cfg.stand_gains.apply(cmd);
            return Step::stay(Detail::StandingUp { fraction });
        }
        if t < fold_s + hold_s {
            ramp_command(&self.fold_rad, &self.fold_rad, 1.0, hold_s, cmd);
            cfg.stand_gains.apply(cmd);
            // Soft, so that the feet settle where the unloaded legs put them.
            for kp in &mut cmd.kp_joint_n_m_rad {
                *kp *= 0.25;
            }
            return Step::stay(Detail::StandingUp { fraction });
        }
        let from = if fold_s > 0.0 {
            self.fold_rad
        } else {
            self.q_start_rad
        };
        let s = (t - fold_s - hold_s) / cfg.stand_up_s;
        ramp_command(&from, &ctx.stand_q_rad, s, cfg.stand_up_s, cmd);
        cfg.stand_gains.apply(cmd);
        let (w, _) = smooth_ramp(s);
        let q = cmd.q_des_rad;
        super::stand::gravity_feed_forward(ctx, &q, w, &mut cmd.tau_ff_n_m);
        if s >= 1.0 {
            Step::go(StateId::Stand)
        } else {
            Step::stay(Detail::StandingUp { fraction })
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
