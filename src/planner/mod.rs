//! The jump planner: differential evolution over a physically meaningful design vector, with a
//! priority-hierarchy fitness over the kino-dynamic constraints (the seed paper, sections III-IV).
pub mod de;
pub mod fitness;
