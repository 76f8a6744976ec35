//! One task: for each seed in turn, plan with DE (`planner::plan`, the take-offs in order), decode
//! the best design into a trajectory, re-check it with the independent checker and, when asked,
//! prove it in the closed loop (`verify`) and refine it there, until the caller accepts a seed's
//! result. `jump-library plan`, `survey` and `build` all go through [`plan_task`], so a plan is
//! made and accepted by the same steps wherever it is made.
//!
//! Refinement (after iterative learning against a robot): a plan that does not land is aimed where
//! the closed loop's touchdown error says (`planner::model::Aim`: the aim moves by the error turned
//! back, along the travel axis and about the rotation axis), re-planned from its own design by a
//! warm-started DE when the aimed design no longer meets the levels (half the step, then a quarter,
//! when that DE finds no design), re-checked and proved again;
//! at most [`MAX_REFINE_ITERATIONS`] times. The plan kept is the best proved one (landed first,
//! then the smallest error), and the report says whether it converged.
//!
//! A task's proofs resume from one stand-up (`verify::StandUpStart`), and while refining, a proof
//! stops at a touchdown outside half the limits (all the refinement reads of it); a kept plan
//! whose proof stopped there is proved in full before it is reported ([`keep_best`]). Both leave every verdict, and so
//! every plan, as the whole runs give them (`scripts/plans-unchanged`).
use crate::verify;
use anyhow::Context;
use cheetah_jump::controller::ControllerConfig;
use cheetah_jump::judge::{Verdict, WIRE_MARGIN};
use cheetah_jump::planner::checker::{self, CheckReport};
use cheetah_jump::planner::constraints::JumpScratch;
use cheetah_jump::planner::de::{optimize, DeSettings, Evaluation, Objective, WarmStart};
use cheetah_jump::planner::model::{Aim, JumpProblem, SetupError, N_LEVELS};
use cheetah_jump::planner::plan::{self, Planned};
use cheetah_jump::planner::task::Task;
use cheetah_jump::robot::RobotDescription;
use cheetah_jump::trajectory::Trajectory;
use cheetah_sim::World;

/// Refinement iterations at most after the first proof. A flip's touchdown attitude moves by
/// 0.1-0.3 rad between aimed steps near its target, so more steps give the near misses more
/// tries: at 6 the flips landed 63 of 67 in the survey, at 4 58 (docs/controller.md).
pub const MAX_REFINE_ITERATIONS: usize = 6;
/// The warm-started DE of a refinement step: population, generations, and the spread of the
/// initial population around the last design (fraction of each variable's range).
const REFINE_POPULATION: usize = 40;
const REFINE_GENERATIONS: usize = 80;
const REFINE_SPREAD: f64 = 0.05;
/// The refinement's DE stops once its best feasible objective (energy and anchor) gained less than
/// this fraction of the last design's energy over `REFINE_SETTLE_WINDOW` generations: it looks
/// for a feasible design near the last one, which the closed loop judges next, not for the last
/// joule. With the plan's own rule (0.01 J over 30 generations) every one of a paper robot's side
/// flip's six ran all 80 generations, feasible from generation 10-64 on, 0.07-0.14 s each.
const REFINE_ENERGY_TOL: f64 = 1e-3;
const REFINE_SETTLE_WINDOW: usize = 10;
/// The cost of moving a refined design away from the last one: a move of `REFINE_SPREAD` of
/// every variable's range costs this fraction of the last design's energy per variable.
const REFINE_ANCHOR_WEIGHT: f64 = 1.0;
/// The parts of a refinement step tried in turn when the aimed task has no feasible design.
const REFINE_STEP_FRACTIONS: [f64; 3] = [1.0, 0.5, 0.25];

/// The closed loop a plan is proved in, and whether a plan that does not land is refined there.
pub struct Proof<'a> {
    pub world: &'a World,
    pub config: &'a ControllerConfig,
    pub refine: bool,
    /// The stand-up the proofs resume from (simulated by the first).
    pub stand_up: verify::StandUpStart,
}

