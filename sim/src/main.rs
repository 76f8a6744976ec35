//! `cheetah-sim`: the simulator node (lands with issue 5).
fn main() {}
