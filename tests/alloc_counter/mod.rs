//! A counting global allocator for the no-allocation tests: every allocation and reallocation of
//! the test process bumps a counter, so a test reads it before and after the code under test.
//! The test harness's own thread allocates while a test runs (a few times, after starting it), so
//! a test whose code runs on its own thread reads [`thread_allocations`], which counts only the
//! calling thread; [`allocations`] (every thread) is for code that runs on worker threads.
//! Included with `mod alloc_counter;` by the root crate's tests and by path from `sim/tests`
//! (each test binary gets its own allocator and counter).
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    // Const-initialised and without a destructor: reading it never allocates.
    static THREAD_ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count() {
    ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
    // During thread teardown the slot may be gone; those allocations are not the test's.
    let _ = THREAD_ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations (and reallocations) of this process so far, every thread.
#[allow(dead_code)] // not every test binary that includes this module reads both counters
pub fn allocations() -> u64 {
    ALLOCATIONS.load(Ordering::SeqCst)
}

/// Allocations (and reallocations) made by the calling thread so far.
#[allow(dead_code)] // not every test binary that includes this module reads both counters
pub fn thread_allocations() -> u64 {
    THREAD_ALLOCATIONS.with(|c| c.get())
}
