//! `lcm-selfcheck`: placeholder, replaced below.
fn main() {}
