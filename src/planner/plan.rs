//! The planning core: DE over the take-offs of a task (for one seed). `jump-library`'s
//! `pipeline::plan_task` (what `plan`, `survey` and `build` call) adds the seeds, the checker and
//! the closed-loop proof around it; the tests call it alone. It tries the takeoff the task names,
//! or, for a jump that names none, one takeoff and the other only when DE finds no feasible design
//! with the first (docs/formulation.md, sections 3 and 9): a jump along x (front, rear, the desk,
//! the window) the all-feet takeoff first, a sideways jump the paper's last-pair takeoff first.
//! That order is what lands in the closed loop (docs/controller.md, "Which plans land": with
//! all-feet first 20 of 20 front and 20 of 20 rear jumps land, with last-pair first 19 and 12;
//! sideways the all-feet plans touch down on target and then tip over their leading feet).
use super::de::{optimize, DeResult, DeSettings};
use super::model::{JumpProblem, SetupError};
use super::task::{MotionKind, MotionPlane, Takeoff, Task};
use crate::robot::RobotDescription;
use std::time::Duration;

/// The takeoffs to try for `task`, in order: the one it names, or for a jump that names none
/// all-feet then last-pair along x and last-pair then all-feet sideways (see the module's text).
/// Flips and the spin have one takeoff each.
pub fn takeoffs_to_try(task: &Task) -> &'static [Takeoff] {
    match task.takeoff {
        Some(Takeoff::LastPair) => &[Takeoff::LastPair],
        Some(Takeoff::AllFeet) => &[Takeoff::AllFeet],
        None if task.motion.is_flip() => &[Takeoff::LastPair],
        None if task.motion == MotionKind::YawSpin => &[Takeoff::AllFeet],
        None if task.motion.plane() == MotionPlane::Sagittal => {
            &[Takeoff::AllFeet, Takeoff::LastPair]
        }
        None => &[Takeoff::LastPair, Takeoff::AllFeet],
    }
}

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
    pub attempts: Vec<Attempt>,
}

/// Plans `task` on `robot` with `settings` (the same settings, seed included, for every takeoff
/// tried). When no takeoff gives a feasible design, the result is the run that got furthest down
/// the priority levels (the first on a tie).
pub fn plan(
    robot: &RobotDescription,
    task: &Task,
    settings: &DeSettings,
) -> Result<Planned, SetupError> {
    // The run that got furthest down the levels so far, with its depth (feasible: past them all).
    let mut best: Option<(usize, JumpProblem, DeResult)> = None;
    let mut attempts = Vec::new();
    for &takeoff in takeoffs_to_try(task) {
        let problem = JumpProblem::new(robot, &with_takeoff(task, takeoff))?;
        let result = optimize(&problem, settings);
        let first_violated = result.best_eval.first_violated();
        let feasible = first_violated.is_none();
        attempts.push(Attempt {
            takeoff,
            feasible,
            first_violated,
            evaluations: result.evaluations,
            wall_time: result.wall_time,
        });
        let depth = first_violated.unwrap_or(usize::MAX);
        if best.as_ref().is_none_or(|(d, _, _)| depth > *d) {
            best = Some((depth, problem, result));
        }
        if feasible {
            break;
        }
    }
    let (_, problem, result) = best.expect("every task has at least one takeoff to try");
    Ok(Planned {
        problem,
        result,
        attempts,
    })
}
