//! Fault: entered from any state by a safety check; the status names the reason. Two modes: zero
//! torque when an input or the computed command is not finite (damping needs a trusted velocity),
//! joint damping (`kd = fault_kd`, no stiffness, no feed-forward) for every other fault, so that a
//! robot that trips mid-air is braked rather than dropped limp. Leaves to passive after
//! `fault_hold_s`.
use super::fsm::{Ctx, Step};
use super::safety::AttitudeRef;
use super::{Detail, FaultCode, LegCommand, StateId, TickInput, NUM_JOINTS};

#[derive(Clone, Copy, Debug)]
pub struct Fault {
    t0_s: f64,
    pub zero_torque: bool,
    pub code: FaultCode,
    pub detail: Detail,
    q_hold_rad: [f64; NUM_JOINTS],
}

impl Fault {
    pub(crate) fn enter(
        input: &TickInput,
        code: FaultCode,
        detail: Detail,
        zero_torque: bool,
        last_good_q: &[f64; NUM_JOINTS],
    ) -> Self {
        Self {
            t0_s: input.t_s,
            zero_torque,
            code,
            detail,
            q_hold_rad: *last_good_q,
        }
    }

    pub(crate) fn run(&mut self, ctx: &Ctx, input: &TickInput, cmd: &mut LegCommand) -> Step {
        *cmd = LegCommand::zero_torque();
        if !self.zero_torque {
            // q_des is irrelevant with kp = 0; it is the last finite measurement for telemetry.
            cmd.q_des_rad = self.q_hold_rad;
            for i in 0..NUM_JOINTS {
                cmd.kd_joint_n_m_s_rad[i] = ctx.cfg.fault_kd[i % 3];
            }
        }
        // A non-finite clock cannot time the hold: wait for a finite one.
        if input.t_s.is_finite() && input.t_s - self.t0_s >= ctx.cfg.fault_hold_s {
            return Step::go(StateId::Passive);
        }
        Step::stay(self.detail)
    }

    /// A non-finite input again: zero torque, and the hold starts over (the fault lasts while the
    /// inputs are bad, so it never times out into passive on a NaN).
    pub(crate) fn renew_zero_torque(&mut self, t_s: f64, code: FaultCode, detail: Detail) {
        self.zero_torque = true;
        self.code = code;
        self.detail = detail;
        self.t0_s = t_s;
    }

    pub fn attitude_reference(&self) -> AttitudeRef {
        AttitudeRef::None
    }
}
