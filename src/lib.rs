//! cheetah-jump: the domain core. Robot description and kinematics, single-rigid-body dynamics, the
//! jump planner (differential evolution), trajectories, the pre-motion library and its selector, and
//! the jump state machine. Processes, files and LCM URLs live in the binaries and node modules only;
//! `cli` holds what the binaries share at their command line (the float-flag check, the stop on
//! SIGINT or SIGTERM).
pub mod cli;
pub mod controller;
pub mod dat;
pub mod judge;
pub mod library;
pub mod planner;
pub mod robot;
pub mod srb;
pub mod trajectory;
pub mod yaml;
