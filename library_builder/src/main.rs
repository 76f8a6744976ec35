//! `jump-library`: the offline builder CLI. `plan` solves one jump task with differential
//! evolution, writes the trajectory file and the convergence history, and re-checks the result
//! with the independent checker; `build` plans and proves a whole pre-motion library from a spec
//! (or one shard of it), `merge` joins shards, `report` sums a library up with pictures; `select`
//! picks the library entry for a request (docs/library-format.md); `verify` proves a trajectory in
//! the closed loop in process; `survey` counts how often plans land; `judge` judges a recorded run;
//! `plot` draws a trajectory and an LCM log of its run; `export-dat` writes a sagittal plan as
//! upstream's `.dat`; `de-bench` runs the planner's DE on benchmark problems (`scripts/bench`).
mod build;
mod de_bench;
mod exit;
mod judge_log;
mod merge;
mod pipeline;
mod plot;
mod report;
mod survey;
mod task_args;
mod verify;

use anyhow::{bail, Context};
use build::{Outcome, Progress};
use cheetah_jump::cli::FloatRange;
use cheetah_jump::controller::StateId;
use cheetah_jump::library::{Library, LoadedSpec, Query};
use cheetah_jump::planner::constraints::planner_de_settings;
use cheetah_jump::planner::de::{DeSettings, Strategy};
use cheetah_jump::planner::fitness::FitnessKind;
use cheetah_jump::planner::model::{Level, SetupError, N_LEVELS};
use cheetah_jump::planner::task::MotionKind;
use cheetah_jump::robot::RobotDescription;
use clap::{Args, CommandFactory, FromArgMatches, Parser, Subcommand};
use exit::Exit;
use pipeline::PlanError;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;
use task_args::{field_flag, TargetArgs, TaskArgs};

/// The planner's wall-clock budget.
const TIME_BUDGET_S: FloatRange = FloatRange::above(0.0, 86_400.0, "s");
/// The animation's frame rate.
const FPS_HZ: FloatRange = FloatRange::above(0.0, 100.0, "Hz");
/// DE needs four individuals (a target and three distinct donors); beyond 10000 the initial
/// population alone outlasts any time budget.
const POPULATION: std::ops::RangeInclusive<u64> = 4..=10_000;
const GENERATIONS: std::ops::RangeInclusive<u64> = 0..=1_000_000;
const THREADS: std::ops::RangeInclusive<u64> = 1..=1024;
const SEEDS: std::ops::RangeInclusive<u64> = 1..=10_000;

/// A clap parser for an integer flag within `range`: the error names the flag and the range.
fn int_in(range: std::ops::RangeInclusive<u64>) -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::<usize>::new().range(range)
}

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
    /// Build (or resume) a pre-motion library: plan every task of a spec (or of one shard of it),
    /// prove each plan in the closed loop (refined, other seeds, until it lands), write the landed
    /// trajectories and the index sorted by energy with the tasks that failed or did not land.
    Build(BuildArgs),
    /// Join the shards of a library built with `build --shard K/N` into one library directory.
    Merge(MergeArgs),
    /// Sum a built library up: per motion its tasks, feasible, landed, energy range, and pictures
    /// (PNG and SVG) of the targets it reaches and of the energy over its grid.
    Report(ReportArgs),
    /// Write a sagittal trajectory (front or rear jump, front or back flip) as upstream's `.dat`
    /// (22 float32 columns a frame, 1 ms a frame) for Cheetah-Software's FSM_State_BackFlip or
    /// FrontJump.
    ExportDat(ExportDatArgs),
    /// Pick the library entry nearest to a request.
    Select(SelectArgs),
    /// Write the simulator world a jump is for (YAML, as `cheetah-sim --world` reads it): the
    /// task's landing platform and obstacles as boxes and its ground friction, the world `plan`,
    /// `verify` and `survey` prove the plan in.
    World(WorldArgs),
    /// Prove a trajectory in the closed loop, in process: the jump controller and the simulator in
    /// lock-step, exchanging the LCM messages as structs; reports the touchdown against the plan.
    Verify(VerifyArgs),
    /// How often a feasible plan lands: plan the reference task of every motion for every robot
    /// and seed, check it and prove it in the closed loop; print feasible and landed counts per
    /// motion (docs/controller.md, "Which plans land").
    Survey(SurveyArgs),
    /// Judge a recorded run: the LCM log of `cheetah-sim` and `cheetah-jump` (simulator_state,
    /// jump_status) and the node's --json events against the trajectory it played, by the same
    /// judge as `verify`; prints the verdict (exit 0 landed, 5 not).
    Judge(JudgeArgs),
    /// Pictures of a jump: plan against simulation (trunk path in x-z and x-y, attitude, joint
    /// angles, joint torques with their limits, ground force per foot, phases shaded) as PNG and
    /// SVG, and an animation of the robot (side and top views) as GIF plus one still frame.
    Plot(PlotArgs),
    /// The planner's DE engine on standard test problems (Rastrigin, Rosenbrock, Ackley in 12-D;
    /// CEC 2006 g04, g06, g08, g24) over many seeds: success rate, evaluations to the target
    /// error, wall time; the comparison with SciPy that `scripts/bench` runs.
    DeBench(de_bench::DeBenchArgs),
}

#[derive(Args)]
struct JudgeArgs {
    /// The trajectory file the node played.
    #[arg(long, value_name = "FILE")]
    trajectory: PathBuf,
    /// LCM log of the run (lcm-logger), holding simulator_state and jump_status. The jump's start
    /// is dated by its first takeoff or flight status in the log (from its progress), so a log
    /// that lost some statuses is judged as one that kept them all.
    #[arg(long, value_name = "FILE")]
    log: PathBuf,
    /// The node's `cheetah-jump --json` output of the run.
    #[arg(long, value_name = "FILE")]
    events: PathBuf,
    /// Print the verdict as one JSON object.
    #[arg(long)]
    json: bool,
}

fn judge_cmd(a: JudgeArgs) -> anyhow::Result<Exit> {
    let traj = cheetah_jump::trajectory::Trajectory::load(&a.trajectory)
        .with_context(|| format!("--trajectory {}", a.trajectory.display()))?;
    let v = judge_log::judge_log(&traj, &a.log, &a.events)?;
    if a.json {
        writeln!(std::io::stdout().lock(), "{}", serde_json::to_string(&v)?)?;
    } else if v.landed {
        println!(
            "landed: touchdown error {:.3} m, rotation error {:.3} rad",
            v.touchdown_error_m.unwrap_or(f64::NAN),
            v.rotation_error_rad.unwrap_or(f64::NAN)
        );
    } else {
        println!("NOT LANDED: {}", v.problems.join("; "));
    }
    Ok(if v.landed {
        Exit::Success
    } else {
        Exit::NotLanded
    })
}

