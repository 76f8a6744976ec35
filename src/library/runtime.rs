//! The library at run time (`cheetah-jump --library`): the index loaded once with every entry's
//! trajectory read, checked and its feed-forward compensated before the first tick
//! ([`Repertoire::load`]); a `jump_request` as a selector query ([`RequestQuery::of`], no
//! allocation, so the tick refuses a malformed request at once); the decision between playing the
//! nearest entry, planning between entries and refusing ([`decide`]); the replanner warm-started
//! from the nearest entries ([`replan`]); and the worker thread that runs the choice and the
//! planning off the control tick ([`LibraryWorker`]). The tick only hands a query over and picks
//! the answer up (`try_send`, `try_recv` on bounded channels: it never waits and never allocates);
//! what it does with the answer is `controller::fsm`'s one request handler.
use super::index::{Entry, Library, INDEX_FILE};
use super::select::{distance, Query, DISTANCE_TIE};
use super::LibraryError;
use crate::controller::compensation::compensate_feed_forward;
use crate::controller::safety::JointBounds;
use crate::controller::{Detail, FaultCode, JumpRequest, RequestMotion, MAX_REQUEST_OBSTACLES};
use crate::planner::constraints::planner_de_settings;
use crate::planner::de::{optimize, DeSettings, Strategy, WarmStart};
use crate::planner::model::{Aim, JumpProblem};
use crate::planner::task::{
    MotionKind, MotionPlane, Obstacle, Task, DEFAULT_FLIP_TRAVEL_M, DEFAULT_OBSTACLE_MARGIN_M,
};
use crate::robot::RobotDescription;
use crate::trajectory::Trajectory;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::time::Instant;

/// Default largest distance (`select::distance`) at which the nearest entry is played as it is:
/// 2 cm of travel, 1 cm of height or 6 deg. A request farther from every entry is planned for
/// (when replanning is on).
pub const DEFAULT_PLAY_WITHIN: f64 = 0.2;
/// Default reach of the library: a request farther than this from every entry of its motion
/// (15 cm of travel, 7.5 cm of height or 45 deg) is refused with the nearest distance.
pub const DEFAULT_REACH: f64 = 1.5;

/// How the node serves requests from its library.
#[derive(Clone, Debug, PartialEq)]
pub struct PlayOptions {
    /// Nearest entry within this distance: played as it is.
    pub play_within: f64,
    /// Nearest entry beyond this distance: refused.
    pub reach: f64,
    /// In between: planned on the worker thread with these settings (None: the nearest entry is
    /// played).
    pub replan: Option<ReplanSettings>,
}

impl Default for PlayOptions {
    fn default() -> Self {
        Self {
            play_within: DEFAULT_PLAY_WITHIN,
            reach: DEFAULT_REACH,
            replan: Some(ReplanSettings::default()),
        }
    }
}

/// The replanner's DE: small and short, since it starts next to a known solution (the defaults
/// were the fastest of the settings tried that planned every in-between request of
/// `library/quick.yaml`; docs/benchmarks.md, "Planning between library entries").
#[derive(Clone, Debug, PartialEq)]
pub struct ReplanSettings {
    /// jDE, what these settings were measured with: the cold planner's best/1/bin
    /// (`planner_de_settings`) was measured on populations of 112 only, not on this one of 8.
    pub strategy: Strategy,
    pub population: usize,
    pub max_generations: usize,
    /// Half-width of the initial box around the warm start, fraction of each variable's range.
    pub spread: f64,
    /// Threads of the planner's pool (the control loop keeps the rest of the machine).
    pub threads: usize,
    pub seed: u64,
}

impl Default for ReplanSettings {
    fn default() -> Self {
        Self {
            strategy: Strategy::JDE,
            population: 8,
            max_generations: 30,
            spread: 0.02,
            threads: 1,
            seed: 1,
        }
    }
}

impl ReplanSettings {
    /// The DE settings of a replan warm-started at `centre`.
    pub fn de_settings(&self, centre: Vec<f64>) -> DeSettings {
        DeSettings {
            strategy: self.strategy,
            population: self.population,
            max_generations: self.max_generations,
            warm_start: Some(WarmStart {
                centre,
                spread: self.spread,
            }),
            ..planner_de_settings(self.seed)
        }
    }
}

/// A library ready to play: the index and, per entry in index order, its trajectory as the
/// controller plays it (checked against the index, feed-forward compensated).
#[derive(Clone, Debug)]
pub struct Repertoire {
    pub library: Library,
    pub trajectories: Vec<Trajectory>,
}

