//! The phases and the body's motion: a decoded design (`Plan`: phase times and the force, CoM and
//! angle polynomials of four feet, two feet, ballistic flight) and the body at any instant of it,
//! with the ground reaction force on each foot (docs/formulation.md).
use super::design::{AllFeetDesign, DesignKind, PlanarDesign, YawDesign};
use super::flight::FlightTurn;
use super::{JumpProblem, HEIGHT_RESOLUTION_M};
use crate::planner::grf::{linear_force, position_from_force, quadratic_force, Move1d, Poly};
use crate::planner::task::MotionPlane;
use crate::robot::{GRAVITY_M_S2, NUM_LEGS};
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// The phase a sample belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    FourFeet,
    TwoFeet,
    Flight,
    Landing,
}

/// The body at one instant, from the plan alone (no leg kinematics).
#[derive(Clone, Copy, Debug)]
pub struct BodySample {
    pub phase: Phase,
    pub com_pos_world: Vector3<f64>,
    pub com_vel_world: Vector3<f64>,
    /// Planar angle about the motion axis (unwrapped), rad, and its rate, rad/s.
    pub theta_rad: f64,
    pub omega_rad_s: f64,
    pub rot_world_body: Rotation3<f64>,
    pub omega_body: Vector3<f64>,
    /// Ground reaction force on each foot, world frame, N (zero when not in contact).
    pub grf_world: [Vector3<f64>; NUM_LEGS],
    pub contact: [bool; NUM_LEGS],
}

/// A decoded design vector: phase times and force/trajectory polynomials.
#[derive(Clone, Copy, Debug, Default)]
pub struct Plan {
    /// End of the four-feet phase, end of the two-feet phase (takeoff), touchdown, s.
    pub t1: f64,
    pub t2: f64,
    pub t3: f64,
    /// Four-feet phase: net force along s, z and net moment about the axis (linear), and the
    /// resulting CoM and angle polynomials with their derivatives.
    pub f1_s: Poly,
    pub f1_z: Poly,
    pub tau1: Poly,
    pub c1_s: Poly,
    pub c1_z: Poly,
    pub th1: Poly,
    pub v1_s: Poly,
    pub v1_z: Poly,
    pub om1: Poly,
    /// Two-feet phase (local time t - t1): the pair's force (quadratic), CoM, angle.
    pub f2_s: Poly,
    pub f2_z: Poly,
    pub c2_s: Poly,
    pub c2_z: Poly,
    pub th2: Poly,
    pub v2_s: Poly,
    pub v2_z: Poly,
    pub om2: Poly,
    /// Takeoff state.
    pub s_to: f64,
    pub z_to: f64,
    pub vs_to: f64,
    pub vz_to: f64,
    pub th_to: f64,
    pub om_to: f64,
    /// The trunk's mean rate in flight, rad/s: its turn over the planned swing (`flight_turn`)
    /// over the flight time. The body's flight turns at this rate; the robot's trunk turns faster
    /// as its legs fold in and slower as they reach out, and arrives at the same angle.
    pub om_flight: f64,
    /// With held feet, the inertia about the axis the four-feet and the two-feet phase turn the
    /// trunk against, kg m^2 (`None`: the rigid body's).
    pub held_feet_inertia_kg_m2: Option<[f64; 2]>,
    /// The flight's turn of the trunk per lift-off momentum and the swing's share of it, from the
    /// whole robot (`JumpProblem::flight_turn`; `None` where a leg could not reach, and the
    /// flight then turns the rigid body).
    pub flight_turn: Option<FlightTurn>,
    pub tuck: f64,
    /// CoM height of the start crouch, m.
    pub h0: f64,
    /// Stance foot positions, world, m (under the hips, shifted by the foot offsets).
    pub foot_world: [Vector3<f64>; NUM_LEGS],
    /// Landing attitude error, rad, and missing height if the flight never reaches the landing
    /// height, m.
    pub landing_angle_err_rad: f64,
    pub landing_height_short_m: f64,
}

fn rot_about(plane: MotionPlane, theta: f64) -> Rotation3<f64> {
    let (s, c) = theta.sin_cos();
    let m = match plane {
        // Pitch about +y.
        MotionPlane::Sagittal => Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c),
        // The planar angle is about -x: R_x(-theta).
        MotionPlane::Lateral => Matrix3::new(1.0, 0.0, 0.0, 0.0, c, s, 0.0, -s, c),
        MotionPlane::Yaw => Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
    };
    Rotation3::from_matrix_unchecked(m)
}

impl JumpProblem {
    /// Decodes a design vector into `plan` (landing levels included). Returns false if a
    /// phase duration is not positive (never within bounds) or `x` is not of the problem's
    /// length.
    pub fn decode(&self, x: &[f64], plan: &mut Plan) -> bool {
        match self.design {
            DesignKind::Planar | DesignKind::Flip => {
                PlanarDesign::from_slice(x).is_some_and(|d| self.decode_planar(&d, plan))
            }
            DesignKind::AllFeet => {
                AllFeetDesign::from_slice(x).is_some_and(|d| self.decode_all_feet(&d, plan))
            }
            DesignKind::Yaw => YawDesign::from_slice(x).is_some_and(|d| self.decode_yaw(&d, plan)),
        }
    }

