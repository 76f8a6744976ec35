//! The robot: its description (YAML), the leg kinematics and the Cheetah-Software conventions, shared
//! by the planner, the controller and the simulator.
pub mod com;
pub mod description;
pub mod drive;
pub mod frames;
pub mod kinematics;

pub use description::*;
pub use drive::DriveLimit;
pub use frames::*;
pub use kinematics::*;

/// Standard gravity used by upstream's simulator and controllers, m/s^2: the one value of the
/// planner, the single-rigid-body model and the controller.
pub const GRAVITY_M_S2: f64 = 9.81;
