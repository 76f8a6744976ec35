//! The priority levels of the constraints, highest first, each with its name and unit: the order
//! the fitness ranks a candidate by, and the names and units the reports print.

/// One priority level. The order of the variants is the priority (the landing first, then the
/// stance, the joints, the obstacles and the sideways touchdown's capture) and `level as usize`
/// its index in `Evaluation::violation`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Level {
    LandingHeight,
    LandingAttitude,
    ContactForce,
    FrictionCone,
    LegReach,
    JointAngle,
    JointVelocity,
    JointTorque,
    JointClearance,
    Obstacle,
    /// Last, so that adding it left the weights of the levels above, and the plans of every
    /// motion it does not bind, as they were (the priority sum weighs level i by 10^(11 - i)).
    TouchdownCapture,
}

impl Level {
    /// Every level, highest priority first.
    pub const ALL: [Level; 11] = [
        Level::LandingHeight,
        Level::LandingAttitude,
        Level::ContactForce,
        Level::FrictionCone,
        Level::LegReach,
        Level::JointAngle,
        Level::JointVelocity,
        Level::JointTorque,
        Level::JointClearance,
        Level::Obstacle,
        Level::TouchdownCapture,
    ];

    /// Index of the level in the per-level arrays (0 = highest priority).
    #[inline]
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The name reports print.
    pub const fn name(self) -> &'static str {
        match self {
            Level::LandingHeight => "landing height",
            Level::LandingAttitude => "landing attitude",
            Level::TouchdownCapture => "touchdown capture",
            Level::ContactForce => "contact force",
            Level::FrictionCone => "friction cone",
            Level::LegReach => "leg reach",
            Level::JointAngle => "joint angle",
            Level::JointVelocity => "joint velocity",
            Level::JointTorque => "joint torque",
            Level::JointClearance => "joint clearance",
            Level::Obstacle => "obstacle",
        }
    }

    /// The unit of the level's violation.
    pub const fn unit(self) -> &'static str {
        match self {
            Level::LandingHeight | Level::LegReach | Level::JointClearance | Level::Obstacle => "m",
            Level::LandingAttitude | Level::JointAngle => "rad",
            Level::ContactForce | Level::FrictionCone => "N",
            Level::JointVelocity => "rad/s",
            Level::TouchdownCapture => "m/s",
            Level::JointTorque => "N m",
        }
    }
}

/// Number of levels: the length of the per-level arrays.
pub const N_LEVELS: usize = Level::ALL.len();

// The levels fit the optimizer's per-level arrays (`Evaluation::violation`).
const _: () = assert!(N_LEVELS <= crate::planner::de::MAX_LEVELS);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_levels_are_in_their_index_order() {
        for (i, level) in Level::ALL.iter().enumerate() {
            assert_eq!(level.index(), i, "{level:?}");
        }
    }
}
