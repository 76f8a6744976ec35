//! The planning core: DE over the take-offs of a task (for one seed). `jump-library`'s
//! `pipeline::plan_task` (what `plan`, `survey` and `build` call) adds the seeds, the checker and
//! the closed-loop proof around it; the tests call it alone. It tries the task's takeoffs in order
//! (`Task::takeoffs`: the one it names, or for a jump that names none one and then the other only
//! when DE finds no feasible design with the first; docs/formulation.md, sections 3 and 9), and
//! when none gives a feasible design, tries them again with a larger population under Deb's
//! feasibility rules.
use super::de::{optimize, DeResult, DeSettings};
use super::fitness::FitnessKind;
use super::model::{JumpProblem, SetupError};
use super::task::{Takeoff, Task};
use crate::robot::RobotDescription;
use std::time::{Duration, Instant};

/// When no takeoff gives a feasible design, the takeoffs are tried again, once, with a population
/// this many times the given one (a restart with a larger population, as IPOP restarts do). The
/// first run's population (112) stalls above the joint-clearance and obstacle levels of many
/// flips, and 4 times as many individuals, with the same seed and generation limit, pass them
/// (what `jump-library survey` measured: docs/formulation.md, section 9).
pub const RESTART_POPULATION_FACTOR: usize = 4;

/// The restart ranks its designs by Deb's feasibility rules (feasible before infeasible, the
/// infeasible by their summed violation), whatever the first run's fitness. The hierarchy's
/// first run settles where a level it cannot pass is least violated: `mini-cheetah`'s back
/// flip on all 10 seeds and the paper robot's on 3 put the rear knees into the floor
/// (joint clearance) and the restart with the hierarchy stayed there, where Deb's rules trade
/// that level against the others and found a feasible back flip on 20 of 20 (`jump-library
/// survey`, docs/optimizer.md, "Which fitness plans").
pub const RESTART_FITNESS: FitnessKind = FitnessKind::Deb;

/// `task` with its takeoff fixed to `takeoff`.
pub fn with_takeoff(task: &Task, takeoff: Takeoff) -> Task {
    Task {
        takeoff: Some(takeoff),
        ..task.clone()
    }
}

/// What one DE run reached.
#[derive(Clone, Copy, Debug)]
pub struct Attempt {
    pub takeoff: Takeoff,
    pub population: usize,
    pub fitness: FitnessKind,
    pub feasible: bool,
    /// The first violated level of the run's best design (`None`: feasible).
    pub first_violated: Option<usize>,
    pub evaluations: u64,
    pub wall_time: Duration,
}

/// A planned task: the problem and the DE run the result stands on, and every run made.
pub struct Planned {
    pub problem: JumpProblem,
    pub result: DeResult,
    /// The fitness of the run the result stands on (`plan --json` reports it; a refinement's DE
    /// ranks by the first run's, the caller's settings).
    pub fitness: FitnessKind,
    pub attempts: Vec<Attempt>,
}

/// Plans `task` on `robot` with `settings` (the same settings, seed included, for every takeoff
/// tried), then, if no takeoff gave a feasible design, once more with the population times
/// [`RESTART_POPULATION_FACTOR`] and the fitness [`RESTART_FITNESS`]. `settings.time_budget` bounds all the runs together. When no
/// run gives a feasible design, the result is the run that got furthest down the priority
/// levels (the first on a tie).
pub fn plan(
    robot: &RobotDescription,
    task: &Task,
    settings: &DeSettings,
) -> Result<Planned, SetupError> {
    let started = Instant::now();
    // Each takeoff's problem, set up at its first run (the restart reuses it).
    let takeoffs = task.takeoffs();
    let mut problems: Vec<Option<JumpProblem>> = takeoffs.iter().map(|_| None).collect();
    // The run that got furthest down the levels so far: its depth (feasible: past them all), its
    // takeoff's index, its fitness and its result.
    let mut best: Option<(usize, usize, FitnessKind, DeResult)> = None;
    let mut attempts = Vec::new();
    let runs = [
        (settings.population, settings.fitness),
        (
            settings.population * RESTART_POPULATION_FACTOR,
            RESTART_FITNESS,
        ),
    ];
    'runs: for (population, fitness) in runs {
        for (i, &takeoff) in takeoffs.iter().enumerate() {
            let time_budget = match settings.time_budget {
                Some(b) if started.elapsed() >= b && !attempts.is_empty() => break 'runs,
                Some(b) => Some(b.saturating_sub(started.elapsed())),
                None => None,
            };
            let run_settings = DeSettings {
                population,
                fitness,
                time_budget,
                ..settings.clone()
            };
            let problem = match &mut problems[i] {
                Some(p) => p,
                slot => slot.insert(JumpProblem::new(robot, &with_takeoff(task, takeoff))?),
            };
            let result = optimize(problem, &run_settings);
            let first_violated = result.best_eval.first_violated();
            let feasible = first_violated.is_none();
            attempts.push(Attempt {
                takeoff,
                population,
                fitness,
                feasible,
                first_violated,
                evaluations: result.evaluations,
                wall_time: result.wall_time,
            });
            let depth = first_violated.unwrap_or(usize::MAX);
            if best.as_ref().is_none_or(|(d, _, _, _)| depth > *d) {
                best = Some((depth, i, fitness, result));
            }
            if feasible {
                break 'runs;
            }
        }
    }
    let (_, i, fitness, result) = best.expect("every task has at least one takeoff to try");
    let problem = problems[i]
        .take()
        .expect("the best run's takeoff was set up");
    Ok(Planned {
        problem,
        result,
        fitness,
        attempts,
    })
}
