//! Speed of the planner: fitness evaluations per second on one core averaged over whole DE runs
//! (jDE, population 112, 50 generations, seed 1)
//! (criterion's throughput is evaluations per run / run time, in a 1-thread rayon pool), for the
//! jump motions and, to show the optimizer's own overhead, a trivial analytic objective. Median
//! plan times per motion with both cores come from `examples/fitness_compare.rs`. Results go to
//! `docs/benchmarks.md` ("Planner").
use std::hint::black_box;

use cheetah_jump::planner::de::{optimize, DeSettings, Evaluation, Objective, Strategy};
use cheetah_jump::planner::fitness::FitnessKind;
use cheetah_jump::planner::model::JumpProblem;
use cheetah_jump::planner::task::{MotionKind, Task};
use cheetah_jump::robot::description::RobotDescription;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};

/// `sum x^2` under `sum x >= 1`: an objective that costs nothing, so its rate is DE's ceiling.
struct Trivial;

impl Objective for Trivial {
    type Scratch = ();
    fn dim(&self) -> usize {
        12
    }
    fn lower(&self) -> &[f64] {
        &[-1.0; 12]
    }
    fn upper(&self) -> &[f64] {
        &[1.0; 12]
    }
    fn new_scratch(&self) {}
    fn evaluate(&self, x: &[f64], _: &mut (), _: bool, out: &mut Evaluation) {
        out.n_levels = 1;
        out.evaluated_levels = 1;
        out.violation[0] = (1.0 - x.iter().sum::<f64>()).max(0.0);
        out.energy_j = x.iter().map(|v| v * v).sum();
    }
}

fn planner_benches(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("1-thread pool");
    let generations = 50;
    let population = 112;
    let evaluations = (population * (generations + 1)) as u64;
    let settings = |fitness| DeSettings {
        population,
        max_generations: generations,
        energy_tol_j: None,
        strategy: Strategy::JDE,
        fitness,
        seed: 1,
        ..DeSettings::default()
    };

    let mut group = c.benchmark_group("de_run_1_thread");
    group.sample_size(10);
    group.throughput(Throughput::Elements(evaluations));
    group.bench_function("trivial_12d", |b| {
        b.iter(|| {
            pool.install(|| optimize(black_box(&Trivial), &settings(FitnessKind::PriorityFirst)))
        })
    });
    let robot = RobotDescription::builtin("mini-cheetah-paper").expect("built-in robot");
    for motion in [MotionKind::FrontJump, MotionKind::BackFlip] {
        let problem = JumpProblem::new(&robot, &Task::reference(motion)).expect("jump problem");
        for fitness in [
            FitnessKind::PriorityCumulative,
            FitnessKind::PriorityFirst,
            FitnessKind::Flat,
        ] {
            group.bench_function(format!("{}_{}", motion.name(), fitness.name()), |b| {
                b.iter(|| pool.install(|| optimize(black_box(&problem), &settings(fitness))))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, planner_benches);
criterion_main!(benches);
