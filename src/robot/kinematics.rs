//! Leg kinematics of the Mini Cheetah in Cheetah-Software's conventions: forward kinematics, the foot
//! Jacobian, closed-form inverse kinematics, the foot-force to joint-torque map and the joint-rate
//! solve. Everything is in the *hip frame* of a leg (body orientation, origin at the leg's ab/ad
//! pivot), the frame of `leg_control_data.p` / `.v`. The formulas are upstream's
//! (`LegController.cpp`, `computeLegJacobianAndPosition`), with l4 the knee's lateral offset; see
//! docs/robot.md for the derivation and the sign conventions.
use super::description::{side_sign, RobotDescription, JOINTS_PER_LEG, NUM_LEGS};
use nalgebra::{Matrix3, Vector3};
use std::f64::consts::PI;

/// Flat index of `joint` (0 ab/ad, 1 hip, 2 knee) of `leg` in the 12-vectors of the LCM messages.
pub const fn joint_index(leg: usize, joint: usize) -> usize {
    leg * JOINTS_PER_LEG + joint
}

/// Which of the two elbow solutions the inverse kinematics returns.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum KneeDirection {
    /// The stock Mini Cheetah stance: q_knee >= 0 (upstream's stand is (0, -0.8, 1.6)); the knee
    /// lies behind the hip-foot line.
    Backward,
    /// The mirrored elbow: q_knee <= 0, the knee lies in front of the hip-foot line.
    Forward,
}

/// Inverse kinematics or a joint-rate solve failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum IkError {
    /// The target is closer to or farther from the ab/ad pivot than the leg can reach.
    #[error(
        "leg {leg}: foot target {target_hip_m:?} m (hip frame) is {distance_m:.4} m from the ab/ad \
         pivot, outside the reach [{reach_min_m:.4}, {reach_max_m:.4}] m"
    )]
    OutOfReach {
        leg: usize,
        target_hip_m: [f64; 3],
        distance_m: f64,
        reach_min_m: f64,
        reach_max_m: f64,
    },
    /// The foot always stays at least l1 + l4 from the ab/ad axis (the hip x axis); the target is
    /// inside that cylinder.
    #[error(
        "leg {leg}: foot target {target_hip_m:?} m (hip frame) is {radial_m:.4} m from the ab/ad \
         axis, closer than the lateral offset l1 + l4 = {min_radial_m:.4} m"
    )]
    InsideAbadCylinder {
        leg: usize,
        target_hip_m: [f64; 3],
        radial_m: f64,
        min_radial_m: f64,
    },
    /// An input (target, joint angles or foot velocity) holds NaN or an infinity.
    #[error("leg {leg}: non-finite input")]
    NonFinite { leg: usize },
    /// The leg index is not 0..=3.
    #[error("leg index {leg} is not a leg (0 FR, 1 FL, 2 HR, 3 HL)")]
    BadLeg { leg: usize },
    /// The foot Jacobian is singular (straight or fully folded knee, or the foot on the ab/ad
    /// axis plane), so joint rates are not determined by the foot velocity.
    #[error("leg {leg}: foot Jacobian is singular at q = {q_rad:?} rad (det {det_m3:.3e} m^3)")]
    Singular {
        leg: usize,
        q_rad: [f64; 3],
        det_m3: f64,
    },
}

/// Sines and cosines of a leg's ab/ad angle, hip angle and hip + knee angle: the trigonometry of
/// the forward kinematics and the Jacobian, computed once when a caller needs several of them at
/// one posture (the planner's fitness: the Jacobian and the joint positions of every sample).
#[derive(Clone, Copy, Debug)]
pub struct LegTrig {
    pub s0: f64,
    pub c0: f64,
    pub s1: f64,
    pub c1: f64,
    pub s12: f64,
    pub c12: f64,
}

impl LegTrig {
    #[inline]
    pub fn new(q: &Vector3<f64>) -> Self {
        let (s0, c0) = q[0].sin_cos();
        let (s1, c1) = q[1].sin_cos();
        let (s12, c12) = (q[1] + q[2]).sin_cos();
        LegTrig {
            s0,
            c0,
            s1,
            c1,
            s12,
            c12,
        }
    }
}

/// The four link lengths of a leg (identical for all legs; the side sign is applied per leg).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LegKinematics {
    /// l1: ab/ad pivot to hip pivot, laterally, m.
    pub l1_m: f64,
    /// l2: thigh, hip to knee, m.
    pub l2_m: f64,
    /// l3: shank, knee to foot, m.
    pub l3_m: f64,
    /// l4: lateral offset of the knee (and shank) from the thigh, m.
    pub l4_m: f64,
}

