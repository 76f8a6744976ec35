//! Requests (of both channels, `jump_request` and `interface_request`) on their way to the state
//! machine's one handler (`Controller::handle_request`): the per-period slot that keeps a flood
//! from queueing (one request per tick, one that stops or holds the robot before anything else,
//! every other request of the period dropped and counted), the request-number rule
//! (new, a repeat, or refused without locking anyone out), and the ranges a request's targets must
//! lie in. Nothing here allocates: the node calls [`RequestSlot::offer`] from its LCM handler and
//! [`RequestSlot::take`] once per tick.
use super::{Detail, JumpRequest, RequestMotion};
use crate::planner::model::JumpProblem;
use crate::planner::task::{
    MotionKind, Task, MAX_DZ_M, MAX_GROUND_OBSTACLE_M, MAX_ROTATION_DEG, MAX_TRAVEL_M,
};
use crate::robot::{RobotDescription, GRAVITY_M_S2};

/// How far past the last number acted on a new request number may jump. A number beyond it is
/// refused (BAD_REQUEST) and not recorded, so that no single request, `i64::MAX` included, can
/// leave later requests without a larger number: a sender counting by one never gets near it.
pub const REQUEST_NUMBER_WINDOW: i64 = 1 << 20;

/// What a request number is, against the last number acted on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NumberCheck {
    /// In `last + 1 ..= last + REQUEST_NUMBER_WINDOW` (`last` is 0 before any request).
    New,
    /// The number acted on last, again: ignored without a reply (a retransmission).
    Repeat,
    /// Refused with a reply, not recorded: older than the last (or not positive), or too far ahead.
    Refused,
}

/// The request-number rule. No arithmetic can overflow: `n > last >= 0` here.
pub fn check_number(n: i64, last: Option<i64>) -> NumberCheck {
    if last == Some(n) {
        return NumberCheck::Repeat;
    }
    let base = last.unwrap_or(0);
    if n <= base || n - base > REQUEST_NUMBER_WINDOW {
        NumberCheck::Refused
    } else {
        NumberCheck::New
    }
}

/// What a request may ask for: the planner's task bounds (`planner::task::MAX_TRAVEL_M`, ...),
/// inside which every library `jump-library` builds lies, narrowed to the robot's ballistic reach
/// ([`RequestLimits::for_robot`]). A target beyond them cannot be served by any trajectory this
/// project can produce for the robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RequestLimits {
    /// |target_dx_m|, |target_dy_m| and the obstacles' |x|, |y| and length, m.
    pub travel_m: f64,
    /// |target_dz_m|, m.
    pub dz_m: f64,
    /// |target_yaw_rad|, |target_pitch_rad|, rad.
    pub rotation_rad: f64,
    /// Obstacle height, m.
    pub obstacle_height_m: f64,
}

impl RequestLimits {
    /// The planner's task bounds alone.
    pub fn planner() -> Self {
        Self {
            travel_m: MAX_TRAVEL_M,
            dz_m: MAX_DZ_M,
            rotation_rad: MAX_ROTATION_DEG.to_radians(),
            obstacle_height_m: MAX_GROUND_OBSTACLE_M,
        }
    }

    /// The planner's bounds narrowed to how far and how high `robot` can jump at all: the
    /// planner's bound on the takeoff speed `v` (four legs at their torque limit over their
    /// stroke, `JumpProblem::v_max_m_s`) carries the CoM at most `v^2 / g` along flat ground and
    /// `v^2 / (2 g)` up. A robot whose legs cannot lift it reaches nowhere. (For `mini-cheetah`
    /// 1.96 m and 0.98 m, for `mini-cheetah-paper` 1.48 m and 0.74 m: the planner's 1.2 m and
    /// 0.5 m are the tighter bounds for both.)
    pub fn for_robot(robot: &RobotDescription) -> Self {
        let v = JumpProblem::new(robot, &Task::reference(MotionKind::FrontJump))
            .map_or(0.0, |p| p.v_max_m_s);
        let reach = v * v / GRAVITY_M_S2;
        let planner = Self::planner();
        Self {
            travel_m: planner.travel_m.min(reach),
            dz_m: planner.dz_m.min(0.5 * reach),
            ..planner
        }
    }