impl<'a> Proof<'a> {
    pub fn new(world: &'a World, config: &'a ControllerConfig, refine: bool) -> Self {
        Self {
            world,
            config,
            refine,
            stand_up: verify::StandUpStart::default(),
        }
    }

    /// Proves `traj`; `refining`: stop at a touchdown outside half the limits
    /// (`judge::WIRE_MARGIN`): what the refinement reads of such a proof (its touchdown) is then
    /// final, and only the plan it keeps needs the rest ([`keep_best`]).
    pub fn run(
        &self,
        traj: &Trajectory,
        robot: &RobotDescription,
        refining: bool,
    ) -> anyhow::Result<verify::VerifyRun> {
        let shortcuts = verify::Shortcuts {
            stand_up: Some(&self.stand_up),
            stop_at_touchdown_beyond: refining.then_some(WIRE_MARGIN),
        };
        verify::prove(traj, robot, self.world, self.config.clone(), shortcuts)
    }
}

/// One proof of a refinement.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RefineStep {
    pub aim: Aim,
    /// The aimed design met every level (after a warm-started DE where the last one did not).
    pub feasible: bool,
    /// None: not proved, or its proof stopped at a touchdown inside the limits but outside half
    /// of them (`Proof::run`), and the plan was not the one kept.
    pub landed: Option<bool>,
    pub touchdown_error_m: Option<f64>,
    pub rotation_error_rad: Option<f64>,
}

/// What refinement did.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Refinement {
    /// The first proof (aim zero) and every refinement step after it.
    pub steps: Vec<RefineStep>,
    /// The kept plan landed.
    pub converged: bool,
    /// Why it stopped: "landed within half the limits", "iteration limit", "no touchdown to
    /// correct from", "the aimed task has no feasible design", "the checker refused the aimed plan".
    pub stopped: String,
}

/// What one seed gave.
pub struct Outcome {
    pub planned: Planned,
    /// The trajectory of a feasible design and the checker's report on it.
    pub checked: Option<(Trajectory, CheckReport)>,
    /// The closed-loop verdict, when a proof was asked for and the checker agreed.
    pub proof: Option<Verdict>,
    /// The refinement, when it ran.
    pub refinement: Option<Refinement>,
}

impl Outcome {
    pub fn feasible(&self) -> bool {
        self.planned.result.feasible()
    }

    /// Feasible and confirmed by the checker.
    pub fn checker_passed(&self) -> bool {
        self.checked.as_ref().is_some_and(|(_, r)| r.passed())
    }

    /// Feasible, confirmed by the checker and, if a proof was asked for, landed.
    pub fn accepted(&self) -> bool {
        self.checker_passed() && self.proof.as_ref().is_none_or(|v| v.landed)
    }

    /// The best design evaluated in full (every level, no shortcut): the evaluation and the worst
    /// excess per level, in the level's unit.
    pub fn detail(&self) -> (Evaluation, [f64; N_LEVELS]) {
        let p = &self.planned;
        let mut eval = Evaluation::default();
        let mut worst = [0.0; N_LEVELS];
        p.problem.evaluate_detailed(
            &p.result.best_x,
            &mut JumpScratch::default(),
            false,
            &mut eval,
            &mut worst,
        );
        (eval, worst)
    }
}

