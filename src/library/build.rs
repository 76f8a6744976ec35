//! Building a library: plan every task of a spec (worker threads over tasks, each DE run on a
//! one-thread rayon pool so that a task's result does not depend on how many tasks run beside it), write each
//! feasible trajectory under `<out>/trajectories/` and the index `<out>/index.yaml`. Resumable: a
//! task whose trajectory file exists, loads and matches the task is not planned again, and a failure
//! recorded by the previous index for the same robot, task, seeds and generation limit is not
//! retried.
use super::index::{
    close, file_checksum, same_obstacles, Entry, Failure, Index, INDEX_FILE, INDEX_FORMAT,
    INDEX_VERSION, TRAJECTORY_DIR,
};
use super::spec::{LibraryTask, LoadedSpec};
use super::LibraryError;
use crate::planner::checker;
use crate::planner::constraints::{planner_de_settings, JumpScratch};
use crate::planner::de::{optimize, Evaluation};
use crate::planner::model::{JumpProblem, LEVELS, N_LEVELS};
use crate::planner::plan::{takeoffs_to_try, with_takeoff};
use crate::planner::task::{ResolvedTask, Task};
use crate::trajectory::Trajectory;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Level number reported when the planner's design was feasible but the independent checker
/// disagreed.
pub const CHECKER_LEVEL: usize = N_LEVELS;

/// What happened to one task.
#[derive(Clone, Debug)]
pub enum Outcome {
    Feasible(Entry),
    Failed(Failure),
}

/// Progress reports, in completion order (from the building threads).
#[derive(Debug)]
pub enum Progress<'a> {
    /// Before planning: tasks in the spec, trajectories and failures reused.
    Start {
        total: usize,
        reused: usize,
        reused_failures: usize,
        to_plan: usize,
    },
    /// One task planned (`done` of `to_plan`).
    Planned {
        done: usize,
        to_plan: usize,
        outcome: &'a Outcome,
    },
}

/// Summary of a build.
#[derive(Clone, Debug)]
pub struct BuildReport {
    pub index: Index,
    pub index_path: PathBuf,
    pub tasks: usize,
    /// Trajectories reused from an earlier build.
    pub reused: usize,
    /// Failures reused from an earlier index of the same spec.
    pub reused_failures: usize,
    /// Tasks planned in this run.
    pub planned: usize,
    pub wall_time_s: f64,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> LibraryError + '_ {
    move |source| LibraryError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Relative file of a task's trajectory.
pub fn trajectory_file(name: &str) -> String {
    format!("{TRAJECTORY_DIR}/{name}.traj.json")
}

/// The trajectory's task is the library task (to 1e-9; the crouch height only if the task fixed
/// it, since a trajectory records the one the planner chose).
fn same_task(traj: &ResolvedTask, want: &ResolvedTask, request: &Task) -> bool {
    traj.motion == want.motion
        && takeoffs_to_try(request).contains(&traj.takeoff)
        && close(traj.dx_m, want.dx_m)
        && close(traj.dy_m, want.dy_m)
        && close(traj.dz_m, want.dz_m)
        && close(traj.rotation_deg, want.rotation_deg)
        && close(traj.platform_edge_m, want.platform_edge_m)
        && match (want.start_height_m, traj.start_height_m) {
            (None, _) => true,
            (Some(a), Some(b)) => close(a, b),
            (Some(_), None) => false,
        }
        && same_obstacles(&traj.ground_obstacles, &want.ground_obstacles)
        && same_obstacles(&traj.aerial_obstacles, &want.aerial_obstacles)
}

fn close_opt(a: Option<f64>, b: Option<f64>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(a), Some(b)) => close(a, b),
        _ => false,
    }
}

/// Two task requests are the same (to 1e-9).
fn same_request(a: &Task, b: &Task) -> bool {
    a.motion == b.motion
        && close_opt(a.dx_m, b.dx_m)
        && close_opt(a.dy_m, b.dy_m)
        && close_opt(a.dz_m, b.dz_m)
        && close_opt(a.rotation_deg, b.rotation_deg)
        && close_opt(a.platform_edge_m, b.platform_edge_m)
        && close_opt(a.start_height_m, b.start_height_m)
        && a.takeoff == b.takeoff
        && same_obstacles(&a.ground_obstacles, &b.ground_obstacles)
        && same_obstacles(&a.aerial_obstacles, &b.aerial_obstacles)
}

