//! The legs at each sample: stance legs by inverse kinematics on the feet the body carries (joint
//! rates and `tau = J^T f` through `robot::kinematics`' Jacobian), swing legs on a quintic path
//! to the landing posture with a tuck, and the legs the plane's symmetry mirrors.
use super::{BodySample, JumpProblem, Phase, Plan};
use crate::planner::task::MotionPlane;
use crate::robot::com::centroidal_body;
use crate::robot::kinematics::{KneeDirection, LegTrig};
use crate::robot::NUM_LEGS;
use nalgebra::{Rotation3, Vector3};

/// The body and the legs at one instant.
#[derive(Clone, Copy, Debug)]
pub struct Sample {
    pub t_s: f64,
    pub body: BodySample,
    pub q: [Vector3<f64>; NUM_LEGS],
    pub qd: [Vector3<f64>; NUM_LEGS],
    pub tau: [Vector3<f64>; NUM_LEGS],
    /// World positions of the hip (thigh) pivot, knee and foot of each leg, m.
    pub hip_world: [Vector3<f64>; NUM_LEGS],
    pub knee_world: [Vector3<f64>; NUM_LEGS],
    pub foot_world: [Vector3<f64>; NUM_LEGS],
    /// Kinematics failed for this sample (IK out of reach or singular rates); values are stale.
    pub kinematics_failed: bool,
}

impl Default for Sample {
    fn default() -> Self {
        let z = Vector3::zeros();
        Sample {
            t_s: 0.0,
            body: BodySample {
                phase: Phase::FourFeet,
                com_pos_world: z,
                com_vel_world: z,
                theta_rad: 0.0,
                omega_rad_s: 0.0,
                rot_world_body: Rotation3::identity(),
                omega_body: z,
                grf_world: [z; NUM_LEGS],
                contact: [true; NUM_LEGS],
            },
            q: [z; NUM_LEGS],
            qd: [z; NUM_LEGS],
            tau: [z; NUM_LEGS],
            hip_world: [z; NUM_LEGS],
            knee_world: [z; NUM_LEGS],
            foot_world: [z; NUM_LEGS],
            kinematics_failed: false,
        }
    }
}

/// A stance leg at one sample: joint angles, rates, torques, and the sines of the angles.
type StanceLeg = (Vector3<f64>, Vector3<f64>, Vector3<f64>, LegTrig);

/// Swing state of one leg: joint angles and rates at lift-off.
#[derive(Clone, Copy, Debug, Default)]
pub struct SwingStart {
    pub started: bool,
    pub t_lift: f64,
    pub q0: Vector3<f64>,
    pub v0: Vector3<f64>,
    /// Landing posture: the stand foot position, dropped onto the landing ground at the actual
    /// touchdown pose (so a landing within the attitude tolerance puts every foot exactly on the
    /// ground at touchdown, none below it before).
    pub q_land: Vector3<f64>,
}

/// Sequential state of a walk over the samples (IK branch tracking, swing starts).
#[derive(Clone, Copy, Debug, Default)]
pub struct Walker {
    pub q_prev: [Vector3<f64>; NUM_LEGS],
    pub swing: [SwingStart; NUM_LEGS],
}

impl JumpProblem {
    /// For a leg not in `computed_legs`: the computed leg it copies, and whether it mirrors
    /// left/right (sagittal: legs 1, 3 mirror 0, 2) or front/back (lateral: legs 2, 3 copy 0, 1).
    pub fn mirror_of(&self, leg: usize) -> Option<usize> {
        match self.plane {
            MotionPlane::Sagittal => match leg {
                1 => Some(0),
                3 => Some(2),
                _ => None,
            },
            MotionPlane::Lateral => match leg {
                2 => Some(0),
                3 => Some(1),
                _ => None,
            },
            MotionPlane::Yaw => None,
        }
    }

    /// A stance foot in the hip frame and its velocity relative to the body, from the body pose.
    #[inline]
    pub fn stance_foot_hip(
        &self,
        plan: &Plan,
        body: &BodySample,
        leg: usize,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let rel_world = plan.foot_world[leg] - body.com_pos_world;
        let p_body = body.rot_world_body.inverse_transform_vector(&rel_world);
        let v_rel = body
            .rot_world_body
            .inverse_transform_vector(&(-body.com_vel_world))
            - body.omega_body.cross(&p_body);
        (
            p_body - Vector3::from(self.robot.abad_pivot_body_m(leg)),
            v_rel,
        )
    }