/// Why [`plan_task`] made no run: the task is refused by the planner, or a step failed.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The planner refused the task or the robot (`JumpProblem::new`).
    #[error(transparent)]
    Setup(#[from] SetupError),
    /// A later step failed (decoding, the closed loop's setup).
    #[error(transparent)]
    Other(#[from] anyhow::Error),
}

/// One seed's run of [`plan_task`].
pub struct SeedRun {
    pub seed: u64,
    pub outcome: Outcome,
    /// Planning, checking, proof and refinement, s.
    pub wall_time_s: f64,
}

/// Plans `task` on `robot` with `settings` (its seed replaced by each of `seeds` in turn), checks
/// a feasible result and proves it in `proof`'s closed loop, seed after seed until `accept` takes
/// a run (it may do more with it first: the library build writes the trajectory and reads it
/// back). Returns the last run made: the one `accept` took, else the last seed's (None without
/// seeds). The runs before it are dropped as the next begins, so many seeds take no more memory
/// than one.
pub fn plan_task(
    robot: &RobotDescription,
    task: &Task,
    settings: &DeSettings,
    seeds: impl IntoIterator<Item = u64>,
    proof: Option<&Proof>,
    mut accept: impl FnMut(&SeedRun) -> anyhow::Result<bool>,
) -> Result<Option<SeedRun>, PlanError> {
    let mut last = None;
    for seed in seeds {
        let started = std::time::Instant::now();
        let settings = DeSettings {
            seed,
            ..settings.clone()
        };
        let planned = plan::plan(robot, task, &settings)?;
        let outcome =
            prove(robot, planned, proof, &settings).with_context(|| format!("seed {seed}"))?;
        let run = last.insert(SeedRun {
            seed,
            outcome,
            wall_time_s: started.elapsed().as_secs_f64(),
        });
        if accept(run)? {
            break;
        }
    }
    Ok(last)
}

/// Checks and proves a planned run; `settings` are the DE settings it was planned with (the
/// refinement's DE runs with them: the same seed, strategy and fitness, the first run's also for
/// a design the restart found under `plan::RESTART_FITNESS`: the refinement starts next to a
/// feasible design, where the hierarchy and Deb's rules rank alike).
fn prove(
    robot: &RobotDescription,
    planned: Planned,
    proof: Option<&Proof>,
    settings: &DeSettings,
) -> anyhow::Result<Outcome> {
    if !planned.result.feasible() {
        return Ok(Outcome {
            planned,
            checked: None,
            proof: None,
            refinement: None,
        });
    }
    let traj = planned
        .problem
        .trajectory(&planned.result.best_x, planned.result.best_eval.energy_j)
        .context("a feasible design did not decode to a trajectory")?;
    let report = checker::check(&traj, robot);
    let (Some(p), true) = (proof, report.passed()) else {
        return Ok(Outcome {
            planned,
            checked: Some((traj, report)),
            proof: None,
            refinement: None,
        });
    };
    // While refining, a proof that does not land within half the limits needs only its
    // touchdown: the plan kept is proved in full at the end (`keep_best`).
    let run = p.run(&traj, robot, p.refine)?;
    let verdict = run.verdict;
    // Refinement goes on until the plan lands inside the wire margin (`Verdict::settled`), so
    // that a plan proved in process also lands over the network.
    if verdict.settled() || !p.refine {
        return Ok(Outcome {
            planned,
            checked: Some((traj, report)),
            proof: Some(verdict),
            refinement: None,
        });
    }
    let first = Proved {
        traj,
        report,
        verdict,
        cut_short: run.cut_short,
    };
    let (kept, refinement) = refine(
        robot,
        &planned.problem,
        &planned.result.best_x,
        first,
        p,
        settings,
    )?;
    let Proved {
        traj,
        report,
        verdict,
        ..
    } = kept;
    Ok(Outcome {
        planned,
        checked: Some((traj, report)),
        proof: Some(verdict),
        refinement: Some(refinement),
    })
}

/// A proved plan: its trajectory, the checker's report, the closed loop's verdict, and whether the
/// run stopped at its touchdown (`Proof::run`; the verdict's end is then the touchdown's).
#[derive(Clone)]
struct Proved {
    traj: Trajectory,
    report: CheckReport,
    verdict: Verdict,
    cut_short: bool,
}

/// How far a verdict is from landing, for keeping the best plan: landed first, then the larger of
/// the position error over its limit and the rotation error over its limit.
pub fn miss(v: &Verdict) -> (bool, f64) {
    (!v.landed, v.worst_fraction())
}

impl Proved {
    /// Landed, when the proof says (it does unless it stopped at a touchdown inside the limits).
    fn landed(&self) -> Option<bool> {
        (!self.cut_short || self.verdict.missed_touchdown()).then_some(self.verdict.landed)
    }
}

/// The plan a refinement keeps, proved in full: of `proofs` (in the order they were made), the
/// first of those that landed with the smallest larger error over its limit
/// (`Verdict::worst_fraction`), else the first with the smallest. Proofs stopped at a touchdown
/// inside the limits are played in full here, in that order, until one lands: the plan and its
/// verdict are the ones whole runs of every proof would give. Returns the kept plan's index.
fn keep_best(
    proofs: &mut [Proved],
    proof: &Proof,
    robot: &RobotDescription,
) -> anyhow::Result<usize> {
    let mut order: Vec<usize> = (0..proofs.len()).collect();
    order.sort_by(|&a, &b| {
        let (fa, fb) = (
            proofs[a].verdict.worst_fraction(),
            proofs[b].verdict.worst_fraction(),
        );
        fa.total_cmp(&fb).then(a.cmp(&b))
    });
    let play_in_full = |p: &mut Proved| -> anyhow::Result<()> {
        if p.cut_short {
            p.verdict = proof.run(&p.traj, robot, false)?.verdict;
            p.cut_short = false;
        }
        Ok(())
    };
    for &i in &order {
        if proofs[i].landed() == Some(false) {
            continue;
        }
        play_in_full(&mut proofs[i])?;
        if proofs[i].verdict.landed {
            return Ok(i);
        }
    }
    let Some(&first) = order.first() else {
        anyhow::bail!("a refinement without a proof");
    };
    play_in_full(&mut proofs[first])?;
    Ok(first)
}

/// The touchdown's signed errors: along the travel axis (m) and about the rotation axis (rad).
fn signed_errors(traj: &Trajectory, v: &Verdict) -> Option<(f64, f64)> {
    let d = v.touchdown_displacement_m?;
    let turned = v.touchdown_rotation_rad?;
    let along = traj
        .task
        .motion
        .plane()
        .travel_axis()
        .map_or(0.0, |a| d[a] - v.planned_displacement_m[a]);
    Some((along, turned - v.planned_rotation_rad))
}

/// The next aim of one component: `aim - error / slope`, the slope of error over aim from the
/// previous proof `(aim, error)` when it is positive and not flatter than a quarter (the response
/// of a plan to its aim is an increasing one near unit slope: more aim, more travel or turn), else
/// 1.
fn secant_step(aim: f64, error: f64, previous: Option<(f64, f64)>) -> f64 {
    let slope = previous
        .map(|(a0, e0)| (error - e0) / (aim - a0))
        .filter(|s| s.is_finite() && *s >= 0.25 && *s <= 4.0)
        .unwrap_or(1.0);
    aim - error / slope
}

/// An aimed problem whose energy also counts how far a design moves from the last proved one
/// (`REFINE_ANCHOR_WEIGHT`): iterative learning needs the closed loop's response to the aim to be
/// a smooth one, and the lowest-energy design near the last one may differ from it in every
/// variable (and the robot's error with it) by more than the aim moved.
struct Anchored<'a> {
    problem: &'a JumpProblem,
    anchor: &'a [f64],
    /// Energy per squared move, J, per variable in units of `REFINE_SPREAD` of its range.
    weight_j: f64,
}