#[derive(Args)]
struct SurveyArgs {
    /// Robot description, repeatable: a built-in name or a YAML file [default: every built-in
    /// robot].
    #[arg(long = "robot", value_name = "NAME|FILE")]
    robots: Vec<String>,
    /// Motion, repeatable [default: all nine].
    #[arg(long = "motion", value_name = "KIND")]
    motions: Vec<MotionKind>,
    /// Seeds 1..=N of DE per robot and motion, 1 to 10000.
    #[arg(long, value_name = "N", default_value_t = 10, value_parser = int_in(SEEDS))]
    seeds: usize,
    /// Simulator world (YAML, sim/worlds/); its ground friction is the plans' [default: flat
    /// ground, friction 0.5].
    #[arg(long, value_name = "FILE")]
    world: Option<PathBuf>,
    /// Controller configuration (YAML, `cheetah-jump --print-config`) [default: the node's].
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Keep the first proved plan of every seed instead of refining it against the closed loop.
    #[arg(long)]
    no_refine: bool,
    /// Also the paper's obstacle tasks: the 27 cm desk (dx 0.5, edge 0.3 m), the window over the
    /// 30 cm bar (dx 0.9, bars at 0.40-0.42 m, the top one at 0.8 m) and the left flip over the
    /// 27 cm box (dy 0.7, box at 0.3-0.4 m), each in the world its platform and obstacles make.
    #[arg(long)]
    obstacle_tasks: bool,
    /// Print one JSON object (counts and every run) instead of the table; progress stays off.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
#[command(after_help = "Files written in --out DIR (PNG and SVG of each plot):
  com.png/.svg        trunk path, x-z and x-y (1000 x 900 px)
  attitude.png/.svg   roll, pitch, yaw; rotation about the motion's axis (1000 x 800 px)
  joints.png/.svg     joint angles per leg (1400 x 1000 px)
  torques.png/.svg    joint torques per leg with the robot's limits (1400 x 1000 px)
  forces.png/.svg     ground force per foot, vertical and horizontal (1000 x 800 px)
  robot.gif           the robot, side and top views, world boxes (1200 x 480 px, --fps)
  robot-frame.png     the animation's frame at the highest trunk position (1200 x 480 px)
  history.png/.svg    with --history: DE convergence (1000 x 1000 px)
Time axis: the plan's clock, 0 at the start of the push; the log's jump starts at the sample before
the first jump_status TAKEOFF. The simulated trunk path is moved to start where the plan starts.
Units: m, rad, N m, N, s.")]
struct PlotArgs {
    /// Trajectory file (the plan, JSON from `plan --out`).
    #[arg(long, value_name = "FILE")]
    trajectory: Option<PathBuf>,
    /// LCM log of a run (lcm-logger, `scripts/demo`'s run.lcmlog, `verify --log`): needs
    /// simulator_state (ground truth); jump_status places the jump's start.
    #[arg(long, value_name = "FILE")]
    log: Option<PathBuf>,
    /// Convergence history CSV of `plan --history`, plotted as history.png/.svg.
    #[arg(long, value_name = "FILE")]
    history: Option<PathBuf>,
    /// Robot description to draw: a built-in name or a YAML file [default: the trajectory's robot,
    /// or mini-cheetah].
    #[arg(long, value_name = "NAME|FILE")]
    robot: Option<String>,
    /// Simulator world whose boxes the animation draws (YAML, sim/worlds/) [default: flat ground].
    #[arg(long, value_name = "FILE")]
    world: Option<PathBuf>,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Animation frames per second of simulated time (played in real time).
    #[arg(long, value_name = "HZ", default_value_t = plot::DEFAULT_FPS, value_parser = FPS_HZ, allow_negative_numbers = true)]
    fps: f64,
    /// No animation (plots only).
    #[arg(long)]
    no_animation: bool,
    /// Print the list of files written as one JSON object.
    #[arg(long)]
    json: bool,
}

fn survey_cmd(a: SurveyArgs) -> anyhow::Result<Exit> {
    let names: Vec<String> = if a.robots.is_empty() {
        cheetah_jump::robot::BUILTIN_ROBOTS
            .iter()
            .map(|(n, _)| n.to_string())
            .collect()
    } else {
        a.robots.clone()
    };
    let robots = names
        .iter()
        .map(|n| RobotDescription::resolve(n).with_context(|| format!("--robot {n}")))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let motions = if a.motions.is_empty() {
        MotionKind::ALL.to_vec()
    } else {
        a.motions.clone()
    };
    let world = a
        .world
        .as_deref()
        .map(|p| load_world(Some(p), None))
        .transpose()?;
    let config = load_config(a.config.as_deref())?;
    survey::survey(
        &robots,
        &survey::tasks(&motions, a.obstacle_tasks),
        1..=a.seeds as u64,
        world.as_ref(),
        &config,
        !a.no_refine,
        a.json,
    )
}

/// The controller configuration of `--config FILE`, or the node's defaults.
fn load_config(path: Option<&Path>) -> anyhow::Result<cheetah_jump::controller::ControllerConfig> {
    match path {
        // Unknown fields and values out of range are refused naming the file and the field.
        Some(p) => cheetah_jump::controller::ControllerConfig::load(p)
            .with_context(|| format!("--config {}", p.display())),
        None => Ok(cheetah_jump::controller::ControllerConfig::default()),
    }
}

fn plot_cmd(a: PlotArgs) -> anyhow::Result<Exit> {
    let robot_name = match (&a.robot, &a.trajectory) {
        (Some(r), _) => r.clone(),
        (None, Some(t)) => {
            cheetah_jump::trajectory::Trajectory::load(t)
                .with_context(|| format!("--trajectory {}", t.display()))?
                .robot
        }
        (None, None) => "mini-cheetah".to_string(),
    };
    let robot =
        RobotDescription::resolve(&robot_name).with_context(|| format!("--robot {robot_name}"))?;
    // The boxes of --world, else of the trajectory's task.
    let task = match (&a.world, &a.trajectory) {
        (None, Some(t)) => cheetah_jump::trajectory::Trajectory::load(t)
            .ok()
            .map(|t| t.task),
        _ => None,
    };
    let world = load_world(a.world.as_deref(), task.as_ref())?;
    let report = plot::plot(&plot::PlotOptions {
        trajectory: a.trajectory.as_deref(),
        log: a.log.as_deref(),
        history: a.history.as_deref(),
        robot: &robot,
        world: &world,
        out_dir: &a.out,
        fps: a.fps,
        animation: !a.no_animation,
    })?;
    if a.json {
        writeln!(
            std::io::stdout().lock(),
            "{}",
            serde_json::to_string(&report)?
        )?;
    } else {
        for w in &report.warnings {
            eprintln!("warning: {w}");
        }
        for f in &report.files {
            println!(
                "wrote {} ({} x {} px{})",
                f.path,
                f.width_px,
                f.height_px,
                if f.frames > 1 {
                    format!(", {} frames", f.frames)
                } else {
                    String::new()
                }
            );
        }
    }
    Ok(Exit::Success)
}

#[derive(Args)]
struct VerifyArgs {
    /// Trajectory file (JSON, from `plan --out` or a library's trajectories/).
    #[arg(
        long,
        value_name = "FILE",
        required_unless_present = "library",
        conflicts_with = "library"
    )]
    trajectory: Option<PathBuf>,
    /// A built library directory: verify every entry of its index and print one line (or JSON
    /// object) per entry and a count per motion.
    #[arg(long, value_name = "DIR")]
    library: Option<PathBuf>,
    /// Robot description: a built-in name or a YAML file [default: the trajectory's robot].
    #[arg(long, value_name = "NAME|FILE")]
    robot: Option<String>,
    /// Simulator world (YAML, sim/worlds/); needed for a jump onto a platform [default: flat
    /// ground, friction 0.5].
    #[arg(long, value_name = "FILE")]
    world: Option<PathBuf>,
    /// Controller configuration (YAML, `cheetah-jump --print-config`) [default: the node's].
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Play the planned torques without the node's feed-forward compensation.
    #[arg(long)]
    no_ff_compensation: bool,
    /// Write the run as CSV, one row per control tick from the jump's start: time (s), the
    /// controller's state, the plan's CoM position and rotation about the motion's axis, the
    /// simulated trunk position, velocity and rotation (m, m/s, rad), the summed foot load (N),
    /// the angular momentum about the motion's axis and the whole-body CoM of the plan (its
    /// trunk twist and joint motion) and of the simulated robot (N m s), and the plan's CoM
    /// velocity and the simulated whole-body CoM and its velocity, moved as the trunk columns
    /// are to start at the plan's first CoM (m, m/s), and the jump's number (with --jumps, each
    /// jump's rows from its own start, its columns moved to its start).
    #[arg(long, value_name = "FILE", conflicts_with = "library")]
    trace: Option<PathBuf>,
    /// Write the run as an LCM log (simulator_state every tick, jump_status on every state
    /// change; timestamps are simulator time, us) for `jump-library plot --log`.
    #[arg(long, value_name = "FILE", conflicts_with = "library")]
    log: Option<PathBuf>,
    /// Play the jump this many times, each again from where the one before landed (the stance a
    /// landing leaves, as a node playing a sequence of requests starts from; the first starts
    /// from the stand-up's), and judge each; exit 0 only when every one lands. Flat-ground
    /// tasks without obstacles only.
    #[arg(long, value_name = "N", default_value_t = 1,
          value_parser = clap::value_parser!(u32).range(1..=10))]
    jumps: u32,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