impl Repertoire {
    /// Loads `path` (a library directory, or its index file) for `robot`: the index is checked
    /// (`Library::load`), the robot must be the index's, and every entry's trajectory is read and
    /// checked against the index (`Library::trajectory`: checksum, task, energy, design) and, with
    /// `compensate`, gets the feed-forward the single-rigid-body plan leaves out
    /// (`compensate_feed_forward`). The first bad entry refuses the whole library, naming the file
    /// and the reason. The controller then checks every trajectory against the joint limits
    /// (`Controller::with_library`).
    pub fn load(
        path: &Path,
        robot: &RobotDescription,
        compensate: bool,
    ) -> Result<Self, LibraryError> {
        let library = if path.is_file() {
            let dir = path.parent().unwrap_or(Path::new("."));
            let index = crate::yaml::load(path)?;
            Library::from_index(dir, index, path)?
        } else {
            Library::load(path)?
        };
        let index_path = index_path(&library, path);
        if library.index.robot != robot.name {
            return Err(LibraryError::Index {
                path: index_path,
                field: "robot".into(),
                reason: format!(
                    "the library was planned for `{}`, the controller runs `{}` (--robot)",
                    library.index.robot, robot.name
                ),
            });
        }
        if library.index.entries.is_empty() {
            return Err(LibraryError::Index {
                path: index_path,
                field: "entries".into(),
                reason: "no entry to play".into(),
            });
        }
        let mut trajectories = Vec::with_capacity(library.index.entries.len());
        for entry in &library.index.entries {
            let mut t = library.trajectory(entry)?;
            if t.robot != robot.name {
                return Err(LibraryError::Index {
                    path: library.file_path(entry),
                    field: "robot".into(),
                    reason: format!(
                        "planned for `{}`, the controller runs `{}`",
                        t.robot, robot.name
                    ),
                });
            }
            if compensate {
                compensate_feed_forward(&mut t, robot);
            }
            trajectories.push(t);
        }
        Ok(Self {
            library,
            trajectories,
        })
    }
}

/// The index file a library was read from (for errors).
fn index_path(library: &Library, given: &Path) -> PathBuf {
    if given.is_file() {
        given.to_path_buf()
    } else {
        library.dir.join(INDEX_FILE)
    }
}

/// A `jump_request` as the selector's query, held by value (the obstacles in an array) so that
/// it crosses to the worker thread without allocating.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RequestQuery {
    pub motion: MotionKind,
    pub dx_m: f64,
    pub dy_m: f64,
    pub dz_m: f64,
    pub rotation_deg: f64,
    pub ground_obstacles: [Obstacle; MAX_REQUEST_OBSTACLES],
    pub num_obstacles: usize,
}

