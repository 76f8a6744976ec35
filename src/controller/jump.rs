//! Jump: playback of the trajectory. Every tick samples it at the time since entry (linear
//! interpolation between frames, so any control rate works) and sends joint PD plus the
//! trajectory's feed-forward torque. Leaves to landing at the trajectory's end, or earlier when a
//! touchdown is detected: after at least `min_flight_s` of planned flight (no planned contact), at
//! least `contact_min_feet` feet within `contact_height_m` of the ground (foot height from the state
//! estimate and the leg kinematics). The safety checks stay on: the body attitude is compared with
//! the planned one, turned to the heading measured at entry.
use super::fsm::{Ctx, Step};
use super::playable::PlaybackSample;
use super::safety::AttitudeRef;
use super::{Detail, LegCommand, StateId, TickInput};
use nalgebra::{Rotation3, Vector3};

#[derive(Clone, Copy, Debug)]
pub struct Jump {
    pub t0_s: f64,
    /// Turns the plan's start frame to the measured heading.
    pub heading: Rotation3<f64>,
    flight_s: f64,
    t_prev_s: f64,
    pub sample: PlaybackSample,
    pub t_play_s: f64,
    /// Set when leaving: touchdown detected (else the trajectory ended) and the feet down then.
    pub by_contact: bool,
    pub feet_down: u8,
}

impl Jump {
    pub(crate) fn enter(ctx: &Ctx, input: &TickInput) -> Self {
        let mut sample = PlaybackSample::default();
        if let Some(p) = ctx.playable {
            p.sample(0.0, &mut sample);
        }
        let yaw = |r: &Rotation3<f64>| {
            let x = r * Vector3::x();
            x.y.atan2(x.x)
        };
        let heading = Rotation3::from_axis_angle(
            &Vector3::z_axis(),
            yaw(&ctx.rot) - yaw(&sample.rot_world_body),
        );
        Self {
            t0_s: input.t_s,
            heading,
            flight_s: 0.0,
            t_prev_s: input.t_s,
            sample,
            t_play_s: 0.0,
            by_contact: false,
            feet_down: 0,
        }
    }

    /// Feet within `contact_height_m` (plus the foot radius) of the ground, z = 0.
    pub(crate) fn feet_down(ctx: &Ctx, input: &TickInput) -> u8 {
        let mut n = 0;
        for leg in 0..4 {
            let o = leg * 3;
            let p = &input.leg.foot_pos_hip_m;
            let piv = &ctx.pivots_body_m[leg];
            let p_body = Vector3::new(piv[0] + p[o], piv[1] + p[o + 1], piv[2] + p[o + 2]);
            let z = input.est.pos_world_m[2] + (ctx.rot * p_body).z;
            if z <= ctx.cfg.contact_height_m + ctx.foot_radius_m {
                n += 1;
            }
        }
        n
    }

    pub(crate) fn run(&mut self, ctx: &Ctx, input: &TickInput, cmd: &mut LegCommand) -> Step {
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
        ctx.cfg.jump_gains.apply(cmd);

        let dt = (input.t_s - self.t_prev_s).max(0.0);
        self.t_prev_s = input.t_s;
        if self.sample.contact.iter().any(|&c| c) {
            self.flight_s = 0.0;
        } else {
            self.flight_s += dt;
        }
        self.feet_down = Self::feet_down(ctx, input);
        if self.flight_s >= ctx.cfg.min_flight_s && self.feet_down >= ctx.cfg.contact_min_feet {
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

    /// Planned attitude of this tick in the measured heading.
    pub fn planned_rot(&self) -> Rotation3<f64> {
        self.heading * self.sample.rot_world_body
    }

    pub(crate) fn attitude_reference(&self, ctx: &Ctx) -> AttitudeRef {
        AttitudeRef::Planned {
            rot: self.planned_rot(),
            limit_rad: ctx.cfg.attitude_tol_rad,
        }
    }

    /// Planned flight now (no planned contact).
    pub fn in_planned_flight(&self) -> bool {
        !self.sample.contact.iter().any(|&c| c)
    }
}
