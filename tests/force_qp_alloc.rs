//! The force QP solves without allocating once built: a counting allocator around a thousand
//! solves with every contact set and changing feet, wrenches and bounds.
mod alloc_counter;
use cheetah_jump::controller::force_qp::{ForceQp, QpWeights};
use nalgebra::{Vector3, Vector6};

#[test]
fn solving_does_not_allocate() {
    let mut qp = ForceQp::new(0.4, 1.0).unwrap();
    let mut f = [Vector3::zeros(); 4];
    let weights = QpWeights::default();
    let mut solved = 0;
    let run = |k: usize, qp: &mut ForceQp, f: &mut [Vector3<f64>; 4]| {
        let s = k as f64 * 1e-3;
        let feet = [
            Vector3::new(0.2 + s, -0.15, -0.28),
            Vector3::new(0.2, 0.15 - s, -0.28),
            Vector3::new(-0.2, -0.15, -0.27 + s),
            Vector3::new(-0.2 - s, 0.15, -0.28),
        ];
        let mask = 1 + k % 15;
        let contact = [0, 1, 2, 3].map(|leg| mask & (1 << leg) != 0);
        let w = Vector6::new(10.0 * s.sin(), 5.0, 87.0 + 20.0 * s, 0.3, -1.0 + s, 0.2);
        qp.solve(
            &feet,
            contact,
            &w,
            &[Vector3::new(0.0, 0.0, 20.0); 4],
            150.0,
            &weights,
            f,
        )
    };
    // Warm up every solver once (first solves may settle internal state).
    for k in 0..15 {
        run(k, &mut qp, &mut f);
    }
    let before = alloc_counter::thread_allocations();
    for k in 0..1000 {
        solved += usize::from(run(k, &mut qp, &mut f));
    }
    let allocated = alloc_counter::thread_allocations() - before;
    assert_eq!(allocated, 0, "allocations in 1000 solves");
    assert!(solved > 900, "only {solved} of 1000 solved");
}