impl RequestQuery {
    /// The request's motion and targets in the planner's terms, or the reason it has none
    /// (BAD_REQUEST). The wire's four motions map to the planner's nine:
    /// - front jump: `front-jump` (`target_dx_m >= 0`) or `rear-jump` (< 0); with
    ///   `|target_pitch_rad| > pi` a `front-flip` (nose down, > 0);
    /// - back flip: `back-flip`, its rotation `-target_pitch_rad`;
    /// - side jump: `left-jump` (`target_dy_m >= 0`) or `right-jump`;
    /// - spin jump: `yaw-spin` by `target_yaw_rad`.
    ///
    /// The side flips have no request (the message has no roll target). A target left at 0
    /// where the motion's default is not 0 takes the default, as in a task file: a flip's 0.2 m
    /// travel and full turn, the spin's half turn, so that upstream's `control_mode` 9 (a
    /// request without targets) is the library's default back flip. An obstacle box becomes a
    /// band across the motion's travel axis from the box's near to its far side, as high as the
    /// box, with the default margin (conservative: the box's width is taken as a wall's).
    pub fn of(req: &JumpRequest) -> Result<Self, Detail> {
        let bad = |reason| Err(Detail::InvalidRequest { reason });
        let deg = |rad: f64| rad.to_degrees();
        let (motion, rotation_deg) = match req.motion {
            RequestMotion::FrontJump if req.target_pitch_rad.abs() > std::f64::consts::PI => {
                if req.target_pitch_rad < 0.0 {
                    return bad("jump_request: a backward turn (target_pitch_rad < -pi) is MOTION_BACK_FLIP");
                }
                (MotionKind::FrontFlip, deg(req.target_pitch_rad))
            }
            RequestMotion::FrontJump if req.target_dx_m < 0.0 => {
                (MotionKind::RearJump, deg(req.target_pitch_rad))
            }
            RequestMotion::FrontJump => (MotionKind::FrontJump, deg(req.target_pitch_rad)),
            RequestMotion::BackFlip => (MotionKind::BackFlip, -deg(req.target_pitch_rad)),
            RequestMotion::SideJump if req.target_dy_m < 0.0 => (MotionKind::RightJump, 0.0),
            RequestMotion::SideJump => (MotionKind::LeftJump, 0.0),
            RequestMotion::SpinJump => (MotionKind::YawSpin, deg(req.target_yaw_rad)),
            _ => {
                return bad("jump_request: only the four jump motions are played from the library")
            }
        };
        let plane = motion.plane();
        match plane {
            MotionPlane::Sagittal if req.target_dy_m != 0.0 => {
                return bad("jump_request.target_dy_m: must be 0 for a jump or flip along x (a sideways jump is MOTION_SIDE_JUMP)")
            }
            MotionPlane::Lateral if req.target_dx_m != 0.0 => {
                return bad("jump_request.target_dx_m: must be 0 for a side jump")
            }
            MotionPlane::Yaw if req.target_dx_m != 0.0 || req.target_dy_m != 0.0 => {
                return bad("jump_request.target_dx_m, target_dy_m: must be 0 for a spin (it jumps in place)")
            }
            _ => {}
        }
        if motion != MotionKind::YawSpin && req.target_yaw_rad != 0.0 {
            return bad("jump_request.target_yaw_rad: must be 0 but for MOTION_SPIN_JUMP");
        }
        if matches!(plane, MotionPlane::Lateral | MotionPlane::Yaw) && req.target_pitch_rad != 0.0 {
            return bad("jump_request.target_pitch_rad: must be 0 for a side jump or a spin");
        }
        let default_or = |v: f64, default: f64| if v == 0.0 { default } else { v };
        let travel = if motion.is_flip() {
            motion.travel_sign() * DEFAULT_FLIP_TRAVEL_M
        } else {
            0.0
        };
        let rotation_deg = default_or(rotation_deg, motion.default_rotation_deg());
        let (dx_m, dy_m) = match plane {
            MotionPlane::Sagittal => (default_or(req.target_dx_m, travel), 0.0),
            MotionPlane::Lateral => (0.0, req.target_dy_m),
            MotionPlane::Yaw => (0.0, 0.0),
        };
        let none = Obstacle {
            start_m: 0.0,
            end_m: 0.0,
            height_m: 0.0,
            margin_m: 0.0,
        };
        let mut ground_obstacles = [none; MAX_REQUEST_OBSTACLES];
        let n = req.num_obstacles.min(MAX_REQUEST_OBSTACLES);
        if n > 0 && plane == MotionPlane::Yaw {
            return bad("jump_request.num_obstacles: a spin jumps in place, over no obstacle");
        }
        for (o, b) in ground_obstacles.iter_mut().zip(&req.obstacles[..n]) {
            let (centre, size) = match plane {
                MotionPlane::Lateral => (b.y_m, b.width_m),
                _ => (b.x_m, b.length_m),
            };
            // NaN is refused before the tick gets here (`RequestLimits::check`); > 0 is needed.
            if size.is_nan() || size <= 0.0 {
                return bad("jump_request.obstacle_length_m (obstacle_width_m for a side jump): a box along the travel axis must be longer than 0");
            }
            *o = Obstacle {
                start_m: centre - 0.5 * size,
                end_m: centre + 0.5 * size,
                height_m: b.height_m,
                margin_m: DEFAULT_OBSTACLE_MARGIN_M,
            };
        }
        Ok(Self {
            motion,
            dx_m,
            dy_m,
            dz_m: req.target_dz_m,
            rotation_deg,
            ground_obstacles,
            num_obstacles: n,
        })
    }

    /// The selector's query (borrows the obstacles).
    pub fn query(&self) -> Query<'_> {
        Query {
            motion: self.motion,
            dx_m: self.dx_m,
            dy_m: self.dy_m,
            dz_m: self.dz_m,
            rotation_deg: self.rotation_deg,
            ground_obstacles: &self.ground_obstacles[..self.num_obstacles],
            aerial_obstacles: &[],
        }
    }

    /// The task a replan plans (the takeoff of the entry it starts from).
    pub fn task(&self, takeoff: crate::planner::task::Takeoff) -> Task {
        let plane = self.motion.plane();
        let mut task = Task::with_targets(
            self.motion,
            [
                (plane == MotionPlane::Sagittal).then_some(self.dx_m),
                (plane == MotionPlane::Lateral).then_some(self.dy_m),
                Some(self.dz_m),
                Some(self.rotation_deg),
            ],
            &self.ground_obstacles[..self.num_obstacles],
            &[],
        );
        task.takeoff = Some(takeoff);
        task
    }
}

/// What to do with a request.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Decision {
    /// Play entry `entry` (index in the index's entries), `distance` from the request.
    Play { entry: usize, distance: f64 },
    /// Plan between entries, starting from the nearest, `entry`.
    Plan { entry: usize, distance: f64 },
    /// Refuse (FAULT_NO_TRAJECTORY) with the reason.
    Refuse(Detail),
}

