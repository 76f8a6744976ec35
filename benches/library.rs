//! Selection time of the pre-motion library's selector on a synthetic 1,000-entry index (the
//! paper's library size): a request without obstacles, and one whose box only a third of the
//! entries may clear.
use cheetah_jump::library::{Library, Query};
use cheetah_jump::planner::task::{MotionKind, Obstacle};
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let lib = Library::synthetic(1000);
    lib.index.validate(Path::new("synthetic")).unwrap();
    let boxes = [Obstacle {
        start_m: 0.285,
        end_m: 0.295,
        height_m: 0.12,
        margin_m: 0.02,
    }];
    c.bench_function("select_1000_entries", |b| {
        b.iter(|| {
            let q = Query {
                dx_m: black_box(0.337),
                ..Query::new(MotionKind::FrontJump)
            };
            black_box(lib.select(&q).map(|e| e.energy_j))
        })
    });
    c.bench_function("select_1000_entries_with_box", |b| {
        b.iter(|| {
            let q = Query {
                dx_m: black_box(0.337),
                ground_obstacles: &boxes,
                ..Query::new(MotionKind::FrontJump)
            };
            black_box(lib.select(&q).map(|e| e.energy_j))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