    /// The first target outside its range, as the reply's detail (non-finite values first).
    pub fn check(&self, req: &JumpRequest) -> Option<Detail> {
        let [ox, oy, olen, owidth, oheight] = req.obstacle_extent_m;
        let fields = [
            ("target_dx_m", req.target_dx_m, self.travel_m),
            ("target_dy_m", req.target_dy_m, self.travel_m),
            ("target_dz_m", req.target_dz_m, self.dz_m),
            ("target_yaw_rad", req.target_yaw_rad, self.rotation_rad),
            ("target_pitch_rad", req.target_pitch_rad, self.rotation_rad),
            ("obstacle_x_m", ox, self.travel_m),
            ("obstacle_y_m", oy, self.travel_m),
            ("obstacle_length_m", olen, self.travel_m),
            // A wall may be as wide as it likes; it only has to be a number.
            ("obstacle_width_m", owidth, f64::MAX),
            ("obstacle_height_m", oheight, self.obstacle_height_m),
        ];
        if let Some((field, _, _)) = fields.iter().find(|(_, v, _)| !v.is_finite()) {
            return Some(Detail::NonFiniteTarget { field });
        }
        if !req.obstacles_valid {
            return Some(Detail::NonFiniteTarget {
                field: "obstacle_*",
            });
        }
        fields
            .iter()
            .find(|(_, v, max)| v.abs() > *max)
            .map(|&(field, value, max)| Detail::TargetOutOfRange { field, value, max })
    }
}

/// A request that stops or holds the robot (cancel, stand, passive): a flood must not delay it.
pub fn stops_or_holds(motion: RequestMotion) -> bool {
    matches!(
        motion,
        RequestMotion::Cancel | RequestMotion::Stand | RequestMotion::Passive
    )
}

/// The requests that arrived in one control period, reduced to the one the next tick hands to the
/// controller: the newest that stops or holds the robot ([`stops_or_holds`]) if there is one,
/// else the newest request. Every other request of the period is dropped at once and counted, so
/// nothing waits longer than one tick and memory does not grow with the flood. `T` is what the
/// node keeps with a request (which `interface_request` to answer).
#[derive(Clone, Copy, Debug)]
pub struct RequestSlot<T: Copy = ()> {
    urgent: Option<(JumpRequest, T)>,
    other: Option<(JumpRequest, T)>,
    /// Requests offered so far.
    pub offered: u64,
    /// Requests dropped because another one of the same period went to the controller.
    pub superseded: u64,
    /// Requests handed to the controller.
    pub taken: u64,
}

impl<T: Copy> Default for RequestSlot<T> {
    fn default() -> Self {
        Self {
            urgent: None,
            other: None,
            offered: 0,
            superseded: 0,
            taken: 0,
        }
    }
}

impl<T: Copy> RequestSlot<T> {
    /// A request arrived (from the wire or the node's own `--auto-jump`), with the node's `tag`.
    pub fn offer(&mut self, req: JumpRequest, tag: T) {
        self.offered += 1;
        let slot = if stops_or_holds(req.motion) {
            &mut self.urgent
        } else {
            &mut self.other
        };
        if slot.replace((req, tag)).is_some() {
            self.superseded += 1;
        }
    }

    /// The request for this tick; whatever else is held is dropped and counted.
    pub fn take(&mut self) -> Option<(JumpRequest, T)> {
        let r = match (self.urgent.take(), self.other.take()) {
            (Some(c), Some(_)) => {
                self.superseded += 1;
                Some(c)
            }
            (c, o) => c.or(o),
        };
        self.taken += u64::from(r.is_some());
        r
    }