    /// [`Self::decode`] for the yaw spin: one four-feet push, the vertical force and the yaw
    /// moment linear in time, then flight.
    fn decode_yaw(&self, d: &YawDesign, plan: &mut Plan) -> bool {
        let g = GRAVITY_M_S2;
        let m = self.mass_kg;
        let ia = self.inertia_axis_kg_m2;
        let YawDesign {
            four_feet_duration_s: d1,
            z_takeoff_m: z1,
            vz_takeoff_m_s: vz1,
            yaw_takeoff_rad: psi1,
            tuck,
            start_height_m: h0,
        } = *d;
        plan.h0 = h0;
        plan.held_feet_inertia_kg_m2 = None;
        plan.flight_turn = None;
        plan.foot_world = self.foot_stance_world;
        if d1 <= 0.0 {
            return false;
        }
        plan.t1 = d1;
        plan.t2 = d1;
        plan.f1_z = linear_from_rest(m, -g, d1, h0, z1, vz1);
        plan.c1_z = position_from_force(&plan.f1_z, m, -g, h0, 0.0);
        plan.f1_s = Poly::ZERO;
        plan.c1_s = Poly::ZERO;
        let Some(tf) = self.flight_to_landing(plan, z1, vz1) else {
            return true;
        };
        plan.t3 = d1 + tf;
        plan.tuck = tuck;
        // The flight's turn needs the lift-off momentum the whole robot's flight turns it by.
        let turn = self.theta_target_rad - psi1;
        let lift = self.pose_sample(0.0, z1, psi1);
        plan.flight_turn = self.flight_turn(plan, &lift, &lift, &self.touchdown_pose());
        let om1 = plan
            .flight_turn
            .map_or(turn / tf, |ft| ft.momentum_for(turn) / ia);
        plan.tau1 = linear_from_rest(ia, 0.0, d1, 0.0, psi1, om1);
        plan.th1 = position_from_force(&plan.tau1, ia, 0.0, 0.0, 0.0);
        plan.v1_s = Poly::ZERO;
        plan.v1_z = plan.c1_z.derivative();
        plan.om1 = plan.th1.derivative();
        plan.s_to = 0.0;
        plan.z_to = z1;
        plan.vs_to = 0.0;
        plan.vz_to = vz1;
        plan.th_to = psi1;
        plan.om_to = om1;
        plan.om_flight = plan.flight_turn.map_or(om1, |_| turn / tf);
        plan.landing_angle_err_rad = (psi1 + plan.om_flight * tf - self.theta_target_rad).abs();
        true
    }

    /// [`Self::decode`] for [`Takeoff::LastPair`]: four feet (net wrench linear in time), two
    /// feet (the last pair's force quadratic in time, the angle following by integration), then
    /// flight.
    fn decode_planar(&self, d: &PlanarDesign, plan: &mut Plan) -> bool {
        let g = GRAVITY_M_S2;
        let m = self.mass_kg;
        let ia = self.inertia_axis_kg_m2;
        let PlanarDesign {
            four_feet_duration_s: d1,
            two_feet_duration_s: d2,
            s_t1_m: s1,
            z_t1_m: z1,
            theta_t1_rad,
            vs_t1_m_s: vs1,
            vz_t1_m_s: vz1,
            omega_t1_rad_s: om1,
            s_takeoff_m: s2,
            z_takeoff_m: z2,
            vz_takeoff_m_s: vz2,
            fz_takeoff_pair_n: fz_end,
            friction_ratio_takeoff: kappa,
            tuck,
            start_height_m: h0,
            foot_offset_last_pair_m,
            foot_offset_first_pair_m,
        } = *d;
        // A flip's slot holds the fraction theta_t1 / (omega_t1 t1) (see `PlanarDesign`).
        let th1 = if self.design == DesignKind::Flip {
            theta_t1_rad * om1 * d1
        } else {
            theta_t1_rad
        };
        plan.h0 = h0;
        plan.flight_turn = None;
        self.place_feet(plan, foot_offset_last_pair_m, foot_offset_first_pair_m);
        if d1 <= 0.0 || d2 <= 0.0 {
            return false;
        }
        plan.t1 = d1;
        plan.t2 = d1 + d2;
        plan.tuck = tuck;
        // Four feet: the net planar wrench is linear; each coordinate is a 2x2 solve.
        plan.f1_s = linear_from_rest(m, 0.0, d1, 0.0, s1, vs1);
        plan.f1_z = linear_from_rest(m, -g, d1, h0, z1, vz1);
        // The inertia the ground's moment turns the trunk against: the rigid body's, or with
        // held feet the whole robot's with the stance feet held (four, then the last pair), at
        // the pose the four-feet phase ends in.
        plan.held_feet_inertia_kg_m2 = None;
        if self.held_feet_stance {
            let pose = self.pose_sample(s1, z1, th1);
            plan.held_feet_inertia_kg_m2 =
                self.held_feet_inertias(plan, &pose).map(|(a, b)| [a, b]);
        }
        let [ia1, ia2] = plan.held_feet_inertia_kg_m2.unwrap_or([ia, ia]);
        plan.tau1 = linear_from_rest(ia1, 0.0, d1, 0.0, th1, om1);
        self.four_feet_motion(plan, h0, ia1);
        // Flight time from the takeoff height and vertical speed to the landing height; the
        // takeoff speed along the travel axis then lands the CoM exactly on the target.
        let Some(tf) = self.flight_to_landing(plan, z2, vz2) else {
            return true;
        };
        let vs2 = (self.s_target_m - s2) / tf;
        // Two feet: quadratic pair force with its takeoff value given.
        plan.f2_s = quadratic_force(
            m,
            0.0,
            d2,
            Move1d {
                p0: s1,
                v0: vs1,
                p1: s2,
                v1: vs2,
            },
            kappa * fz_end,
        );
        plan.f2_z = quadratic_force(
            m,
            -g,
            d2,
            Move1d {
                p0: z1,
                v0: vz1,
                p1: z2,
                v1: vz2,
            },
            fz_end,
        );
        plan.c2_s = position_from_force(&plan.f2_s, m, 0.0, s1, vs1);
        plan.c2_z = position_from_force(&plan.f2_z, m, -g, z1, vz1);
        plan.v2_s = plan.c2_s.derivative();
        plan.v2_z = plan.c2_z.derivative();
        // Moment about the axis of the pair force at the pair's feet: r_z f_s - r_s f_z, with
        // r = foot - CoM; the pitch follows by integration (not imposed: one contact line is
        // underactuated in pitch).
        let s_foot = self.plan_s(plan, self.last_pair[0]);
        let r_z = plan.c2_z.scale(-1.0);
        let r_s = Poly::from_coeffs(&[s_foot]).add(&plan.c2_s.scale(-1.0));
        let tau2 = r_z.mul(&plan.f2_s).add(&r_s.mul(&plan.f2_z).scale(-1.0));
        // The first pair's joints stop as it lifts at t1, and the momentum it carried turns the
        // trunk with the last pair's inertia.
        plan.om2 = tau2.scale(1.0 / ia2).integral(om1 * ia1 / ia2);
        plan.th2 = plan.om2.integral(th1);
        plan.s_to = s2;
        plan.z_to = z2;
        plan.vs_to = vs2;
        plan.vz_to = vz2;
        plan.th_to = plan.th2.eval(d2);
        plan.om_to = plan.om2.eval(d2);
        plan.t3 = plan.t2 + tf;
        // In flight the momentum the last phase leaves with is conserved, and the trunk turns by
        // what the legs' swing leaves it (the rigid body's inertia where a leg cannot reach).
        let l_to = plan.om_to * ia2;
        plan.om_flight = l_to / ia;
        let (first_lift, last_lift) = (self.body_at(plan, plan.t1), self.body_at(plan, plan.t2));
        plan.flight_turn = self.flight_turn(plan, &first_lift, &last_lift, &self.touchdown_pose());
        if let Some(ft) = plan.flight_turn {
            plan.om_flight = ft.turn_rad(l_to) / tf;
        }
        plan.landing_angle_err_rad =
            (plan.th_to + plan.om_flight * tf - self.theta_target_rad).abs();
        true
    }