/// `x` shifted by a multiple of 2 pi to lie as close as possible to `reference`.
fn unwrap_near(x: f64, reference: f64) -> f64 {
    x + 2.0 * PI * ((reference - x) / (2.0 * PI)).round()
}

/// The sine, cosine and argument in (-pi, pi] of the complex number x + i y (0 when it is 0).
#[inline]
fn unit_arg(x: f64, y: f64) -> (f64, f64, f64) {
    let n = (x * x + y * y).sqrt();
    if n > 0.0 {
        let q = y.atan2(x);
        // atan2 gives -pi only for y = -0 with x < 0: the same point as +pi.
        (y / n, x / n, if q == -PI { PI } else { q })
    } else {
        (0.0, 1.0, 0.0)
    }
}

/// Relative slack on the reach limits, so that a target computed by FK at a straight leg or on the
/// ab/ad cylinder (rounding error of a few ulp) is still accepted.
const REACH_SLACK: f64 = 1e-12;

impl LegKinematics {
    /// The link lengths of `robot`.
    pub fn new(robot: &RobotDescription) -> Self {
        let g = &robot.legs;
        Self {
            l1_m: g.abad_link_m,
            l2_m: g.hip_link_m,
            l3_m: g.knee_link_m,
            l4_m: g.knee_offset_y_m,
        }
    }

    /// Signed lateral offset s (l1 + l4) of the foot from the leg plane, m.
    #[inline]
    fn lateral_m(&self, leg: usize) -> f64 {
        side_sign(leg) * (self.l1_m + self.l4_m)
    }

    /// Foot position in the hip frame, m. Non-finite `q` gives a non-finite result. Like every
    /// forward map here it never fails: a leg index above 3 is taken by its parity (its side).
    #[inline]
    pub fn foot_pos_hip(&self, leg: usize, q: &Vector3<f64>) -> Vector3<f64> {
        self.foot_pos_hip_trig(leg, &LegTrig::new(q))
    }

    /// [`Self::foot_pos_hip`] from the sines of the angles.
    #[inline]
    pub fn foot_pos_hip_trig(&self, leg: usize, tr: &LegTrig) -> Vector3<f64> {
        let (a, b) = self.leg_plane_foot(tr);
        self.turned_by_abad(leg, tr.s0, tr.c0, a, b)
    }

    /// The foot in the leg plane: a below the hip pivot, b forward of it, m.
    #[inline]
    fn leg_plane_foot(&self, tr: &LegTrig) -> (f64, f64) {
        let a = self.l3_m * tr.c12 + self.l2_m * tr.c1;
        let b = self.l3_m * tr.s12 + self.l2_m * tr.s1;
        (a, b)
    }

    /// The leg-plane point (b forward, the lateral offset outward, a below) turned by the ab/ad
    /// angle (its sine and cosine) into the hip frame.
    #[inline]
    fn turned_by_abad(&self, leg: usize, s0: f64, c0: f64, a: f64, b: f64) -> Vector3<f64> {
        let l = self.lateral_m(leg);
        Vector3::new(b, l * c0 + s0 * a, l * s0 - c0 * a)
    }

    /// Foot Jacobian d(foot_pos_hip)/dq, m/rad (columns: ab/ad, hip, knee).
    #[inline]
    pub fn foot_jacobian_hip(&self, leg: usize, q: &Vector3<f64>) -> Matrix3<f64> {
        self.foot_pos_and_jacobian_hip(leg, q).1
    }

    /// Foot position and Jacobian together (shares the trigonometry, like every `*_trig` map:
    /// a caller that needs several of them at one posture computes the sines once, [`LegTrig`]).
    #[inline]
    pub fn foot_pos_and_jacobian_hip(
        &self,
        leg: usize,
        q: &Vector3<f64>,
    ) -> (Vector3<f64>, Matrix3<f64>) {
        let tr = LegTrig::new(q);
        (
            self.foot_pos_hip_trig(leg, &tr),
            self.foot_jacobian_hip_trig(leg, &tr),
        )
    }

    /// [`Self::foot_jacobian_hip`] from the sines of the angles.
    #[inline]
    pub fn foot_jacobian_hip_trig(&self, leg: usize, tr: &LegTrig) -> Matrix3<f64> {
        // Upstream's names (joints numbered from 1), so that the matrix reads as upstream's.
        let LegTrig {
            s0: s1,
            c0: c1,
            s12: s23,
            c12: c23,
            ..
        } = *tr;
        let l = self.lateral_m(leg);
        let (a, b) = self.leg_plane_foot(tr);
        let l3s23 = self.l3_m * s23;
        let l3c23 = self.l3_m * c23;
        #[rustfmt::skip]
        let j = Matrix3::new(
            0.0,               a,       l3c23,
            c1 * a - l * s1,  -s1 * b, -s1 * l3s23,
            s1 * a + l * c1,   c1 * b,  c1 * l3s23,
        );
        j
    }

