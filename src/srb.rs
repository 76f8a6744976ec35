//! Single-rigid-body dynamics (in progress).
