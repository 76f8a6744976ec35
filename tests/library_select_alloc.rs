//! `Library::select` allocates nothing: a counting global allocator around 10,000 selections on a
//! synthetic 1,000-entry library (with and without obstacles in the request).
mod alloc_counter;

use cheetah_jump::library::{Library, Query};
use cheetah_jump::planner::task::{MotionKind, Obstacle};
use std::path::Path;

#[test]
fn select_allocates_nothing() {
    let lib = Library::synthetic(1000);
    lib.index.validate(Path::new("synthetic")).unwrap();
    let boxes = [Obstacle {
        start_m: 0.285,
        end_m: 0.295,
        height_m: 0.12,
        margin_m: 0.02,
    }];
    let mut found = 0usize;
    let before = alloc_counter::thread_allocations();
    for i in 0..10_000 {
        let mut q = Query::new(MotionKind::ALL[i % 9]);
        q.dx_m = 0.0001 * i as f64;
        if i % 2 == 0 {
            q.ground_obstacles = &boxes;
        }
        if let Some(e) = lib.select(&q) {
            found += e.name.len();
        }
    }
    let after = alloc_counter::thread_allocations();
    assert!(found > 0, "the selections must find entries");
    assert_eq!(
        after - before,
        0,
        "select allocated {} times",
        after - before
    );
}

/// The per-thread counter sees this thread's allocations (and the test above would see one).
#[test]
fn the_thread_counter_counts_this_threads_allocations() {
    let before = alloc_counter::thread_allocations();
    let v = std::hint::black_box(vec![1u8; 64]);
    assert!(alloc_counter::thread_allocations() > before);
    drop(v);
}
