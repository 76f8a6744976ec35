//! The flight's turn of the trunk from the whole robot: in flight the angular momentum about the
//! CoM is conserved, and the trunk turns by what the legs' swing leaves it. About the motion's
//! axis (for the sagittal and lateral plans exact: their legs mirror each other, so no product of
//! inertia couples the axis to another) the trunk's rate is `(L - h(q, qd)) / I(q)`, with `I` the
//! whole robot's inertia about its CoM with the joints at `q` and `h` the momentum of the joints'
//! motion alone (`robot::com::centroidal_body`). Over the planned swing (lift-off angles at rest,
//! the quintic with its tuck to the landing posture: `legs::swing_leg`) the turn is affine in the
//! lift-off momentum, `a L - b`, which the decode uses both ways: a last-pair plan's turn from its
//! momentum, an all-feet or spin plan's momentum from the turn it needs (docs/formulation.md
//! section 3, "Flight").
use super::{BodySample, JumpProblem, Plan, SwingStart};
use crate::planner::task::MotionPlane;
use crate::robot::com::centroidal_body;
use crate::robot::NUM_LEGS;
use nalgebra::Vector3;

/// Simpson intervals over the flight: the swing is a quintic plus a cubic bump in time and the
/// inertia a smooth function of the angles, so 8 intervals integrate the turn to within 1e-3 rad
/// of 512 (`eight_simpson_intervals_integrate_the_flight_turn`). The checker re-derives the turn
/// over the trajectory's 2 ms frames.
pub const FLIGHT_TURN_INTERVALS: usize = 8;

/// The trunk's turn in flight about the motion's axis as a function of the momentum it lifts off
/// with: `turn = per_momentum * L - of_swing`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FlightTurn {
    /// `integral dt / I(q(t))` over the flight, rad per N m s.
    pub per_momentum_rad_per_n_m_s: f64,
    /// `integral h(q, qd) / I(q) dt`: the turn the legs' swing takes from the trunk, rad.
    pub of_swing_rad: f64,
}

impl FlightTurn {
    /// The turn of a flight that lifts off with momentum `l` about the axis, rad.
    pub fn turn_rad(&self, l_n_m_s: f64) -> f64 {
        self.per_momentum_rad_per_n_m_s * l_n_m_s - self.of_swing_rad
    }

    /// The lift-off momentum about the axis that turns the trunk by `turn_rad`, N m s.
    pub fn momentum_for(&self, turn_rad: f64) -> f64 {
        (turn_rad + self.of_swing_rad) / self.per_momentum_rad_per_n_m_s
    }
}

impl JumpProblem {
    /// The flight's turn of a plan whose first pair lifts off at the pose `first_lift` (at
    /// `plan.t1`), whose other legs lift off at `last_lift` (at `plan.t2`), and which touches
    /// down at the pose `touchdown` at `plan.t3`: the swing of `legs::Walker` from those lift-off
    /// angles to the landing posture at `touchdown`. `None` where a leg cannot reach.
    pub fn flight_turn(
        &self,
        plan: &Plan,
        first_lift: &BodySample,
        last_lift: &BodySample,
        touchdown: &BodySample,
    ) -> Option<FlightTurn> {
        self.flight_turn_over(
            plan,
            first_lift,
            last_lift,
            touchdown,
            FLIGHT_TURN_INTERVALS,
        )
    }

