//! The robot: its description (YAML), the leg kinematics and the Cheetah-Software conventions, shared
//! by the planner, the controller and the simulator.
pub mod description;

pub use description::*;