/// The one decision of the library at run time: the nearest entry of the request's motion that
/// clears its obstacles (`Library::select_with_distance`) is played within `play_within`,
/// planned from between `play_within` and `reach` (played as it is without replanning), and
/// beyond `reach` the request is refused with the nearest distance. Allocates nothing.
pub fn decide(library: &Library, q: &RequestQuery, opts: &PlayOptions) -> Decision {
    let query = q.query();
    let Some((entry, d)) = library.select_with_distance(&query) else {
        let any = library.index.entries.iter().any(|e| e.motion == q.motion);
        return Decision::Refuse(Detail::NoEntryForMotion {
            motion: q.motion,
            with_obstacles: any,
        });
    };
    let i = entry_index(library, entry);
    if d > opts.reach {
        return Decision::Refuse(Detail::TooFarFromLibrary {
            motion: q.motion,
            nearest: i as u32,
            distance: d,
            limit: opts.reach,
        });
    }
    if d <= opts.play_within || opts.replan.is_none() {
        Decision::Play {
            entry: i,
            distance: d,
        }
    } else {
        Decision::Plan {
            entry: i,
            distance: d,
        }
    }
}

fn entry_index(library: &Library, entry: &Entry) -> usize {
    library
        .index
        .entries
        .iter()
        .position(|e| std::ptr::eq(e, entry))
        .unwrap_or(0)
}

/// Why a replan gave nothing to play.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{}", self.reason())]
pub enum ReplanError {
    Setup,
    Infeasible,
    Checker,
    Invalid,
    Playable,
}

impl ReplanError {
    /// The reason as the controller's reply carries it.
    pub fn reason(self) -> &'static str {
        match self {
            ReplanError::Setup => "the planner refused the task",
            ReplanError::Infeasible => "DE found no feasible design near the entries",
            ReplanError::Checker => "the independent checker refused the plan",
            ReplanError::Invalid => {
                "the plan breaks a rule of trajectory files (Trajectory::validate)"
            }
            ReplanError::Playable => "the plan is outside the robot's joint limits",
        }
    }
}

/// The warm start of a replan: the nearest entry's design and aim, or, when the request lies
/// between it and another entry of the same motion, takeoff and design layout (the projection of
/// the request on the segment between the two falls inside it), the design and the aim
/// interpolated between the two at that point. The entries are the nearest ones by [`distance`].
/// The aim is what the entries' refinement against the closed loop learnt (`Entry::aim`): a
/// request between two entries that had to aim past their targets to land aims as they do.
pub fn warm_start_centre(library: &Library, q: &RequestQuery, nearest: usize) -> (Vec<f64>, Aim) {
    let entries = &library.index.entries;
    let a = &entries[nearest];
    let query = q.query();
    let coords = |e: &Entry| {
        [
            e.dx_m / super::select::TRAVEL_SCALE_M,
            e.dy_m / super::select::TRAVEL_SCALE_M,
            e.dz_m / super::select::DZ_SCALE_M,
            e.rotation_deg / super::select::ROTATION_SCALE_DEG,
        ]
    };
    let r = [
        q.dx_m / super::select::TRAVEL_SCALE_M,
        q.dy_m / super::select::TRAVEL_SCALE_M,
        q.dz_m / super::select::DZ_SCALE_M,
        q.rotation_deg / super::select::ROTATION_SCALE_DEG,
    ];
    let ca = coords(a);
    let mut best: Option<(f64, f64, &Entry)> = None;
    for b in entries {
        if std::ptr::eq(a, b)
            || b.motion != a.motion
            || b.takeoff != a.takeoff
            || b.design_names != a.design_names
            || !super::select::obstacles_compatible(&query, b)
        {
            continue;
        }
        let cb = coords(b);
        let ab: Vec<f64> = (0..4).map(|k| cb[k] - ca[k]).collect();
        let len2: f64 = ab.iter().map(|v| v * v).sum();
        if len2 <= DISTANCE_TIE {
            continue;
        }
        let t = (0..4).map(|k| (r[k] - ca[k]) * ab[k]).sum::<f64>() / len2;
        if !(0.0..=1.0).contains(&t) {
            continue;
        }
        let d = distance(&query, b);
        if best.is_none_or(|(bd, _, _)| d < bd) {
            best = Some((d, t, b));
        }
    }
    let aim_a = a.aim.unwrap_or_default();
    let Some((_, t, b)) = best else {
        return (a.design.clone(), aim_a);
    };
    let lerp = |x: f64, y: f64| x + t * (y - x);
    let aim_b = b.aim.unwrap_or_default();
    let design = a
        .design
        .iter()
        .zip(&b.design)
        .map(|(&x, &y)| lerp(x, y))
        .collect();
    let aim = Aim {
        travel_m: lerp(aim_a.travel_m, aim_b.travel_m),
        rotation_rad: lerp(aim_a.rotation_rad, aim_b.rotation_rad),
    };
    (design, aim)
}