    /// The hip (thigh) pivot, the knee and the foot in the hip frame from the sines of the angles
    /// ([`Self::hip_pos_hip`], [`Self::knee_pos_hip`], [`Self::foot_pos_hip`]), m.
    #[inline]
    pub fn joint_positions_hip(&self, leg: usize, tr: &LegTrig) -> [Vector3<f64>; 3] {
        let hip = self.hip_turned_by_abad(leg, tr.s0, tr.c0);
        let knee = self.turned_by_abad(leg, tr.s0, tr.c0, self.l2_m * tr.c1, self.l2_m * tr.s1);
        [hip, knee, self.foot_pos_hip_trig(leg, tr)]
    }

    /// The hip (thigh) pivot in the hip frame: l1 outward of the ab/ad pivot, turned by q0, m.
    #[inline]
    pub fn hip_pos_hip(&self, leg: usize, q: &Vector3<f64>) -> Vector3<f64> {
        let (s0, c0) = q[0].sin_cos();
        self.hip_turned_by_abad(leg, s0, c0)
    }

    /// The hip pivot turned by the ab/ad angle (its sine and cosine).
    #[inline]
    fn hip_turned_by_abad(&self, leg: usize, s0: f64, c0: f64) -> Vector3<f64> {
        let l1 = side_sign(leg) * self.l1_m;
        Vector3::new(0.0, l1 * c0, l1 * s0)
    }

    /// The knee pivot in the hip frame, m: the hip pivot plus the thigh (l2 along the thigh, l4
    /// outward), turned by q0. The foot is this point plus the shank, so `foot - knee` has length l3.
    #[inline]
    pub fn knee_pos_hip(&self, leg: usize, q: &Vector3<f64>) -> Vector3<f64> {
        let (s0, c0) = q[0].sin_cos();
        let (s1, c1) = q[1].sin_cos();
        self.turned_by_abad(leg, s0, c0, self.l2_m * c1, self.l2_m * s1)
    }

    /// Distance range of the foot from the ab/ad pivot, m: (min, max).
    pub fn reach_m(&self) -> (f64, f64) {
        let l = self.l1_m + self.l4_m;
        let dmin = (self.l2_m - self.l3_m).abs();
        let dmax = self.l2_m + self.l3_m;
        ((l * l + dmin * dmin).sqrt(), (l * l + dmax * dmax).sqrt())
    }

