//! Checks that DE allocates nothing per fitness evaluation: a counting global allocator compares
//! two runs that differ only in population size (hence in evaluations, not in generations).
mod alloc_counter;

use cheetah_jump::planner::de::{optimize, DeSettings, Evaluation, Objective, Strategy};
use cheetah_jump::planner::fitness::FitnessKind;

/// Minimise x^2 + y^2 + z^2 subject to x + y + z >= 1 (level 0) and z >= 0.5 (level 1).
struct Toy;

impl Objective for Toy {
    type Scratch = [f64; 3];
    fn dim(&self) -> usize {
        3
    }
    fn lower(&self) -> &[f64] {
        &[-2.0; 3]
    }
    fn upper(&self) -> &[f64] {
        &[2.0; 3]
    }
    fn new_scratch(&self) -> [f64; 3] {
        [0.0; 3]
    }
    fn evaluate(&self, x: &[f64], scratch: &mut [f64; 3], shortcut: bool, out: &mut Evaluation) {
        scratch.copy_from_slice(x);
        out.n_levels = 2;
        out.violation[0] = (1.0 - scratch.iter().sum::<f64>()).max(0.0);
        out.evaluated_levels = 1;
        if !(shortcut && out.violation[0] > 0.0) {
            out.violation[1] = (0.5 - scratch[2]).max(0.0);
            out.evaluated_levels = 2;
        }
        out.energy_j = scratch.iter().map(|v| v * v).sum();
    }
}

fn allocations_of_run(
    threads: usize,
    population: usize,
    strategy: Strategy,
    fitness: FitnessKind,
) -> (u64, u64) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let settings = DeSettings {
        strategy,
        fitness,
        population,
        max_generations: 200,
        energy_tol_j: None,
        ..DeSettings::default()
    };
    pool.install(|| {
        let before = alloc_counter::allocations();
        let r = optimize(&Toy, &settings);
        let after = alloc_counter::allocations();
        assert!(r.best_eval.is_feasible());
        (after - before, r.evaluations)
    })
}

#[test]
fn no_allocation_per_evaluation() {
    for threads in [1, 2] {
        for (strategy, fitness) in [
            (Strategy::RandOneBin, FitnessKind::PriorityFirst),
            (Strategy::JDE, FitnessKind::Deb),
        ] {
            let (small, small_evals) = allocations_of_run(threads, 8, strategy, fitness);
            let (large, large_evals) = allocations_of_run(threads, 256, strategy, fitness);
            let extra_evals = large_evals - small_evals;
            eprintln!("{threads} threads, {strategy}: {small} allocations / {small_evals} evaluations, {large} / {large_evals}");
            // Per-run buffers and the per-generation history cost the same in both runs; anything
            // per evaluation would show as tens of thousands of extra allocations here.
            assert!(
                large <= small + extra_evals / 1000,
                "{threads} threads, {strategy}: {small} allocations for {small_evals} evaluations, \
                 {large} for {large_evals}"
            );
            // And the whole run stays far below one allocation per evaluation.
            assert!(
                large * 50 < large_evals,
                "{large} allocations for {large_evals} evaluations"
            );
        }
    }
}