    /// How far a hip-frame foot target lies outside the leg's reach, m (0 inside).
    #[inline]
    pub fn reach_excess(&self, leg: usize, p: &Vector3<f64>) -> f64 {
        let lat = self.kin.l1_m + self.kin.l4_m;
        let radial = p[1].hypot(p[2]);
        let mut ex = (lat - radial).max(0.0);
        let a_sq = (radial * radial - lat * lat).max(0.0);
        let d = (p[0] * p[0] + a_sq).sqrt();
        let (l2, l3) = (self.kin.l2_m, self.kin.l3_m);
        ex += (d - (l2 + l3)).max(0.0) + ((l2 - l3).abs() - d).max(0.0);
        let _ = leg;
        ex
    }

    /// Everything at time `t`: body, joint angles by IK (tracking the branch of the previous
    /// sample), rates, torques and joint positions. `walker` carries the sequential state.
    pub fn sample(&self, plan: &Plan, t: f64, walker: &mut Walker, out: &mut Sample) {
        self.sample_with_body(plan, t, self.body_at(plan, t), walker, out);
    }

    /// [`Self::sample`] with the body at `t` already known (`body == self.body_at(plan, t)`): the
    /// fitness reuses the bodies of its force pass.
    pub fn sample_with_body(
        &self,
        plan: &Plan,
        t: f64,
        body: BodySample,
        walker: &mut Walker,
        out: &mut Sample,
    ) {
        out.t_s = t;
        out.body = body;
        out.kinematics_failed = false;
        for &leg in self.computed_legs {
            let mut trig = None;
            let (q, qd, tau) = if out.body.contact[leg] {
                match self.stance_leg(plan, &out.body, leg, &walker.q_prev[leg]) {
                    Some((q, qd, tau, tr)) => {
                        trig = Some(tr);
                        (q, qd, tau)
                    }
                    None => {
                        out.kinematics_failed = true;
                        (walker.q_prev[leg], Vector3::zeros(), Vector3::zeros())
                    }
                }
            } else {
                if !walker.swing[leg].started {
                    let t_lift = if self.first_pair.contains(&leg) && self.plane != MotionPlane::Yaw
                    {
                        plan.t1
                    } else {
                        plan.t2
                    };
                    // Lift-off state: the stance kinematics at the lift-off instant.
                    let mut b = self.body_at(plan, t_lift.min(t));
                    b.contact[leg] = true;
                    // The swing starts from the lift-off angles at rest: carrying the stance rates
                    // on would keep the foot moving down relative to the body, into the floor as
                    // soon as the body decelerates in flight; frozen joints lift it with the body.
                    let q0 = match self.stance_leg(plan, &b, leg, &walker.q_prev[leg]) {
                        Some((q, _, _, _)) => q,
                        None => {
                            out.kinematics_failed = true;
                            walker.q_prev[leg]
                        }
                    };
                    let v0 = Vector3::zeros();
                    let q_land = match self.landing_posture(plan, leg) {
                        Some(q) => q,
                        None => {
                            out.kinematics_failed = true;
                            self.q_land[leg]
                        }
                    };
                    walker.swing[leg] = SwingStart {
                        started: true,
                        t_lift,
                        q0,
                        v0,
                        q_land,
                    };
                }
                let (q, qd) = self.swing_leg(plan, leg, &walker.swing[leg], t);
                (q, qd, Vector3::zeros())
            };
            walker.q_prev[leg] = q;
            out.q[leg] = q;
            out.qd[leg] = qd;
            out.tau[leg] = tau;
            let body = out.body;
            let trig = trig.unwrap_or_else(|| LegTrig::new(&q));
            self.joint_positions(&body, leg, &trig, out);
        }
        for leg in 0..NUM_LEGS {
            if let Some(src) = self.mirror_of(leg) {
                out.q[leg] = self.mirrored_joints(&out.q[src]);
                out.qd[leg] = self.mirrored_joints(&out.qd[src]);
                out.tau[leg] = self.mirrored_joints(&out.tau[src]);
                let (hip, knee, foot) =
                    (out.hip_world[src], out.knee_world[src], out.foot_world[src]);
                match self.plane {
                    MotionPlane::Sagittal => {
                        let my = |v: Vector3<f64>| Vector3::new(v[0], -v[1], v[2]);
                        out.hip_world[leg] = my(hip);
                        out.knee_world[leg] = my(knee);
                        out.foot_world[leg] = my(foot);
                    }
                    _ => {
                        let mx = |v: Vector3<f64>| Vector3::new(-v[0], v[1], v[2]);
                        out.hip_world[leg] = mx(hip);
                        out.knee_world[leg] = mx(knee);
                        out.foot_world[leg] = mx(foot);
                    }
                }
                walker.q_prev[leg] = out.q[leg];
            }
        }
    }

