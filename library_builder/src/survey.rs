//! `jump-library survey`: how often a feasible plan lands. For every robot, motion and seed it plans
//! the motion's reference task (`Task::reference`: a 0.3 m front jump, 0.2 m for the other jumps,
//! the defaults for the spin and the flips), and on request the paper's obstacle tasks (the 27 cm
//! desk, the window over the 30 cm bar, the left flip over the 27 cm box), each in its world (the
//! `--world`, else the one its platform and obstacles make, `World::for_task`), checks it and
//! proves it in the closed loop with the one judge (`cheetah_jump::judge`), then prints per robot
//! and task the feasible and landed counts with the median errors and plan times.
use crate::pipeline::{self, Proof};
use anyhow::{bail, Context};
use cheetah_jump::controller::ControllerConfig;
use cheetah_jump::planner::constraints::planner_de_settings;
use cheetah_jump::planner::task::{MotionKind, Obstacle, Task};
use cheetah_jump::robot::RobotDescription;
use cheetah_sim::World;
use serde::Serialize;
use std::io::Write;

/// The tasks of a survey: a name and the task.
pub fn tasks(motions: &[MotionKind], obstacle_tasks: bool) -> Vec<(String, Task)> {
    let mut out: Vec<(String, Task)> = motions
        .iter()
        .map(|&m| (m.name().to_string(), Task::reference(m)))
        .collect();
    if obstacle_tasks {
        let o = |start_m, end_m, height_m| Obstacle {
            start_m,
            end_m,
            height_m,
            margin_m: 0.02,
        };
        let mut desk = Task::new(MotionKind::FrontJump);
        desk.dx_m = Some(0.5);
        desk.dz_m = Some(0.27);
        desk.platform_edge_m = Some(0.3);
        let mut window = Task::new(MotionKind::FrontJump);
        window.dx_m = Some(0.9);
        window.ground_obstacles.push(o(0.4, 0.42, 0.3));
        window.aerial_obstacles.push(o(0.4, 0.42, 0.8));
        let mut box_flip = Task::new(MotionKind::LeftFlip);
        box_flip.dy_m = Some(0.7);
        box_flip.ground_obstacles.push(o(0.3, 0.4, 0.27));
        out.push(("desk-27cm".into(), desk));
        out.push(("window-30cm-bar".into(), window));
        out.push(("left-flip-27cm-box".into(), box_flip));
    }
    out
}

/// One run of the survey.
#[derive(Serialize)]
pub struct Row {
    pub robot: String,
    pub task: String,
    pub motion: MotionKind,
    pub seed: u64,
    pub feasible: bool,
    pub checker_passed: Option<bool>,
    pub landed: bool,
    /// A landed plan on flat ground played again from where it landed (`verify --jumps 2`):
    /// landed both times. None: not landed, or a task with a platform or obstacles.
    pub landed_again: Option<bool>,
    pub takeoff: String,
    pub energy_j: Option<f64>,
    /// Planning, proof and refinement, s.
    pub plan_wall_time_s: f64,
    pub verdict: Option<cheetah_jump::judge::Verdict>,
    pub refinement: Option<crate::pipeline::Refinement>,
}

/// The counts of one robot and task.
#[derive(Serialize)]
pub struct Count {
    pub robot: String,
    pub task: String,
    pub motion: MotionKind,
    pub seeds: usize,
    pub feasible: usize,
    pub landed: usize,
    /// Landed plans that landed again when played a second time from their landing (flat tasks).
    pub landed_again: Option<usize>,
    pub median_touchdown_error_m: Option<f64>,
    pub median_rotation_error_rad: Option<f64>,
    pub median_plan_wall_time_s: Option<f64>,
    /// Why the task was not planned on this robot at all.
    pub refused: Option<String>,
}

