//! `jump-library`: the offline builder CLI. `plan` solves one jump task with differential
//! evolution, writes the trajectory file and the convergence history, and re-checks the result
//! with the independent checker.
use anyhow::{bail, Context};
use cheetah_jump::planner::checker;
use cheetah_jump::planner::constraints::{planner_de_settings, JumpScratch};
use cheetah_jump::planner::de::{optimize, DeSettings, Evaluation, Strategy};
use cheetah_jump::planner::fitness::FitnessKind;
use cheetah_jump::planner::model::{JumpProblem, SetupError, LEVELS, N_LEVELS};
use cheetah_jump::planner::task::{MotionKind, Obstacle, Task};
use cheetah_jump::robot::RobotDescription;
use clap::{Args, Parser, Subcommand};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Offline builder of the cheetah-jump pre-motion library.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Plan one jump: DE over the design vector, trajectory file, convergence history, check.
    Plan(PlanArgs),
}

#[derive(Args)]
struct PlanArgs {
    /// Motion: front-jump rear-jump left-jump right-jump yaw-spin front-flip back-flip left-flip
    /// right-flip (required unless --task is given).
    #[arg(long, value_name = "KIND")]
    motion: Option<MotionKind>,
    /// Target CoM displacement along x at touchdown, m [default: 0; flips: -0.2 back, +0.2 front].
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    dx: Option<f64>,
    /// Target CoM displacement along y (left is +y), m [default: 0; flips: +0.2 left, -0.2 right].
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    dy: Option<f64>,
    /// Landing ground height relative to the start ground (a desk: > 0), m [default: 0].
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    dz: Option<f64>,
    /// Rotation about the motion's axis at touchdown, deg, in the motion's own sense
    /// [default: 360 for flips, 180 for yaw-spin, 0 for jumps].
    #[arg(long, value_name = "DEG", allow_negative_numbers = true)]
    rotation: Option<f64>,
    /// Where the landing platform (dz != 0) begins along the travel axis, m [default: half way].
    #[arg(long, value_name = "M", allow_negative_numbers = true)]
    platform_edge: Option<f64>,
    /// CoM height of the start crouch, m [default: chosen by the planner within 0.4 to 0.7 of the
    /// leg length l2 + l3].
    #[arg(long, value_name = "M")]
    start_height: Option<f64>,
    /// A box on the ground, repeatable: start=M,end=M,height=M[,margin=M] (along the travel axis
    /// from the start CoM; margin default 0.02 m).
    #[arg(
        long = "ground-obstacle",
        value_name = "SPEC",
        allow_negative_numbers = true
    )]
    ground_obstacles: Vec<Obstacle>,
    /// The top bar of a window, repeatable: start=M,end=M,height=M[,margin=M] (height = lower
    /// edge of the bar above the floor).
    #[arg(
        long = "aerial-obstacle",
        value_name = "SPEC",
        allow_negative_numbers = true
    )]
    aerial_obstacles: Vec<Obstacle>,
    /// The whole task as a YAML or JSON file (docs/task-format.md); excludes the task flags.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["motion", "dx", "dy", "dz", "rotation", "platform_edge", "start_height", "ground_obstacles", "aerial_obstacles"])]
    task: Option<PathBuf>,
    /// Robot description: a built-in name (mini-cheetah, mini-cheetah-paper) or a YAML file.
    #[arg(long, default_value = "mini-cheetah-paper")]
    robot: String,
    /// Random seed of DE.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Fitness: priority-first, priority-sum, flat, deb.
    #[arg(long, default_value = "priority-sum")]
    fitness: FitnessKind,
    /// DE strategy: rand1bin, best1bin, current-to-best1bin, jde.
    #[arg(long, default_value = "jde")]
    strategy: Strategy,
    /// DE population size.
    #[arg(long, default_value_t = 112)]
    population: usize,
    /// Generation limit.
    #[arg(long, default_value_t = 500)]
    generations: usize,
    /// Wall-clock budget, s (none by default).
    #[arg(long, value_name = "S")]
    time_budget: Option<f64>,
    /// Trajectory file to write (JSON) [default: <motion>.traj.json].
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Convergence history (CSV: generation, evaluations, best fitness, best energy, feasible
    /// count) [default: next to --out, .history.csv].
    #[arg(long, value_name = "FILE")]
    history: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

fn field_flag(field: &str) -> &str {
    match field {
        "dx_m" => "--dx",
        "dy_m" => "--dy",
        "dz_m" => "--dz",
        "rotation_deg" => "--rotation",
        "platform_edge_m" => "--platform-edge",
        "start_height_m" => "--start-height",
        f if f.starts_with("ground_obstacles") => "--ground-obstacle",
        f if f.starts_with("aerial_obstacles") => "--aerial-obstacle",
        _ => "--task",
    }
}

fn load_task(path: &Path) -> anyhow::Result<Task> {
    let is_json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    if is_json {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        serde_json::from_str(&text).with_context(|| format!("{}: invalid task", path.display()))
    } else {
        Ok(cheetah_jump::yaml::load(path)?)
    }
}

fn plan(a: PlanArgs) -> anyhow::Result<i32> {
    let (task, from_file) = match &a.task {
        Some(p) => (load_task(p)?, true),
        None => {
            let Some(motion) = a.motion else {
                bail!("give --motion KIND or --task FILE");
            };
            let mut t = Task::new(motion);
            t.dx_m = a.dx;
            t.dy_m = a.dy;
            t.dz_m = a.dz;
            t.rotation_deg = a.rotation;
            t.platform_edge_m = a.platform_edge;
            t.start_height_m = a.start_height;
            t.ground_obstacles = a.ground_obstacles.clone();
            t.aerial_obstacles = a.aerial_obstacles.clone();
            (t, false)
        }
    };
    let robot =
        RobotDescription::resolve(&a.robot).with_context(|| format!("--robot {}", a.robot))?;
    let problem = match JumpProblem::new(&robot, &task) {
        Ok(p) => p,
        Err(SetupError::Task(e)) => {
            let origin = if from_file {
                a.task
                    .as_ref()
                    .map(|p| p.display().to_string())
                    .unwrap_or_default()
            } else {
                field_flag(&e.field).to_string()
            };
            bail!("invalid task ({origin}): {e}");
        }
        Err(e) => bail!("{e}"),
    };
    let settings = DeSettings {
        strategy: a.strategy,
        seed: a.seed,
        fitness: a.fitness,
        population: a.population,
        max_generations: a.generations,
        time_budget: a.time_budget.map(Duration::from_secs_f64),
        ..planner_de_settings(a.seed)
    };
    let result = optimize(&problem, &settings);
    let motion = problem.task.motion;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{motion}.traj.json")));
    let history = a
        .history
        .clone()
        .unwrap_or_else(|| out.with_extension("history.csv"));
    let mut csv =
        String::from("generation,evaluations,best_fitness,best_energy_j,feasible_count\n");
    for r in &result.history {
        csv.push_str(&format!(
            "{},{},{},{},{}\n",
            r.generation, r.evaluations, r.best_fitness, r.best_energy_j, r.feasible_count
        ));
    }
    cheetah_jump::yaml::write_atomic(&history, csv.as_bytes())
        .with_context(|| format!("--history {}", history.display()))?;
    // Re-evaluate the best candidate in full for the report.
    let mut scratch = JumpScratch::default();
    let mut eval = Evaluation::default();
    let mut worst = [0.0; N_LEVELS];
    problem.evaluate_detailed(&result.best_x, &mut scratch, false, &mut eval, &mut worst);
    let feasible = eval.is_feasible();
    let first_bad = (0..N_LEVELS).find(|&i| eval.violation[i] > 0.0 || i >= eval.evaluated_levels);
    let mut check_json = serde_json::Value::Null;
    let mut check_passed = None;
    if feasible {
        let traj = problem
            .trajectory(&result.best_x, eval.energy_j)
            .context("a feasible design did not decode to a trajectory")?;
        traj.save(&out)
            .with_context(|| format!("--out {}", out.display()))?;
        let report = checker::check(&traj, &robot);
        check_passed = Some(report.passed());
        check_json = serde_json::to_value(&report)?;
    }
    let wall = result.wall_time.as_secs_f64();
    let level_name = |i: usize| LEVELS[i].0;
    if a.json {
        let levels: Vec<_> = (0..N_LEVELS)
            .map(|i| {
                serde_json::json!({"level": i, "name": LEVELS[i].0, "unit": LEVELS[i].1,
                    "violation": eval.violation[i], "worst": worst[i]})
            })
            .collect();
        let obj = serde_json::json!({
            "feasible": feasible,
            "motion": motion.name(),
            "robot": robot.name,
            "seed": a.seed,
            "fitness": a.fitness.name(),
            "highest_level_reached": first_bad.unwrap_or(N_LEVELS),
            "highest_level_name": first_bad.map(level_name).unwrap_or("all met"),
            "n_levels": N_LEVELS,
            "levels": levels,
            "energy_j": if feasible { serde_json::json!(eval.energy_j) } else { serde_json::Value::Null },
            "generations": result.generations,
            "evaluations": result.evaluations,
            "rejected_early": result.rejected_early,
            "generations_to_first_feasible": result.generation_of_first_feasible,
            "evaluations_to_first_feasible": result.evaluations_to_first_feasible,
            "wall_time_s": wall,
            "stop_reason": format!("{:?}", result.stop_reason),
            "design": result.best_x,
            "design_names": problem.names,
            "out": if feasible { serde_json::json!(out.display().to_string()) } else { serde_json::Value::Null },
            "history": history.display().to_string(),
            "checker_passed": check_passed,
            "checker": check_json,
        });
        let mut so = std::io::stdout().lock();
        writeln!(so, "{obj}")?;
    } else if feasible {
        println!(
            "{motion}: feasible, energy {:.2} J; first feasible after {} evaluations (generation {}), {} evaluations in {} generations, {:.2} s; checker {}; wrote {} and {}",
            eval.energy_j,
            result.evaluations_to_first_feasible.map_or("-".into(), |v| v.to_string()),
            result.generation_of_first_feasible.map_or("-".into(), |v| v.to_string()),
            result.evaluations,
            result.generations,
            wall,
            if check_passed == Some(true) { "agrees" } else { "DISAGREES" },
            out.display(),
            history.display()
        );
    }
    if !feasible {
        let i = first_bad.unwrap_or(0);
        eprintln!(
            "{motion}: no feasible trajectory after {} evaluations ({:.2} s): stopped at level {i} `{}`: worst excess {:.4} {} (violation measure {:.4})",
            result.evaluations, wall, LEVELS[i].0, worst[i], LEVELS[i].1, eval.violation[i]
        );
        return Ok(3);
    }
    if check_passed != Some(true) {
        eprintln!("{motion}: the independent checker disagrees with the planner: {check_json}");
        return Ok(4);
    }
    Ok(0)
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let code = match cli.command {
        Command::Plan(a) => plan(a)?,
    };
    if code != 0 {
        std::process::exit(code);
    }
    Ok(())
}
