//! Passive: zero torque on every joint (upstream mode 0). Leaves to stand-up once the inputs have
//! been fresh and finite and the body upright for `passive_settle_s`, unless too many faults have
//! happened (then it stays passive, the safe rest state, and says so), or unless passive was
//! requested (upstream's `control_mode` 0): then it stays until a stand request.
use super::fsm::{Ctx, Step};
use super::safety::AttitudeRef;
use super::{Detail, LegCommand, StateId, TickInput};

#[derive(Clone, Copy, Debug, Default)]
pub struct Passive {
    good_since_s: Option<f64>,
    /// Entered by request: no stand-up by itself.
    held: bool,
}

impl Passive {
    pub fn enter() -> Self {
        Self {
            good_since_s: None,
            held: false,
        }
    }

    /// Passive by request: stays until a stand request.
    pub fn held() -> Self {
        Self {
            good_since_s: None,
            held: true,
        }
    }

    pub(crate) fn run(&mut self, ctx: &Ctx, input: &TickInput, cmd: &mut LegCommand) -> Step {
        *cmd = LegCommand::zero_torque();
        if ctx.faults >= ctx.cfg.max_faults {
            return Step::stay(Detail::TooManyFaults { faults: ctx.faults });
        }
        if self.held {
            return Step::stay(Detail::PassiveHeld);
        }
        let waiting = if !ctx.inputs_fresh {
            Some("fresh leg_control_data and state_estimator")
        } else if !super::safety::within(ctx.tilt_rad, ctx.cfg.tilt_limit_rad) {
            Some("the body to be upright")
        } else {
            None
        };
        if let Some(reason) = waiting {
            self.good_since_s = None;
            return Step::stay(Detail::PassiveWaiting { reason });
        }
        let since = *self.good_since_s.get_or_insert(input.t_s);
        let remaining_s = ctx.cfg.passive_settle_s - (input.t_s - since);
        if remaining_s <= 0.0 {
            Step::go(StateId::StandUp)
        } else {
            Step::stay(Detail::PassiveSettling { remaining_s })
        }
    }

    pub fn attitude_reference(&self) -> AttitudeRef {
        AttitudeRef::None
    }
}