    /// The ballistic flight from a takeoff at height `z` rising at `vz` to the landing height:
    /// its duration, or `None` when the apex stays below (the missing height goes into
    /// `plan.landing_height_short_m`, the landing level).
    fn flight_to_landing(&self, plan: &mut Plan, z: f64, vz: f64) -> Option<f64> {
        match flight_time(z, vz, self.land_height_m + self.task.dz_m) {
            Ok(tf) => {
                plan.landing_height_short_m = 0.0;
                Some(tf)
            }
            Err(short) => {
                plan.landing_height_short_m = short;
                plan.landing_angle_err_rad = 0.0;
                None
            }
        }
    }

    /// Places the stance feet of a planar plan by the foot offsets of the last and first pair.
    fn place_feet(&self, plan: &mut Plan, off_last: f64, off_first: f64) {
        plan.foot_world = self.foot_stance_world;
        let axis = if self.plane == MotionPlane::Lateral {
            1
        } else {
            0
        };
        for (pair, off) in [(self.last_pair, off_last), (self.first_pair, off_first)] {
            for leg in pair {
                // Lateral: positive offsets widen the stance (outward of each side).
                let sign = if axis == 1 {
                    crate::robot::side_sign(leg)
                } else {
                    1.0
                };
                plan.foot_world[leg][axis] += sign * off;
            }
        }
    }

    /// The CoM and angle of the four-feet phase from rest at (0, h0, 0) under its net wrench.
    fn four_feet_motion(&self, plan: &mut Plan, h0: f64, ia: f64) {
        let m = self.mass_kg;
        plan.c1_s = position_from_force(&plan.f1_s, m, 0.0, 0.0, 0.0);
        plan.c1_z = position_from_force(&plan.f1_z, m, -GRAVITY_M_S2, h0, 0.0);
        plan.th1 = position_from_force(&plan.tau1, ia, 0.0, 0.0, 0.0);
        plan.v1_s = plan.c1_s.derivative();
        plan.v1_z = plan.c1_z.derivative();
        plan.om1 = plan.th1.derivative();
    }