    /// Both in-plane solutions (ab/ad angle and leg-plane depth `a`) for the two branches
    /// `a >= 0` (`below = true`, the foot below the hip in the leg plane) and `a <= 0`, then the
    /// elbow, with the sines and cosines of the solution. Shared by [`Self::inverse_kinematics`]
    /// and [`Self::inverse_kinematics_near`].
    ///
    /// Each angle is the argument of one complex product (a difference of two angles is the
    /// angle of one number times the other's conjugate), so one `atan2` gives it and the same
    /// product, normalised, gives its sine and cosine: three `atan2` and no `sin_cos` for the
    /// angles and [`LegTrig`] together, against five `atan2` and four `sin_cos` when each
    /// difference took two and the sines were computed from the angles again (the planner's
    /// fitness does this at every stance sample: 13-16 % fewer instructions for a whole DE run,
    /// `docs/benchmarks.md`, "Plan time with refinement").
    fn ik_branch(
        &self,
        leg: usize,
        p: &Vector3<f64>,
        knee: KneeDirection,
        below: bool,
    ) -> Result<(Vector3<f64>, LegTrig), IkError> {
        if leg >= NUM_LEGS {
            return Err(IkError::BadLeg { leg });
        }
        if !p.iter().all(|x| x.is_finite()) {
            return Err(IkError::NonFinite { leg });
        }
        let target_hip_m = [p[0], p[1], p[2]];
        let l = self.lateral_m(leg);
        let l_abs = l.abs();
        // Distance from the ab/ad axis: the foot moves on a cylinder of radius >= |l| around it.
        // Lengths of a leg (< 1 m): no overflow, so the plain root instead of the slower hypot.
        let radial = (p[1] * p[1] + p[2] * p[2]).sqrt();
        let a_sq = (radial - l_abs) * (radial + l_abs);
        let a_sq = if a_sq >= 0.0 {
            a_sq
        } else if radial >= l_abs * (1.0 - REACH_SLACK) {
            0.0
        } else {
            return Err(IkError::InsideAbadCylinder {
                leg,
                target_hip_m,
                radial_m: radial,
                min_radial_m: l_abs,
            });
        };
        let a = if below { a_sq.sqrt() } else { -a_sq.sqrt() };
        // The foot is R_x(q0) (b, l, -a): q0 turns (l, -a) onto (p_y, p_z), the argument of
        // (p_y + i p_z)(l + i a).
        let (s0, c0, q0) = unit_arg(p[1] * l - p[2] * a, p[1] * a + p[2] * l);
        // Planar two-link problem in the leg plane: (b, a) = e^{i q1} (l2 + l3 e^{i q2}).
        let b = p[0];
        let (l2, l3) = (self.l2_m, self.l3_m);
        let d_sq = b * b + a_sq;
        let two_l2l3 = 2.0 * l2 * l3;
        // 1 - cos q2 and 1 + cos q2 from the distances, without cancellation.
        let one_minus_c = ((l2 + l3).powi(2) - d_sq) / two_l2l3;
        let one_plus_c = (d_sq - (l2 - l3).powi(2)) / two_l2l3;
        let slack = REACH_SLACK * (l2 + l3).powi(2) / two_l2l3;
        if one_minus_c < -slack || one_plus_c < -slack {
            let (reach_min_m, reach_max_m) = self.reach_m();
            return Err(IkError::OutOfReach {
                leg,
                target_hip_m,
                distance_m: p.norm(),
                reach_min_m,
                reach_max_m,
            });
        }
        // q2 = 2 h with tan h = sqrt(u / w); sin q2 = 2 sqrt(u w) / (u + w) and cos q2 =
        // (w - u) / (u + w), where u + w = 2 but for rounding and the clamp.
        let (u, w) = (one_minus_c.max(0.0), one_plus_c.max(0.0));
        let elbow = match knee {
            KneeDirection::Backward => 1.0,
            KneeDirection::Forward => -1.0,
        };
        let q2 = elbow * 2.0 * u.sqrt().atan2(w.sqrt());
        let (s2, c2) = (elbow * 2.0 * (u * w).sqrt() / (u + w), (w - u) / (u + w));
        // q1 = arg(a + i b) - arg(l2 + l3 e^{i q2}): the argument of (a + i b)(x2 - i y2).
        let (x2, y2) = (l2 + l3 * c2, l3 * s2);
        let (s1, c1, q1) = unit_arg(a * x2 + b * y2, b * x2 - a * y2);
        let trig = LegTrig {
            s0,
            c0,
            s1,
            c1,
            s12: s1 * c2 + c1 * s2,
            c12: c1 * c2 - s1 * s2,
        };
        Ok((Vector3::new(q0, q1, q2), trig))
    }

    /// Closed-form inverse kinematics: the joint angles (rad) that put the foot at `foot_pos_hip`.
    ///
    /// Of the solutions, this returns the one with the foot below the hip pivot in the leg plane
    /// (the only one within upstream's ab/ad range for a standing or jumping leg), the elbow given
    /// by `knee`, and q0, q1 in (-pi, pi]. Joint limits are not applied here; use
    /// [`Self::inverse_kinematics_near`] to follow a trajectory across the other branches.
    pub fn inverse_kinematics(
        &self,
        leg: usize,
        foot_pos_hip: &Vector3<f64>,
        knee: KneeDirection,
    ) -> Result<Vector3<f64>, IkError> {
        self.inverse_kinematics_trig(leg, foot_pos_hip, knee)
            .map(|(q, _)| q)
    }

    /// [`Self::inverse_kinematics`] with the sines and cosines of the solution.
    pub fn inverse_kinematics_trig(
        &self,
        leg: usize,
        foot_pos_hip: &Vector3<f64>,
        knee: KneeDirection,
    ) -> Result<(Vector3<f64>, LegTrig), IkError> {
        self.ik_branch(leg, foot_pos_hip, knee, true)
    }

    /// Inverse kinematics that picks, among all four closed-form solutions (two ab/ad branches,
    /// two elbows) with each angle shifted by multiples of 2 pi, the one closest to `q_ref` (for
    /// example the previous frame of a trajectory). Use it when the leg swings over the body.
    pub fn inverse_kinematics_near(
        &self,
        leg: usize,
        foot_pos_hip: &Vector3<f64>,
        q_ref: &Vector3<f64>,
    ) -> Result<Vector3<f64>, IkError> {
        self.inverse_kinematics_near_trig(leg, foot_pos_hip, q_ref)
            .map(|(q, _)| q)
    }

