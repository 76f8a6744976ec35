//! `jump-library build`: the pre-motion library of a spec, every entry proved. Each task (or, with
//! `--shard K/N`, each task of a deterministic slice) goes through the one planning path
//! (`pipeline::plan_task`: DE, the independent checker, the closed loop with the judge of
//! `verify`, refinement against the simulator), seed after seed until a plan lands inside the
//! judge's wire margin (`judge::WIRE_MARGIN`: then it lands over the network too); if none does,
//! the landed plan with the smallest errors is the entry. A landed plan's trajectory is written,
//! read back and, unless the file holds exactly the proved plan, proved again as read; a task whose plans never land is listed in `not_landed` with the reason, one
//! without a feasible plan in `failed` with the level that stopped it.
//!
//! Resumable and killable: every finished task leaves a record `<out>/tasks/<name>.json`, written
//! atomically after its trajectory, and a build run again skips every task whose record is there
//! for the same robot, task, seeds, generation limit and builder version (with its trajectory file
//! of the recorded checksum). A task is planned on a one-thread rayon pool, so its result does not
//! depend on the thread count or on what runs beside it; a task killed half way is planned again
//! from the start, to the same result. The index is written (atomically) when the build ends.
use crate::pipeline::{self, Proof};
use anyhow::Context;
use cheetah_jump::controller::ControllerConfig;
use cheetah_jump::library::index::{
    file_checksum, CHECKER_LEVEL, INDEX_FILE, INDEX_FORMAT, INDEX_VERSION, TRAJECTORY_DIR,
};
use cheetah_jump::library::spec::fnv1a64;
use cheetah_jump::library::{Entry, Failure, Index, LibraryTask, LoadedSpec, NotLanded, Shard};
use cheetah_jump::planner::constraints::planner_de_settings;
use cheetah_jump::planner::model::{Level, N_LEVELS};
use cheetah_jump::planner::task::Task;
use cheetah_jump::trajectory::Trajectory;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Directory of the per-task records inside a library directory.
pub const TASK_DIR: &str = "tasks";
/// The builder's version, recorded in every index and task record.
pub const BUILDER_VERSION: &str = env!("CARGO_PKG_VERSION");

/// What happened to one task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    Landed(Entry),
    NotLanded(NotLanded),
    Failed(Failure),
}

impl Outcome {
    pub fn name(&self) -> &str {
        match self {
            Outcome::Landed(e) => &e.name,
            Outcome::NotLanded(n) => &n.name,
            Outcome::Failed(f) => &f.name,
        }
    }
}

/// The record of one finished task (`<out>/tasks/<name>.json`): what it was planned from and what
/// came of it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskRecord {
    pub builder_version: String,
    pub robot_hash: String,
    pub seeds: Vec<u64>,
    pub max_generations: Option<usize>,
    pub task: Task,
    pub outcome: Outcome,
}

/// Progress reports (from the building threads, in completion order).
pub enum Progress<'a> {
    /// Before planning: tasks of this build (the shard's), records reused, tasks to plan.
    Start {
        total: usize,
        reused: usize,
        to_plan: usize,
    },
    /// One task finished (`done` of `to_plan`).
    Done {
        done: usize,
        to_plan: usize,
        outcome: &'a Outcome,
    },
}

/// Summary of a build.
pub struct BuildReport {
    pub index: Index,
    pub index_path: PathBuf,
    /// Tasks of this build (the shard's with `--shard`).
    pub tasks: usize,
    /// Tasks whose record of an earlier run was reused.
    pub reused: usize,
    /// Tasks planned in this run.
    pub planned: usize,
    pub wall_time_s: f64,
}

/// Relative file of a task's trajectory.
pub fn trajectory_file(name: &str) -> String {
    format!("{TRAJECTORY_DIR}/{name}.traj.json")
}

/// Relative file of a task's record.
pub fn record_file(name: &str) -> String {
    format!("{TASK_DIR}/{name}.json")
}

/// The seeds a task of `spec` is tried with.
fn seeds_of(spec: &LoadedSpec) -> Vec<u64> {
    (0..spec.spec.seeds_per_task)
        .map(|k| spec.spec.base_seed.wrapping_add(u64::from(k)))
        .collect()
}

