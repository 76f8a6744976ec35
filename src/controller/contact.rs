//! Which feet are on the ground, from what a robot measures: a foot is down when it is near the
//! ground it should land on (the state estimate's height plus the leg's kinematics, within
//! `contact_height_m` and the foot radius) and the drives' torques imply a ground force on it of at
//! least `contact_force_n` (`body_control::estimated_vertical_grf_n`). The height alone would trust
//! an estimator that drifts in flight; the force alone fires on a swing leg's own inertia.
use super::body_control::estimated_vertical_grf_n;
use super::fsm::Ctx;
use super::TickInput;
use crate::robot::NUM_LEGS;
use nalgebra::Vector3;

/// The feet that are down, with the ground at height `ground_z_m` (world).
pub(crate) fn feet_down(ctx: &Ctx, input: &TickInput, ground_z_m: f64) -> [bool; NUM_LEGS] {
    let force = estimated_vertical_grf_n(ctx.kin, &input.leg, &ctx.rot);
    std::array::from_fn(|leg| {
        let o = leg * 3;
        let p = &input.leg.foot_pos_hip_m;
        let piv = &ctx.pivots_body_m[leg];
        let p_body = Vector3::new(piv[0] + p[o], piv[1] + p[o + 1], piv[2] + p[o + 2]);
        let z = input.est.pos_world_m[2] + (ctx.rot * p_body).z - ground_z_m;
        let near = z <= ctx.cfg.contact_height_m + ctx.foot_radius_m;
        let loaded = ctx.cfg.contact_force_n <= 0.0 || force[leg] >= ctx.cfg.contact_force_n;
        near && loaded
    })
}

/// How many of `feet` are down.
pub(crate) fn count(feet: &[bool; NUM_LEGS]) -> u8 {
    feet.iter().filter(|&&d| d).count() as u8
}