    /// [`Self::decode`] for [`Takeoff::AllFeet`]: one four-feet push from rest to the takeoff
    /// state, the net wrench quadratic in time with its takeoff values given (docs/formulation.md
    /// section 3), then flight. Both contact lines stay down, so the angle is imposed like the
    /// CoM: the takeoff angle is a design variable and the takeoff rate lands on the target angle.
    fn decode_all_feet(&self, d: &AllFeetDesign, plan: &mut Plan) -> bool {
        let g = GRAVITY_M_S2;
        let m = self.mass_kg;
        let ia = self.inertia_axis_kg_m2;
        let AllFeetDesign {
            four_feet_duration_s: d1,
            s_takeoff_m: s2,
            z_takeoff_m: z2,
            theta_takeoff_rad: th2,
            vz_takeoff_m_s: vz2,
            fz_takeoff_n: fz_end,
            friction_ratio_takeoff: kappa,
            last_pair_share_takeoff: share,
            tuck,
            start_height_m: h0,
            foot_offset_last_pair_m,
            foot_offset_first_pair_m,
        } = *d;
        plan.h0 = h0;
        plan.held_feet_inertia_kg_m2 = None;
        plan.flight_turn = None;
        self.place_feet(plan, foot_offset_last_pair_m, foot_offset_first_pair_m);
        if d1 <= 0.0 {
            return false;
        }
        plan.t1 = d1;
        plan.t2 = d1;
        plan.tuck = tuck;
        plan.f2_s = Poly::ZERO;
        plan.f2_z = Poly::ZERO;
        let Some(tf) = self.flight_to_landing(plan, z2, vz2) else {
            return true;
        };
        let vs2 = (self.s_target_m - s2) / tf;
        // The flight rate that lands the target angle; with held feet the push turns the trunk
        // against the four held feet's inertia (at the takeoff pose, where the push ends), and the
        // momentum it leaves with is the flight's, so the trunk leaves faster than it flies.
        let turn = self.theta_target_rad - th2;
        let om_flight = turn / tf;
        let pose = self.pose_sample(s2, z2, th2);
        if self.held_feet_stance {
            plan.held_feet_inertia_kg_m2 = self
                .held_feet_inertias(plan, &pose)
                .map(|(all, _)| [all, all]);
        }
        let ia1 = plan.held_feet_inertia_kg_m2.map_or(ia, |h| h[0]);
        // The momentum that turns the whole robot's flight by `turn` over the planned swing (the
        // rigid body's where a leg cannot reach).
        plan.t3 = d1 + tf;
        plan.flight_turn = self.flight_turn(plan, &pose, &pose, &self.touchdown_pose());
        let l_to = plan
            .flight_turn
            .map_or(om_flight * ia, |ft| ft.momentum_for(turn));
        let om2 = l_to / ia1;
        let fs_end = kappa * fz_end;
        plan.f1_s = quadratic_force(
            m,
            0.0,
            d1,
            Move1d {
                p0: 0.0,
                v0: 0.0,
                p1: s2,
                v1: vs2,
            },
            fs_end,
        );
        plan.f1_z = quadratic_force(
            m,
            -g,
            d1,
            Move1d {
                p0: h0,
                v0: 0.0,
                p1: z2,
                v1: vz2,
            },
            fz_end,
        );
        // The takeoff moment that gives the last pair `share` of the vertical force: the inverse
        // of the split in `body_at` at the takeoff state.
        let ra = self.plan_s(plan, self.last_pair[0]) - s2;
        let rb = self.plan_s(plan, self.first_pair[0]) - s2;
        let fza = share * fz_end;
        let tau_end = -(fza * (ra - rb) + rb * fz_end) - z2 * fs_end;
        plan.tau1 = quadratic_force(
            ia1,
            0.0,
            d1,
            Move1d {
                p0: 0.0,
                v0: 0.0,
                p1: th2,
                v1: om2,
            },
            tau_end,
        );
        self.four_feet_motion(plan, h0, ia1);
        plan.s_to = s2;
        plan.z_to = z2;
        plan.vs_to = vs2;
        plan.vz_to = vz2;
        plan.th_to = th2;
        plan.om_to = om2;
        plan.om_flight = om_flight;
        plan.landing_angle_err_rad = (th2 + om_flight * tf - self.theta_target_rad).abs();
        true
    }

    /// The body at rest at planar position (`s`, `z`) and angle `th`.
    fn pose_sample(&self, s: f64, z: f64, th: f64) -> BodySample {
        let zero = Vector3::zeros();
        BodySample {
            phase: Phase::FourFeet,
            com_pos_world: self.planar_pos(s, z),
            com_vel_world: zero,
            theta_rad: th,
            omega_rad_s: 0.0,
            rot_world_body: rot_about(self.plane, th),
            omega_body: zero,
            grf_world: [zero; NUM_LEGS],
            contact: [true; NUM_LEGS],
        }
    }

    /// The body at the touchdown a plan aims at: on the target, at the landing height and the
    /// target angle (a plan that meets the landing levels touches down there within their
    /// tolerances).
    pub(super) fn touchdown_pose(&self) -> BodySample {
        self.pose_sample(
            self.s_target_m,
            self.land_height_m + self.task.dz_m,
            self.theta_target_rad,
        )
    }

    /// `body` without the plan's aim: the pose the closed loop is expected to reach when an aimed
    /// plan commands `body` (refinement aims a plan by the error the robot made; the robot then
    /// arrives on the task's target, not on the aimed point).
    pub(super) fn unaimed(&self, body: &BodySample) -> BodySample {
        if self.aim.is_zero() {
            return *body;
        }
        let s = self.travel_coord(&body.com_pos_world) - self.aim.travel_m;
        self.pose_sample(
            s,
            body.com_pos_world[2],
            body.theta_rad - self.aim.rotation_rad,
        )
    }