/// The tasks of shard `shard` = (k, n), 1-based: with the tasks ordered by the FNV-1a hash of
/// their names, the positions `k - 1`, `k - 1 + n`, ... A shard is thus a pseudo-random sample of
/// the whole spec (a plain round robin over the expansion gives every shard the same value of a
/// list whose length divides `n`: one landing height of a family, say), the shards' sizes differ
/// by at most one, and a task's shard depends only on its name and `n`. The shard's tasks stay in
/// spec order.
pub fn shard_tasks(tasks: Vec<LibraryTask>, shard: Option<(usize, usize)>) -> Vec<LibraryTask> {
    let Some((k, n)) = shard else {
        return tasks;
    };
    let mut order: Vec<(u64, usize)> = tasks
        .iter()
        .enumerate()
        .map(|(i, t)| (fnv1a64(t.name.as_bytes()), i))
        .collect();
    // Names are unique (the spec refuses two alike), so the order is total.
    order.sort_unstable();
    let mut mine: Vec<usize> = order
        .iter()
        .enumerate()
        .filter(|(pos, _)| pos % n == k - 1)
        .map(|(_, &(_, i))| i)
        .collect();
    mine.sort_unstable();
    let mut keep = vec![false; tasks.len()];
    for i in mine {
        keep[i] = true;
    }
    tasks
        .into_iter()
        .zip(keep)
        .filter_map(|(t, k)| k.then_some(t))
        .collect()
}

/// An index entry from a trajectory file as read, its checksum, the run that found it and its
/// closed-loop proof.
fn entry_from_trajectory(
    name: &str,
    traj: &Trajectory,
    checksum: String,
    seed: u64,
    evaluations: u64,
    plan_time_s: f64,
    verdict: &cheetah_jump::judge::Verdict,
) -> Entry {
    Entry {
        seed: Some(seed),
        evaluations: Some(evaluations),
        plan_time_s: Some(plan_time_s),
        checksum: Some(checksum),
        touchdown_error_m: verdict.touchdown_error_m,
        rotation_error_rad: verdict.rotation_error_rad,
        ..Entry::of_trajectory(name, trajectory_file(name), traj)
    }
}

/// The reason a verdict gives for not landing.
fn reason(v: &cheetah_jump::judge::Verdict) -> String {
    if v.problems.is_empty() {
        "not within half the judge's limits".into()
    } else {
        v.problems.join("; ")
    }
}