    /// [`Self::inverse_kinematics_near`] with the sines and cosines of the solution.
    pub fn inverse_kinematics_near_trig(
        &self,
        leg: usize,
        foot_pos_hip: &Vector3<f64>,
        q_ref: &Vector3<f64>,
    ) -> Result<(Vector3<f64>, LegTrig), IkError> {
        if !q_ref.iter().all(|x| x.is_finite()) {
            return Err(IkError::NonFinite { leg });
        }
        let mut best: Option<(f64, Vector3<f64>, LegTrig)> = None;
        for below in [true, false] {
            for knee in [KneeDirection::Backward, KneeDirection::Forward] {
                let (q, trig) = self.ik_branch(leg, foot_pos_hip, knee, below)?;
                let q = Vector3::new(
                    unwrap_near(q[0], q_ref[0]),
                    unwrap_near(q[1], q_ref[1]),
                    unwrap_near(q[2], q_ref[2]),
                );
                let cost = (q - q_ref).norm_squared();
                if best.is_none_or(|(c, _, _)| cost < c) {
                    best = Some((cost, q, trig));
                }
            }
        }
        // The loop ran at least once without error, so `best` is set.
        best.map(|(_, q, trig)| (q, trig))
            .ok_or(IkError::NonFinite { leg })
    }

    /// Joint torques (N m) that make the foot push on the environment with `foot_force_hip` (N,
    /// hip frame): tau = J^T f. This is the sign of upstream's `f_ff` (the convex MPC sends
    /// `f_ff = -R^T f_grf`): f is the force the foot applies to the ground, the negative of the
    /// ground reaction force. For a ground reaction force use
    /// [`Self::joint_torque_from_ground_reaction`].
    #[inline]
    pub fn joint_torque_from_foot_force(
        &self,
        leg: usize,
        q: &Vector3<f64>,
        foot_force_hip: &Vector3<f64>,
    ) -> Vector3<f64> {
        self.foot_jacobian_hip(leg, q).tr_mul(foot_force_hip)
    }

    /// Joint torques (N m) that hold a ground reaction force `grf_hip` (the force the ground
    /// applies to the foot, N, hip frame) in static balance: tau = -J^T f_grf.
    #[inline]
    pub fn joint_torque_from_ground_reaction(
        &self,
        leg: usize,
        q: &Vector3<f64>,
        grf_hip: &Vector3<f64>,
    ) -> Vector3<f64> {
        -self.joint_torque_from_foot_force(leg, q, grf_hip)
    }