    /// [`Self::flight_turn`] with `n` (even) Simpson intervals.
    fn flight_turn_over(
        &self,
        plan: &Plan,
        first_lift: &BodySample,
        last_lift: &BodySample,
        touchdown: &BodySample,
        n: usize,
    ) -> Option<FlightTurn> {
        let tf = plan.t3 - plan.t2;
        if tf.is_nan() || tf <= 0.0 {
            return None;
        }
        let mut swing = [SwingStart::default(); NUM_LEGS];
        for &leg in self.computed_legs {
            let first = self.first_pair.contains(&leg) && self.plane != MotionPlane::Yaw;
            let (t_lift, lift) = if first {
                (plan.t1, first_lift)
            } else {
                (plan.t2, last_lift)
            };
            let mut b = *lift;
            b.contact[leg] = true;
            // The walker reaches the lift-off angles by tracking the IK branch from the start;
            // the branch it tracks is the one near the start angles with the joint of the
            // motion's plane (the hip in pitch, the ab/ad in roll) turned by the trunk's angle,
            // as a foot held on the ground turns relative to the trunk.
            let mut q_ref = self.q_start[leg];
            match self.plane {
                MotionPlane::Sagittal => q_ref[1] += lift.theta_rad,
                MotionPlane::Lateral => q_ref[0] += lift.theta_rad,
                MotionPlane::Yaw => {}
            }
            let (q0, _, _, _) = self.stance_leg(plan, &b, leg, &q_ref)?;
            swing[leg] = SwingStart {
                started: true,
                t_lift,
                q0,
                v0: Vector3::zeros(),
                q_land: self.landing_posture_at(touchdown, leg)?,
            };
        }
        let axis = Vector3::from(self.plane.rotation_axis());
        let (mut a, mut b) = (0.0, 0.0);
        let (mut q, mut qd) = ([0.0; 12], [0.0; 12]);
        for i in 0..=n {
            let t = plan.t2 + tf * i as f64 / n as f64;
            let mut legs = [(Vector3::zeros(), Vector3::zeros()); NUM_LEGS];
            for &leg in self.computed_legs {
                legs[leg] = self.swing_leg(plan, leg, &swing[leg], t);
            }
            for leg in 0..NUM_LEGS {
                if let Some(src) = self.mirror_of(leg) {
                    let (qs, qds) = legs[src];
                    legs[leg] = (self.mirrored_joints(&qs), self.mirrored_joints(&qds));
                }
            }
            for (leg, (ql, qdl)) in legs.iter().enumerate() {
                for j in 0..3 {
                    q[leg * 3 + j] = ql[j];
                    qd[leg * 3 + j] = qdl[j];
                }
            }
            let c = centroidal_body(&self.robot, &q, &qd);
            let inertia = axis.dot(&(c.inertia_com_kg_m2 * axis));
            let h = axis.dot(&c.ang_momentum_n_m_s);
            let weight = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            } * tf
                / (3.0 * n as f64);
            a += weight / inertia;
            b += weight * h / inertia;
        }
        Some(FlightTurn {
            per_momentum_rad_per_n_m_s: a,
            of_swing_rad: b,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::constraints::planner_de_settings;
    use crate::planner::plan::plan;
    use crate::planner::task::{MotionKind, Task};
    use crate::robot::RobotDescription;

    /// A front flip's and a left flip's planned flight, integrated over the decode's 8 Simpson
    /// intervals and over 512: the turn agrees to 1e-3 rad at the take-off momentum (against a
    /// turn of 4-5 rad and the 17 mrad of the landing level).
    #[test]
    fn eight_simpson_intervals_integrate_the_flight_turn() {
        let robot = RobotDescription::builtin("mini-cheetah").unwrap();
        for motion in [MotionKind::FrontFlip, MotionKind::LeftFlip] {
            let p = plan(&robot, &Task::new(motion), &planner_de_settings(1)).unwrap();
            assert!(p.result.feasible(), "{motion}");
            let (problem, x) = (&p.problem, &p.result.best_x);
            let mut pl = Plan::default();
            assert!(problem.decode(x, &mut pl));
            let ft = pl.flight_turn.expect("the legs reach");
            let (first, last) = (problem.body_at(&pl, pl.t1), problem.body_at(&pl, pl.t2));
            let fine = problem
                .flight_turn_over(&pl, &first, &last, &problem.touchdown_pose(), 512)
                .unwrap();
            assert_eq!(
                problem.flight_turn(&pl, &first, &last, &problem.touchdown_pose()),
                Some(ft)
            );
            let ia2 = pl
                .held_feet_inertia_kg_m2
                .map_or(problem.inertia_axis_kg_m2, |h| h[1]);
            let l = pl.om_to * ia2;
            assert!(ft.turn_rad(l).abs() > 4.0, "{motion}: {}", ft.turn_rad(l));
            let err = (ft.turn_rad(l) - fine.turn_rad(l)).abs();
            assert!(err < 1e-3, "{motion}: {err} rad");
            assert!((ft.momentum_for(ft.turn_rad(l)) - l).abs() < 1e-12 * l.abs());
        }
    }
}
