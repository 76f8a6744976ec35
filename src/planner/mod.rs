//! The jump planner: differential evolution over a physically meaningful design vector, with a
//! priority-hierarchy fitness over the kino-dynamic constraints (the seed paper, sections III-IV).
pub mod checker;
pub mod constraints;
pub mod de;
pub mod fitness;
pub mod generate;
pub mod grf;
pub mod model;
pub mod plan;
pub mod task;
