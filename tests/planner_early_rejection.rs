//! DE's early rejection of trials (a partial evaluation already ranking a trial behind its parent
//! stops the evaluation) is exact: with it and without it, every fitness variant takes the same
//! decisions, so the run is bitwise the same, and it does reject (all but priority-first, whose
//! shortcut stops earlier still).
use cheetah_jump::planner::constraints::{planner_de_settings, JumpScratch};
use cheetah_jump::planner::de::{optimize, DeResult, Evaluation, Objective};
use cheetah_jump::planner::fitness::FitnessKind;
use cheetah_jump::planner::model::JumpProblem;
use cheetah_jump::planner::task::{MotionKind, Takeoff, Task};
use cheetah_jump::robot::RobotDescription;

/// The jump problem with the trait's default `evaluate_or_reject` (always the full evaluation).
struct NoRejection<'a>(&'a JumpProblem);

impl Objective for NoRejection<'_> {
    type Scratch = JumpScratch;
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn lower(&self) -> &[f64] {
        self.0.lower()
    }
    fn upper(&self) -> &[f64] {
        self.0.upper()
    }
    fn new_scratch(&self) -> JumpScratch {
        self.0.new_scratch()
    }
    fn evaluate(&self, x: &[f64], s: &mut JumpScratch, shortcut: bool, out: &mut Evaluation) {
        self.0.evaluate(x, s, shortcut, out)
    }
}

fn same(a: &DeResult, b: &DeResult) -> bool {
    a.best_x == b.best_x
        && a.best_fitness.to_bits() == b.best_fitness.to_bits()
        && a.evaluations == b.evaluations
        && a.evaluations_to_first_feasible == b.evaluations_to_first_feasible
        && a.generations == b.generations
        && a.history.len() == b.history.len()
        && a.history.iter().zip(&b.history).all(|(x, y)| {
            x.best_fitness.to_bits() == y.best_fitness.to_bits()
                && x.feasible_count == y.feasible_count
        })
}

#[test]
fn early_rejection_takes_the_decisions_of_the_full_evaluation() {
    let robot = RobotDescription::builtin("mini-cheetah-paper").unwrap();
    // The desk with the all-feet takeoff: the other design vector and decode.
    let mut desk = Task::reference(MotionKind::FrontJump);
    desk.dx_m = Some(0.5);
    desk.dz_m = Some(0.27);
    desk.platform_edge_m = Some(0.3);
    desk.takeoff = Some(Takeoff::AllFeet);
    let tasks = [
        Task::reference(MotionKind::FrontJump),
        Task::reference(MotionKind::BackFlip),
        desk,
    ];
    for task in tasks {
        let motion = task.motion;
        let problem = JumpProblem::new(&robot, &task).unwrap();
        for fitness in FitnessKind::ALL {
            let mut s = planner_de_settings(2);
            s.fitness = fitness;
            s.max_generations = 60;
            let with = optimize(&problem, &s);
            let without = optimize(&NoRejection(&problem), &s);
            assert!(same(&with, &without), "{motion:?} {fitness}: runs differ");
            assert_eq!(without.rejected_early, 0);
            // Priority-first already stops at the first violated level (its shortcut), so in a
            // short run its trials rarely reach a checkpoint; the others must reject.
            if fitness != FitnessKind::PriorityFirst {
                assert!(
                    with.rejected_early > 0,
                    "{motion:?} {fitness}: nothing rejected early"
                );
            }
        }
    }
}
