//! `jump-library de-bench`: the planner's DE engine (`cheetah_jump::planner::de`) on standard test
//! problems, for the comparison with `scipy.optimize.differential_evolution` that `scripts/bench`
//! runs (`bench/de_scipy.py` holds the same problems for SciPy; docs/benchmarks.md, "Side by side").
//!
//! Problems: Rastrigin, Rosenbrock and Ackley in 12 dimensions, and the CEC 2006 constrained
//! problems g04, g06, g08 and g24 (Liang et al., "Problem definitions and evaluation criteria for
//! the CEC 2006 special session on constrained real-parameter optimization", 2006). Each
//! inequality constraint `g_k(x) <= 0` is one priority level of the planner's fitness, in the
//! order the report lists them, with violation `max(0, g_k(x))`; the objective is the
//! evaluation's energy, plus a constant that keeps it non-negative over the box (the feasible
//! scalar clamps negative energies; a constant shift changes no comparison, so the run is the
//! same as on the objective itself).
//!
//! A run succeeds when its best member is feasible and within `--target-error` of the known
//! optimum. A run is stopped at the generation where that first holds: DE is deterministic for a
//! seed, so the run to the budget finds that generation and a second run limited to it is the one
//! timed (SciPy's run is stopped there by its callback).
use crate::survey::median;
use anyhow::{bail, Result};
use cheetah_jump::planner::de::{optimize, DeSettings, Evaluation, Objective, Strategy};
use cheetah_jump::planner::fitness::FitnessKind;
use clap::Args;
use serde::Serialize;
use std::f64::consts::{E, PI};
use std::io::Write;
use std::time::Instant;

/// A test problem: box, objective, inequality constraints `g_k(x) <= 0`, known optimum.
#[derive(Clone, Copy, Debug)]
pub struct Problem {
    pub name: &'static str,
    pub dim: usize,
    lower: fn(usize) -> f64,
    upper: fn(usize) -> f64,
    objective: fn(&[f64]) -> f64,
    /// Writes the constraint values into the slice (its length is `constraints`).
    constraint_values: fn(&[f64], &mut [f64]),
    pub constraints: usize,
    /// The known optimum (0 for the unconstrained ones).
    pub f_opt: f64,
    /// A point where the optimum is attained (checked by the tests against `f_opt`).
    pub x_opt: &'static [f64],
    /// A lower bound of the objective over the box (the energy is `f - f_floor`).
    f_floor: f64,
}

fn no_constraints(_: &[f64], _: &mut [f64]) {}

fn rastrigin(x: &[f64]) -> f64 {
    10.0 * x.len() as f64
        + x.iter()
            .map(|v| v * v - 10.0 * (2.0 * PI * v).cos())
            .sum::<f64>()
}

fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

fn ackley(x: &[f64]) -> f64 {
    let n = x.len() as f64;
    let sq = x.iter().map(|v| v * v).sum::<f64>() / n;
    let cs = x.iter().map(|v| (2.0 * PI * v).cos()).sum::<f64>() / n;
    -20.0 * (-0.2 * sq.sqrt()).exp() - cs.exp() + 20.0 + E
}

fn g04(x: &[f64]) -> f64 {
    5.3578547 * x[2] * x[2] + 0.8356891 * x[0] * x[4] + 37.293239 * x[0] - 40792.141
}

fn g04_constraints(x: &[f64], g: &mut [f64]) {
    let u = 85.334407 + 0.0056858 * x[1] * x[4] + 0.0006262 * x[0] * x[3] - 0.0022053 * x[2] * x[4];
    let v = 80.51249 + 0.0071317 * x[1] * x[4] + 0.0029955 * x[0] * x[1] + 0.0021813 * x[2] * x[2];
    let w = 9.300961 + 0.0047026 * x[2] * x[4] + 0.0012547 * x[0] * x[2] + 0.0019085 * x[2] * x[3];
    g[0] = u - 92.0;
    g[1] = -u;
    g[2] = v - 110.0;
    g[3] = -v + 90.0;
    g[4] = w - 25.0;
    g[5] = -w + 20.0;
}

fn g06(x: &[f64]) -> f64 {
    (x[0] - 10.0).powi(3) + (x[1] - 20.0).powi(3)
}