/// The whole robot's angular momentum about its CoM in a planned frame, world, N m s.
fn planned_ang_momentum_world(
    robot: &RobotDescription,
    f: &cheetah_jump::trajectory::Frame,
) -> anyhow::Result<nalgebra::Vector3<f64>> {
    let rot = cheetah_jump::robot::rot_world_body_from_quat_wxyz(&f.quat_wxyz)
        .with_context(|| format!("the trajectory's frame at {} s", f.t_s))?;
    Ok(
        cheetah_jump::robot::com::centroidal_body(robot, &f.q_rad, &f.qd_rad_s)
            .ang_momentum_world(rot.matrix(), &nalgebra::Vector3::from(f.omega_body_rad_s)),
    )
}

/// `verify --trace FILE`: the plan against the simulated trunk, tick by tick.
fn write_trace(
    path: &Path,
    traj: &cheetah_jump::trajectory::Trajectory,
    robot: &RobotDescription,
    run: &verify::VerifyRun,
) -> anyhow::Result<()> {
    use std::fmt::Write as _;
    let axis = nalgebra::Vector3::from(traj.rotation_axis_world);
    let mut csv = String::from(
        "t_s,state,plan_x_m,plan_y_m,plan_z_m,plan_rotation_rad,sim_x_m,sim_y_m,sim_z_m,\
         sim_vx_m_s,sim_vy_m_s,sim_vz_m_s,sim_rotation_rad,foot_load_n,\
         plan_ang_momentum_n_m_s,sim_ang_momentum_n_m_s,plan_vx_m_s,plan_vy_m_s,plan_vz_m_s,\
         sim_com_x_m,sim_com_y_m,sim_com_z_m,sim_com_vx_m_s,sim_com_vy_m_s,sim_com_vz_m_s,jump\n",
    );
    for (jump, &j0) in run.jump_starts.iter().enumerate() {
        let j1 = run
            .jump_starts
            .get(jump + 1)
            .copied()
            .unwrap_or(run.samples.len());
        let s0 = &run.samples[j0];
        let mut turned = 0.0;
        for (k, s) in run.samples[j0..j1].iter().enumerate() {
            if k > 0 {
                let a = &run.samples[j0 + k - 1];
                turned +=
                    0.5 * axis.dot(&(a.omega_world_rad_s + s.omega_world_rad_s)) * (s.t_s - a.t_s);
            }
            let t = s.t_s - s0.t_s;
            let f = traj
                .frames
                .get(((t / traj.dt_s).round() as usize).min(traj.frames.len() - 1))
                .context("the trajectory has no frames")?;
            let p = s.pos_world_m - s0.pos_world_m
                + nalgebra::Vector3::from(traj.frames[0].com_pos_world_m);
            // Angular momenta about the motion's axis and the whole-body CoM: the plan's (its
            // trunk twist and joint motion) and the simulated robot's.
            let l_plan = axis.dot(&planned_ang_momentum_world(robot, f)?);
            let l_sim = axis.dot(&run.centroidal_ang_momentum_world[j0 + k]);
            let (com, com_vel) = run.com_world[j0 + k];
            let c =
                com - run.com_world[j0].0 + nalgebra::Vector3::from(traj.frames[0].com_pos_world_m);
            writeln!(
                csv,
                "{t:.4},{},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.4},{:.4},{:.4},{:.5},{:.2},{:.4},{:.4},\
                 {:.4},{:.4},{:.4},{:.5},{:.5},{:.5},{:.4},{:.4},{:.4},{}",
                run.states[j0 + k].name(),
                f.com_pos_world_m[0],
                f.com_pos_world_m[1],
                f.com_pos_world_m[2],
                f.rotation_rad,
                p.x,
                p.y,
                p.z,
                s.vel_world_m_s.x,
                s.vel_world_m_s.y,
                s.vel_world_m_s.z,
                turned,
                s.foot_load_n,
                l_plan,
                l_sim,
                f.com_vel_world_m_s[0],
                f.com_vel_world_m_s[1],
                f.com_vel_world_m_s[2],
                c.x,
                c.y,
                c.z,
                com_vel.x,
                com_vel.y,
                com_vel.z,
                jump + 1
            )?;
        }
    }
    cheetah_jump::yaml::write_atomic(path, csv.as_bytes())
        .with_context(|| format!("--trace {}", path.display()))
}

