//! `Library::select` allocates nothing: a counting global allocator around 10,000 selections on a
//! synthetic 1,000-entry library (with and without obstacles in the request).
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use cheetah_jump::library::{Library, Query};
use cheetah_jump::planner::task::{MotionKind, Obstacle};
use std::path::Path;

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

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
    let before = ALLOCATIONS.load(Ordering::Relaxed);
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
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    assert!(found > 0, "the selections must find entries");
    assert_eq!(
        after - before,
        0,
        "select allocated {} times",
        after - before
    );
}