/// The seeds a task of `spec` is tried with.
fn seeds_of(spec: &LoadedSpec) -> Vec<u64> {
    (0..spec.spec.seeds_per_task)
        .map(|k| spec.spec.base_seed.wrapping_add(u64::from(k)))
        .collect()
}

/// An index entry from a trajectory and its file's checksum.
pub fn entry_from_trajectory(
    name: &str,
    traj: &Trajectory,
    checksum: String,
    seed: Option<u64>,
    evaluations: Option<u64>,
    plan_time_s: Option<f64>,
) -> Entry {
    let t = &traj.task;
    let start_height_m = t
        .start_height_m
        .or_else(|| traj.frames.first().map(|f| f.com_pos_world_m[2]))
        .unwrap_or(f64::NAN);
    Entry {
        name: name.to_string(),
        file: trajectory_file(name),
        motion: t.motion,
        dx_m: t.dx_m,
        dy_m: t.dy_m,
        dz_m: t.dz_m,
        rotation_deg: t.rotation_deg,
        platform_edge_m: t.platform_edge_m,
        start_height_m,
        takeoff: t.takeoff,
        ground_obstacles: t.ground_obstacles.clone(),
        aerial_obstacles: t.aerial_obstacles.clone(),
        energy_j: traj.energy_j,
        seed,
        evaluations,
        plan_time_s,
        design: traj.design.clone(),
        design_names: traj.design_names.clone(),
        checksum: Some(checksum),
    }
}