    /// Requests offered but neither taken nor dropped yet (at most two: this period's).
    pub fn pending(&self) -> u64 {
        self.offered - self.superseded - self.taken
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_new_repeated_or_refused_without_overflow() {
        assert_eq!(check_number(1, None), NumberCheck::New);
        assert_eq!(check_number(0, None), NumberCheck::Refused);
        assert_eq!(check_number(-5, None), NumberCheck::Refused);
        assert_eq!(check_number(i64::MAX, None), NumberCheck::Refused);
        assert_eq!(check_number(i64::MIN, Some(3)), NumberCheck::Refused);
        assert_eq!(check_number(3, Some(3)), NumberCheck::Repeat);
        assert_eq!(check_number(2, Some(3)), NumberCheck::Refused);
        assert_eq!(check_number(4, Some(3)), NumberCheck::New);
        assert_eq!(
            check_number(3 + REQUEST_NUMBER_WINDOW, Some(3)),
            NumberCheck::New
        );
        assert_eq!(
            check_number(4 + REQUEST_NUMBER_WINDOW, Some(3)),
            NumberCheck::Refused
        );
        let near = i64::MAX - 1;
        assert_eq!(check_number(i64::MAX, Some(near)), NumberCheck::New);
        assert_eq!(check_number(i64::MAX, Some(i64::MAX)), NumberCheck::Repeat);
    }

    #[test]
    fn the_slot_keeps_one_request_and_counts_the_rest() {
        let mut s = RequestSlot::default();
        assert_eq!(s.take(), None);
        for n in 1..=5 {
            s.offer(JumpRequest::new(n, RequestMotion::BackFlip), n);
        }
        s.offer(JumpRequest::new(6, RequestMotion::Cancel), 6);
        s.offer(JumpRequest::new(7, RequestMotion::BackFlip), 7);
        let (got, tag) = s.take().unwrap();
        assert_eq!(
            (got.request_number, got.motion, tag),
            (6, RequestMotion::Cancel, 6)
        );
        assert_eq!((s.offered, s.superseded, s.taken), (7, 6, 1));
        assert_eq!(s.take(), None, "nothing is carried to the next tick");
        s.offer(JumpRequest::new(8, RequestMotion::Passive), 8);
        s.offer(JumpRequest::new(9, RequestMotion::Stand), 9);
        // Both stop or hold: the newer one replaces the older at once.
        assert_eq!((s.pending(), s.superseded), (1, 7));
        assert_eq!(
            s.take().unwrap().1,
            9,
            "the newest request that stops or holds"
        );
        assert_eq!((s.superseded, s.pending()), (7, 0));
    }

    #[test]
    fn a_weaker_robot_reaches_less() {
        let robot = RobotDescription::builtin("mini-cheetah").unwrap();
        assert_eq!(RequestLimits::for_robot(&robot), RequestLimits::planner());
        let mut weak = robot.clone();
        weak.joints.tau_max_n_m = weak.joints.tau_max_n_m.map(|t| 0.2 * t);
        let l = RequestLimits::for_robot(&weak);
        assert!(l.travel_m < 0.5 * MAX_TRAVEL_M, "{l:?}");
        assert!((l.dz_m - 0.5 * l.travel_m).abs() < 1e-12);
        let mut r = JumpRequest::new(1, RequestMotion::FrontJump);
        r.target_dx_m = 0.9 * MAX_TRAVEL_M;
        assert_eq!(RequestLimits::planner().check(&r), None);
        assert!(matches!(
            l.check(&r),
            Some(Detail::TargetOutOfRange {
                field: "target_dx_m",
                ..
            })
        ));
        let mut lame = robot;
        lame.joints.tau_max_n_m = [1e-3; 3];
        assert_eq!(RequestLimits::for_robot(&lame).travel_m, 0.0);
    }

    #[test]
    fn absurd_targets_are_out_of_range() {
        let l = RequestLimits::planner();
        let mut r = JumpRequest::new(1, RequestMotion::BackFlip);
        r.target_pitch_rad = -std::f64::consts::TAU;
        r.target_dx_m = -0.3;
        assert_eq!(l.check(&r), None);
        r.target_dx_m = 1e30;
        assert_eq!(
            l.check(&r),
            Some(Detail::TargetOutOfRange {
                field: "target_dx_m",
                value: 1e30,
                max: MAX_TRAVEL_M
            })
        );
        let mut r = JumpRequest::new(1, RequestMotion::BackFlip);
        r.obstacle_extent_m[4] = 1e30;
        assert!(matches!(
            l.check(&r),
            Some(Detail::TargetOutOfRange {
                field: "obstacle_height_m",
                ..
            })
        ));
        r.obstacle_extent_m[4] = f64::NAN;
        assert_eq!(
            l.check(&r),
            Some(Detail::NonFiniteTarget {
                field: "obstacle_height_m"
            })
        );
    }
}
