//! Compares the fitness variants (and DE strategies) over many seeds on jump motions and on
//! analytic problems: success rate, evaluations to the first feasible candidate, final energy,
//! plan time, and fitness evaluations per second on one core. The tables of `docs/benchmarks.md`
//! ("Planner") come from this harness:
//!
//!     cargo run --release --example fitness_compare -- --json
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Parser;
use serde::Serialize;

use cheetah_jump::planner::de::{optimize, DeResult, DeSettings, Evaluation, Objective, Strategy};
use cheetah_jump::planner::fitness::FitnessKind;
use cheetah_jump::planner::model::JumpProblem;
use cheetah_jump::planner::task::{MotionKind, Task};
use cheetah_jump::robot::description::RobotDescription;

/// Fitness-variant comparison for the DE planner.
#[derive(Parser, Debug)]
#[command(version)]
struct Args {
    /// Seeds 1..=N per (problem, fitness, strategy).
    #[arg(long, default_value_t = 20)]
    seeds: u64,
    /// Generation limit of each run (after the initial population).
    #[arg(long, default_value_t = 300)]
    generations: usize,
    /// DE population size.
    #[arg(long, default_value_t = 112)]
    population: usize,
    /// Differential weight F.
    #[arg(long, default_value_t = 0.7)]
    f: f64,
    /// Crossover probability CR.
    #[arg(long, default_value_t = 0.9)]
    cr: f64,
    /// Stop when the best feasible energy improved by less than this over 30 generations, J
    /// (0 disables the rule).
    #[arg(long, default_value_t = 0.05)]
    energy_tol_j: f64,
    /// Wall-clock budget per run, s (0: none).
    #[arg(long, default_value_t = 0.0)]
    time_budget_s: f64,
    /// Comma-separated fitness variants (priority-first, priority-sum, flat, deb) or "all".
    #[arg(long, default_value = "all")]
    fitness: String,
    /// Comma-separated DE strategies (rand1bin, best1bin, current-to-best1bin, jde).
    #[arg(long, default_value = "rand1bin")]
    strategies: String,
    /// Comma-separated jump motions; travel 0.3 m for the front jump, 0.2 m for the other
    /// jumps, the task defaults for flips and the spin. Empty for none.
    #[arg(long, default_value = "front-jump,back-flip,left-jump")]
    motions: String,
    /// Robot description (built-in name or YAML path).
    #[arg(long, default_value = "mini-cheetah-paper")]
    robot: String,
    /// Also run the analytic problems (constrained sphere in 10-D, Rosenbrock in 6-D).
    #[arg(long)]
    analytic: bool,
    /// Rayon threads for each run (evaluations per second are reported per thread).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// One JSON object instead of the Markdown tables.
    #[arg(long)]
    json: bool,
    /// Also append each row, as soon as it is done, as one JSON line to this file (progress of
    /// long comparisons survives an interrupted run).
    #[arg(long, value_name = "FILE")]
    rows_out: Option<std::path::PathBuf>,
}