/// Plans one task: seeds `base_seed..base_seed + seeds_per_task` until the planner finds a
/// feasible design that the independent checker confirms; writes its trajectory.
pub fn plan_task(
    spec: &LoadedSpec,
    task: &LibraryTask,
    out_dir: &Path,
) -> Result<Outcome, LibraryError> {
    let problems = takeoffs_to_try(&task.task)
        .iter()
        .map(|&takeoff| {
            JumpProblem::new(&spec.robot, &with_takeoff(&task.task, takeoff)).map_err(|e| {
                LibraryError::Spec {
                    path: spec.path.clone(),
                    field: format!("families[{}]", task.family),
                    reason: format!("task `{}`: {e}", task.name),
                }
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| LibraryError::ThreadPool(e.to_string()))?;
    let mut scratch = JumpScratch::default();
    let seeds = seeds_of(spec);
    // Best failure so far: (level, violation, worst excess, the checks the checker refused).
    let mut best: Option<(usize, f64, f64, String)> = None;
    let mut note = |level: usize, violation: f64, worst: f64, checks: String| {
        let deeper = match &best {
            None => true,
            Some((l, v, _, _)) => level > *l || (level == *l && violation < *v),
        };
        if deeper {
            best = Some((level, violation, worst, checks));
        }
    };
    // The paper's takeoff on every seed before the all-feet one (the order of `plan::plan`).
    for (problem, &seed) in problems
        .iter()
        .flat_map(|p| seeds.iter().map(move |s| (p, s)))
    {
        let mut settings = planner_de_settings(seed);
        if let Some(g) = spec.spec.max_generations {
            settings.max_generations = g;
        }
        let result = pool.install(|| optimize(problem, &settings));
        let mut eval = Evaluation::default();
        let mut worst = [0.0; N_LEVELS];
        problem.evaluate_detailed(&result.best_x, &mut scratch, false, &mut eval, &mut worst);
        if !eval.is_feasible() {
            let i = (0..N_LEVELS)
                .find(|&i| eval.violation[i] > 0.0 || i >= eval.evaluated_levels)
                .unwrap_or(0);
            note(i, eval.violation[i], worst[i], String::new());
            continue;
        }
        let Some(traj) = problem.trajectory(&result.best_x, eval.energy_j) else {
            note(
                CHECKER_LEVEL,
                f64::INFINITY,
                f64::INFINITY,
                "no trajectory".into(),
            );
            continue;
        };
        let report = checker::check(&traj, &spec.robot);
        if !report.passed() {
            let fails = report.failures();
            let excess = fails
                .iter()
                .map(|c| c.worst - c.allowed)
                .fold(0.0, f64::max);
            let names: Vec<String> = fails
                .iter()
                .map(|c| format!("{} ({} {} > {})", c.name, c.worst, c.unit, c.allowed))
                .collect();
            note(CHECKER_LEVEL, fails.len() as f64, excess, names.join(", "));
            continue;
        }
        let path = out_dir.join(trajectory_file(&task.name));
        traj.save(&path)?;
        // The entry is made from the file as read back: serde_json's default float parser may
        // differ from the written value in the last bit, and an entry must not depend on whether
        // its trajectory was planned now or reused from disk. Reading it also proves it loads.
        let traj = Trajectory::load(&path)?;
        return Ok(Outcome::Feasible(entry_from_trajectory(
            &task.name,
            &traj,
            file_checksum(&path)?,
            Some(seed),
            Some(result.evaluations),
            Some(result.wall_time.as_secs_f64()),
        )));
    }
    let (level, violation, worst_excess, checks) =
        best.unwrap_or((0, f64::INFINITY, f64::INFINITY, String::new()));
    let (level_name, unit) = if level < N_LEVELS {
        (LEVELS[level].0.to_string(), LEVELS[level].1.to_string())
    } else {
        (format!("checker: {checks}"), "checks".to_string())
    };
    Ok(Outcome::Failed(Failure {
        name: task.name.clone(),
        task: task.task.clone(),
        seeds,
        takeoffs: takeoffs_to_try(&task.task).to_vec(),
        level,
        level_name,
        unit,
        violation,
        worst_excess,
    }))
}

fn make_index(
    spec: &LoadedSpec,
    mut entries: Vec<Entry>,
    failed: Vec<Failure>,
    pending: usize,
) -> Index {
    // Stable and thread-count independent: energy, then name.
    entries.sort_by(|a, b| {
        a.energy_j
            .total_cmp(&b.energy_j)
            .then_with(|| a.name.cmp(&b.name))
    });
    Index {
        format: INDEX_FORMAT.to_string(),
        version: INDEX_VERSION,
        robot: spec.robot.name.clone(),
        spec_hash: spec.hash.clone(),
        spec: spec.spec.clone(),
        pending,
        entries,
        failed,
    }
}

/// Builds (or resumes) the library of `spec` in `out_dir` with `threads` worker threads (None:
/// one per core), each planning one task at a time. `progress` is called from the worker threads.
pub fn build(
    spec: &LoadedSpec,
    out_dir: &Path,
    threads: Option<usize>,
    progress: &(dyn Fn(&Progress<'_>) + Sync),
) -> Result<BuildReport, LibraryError> {
    let start = Instant::now();
    let tasks = spec.expand()?;
    let traj_dir = out_dir.join(TRAJECTORY_DIR);
    std::fs::create_dir_all(&traj_dir).map_err(io(&traj_dir))?;
    let index_path = out_dir.join(INDEX_FILE);
    // An earlier index gives the seeds and run figures of reused trajectories, and its failures
    // when it was built from this very spec. A broken or foreign one is ignored (rebuilt).
    let old: Option<Index> = if index_path.is_file() {
        crate::yaml::load::<Index>(&index_path)
            .ok()
            .filter(|i| i.validate(&index_path).is_ok())
    } else {
        None
    };
    let old_entries: HashMap<&str, &Entry> = old
        .iter()
        .flat_map(|i| i.entries.iter().map(|e| (e.name.as_str(), e)))
        .collect();
    // A failure stands for (robot, task, seeds, generation limit): anything else in the spec may
    // change (families added or removed) without retrying it.
    let seeds = seeds_of(spec);
    let old_failures: HashMap<&str, &Failure> = old
        .iter()
        .filter(|i| {
            i.robot == spec.robot.name && i.spec.max_generations == spec.spec.max_generations
        })
        .flat_map(|i| i.failed.iter().map(|f| (f.name.as_str(), f)))
        .filter(|(_, f)| f.seeds == seeds && f.takeoffs == takeoffs_to_try(&f.task))
        .collect();
    let mut entries = Vec::new();
    let mut failed: Vec<(usize, Failure)> = Vec::new();
    let mut to_plan = Vec::new();
    let mut reused_failures = 0;
    for (ti, t) in tasks.iter().enumerate() {
        let path = out_dir.join(trajectory_file(&t.name));
        if path.is_file() {
            if let Ok(traj) = Trajectory::load(&path) {
                // Kept only if today's checker still confirms it: a file planned before a
                // constraint was added (the drive's torque-speed line) is planned again.
                if traj.robot == spec.robot.name
                    && same_task(&traj.task, &t.resolved, &t.task)
                    && checker::check(&traj, &spec.robot).passed()
                {
                    let prev = old_entries
                        .get(t.name.as_str())
                        .filter(|e| close(e.energy_j, traj.energy_j));
                    entries.push(entry_from_trajectory(
                        &t.name,
                        &traj,
                        file_checksum(&path)?,
                        prev.and_then(|e| e.seed),
                        prev.and_then(|e| e.evaluations),
                        prev.and_then(|e| e.plan_time_s),
                    ));
                    continue;
                }
            }
        }
        if let Some(f) = old_failures
            .get(t.name.as_str())
            .filter(|f| same_request(&f.task, &t.task))
        {
            failed.push((ti, (*f).clone()));
            reused_failures += 1;
            continue;
        }
        to_plan.push(ti);
    }
    let reused = entries.len();
    progress(&Progress::Start {
        total: tasks.len(),
        reused,
        reused_failures,
        to_plan: to_plan.len(),
    });
    struct Shared {
        entries: Vec<Entry>,
        failed: Vec<(usize, Failure)>,
        done: usize,
        error: Option<LibraryError>,
    }
    let shared = Mutex::new(Shared {
        entries,
        failed,
        done: 0,
        error: None,
    });
    let n_plan = to_plan.len();
    let checkpoint = |s: &Shared| -> Result<(), LibraryError> {
        let mut f = s.failed.clone();
        f.sort_by_key(|(i, _)| *i);
        let index = make_index(
            spec,
            s.entries.clone(),
            f.into_iter().map(|(_, f)| f).collect(),
            n_plan - s.done,
        );
        Ok(crate::yaml::save(&index, &index_path)?)
    };
    // Plain threads pulling task numbers, not a rayon pool over tasks: a rayon worker blocked in
    // `install` on the task's one-thread pool would steal further tasks meanwhile, and every
    // task would run at once on its own thread.
    let n_threads = threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, n_plan.max(1));
    let next = AtomicUsize::new(0);
    let worker = || loop {
        let k = next.fetch_add(1, Ordering::Relaxed);
        let Some(&ti) = to_plan.get(k) else { return };
        if shared.lock().map(|s| s.error.is_some()).unwrap_or(true) {
            return;
        }
        let result = plan_task(spec, &tasks[ti], out_dir);
        let Ok(mut s) = shared.lock() else { return };
        match result {
            Err(e) => {
                s.error.get_or_insert(e);
            }
            Ok(outcome) => {
                s.done += 1;
                progress(&Progress::Planned {
                    done: s.done,
                    to_plan: n_plan,
                    outcome: &outcome,
                });
                match outcome {
                    Outcome::Feasible(e) => s.entries.push(e),
                    Outcome::Failed(f) => s.failed.push((ti, f)),
                }
                // The index is rewritten (atomically) after every planned task, so that a build
                // killed at any point keeps its failures and its trajectories' run figures (seed,
                // evaluations, time); a rewrite takes milliseconds against a task's seconds.
                if s.done < n_plan {
                    if let Err(e) = checkpoint(&s) {
                        s.error.get_or_insert(e);
                    }
                }
            }
        }
    };
    std::thread::scope(|scope| {
        for _ in 0..n_threads {
            scope.spawn(worker);
        }
    });
    let mut s = shared
        .into_inner()
        .map_err(|_| LibraryError::ThreadPool("a build thread panicked".into()))?;
    if let Some(e) = s.error.take() {
        // Keep what was planned; the next run resumes from it.
        checkpoint(&s)?;
        return Err(e);
    }
    let planned = s.done;
    s.failed.sort_by_key(|(i, _)| *i);
    let index = make_index(
        spec,
        s.entries,
        s.failed.into_iter().map(|(_, f)| f).collect(),
        0,
    );
    crate::yaml::save(&index, &index_path)?;
    Ok(BuildReport {
        index,
        index_path,
        tasks: tasks.len(),
        reused,
        reused_failures,
        planned,
        wall_time_s: start.elapsed().as_secs_f64(),
    })
}
