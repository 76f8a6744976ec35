//! cheetah-sim: a floating-base multibody Mini Cheetah (articulated-body algorithm with geared
//! rotors) with compliant contact against the ground and boxes, the motor-board law and the
//! drive's torque-speed curve. The node in `main.rs` puts it on the Mini Cheetah LCM channels.
pub mod dynamics;
pub mod messages;
pub mod model;
pub mod motor;
pub mod playback;
pub mod sim;
pub mod spatial;
pub mod world;

/// The leg command is the controller's (`leg_control_command_lcmt` in f64): one type on both
/// sides of the wire.
pub use cheetah_jump::controller::LegCommand;
pub use dynamics::{Accel, JointVec, State, Workspace};
pub use model::{Model, PointKind};
pub use sim::{CollisionEvent, Drive, Simulator, Surface};
pub use world::World;