/// `verify --library DIR`: every entry of the index, in index order. Exit 0 when every entry
/// lands, 5 otherwise.
fn verify_library(
    a: &VerifyArgs,
    dir: &Path,
    config: &cheetah_jump::controller::ControllerConfig,
) -> anyhow::Result<Exit> {
    let lib = Library::load(dir).with_context(|| format!("--library {}", dir.display()))?;
    let robot_name = a.robot.clone().unwrap_or_else(|| lib.index.robot.clone());
    let robot =
        RobotDescription::resolve(&robot_name).with_context(|| format!("--robot {robot_name}"))?;
    let mut per_motion: std::collections::BTreeMap<&str, (usize, usize)> = Default::default();
    let mut rows = Vec::new();
    for e in &lib.index.entries {
        let traj = lib.trajectory(e)?;
        // Each entry in the world its task is for, unless --world names one.
        let world = load_world(a.world.as_deref(), Some(&traj.task))?;
        let r = verify::verify(
            &traj,
            &robot,
            &world,
            config.clone(),
            !a.no_ff_compensation,
            None,
        )?
        .verdict;
        let c = per_motion.entry(e.motion.name()).or_default();
        c.0 += 1;
        c.1 += usize::from(r.landed);
        if !a.json {
            println!(
                "{}: {}{}",
                e.name,
                if r.landed { "landed" } else { "NOT LANDED" },
                r.touchdown_error_m
                    .map_or(String::new(), |v| format!(", touchdown error {v:.3} m"))
            );
        }
        rows.push(serde_json::json!({"name": e.name, "report": r}));
    }
    let landed: usize = per_motion.values().map(|c| c.1).sum();
    if a.json {
        let counts: serde_json::Map<String, serde_json::Value> = per_motion
            .iter()
            .map(|(m, c)| {
                (
                    m.to_string(),
                    serde_json::json!({"entries": c.0, "landed": c.1}),
                )
            })
            .collect();
        let obj = serde_json::json!({"library": dir.display().to_string(),
            "entries": rows.len(), "landed": landed, "per_motion": counts, "results": rows});
        writeln!(std::io::stdout().lock(), "{obj}")?;
    } else {
        for (m, c) in &per_motion {
            println!("{m}: {} of {} landed", c.1, c.0);
        }
        println!("{landed} of {} entries landed", rows.len());
    }
    Ok(if landed == rows.len() {
        Exit::Success
    } else {
        Exit::NotLanded
    })
}

/// The simulator world of `--world FILE`, or flat ground.
/// The simulator world of `--world FILE`, else the world `task` is for (its platform and
/// obstacles as boxes, its ground friction), else flat ground.
fn load_world(
    path: Option<&Path>,
    task: Option<&cheetah_jump::planner::task::ResolvedTask>,
) -> anyhow::Result<cheetah_sim::World> {
    match (path, task) {
        (Some(p), _) => {
            cheetah_sim::World::load(p).with_context(|| format!("--world {}", p.display()))
        }
        (None, Some(t)) => cheetah_sim::World::for_task(t)
            .map_err(|e| anyhow::anyhow!("the task's world: {e} (give --world FILE)")),
        (None, None) => Ok(cheetah_sim::World::flat()),
    }
}

fn verify_cmd(a: VerifyArgs) -> anyhow::Result<Exit> {
    let config = load_config(a.config.as_deref())?;
    if let Some(dir) = &a.library {
        return verify_library(&a, dir, &config);
    }
    let path = a
        .trajectory
        .clone()
        .context("give --trajectory FILE or --library DIR")?;
    let traj = cheetah_jump::trajectory::Trajectory::load(&path)
        .with_context(|| format!("--trajectory {}", path.display()))?;
    let robot_name = a.robot.clone().unwrap_or_else(|| traj.robot.clone());
    let robot =
        RobotDescription::resolve(&robot_name).with_context(|| format!("--robot {robot_name}"))?;
    let world = load_world(a.world.as_deref(), Some(&traj.task))?;
    let run = verify::verify_jumps(
        &traj,
        &robot,
        &world,
        config,
        !a.no_ff_compensation,
        a.log.as_deref(),
        a.jumps as usize,
    )
    .context("--jumps")?;
    if let Some(path) = &a.trace {
        write_trace(path, &traj, &robot, &run)?;
    }
    let [p50, p99, max] = run.tick_percentiles_us(&[]);
    let [j50, j99, jmax] = run.tick_percentiles_us(&[StateId::Jump, StateId::Landing]);
    let all_landed = run.all_landed();
    if a.json {
        let mut v = serde_json::to_value(&run.verdict)?;
        v["tick_compute_us"] = serde_json::json!({"p50": p50, "p99": p99, "max": max,
            "jump_and_landing": {"p50": j50, "p99": j99, "max": jmax}});
        v["repeats"] = serde_json::to_value(&run.repeats)?;
        v["all_landed"] = all_landed.into();
        writeln!(std::io::stdout().lock(), "{v}")?;
        return Ok(if all_landed {
            Exit::Success
        } else {
            Exit::NotLanded
        });
    }
    if a.jumps > 1 && run.repeats.len() + 1 < a.jumps as usize {
        println!(
            "played {} of {} jumps: a jump that does not end standing is not played again",
            run.repeats.len() + 1,
            a.jumps
        );
    }
    for (i, r) in std::iter::once(&run.verdict)
        .chain(&run.repeats)
        .enumerate()
    {
        let label = if a.jumps > 1 {
            format!("{} (jump {})", path.display(), i + 1)
        } else {
            path.display().to_string()
        };
        let f2 =
            |v: Option<[f64; 2]>| v.map_or("-".into(), |v| format!("({:+.3}, {:+.3})", v[0], v[1]));
        let f1 = |v: Option<f64>, u: &str| v.map_or("-".into(), |v| format!("{v:.3} {u}"));
        println!(
            "{}: touchdown {} m against the planned ({:+.3}, {:+.3}) m: error {}, rotation error {}; \
             rotation {} (target {:+.3} rad); flight {} (planned {:.3} s); ended in {}, {} fault(s), \
             tilt {:.3} rad, {:.3} m/s at the end; {}",
            label,
            f2(r.touchdown_displacement_m),
            r.planned_displacement_m[0],
            r.planned_displacement_m[1],
            f1(r.touchdown_error_m, "m"),
            f1(r.rotation_error_rad, "rad"),
            f1(r.touchdown_rotation_rad, "rad"),
            r.planned_rotation_rad,
            f1(r.flight_s, "s"),
            r.planned_flight_s,
            r.final_state,
            r.faults,
            r.tilt_at_end_rad,
            r.speed_at_end_m_s,
            if r.landed {
                "LANDED".to_string()
            } else {
                format!("NOT LANDED: {}", r.problems.join("; "))
            }
        );
    }
    Ok(if all_landed {
        Exit::Success
    } else {
        Exit::NotLanded
    })
}

/// `--shard K/N`: shard K (1-based) of N.
fn parse_shard(v: &str) -> Result<(usize, usize), String> {
    let bad = || format!("`{v}`: give K/N with 1 <= K <= N (e.g. 3/8)");
    let (k, n) = v.split_once('/').ok_or_else(bad)?;
    let (k, n): (usize, usize) = (
        k.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if k == 0 || k > n || n > cheetah_jump::library::spec::MAX_TASKS {
        return Err(bad());
    }
    Ok((k, n))
}

#[derive(Args)]
#[command(
    after_help = "Every plan is proved in the closed loop (the controller with the node's \
defaults and the simulator, in the task's world, the judge of `verify`) and refined there; a task \
whose plans never land is listed in the index's `not_landed` with the reason. Resumable: run the \
same command again after an interruption (SIGKILL included); finished tasks are skipped \
(<out>/tasks/). On a cluster: one `--shard K/N` per array task, each into its own --out, then \
`jump-library merge` (scripts/slurm/build-library.sbatch, docs/library-format.md)."
)]
struct BuildArgs {
    /// Library spec (YAML, docs/library-format.md), e.g. library/quick.yaml.
    #[arg(long, value_name = "FILE")]
    spec: PathBuf,
    /// Library directory to write (index.yaml, trajectories/, tasks/); an existing build there is
    /// resumed.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Build only shard K of N (1 <= K <= N): with the tasks ordered by the hash of their names,
    /// those at positions K-1, K-1+N, ... (a pseudo-random, deterministic slice; sizes differ by
    /// at most one); `merge` joins the N shard directories [default: the whole spec].
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    shard: Option<(usize, usize)>,
    /// Tasks planned at once (each on one thread), 1 to 1024 [default: one per core].
    #[arg(long, value_name = "N", value_parser = int_in(THREADS))]
    threads: Option<usize>,
    /// Print a JSON summary on stdout; no progress bar (progress lines stay on stderr unless
    /// --quiet).
    #[arg(long)]
    json: bool,
    /// No progress on stderr (neither the bar nor lines).
    #[arg(long)]
    quiet: bool,
    /// Only expand and check the spec (the shard's tasks with --shard): print the task names (or,
    /// with --json, a summary) and plan nothing.
    #[arg(long)]
    dry_run: bool,
}

