//! `cheetah-jump`: the jump controller node (for now a placeholder until the LCM layer lands).
fn main() {}