impl Anchored<'_> {
    fn penalty_j(&self, x: &[f64]) -> f64 {
        let (lo, hi) = (self.problem.lower(), self.problem.upper());
        let moved: f64 = x
            .iter()
            .zip(self.anchor)
            .zip(lo.iter().zip(hi))
            .filter(|(_, (l, h))| *h > *l)
            .map(|((x, a), (l, h))| ((x - a) / (REFINE_SPREAD * (h - l))).powi(2))
            .sum();
        self.weight_j * moved
    }
}

impl Objective for Anchored<'_> {
    type Scratch = JumpScratch;
    fn dim(&self) -> usize {
        self.problem.dim()
    }
    fn lower(&self) -> &[f64] {
        self.problem.lower()
    }
    fn upper(&self) -> &[f64] {
        self.problem.upper()
    }
    fn new_scratch(&self) -> JumpScratch {
        self.problem.new_scratch()
    }
    fn evaluate(&self, x: &[f64], scratch: &mut JumpScratch, shortcut: bool, out: &mut Evaluation) {
        self.problem.evaluate(x, scratch, shortcut, out);
        out.energy_j += self.penalty_j(x);
    }
    /// The aimed problem's early rejection, with the penalty (known from `x` alone) added to each
    /// partial energy, so that a trial's rejection stays as cheap as the plain problem's.
    fn evaluate_or_reject(
        &self,
        x: &[f64],
        scratch: &mut JumpScratch,
        shortcut: bool,
        reject: &dyn Fn(&Evaluation) -> bool,
        out: &mut Evaluation,
    ) -> bool {
        let penalty_j = self.penalty_j(x);
        let with_penalty = |partial: &Evaluation| {
            let mut e = *partial;
            e.energy_j += penalty_j;
            reject(&e)
        };
        let rejected = self
            .problem
            .evaluate_or_reject(x, scratch, shortcut, &with_penalty, out);
        out.energy_j += penalty_j;
        rejected
    }
}