pub(crate) fn median(mut v: Vec<f64>) -> Option<f64> {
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
/// `world`: the world of every task (`--world`); None: each task's own (`World::for_task`).
#[allow(clippy::too_many_arguments)]
pub fn survey(
    robots: &[RobotDescription],
    tasks: &[(String, Task)],
    seeds: std::ops::RangeInclusive<u64>,
    world: Option<&World>,
    config: &ControllerConfig,
    refine: bool,
    json: bool,
) -> anyhow::Result<crate::exit::Exit> {
    if seeds.is_empty() {
        bail!("--seeds: give at least one seed");
    }
    let mut rows = Vec::new();
    let mut counts = Vec::new();
    for robot in robots {
        let kin = cheetah_jump::robot::LegKinematics::new(robot);
        for (name, task) in tasks {
            let mut task = task.clone();
            let motion = task.motion;
            let world = match world {
                Some(w) => w.clone(),
                None => {
                    let resolved = task
                        .resolve(kin.l2_m + kin.l3_m)
                        .map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
                    World::for_task(&resolved).map_err(|e| anyhow::anyhow!("{name}: {e}"))?
                }
            };
            task.ground_friction = Some(world.ground_friction);
            // A task this robot cannot have (a platform edge its feet overlap, say) is counted as
            // refused, with the reason, and the survey goes on.
            let problem = cheetah_jump::planner::model::JumpProblem::new(robot, &task);
            if let Err(e) = &problem {
                if !json {
                    eprintln!("{} {name}: task refused: {e}", robot.name);
                }
                counts.push(Count {
                    robot: robot.name.clone(),
                    task: name.clone(),
                    motion,
                    seeds: 0,
                    feasible: 0,
                    landed: 0,
                    landed_again: None,
                    median_touchdown_error_m: None,
                    median_rotation_error_rad: None,
                    median_plan_wall_time_s: None,
                    refused: Some(e.to_string()),
                });
                continue;
            }
            // A task on flat ground is played twice too: a node plays a sequence of requests.
            let flat = problem.is_ok_and(|p| p.task.on_flat_ground());
            let proof = Proof::new(&world, config, refine);
            // Every seed is a run of its own: none is accepted, so that all are tried; each is
            // counted and reported as it ends.
            let mut these = Vec::new();
            pipeline::plan_task(
                robot,
                &task,
                &planner_de_settings(*seeds.start()),
                seeds.clone(),
                Some(&proof),
                |run| {
                    let (seed, o, wall) = (run.seed, &run.outcome, run.wall_time_s);
                    let landed = o.accepted() && o.proof.is_some();
                    let landed_again = match &o.checked {
                        Some((traj, _)) if landed && flat => Some(
                            crate::verify::verify_jumps(
                                traj,
                                robot,
                                &world,
                                config.clone(),
                                true,
                                None,
                                2,
                            )?
                            .all_landed(),
                        ),
                        _ => None,
                    };
                    let row = Row {
                        robot: robot.name.clone(),
                        task: name.clone(),
                        motion,
                        seed,
                        feasible: o.feasible(),
                        checker_passed: o.checked.as_ref().map(|(_, r)| r.passed()),
                        landed,
                        landed_again,
                        takeoff: o.planned.problem.task.takeoff.name().to_string(),
                        energy_j: o.feasible().then_some(o.planned.result.best_eval.energy_j),
                        plan_wall_time_s: wall,
                        verdict: o.proof.clone(),
                        refinement: o.refinement.clone(),
                    };
                    if !json {
                        eprintln!(
                            "{} {name} seed {seed}: {}{}",
                            robot.name,
                            match (row.feasible, row.landed) {
                                (false, _) => "no feasible plan".to_string(),
                                (true, true) => match row.landed_again {
                                    Some(true) => "landed, and again from its landing".to_string(),
                                    Some(false) => "landed, NOT again from its landing".to_string(),
                                    None => "landed".to_string(),
                                },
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
                    Ok(false)
                },
            )
            .with_context(|| format!("{}: {motion}", robot.name))?;
            let verdicts = || these.iter().filter_map(|r| r.verdict.as_ref());
            counts.push(Count {
                robot: robot.name.clone(),
                task: name.clone(),
                motion,
                seeds: these.len(),
                feasible: these.iter().filter(|r| r.feasible).count(),
                landed: these.iter().filter(|r| r.landed).count(),
                landed_again: flat.then(|| {
                    these
                        .iter()
                        .filter(|r| r.landed_again == Some(true))
                        .count()
                }),
                median_touchdown_error_m: median(
                    verdicts().filter_map(|v| v.touchdown_error_m).collect(),
                ),
                median_rotation_error_rad: median(
                    verdicts().filter_map(|v| v.rotation_error_rad).collect(),
                ),
                median_plan_wall_time_s: median(these.iter().map(|r| r.plan_wall_time_s).collect()),
                refused: None,
            });
            rows.extend(these);
        }
    }
    let feasible: usize = counts.iter().map(|c| c.feasible).sum();
    let landed: usize = counts.iter().map(|c| c.landed).sum();
    let landed_again: usize = counts.iter().filter_map(|c| c.landed_again).sum();
    let flat_landed: usize = counts
        .iter()
        .filter(|c| c.landed_again.is_some())
        .map(|c| c.landed)
        .sum();
    let mut out = std::io::stdout().lock();
    if json {
        let obj = serde_json::json!({
            "limits": cheetah_jump::judge::LIMITS,
            "runs": rows.len(), "feasible": feasible, "landed": landed,
            "landed_again": landed_again, "flat_landed": flat_landed,
            "counts": counts, "rows": rows,
        });
        writeln!(out, "{obj}")?;
    } else {
        let f = |v: Option<f64>, p: usize| v.map_or("-".to_string(), |v| format!("{v:.p$}"));
        writeln!(
            out,
            "{:<20} {:<18} {:>8} {:>7} {:>7} {:>14} {:>16} {:>12}",
            "robot",
            "task",
            "feasible",
            "landed",
            "again",
            "median err m",
            "median rot rad",
            "median plan s"
        )?;
        for c in &counts {
            writeln!(
                out,
                "{:<20} {:<18} {:>5}/{:<2} {:>4}/{:<2} {:>7} {:>14} {:>16} {:>12}",
                c.robot,
                c.task,
                c.feasible,
                c.seeds,
                c.landed,
                c.feasible,
                c.landed_again
                    .map_or("-".to_string(), |n| format!("{n}/{}", c.landed)),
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
        writeln!(
            out,
            "{landed_again} of the {flat_landed} landed on flat ground landed again, played a second time from their landing (again)"
        )?;
    }
    Ok(crate::exit::Exit::Success)
}