    /// Joint rates (rad/s) that give the foot velocity `foot_vel_hip` (m/s, relative to the hip
    /// frame): qd = J^-1 v. Fails near a singular Jacobian (det J = -l2 l3 a sin q2, with a the
    /// foot depth in the leg plane).
    pub fn joint_vel_from_foot_vel(
        &self,
        leg: usize,
        q: &Vector3<f64>,
        foot_vel_hip: &Vector3<f64>,
    ) -> Result<Vector3<f64>, IkError> {
        if leg >= NUM_LEGS {
            return Err(IkError::BadLeg { leg });
        }
        if !(q.iter().all(|x| x.is_finite()) && foot_vel_hip.iter().all(|x| x.is_finite())) {
            return Err(IkError::NonFinite { leg });
        }
        let j = self.foot_jacobian_hip(leg, q);
        let det = j.determinant();
        let scale = self.l2_m * self.l3_m * (self.l2_m + self.l3_m);
        let singular = IkError::Singular {
            leg,
            q_rad: [q[0], q[1], q[2]],
            det_m3: det,
        };
        if det.abs() <= 1e-9 * scale {
            return Err(singular);
        }
        match j.try_inverse() {
            Some(inv) => Ok(inv * foot_vel_hip),
            None => Err(singular),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kin() -> LegKinematics {
        LegKinematics::new(&RobotDescription::builtin("mini-cheetah").unwrap())
    }

    #[test]
    fn foot_at_zero_angles() {
        let k = kin();
        for leg in 0..NUM_LEGS {
            let s = side_sign(leg);
            let p = k.foot_pos_hip(leg, &Vector3::zeros());
            let expect = Vector3::new(0.0, s * (k.l1_m + k.l4_m), -(k.l2_m + k.l3_m));
            assert!((p - expect).norm() < 1e-15, "leg {leg}: {p}");
        }
    }

    #[test]
    fn stance_round_trip() {
        let k = kin();
        let q = Vector3::new(0.0, -0.8, 1.6);
        for leg in 0..NUM_LEGS {
            let p = k.foot_pos_hip(leg, &q);
            let back = k
                .inverse_kinematics(leg, &p, KneeDirection::Backward)
                .unwrap();
            assert!((back - q).norm() < 1e-12, "leg {leg}: {back}");
        }
    }

    #[test]
    fn link_lengths_are_kept() {
        let k = kin();
        let q = Vector3::new(0.3, -0.7, 1.2);
        for leg in 0..NUM_LEGS {
            let hip = k.hip_pos_hip(leg, &q);
            let knee = k.knee_pos_hip(leg, &q);
            let foot = k.foot_pos_hip(leg, &q);
            assert!((hip.norm() - k.l1_m).abs() < 1e-15);
            let thigh = knee - hip;
            let expect = (k.l2_m * k.l2_m + k.l4_m * k.l4_m).sqrt();
            assert!((thigh.norm() - expect).abs() < 1e-15);
            assert!(((foot - knee).norm() - k.l3_m).abs() < 1e-15);
        }
    }

    /// The position formulas of cheetah-interface.md, written out again from the text.
    fn upstream_foot(k: &LegKinematics, leg: usize, q: [f64; 3]) -> [f64; 3] {
        let (l1, l2, l3, l4) = (k.l1_m, k.l2_m, k.l3_m, k.l4_m);
        let s = if leg == 0 || leg == 2 { -1.0 } else { 1.0 };
        let [q0, q1, q2] = q;
        let px = l3 * (q1 + q2).sin() + l2 * q1.sin();
        let py = (l1 + l4) * s * q0.cos() + q0.sin() * (l3 * (q1 + q2).cos() + l2 * q1.cos());
        let pz = (l1 + l4) * s * q0.sin() - q0.cos() * (l3 * (q1 + q2).cos() + l2 * q1.cos());
        [px, py, pz]
    }

    #[test]
    fn matches_upstream_formulas() {
        for name in ["mini-cheetah", "mini-cheetah-paper"] {
            let k = LegKinematics::new(&RobotDescription::builtin(name).unwrap());
            for q in [
                [0.0, -0.8, 1.6],
                [0.3, -1.2566, 2.3562],
                [-0.7, 0.4, 0.9],
                [1.1, -3.5, 2.7],
                [-0.2, 2.5, -1.0],
            ] {
                for leg in 0..NUM_LEGS {
                    let p = k.foot_pos_hip(leg, &Vector3::from(q));
                    let e = upstream_foot(&k, leg, q);
                    for i in 0..3 {
                        assert!(
                            (p[i] - e[i]).abs() < 1e-15,
                            "{name} leg {leg} q {q:?}: {p} vs {e:?}"
                        );
                    }
                }
            }
        }
    }

    fn fd_jacobian(k: &LegKinematics, leg: usize, q: &Vector3<f64>) -> Matrix3<f64> {
        let h = 1e-6;
        let mut j = Matrix3::zeros();
        for c in 0..3 {
            let mut qp = *q;
            let mut qm = *q;
            qp[c] += h;
            qm[c] -= h;
            let col = (k.foot_pos_hip(leg, &qp) - k.foot_pos_hip(leg, &qm)) / (2.0 * h);
            j.set_column(c, &col);
        }
        j
    }

    /// Upstream's stock back flip (config/mc_flip.dat, frames 0 and 100: front-pair joint angles,
    /// pair torques and the pair force (Fx, Fz) the feet apply on the ground) has the torques that
    /// tau = J^T f gives in sign. Its numbers come from another planar model, so only the signs
    /// are compared.
    #[test]
    fn torque_sign_matches_upstream_backflip() {
        let k = kin();
        // (hip, knee, tau_hip, tau_knee, fx, fz)
        for (q1, q2, t1, t2, fx, fz) in [
            (-1.257, 2.356, 15.60, -12.11, 72.09, -113.26),
            (-0.873, 2.285, 5.03, -9.71, 24.88, -59.83),
        ] {
            let q = Vector3::new(0.0, q1, q2);
            for leg in 0..2 {
                let tau = k.joint_torque_from_foot_force(leg, &q, &Vector3::new(fx, 0.0, fz));
                assert_eq!(tau[1].signum(), f64::signum(t1), "{tau}");
                assert_eq!(tau[2].signum(), f64::signum(t2), "{tau}");
                let grf =
                    k.joint_torque_from_ground_reaction(leg, &q, &Vector3::new(-fx, 0.0, -fz));
                assert!((grf - tau).norm() < 1e-12);
            }
        }
    }

    #[test]
    fn joint_rates_invert_the_jacobian_and_singularity_is_an_error() {
        let k = kin();
        let q = Vector3::new(0.2, -0.8, 1.6);
        let qd = Vector3::new(1.0, -2.0, 3.0);
        for leg in 0..NUM_LEGS {
            let v = k.foot_jacobian_hip(leg, &q) * qd;
            let back = k.joint_vel_from_foot_vel(leg, &q, &v).unwrap();
            assert!((back - qd).norm() < 1e-9, "{back}");
            // det J = -l2 l3 a sin(q2)
            let j = k.foot_jacobian_hip(leg, &q);
            let a = k.l3_m * (q[1] + q[2]).cos() + k.l2_m * q[1].cos();
            let det = -k.l2_m * k.l3_m * a * q[2].sin();
            assert!((j.determinant() - det).abs() < 1e-15);
        }
        let straight = Vector3::new(0.1, 0.3, 0.0);
        assert!(matches!(
            k.joint_vel_from_foot_vel(0, &straight, &Vector3::new(0.0, 0.0, 1.0)),
            Err(IkError::Singular { .. })
        ));
        assert!(matches!(
            k.joint_vel_from_foot_vel(0, &q, &Vector3::new(f64::NAN, 0.0, 1.0)),
            Err(IkError::NonFinite { .. })
        ));
    }

    use proptest::prelude::*;

    fn limits() -> (Vector3<f64>, Vector3<f64>) {
        let r = RobotDescription::builtin("mini-cheetah").unwrap();
        (
            Vector3::from(r.joints.q_min_rad),
            Vector3::from(r.joints.q_max_rad),
        )
    }

    /// A joint configuration inside the joint limits, from three unit samples.
    fn within_limits(u: [f64; 3]) -> Vector3<f64> {
        let (lo, hi) = limits();
        Vector3::from_fn(|i, _| lo[i] + u[i] * (hi[i] - lo[i]))
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 4000, max_global_rejects: 40_000, ..ProptestConfig::default() })]