    /// The body at time `t` (0 <= t <= t3).
    pub fn body_at(&self, plan: &Plan, t: f64) -> BodySample {
        let zero = Vector3::zeros();
        let mut grf = [zero; NUM_LEGS];
        let mut contact = [false; NUM_LEGS];
        let (phase, s, z, vs, vz, th, om);
        if t < plan.t1 {
            phase = Phase::FourFeet;
            s = plan.c1_s.eval(t);
            z = plan.c1_z.eval(t);
            vs = plan.v1_s.eval(t);
            vz = plan.v1_z.eval(t);
            th = plan.th1.eval(t);
            om = plan.om1.eval(t);
            contact = [true; NUM_LEGS];
            let fs = plan.f1_s.eval(t);
            let fz = plan.f1_z.eval(t);
            let tau = plan.tau1.eval(t);
            if self.plane == MotionPlane::Yaw {
                for (leg, f) in grf.iter_mut().enumerate() {
                    let r = plan.foot_world[leg];
                    let rh = r[0].hypot(r[1]);
                    let ft = tau / (4.0 * rh);
                    *f = Vector3::new(-r[1] / rh * ft, r[0] / rh * ft, fz / 4.0);
                }
            } else {
                // Split the net wrench between the pairs: vertical split from the moment, the
                // horizontal force in proportion to the vertical (equal friction ratio).
                let (a, b) = (self.last_pair[0], self.first_pair[0]);
                let ra = self.plan_s(plan, a) - s;
                let rb = self.plan_s(plan, b) - s;
                let mom = -tau - z * fs;
                let fza = (mom - rb * fz) / (ra - rb);
                let fzb = fz - fza;
                let (fsa, fsb) = if fz.abs() > 1e-9 {
                    (fs * fza / fz, fs * fzb / fz)
                } else {
                    (fs / 2.0, fs / 2.0)
                };
                for (pair, fs_p, fz_p) in [(self.last_pair, fsa, fza), (self.first_pair, fsb, fzb)]
                {
                    for leg in pair {
                        grf[leg] = self.planar_vec(fs_p / 2.0, fz_p / 2.0);
                    }
                }
            }
        } else if t < plan.t2 {
            phase = Phase::TwoFeet;
            let tl = t - plan.t1;
            s = plan.c2_s.eval(tl);
            z = plan.c2_z.eval(tl);
            vs = plan.v2_s.eval(tl);
            vz = plan.v2_z.eval(tl);
            th = plan.th2.eval(tl);
            om = plan.om2.eval(tl);
            let fs = plan.f2_s.eval(tl);
            let fz = plan.f2_z.eval(tl);
            for leg in self.last_pair {
                contact[leg] = true;
                grf[leg] = self.planar_vec(fs / 2.0, fz / 2.0);
            }
        } else {
            phase = Phase::Flight;
            let tl = t - plan.t2;
            s = plan.s_to + plan.vs_to * tl;
            z = plan.z_to + plan.vz_to * tl - 0.5 * GRAVITY_M_S2 * tl * tl;
            vs = plan.vs_to;
            vz = plan.vz_to - GRAVITY_M_S2 * tl;
            th = plan.th_to + plan.om_flight * tl;
            om = plan.om_flight;
        }
        let (pos, vel, omega_body) = match self.plane {
            MotionPlane::Sagittal => (
                Vector3::new(s, 0.0, z),
                Vector3::new(vs, 0.0, vz),
                Vector3::new(0.0, om, 0.0),
            ),
            MotionPlane::Lateral => (
                Vector3::new(0.0, s, z),
                Vector3::new(0.0, vs, vz),
                Vector3::new(-om, 0.0, 0.0),
            ),
            MotionPlane::Yaw => (
                Vector3::new(0.0, 0.0, z),
                Vector3::new(0.0, 0.0, vz),
                Vector3::new(0.0, 0.0, om),
            ),
        };
        BodySample {
            phase,
            com_pos_world: pos,
            com_vel_world: vel,
            theta_rad: th,
            omega_rad_s: om,
            rot_world_body: rot_about(self.plane, th),
            omega_body,
            grf_world: grf,
            contact,
        }
    }

    /// A point of the motion plane at travel coordinate `s` and height `z`, world.
    #[inline]
    fn planar_pos(&self, s: f64, z: f64) -> Vector3<f64> {
        match self.plane {
            MotionPlane::Lateral => Vector3::new(0.0, s, z),
            _ => Vector3::new(s, 0.0, z),
        }
    }

    #[inline]
    fn planar_vec(&self, fs: f64, fz: f64) -> Vector3<f64> {
        match self.plane {
            MotionPlane::Lateral => Vector3::new(0.0, fs, fz),
            _ => Vector3::new(fs, 0.0, fz),
        }
    }

    /// World-frame corners of the trunk box in the motion plane (for obstacle checks), m.
    pub fn trunk_corners(&self, body: &BodySample) -> [Vector3<f64>; 4] {
        let [lx, ly, lz] = self.robot.body_size_m;
        let (hx, hy, hz) = (lx / 2.0, ly / 2.0, lz / 2.0);
        let pts = match self.plane {
            MotionPlane::Lateral => [
                Vector3::new(0.0, hy, hz),
                Vector3::new(0.0, -hy, hz),
                Vector3::new(0.0, hy, -hz),
                Vector3::new(0.0, -hy, -hz),
            ],
            _ => [
                Vector3::new(hx, 0.0, hz),
                Vector3::new(-hx, 0.0, hz),
                Vector3::new(hx, 0.0, -hz),
                Vector3::new(-hx, 0.0, -hz),
            ],
        };
        pts.map(|p| body.com_pos_world + body.rot_world_body * p)
    }
}

/// The force (moment for an angle), linear in time, that takes a coordinate of a body of `mass`
/// (inertia) from rest at `p0` to `p1`, moving at `v1`, in `d` s under the constant acceleration
/// `g_acc`: the four-feet phase of every design starts at rest in the crouch.
fn linear_from_rest(mass: f64, g_acc: f64, d: f64, p0: f64, p1: f64, v1: f64) -> Poly {
    let (a, b) = linear_force(
        mass,
        g_acc,
        d,
        Move1d {
            p0,
            v0: 0.0,
            p1,
            v1,
        },
    );
    Poly::from_coeffs(&[a, b])
}