fn refine(
    robot: &RobotDescription,
    problem: &JumpProblem,
    x0: &[f64],
    first: Proved,
    proof: &Proof,
    settings: &DeSettings,
) -> anyhow::Result<(Proved, Refinement)> {
    let step = |aim: Aim, feasible: bool, p: Option<&Proved>| RefineStep {
        aim,
        feasible,
        landed: p.and_then(|p| p.landed()),
        touchdown_error_m: p.and_then(|p| p.verdict.touchdown_error_m),
        rotation_error_rad: p.and_then(|p| p.verdict.rotation_error_rad),
    };
    let mut steps = vec![step(Aim::default(), true, Some(&first))];
    // Every proof, and the step that reports it.
    let mut proofs = vec![first];
    let mut proof_steps = vec![0];
    let mut aim = Aim::default();
    // The aim and the signed errors of the proof before the last.
    let mut previous: Option<(Aim, f64, f64)> = None;
    let mut x = x0.to_vec();
    let mut stopped = "iteration limit";
    let mut scratch = JumpScratch::default();
    let mut eval = Evaluation::default();
    let mut worst = [0.0; N_LEVELS];
    for _ in 0..MAX_REFINE_ITERATIONS {
        let last = proofs.last().expect("the first proof");
        let Some((along, turn)) = signed_errors(&last.traj, &last.verdict) else {
            stopped = "no touchdown to correct from";
            break;
        };
        let last_energy_j = last.traj.energy_j;
        // Per component: the secant through the last two proofs where they bracket a usable
        // slope, else the error turned back (a unit slope, what the first step assumes).
        let next = Aim {
            travel_m: secant_step(aim.travel_m, along, previous.map(|p| (p.0.travel_m, p.1))),
            rotation_rad: secant_step(
                aim.rotation_rad,
                turn,
                previous.map(|p| (p.0.rotation_rad, p.2)),
            ),
        };
        let from = aim;
        previous = Some((aim, along, turn));
        // The aimed design: the last one if it still meets every level, else a warm-started DE's;
        // where that finds none, half the step (twice) before giving up.
        let mut found = None;
        for fraction in REFINE_STEP_FRACTIONS {
            let tried = Aim {
                travel_m: from.travel_m + fraction * (next.travel_m - from.travel_m),
                rotation_rad: from.rotation_rad
                    + fraction * (next.rotation_rad - from.rotation_rad),
            };
            let aimed = problem.with_aim(tried);
            aimed.evaluate_detailed(&x, &mut scratch, false, &mut eval, &mut worst);
            if eval.is_feasible() {
                found = Some((tried, aimed, x.clone()));
                break;
            }
            // The plan's own settings (seed, strategy, fitness), with the refinement's population,
            // generations and warm start, and no time budget of its own.
            let settings = DeSettings {
                population: REFINE_POPULATION,
                max_generations: REFINE_GENERATIONS,
                energy_tol_j: Some(REFINE_ENERGY_TOL * last_energy_j),
                energy_settle_window: REFINE_SETTLE_WINDOW,
                time_budget: None,
                warm_start: Some(WarmStart {
                    centre: x.clone(),
                    spread: REFINE_SPREAD,
                }),
                ..settings.clone()
            };
            let anchored = Anchored {
                problem: &aimed,
                anchor: &x,
                weight_j: REFINE_ANCHOR_WEIGHT * last_energy_j,
            };
            let r = optimize(&anchored, &settings);
            if r.feasible() {
                aimed.evaluate_detailed(&r.best_x, &mut scratch, false, &mut eval, &mut worst);
                found = Some((tried, aimed, r.best_x));
                break;
            }
            steps.push(step(tried, false, None));
        }
        let Some((tried, aimed, design)) = found else {
            stopped = "the aimed task has no feasible design";
            break;
        };
        aim = tried;
        x = design;
        let traj = aimed
            .trajectory(&x, eval.energy_j)
            .context("a feasible refined design did not decode to a trajectory")?;
        let report = checker::check(&traj, robot);
        if !report.passed() {
            steps.push(step(aim, true, None));
            stopped = "the checker refused the aimed plan";
            break;
        }
        let run = proof.run(&traj, robot, true)?;
        let proved = Proved {
            traj,
            report,
            verdict: run.verdict,
            cut_short: run.cut_short,
        };
        let settled = proved.verdict.settled();
        proof_steps.push(steps.len());
        steps.push(step(aim, true, Some(&proved)));
        proofs.push(proved);
        if settled {
            stopped = "landed within half the limits";
            break;
        }
    }
    let k = keep_best(&mut proofs, proof, robot)?;
    // The proofs `keep_best` played in full now say whether they landed.
    for (p, &s) in proofs.iter().zip(&proof_steps) {
        steps[s].landed = p.landed();
    }
    let kept = proofs.swap_remove(k);
    let converged = kept.verdict.landed;
    Ok((
        kept,
        Refinement {
            steps,
            converged,
            stopped: stopped.to_string(),
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use cheetah_jump::planner::task::MotionKind;

    /// The refinement's anchor costs nothing at the last design, its weight for a move of
    /// `REFINE_SPREAD` of one variable's range, four times that for twice the move, and adds it to
    /// the energy of the aimed problem's evaluation (the levels unchanged).
    #[test]
    fn the_anchor_costs_the_squared_move_in_spreads_of_each_range() {
        let robot = RobotDescription::builtin("mini-cheetah").unwrap();
        let problem = JumpProblem::new(&robot, &Task::new(MotionKind::FrontFlip)).unwrap();
        let (lo, hi) = (problem.lower().to_vec(), problem.upper().to_vec());
        let anchor: Vec<f64> = lo.iter().zip(&hi).map(|(l, h)| 0.5 * (l + h)).collect();
        let a = Anchored {
            problem: &problem,
            anchor: &anchor,
            weight_j: 3.0,
        };
        assert_eq!(a.penalty_j(&anchor), 0.0);
        let i = (0..lo.len()).find(|&i| hi[i] > lo[i]).unwrap();
        for (moves, cost) in [(1.0, 3.0), (-2.0, 12.0)] {
            let mut x = anchor.clone();
            x[i] += moves * REFINE_SPREAD * (hi[i] - lo[i]);
            assert!(
                (a.penalty_j(&x) - cost).abs() < 1e-9,
                "{moves}: {}",
                a.penalty_j(&x)
            );
            let (mut plain, mut anchored) = (Evaluation::default(), Evaluation::default());
            let mut scratch = problem.new_scratch();
            problem.evaluate(&x, &mut scratch, false, &mut plain);
            a.evaluate(&x, &mut scratch, false, &mut anchored);
            assert_eq!(plain.violation, anchored.violation);
            assert!((anchored.energy_j - plain.energy_j - cost).abs() < 1e-9);
            // The early-rejecting path gives the same evaluation when nothing is rejected, and its
            // partial energies carry the penalty: a rejection at the penalty alone cuts it short.
            let mut kept = Evaluation::default();
            assert!(!a.evaluate_or_reject(&x, &mut scratch, false, &|_| false, &mut kept));
            assert_eq!(kept.violation, anchored.violation);
            assert!((kept.energy_j - anchored.energy_j).abs() < 1e-9);
            let below = |e: &Evaluation| e.energy_j >= cost - 1e-9;
            let mut cut = Evaluation::default();
            assert!(a.evaluate_or_reject(&x, &mut scratch, false, &below, &mut cut));
        }
    }
}
