//! One task, one seed: plan with DE (`planner::plan`, the take-offs in order), decode the best
//! design into a trajectory, re-check it with the independent checker and, when asked, prove it in
//! the closed loop (`verify`). `jump-library plan` and `jump-library survey` both go through
//! [`plan_check_prove`], so a plan is accepted by the same steps wherever it is made.
use crate::verify;
use anyhow::Context;
use cheetah_jump::controller::ControllerConfig;
use cheetah_jump::judge::Verdict;
use cheetah_jump::planner::checker::{self, CheckReport};
use cheetah_jump::planner::de::DeSettings;
use cheetah_jump::planner::model::SetupError;
use cheetah_jump::planner::plan::{self, Planned};
use cheetah_jump::planner::task::Task;
use cheetah_jump::robot::RobotDescription;
use cheetah_jump::trajectory::Trajectory;
use cheetah_sim::World;

/// The closed loop a plan is proved in.
pub struct Proof<'a> {
    pub world: &'a World,
    pub config: &'a ControllerConfig,
}

/// What one seed gave.
pub struct Outcome {
    pub planned: Planned,
    /// The trajectory of a feasible design and the checker's report on it.
    pub checked: Option<(Trajectory, CheckReport)>,
    /// The closed-loop verdict, when a proof was asked for and the checker agreed.
    pub proof: Option<Verdict>,
}

impl Outcome {
    pub fn feasible(&self) -> bool {
        self.planned.result.feasible()
    }

    /// Feasible, confirmed by the checker and, if a proof was asked for, landed.
    pub fn accepted(&self) -> bool {
        let checked = self.checked.as_ref().is_some_and(|(_, r)| r.passed());
        checked && self.proof.as_ref().is_none_or(|v| v.landed)
    }
}

/// Plans `task` with `settings`, checks a feasible result and proves it in `proof`'s closed loop.
pub fn plan_check_prove(
    robot: &RobotDescription,
    task: &Task,
    settings: &DeSettings,
    proof: Option<&Proof>,
) -> Result<anyhow::Result<Outcome>, SetupError> {
    let planned = plan::plan(robot, task, settings)?;
    Ok(prove(robot, planned, proof))
}

fn prove(
    robot: &RobotDescription,
    planned: Planned,
    proof: Option<&Proof>,
) -> anyhow::Result<Outcome> {
    if !planned.result.feasible() {
        return Ok(Outcome {
            planned,
            checked: None,
            proof: None,
        });
    }
    let traj = planned
        .problem
        .trajectory(&planned.result.best_x, planned.result.best_eval.energy_j)
        .context("a feasible design did not decode to a trajectory")?;
    let report = checker::check(&traj, robot);
    let verdict = match proof {
        Some(p) if report.passed() => {
            Some(verify::verify(&traj, robot, p.world, p.config.clone(), true, None)?.verdict)
        }
        _ => None,
    };
    Ok(Outcome {
        planned,
        checked: Some((traj, report)),
        proof: verdict,
    })
}