        /// FK then IK returns the joint angles over the joint limits of every leg, for the
        /// principal branch (foot below the hip in the leg plane, q1 in (-pi, pi]) and both
        /// elbows (the Forward elbow mirrors the knee range).
        #[test]
        fn fk_then_ik_round_trips(u0 in 0.0..1.0f64, u1 in 0.0..1.0f64, u2 in 0.0..1.0f64,
                                  leg in 0usize..4, forward in any::<bool>()) {
            for name in ["mini-cheetah", "mini-cheetah-paper"] {
                let k = LegKinematics::new(&RobotDescription::builtin(name).unwrap());
                let mut q = within_limits([u0, u1, u2]);
                prop_assume!(q[1].abs() < PI);
                let knee = if forward { q[2] = -q[2]; KneeDirection::Forward } else { KneeDirection::Backward };
                let a = k.l3_m * (q[1] + q[2]).cos() + k.l2_m * q[1].cos();
                prop_assume!(a > 1e-3);
                let p = k.foot_pos_hip(leg, &q);
                let back = k.inverse_kinematics(leg, &p, knee).unwrap();
                prop_assert!((back - q).amax() < 1e-9, "{} leg {} q {} -> {}", name, leg, q, back);
                prop_assert!((k.foot_pos_hip(leg, &back) - p).amax() < 1e-12);
            }
        }

        /// Over the whole joint range (legs over the body, q1 beyond +-pi), the IK that follows a
        /// reference picks the configuration the foot came from.
        #[test]
        fn ik_near_reference_round_trips(u0 in 0.0..1.0f64, u1 in 0.0..1.0f64, u2 in 0.0..1.0f64,
                                         leg in 0usize..4, d in prop::array::uniform3(-0.05..0.05f64)) {
            let k = kin();
            let q = within_limits([u0, u1, u2]);
            let a = k.l3_m * (q[1] + q[2]).cos() + k.l2_m * q[1].cos();
            prop_assume!(a.abs() > 0.01);
            let p = k.foot_pos_hip(leg, &q);
            let back = k.inverse_kinematics_near(leg, &p, &(q + Vector3::from(d))).unwrap();
            prop_assert!((back - q).amax() < 1e-9, "leg {} q {} -> {}", leg, q, back);
        }

