//! The flags of a jump task, declared once: [`TargetArgs`] (the motion, its targets and the
//! obstacles: what a task and a library request both name) is flattened into `select`, and
//! [`TaskArgs`] (the targets, the rest of a task, or the whole task as a file) into `plan`. One
//! help text per flag, with its unit and default.
use anyhow::{bail, Context};
use cheetah_jump::cli::FloatRange;
use cheetah_jump::planner::task::{MotionKind, Obstacle, Takeoff, Task, GROUND_FRICTION_RANGE};
use clap::Args;
use std::path::{Path, PathBuf};

/// Any finite number: the task's validation (`Task::resolve`) checks the range and names the flag.
const FINITE_M: FloatRange = FloatRange::finite("m");
const FINITE_DEG: FloatRange = FloatRange::finite("deg");
/// A task's ground friction coefficient (`planner::task::GROUND_FRICTION_RANGE`).
const FRICTION: FloatRange = FloatRange::closed(
    GROUND_FRICTION_RANGE.0,
    GROUND_FRICTION_RANGE.1,
    "(Coulomb coefficient)",
);

/// The motion, its touchdown targets and the obstacles.
#[derive(Args)]
pub struct TargetArgs {
    /// Motion: front-jump rear-jump left-jump right-jump yaw-spin front-flip back-flip left-flip
    /// right-flip (`plan`: required unless --task is given).
    #[arg(long, value_name = "KIND")]
    pub motion: Option<MotionKind>,
    /// CoM displacement along x at touchdown, m [default: 0; flips: -0.2 back, +0.2 front].
    #[arg(long, value_name = "M", allow_negative_numbers = true, value_parser = FINITE_M)]
    pub dx: Option<f64>,
    /// CoM displacement along y at touchdown (left is +y), m [default: 0; flips: +0.2 left, -0.2
    /// right].
    #[arg(long, value_name = "M", allow_negative_numbers = true, value_parser = FINITE_M)]
    pub dy: Option<f64>,
    /// Landing ground height relative to the start ground (a desk: > 0), m [default: 0].
    #[arg(long, value_name = "M", allow_negative_numbers = true, value_parser = FINITE_M)]
    pub dz: Option<f64>,
    /// Rotation about the motion's axis at touchdown, deg, in the motion's own sense
    /// [default: 360 for flips, 180 for yaw-spin, 0 for jumps].
    #[arg(long, value_name = "DEG", allow_negative_numbers = true, value_parser = FINITE_DEG)]
    pub rotation: Option<f64>,
    /// A box on the ground the jump must clear, repeatable: start=M,end=M,height=M[,margin=M]
    /// (along the travel axis from the start CoM; margin default 0.02 m); `select`: only entries
    /// planned over a box covering it qualify.
    #[arg(
        long = "ground-obstacle",
        value_name = "SPEC",
        allow_negative_numbers = true
    )]
    pub ground_obstacles: Vec<Obstacle>,
    /// The top bar of a window the jump must pass under, repeatable:
    /// start=M,end=M,height=M[,margin=M] (height: the lower edge of the bar above the floor;
    /// margin default 0.02 m).
    #[arg(
        long = "aerial-obstacle",
        value_name = "SPEC",
        allow_negative_numbers = true
    )]
    pub aerial_obstacles: Vec<Obstacle>,
}

impl TargetArgs {
    /// The task of `motion` with these targets and obstacles, every other field at its default.
    pub fn task(&self, motion: MotionKind) -> Task {
        Task::with_targets(
            motion,
            [self.dx, self.dy, self.dz, self.rotation],
            &self.ground_obstacles,
            &self.aerial_obstacles,
        )
    }
}

/// A whole task: the targets and the rest of the task's fields as flags, or a task file.
#[derive(Args)]
pub struct TaskArgs {
    #[command(flatten)]
    pub target: TargetArgs,
    /// Where the landing platform (dz != 0) begins along the travel axis, m [default: half way].
    #[arg(long, value_name = "M", allow_negative_numbers = true, value_parser = FINITE_M)]
    pub platform_edge: Option<f64>,
    /// CoM height of the start crouch, m [default: chosen by the planner within 0.4 to 0.7 of the
    /// leg length l2 + l3].
    #[arg(long, value_name = "M", value_parser = FINITE_M)]
    pub start_height: Option<f64>,
    /// Which feet push until takeoff: last-pair (the paper's four-feet then two-feet phases) or
    /// all-feet (one four-feet push, pitch or roll controlled to the takeoff) [default: jumps
    /// all-feet, then last-pair if all-feet finds no feasible design; flips: last-pair; yaw-spin:
    /// all-feet].
    #[arg(long, value_name = "FEET")]
    pub takeoff: Option<Takeoff>,
    /// Coulomb friction coefficient of the ground the jump is for; the contact forces stay inside
    /// 0.8 of it [default: the --world's ground friction, else 0.5].
    #[arg(long, value_name = "MU", value_parser = FRICTION)]
    pub friction: Option<f64>,
    /// The whole task as a YAML or JSON file (docs/task-format.md); excludes the task flags.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["motion", "dx", "dy", "dz", "rotation", "platform_edge", "start_height", "takeoff", "friction", "ground_obstacles", "aerial_obstacles"])]
    pub task: Option<PathBuf>,
}

impl TaskArgs {
    /// The task of the flags or of --task FILE.
    pub fn task(&self) -> anyhow::Result<Task> {
        if let Some(p) = &self.task {
            return load_task(p);
        }
        let Some(motion) = self.target.motion else {
            bail!("give --motion KIND or --task FILE");
        };
        let mut t = self.target.task(motion);
        t.platform_edge_m = self.platform_edge;
        t.start_height_m = self.start_height;
        t.takeoff = self.takeoff;
        t.ground_friction = self.friction;
        Ok(t)
    }

    /// Where the task's field `field` came from, for an error: the task file, or the flag.
    pub fn origin(&self, field: &str) -> String {
        match &self.task {
            Some(p) => p.display().to_string(),
            None => field_flag(field).to_string(),
        }
    }
}

/// The flag of a task's field (`TaskError::field`).
pub fn field_flag(field: &str) -> &str {
    match field {
        "dx_m" => "--dx",
        "dy_m" => "--dy",
        "dz_m" => "--dz",
        "rotation_deg" => "--rotation",
        "platform_edge_m" => "--platform-edge",
        "start_height_m" => "--start-height",
        "takeoff" => "--takeoff",
        "ground_friction" => "--friction",
        f if f.starts_with("ground_obstacles") => "--ground-obstacle",
        f if f.starts_with("aerial_obstacles") => "--aerial-obstacle",
        _ => "--task",
    }
}

/// A task file: JSON by its extension, else YAML.
fn load_task(path: &Path) -> anyhow::Result<Task> {
    let is_json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    if is_json {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        serde_json::from_str(&text).with_context(|| format!("{}: invalid task", path.display()))
    } else {
        Ok(cheetah_jump::yaml::load(path)?)
    }
}