/// Builds one task: seeds `base_seed..base_seed + seeds_per_task` through `pipeline::plan_task`
/// with refinement, until a plan lands as written; writes its trajectory.
pub fn build_task(
    spec: &LoadedSpec,
    task: &LibraryTask,
    out_dir: &Path,
    config: &ControllerConfig,
) -> anyhow::Result<Outcome> {
    let seeds = seeds_of(spec);
    let robot = &spec.robot;
    let world = match cheetah_sim::World::for_task(&task.resolved) {
        Ok(w) => w,
        Err(e) => {
            return Ok(Outcome::NotLanded(NotLanded {
                name: task.name.clone(),
                task: task.task.clone(),
                seeds,
                seed: None,
                energy_j: None,
                touchdown_error_m: None,
                rotation_error_rad: None,
                reason: format!("no simulator world for the task, nothing proved: {e}"),
            }))
        }
    };
    let proof = Proof::new(&world, config, true);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .context("a one-thread pool for the task")?;
    // The best failure so far: (level, violation, worst excess, the checks the checker refused).
    let mut best_failure: Option<(usize, f64, f64, String)> = None;
    let mut note = |level: usize, violation: f64, worst: f64, checks: String| {
        let deeper = best_failure
            .as_ref()
            .is_none_or(|(l, v, _, _)| level > *l || (level == *l && violation < *v));
        if deeper {
            best_failure = Some((level, violation, worst, checks));
        }
    };
    // The proved plan that came closest to landing: (miss, its record).
    let mut best_miss: Option<((bool, f64), NotLanded)> = None;
    // The landed entry so far, and how far inside the limits it landed (`worst_fraction`).
    let mut landed: Option<(Entry, f64)> = None;
    // A run is accepted when its plan lands as written (and read back) inside the judge's wire
    // margin, so that it lands over the network too; a plan that lands outside the margin is kept
    // while the next seeds are tried for a better one, and becomes the entry if none is. Every
    // other run is noted.
    let mut accept = |run: &pipeline::SeedRun| -> anyhow::Result<bool> {
        let (seed, outcome) = (run.seed, &run.outcome);
        if !outcome.feasible() {
            let (eval, worst) = outcome.detail();
            let i = eval.first_violated().unwrap_or(0).min(N_LEVELS - 1);
            note(i, eval.violation[i], worst[i], String::new());
            return Ok(false);
        }
        let Some((traj, report)) = &outcome.checked else {
            return Ok(false);
        };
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
            return Ok(false);
        }
        let Some(verdict) = &outcome.proof else {
            return Ok(false);
        };
        let mut not_landed = |v: &cheetah_jump::judge::Verdict, why: String| {
            let m = pipeline::miss(v);
            if best_miss.as_ref().is_none_or(|(b, _)| m < *b) {
                best_miss = Some((
                    m,
                    NotLanded {
                        name: task.name.clone(),
                        task: task.task.clone(),
                        seeds: seeds.clone(),
                        seed: Some(seed),
                        energy_j: Some(traj.energy_j),
                        touchdown_error_m: v.touchdown_error_m,
                        rotation_error_rad: v.rotation_error_rad,
                        reason: why,
                    },
                ));
            }
        };
        if !verdict.landed {
            not_landed(verdict, reason(verdict));
            return Ok(false);
        }
        if landed
            .as_ref()
            .is_some_and(|(_, f)| *f <= verdict.worst_fraction())
        {
            return Ok(false);
        }
        // Written beside the entry's file first, so that a landed entry from an earlier seed
        // stays until this one is proved as read.
        let path = out_dir.join(trajectory_file(&task.name));
        let candidate = path.with_extension("candidate.json");
        traj.save(&candidate)?;
        // The entry is the file as read back: the proof must hold for what `verify --library` and
        // the node will play. The same plan needs no second run; any other is proved as read.
        let read = Trajectory::load(&candidate)?;
        let verdict = if &read == traj {
            verdict.clone()
        } else {
            proof.run(&read, robot, false)?.verdict
        };
        if !verdict.landed {
            std::fs::remove_file(&candidate).with_context(|| format!("{}", candidate.display()))?;
            not_landed(
                &verdict,
                format!(
                    "the trajectory as written does not land: {}",
                    reason(&verdict)
                ),
            );
            return Ok(false);
        }
        std::fs::rename(&candidate, &path)
            .with_context(|| format!("{} to {}", candidate.display(), path.display()))?;
        let evaluations: u64 = outcome.planned.attempts.iter().map(|a| a.evaluations).sum();
        let inside = verdict.worst_fraction();
        landed = Some((
            entry_from_trajectory(
                &task.name,
                &read,
                file_checksum(&path)?,
                seed,
                evaluations,
                run.wall_time_s,
                &verdict,
            ),
            inside,
        ));
        Ok(verdict.settled())
    };
    let mut settings = planner_de_settings(spec.spec.base_seed);
    if let Some(g) = spec.spec.max_generations {
        settings.max_generations = g;
    }
    pool.install(|| {
        pipeline::plan_task(
            robot,
            &task.task,
            &settings,
            seeds.iter().copied(),
            Some(&proof),
            &mut accept,
        )
    })
    .with_context(|| format!("task `{}`", task.name))?;
    if let Some((entry, _)) = landed {
        return Ok(Outcome::Landed(entry));
    }
    if let Some((_, n)) = best_miss {
        return Ok(Outcome::NotLanded(n));
    }
    let (level, violation, worst_excess, checks) =
        best_failure.unwrap_or((0, f64::INFINITY, f64::INFINITY, String::new()));
    let (level_name, unit) = if level < N_LEVELS {
        let l = Level::ALL[level];
        (l.name().to_string(), l.unit().to_string())
    } else {
        (format!("checker: {checks}"), "checks".to_string())
    };
    Ok(Outcome::Failed(Failure {
        name: task.name.clone(),
        task: task.task.clone(),
        seeds,
        takeoffs: task.task.takeoffs().to_vec(),
        level,
        level_name,
        unit,
        violation,
        worst_excess,
    }))
}

/// `header` (format, spec, robot, builder, shard, pending) with the lists of `outcomes`: entries
/// by energy then name, the two failure lists by name (an order that does not depend on the thread
/// count or on how the tasks were sharded).
pub fn with_outcomes(mut header: Index, outcomes: impl IntoIterator<Item = Outcome>) -> Index {
    let (mut entries, mut failed, mut not_landed) = (Vec::new(), Vec::new(), Vec::new());
    for o in outcomes {
        match o {
            Outcome::Landed(e) => entries.push(e),
            Outcome::NotLanded(n) => not_landed.push(n),
            Outcome::Failed(f) => failed.push(f),
        }
    }
    entries.sort_by(|a: &Entry, b: &Entry| {
        a.energy_j
            .total_cmp(&b.energy_j)
            .then_with(|| a.name.cmp(&b.name))
    });
    failed.sort_by(|a: &Failure, b: &Failure| a.name.cmp(&b.name));
    not_landed.sort_by(|a: &NotLanded, b: &NotLanded| a.name.cmp(&b.name));
    header.entries = entries;
    header.failed = failed;
    header.not_landed = not_landed;
    header
}