/// A trajectory planned for one request, ready to play (checked, compensated).
#[derive(Clone, Debug)]
pub struct PlannedTrajectory {
    pub trajectory: Trajectory,
    /// `planned:` and the task's name (`spec::task_name`).
    pub name: String,
    /// The entry it was warm-started from, and the request's distance from it.
    pub nearest: usize,
    pub distance: f64,
    /// Wall time of the replan (DE, checker, compensation, check), s.
    pub plan_s: f64,
    pub evaluations: u64,
}

/// Plans `q` on `robot` near library entry `nearest`: DE with `settings`, warm-started at
/// [`warm_start_centre`] (Latin hypercube around it), on `pool`; the design is then generated,
/// checked by the independent checker (`planner::checker`) and by the rules of a trajectory file
/// (`Trajectory::validate`), compensated like the entries
/// (`compensate`) and checked against the joint limits as the controller checks every trajectory
/// (`controller::fsm::check_playable`).
pub fn replan(
    robot: &RobotDescription,
    library: &Library,
    q: &RequestQuery,
    nearest: usize,
    settings: &ReplanSettings,
    compensate: bool,
    pool: &rayon::ThreadPool,
) -> Result<PlannedTrajectory, ReplanError> {
    let start = Instant::now();
    let entry = &library.index.entries[nearest];
    let (centre, aim) = warm_start_centre(library, q, nearest);
    let problem = JumpProblem::new(robot, &q.task(entry.takeoff))
        .map_err(|_| ReplanError::Setup)?
        .with_aim(aim);
    let de = settings.de_settings(centre);
    let result = pool.install(|| optimize(&problem, &de));
    if !result.best_eval.is_feasible() {
        return Err(ReplanError::Infeasible);
    }
    let mut traj = problem
        .trajectory(&result.best_x, result.best_eval.energy_j)
        .ok_or(ReplanError::Infeasible)?;
    if !crate::planner::checker::check(&traj, robot).passed() {
        return Err(ReplanError::Checker);
    }
    // What a trajectory file must be to load (`Trajectory::load`), so that the node plays
    // nothing it would refuse from a file: measured, the checker passes a front flip whose
    // ab/ad angle steps by 0.11 rad between two frames, which the file's rules refuse.
    traj.validate("the plan for the request")
        .map_err(|_| ReplanError::Invalid)?;
    if compensate {
        compensate_feed_forward(&mut traj, robot);
    }
    crate::controller::fsm::check_playable(&traj, &JointBounds::from_robot(robot))
        .map_err(|_| ReplanError::Playable)?;
    Ok(PlannedTrajectory {
        name: format!("planned:{}", super::spec::task_name(&traj.task)),
        trajectory: traj,
        nearest,
        distance: distance(&q.query(), entry),
        plan_s: start.elapsed().as_secs_f64(),
        evaluations: result.evaluations,
    })
}

/// What the worker answers about request `request_number`.
#[derive(Debug)]
pub enum Answer {
    /// Play entry `entry`; `why` is set when planning failed and the nearest entry is played.
    Entry {
        request_number: i64,
        entry: usize,
        distance: f64,
        why: Option<&'static str>,
    },
    /// Planning started (the plan follows as `Planned`, or `Entry` with `why` if it fails).
    Planning {
        request_number: i64,
        nearest: usize,
        distance: f64,
    },
    Planned {
        request_number: i64,
        plan: Box<PlannedTrajectory>,
    },
    Refused {
        request_number: i64,
        code: FaultCode,
        detail: Detail,
    },
}

impl Answer {
    pub fn request_number(&self) -> i64 {
        match self {
            Answer::Entry { request_number, .. }
            | Answer::Planning { request_number, .. }
            | Answer::Planned { request_number, .. }
            | Answer::Refused { request_number, .. } => *request_number,
        }
    }
}

/// What the tick hands the worker.
pub enum Job {
    Choose {
        request_number: i64,
        query: RequestQuery,
    },
    /// A planned trajectory the controller no longer plays: dropped (freed) here, not in the tick.
    Recycle(Box<PlannedTrajectory>),
}

/// Requests in flight to the worker (the controller has at most one pending, plus recycled
/// plans).
const JOB_QUEUE: usize = 8;
/// Answers waiting for the tick (at most three per request: planning, planned, and a late one).
const ANSWER_QUEUE: usize = 16;

/// The controller's end of the library's worker thread. Dropping it ends the thread once its
/// current job is done.
pub struct LibraryWorker {
    jobs: SyncSender<Job>,
    answers: Receiver<Answer>,
}

