//! Build script placeholder: the .lcm generator and the liblcm bindings land with issue 2.
fn main() {}