/// The record of `task` left by an earlier run, if it stands for this build: same builder version,
/// robot, seeds, generation limit and task, and for a landed task its trajectory file with the
/// recorded checksum. Anything else (missing, unreadable, foreign) means the task is planned.
fn reusable_record(spec: &LoadedSpec, task: &LibraryTask, out_dir: &Path) -> Option<Outcome> {
    let bytes = std::fs::read(out_dir.join(record_file(&task.name))).ok()?;
    let r: TaskRecord = serde_json::from_slice(&bytes).ok()?;
    let stands = r.builder_version == BUILDER_VERSION
        && r.robot_hash == spec.robot_hash
        && r.seeds == seeds_of(spec)
        && r.max_generations == spec.spec.max_generations
        && r.task == task.task
        && r.outcome.name() == task.name;
    if !stands {
        return None;
    }
    if let Outcome::Landed(e) = &r.outcome {
        let sum = file_checksum(&out_dir.join(&e.file)).ok()?;
        if e.checksum.as_deref() != Some(sum.as_str()) {
            return None;
        }
    }
    Some(r.outcome)
}

/// Builds (or resumes) the library of `spec`, or of one shard (k, n) of it, in `out_dir` with
/// `threads` worker threads (None: one per core), each planning one task at a time. `progress`
/// is called from the worker threads.
pub fn build(
    spec: &LoadedSpec,
    out_dir: &Path,
    shard: Option<(usize, usize)>,
    threads: Option<usize>,
    config: &ControllerConfig,
    progress: &(dyn Fn(&Progress<'_>) + Sync),
) -> anyhow::Result<BuildReport> {
    let start = Instant::now();
    let tasks = shard_tasks(spec.expand()?, shard);
    for d in [TRAJECTORY_DIR, TASK_DIR] {
        let d = out_dir.join(d);
        std::fs::create_dir_all(&d).with_context(|| format!("{}", d.display()))?;
    }
    let index_path = out_dir.join(INDEX_FILE);
    let mut done: Vec<Option<Outcome>> = tasks
        .iter()
        .map(|t| reusable_record(spec, t, out_dir))
        .collect();
    let to_plan: Vec<usize> = (0..tasks.len()).filter(|&i| done[i].is_none()).collect();
    let reused = tasks.len() - to_plan.len();
    progress(&Progress::Start {
        total: tasks.len(),
        reused,
        to_plan: to_plan.len(),
    });
    let shard_info = shard.map(|(k, n)| Shard {
        k,
        n,
        tasks: tasks.len(),
    });
    struct Shared {
        results: Vec<(usize, Outcome)>,
        error: Option<anyhow::Error>,
    }
    let shared = Mutex::new(Shared {
        results: Vec::new(),
        error: None,
    });
    let n_plan = to_plan.len();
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
        let task = &tasks[ti];
        // The record is written after the trajectory, so a record always has its file.
        let result = build_task(spec, task, out_dir, config).and_then(|outcome| {
            let record = TaskRecord {
                builder_version: BUILDER_VERSION.to_string(),
                robot_hash: spec.robot_hash.clone(),
                seeds: seeds_of(spec),
                max_generations: spec.spec.max_generations,
                task: task.task.clone(),
                outcome,
            };
            let path = out_dir.join(record_file(&task.name));
            cheetah_jump::yaml::write_atomic(&path, &serde_json::to_vec(&record)?)
                .with_context(|| format!("{}", path.display()))?;
            Ok(record.outcome)
        });
        let Ok(mut s) = shared.lock() else { return };
        match result {
            Err(e) => {
                s.error.get_or_insert(e);
            }
            Ok(outcome) => {
                progress(&Progress::Done {
                    done: s.results.len() + 1,
                    to_plan: n_plan,
                    outcome: &outcome,
                });
                s.results.push((ti, outcome));
            }
        }
    };
    std::thread::scope(|scope| {
        for _ in 0..n_threads {
            scope.spawn(worker);
        }
    });
    let s = shared
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a build thread panicked"))?;
    let planned = s.results.len();
    for (ti, o) in s.results {
        done[ti] = Some(o);
    }
    let pending = done.iter().filter(|d| d.is_none()).count();
    let header = Index {
        format: INDEX_FORMAT.to_string(),
        version: INDEX_VERSION,
        robot: spec.robot.name.clone(),
        spec_hash: spec.hash.clone(),
        spec: spec.spec.clone(),
        robot_hash: spec.robot_hash.clone(),
        builder_version: BUILDER_VERSION.to_string(),
        shard: shard_info,
        pending,
        entries: Vec::new(),
        failed: Vec::new(),
        not_landed: Vec::new(),
    };
    let index = with_outcomes(header, done.into_iter().flatten());
    // Written on an error too (with `pending` > 0), so that what was finished can be looked at;
    // the next run resumes from the task records either way.
    cheetah_jump::yaml::save(&index, &index_path)?;
    if let Some(e) = s.error {
        return Err(e);
    }
    Ok(BuildReport {
        index,
        index_path,
        tasks: tasks.len(),
        reused,
        planned,
        wall_time_s: start.elapsed().as_secs_f64(),
    })
}