impl LibraryWorker {
    /// Starts the worker for `library` (a copy of the index; the trajectories stay with the
    /// controller) planning for `robot` with `opts`.
    pub fn spawn(
        library: Library,
        robot: RobotDescription,
        opts: PlayOptions,
        compensate: bool,
    ) -> Result<Self, LibraryError> {
        let (jobs, job_rx) = mpsc::sync_channel::<Job>(JOB_QUEUE);
        let (answer_tx, answers) = mpsc::sync_channel::<Answer>(ANSWER_QUEUE);
        let threads = opts.replan.as_ref().map_or(1, |r| r.threads.max(1));
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("replan-{i}"))
            .build()
            .map_err(|e| LibraryError::ThreadPool(e.to_string()))?;
        std::thread::Builder::new()
            .name("library-worker".into())
            .spawn(move || {
                while let Ok(job) = job_rx.recv() {
                    let Job::Choose {
                        request_number,
                        query,
                    } = job
                    else {
                        continue;
                    };
                    let mut send = |a: Answer| answer_tx.send(a).is_ok();
                    let ctx = (&library, &robot, &opts, compensate, &pool);
                    // A panic in the planner must not leave the request pending for ever: it is
                    // refused, and the worker takes the next one.
                    let chosen = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        choose(ctx, request_number, &query, &mut send)
                    }));
                    let alive = match chosen {
                        Ok(alive) => alive,
                        Err(_) => answer_tx
                            .send(Answer::Refused {
                                request_number,
                                code: FaultCode::Internal,
                                detail: Detail::LibraryUnavailable,
                            })
                            .is_ok(),
                    };
                    // The controller is gone: so is the worker.
                    if !alive {
                        return;
                    }
                }
            })
            .map_err(|e| LibraryError::ThreadPool(e.to_string()))?;
        Ok(Self { jobs, answers })
    }

    /// Hands a request to the worker; false when its queue is full or it is gone. Never waits.
    pub fn submit(&self, request_number: i64, query: RequestQuery) -> bool {
        self.jobs
            .try_send(Job::Choose {
                request_number,
                query,
            })
            .is_ok()
    }

    /// The next answer, if one is ready. Never waits.
    pub fn poll(&self) -> Option<Answer> {
        self.answers.try_recv().ok()
    }

    /// Gives a plan back to the worker to free; returns it if the queue is full (the caller
    /// keeps it rather than freeing it in the tick).
    pub fn recycle(&self, plan: Box<PlannedTrajectory>) -> Option<Box<PlannedTrajectory>> {
        match self.jobs.try_send(Job::Recycle(plan)) {
            Ok(()) => None,
            Err(
                TrySendError::Full(Job::Recycle(p)) | TrySendError::Disconnected(Job::Recycle(p)),
            ) => Some(p),
            Err(_) => None,
        }
    }
}

/// What the worker works with: the index, the robot, the options, whether to compensate, the
/// planner's pool.
type WorkerCtx<'a> = (
    &'a Library,
    &'a RobotDescription,
    &'a PlayOptions,
    bool,
    &'a rayon::ThreadPool,
);