        /// The sines and cosines the IK returns with its angles are those of the angles, on
        /// every branch the near IK may pick (the planner uses them for the Jacobian and the
        /// joint positions instead of computing them again), and the angles stay in (-pi, pi].
        #[test]
        fn ik_trig_is_the_trig_of_its_angles(x in -0.45..0.45f64, y in -0.45..0.45f64,
                                             z in -0.45..0.45f64, leg in 0usize..4,
                                             r in prop::array::uniform3(-7.0..7.0f64)) {
            let k = kin();
            let p = Vector3::new(x, y, z);
            let same = |q: &Vector3<f64>, tr: &LegTrig| {
                let want = LegTrig::new(q);
                [(tr.s0, want.s0), (tr.c0, want.c0), (tr.s1, want.s1), (tr.c1, want.c1),
                 (tr.s12, want.s12), (tr.c12, want.c12)]
                    .iter()
                    .all(|(got, want)| (got - want).abs() < 1e-12)
            };
            for knee in [KneeDirection::Backward, KneeDirection::Forward] {
                if let Ok((q, tr)) = k.inverse_kinematics_trig(leg, &p, knee) {
                    prop_assert!(same(&q, &tr), "leg {} p {} q {}", leg, p, q);
                    prop_assert!(q[0] > -PI && q[0] <= PI && q[1] > -PI && q[1] <= PI);
                    prop_assert!((k.foot_pos_hip_trig(leg, &tr) - p).amax() < 1e-9);
                }
            }
            if let Ok((q, tr)) = k.inverse_kinematics_near_trig(leg, &p, &Vector3::from(r)) {
                prop_assert!(same(&q, &tr), "leg {} p {} near {:?}: q {}", leg, p, r, q);
            }
        }

        #[test]
        fn jacobian_matches_finite_differences(u0 in 0.0..1.0f64, u1 in 0.0..1.0f64, u2 in 0.0..1.0f64,
                                               leg in 0usize..4) {
            let k = kin();
            let q = within_limits([u0, u1, u2]);
            let (p, j) = k.foot_pos_and_jacobian_hip(leg, &q);
            prop_assert!((p - k.foot_pos_hip(leg, &q)).amax() == 0.0);
            let fd = fd_jacobian(&k, leg, &q);
            prop_assert!((j - fd).amax() < 1e-6, "{} vs {}", j, fd);
            // tau = J^T f is the gradient of the work f . p(q).
            let f = Vector3::new(30.0, -10.0, -90.0);
            let tau = k.joint_torque_from_foot_force(leg, &q, &f);
            prop_assert!((tau - fd.transpose() * f).amax() < 1e-4);
        }

        /// Random targets, in reach or not, finite or not: never a panic, and every answer is
        /// either an error or a configuration that reaches the target.
        #[test]
        fn ik_never_panics(x in -0.6..0.6f64, y in -0.6..0.6f64, z in -0.6..0.6f64,
                           leg in 0usize..6, bad in 0usize..4) {
            let k = kin();
            let mut p = Vector3::new(x, y, z);
            if bad == 1 { p[leg % 3] = f64::NAN; }
            if bad == 2 { p[leg % 3] = f64::INFINITY; }
            match k.inverse_kinematics(leg, &p, KneeDirection::Backward) {
                Ok(q) => prop_assert!((k.foot_pos_hip(leg, &q) - p).amax() < 1e-9),
                Err(IkError::NonFinite { .. }) => prop_assert!(bad == 1 || bad == 2),
                Err(IkError::BadLeg { .. }) => prop_assert!(leg >= 4),
                Err(IkError::OutOfReach { distance_m, reach_min_m, reach_max_m, .. }) => {
                    prop_assert!(distance_m < reach_min_m || distance_m > reach_max_m)
                }
                Err(IkError::InsideAbadCylinder { radial_m, min_radial_m, .. }) => {
                    prop_assert!(radial_m < min_radial_m)
                }
                Err(e) => prop_assert!(false, "unexpected {}", e),
            }
        }
    }

    #[test]
    fn unreachable_and_nan_are_errors() {
        let k = kin();
        let far = Vector3::new(0.0, 0.0, -1.0);
        assert!(matches!(
            k.inverse_kinematics(0, &far, KneeDirection::Backward),
            Err(IkError::OutOfReach { .. })
        ));
        let axis = Vector3::new(0.2, 0.0, 0.0);
        assert!(matches!(
            k.inverse_kinematics(1, &axis, KneeDirection::Backward),
            Err(IkError::InsideAbadCylinder { .. })
        ));
        let nan = Vector3::new(f64::NAN, 0.0, -0.3);
        assert!(matches!(
            k.inverse_kinematics(2, &nan, KneeDirection::Forward),
            Err(IkError::NonFinite { .. })
        ));
        assert!(matches!(
            k.inverse_kinematics(4, &far, KneeDirection::Forward),
            Err(IkError::BadLeg { leg: 4 })
        ));
    }
}