    /// A mirrored leg's joint angles, rates or torques from its source leg's ([`Self::mirror_of`]):
    /// the sagittal plane's left/right mirror flips the ab/ad joint, the lateral plane's
    /// front/back copy keeps all three.
    #[inline]
    pub(super) fn mirrored_joints(&self, v: &Vector3<f64>) -> Vector3<f64> {
        match self.plane {
            MotionPlane::Sagittal => Vector3::new(-v[0], v[1], v[2]),
            _ => *v,
        }
    }

    /// The whole robot's angular momentum about the motion's axis per unit trunk rate about it
    /// (kg m^2), at the pose of `body` with the feet of `plan` held on the ground: with all four
    /// down, and with the last pair down and the first pair turning with the trunk. The rigid body
    /// turns its whole inertia with the trunk; with feet held, the stance legs turn less than the
    /// trunk, so the moment of the ground's forces turns the trunk faster than it would turn the
    /// rigid body, and at lift-off the robot carries this inertia's momentum, not the rigid body's
    /// (docs/formulation.md section 3). `None` where a leg cannot reach its foot.
    pub fn held_feet_inertias(&self, plan: &Plan, body: &BodySample) -> Option<(f64, f64)> {
        let mut b = *body;
        b.com_vel_world = Vector3::zeros();
        b.omega_rad_s = 1.0;
        b.omega_body = Vector3::from(self.plane.rotation_axis());
        b.grf_world = [Vector3::zeros(); NUM_LEGS];
        let mut q = [0.0; 12];
        let mut qd = [0.0; 12];
        for leg in 0..NUM_LEGS {
            let (ql, qdl, _, _) = self.stance_leg(plan, &b, leg, &self.q_start[leg])?;
            for j in 0..3 {
                q[leg * 3 + j] = ql[j];
                qd[leg * 3 + j] = qdl[j];
            }
        }
        let rot = b.rot_world_body.matrix();
        let axis_world = rot * b.omega_body;
        let about_axis = |q: &[f64; 12], qd: &[f64; 12]| {
            centroidal_body(&self.robot, q, qd)
                .ang_momentum_world(rot, &b.omega_body)
                .dot(&axis_world)
        };
        let all_down = about_axis(&q, &qd);
        for leg in self.first_pair {
            qd[leg * 3..leg * 3 + 3].fill(0.0);
        }
        Some((all_down, about_axis(&q, &qd)))
    }

    pub(super) fn stance_leg(
        &self,
        plan: &Plan,
        body: &BodySample,
        leg: usize,
        q_ref: &Vector3<f64>,
    ) -> Option<StanceLeg> {
        let (p, v) = self.stance_foot_hip(plan, body, leg);
        // The closed-form branch with the foot below the hip is the usual one; only when the
        // body has turned far (a flip) is the branch nearest the previous sample searched. A
        // flip's stance leg comes near the ab/ad axis (at lift-off, the leg along the trunk),
        // where the closed form's two ab/ad branches meet and its ab/ad angle can switch by
        // 0.2-0.5 rad between samples, a step the trajectory file refuses: in a flip an ab/ad
        // step beyond the file's rule is such a switch, and the nearest branch is searched then
        // too. (The jumps keep the test they had: applied to them, it changed which designs DE
        // finds, not a file that failed to load; the checker applies the file's rule to all.)
        let abad_switch = |q: &Vector3<f64>| {
            self.task.motion.is_flip()
                && (q[0] - q_ref[0]).abs() > crate::trajectory::MAX_FRAME_STEP_RAD
        };
        let (q, trig) = match self
            .kin
            .inverse_kinematics_trig(leg, &p, KneeDirection::Backward)
        {
            Ok((q, trig)) if (q - q_ref).amax() < 0.5 && !abad_switch(&q) => (q, trig),
            _ => self.kin.inverse_kinematics_near_trig(leg, &p, q_ref).ok()?,
        };
        // One Jacobian for both the rates and the torques, and the IK's sines for it and the
        // joint positions.
        let j = self.kin.foot_jacobian_hip_trig(leg, &trig);
        let det = j.determinant();
        let scale = self.kin.l2_m * self.kin.l3_m * (self.kin.l2_m + self.kin.l3_m);
        if det.abs() <= 1e-9 * scale {
            return None;
        }
        let qd = j.try_inverse()? * v;
        let f_foot_hip = -body
            .rot_world_body
            .inverse_transform_vector(&body.grf_world[leg]);
        let tau = j.tr_mul(&f_foot_hip);
        Some((q, qd, tau, trig))
    }