#[derive(Args)]
struct MergeArgs {
    /// Shard directories (each from `build --shard K/N`), all N of them, any order.
    #[arg(value_name = "SHARD_DIR", required = true)]
    shards: Vec<PathBuf>,
    /// Library directory to write (a new one, not a shard's).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Print a JSON summary instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
#[command(
    after_help = "Files written in --out DIR (1200 px wide, 330 px a row of three motions):
  reach.png/.svg   per motion, every task at its target (travel in m, rotation in deg for the
                   spin) and the landing or box height (m): landed, feasible but not landed,
                   no feasible plan
  energy.png/.svg  per motion, the energy (J) of each plan over its target"
)]
struct ReportArgs {
    /// Library directory (holding index.yaml).
    #[arg(value_name = "DIR")]
    library: PathBuf,
    /// Directory for the pictures [default: DIR/report].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
#[command(
    after_help = "Columns (float32, little-endian, 1 ms a frame, no header): 0-2 body x, z \
(m) and pitch (rad) from the plan's start; 3-6 front hip, front knee, rear hip, rear knee (rad); \
7-13 their rates (m/s, rad/s); 14-17 the pair torques (N m, the sum of the pair's two legs: \
upstream sends 1.2 tau / 2 per leg); 18-21 front Fx, Fz, rear Fx, Fz (N, the force the pair's feet \
push the ground with, Fz < 0 in stance). The ab/ad feed-forward has no column and is dropped \
(upstream holds ab/ad at zero). Refused: a motion that is not sagittal, a plan whose left and \
right legs differ or whose ab/ad angles leave zero."
)]
struct ExportDatArgs {
    /// Trajectory file (JSON, from `plan --out` or a library's trajectories/).
    #[arg(long, value_name = "FILE")]
    trajectory: PathBuf,
    /// The .dat file to write.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Print a JSON summary instead of text.
    #[arg(long)]
    json: bool,
}

fn merge_cmd(a: MergeArgs) -> anyhow::Result<Exit> {
    // Written with `?`, not println!: a closed pipe (`| head`) ends the command, not a panic.
    let mut so = std::io::stdout().lock();
    let r = merge::merge(&a.shards, &a.out)?;
    let i = &r.index;
    if a.json {
        let obj = serde_json::json!({"out": a.out.display().to_string(),
            "index": r.index_path.display().to_string(), "shards": r.shards,
            "landed": i.entries.len(), "not_landed": i.not_landed.len(), "failed": i.failed.len()});
        writeln!(so, "{obj}")?;
    } else {
        writeln!(
            so,
            "merged {} shards: {} entries landed, {} did not land, {} failed; wrote {}",
            r.shards,
            i.entries.len(),
            i.not_landed.len(),
            i.failed.len(),
            r.index_path.display()
        )?;
    }
    Ok(Exit::Success)
}

fn report_cmd(a: ReportArgs) -> anyhow::Result<Exit> {
    // Written with `?`, not println!: a closed pipe (`| head`) ends the command, not a panic.
    let mut so = std::io::stdout().lock();
    let out = a.out.clone().unwrap_or_else(|| a.library.join("report"));
    let r = report::report(&a.library, &out)?;
    if a.json {
        writeln!(so, "{}", serde_json::to_string(&r)?)?;
        return Ok(Exit::Success);
    }
    let f = |v: Option<f64>, p: usize| v.map_or("-".to_string(), |v| format!("{v:.p$}"));
    writeln!(
        so,
        "{:<12} {:>6} {:>9} {:>7} {:>11} {:>7} {:>17} {:>12}",
        "motion", "tasks", "feasible", "landed", "not landed", "failed", "energy J", "median err m"
    )?;
    for (m, c) in &r.per_motion {
        writeln!(
            so,
            "{m:<12} {:>6} {:>9} {:>7} {:>11} {:>7} {:>17} {:>12}",
            c.tasks,
            c.feasible,
            c.landed,
            c.not_landed,
            c.failed,
            match (c.energy_j_min, c.energy_j_max) {
                (Some(lo), Some(hi)) => format!("{lo:.1}-{hi:.1}"),
                _ => "-".to_string(),
            },
            f(c.median_touchdown_error_m, 3)
        )?;
        if c.unproved > 0 {
            writeln!(
                so,
                "  {m}: {} entries carry no closed-loop proof (built before proofs)",
                c.unproved
            )?;
        }
    }
    writeln!(so, "{} tasks, {} landed ({})", r.tasks, r.landed, r.robot)?;
    for w in &r.files {
        writeln!(so, "wrote {} ({} x {} px)", w.path, w.width_px, w.height_px)?;
    }
    Ok(Exit::Success)
}

fn export_dat_cmd(a: ExportDatArgs) -> anyhow::Result<Exit> {
    // Written with `?`, not println!: a closed pipe (`| head`) ends the command, not a panic.
    let mut so = std::io::stdout().lock();
    let traj = cheetah_jump::trajectory::Trajectory::load(&a.trajectory)
        .with_context(|| format!("--trajectory {}", a.trajectory.display()))?;
    let dat = cheetah_jump::dat::DatPlan::from_trajectory(&traj)
        .with_context(|| format!("--trajectory {}", a.trajectory.display()))?;
    dat.save(&a.out)
        .with_context(|| format!("--out {}", a.out.display()))?;
    if a.json {
        writeln!(
            so,
            "{}",
            serde_json::json!({"out": a.out.display().to_string(), "frames": dat.len(),
                "duration_s": dat.len() as f64 * cheetah_jump::dat::DAT_FRAME_DT_S,
                "bytes": dat.len() * cheetah_jump::dat::DAT_FRAME_BYTES})
        )?;
    } else {
        writeln!(
            so,
            "wrote {}: {} frames of 1 ms ({} bytes)",
            a.out.display(),
            dat.len(),
            dat.len() * cheetah_jump::dat::DAT_FRAME_BYTES
        )?;
    }
    Ok(Exit::Success)
}