fn g06_constraints(x: &[f64], g: &mut [f64]) {
    g[0] = -(x[0] - 5.0).powi(2) - (x[1] - 5.0).powi(2) + 100.0;
    g[1] = (x[0] - 6.0).powi(2) + (x[1] - 5.0).powi(2) - 82.81;
}

fn g08(x: &[f64]) -> f64 {
    -(2.0 * PI * x[0]).sin().powi(3) * (2.0 * PI * x[1]).sin() / (x[0].powi(3) * (x[0] + x[1]))
}

fn g08_constraints(x: &[f64], g: &mut [f64]) {
    g[0] = x[0] * x[0] - x[1] + 1.0;
    g[1] = 1.0 - x[0] + (x[1] - 4.0).powi(2);
}

fn g24(x: &[f64]) -> f64 {
    -x[0] - x[1]
}

fn g24_constraints(x: &[f64], g: &mut [f64]) {
    let a = x[0];
    g[0] = -2.0 * a.powi(4) + 8.0 * a.powi(3) - 8.0 * a * a + x[1] - 2.0;
    g[1] = -4.0 * a.powi(4) + 32.0 * a.powi(3) - 88.0 * a * a + 96.0 * a + x[1] - 36.0;
}

const ZEROS_12: [f64; 12] = [0.0; 12];
const ONES_12: [f64; 12] = [1.0; 12];

/// Every problem of the comparison, in report order.
pub const PROBLEMS: [Problem; 7] = [
    Problem {
        name: "rastrigin-12",
        dim: 12,
        lower: |_| -5.12,
        upper: |_| 5.12,
        objective: rastrigin,
        constraint_values: no_constraints,
        constraints: 0,
        f_opt: 0.0,
        x_opt: &ZEROS_12,
        f_floor: 0.0,
    },
    Problem {
        name: "rosenbrock-12",
        dim: 12,
        lower: |_| -5.0,
        upper: |_| 10.0,
        objective: rosenbrock,
        constraint_values: no_constraints,
        constraints: 0,
        f_opt: 0.0,
        x_opt: &ONES_12,
        f_floor: 0.0,
    },
    Problem {
        name: "ackley-12",
        dim: 12,
        lower: |_| -32.768,
        upper: |_| 32.768,
        objective: ackley,
        constraint_values: no_constraints,
        constraints: 0,
        f_opt: 0.0,
        x_opt: &ZEROS_12,
        // Ackley is 0 at the optimum up to rounding (about 4e-16 either way).
        f_floor: -1e-9,
    },
    Problem {
        name: "g04",
        dim: 5,
        lower: |i| [78.0, 33.0, 27.0, 27.0, 27.0][i],
        upper: |i| [102.0, 45.0, 45.0, 45.0, 45.0][i],
        objective: g04,
        constraint_values: g04_constraints,
        constraints: 6,
        f_opt: -30665.5386717834,
        x_opt: &[78.0, 33.0, 29.995256025682, 45.0, 36.775812905788],
        // Each term is increasing in its variables over the box, so the lower corner
        // (-32217.4) is the least value.
        f_floor: -32300.0,
    },
    Problem {
        name: "g06",
        dim: 2,
        lower: |i| [13.0, 0.0][i],
        upper: |_| 100.0,
        objective: g06,
        constraint_values: g06_constraints,
        constraints: 2,
        f_opt: -6961.81387558015,
        x_opt: &[14.095, 0.84296],
        // (13 - 10)^3 + (0 - 20)^3 = -7973 at the lower corner, where both terms are least.
        f_floor: -7973.0,
    },
    Problem {
        name: "g08",
        dim: 2,
        lower: |_| 0.0,
        upper: |_| 10.0,
        objective: g08,
        constraint_values: g08_constraints,
        constraints: 2,
        f_opt: -0.0958250414180359,
        x_opt: &[1.2279713, 4.2453733],
        // |sin^3(2 pi a) sin(2 pi b)| / (a^3 (a + b)) <= (2 pi)^4 over the box (|sin t| <= |t|).
        f_floor: -1560.0,
    },
    Problem {
        name: "g24",
        dim: 2,
        lower: |_| 0.0,
        upper: |i| [3.0, 4.0][i],
        objective: g24,
        constraint_values: g24_constraints,
        constraints: 2,
        f_opt: -5.50801327159536,
        x_opt: &[2.32952019747762, 3.17849307411774],
        f_floor: -7.0,
    },
];

