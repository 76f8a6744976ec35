//! `jump-library survey`: how often a feasible plan lands. For every robot, motion and seed it plans
//! the motion's reference task (`Task::reference`: a 0.3 m front jump, 0.2 m for the other jumps,
//! the defaults for the spin and the flips) in the world's friction, checks it and proves it in the
//! closed loop with the one judge (`cheetah_jump::judge`), then prints per robot and motion the
//! feasible and landed counts with the median errors and plan times.
use crate::pipeline::{self, Proof};
use anyhow::{bail, Context};
use cheetah_jump::controller::ControllerConfig;
use cheetah_jump::planner::constraints::planner_de_settings;
use cheetah_jump::planner::task::{MotionKind, Task};
use cheetah_jump::robot::RobotDescription;
use cheetah_sim::World;
use serde::Serialize;
use std::io::Write;

/// One run of the survey.
#[derive(Serialize)]
pub struct Row {
    pub robot: String,
    pub motion: MotionKind,
    pub seed: u64,
    pub feasible: bool,
    pub checker_passed: Option<bool>,
    pub landed: bool,
    pub takeoff: String,
    pub energy_j: Option<f64>,
    /// Planning, proof and refinement, s.
    pub plan_wall_time_s: f64,
    pub verdict: Option<cheetah_jump::judge::Verdict>,
    pub refinement: Option<crate::pipeline::Refinement>,
}

/// The counts of one robot and motion.
#[derive(Serialize)]
pub struct Count {
    pub robot: String,
    pub motion: MotionKind,
    pub seeds: usize,
    pub feasible: usize,
    pub landed: usize,
    pub median_touchdown_error_m: Option<f64>,
    pub median_rotation_error_rad: Option<f64>,
    pub median_plan_wall_time_s: Option<f64>,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// Runs the survey and prints it (text, or one JSON object). Returns the exit status.
pub fn survey(
    robots: &[RobotDescription],
    motions: &[MotionKind],
    seeds: std::ops::RangeInclusive<u64>,
    world: &World,
    config: &ControllerConfig,
    refine: bool,
    json: bool,
) -> anyhow::Result<i32> {
    if seeds.is_empty() {
        bail!("--seeds: give at least one seed");
    }
    let proof = Proof {
        world,
        config,
        refine,
    };
    let mut rows = Vec::new();
    let mut counts = Vec::new();
    for robot in robots {
        for &motion in motions {
            let mut task = Task::reference(motion);
            task.ground_friction = Some(world.ground_friction);
            let mut these = Vec::new();
            for seed in seeds.clone() {
                let started = std::time::Instant::now();
                let o = pipeline::plan_check_prove(
                    robot,
                    &task,
                    &planner_de_settings(seed),
                    Some(&proof),
                )
                .map_err(|e| anyhow::anyhow!("{}: {motion}: {e}", robot.name))?
                .with_context(|| format!("{}: {motion}, seed {seed}", robot.name))?;
                let wall = started.elapsed().as_secs_f64();
                let row = Row {
                    robot: robot.name.clone(),
                    motion,
                    seed,
                    feasible: o.feasible(),
                    checker_passed: o.checked.as_ref().map(|(_, r)| r.passed()),
                    landed: o.accepted() && o.proof.is_some(),
                    takeoff: o.planned.problem.task.takeoff.name().to_string(),
                    energy_j: o.feasible().then_some(o.planned.result.best_eval.energy_j),
                    plan_wall_time_s: wall,
                    verdict: o.proof,
                    refinement: o.refinement,
                };
                if !json {
                    eprintln!(
                        "{} {motion} seed {seed}: {}{}",
                        robot.name,
                        match (row.feasible, row.landed) {
                            (false, _) => "no feasible plan".to_string(),
                            (true, true) => "landed".to_string(),
                            (true, false) => format!(
                                "NOT LANDED: {}",
                                row.verdict
                                    .as_ref()
                                    .map_or("refused by the checker".into(), |v| v
                                        .problems
                                        .join("; "))
                            ),
                        },
                        format_args!(" ({wall:.2} s to plan)")
                    );
                }
                these.push(row);
            }
            let verdicts = || these.iter().filter_map(|r| r.verdict.as_ref());
            counts.push(Count {
                robot: robot.name.clone(),
                motion,
                seeds: these.len(),
                feasible: these.iter().filter(|r| r.feasible).count(),
                landed: these.iter().filter(|r| r.landed).count(),
                median_touchdown_error_m: median(
                    verdicts().filter_map(|v| v.touchdown_error_m).collect(),
                ),
                median_rotation_error_rad: median(
                    verdicts().filter_map(|v| v.rotation_error_rad).collect(),
                ),
                median_plan_wall_time_s: median(these.iter().map(|r| r.plan_wall_time_s).collect()),
            });
            rows.extend(these);
        }
    }
    let feasible: usize = counts.iter().map(|c| c.feasible).sum();
    let landed: usize = counts.iter().map(|c| c.landed).sum();
    let mut out = std::io::stdout().lock();
    if json {
        let obj = serde_json::json!({
            "limits": cheetah_jump::judge::LIMITS,
            "ground_friction": world.ground_friction,
            "runs": rows.len(), "feasible": feasible, "landed": landed,
            "counts": counts, "rows": rows,
        });
        writeln!(out, "{obj}")?;
    } else {
        let f = |v: Option<f64>, p: usize| v.map_or("-".to_string(), |v| format!("{v:.p$}"));
        writeln!(
            out,
            "{:<20} {:<11} {:>8} {:>7} {:>14} {:>16} {:>12}",
            "robot",
            "motion",
            "feasible",
            "landed",
            "median err m",
            "median rot rad",
            "median plan s"
        )?;
        for c in &counts {
            writeln!(
                out,
                "{:<20} {:<11} {:>5}/{:<2} {:>4}/{:<2} {:>14} {:>16} {:>12}",
                c.robot,
                c.motion.name(),
                c.feasible,
                c.seeds,
                c.landed,
                c.feasible,
                f(c.median_touchdown_error_m, 3),
                f(c.median_rotation_error_rad, 3),
                f(c.median_plan_wall_time_s, 2)
            )?;
        }
        writeln!(
            out,
            "{landed} of {feasible} feasible plans landed ({} runs; landed: touchdown within {} m and {} rad of the target, no fault, upright and at rest in stand)",
            rows.len(),
            cheetah_jump::judge::LIMITS.position_m,
            cheetah_jump::judge::LIMITS.attitude_rad
        )?;
    }
    Ok(0)
}