    /// Swing path: a quintic from the lift-off angles and rates to the landing posture at rest at
    /// touchdown, plus a tuck bump toward the folded posture (`TuckPeak::bump`, where
    /// `JumpProblem::tuck_peak` says).
    pub fn swing_leg(
        &self,
        plan: &Plan,
        leg: usize,
        sw: &SwingStart,
        t: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let d = (plan.t3 - sw.t_lift).max(1e-6);
        let tau = (t - sw.t_lift).clamp(0.0, d);
        let u = tau / d;
        let (w, wd) = self.tuck_peak.bump(u, d);
        let mut q = Vector3::zeros();
        let mut qd = Vector3::zeros();
        // The powers once per leg, not per joint (the same values, so the same results).
        let (d3, d4, d5) = (d.powi(3), d.powi(4), d.powi(5));
        let (tau3, tau4, tau5) = (tau.powi(3), tau.powi(4), tau.powi(5));
        for j in 0..3 {
            let (q0, v0, ql) = (sw.q0[j], sw.v0[j], sw.q_land[j]);
            let h = ql - q0;
            let a3 = (10.0 * h - 6.0 * v0 * d) / d3;
            let a4 = (-15.0 * h + 8.0 * v0 * d) / d4;
            let a5 = (6.0 * h - 3.0 * v0 * d) / d5;
            let bump = plan.tuck * (self.q_tuck[leg][j] - ql);
            q[j] = q0 + v0 * tau + a3 * tau3 + a4 * tau4 + a5 * tau5 + bump * w;
            qd[j] = v0 + 3.0 * a3 * tau * tau + 4.0 * a4 * tau3 + 5.0 * a5 * tau4 + bump * wd;
        }
        (q, qd)
    }

    /// Joint angles that put the foot of `leg` on the landing ground below where the stand posture
    /// would put it, at the touchdown pose of `plan`.
    pub fn landing_posture(&self, plan: &Plan, leg: usize) -> Option<Vector3<f64>> {
        self.landing_posture_at(&self.body_at(plan, plan.t3), leg)
    }

    /// [`Self::landing_posture`] at the touchdown pose `body`. An aimed plan's legs land for the
    /// pose without the aim (`unaimed`), the one the robot arrives at: the aim turns the trunk's
    /// plan, not the ground the feet meet (a flip aimed 0.6 rad further would otherwise reach for
    /// the floor with a trunk pitched 0.6 rad, out of the legs' reach).
    pub fn landing_posture_at(&self, body: &BodySample, leg: usize) -> Option<Vector3<f64>> {
        let body = &self.unaimed(body);
        let pivot = Vector3::from(self.robot.abad_pivot_body_m(leg));
        let stand = self.kin.foot_pos_hip(leg, &self.q_land[leg]);
        let mut foot = body.com_pos_world + body.rot_world_body * (pivot + stand);
        self.keep_off_the_edge(&mut foot);
        foot[2] = self.ground_height(self.travel_coord(&foot));
        let p = body
            .rot_world_body
            .inverse_transform_vector(&(foot - body.com_pos_world))
            - pivot;
        self.kin
            .inverse_kinematics_near(leg, &p, &self.q_land[leg])
            .ok()
    }

    /// Moves a landing foot that would come down within the judge's position limit
    /// (`judge::LIMITS.position_m`) of a platform's edge to that distance beyond it, along the
    /// travel axis, towards the landing CoM: a touchdown the judge accepts then keeps the foot on
    /// the platform. Where the stand puts them, the paper robot's trailing feet on the 27 cm desk
    /// (edge 0.3 m, CoM landing 0.5 m ahead) came down 2 mm from the edge, slid off it and left
    /// the robot resting pitched 0.33 rad across the edge.
    fn keep_off_the_edge(&self, foot: &mut Vector3<f64>) {
        let (Some(axis), true) = (self.plane.travel_axis(), self.task.dz_m != 0.0) else {
            return;
        };
        let margin = crate::judge::LIMITS.position_m;
        if self.beyond_edge_m(foot[axis]) < margin {
            foot[axis] = self.task.platform_edge_m + self.travel_sign() * margin;
        }
    }

    /// The hip, knee and foot of `leg` in the world from the sines of its angles.
    fn joint_positions(&self, body: &BodySample, leg: usize, tr: &LegTrig, out: &mut Sample) {
        let [hip, knee, foot] = self.kin.joint_positions_hip(leg, tr);
        let pivot = Vector3::from(self.robot.abad_pivot_body_m(leg));
        let to_world =
            |p_hip: Vector3<f64>| body.com_pos_world + body.rot_world_body * (p_hip + pivot);
        out.hip_world[leg] = to_world(hip);
        out.knee_world[leg] = to_world(knee);
        out.foot_world[leg] = to_world(foot);
    }
}