impl Problem {
    pub fn lower_bounds(&self) -> Vec<f64> {
        (0..self.dim).map(self.lower).collect()
    }

    pub fn upper_bounds(&self) -> Vec<f64> {
        (0..self.dim).map(self.upper).collect()
    }

    pub fn value(&self, x: &[f64]) -> f64 {
        (self.objective)(x)
    }

    /// The constraint values `g_k(x)` (feasible where all are <= 0).
    pub fn constraint_values(&self, x: &[f64], out: &mut [f64]) {
        (self.constraint_values)(x, &mut out[..self.constraints]);
    }
}

/// A problem as a DE objective (one level per constraint, energy = objective - floor).
struct DeProblem {
    problem: Problem,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl Objective for DeProblem {
    type Scratch = ();
    fn dim(&self) -> usize {
        self.problem.dim
    }
    fn lower(&self) -> &[f64] {
        &self.lower
    }
    fn upper(&self) -> &[f64] {
        &self.upper
    }
    fn new_scratch(&self) {}
    fn evaluate(&self, x: &[f64], _: &mut (), _shortcut: bool, out: &mut Evaluation) {
        let p = &self.problem;
        let mut g = [0.0; 8];
        p.constraint_values(x, &mut g);
        out.n_levels = p.constraints;
        out.evaluated_levels = p.constraints;
        for (v, gk) in out.violation.iter_mut().zip(&g[..p.constraints]) {
            *v = gk.max(0.0);
        }
        out.energy_j = p.value(x) - p.f_floor;
    }
}

#[derive(Args, Debug)]
pub struct DeBenchArgs {
    /// Comma-separated problems (rastrigin-12, rosenbrock-12, ackley-12, g04, g06, g08, g24) or
    /// "all".
    #[arg(long, default_value = "all")]
    pub problems: String,
    /// Seeds 1..=N per problem.
    #[arg(long, default_value_t = 25, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    pub seeds: u64,
    /// Population per dimension: the population is this times the problem's dimension
    /// (SciPy's `popsize`; its default is 15).
    #[arg(long, default_value_t = 15, value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub pop_per_dim: u64,
    /// Generation limit of the 12-dimensional problems (after the initial population).
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub generations_12d: u64,
    /// Generation limit of the CEC 2006 problems.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub generations_cec: u64,
    /// Mutation strategy: rand1bin (SciPy's too), best1bin, current-to-best1bin, jde.
    #[arg(long, default_value = "rand1bin")]
    pub strategy: Strategy,
    /// Differential weight F (constant; SciPy's `mutation`).
    #[arg(long, default_value_t = 0.7)]
    pub f: f64,
    /// Crossover probability CR (SciPy's `recombination`).
    #[arg(long, default_value_t = 0.9)]
    pub cr: f64,
    /// Constraint handling: deb (feasibility rules), priority-sum (the planner's hierarchy),
    /// flat, priority-first.
    #[arg(long, default_value = "deb")]
    pub fitness: FitnessKind,
    /// Success: feasible and objective - optimum <= this (CEC 2006's success criterion is 1e-4).
    #[arg(long, default_value_t = 1e-4)]
    pub target_error: f64,
    /// One JSON object on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize, Debug)]
pub struct SeedRow {
    pub seed: u64,
    pub success: bool,
    /// Candidates evaluated up to the generation that reached the target.
    pub evaluations_to_target: Option<u64>,
    pub generations: usize,
    /// Wall time of the run to the target, or to the budget when it failed, s (one thread).
    pub wall_s: f64,
    pub best_f: f64,
    pub best_feasible: bool,
}

#[derive(Serialize, Debug)]
pub struct ProblemRow {
    pub problem: String,
    pub dim: usize,
    pub constraints: usize,
    pub population: usize,
    pub max_generations: usize,
    pub strategy: String,
    pub fitness: String,
    pub f: f64,
    pub cr: f64,
    pub target_error: f64,
    pub f_opt: f64,
    /// The published optimal point with the objective and constraint values there, so that
    /// the SciPy side can check that it has the same problem.
    pub x_opt: Vec<f64>,
    pub f_at_x_opt: f64,
    pub g_at_x_opt: Vec<f64>,
    pub successes: usize,
    pub runs: usize,
    pub median_evaluations_to_target: Option<f64>,
    pub median_wall_s: f64,
    pub seeds: Vec<SeedRow>,
}

/// The problems named by `--problems`.
pub fn select_problems(list: &str) -> Result<Vec<Problem>> {
    if list == "all" {
        return Ok(PROBLEMS.to_vec());
    }
    list.split(',')
        .map(|name| {
            PROBLEMS
                .iter()
                .find(|p| p.name == name.trim())
                .copied()
                .ok_or_else(|| {
                    let known: Vec<_> = PROBLEMS.iter().map(|p| p.name).collect();
                    anyhow::anyhow!(
                        "--problems: unknown problem `{name}` (expected {} or all)",
                        known.join(", ")
                    )
                })
        })
        .collect()
}

/// Runs every seed of one problem on a one-thread pool (SciPy's `workers=1`).
pub fn run_problem(p: Problem, a: &DeBenchArgs) -> Result<ProblemRow> {
    let obj = DeProblem {
        problem: p,
        lower: p.lower_bounds(),
        upper: p.upper_bounds(),
    };
    let population = a.pop_per_dim as usize * p.dim;
    let max_generations = if p.constraints == 0 {
        a.generations_12d
    } else {
        a.generations_cec
    } as usize;
    let settings = |seed: u64, generations: usize| DeSettings {
        strategy: a.strategy,
        population,
        f: a.f,
        cr: a.cr,
        max_generations: generations,
        time_budget: None,
        energy_tol_j: None,
        energy_settle_window: cheetah_jump::planner::de::ENERGY_SETTLE_WINDOW,
        seed,
        latin_hypercube: true,
        fitness: a.fitness,
        warm_start: None,
    };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let mut seeds = Vec::with_capacity(a.seeds as usize);
    for seed in 1..=a.seeds {
        let (full, full_s) = pool.install(|| {
            let t = Instant::now();
            let r = optimize(&obj, &settings(seed, max_generations));
            (r, t.elapsed().as_secs_f64())
        });
        // The best member of each generation: feasible when any is (feasible ranks first).
        let hit = full.history.iter().find(|g| {
            g.feasible_count > 0 && g.best_energy_j + p.f_floor - p.f_opt <= a.target_error
        });
        let row = match hit {
            Some(g) => {
                let (cut, cut_s) = pool.install(|| {
                    let t = Instant::now();
                    let r = optimize(&obj, &settings(seed, g.generation));
                    (r, t.elapsed().as_secs_f64())
                });
                // Determinism: the cut run is the full run's first `g.generation` generations.
                if cut.best_eval.energy_j.to_bits() != g.best_energy_j.to_bits() {
                    bail!(
                        "{}: seed {seed}: the run cut at generation {} differs from the full run",
                        p.name,
                        g.generation
                    );
                }
                SeedRow {
                    seed,
                    success: true,
                    evaluations_to_target: Some(g.evaluations),
                    generations: g.generation,
                    wall_s: cut_s,
                    best_f: cut.best_eval.energy_j + p.f_floor,
                    best_feasible: cut.feasible(),
                }
            }
            None => SeedRow {
                seed,
                success: false,
                evaluations_to_target: None,
                generations: full.generations,
                wall_s: full_s,
                best_f: full.best_eval.energy_j + p.f_floor,
                best_feasible: full.feasible(),
            },
        };
        seeds.push(row);
    }
    let evals: Vec<f64> = seeds
        .iter()
        .filter_map(|s| s.evaluations_to_target.map(|e| e as f64))
        .collect();
    let walls: Vec<f64> = seeds.iter().map(|s| s.wall_s).collect();
    Ok(ProblemRow {
        problem: p.name.to_string(),
        dim: p.dim,
        constraints: p.constraints,
        population,
        max_generations,
        strategy: a.strategy.name().to_string(),
        fitness: a.fitness.name().to_string(),
        f: a.f,
        cr: a.cr,
        target_error: a.target_error,
        f_opt: p.f_opt,
        x_opt: p.x_opt.to_vec(),
        f_at_x_opt: p.value(p.x_opt),
        g_at_x_opt: {
            let mut g = vec![0.0; p.constraints];
            p.constraint_values(p.x_opt, &mut g);
            g
        },
        successes: seeds.iter().filter(|s| s.success).count(),
        runs: seeds.len(),
        median_evaluations_to_target: median(evals),
        median_wall_s: median(walls).unwrap_or(f64::NAN),
        seeds,
    })
}

pub fn de_bench_cmd(a: DeBenchArgs) -> Result<crate::exit::Exit> {
    if !(a.f.is_finite() && a.f > 0.0 && a.f <= 2.0) {
        bail!("--f: {} is outside (0, 2]", a.f);
    }
    if !(a.cr.is_finite() && (0.0..=1.0).contains(&a.cr)) {
        bail!("--cr: {} is outside [0, 1]", a.cr);
    }
    if !(a.target_error.is_finite() && a.target_error > 0.0) {
        bail!(
            "--target-error: {} must be a positive number",
            a.target_error
        );
    }
    let problems = select_problems(&a.problems)?;
    let mut rows = Vec::with_capacity(problems.len());
    for p in problems {
        let row = run_problem(p, &a)?;
        if !a.json {
            println!(
                "{:<14} dim {:>2} pop {:>3} {:>4}/{} reached {:.0e}  evaluations to target (median) {:>9}  wall (median) {:.4} s",
                row.problem,
                row.dim,
                row.population,
                row.successes,
                row.runs,
                row.target_error,
                row.median_evaluations_to_target
                    .map_or("-".to_string(), |e| format!("{e:.0}")),
                row.median_wall_s
            );
        }
        rows.push(row);
    }
    if a.json {
        let out = serde_json::json!({ "engine": "cheetah-jump planner::de", "problems": rows });
        writeln!(std::io::stdout().lock(), "{out}")?;
    }
    Ok(crate::exit::Exit::Success)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_known_optima_are_where_the_problems_say() {
        for p in PROBLEMS {
            let f = p.value(p.x_opt);
            // The published optimal points are rounded (g06 and g08 to 5-8 digits), so the
            // value there is within that rounding of the optimum and feasible up to it.
            let tol = 1e-3 * p.f_opt.abs().max(1.0);
            assert!(
                (f - p.f_opt).abs() < tol,
                "{}: f(x*) = {f}, optimum {}",
                p.name,
                p.f_opt
            );
            let mut g = [0.0; 8];
            p.constraint_values(p.x_opt, &mut g);
            for (k, gk) in g[..p.constraints].iter().enumerate() {
                assert!(*gk < 1e-3, "{}: g{} = {gk} at the optimum", p.name, k + 1);
            }
            assert!(f - p.f_floor >= 0.0, "{}: the floor is above f(x*)", p.name);
        }
    }

    #[test]
    fn the_floor_bounds_the_objective_over_the_box() {
        // A grid over each box (5 points a coordinate for the 2-D and 5-D problems): the energy
        // that DE sees must never be clamped.
        for p in PROBLEMS.iter().filter(|p| p.dim <= 5) {
            let (lo, hi) = (p.lower_bounds(), p.upper_bounds());
            let n = 5usize.pow(p.dim as u32);
            for k in 0..n {
                let mut idx = k;
                let x: Vec<f64> = (0..p.dim)
                    .map(|j| {
                        let t = (idx % 5) as f64 / 4.0;
                        idx /= 5;
                        // Off the exact corner of g08 (0/0 at x1 = 0).
                        lo[j] + t.max(1e-3) * (hi[j] - lo[j])
                    })
                    .collect();
                let f = p.value(&x);
                assert!(
                    f >= p.f_floor,
                    "{} at {x:?}: {f} below the floor {}",
                    p.name,
                    p.f_floor
                );
            }
        }
    }

    #[test]
    fn unknown_problems_are_named() {
        let e = select_problems("g04,g99").unwrap_err().to_string();
        assert!(e.contains("g99") && e.contains("--problems"), "{e}");
    }
}