/// `sum x_j^2` in 10-D subject to `sum x_j >= 1` (level 0) and `x_0 >= 0.3` (level 1): the optimum
/// is `x_0 = 0.3`, the others `0.7/9`, energy `0.09 + 0.49/9 = 0.144444 J`.
struct ConstrainedSphere {
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl Objective for ConstrainedSphere {
    type Scratch = ();
    fn dim(&self) -> usize {
        self.lower.len()
    }
    fn lower(&self) -> &[f64] {
        &self.lower
    }
    fn upper(&self) -> &[f64] {
        &self.upper
    }
    fn new_scratch(&self) {}
    fn evaluate(&self, x: &[f64], _: &mut (), shortcut: bool, out: &mut Evaluation) {
        out.n_levels = 2;
        out.violation[0] = (1.0 - x.iter().sum::<f64>()).max(0.0);
        out.evaluated_levels = 1;
        if !(shortcut && out.violation[0] > 0.0) {
            out.violation[1] = (0.3 - x[0]).max(0.0);
            out.evaluated_levels = 2;
        }
        out.energy_j = x.iter().map(|v| v * v).sum();
    }
}

/// Rosenbrock in 6-D, unconstrained (optimum 0 at all ones).
struct Rosenbrock {
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl Objective for Rosenbrock {
    type Scratch = ();
    fn dim(&self) -> usize {
        self.lower.len()
    }
    fn lower(&self) -> &[f64] {
        &self.lower
    }
    fn upper(&self) -> &[f64] {
        &self.upper
    }
    fn new_scratch(&self) {}
    fn evaluate(&self, x: &[f64], _: &mut (), _: bool, out: &mut Evaluation) {
        let f = x
            .windows(2)
            .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
            .sum();
        *out = Evaluation {
            energy_j: f,
            ..Evaluation::default()
        };
    }
}

#[derive(Serialize, Debug)]
struct Summary {
    min: f64,
    median: f64,
    max: f64,
}

fn summary(mut v: Vec<f64>) -> Option<Summary> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    Some(Summary {
        min: v[0],
        median,
        max: v[n - 1],
    })
}

#[derive(Serialize, Debug)]
struct Row {
    problem: String,
    fitness: FitnessKind,
    strategy: Strategy,
    runs: usize,
    feasible_runs: usize,
    evaluations_to_first_feasible: Option<Summary>,
    generation_of_first_feasible: Option<Summary>,
    final_energy_j: Option<Summary>,
    evaluations: Option<Summary>,
    plan_time_s: Option<Summary>,
    /// Total evaluations / total wall time / threads, averaged over whole runs.
    evaluations_per_s_per_thread: f64,
    /// Evaluations until the best feasible energy came within 1e-4 J of the known optimum
    /// (analytic problems only).
    evaluations_to_target: Option<Summary>,
    runs_reaching_target: usize,
    /// Highest level index reached by the best candidate (n_levels when feasible), per run.
    levels_reached: Vec<usize>,
}

#[allow(clippy::too_many_arguments)]
fn run_many<O: Objective>(
    name: &str,
    obj: &O,
    optimum_j: Option<f64>,
    base: &DeSettings,
    fitness: FitnessKind,
    strategy: Strategy,
    seeds: u64,
    pool: &rayon::ThreadPool,
    threads: usize,
) -> Row {
    let mut results: Vec<DeResult> = Vec::new();
    let t0 = Instant::now();
    for seed in 1..=seeds {
        let s = DeSettings {
            seed,
            fitness,
            strategy,
            ..base.clone()
        };
        results.push(pool.install(|| optimize(obj, &s)));
    }
    let wall = t0.elapsed().as_secs_f64();
    let total_evals: u64 = results.iter().map(|r| r.evaluations).sum();
    let feasible: Vec<&DeResult> = results.iter().filter(|r| r.feasible()).collect();
    let to_target: Vec<f64> = match optimum_j {
        Some(opt) => results
            .iter()
            .filter_map(|r| {
                r.history
                    .iter()
                    .find(|h| h.feasible_count > 0 && h.best_energy_j <= opt + 1e-4)
                    .map(|h| h.evaluations as f64)
            })
            .collect(),
        None => Vec::new(),
    };
    Row {
        problem: name.to_string(),
        fitness,
        strategy,
        runs: results.len(),
        feasible_runs: feasible.len(),
        evaluations_to_first_feasible: summary(
            results
                .iter()
                .filter_map(|r| r.evaluations_to_first_feasible)
                .map(|e| e as f64)
                .collect(),
        ),
        generation_of_first_feasible: summary(
            results
                .iter()
                .filter_map(|r| r.generation_of_first_feasible)
                .map(|g| g as f64)
                .collect(),
        ),
        final_energy_j: summary(feasible.iter().map(|r| r.best_eval.energy_j).collect()),
        evaluations: summary(results.iter().map(|r| r.evaluations as f64).collect()),
        plan_time_s: summary(results.iter().map(|r| r.wall_time.as_secs_f64()).collect()),
        evaluations_per_s_per_thread: total_evals as f64 / wall / threads as f64,
        runs_reaching_target: to_target.len(),
        evaluations_to_target: summary(to_target),
        levels_reached: results
            .iter()
            .map(|r| r.best_eval.first_violated().unwrap_or(r.best_eval.n_levels))
            .collect(),
    }
}

fn parse_list<T>(s: &str, all: &[T]) -> Result<Vec<T>>
where
    T: std::str::FromStr + Copy,
    T::Err: std::error::Error + Send + Sync + 'static,
{
    if s == "all" {
        return Ok(all.to_vec());
    }
    s.split(',')
        .filter(|p| !p.is_empty())
        .map(|p| p.trim().parse::<T>().map_err(Into::into))
        .collect()
}

/// Appends a JSON line (an append-only log; the final output is written whole at the end).
fn append_row(args: &Args, row: &Row) -> Result<()> {
    use std::io::Write;
    if let Some(path) = &args.rows_out {
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .with_context(|| format!("--rows-out {}", path.display()))?;
        writeln!(f, "{}", serde_json::to_string(row)?)
            .with_context(|| format!("--rows-out {}", path.display()))?;
    }
    Ok(())
}

fn fmt_summary(s: &Option<Summary>, digits: usize) -> String {
    match s {
        Some(s) => format!("{:.d$} ({:.d$}-{:.d$})", s.median, s.min, s.max, d = digits),
        None => "-".to_string(),
    }
}

fn main() -> Result<()> {
    let args = Args::parse();
    if args.seeds == 0 || args.threads == 0 {
        bail!("--seeds and --threads must be at least 1");
    }
    let fitnesses = parse_list(&args.fitness, &FitnessKind::ALL).context("--fitness")?;
    let strategies = parse_list(&args.strategies, &Strategy::ALL).context("--strategies")?;
    let motions = parse_list(&args.motions, &MotionKind::ALL).context("--motions")?;
    let robot = RobotDescription::resolve(&args.robot)
        .with_context(|| format!("--robot {}", args.robot))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()?;
    let base = DeSettings {
        population: args.population,
        f: args.f,
        cr: args.cr,
        max_generations: args.generations,
        energy_tol_j: (args.energy_tol_j > 0.0).then_some(args.energy_tol_j),
        time_budget: (args.time_budget_s > 0.0)
            .then(|| Duration::from_secs_f64(args.time_budget_s)),
        ..DeSettings::default()
    };
    let t0 = Instant::now();
    let mut rows = Vec::new();
    for &motion in &motions {
        let problem = JumpProblem::new(&robot, &Task::reference(motion))
            .with_context(|| format!("setting up {motion}"))?;
        for &strategy in &strategies {
            for &fitness in &fitnesses {
                let row = run_many(
                    motion.name(),
                    &problem,
                    None,
                    &base,
                    fitness,
                    strategy,
                    args.seeds,
                    &pool,
                    args.threads,
                );
                if !args.json {
                    eprintln!(
                        "{} {} {}: {}/{} feasible",
                        row.problem, row.strategy, row.fitness, row.feasible_runs, row.runs
                    );
                }
                append_row(&args, &row)?;
                rows.push(row);
            }
        }
    }
    if args.analytic {
        let sphere = ConstrainedSphere {
            lower: vec![-2.0; 10],
            upper: vec![2.0; 10],
        };
        let rosen = Rosenbrock {
            lower: vec![-2.048; 6],
            upper: vec![2.048; 6],
        };
        // The energy rule is for joules of a jump; the analytic runs go to the generation limit.
        let analytic = DeSettings {
            energy_tol_j: None,
            ..base.clone()
        };
        let sphere_opt = 0.09 + 0.49 / 9.0;
        for &strategy in &strategies {
            for &fitness in &fitnesses {
                rows.push(run_many(
                    "sphere-10d-constrained",
                    &sphere,
                    Some(sphere_opt),
                    &analytic,
                    fitness,
                    strategy,
                    args.seeds,
                    &pool,
                    args.threads,
                ));
                rows.push(run_many(
                    "rosenbrock-6d",
                    &rosen,
                    Some(0.0),
                    &analytic,
                    fitness,
                    strategy,
                    args.seeds,
                    &pool,
                    args.threads,
                ));
            }
        }
    }
    let total_s = t0.elapsed().as_secs_f64();
    if args.json {
        let out = serde_json::json!({
            "robot": robot.name,
            "seeds": args.seeds,
            "generations": args.generations,
            "population": args.population,
            "f": args.f,
            "cr": args.cr,
            "energy_tol_j": args.energy_tol_j,
            "threads": args.threads,
            "total_wall_time_s": total_s,
            "rows": rows,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "| problem | strategy | fitness | feasible | evaluations to first feasible, median (min-max) | final energy J, median (min-max) | plan time s, median | evals/s/thread | evaluations to optimum + 1e-4 J |"
        );
        println!("|---|---|---|---|---|---|---|---|---|");
        for r in &rows {
            println!(
                "| {} | {} | {} | {}/{} | {} | {} | {} | {:.0} | {} |",
                r.problem,
                r.strategy,
                r.fitness,
                r.feasible_runs,
                r.runs,
                fmt_summary(&r.evaluations_to_first_feasible, 0),
                fmt_summary(&r.final_energy_j, 4),
                r.plan_time_s
                    .as_ref()
                    .map_or("-".into(), |s| format!("{:.3}", s.median)),
                r.evaluations_per_s_per_thread,
                if r.evaluations_to_target.is_some() {
                    format!(
                        "{}/{}: {}",
                        r.runs_reaching_target,
                        r.runs,
                        fmt_summary(&r.evaluations_to_target, 0)
                    )
                } else {
                    "-".into()
                }
            );
        }
        println!("\ntotal wall time {total_s:.1} s");
    }
    Ok(())
}