/// Flight time from takeoff (z0, vz0) down to the landing height z1 (the later root), or the
/// height the apex is short of z1, m.
pub fn flight_time(z0: f64, vz0: f64, z1: f64) -> Result<f64, f64> {
    let g = GRAVITY_M_S2;
    let mut disc = vz0 * vz0 + 2.0 * g * (z0 - z1);
    if disc < 0.0 {
        let short = -disc / (2.0 * g);
        if short > HEIGHT_RESOLUTION_M {
            return Err(short);
        }
        // An apex within the height resolution of the landing height touches down at the apex:
        // the residue is rounding in vz0^2 + 2 g (z0 - z1), not a missed landing.
        disc = 0.0;
    }
    let tf = (vz0 + disc.sqrt()) / g;
    if tf <= 0.0 {
        return Err(z1 - z0);
    }
    Ok(tf)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::task::{MotionKind, Takeoff, Task};
    use crate::robot::RobotDescription;

    /// The paper's desk: a 0.5 m front jump onto a 27 cm platform whose edge is 0.3 m ahead.
    fn desk_27cm() -> Task {
        let mut desk = Task::new(MotionKind::FrontJump);
        desk.dx_m = Some(0.5);
        desk.dz_m = Some(0.27);
        desk.platform_edge_m = Some(0.3);
        desk
    }

    #[test]
    fn flight_time_at_the_apex_is_the_rise_time() {
        // Takeoff speeds that put the apex exactly at the landing height analytically; in floats
        // the discriminant lands a few 1e-15 either side of 0, which must not count as a miss.
        let g = GRAVITY_M_S2;
        for (z0, z1) in [(0.3, 0.556), (0.41, 0.586), (0.2, 0.2 + 1.0 / 3.0)] {
            let vz0 = (2.0 * g * (z1 - z0)).sqrt();
            let tf = flight_time(z0, vz0, z1).expect("the apex reaches the landing height");
            assert!((tf - vz0 / g).abs() < 1e-6, "{tf} vs {}", vz0 / g);
        }
        // A real miss, far above the resolution, is reported with its height.
        let vz0 = (2.0 * g * 0.2).sqrt();
        let short = flight_time(0.3, vz0, 0.51).unwrap_err();
        assert!((short - 0.01).abs() < 1e-12, "{short}");
    }

    /// Every plan starts with its feet where the stand leaves them (the crouch cannot move a
    /// foot): for each motion of both robots, both takeoffs where a motion has two, designs spread
    /// over the whole box (lower and upper bound included) decode to stance feet at the stand's.
    #[test]
    fn every_design_starts_on_the_feet_the_stand_leaves() {
        let mut decoded = 0;
        for name in ["mini-cheetah", "mini-cheetah-paper"] {
            let robot = RobotDescription::builtin(name).unwrap();
            for m in MotionKind::ALL {
                let takeoffs: &[Option<Takeoff>] = if m.is_flip() || m == MotionKind::YawSpin {
                    &[None]
                } else {
                    &[Some(Takeoff::AllFeet), Some(Takeoff::LastPair)]
                };
                for &takeoff in takeoffs {
                    let mut task = Task::reference(m);
                    task.takeoff = takeoff;
                    let p = JumpProblem::new(&robot, &task).unwrap();
                    let mut plan = Plan::default();
                    for k in 0..20 {
                        let x: Vec<f64> = (0..p.lower.len())
                            .map(|i| {
                                let u = match k {
                                    0 => 0.0,
                                    1 => 1.0,
                                    _ => ((k as f64) * (0.618_033_988_75 + 0.1 * i as f64)).fract(),
                                };
                                p.lower[i] + u * (p.upper[i] - p.lower[i])
                            })
                            .collect();
                        if !p.decode(&x, &mut plan) {
                            continue;
                        }
                        decoded += 1;
                        if m == MotionKind::YawSpin {
                            continue;
                        }
                        for leg in 0..4 {
                            let d = (plan.foot_world[leg] - p.foot_stance_world[leg]).norm();
                            assert!(d < 1e-12, "{name} {m:?} {takeoff:?} leg {leg}: {d} m");
                        }
                    }
                }
            }
        }
        assert!(decoded > 200, "{decoded} designs decoded");
    }

    /// The all-feet push reaches the takeoff state of the design, ends on the takeoff forces it
    /// names (the last pair's share included), and the flight lands on the target CoM and angle,
    /// for designs spread over the bounds of a sagittal desk jump and a lateral jump.
    #[test]
    fn the_all_feet_push_meets_its_takeoff_values_and_lands_on_target() {
        let robot = RobotDescription::builtin("mini-cheetah-paper").unwrap();
        let mut desk = desk_27cm();
        desk.takeoff = Some(Takeoff::AllFeet);
        let mut side = Task::new(MotionKind::RightJump);
        side.dy_m = Some(-0.2);
        side.takeoff = Some(Takeoff::AllFeet);
        let (mut checked, mut held) = (0, 0);
        for task in [desk, side] {
            let p = JumpProblem::new(&robot, &task).unwrap();
            assert_eq!(p.lower.len(), AllFeetDesign::LEN);
            let mut plan = Plan::default();
            for k in 0..40 {
                // A deterministic spread over the box (golden-ratio sequence per coordinate).
                let x: Vec<f64> = (0..p.lower.len())
                    .map(|i| {
                        let u = ((k as f64 + 1.0) * (0.618_033_988_75 + 0.1 * i as f64)).fract();
                        p.lower[i] + u * (p.upper[i] - p.lower[i])
                    })
                    .collect();
                assert!(p.decode(&x, &mut plan));
                if plan.landing_height_short_m > 0.0 {
                    continue;
                }
                checked += 1;
                let d = AllFeetDesign::from_slice(&x).unwrap();
                let d1 = d.four_feet_duration_s;
                assert_eq!(plan.t1, plan.t2, "no two-feet phase");
                let start = p.body_at(&plan, 0.0);
                assert!((start.com_pos_world[2] - d.start_height_m).abs() < 1e-12);
                assert!(start.com_vel_world.norm() < 1e-12 && start.omega_rad_s.abs() < 1e-12);
                let near = |a: f64, b: f64, tol: f64, what: &str| {
                    assert!((a - b).abs() < tol, "{}: {what} {a} vs {b}", task.motion)
                };
                // The takeoff state, from the phase's polynomials at its end.
                near(plan.c1_s.eval(d1), d.s_takeoff_m, 1e-9, "s at takeoff");
                near(plan.c1_z.eval(d1), d.z_takeoff_m, 1e-9, "z at takeoff");
                near(
                    plan.th1.eval(d1),
                    d.theta_takeoff_rad,
                    1e-9,
                    "angle at takeoff",
                );
                near(plan.v1_z.eval(d1), d.vz_takeoff_m_s, 1e-8, "vz at takeoff");
                near(plan.v1_s.eval(d1), plan.vs_to, 1e-8, "vs at takeoff");
                near(plan.om1.eval(d1), plan.om_to, 1e-8, "omega at takeoff");
                // The takeoff forces, summed over the feet of `body_at` just before takeoff.
                let b = p.body_at(&plan, d1 * (1.0 - 1e-12));
                assert_eq!(b.phase, Phase::FourFeet);
                let axis = if p.plane == MotionPlane::Lateral {
                    1
                } else {
                    0
                };
                let fz: f64 = b.grf_world.iter().map(|f| f[2]).sum();
                let fs: f64 = b.grf_world.iter().map(|f| f[axis]).sum();
                let fz_last: f64 = p.last_pair.iter().map(|&l| b.grf_world[l][2]).sum();
                near(fz, d.fz_takeoff_n, 1e-6, "vertical force at takeoff");
                near(
                    fs,
                    d.friction_ratio_takeoff * d.fz_takeoff_n,
                    1e-6,
                    "horizontal force at takeoff",
                );
                near(
                    fz_last,
                    d.last_pair_share_takeoff * d.fz_takeoff_n,
                    1e-6,
                    "last pair's vertical force at takeoff",
                );
                // Ballistic flight onto the target.
                let tf = plan.t3 - plan.t2;
                let z_land = p.land_height_m + p.task.dz_m;
                near(plan.s_to + plan.vs_to * tf, p.s_target_m, 1e-9, "landing s");
                near(
                    plan.z_to + plan.vz_to * tf - 0.5 * GRAVITY_M_S2 * tf * tf,
                    z_land,
                    1e-6,
                    "landing z",
                );
                near(
                    plan.th_to + plan.om_flight * tf,
                    p.theta_target_rad,
                    1e-12,
                    "landing angle",
                );
                // The sideways push holds its four feet (the rigid body where a leg cannot reach
                // its foot at the takeoff pose), the desk's does not.
                assert_eq!(p.held_feet_stance, p.plane == MotionPlane::Lateral);
                let inertia = match plan.held_feet_inertia_kg_m2 {
                    Some([four, two]) => {
                        assert!(p.held_feet_stance, "{}", task.motion);
                        held += 1;
                        assert_eq!(four, two, "{}: one four-feet phase", task.motion);
                        assert!(four > 0.0 && four < p.inertia_axis_kg_m2);
                        four
                    }
                    None => p.inertia_axis_kg_m2,
                };
                // The momentum it leaves with turns the whole robot's flight onto the target (the
                // rigid body's flight where a leg cannot reach its lift-off or landing foot).
                let turn = match plan.flight_turn {
                    Some(ft) => ft.turn_rad(plan.om_to * inertia),
                    None => plan.om_to * inertia / p.inertia_axis_kg_m2 * tf,
                };
                near(
                    plan.th_to + turn,
                    p.theta_target_rad,
                    1e-12,
                    "momentum into flight",
                );
            }
        }
        assert!(
            checked > 20,
            "only {checked} designs reached the landing height"
        );
        // Spread over the bounds, most takeoff poses are out of the legs' reach (designs the reach
        // level refuses); the others hold their feet.
        assert!(held >= 5, "{held} of {checked} designs held their feet");
    }

    /// An aimed plan's legs land for the pose without its aim (`unaimed`): the landing posture at
    /// the aimed touchdown pose is the unaimed problem's at its own. A front flip aimed 0.6 rad
    /// further (a refinement step of the survey's flips) so still reaches the floor with every
    /// leg, which at the aimed pose itself some leg cannot (a side flip's roll of 0.6 rad leaves
    /// its legs the reach).
    #[test]
    fn an_aimed_plans_legs_land_for_the_pose_without_the_aim() {
        use crate::planner::model::Aim;
        let robot = RobotDescription::builtin("mini-cheetah").unwrap();
        for motion in [MotionKind::FrontFlip, MotionKind::LeftFlip] {
            let p = JumpProblem::new(&robot, &Task::new(motion)).unwrap();
            let aimed = p.with_aim(Aim {
                travel_m: 0.05,
                rotation_rad: 0.6 * p.theta_target_rad.signum(),
            });
            let pose = aimed.touchdown_pose();
            for leg in 0..NUM_LEGS {
                let want = p.landing_posture_at(&p.touchdown_pose(), leg).unwrap();
                let got = aimed.landing_posture_at(&pose, leg).unwrap();
                assert!(
                    (want - got).norm() < 1e-12,
                    "{motion} leg {leg}: {got} vs {want}"
                );
            }
            if motion == MotionKind::FrontFlip {
                assert!(
                    (0..NUM_LEGS).any(|leg| p.landing_posture_at(&pose, leg).is_none()),
                    "{motion}: every leg reaches the floor at the aimed pose itself"
                );
            }
        }
    }

    /// A landing on a platform keeps its feet the judge's position limit beyond the edge: the
    /// paper robot's desk (edge 0.3 m, landing CoM 0.5 m ahead) puts its trailing feet, 0.198 m
    /// behind the CoM where the stand would, 0.05 m beyond the edge, on the platform's height,
    /// and leaves the leading feet where the stand puts them; on flat ground nothing moves.
    #[test]
    fn landing_feet_keep_the_position_limit_from_a_platform_edge() {
        let robot = RobotDescription::builtin("mini-cheetah-paper").unwrap();
        let desk = desk_27cm();
        let flat = Task {
            dz_m: None,
            platform_edge_m: None,
            ..desk.clone()
        };
        let margin = crate::judge::LIMITS.position_m;
        for (task, on_desk) in [(desk, true), (flat, false)] {
            let p = JumpProblem::new(&robot, &task).unwrap();
            let pose = p.touchdown_pose();
            for leg in 0..NUM_LEGS {
                let q = p.landing_posture_at(&pose, leg).unwrap();
                let pivot = Vector3::from(robot.abad_pivot_body_m(leg));
                let foot = pose.com_pos_world
                    + pose.rot_world_body * (pivot + p.kin.foot_pos_hip(leg, &q));
                let stand = pose.com_pos_world
                    + pose.rot_world_body * (pivot + p.kin.foot_pos_hip(leg, &p.q_land[leg]));
                let trailing = stand.x < 0.3 + margin;
                if on_desk {
                    assert!((foot.z - 0.27).abs() < 1e-9, "leg {leg} z {}", foot.z);
                    if trailing {
                        assert!((foot.x - (0.3 + margin)).abs() < 1e-9, "leg {leg}: {foot}");
                    } else {
                        assert!((foot.x - stand.x).abs() < 1e-9, "leg {leg}: {foot}");
                    }
                } else {
                    assert!((foot - Vector3::new(stand.x, stand.y, 0.0)).norm() < 1e-9);
                }
            }
        }
    }

    /// `held_feet_inertias` against an independent derivation: the trunk turned by +-1e-5 rad
    /// about the motion's axis (about the trunk origin, the feet where they are), the legs' angles
    /// by IK at both poses, the joint rates per unit trunk rate by central differences, and the
    /// whole robot's momentum from `robot::com` with those rates. Holding feet can only lower the
    /// inertia below the rigid body's at the same posture (the legs then turn less than the
    /// trunk), and holding four lowers it more than holding the last pair.
    #[test]
    fn the_held_feet_inertia_is_the_momentum_of_a_turn_with_the_feet_held() {
        use crate::robot::com::centroidal_body;
        let robot = RobotDescription::builtin("mini-cheetah").unwrap();
        for motion in [MotionKind::BackFlip, MotionKind::LeftFlip] {
            let p = JumpProblem::new(&robot, &Task::new(motion)).unwrap();
            let plan = Plan {
                foot_world: p.foot_stance_world,
                ..Plan::default()
            };
            let (s, z, th) = (0.03, 0.25, 0.3 * p.theta_target_rad.signum());
            let (four, two) = p
                .held_feet_inertias(&plan, &p.pose_sample(s, z, th))
                .unwrap();
            let axis_body = Vector3::from(p.plane.rotation_axis());
            let eps = 1e-5;
            let joints_at = |th: f64| -> [f64; 12] {
                let pose = p.pose_sample(s, z, th);
                let mut q = [0.0; 12];
                for leg in 0..NUM_LEGS {
                    let (foot_hip, _) = p.stance_foot_hip(&plan, &pose, leg);
                    let ql = p
                        .kin
                        .inverse_kinematics_near(leg, &foot_hip, &p.q_start[leg])
                        .unwrap();
                    q[leg * 3..leg * 3 + 3].copy_from_slice(ql.as_slice());
                }
                q
            };
            let (qp, qm, q0) = (joints_at(th + eps), joints_at(th - eps), joints_at(th));
            let mut qd: [f64; 12] = std::array::from_fn(|i| (qp[i] - qm[i]) / (2.0 * eps));
            let rot = *rot_about(p.plane, th).matrix();
            let about_axis = |qd: &[f64; 12]| {
                centroidal_body(&robot, &q0, qd)
                    .ang_momentum_world(&rot, &axis_body)
                    .dot(&(rot * axis_body))
            };
            let rigid = about_axis(&[0.0; 12]);
            let fd_four = about_axis(&qd);
            for leg in p.first_pair {
                qd[leg * 3..leg * 3 + 3].fill(0.0);
            }
            let fd_two = about_axis(&qd);
            assert!(
                (four - fd_four).abs() < 1e-6,
                "{motion}: four feet {four} vs {fd_four}"
            );
            assert!(
                (two - fd_two).abs() < 1e-6,
                "{motion}: two feet {two} vs {fd_two}"
            );
            assert!(
                0.0 < four && four < two && two < rigid,
                "{motion}: {four} < {two} < {rigid}"
            );
        }
    }
}