/// Sends the worker's answers to one request, in order (`send` false: the controller is gone;
/// then this returns false).
fn choose(
    (library, robot, opts, compensate, pool): WorkerCtx<'_>,
    request_number: i64,
    q: &RequestQuery,
    send: &mut dyn FnMut(Answer) -> bool,
) -> bool {
    match decide(library, q, opts) {
        Decision::Refuse(detail) => send(Answer::Refused {
            request_number,
            code: FaultCode::NoTrajectory,
            detail,
        }),
        Decision::Play { entry, distance } => send(Answer::Entry {
            request_number,
            entry,
            distance,
            why: None,
        }),
        Decision::Plan { entry, distance } => {
            let settings = opts.replan.clone().unwrap_or_default();
            // The controller hears of the planning before it starts, so that it says so.
            if !send(Answer::Planning {
                request_number,
                nearest: entry,
                distance,
            }) {
                return false;
            }
            send(
                match replan(robot, library, q, entry, &settings, compensate, pool) {
                    Ok(plan) => Answer::Planned {
                        request_number,
                        plan: Box::new(plan),
                    },
                    Err(e) => Answer::Entry {
                        request_number,
                        entry,
                        distance,
                        why: Some(e.reason()),
                    },
                },
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::RequestObstacle;

    fn front(dx: f64) -> JumpRequest {
        let mut r = JumpRequest::new(1, RequestMotion::FrontJump);
        r.target_dx_m = dx;
        r
    }

    #[test]
    fn the_wire_motions_map_to_the_planners() {
        let q = RequestQuery::of(&front(0.3)).unwrap();
        assert_eq!(
            (q.motion, q.dx_m, q.rotation_deg),
            (MotionKind::FrontJump, 0.3, 0.0)
        );
        assert_eq!(
            RequestQuery::of(&front(-0.2)).unwrap().motion,
            MotionKind::RearJump
        );
        let mut flip = front(0.0);
        flip.target_pitch_rad = std::f64::consts::TAU;
        let q = RequestQuery::of(&flip).unwrap();
        assert_eq!(q.motion, MotionKind::FrontFlip);
        assert!((q.rotation_deg - 360.0).abs() < 1e-9);
        assert_eq!(
            q.dx_m, DEFAULT_FLIP_TRAVEL_M,
            "a flip's 0 travel is the default"
        );
        // Upstream's control_mode 9: no targets, the default back flip.
        let q = RequestQuery::of(&JumpRequest::new(1, RequestMotion::BackFlip)).unwrap();
        assert_eq!(q.motion, MotionKind::BackFlip);
        assert_eq!((q.dx_m, q.rotation_deg), (-DEFAULT_FLIP_TRAVEL_M, 360.0));
        let mut bf = JumpRequest::new(1, RequestMotion::BackFlip);
        bf.target_pitch_rad = -std::f64::consts::TAU;
        bf.target_dx_m = -0.3;
        let q = RequestQuery::of(&bf).unwrap();
        assert!((q.rotation_deg - 360.0).abs() < 1e-9 && q.dx_m == -0.3);
        let mut side = JumpRequest::new(1, RequestMotion::SideJump);
        side.target_dy_m = -0.25;
        let q = RequestQuery::of(&side).unwrap();
        assert_eq!(
            (q.motion, q.dx_m, q.dy_m),
            (MotionKind::RightJump, 0.0, -0.25)
        );
        let mut spin = JumpRequest::new(1, RequestMotion::SpinJump);
        spin.target_yaw_rad = -std::f64::consts::FRAC_PI_2;
        let q = RequestQuery::of(&spin).unwrap();
        assert_eq!(q.motion, MotionKind::YawSpin);
        assert!((q.rotation_deg + 90.0).abs() < 1e-9);
        let q = RequestQuery::of(&JumpRequest::new(1, RequestMotion::SpinJump)).unwrap();
        assert_eq!(q.rotation_deg, 180.0, "the spin's default half turn");
    }

    #[test]
    fn requests_that_are_no_query_are_refused_naming_the_field() {
        let reason = |r: &JumpRequest| match RequestQuery::of(r) {
            Err(Detail::InvalidRequest { reason }) => reason,
            other => panic!("{other:?}"),
        };
        let mut diagonal = front(0.3);
        diagonal.target_dy_m = 0.1;
        assert!(reason(&diagonal).contains("target_dy_m"));
        let mut turning = front(0.3);
        turning.target_yaw_rad = 0.3;
        assert!(reason(&turning).contains("target_yaw_rad"));
        let mut backwards = front(0.0);
        backwards.target_pitch_rad = -4.0;
        assert!(reason(&backwards).contains("MOTION_BACK_FLIP"));
        let mut spin = JumpRequest::new(1, RequestMotion::SpinJump);
        spin.num_obstacles = 1;
        spin.obstacles[0].length_m = 0.1;
        assert!(reason(&spin).contains("num_obstacles"));
        assert!(reason(&JumpRequest::new(1, RequestMotion::Loaded)).contains("four jump motions"));
        let mut flat = front(0.3);
        flat.num_obstacles = 1;
        assert!(reason(&flat).contains("obstacle_length_m"));
    }

    #[test]
    fn boxes_become_bands_across_the_travel_axis() {
        let mut r = front(0.5);
        r.num_obstacles = 1;
        r.obstacles[0] = RequestObstacle {
            x_m: 0.25,
            y_m: 0.3,
            length_m: 0.05,
            width_m: 1.0,
            height_m: 0.1,
        };
        let q = RequestQuery::of(&r).unwrap();
        let o = q.query().ground_obstacles[0];
        assert_eq!(q.query().ground_obstacles.len(), 1);
        assert!((o.start_m - 0.225).abs() < 1e-12 && (o.end_m - 0.275).abs() < 1e-12);
        assert_eq!((o.height_m, o.margin_m), (0.1, DEFAULT_OBSTACLE_MARGIN_M));
        let mut side = JumpRequest::new(1, RequestMotion::SideJump);
        side.target_dy_m = 0.4;
        side.num_obstacles = 1;
        side.obstacles[0] = RequestObstacle {
            y_m: 0.2,
            width_m: 0.02,
            height_m: 0.05,
            ..RequestObstacle::default()
        };
        let o = RequestQuery::of(&side).unwrap().ground_obstacles[0];
        assert!((o.start_m - 0.19).abs() < 1e-12 && (o.end_m - 0.21).abs() < 1e-12);
    }

    #[test]
    fn the_decision_plays_plans_or_refuses_by_distance() {
        // Synthetic front jumps every 0.01 m from 0 to 0.09 m.
        let lib = Library::synthetic(90);
        let opts = PlayOptions::default();
        let q = |dx| RequestQuery::of(&front(dx)).unwrap();
        let Decision::Play { entry, distance } = decide(&lib, &q(0.05), &opts) else {
            panic!()
        };
        assert!(distance < 1e-9);
        assert_eq!(lib.index.entries[entry].dx_m, 0.05);
        let d = decide(&lib, &q(0.2), &opts);
        assert!(
            matches!(d, Decision::Plan { distance, .. } if (distance - 1.1).abs() < 1e-9),
            "{d:?}"
        );
        let no_replan = PlayOptions {
            replan: None,
            ..PlayOptions::default()
        };
        assert!(matches!(
            decide(&lib, &q(0.2), &no_replan),
            Decision::Play { .. }
        ));
        match decide(&lib, &q(0.5), &opts) {
            Decision::Refuse(Detail::TooFarFromLibrary {
                distance, limit, ..
            }) => assert!((distance - 4.1).abs() < 1e-9 && limit == DEFAULT_REACH),
            d => panic!("{d:?}"),
        }
        let empty = Library::synthetic(0);
        assert_eq!(
            decide(&empty, &q(0.1), &opts),
            Decision::Refuse(Detail::NoEntryForMotion {
                motion: MotionKind::FrontJump,
                with_obstacles: false
            })
        );
        // Every synthetic front jump clears a box at 0.28-0.30 m, none one at 0.5 m.
        let mut r = front(0.05);
        r.num_obstacles = 1;
        r.obstacles[0] = RequestObstacle {
            x_m: 0.5,
            length_m: 0.02,
            width_m: 1.0,
            height_m: 0.05,
            ..RequestObstacle::default()
        };
        assert_eq!(
            decide(&lib, &RequestQuery::of(&r).unwrap(), &opts),
            Decision::Refuse(Detail::NoEntryForMotion {
                motion: MotionKind::FrontJump,
                with_obstacles: true
            })
        );
    }

    #[test]
    fn the_warm_start_interpolates_between_the_entries_around_the_request() {
        let mut lib = Library::synthetic(27);
        // Front jumps at 0, 0.01 and 0.02 m, with designs 0, 10, 20 (one variable).
        for e in lib.index.entries.iter_mut() {
            e.design = vec![1000.0 * e.dx_m];
            e.design_names = vec!["x".into()];
        }
        let q = RequestQuery::of(&front(0.013)).unwrap();
        let (nearest, _) = lib.select_with_distance(&q.query()).unwrap();
        let i = entry_index(&lib, nearest);
        assert_eq!(lib.index.entries[i].dx_m, 0.01);
        let (c, aim) = warm_start_centre(&lib, &q, i);
        assert!((c[0] - 13.0).abs() < 1e-9, "{c:?}");
        // No entry was aimed: neither is the replan.
        assert!(aim.is_zero(), "{aim:?}");
        // Beyond the last entry: the nearest's design.
        let q = RequestQuery::of(&front(0.03)).unwrap();
        let (nearest, _) = lib.select_with_distance(&q.query()).unwrap();
        let i = entry_index(&lib, nearest);
        assert_eq!(warm_start_centre(&lib, &q, i).0, vec![20.0]);
    }

    #[test]
    fn the_warm_start_aims_as_the_entries_around_the_request() {
        let mut lib = Library::synthetic(27);
        // Front jumps at 0, 0.01 and 0.02 m aimed 0, 10 and 20 mm long and 0, -0.1, -0.2 rad.
        for e in lib.index.entries.iter_mut() {
            e.design = vec![0.0];
            e.design_names = vec!["x".into()];
            e.aim = Some(Aim {
                travel_m: e.dx_m,
                rotation_rad: -10.0 * e.dx_m,
            });
        }
        let q = RequestQuery::of(&front(0.013)).unwrap();
        let (nearest, _) = lib.select_with_distance(&q.query()).unwrap();
        let (_, aim) = warm_start_centre(&lib, &q, entry_index(&lib, nearest));
        assert!((aim.travel_m - 0.013).abs() < 1e-12, "{aim:?}");
        assert!((aim.rotation_rad + 0.13).abs() < 1e-12, "{aim:?}");
        // Beyond the last entry: the nearest's aim.
        let q = RequestQuery::of(&front(0.03)).unwrap();
        let (nearest, _) = lib.select_with_distance(&q.query()).unwrap();
        let (_, aim) = warm_start_centre(&lib, &q, entry_index(&lib, nearest));
        assert!((aim.travel_m - 0.02).abs() < 1e-12, "{aim:?}");
    }
}