#[derive(Args)]
#[command(mut_arg("motion", |a| a.required(true)))]
struct SelectArgs {
    /// Library directory (holding index.yaml).
    #[arg(long, value_name = "DIR")]
    library: PathBuf,
    /// The request: the motion, its targets, the obstacles.
    #[command(flatten)]
    target: TargetArgs,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

fn build(a: BuildArgs) -> anyhow::Result<Exit> {
    let spec = LoadedSpec::load(&a.spec).with_context(|| format!("--spec {}", a.spec.display()))?;
    if a.dry_run {
        let tasks = build::shard_tasks(spec.expand()?, a.shard);
        if a.json {
            let mut per_motion: std::collections::BTreeMap<&str, usize> = Default::default();
            for t in &tasks {
                *per_motion.entry(t.task.motion.name()).or_default() += 1;
            }
            println!(
                "{}",
                serde_json::json!({"spec": a.spec.display().to_string(), "tasks": tasks.len(), "per_motion": per_motion})
            );
        } else {
            for t in &tasks {
                println!("{}", t.name);
            }
            eprintln!("{}: {} tasks", a.spec.display(), tasks.len());
        }
        return Ok(Exit::Success);
    }
    use std::io::IsTerminal;
    // The bar on a terminal; plain lines otherwise (a batch job's log), none with --quiet.
    let bar = (!a.quiet && !a.json && std::io::stderr().is_terminal()).then(|| {
        let b = indicatif::ProgressBar::new(0);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {pos}/{len} tasks, {per_sec}, {eta} left ({elapsed}) {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    let lines = !a.quiet && bar.is_none();
    let started = std::time::Instant::now();
    let describe = |o: &Outcome| match o {
        Outcome::Landed(e) => format!(
            "{}: landed, {:.2} J, touchdown error {:.3} m (seed {}, {:.1} s)",
            e.name,
            e.energy_j,
            e.touchdown_error_m.unwrap_or(f64::NAN),
            e.seed.unwrap_or_default(),
            e.plan_time_s.unwrap_or_default()
        ),
        Outcome::NotLanded(n) => format!("{}: DID NOT LAND: {}", n.name, n.reason),
        Outcome::Failed(f) => format!(
            "{}: FAILED at level {} `{}` (violation {:.4}, worst {:.4} {})",
            f.name, f.level, f.level_name, f.violation, f.worst_excess, f.unit
        ),
    };
    let progress = |p: &Progress<'_>| match p {
        Progress::Start {
            total,
            reused,
            to_plan,
        } => {
            let line = format!("{total} tasks: {reused} finished before, {to_plan} to plan");
            if let Some(b) = &bar {
                b.set_length(*to_plan as u64);
                b.reset_eta();
                b.println(line);
            } else if !a.quiet {
                eprintln!("{line}");
            }
        }
        Progress::Done {
            done,
            to_plan,
            outcome,
        } => {
            if let Some(b) = &bar {
                b.inc(1);
                b.set_message(outcome.name().to_string());
                if !matches!(outcome, Outcome::Landed(_)) {
                    b.println(describe(outcome));
                }
            } else if lines {
                let t = started.elapsed().as_secs_f64();
                let eta = t / *done as f64 * (*to_plan - *done) as f64;
                eprintln!(
                    "[{done}/{to_plan} {t:.0} s, ~{eta:.0} s left] {}",
                    describe(outcome)
                );
            }
        }
    };
    let config = cheetah_jump::controller::ControllerConfig::default();
    let report = build::build(&spec, &a.out, a.shard, a.threads, &config, &progress)
        .with_context(|| format!("building {} into {}", a.spec.display(), a.out.display()))?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let idx = &report.index;
    #[derive(Default, serde::Serialize)]
    struct Count {
        landed: usize,
        not_landed: usize,
        failed: usize,
    }
    let mut per_motion: std::collections::BTreeMap<&str, Count> = Default::default();
    for e in &idx.entries {
        per_motion.entry(e.motion.name()).or_default().landed += 1;
    }
    for n in &idx.not_landed {
        per_motion
            .entry(n.task.motion.name())
            .or_default()
            .not_landed += 1;
    }
    for f in &idx.failed {
        per_motion.entry(f.task.motion.name()).or_default().failed += 1;
    }
    if a.json {
        let obj = serde_json::json!({
            "spec": a.spec.display().to_string(),
            "out": a.out.display().to_string(),
            "index": report.index_path.display().to_string(),
            "robot": idx.robot,
            "spec_hash": idx.spec_hash,
            "robot_hash": idx.robot_hash,
            "shard": idx.shard,
            "tasks": report.tasks,
            "landed": idx.entries.len(),
            "not_landed": idx.not_landed.len(),
            "failed": idx.failed.len(),
            "reused": report.reused,
            "planned": report.planned,
            "wall_time_s": report.wall_time_s,
            "per_motion": per_motion,
            "energy_j_min": idx.entries.first().map(|e| e.energy_j),
            "energy_j_max": idx.entries.last().map(|e| e.energy_j),
        });
        println!("{obj}");
    } else {
        println!(
            "{}{}: {} tasks, {} landed, {} did not land, {} failed ({} finished before, {} planned) in {:.1} s; wrote {}",
            a.spec.display(),
            idx.shard.map_or(String::new(), |s| format!(" shard {}/{}", s.k, s.n)),
            report.tasks,
            idx.entries.len(),
            idx.not_landed.len(),
            idx.failed.len(),
            report.reused,
            report.planned,
            report.wall_time_s,
            report.index_path.display()
        );
        for (m, c) in &per_motion {
            println!(
                "  {m}: {} landed, {} did not land, {} failed",
                c.landed, c.not_landed, c.failed
            );
        }
    }
    Ok(Exit::Success)
}

fn select(a: SelectArgs) -> anyhow::Result<Exit> {
    let library = Library::load(&a.library)?;
    // A request is a task: the planner's validation checks it (ranges, direction, obstacles) and
    // names the flag, so that nothing is selected for a request no plan could have been made for.
    let robot = RobotDescription::resolve(&library.index.robot)
        .with_context(|| format!("{}: robot `{}`", a.library.display(), library.index.robot))?;
    // --motion is required (clap refuses its absence).
    let motion = a.target.motion.context("give --motion KIND")?;
    let kin = cheetah_jump::robot::LegKinematics::new(&robot);
    let t = a
        .target
        .task(motion)
        .resolve(kin.l2_m + kin.l3_m)
        .map_err(|e| anyhow::anyhow!("invalid request ({}): {e}", field_flag(&e.field)))?;
    let q = Query {
        dx_m: t.dx_m,
        dy_m: t.dy_m,
        dz_m: t.dz_m,
        rotation_deg: t.rotation_deg,
        ground_obstacles: &a.target.ground_obstacles,
        aerial_obstacles: &a.target.aerial_obstacles,
        ..Query::new(motion)
    };
    let Some((e, d)) = library.select_with_distance(&q) else {
        let same_motion = library
            .index
            .entries
            .iter()
            .filter(|e| e.motion == motion)
            .count();
        if same_motion == 0 {
            eprintln!(
                "{}: no entry for {} (the library has {} entries)",
                a.library.display(),
                motion,
                library.index.entries.len()
            );
        } else {
            eprintln!(
                "{}: none of the {same_motion} {} entries clears the requested obstacles",
                a.library.display(),
                motion
            );
        }
        return Ok(Exit::NoEntry);
    };
    let path = library.file_path(e);
    // The chosen file is read and checked against the index before it is handed out.
    library.trajectory(e)?;
    if a.json {
        let obj = serde_json::json!({
            "name": e.name,
            "file": path.display().to_string(),
            "motion": e.motion.name(),
            "dx_m": e.dx_m,
            "dy_m": e.dy_m,
            "dz_m": e.dz_m,
            "rotation_deg": e.rotation_deg,
            "energy_j": e.energy_j,
            "distance": d,
        });
        println!("{obj}");
    } else {
        println!(
            "{} ({}): energy {:.2} J, distance {:.4} (dx {:.3} m, dy {:.3} m, dz {:.3} m, rotation {:.1} deg)",
            e.name,
            path.display(),
            e.energy_j,
            d,
            e.dx_m,
            e.dy_m,
            e.dz_m,
            e.rotation_deg
        );
    }
    Ok(Exit::Success)
}

#[derive(Args)]
struct WorldArgs {
    #[command(flatten)]
    task: TaskArgs,
    /// A trajectory file (from `plan --out` or a library's trajectories/): the world of the task
    /// it was planned for, instead of the task flags, with its boxes moved to where the robot's
    /// CoM stands after its stand-up when the jump is requested (an in-process proof finds it;
    /// without it the boxes are measured from the world origin the robot is placed at).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["motion", "task"])]
    trajectory: Option<PathBuf>,
    /// Robot description of the task flags (its leg length fills the task's defaults): a
    /// built-in name (mini-cheetah, mini-cheetah-paper) or a YAML file.
    #[arg(long, default_value = "mini-cheetah-paper")]
    robot: String,
    /// File to write (YAML, atomically) [default: standard output].
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
}

/// `world`: the world of a trajectory's task, or of the task the flags name. A world file's boxes
/// are where it puts them, measured from the world origin the robot is placed at; a task's are
/// measured from the robot's CoM where it stands when the jump is requested, which its stand-up
/// leaves a few cm from there (`World::boxes_from_standing_robot`). With a trajectory the boxes are
/// moved by as much as an in-process proof of it with the node's configuration moves them, so
/// that `cheetah-sim` playing the plan meets them where the proof did.
fn world_cmd(a: WorldArgs) -> anyhow::Result<Exit> {
    let (resolved, moved_m) = match &a.trajectory {
        Some(p) => {
            let traj = cheetah_jump::trajectory::Trajectory::load(p)
                .with_context(|| format!("--trajectory {}", p.display()))?;
            let robot = RobotDescription::resolve(&traj.robot)
                .with_context(|| format!("--trajectory {}: robot {}", p.display(), traj.robot))?;
            let world = cheetah_sim::World::for_task(&traj.task)
                .map_err(|e| anyhow::anyhow!("the task's world: {e}"))?;
            let run = verify::prove(
                &traj,
                &robot,
                &world,
                load_config(None)?,
                verify::Shortcuts::default(),
            )
            .with_context(|| format!("--trajectory {}: proving it", p.display()))?;
            (traj.task, run.boxes_moved_m)
        }
        None => {
            let robot = RobotDescription::resolve(&a.robot)
                .with_context(|| format!("--robot {}", a.robot))?;
            let kin = cheetah_jump::robot::LegKinematics::new(&robot);
            let task = a.task.task()?;
            let resolved = task
                .resolve(kin.l2_m + kin.l3_m)
                .map_err(|e| anyhow::anyhow!("{}: {}", a.task.origin(&e.field), e.reason))?;
            (resolved, None)
        }
    };
    let mut world = cheetah_sim::World::for_task(&resolved)
        .map_err(|e| anyhow::anyhow!("the task's world: {e}"))?;
    world.boxes_from_standing_robot = false;
    world.move_boxes(moved_m.unwrap_or_default());
    let origin = a.out.as_deref().unwrap_or(Path::new("<stdout>"));
    let text = cheetah_jump::yaml::to_string(&world, origin)?;
    match &a.out {
        Some(p) => cheetah_jump::yaml::write_atomic(p, text.as_bytes())
            .with_context(|| format!("--out {}", p.display()))?,
        None => print!("{text}"),
    }
    Ok(Exit::Success)
}

#[derive(Args)]
struct PlanArgs {
    #[command(flatten)]
    task: TaskArgs,
    /// Robot description: a built-in name (mini-cheetah, mini-cheetah-paper) or a YAML file.
    #[arg(long, default_value = "mini-cheetah-paper")]
    robot: String,
    /// Random seed of DE.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Seeds to try, from --seed on, until a plan is feasible, passes the checker and (with
    /// --verify) lands in the closed loop; 1 to 10000.
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = int_in(SEEDS))]
    seeds: usize,
    /// Prove the plan in the closed loop before accepting it (`jump-library verify`, in process:
    /// controller and simulator in lock-step); a plan that does not land exits with status 5.
    #[arg(long)]
    verify: bool,
    /// Write the plan DE found instead of refining it against the closed loop. By default a plan
    /// that does not land in the simulator is aimed by its touchdown error and proved again, up to
    /// 6 times (docs/controller.md, "Refinement"), and the best proved plan is written.
    #[arg(long)]
    no_refine: bool,
    /// Simulator world the jump is for (YAML, sim/worlds/): its ground friction is the plan's
    /// unless --friction is given, and --verify plays the plan in it [default: flat ground,
    /// friction 0.5].
    #[arg(long, value_name = "FILE")]
    world: Option<PathBuf>,
    /// Fitness: priority-first, priority-sum (the paper's hierarchy), flat, deb (Deb's
    /// feasibility rules; docs/optimizer.md, "Which fitness plans") [default: priority-sum].
    #[arg(long)]
    fitness: Option<FitnessKind>,
    /// DE strategy: rand1bin, best1bin, current-to-best1bin, jde.
    #[arg(long, default_value_t = planner_de_settings(1).strategy)]
    strategy: Strategy,
    /// DE population size, 4 to 10000.
    #[arg(long, value_name = "N", default_value_t = planner_de_settings(1).population, value_parser = int_in(POPULATION))]
    population: usize,
    /// Generation limit, 0 to 1000000.
    #[arg(long, value_name = "N", default_value_t = planner_de_settings(1).max_generations, value_parser = int_in(GENERATIONS))]
    generations: usize,
    /// Wall-clock budget, s, above 0 up to 86400 (none by default).
    #[arg(long, value_name = "S", value_parser = TIME_BUDGET_S, allow_negative_numbers = true)]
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

fn plan(a: PlanArgs) -> anyhow::Result<Exit> {
    let task = a.task.task()?;
    let robot =
        RobotDescription::resolve(&a.robot).with_context(|| format!("--robot {}", a.robot))?;
    let mut task = task;
    if let Some(p) = a.world.as_deref() {
        let w = load_world(Some(p), None)?;
        if task.ground_friction.is_none() {
            task.ground_friction = Some(w.ground_friction);
        }
    }
    // The closed loop plays the plan in --world, else in the world of the task (a task the
    // planner refuses is reported by the planner, below).
    let kin = cheetah_jump::robot::LegKinematics::new(&robot);
    let resolved = task.resolve(kin.l2_m + kin.l3_m).ok();
    let world = match (a.world.as_deref(), &resolved) {
        (None, Some(t)) => load_world(None, Some(t))?,
        (p, _) => load_world(p, None)?,
    };
    // Seeds a.seed, a.seed + 1, ...: the first plan that is feasible, confirmed by the checker and
    // (with --verify) lands in the closed loop is kept; if none is, the last one tried.
    let defaults = planner_de_settings(a.seed);
    let settings = DeSettings {
        strategy: a.strategy,
        fitness: a.fitness.unwrap_or(defaults.fitness),
        population: a.population,
        max_generations: a.generations,
        time_budget: a.time_budget.map(Duration::from_secs_f64),
        ..defaults
    };
    let config = cheetah_jump::controller::ControllerConfig::default();
    let proof = pipeline::Proof::new(&world, &config, !a.no_refine);
    // Refinement needs the closed loop: a plan is proved unless neither is asked for.
    let prove = a.verify || !a.no_refine;
    // Without --verify a plan that does not land is still written (refined as far as it went).
    let mut tried = Vec::new();
    let good = |r: &pipeline::SeedRun| {
        tried.push(
            serde_json::json!({"seed": r.seed, "feasible": r.outcome.feasible(),
            "landed": r.outcome.proof.as_ref().map(|v| v.landed)}),
        );
        Ok(if a.verify {
            r.outcome.accepted()
        } else {
            r.outcome.checker_passed()
        })
    };
    let seeds = (0..a.seeds as u64).map(|k| a.seed.wrapping_add(k));
    let last = match pipeline::plan_task(
        &robot,
        &task,
        &settings,
        seeds,
        prove.then_some(&proof),
        good,
    ) {
        Ok(last) => last,
        Err(PlanError::Setup(SetupError::Task(e))) => {
            bail!("invalid task ({}): {e}", a.task.origin(&e.field))
        }
        Err(PlanError::Setup(e)) => bail!("{e}"),
        Err(PlanError::Other(e)) => return Err(e),
    };
    let pipeline::SeedRun { seed, outcome, .. } = last.context("no seed was tried")?;
    // The best candidate evaluated in full, for the report.
    let (eval, worst) = outcome.detail();
    let pipeline::Outcome {
        planned,
        checked,
        proof,
        refinement,
    } = outcome;
    let (problem, result, attempts, fitness) = (
        planned.problem,
        planned.result,
        planned.attempts,
        planned.fitness,
    );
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
    let feasible = eval.is_feasible();
    // The one first-violated level (`fitness::first_violated`: a NaN level is violated).
    let first_bad = eval.first_violated();
    let mut check_json = serde_json::Value::Null;
    let mut check_passed = None;
    if let Some((traj, report)) = &checked {
        traj.save(&out)
            .with_context(|| format!("--out {}", out.display()))?;
        check_passed = Some(report.passed());
        check_json = serde_json::to_value(report)?;
    }
    let wall = result.wall_time.as_secs_f64();
    let level_name = |i: usize| Level::ALL[i].name();
    if a.json {
        let levels: Vec<_> = (0..N_LEVELS)
            .map(|i| {
                let l = Level::ALL[i];
                serde_json::json!({"level": i, "name": l.name(), "unit": l.unit(),
                    "violation": eval.violation[i], "worst": worst[i]})
            })
            .collect();
        let attempts_json: Vec<_> = attempts
            .iter()
            .map(|t| {
                serde_json::json!({"takeoff": t.takeoff.name(), "population": t.population, "fitness": t.fitness.name(), "feasible": t.feasible,
                    "first_violated_level": t.first_violated,
                    "evaluations": t.evaluations, "wall_time_s": t.wall_time.as_secs_f64()})
            })
            .collect();
        let obj = serde_json::json!({
            "feasible": feasible,
            "motion": motion.name(),
            "robot": robot.name,
            "seed": seed,
            "seeds_tried": tried,
            "verify": proof,
            "refinement": refinement,
            "fitness": fitness.name(),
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
            "takeoff": problem.task.takeoff.name(),
            "attempts": attempts_json,
            "total_evaluations": attempts.iter().map(|t| t.evaluations).sum::<u64>(),
            "total_wall_time_s": attempts.iter().map(|t| t.wall_time.as_secs_f64()).sum::<f64>(),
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
    } else {
        for t in attempts
            .iter()
            .filter(|t| !t.feasible && attempts.len() > 1)
        {
            let i = t.first_violated.unwrap_or(0);
            println!(
                "{motion}: {} takeoff, population {}: no feasible design after {} evaluations ({:.2} s), stopped at level {i} `{}`",
                t.takeoff,
                t.population,
                t.evaluations,
                t.wall_time.as_secs_f64(),
                Level::ALL[i.min(N_LEVELS - 1)].name()
            );
        }
    }
    if !a.json {
        for t in tried.iter().filter(|t| t["seed"] != seed) {
            let why = match (t["feasible"].as_bool(), t["landed"].as_bool()) {
                (Some(false), _) => "no feasible design",
                (_, Some(false)) => "does not land in the closed loop",
                _ => "refused by the checker",
            };
            println!("{motion}: seed {}: {why}", t["seed"]);
        }
    }
    if !a.json && feasible {
        println!(
            "{motion}: feasible ({} takeoff), energy {:.2} J; first feasible after {} evaluations (generation {}), {} evaluations in {} generations, {:.2} s; checker {}; wrote {} and {}",
            problem.task.takeoff,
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
        let l = Level::ALL[i];
        eprintln!(
            "{motion}: no feasible trajectory after {} evaluations ({:.2} s): stopped at level {i} `{}`: worst excess {:.4} {} (violation measure {:.4})",
            result.evaluations, wall, l.name(), worst[i], l.unit(), eval.violation[i]
        );
        return Ok(Exit::Infeasible);
    }
    if check_passed != Some(true) {
        eprintln!("{motion}: the independent checker disagrees with the planner: {check_json}");
        return Ok(Exit::CheckerDisagrees);
    }
    if let (Some(f), false) = (&refinement, a.json) {
        let last = f.steps.last();
        println!(
            "{motion}: refined against the closed loop in {} step(s): {}; aim {:+.3} m, {:+.3} rad{}",
            f.steps.len() - 1,
            f.stopped,
            last.map_or(0.0, |s| s.aim.travel_m),
            last.map_or(0.0, |s| s.aim.rotation_rad),
            if f.converged { "" } else { " (did not converge: the best proved plan is written)" }
        );
    }
    if let Some(r) = &proof {
        let err = r
            .touchdown_error_m
            .map_or("-".into(), |e| format!("{e:.3} m"));
        if !r.landed {
            eprintln!(
                "{motion}: seed {seed} does not land in the closed loop (touchdown error {err}): {}",
                r.problems.join("; ")
            );
            if a.verify {
                return Ok(Exit::NotLanded);
            }
        } else if !a.json {
            println!("{motion}: seed {seed} lands in the closed loop, touchdown error {err}");
        }
    }
    Ok(Exit::Success)
}

fn main() -> anyhow::Result<()> {
    let matches = exit::with_exit_help(Cli::command()).get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    let code = match cli.command {
        Command::Plan(a) => plan(a)?,
        Command::Build(a) => build(a)?,
        Command::Merge(a) => merge_cmd(a)?,
        Command::Report(a) => report_cmd(a)?,
        Command::ExportDat(a) => export_dat_cmd(a)?,
        Command::Select(a) => select(a)?,
        Command::World(a) => world_cmd(a)?,
        Command::Verify(a) => verify_cmd(a)?,
        Command::Survey(a) => survey_cmd(a)?,
        Command::Judge(a) => judge_cmd(a)?,
        Command::Plot(a) => plot_cmd(a)?,
        Command::DeBench(a) => de_bench::de_bench_cmd(a)?,
    };
    if code != Exit::Success {
        std::process::exit(code.code());
    }
    Ok(())
}
