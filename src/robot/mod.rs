//! The robot: its description (YAML), the leg kinematics and the Cheetah-Software conventions, shared
//! by the planner, the controller and the simulator.
pub mod com;
pub mod description;
pub mod frames;
pub mod kinematics;

pub use description::*;
pub use frames::*;
pub use kinematics::*;
