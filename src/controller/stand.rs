//! Stand: hold the robot's stand posture with joint PD and gravity feed-forward (each foot pushes
//! the ground with a quarter of the weight). Entered from stand-up (after a landing too: the
//! recovery stand), from a cancelled crouch, and straight after a landing when
//! `recovery_stand_after_landing` is off, it first ramps from the last commanded posture to the
//! stand posture over `stand_ramp_s` (straight after a landing from the measured angles). It is the rest state: it leaves on an accepted jump request (to crouch) or on a
//! fault (watchdog, limits, attitude).
use super::fsm::{Ctx, Step};
use super::safety::AttitudeRef;
use super::stand_up::ramp_command;
use super::{Detail, LegCommand, TickInput, NUM_JOINTS};
use nalgebra::Vector3;

#[derive(Clone, Copy, Debug)]
pub struct Stand {
    q_from_rad: [f64; NUM_JOINTS],
    t0_s: f64,
    /// Entered after a landing: the status says done.
    pub after_jump: bool,
}

impl Stand {
    pub(crate) fn enter(
        ctx: &Ctx,
        input: &TickInput,
        last_q_des: &[f64; NUM_JOINTS],
        after_jump: bool,
    ) -> Self {
        Self {
            q_from_rad: ctx.bounds.clamp_q(last_q_des),
            t0_s: input.t_s,
            after_jump,
        }
    }

    pub(crate) fn run(&mut self, ctx: &Ctx, input: &TickInput, cmd: &mut LegCommand) -> Step {
        let duration = ctx.cfg.stand_ramp_s;
        let s = if duration > 0.0 {
            (input.t_s - self.t0_s) / duration
        } else {
            1.0
        };
        ramp_command(&self.q_from_rad, &ctx.stand_q_rad, s, duration, cmd);
        ctx.cfg.stand_gains.apply(cmd);
        let q = cmd.q_des_rad;
        gravity_feed_forward(ctx, &q, 1.0, &mut cmd.tau_ff_n_m);
        Step::stay(if self.after_jump {
            Detail::Done
        } else {
            Detail::Standing
        })
    }

    pub(crate) fn attitude_reference(&self, ctx: &Ctx) -> AttitudeRef {
        AttitudeRef::Upright {
            limit_rad: ctx.cfg.tilt_limit_rad,
        }
    }
}

/// Joint torques with which each foot pushes the ground with `scale` times a quarter of the robot's
/// weight (straight down in the world), at the joint angles `q`: tau = J^T f.
pub(crate) fn gravity_feed_forward(
    ctx: &Ctx,
    q: &[f64; NUM_JOINTS],
    scale: f64,
    tau: &mut [f64; NUM_JOINTS],
) {
    if !ctx.cfg.gravity_feed_forward {
        return;
    }
    let f_world = Vector3::new(0.0, 0.0, -scale * ctx.weight_per_foot_n);
    let f_hip = ctx.rot.inverse() * f_world;
    for leg in 0..4 {
        let o = leg * 3;
        let ql = Vector3::new(q[o], q[o + 1], q[o + 2]);
        let t = ctx.kin.joint_torque_from_foot_force(leg, &ql, &f_hip);
        for j in 0..3 {
            tau[o + j] += t[j];
        }
    }
}
