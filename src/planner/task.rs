//! A jump task: the motion kind, the target displacement and rotation, the start crouch and the
//! obstacles, as a YAML/JSON value or CLI flags, with validation that names the offending field.
//! The format is documented in `docs/task-format.md`.
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The motions of the paper (section II-B and the experiments).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MotionKind {
    FrontJump,
    RearJump,
    LeftJump,
    RightJump,
    YawSpin,
    FrontFlip,
    BackFlip,
    LeftFlip,
    RightFlip,
}

/// The plane (or axis) of a motion, which fixes how the legs are paired.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MotionPlane {
    /// x-z plane, rotation about y (pitch); legs paired front (0, 1) / rear (2, 3).
    Sagittal,
    /// y-z plane, rotation about x (roll); legs paired right (0, 2) / left (1, 3).
    Lateral,
    /// Vertical jump with a rotation about z; all four legs act together.
    Yaw,
}

impl MotionPlane {
    /// The world axis the motion travels along (0 = x, 1 = y); None for the spin, which does not
    /// travel.
    pub fn travel_axis(self) -> Option<usize> {
        match self {
            MotionPlane::Sagittal => Some(0),
            MotionPlane::Lateral => Some(1),
            MotionPlane::Yaw => None,
        }
    }

    /// The unit axis the planar angle turns about, in the sense it increases: pitch about +y,
    /// roll about -x (so that a left flip is positive), yaw about +z. The same in the trunk frame
    /// and, at the start pose, in the world.
    pub fn rotation_axis(self) -> [f64; 3] {
        match self {
            MotionPlane::Sagittal => [0.0, 1.0, 0.0],
            MotionPlane::Lateral => [-1.0, 0.0, 0.0],
            MotionPlane::Yaw => [0.0, 0.0, 1.0],
        }
    }

    /// The trunk axis [`Self::rotation_axis`] lies along: 0 x, 1 y, 2 z.
    pub fn rotation_axis_index(self) -> usize {
        match self {
            MotionPlane::Sagittal => 1,
            MotionPlane::Lateral => 0,
            MotionPlane::Yaw => 2,
        }
    }
}

impl MotionKind {
    pub const ALL: [MotionKind; 9] = [
        MotionKind::FrontJump,
        MotionKind::RearJump,
        MotionKind::LeftJump,
        MotionKind::RightJump,
        MotionKind::YawSpin,
        MotionKind::FrontFlip,
        MotionKind::BackFlip,
        MotionKind::LeftFlip,
        MotionKind::RightFlip,
    ];

    pub fn name(self) -> &'static str {
        match self {
            MotionKind::FrontJump => "front-jump",
            MotionKind::RearJump => "rear-jump",
            MotionKind::LeftJump => "left-jump",
            MotionKind::RightJump => "right-jump",
            MotionKind::YawSpin => "yaw-spin",
            MotionKind::FrontFlip => "front-flip",
            MotionKind::BackFlip => "back-flip",
            MotionKind::LeftFlip => "left-flip",
            MotionKind::RightFlip => "right-flip",
        }
    }

    pub fn plane(self) -> MotionPlane {
        match self {
            MotionKind::FrontJump
            | MotionKind::RearJump
            | MotionKind::FrontFlip
            | MotionKind::BackFlip => MotionPlane::Sagittal,
            MotionKind::LeftJump
            | MotionKind::RightJump
            | MotionKind::LeftFlip
            | MotionKind::RightFlip => MotionPlane::Lateral,
            MotionKind::YawSpin => MotionPlane::Yaw,
        }
    }

    pub fn is_flip(self) -> bool {
        matches!(
            self,
            MotionKind::FrontFlip
                | MotionKind::BackFlip
                | MotionKind::LeftFlip
                | MotionKind::RightFlip
        )
    }

    /// +1 if the motion travels along +x (sagittal) or +y (lateral), -1 otherwise; 0 for the spin.
    pub fn travel_sign(self) -> f64 {
        match self {
            MotionKind::FrontJump
            | MotionKind::FrontFlip
            | MotionKind::LeftJump
            | MotionKind::LeftFlip => 1.0,
            MotionKind::RearJump
            | MotionKind::BackFlip
            | MotionKind::RightJump
            | MotionKind::RightFlip => -1.0,
            MotionKind::YawSpin => 0.0,
        }
    }

    /// The rotation (about the motion's axis, in the planner's planar angle, see
    /// `docs/formulation.md`) that a positive `rotation_deg` of this motion asks for: +1 or -1.
    /// Front flip: nose down (+pitch); back flip: nose up (-pitch); left flip: over the left feet
    /// (-roll); right flip: over the right feet (+roll); spin: counter-clockwise seen from above.
    pub fn rotation_sign(self) -> f64 {
        // The planar angle is pitch for sagittal motions and minus roll for lateral ones (it turns
        // about e_z x e_travel, see docs/formulation.md): left flip = roll -360 = planar +360.
        match self {
            MotionKind::BackFlip | MotionKind::RightFlip => -1.0,
            _ => 1.0,
        }
    }

    /// Default rotation, deg: a full turn for the flips, half a turn for the spin, none for jumps.
    pub fn default_rotation_deg(self) -> f64 {
        if self.is_flip() {
            360.0
        } else if self == MotionKind::YawSpin {
            180.0
        } else {
            0.0
        }
    }
}

impl fmt::Display for MotionKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown motion name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown motion `{0}` (expected one of front-jump rear-jump left-jump right-jump yaw-spin \
     front-flip back-flip left-flip right-flip)"
)]
pub struct UnknownMotion(pub String);

impl FromStr for MotionKind {
    type Err = UnknownMotion;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        MotionKind::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| UnknownMotion(s.to_string()))
    }
}

/// The takeoff of a trajectory file or library index written before it recorded one: the jumps
/// took off from the last pair then.
pub(crate) fn takeoff_of_older_files() -> Takeoff {
    Takeoff::LastPair
}

/// How the stance ends: which feet push until takeoff.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Takeoff {
    /// The paper's phases: four feet, then the last pair alone, then flight.
    LastPair,
    /// Four feet push until takeoff (no two-feet phase): the two contact lines control the pitch
    /// (or roll) up to the takeoff, which one pair alone cannot. The yaw spin always takes off so.
    AllFeet,
}

impl Takeoff {
    pub fn name(self) -> &'static str {
        match self {
            Takeoff::LastPair => "last-pair",
            Takeoff::AllFeet => "all-feet",
        }
    }
}

impl fmt::Display for Takeoff {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Takeoff {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "last-pair" => Ok(Takeoff::LastPair),
            "all-feet" => Ok(Takeoff::AllFeet),
            _ => Err(format!(
                "unknown takeoff `{s}` (expected last-pair or all-feet)"
            )),
        }
    }
}

/// An obstacle, as a band along the motion's travel axis (x for sagittal motions, y for lateral
/// ones, measured in the world frame from the start position of the CoM).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// Start of the band along the travel axis, m.
    pub start_m: f64,
    /// End of the band, m (> start).
    pub end_m: f64,
    /// Ground obstacle: the top of the box above the floor; aerial obstacle: the lower edge of the
    /// bar above the floor, m.
    pub height_m: f64,
    /// Safety margin added on every side, m.
    #[serde(default = "default_margin")]
    pub margin_m: f64,
}

fn default_margin() -> f64 {
    DEFAULT_OBSTACLE_MARGIN_M
}

/// Default safety margin of an obstacle, m.
pub const DEFAULT_OBSTACLE_MARGIN_M: f64 = 0.02;

/// A bad `--ground-obstacle` / `--aerial-obstacle` value.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("obstacle `{text}`: {reason} (syntax: start=M,end=M,height=M[,margin=M], metres)")]
pub struct ObstacleSyntax {
    pub text: String,
    pub reason: String,
}

impl FromStr for Obstacle {
    type Err = ObstacleSyntax;
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let bad = |reason: String| ObstacleSyntax {
            text: text.to_string(),
            reason,
        };
        let (mut start, mut end, mut height, mut margin) = (None, None, None, None);
        for part in text.split(',') {
            let (k, v) = part
                .split_once('=')
                .ok_or_else(|| bad(format!("`{part}` is not key=value")))?;
            let v: f64 = match v.trim().parse() {
                Ok(x) if f64::is_finite(x) => x,
                _ => return Err(bad(format!("`{v}` is not a finite number"))),
            };
            let slot = match k.trim() {
                "start" => &mut start,
                "end" => &mut end,
                "height" => &mut height,
                "margin" => &mut margin,
                other => return Err(bad(format!("unknown key `{other}`"))),
            };
            if slot.replace(v).is_some() {
                return Err(bad(format!("`{}` given twice", k.trim())));
            }
        }
        Ok(Obstacle {
            start_m: start.ok_or_else(|| bad("missing `start`".into()))?,
            end_m: end.ok_or_else(|| bad("missing `end`".into()))?,
            height_m: height.ok_or_else(|| bad("missing `height`".into()))?,
            margin_m: margin.unwrap_or(DEFAULT_OBSTACLE_MARGIN_M),
        })
    }
}

/// A jump task as written in a task file (every field but `motion` optional).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Task {
    pub motion: MotionKind,
    /// Target displacement of the CoM at touchdown, world frame, m. `dz > 0` lands on a platform.
    #[serde(default)]
    pub dx_m: Option<f64>,
    #[serde(default)]
    pub dy_m: Option<f64>,
    #[serde(default)]
    pub dz_m: Option<f64>,
    /// Rotation about the motion's axis at touchdown, deg, in the motion's own sense (see
    /// [`MotionKind::rotation_sign`]); default: 360 for flips, 180 for the spin, 0 for jumps.
    #[serde(default)]
    pub rotation_deg: Option<f64>,
    /// Where a platform (`dz != 0`) begins along the travel axis, m; default half way between the
    /// start and the landing position.
    #[serde(default)]
    pub platform_edge_m: Option<f64>,
    /// CoM height of the start crouch above the floor, m; default: chosen by the planner (a
    /// design variable within 0.4 to 0.7 of the leg length l2 + l3).
    #[serde(default)]
    pub start_height_m: Option<f64>,
    /// Which feet push until takeoff; default: the first of [`Task::takeoffs`] (the planner tries
    /// the second only when the first finds no feasible design).
    #[serde(default)]
    pub takeoff: Option<Takeoff>,
    /// Coulomb friction coefficient of the ground the jump is for; default
    /// [`DEFAULT_GROUND_FRICTION`], the default world's. The planner keeps its contact forces
    /// inside the cone of [`FRICTION_MARGIN`] times this (`ResolvedTask::planning_friction`).
    #[serde(default)]
    pub ground_friction: Option<f64>,
    #[serde(default)]
    pub ground_obstacles: Vec<Obstacle>,
    #[serde(default)]
    pub aerial_obstacles: Vec<Obstacle>,
}

/// A task was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("task field `{field}`: {reason}")]
pub struct TaskError {
    pub field: String,
    pub reason: String,
}

fn task_err(field: &str, reason: impl Into<String>) -> TaskError {
    TaskError {
        field: field.to_string(),
        reason: reason.into(),
    }
}

/// Default landing displacement of the flips along their travel axis, m: a short hop in the
/// direction the body rotates over, as upstream's back flip (which lands about 0.3 m behind).
pub const DEFAULT_FLIP_TRAVEL_M: f64 = 0.2;

/// Largest displacement along the travel axis any task may ask for, m (the paper's robot jumps
/// well under a metre; beyond this the bounds of the design vector no longer hold).
pub const MAX_TRAVEL_M: f64 = 1.2;
/// Largest platform height (up or down), m.
pub const MAX_DZ_M: f64 = 0.5;
/// Ground friction coefficient of a task that names none: the default simulator world's and
/// upstream's simulator's (0.5).
pub const DEFAULT_GROUND_FRICTION: f64 = 0.5;
/// The planner's contact forces stay inside the cone of this fraction of the ground's friction
/// coefficient: the feedback in stance adds tangential force to the plan's, and a cone planned to
/// its edge slips at the end of the push (docs/formulation.md, section 7).
pub const FRICTION_MARGIN: f64 = 0.8;
/// Range of a task's ground friction coefficient.
pub const GROUND_FRICTION_RANGE: (f64, f64) = (0.1, 2.0);

fn default_ground_friction() -> f64 {
    DEFAULT_GROUND_FRICTION
}
/// Largest rotation about the motion's axis, deg.
pub const MAX_ROTATION_DEG: f64 = 400.0;
/// Tallest ground obstacle, m.
pub const MAX_GROUND_OBSTACLE_M: f64 = 0.4;

/// A validated task with every default filled in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResolvedTask {
    pub motion: MotionKind,
    pub dx_m: f64,
    pub dy_m: f64,
    pub dz_m: f64,
    pub rotation_deg: f64,
    pub platform_edge_m: f64,
    /// Fixed start crouch height, m; None: a design variable.
    pub start_height_m: Option<f64>,
    /// Which feet push until takeoff (files written before this field read as last-pair).
    #[serde(default = "takeoff_of_older_files")]
    pub takeoff: Takeoff,
    /// Friction coefficient of the ground (files written before this field read as the default,
    /// and are then checked against its cone).
    #[serde(default = "default_ground_friction")]
    pub ground_friction: f64,
    pub ground_obstacles: Vec<Obstacle>,
    pub aerial_obstacles: Vec<Obstacle>,
}

impl ResolvedTask {
    /// Lands on the ground it starts from with no obstacle: a task that can be played again from
    /// its landing (`verify --jumps`, the survey's second play).
    pub fn on_flat_ground(&self) -> bool {
        self.dz_m == 0.0 && self.ground_obstacles.is_empty() && self.aerial_obstacles.is_empty()
    }

    /// Displacement along the motion's travel axis, m (x for sagittal, y for lateral, 0 for the spin).
    pub fn travel_m(&self) -> f64 {
        match self.motion.plane() {
            MotionPlane::Sagittal => self.dx_m,
            MotionPlane::Lateral => self.dy_m,
            MotionPlane::Yaw => 0.0,
        }
    }

    /// The friction coefficient of the cone the planner's contact forces must stay in:
    /// [`FRICTION_MARGIN`] times the ground's.
    pub fn planning_friction(&self) -> f64 {
        FRICTION_MARGIN * self.ground_friction
    }
}

impl Task {
    /// The takeoffs the planner tries for this task, in order: the one it names, or for a jump
    /// that names none all-feet, then last-pair when all-feet finds no feasible design; flips and
    /// the spin have one takeoff each. All-feet first is what lands in the closed loop
    /// (docs/controller.md, "Which plans land": along x the all-feet plans land 20 of 20 of each
    /// jump, with the paper's last-pair first the rear jump 12 of 20; sideways, with the held
    /// feet and the touchdown capture level, 34 of 40, against 7 of 40 last-pair first: a push on
    /// one pair of feet in a line is an inverted pendulum in roll that the stance feedback does not
    /// hold).
    pub fn takeoffs(&self) -> &'static [Takeoff] {
        match self.takeoff {
            Some(Takeoff::LastPair) => &[Takeoff::LastPair],
            Some(Takeoff::AllFeet) => &[Takeoff::AllFeet],
            None if self.motion.is_flip() => &[Takeoff::LastPair],
            None if self.motion == MotionKind::YawSpin => &[Takeoff::AllFeet],
            None => &[Takeoff::AllFeet, Takeoff::LastPair],
        }
    }

    /// A task of `motion` with every other field at its default.
    pub fn new(motion: MotionKind) -> Self {
        Task {
            motion,
            dx_m: None,
            dy_m: None,
            dz_m: None,
            rotation_deg: None,
            platform_edge_m: None,
            start_height_m: None,
            takeoff: None,
            ground_friction: None,
            ground_obstacles: Vec::new(),
            aerial_obstacles: Vec::new(),
        }
    }

    /// A task of `motion` with these targets (`[dx_m, dy_m, dz_m, rotation_deg]`, None: the
    /// default) and obstacles, every other field at its default.
    pub fn with_targets(
        motion: MotionKind,
        [dx_m, dy_m, dz_m, rotation_deg]: [Option<f64>; 4],
        ground_obstacles: &[Obstacle],
        aerial_obstacles: &[Obstacle],
    ) -> Self {
        Task {
            dx_m,
            dy_m,
            dz_m,
            rotation_deg,
            ground_obstacles: ground_obstacles.to_vec(),
            aerial_obstacles: aerial_obstacles.to_vec(),
            ..Task::new(motion)
        }
    }

    /// The reference task of `motion` that issue 4's measurements use: a 0.3 m front jump, 0.2 m
    /// for the other jumps along their own direction, and the defaults for spins and flips.
    pub fn reference(motion: MotionKind) -> Self {
        let mut task = Task::new(motion);
        let distance_m = if motion == MotionKind::FrontJump {
            0.3
        } else {
            0.2
        };
        let travel_m = motion.travel_sign() * distance_m;
        match motion {
            MotionKind::FrontJump | MotionKind::RearJump => task.dx_m = Some(travel_m),
            MotionKind::LeftJump | MotionKind::RightJump => task.dy_m = Some(travel_m),
            _ => {}
        }
        task
    }

    /// Checks the task and fills the defaults. `leg_length_m` (l2 + l3) sets the default crouch and
    /// the admissible start heights.
    pub fn resolve(&self, leg_length_m: f64) -> Result<ResolvedTask, TaskError> {
        let m = self.motion;
        let finite = |field: &str, v: Option<f64>| -> Result<Option<f64>, TaskError> {
            match v {
                Some(x) if !x.is_finite() => {
                    Err(task_err(field, format!("must be finite, got {x}")))
                }
                other => Ok(other),
            }
        };
        let dx = finite("dx_m", self.dx_m)?;
        let dy = finite("dy_m", self.dy_m)?;
        let dz = finite("dz_m", self.dz_m)?.unwrap_or(0.0);
        let rot = finite("rotation_deg", self.rotation_deg)?.unwrap_or(m.default_rotation_deg());
        let edge = finite("platform_edge_m", self.platform_edge_m)?;
        let h0 = finite("start_height_m", self.start_height_m)?;
        let mu =
            finite("ground_friction", self.ground_friction)?.unwrap_or(DEFAULT_GROUND_FRICTION);
        let (mu_lo, mu_hi) = GROUND_FRICTION_RANGE;
        if !(mu_lo..=mu_hi).contains(&mu) {
            return Err(task_err(
                "ground_friction",
                format!("must lie in [{mu_lo}, {mu_hi}], got {mu}"),
            ));
        }
        if dz.abs() > MAX_DZ_M {
            return Err(task_err(
                "dz_m",
                format!("|dz| must be at most {MAX_DZ_M} m, got {dz}"),
            ));
        }
        if h0.is_some_and(|h0| !(0.3 * leg_length_m..=0.75 * leg_length_m).contains(&h0)) {
            return Err(task_err(
                "start_height_m",
                format!(
                    "must lie in [{:.3}, {:.3}] m (0.3 to 0.75 of the leg length), got {}",
                    0.3 * leg_length_m,
                    0.75 * leg_length_m,
                    h0.unwrap_or_default()
                ),
            ));
        }
        let default_travel = if m.is_flip() {
            DEFAULT_FLIP_TRAVEL_M
        } else {
            0.0
        };
        let (dx, dy) = match m.plane() {
            MotionPlane::Sagittal => {
                if dy.is_some_and(|v| v != 0.0) {
                    return Err(task_err(
                        "dy_m",
                        format!("must be 0 for {m} (a motion in the x-z plane)"),
                    ));
                }
                (dx.unwrap_or(m.travel_sign() * default_travel), 0.0)
            }
            MotionPlane::Lateral => {
                if dx.is_some_and(|v| v != 0.0) {
                    return Err(task_err(
                        "dx_m",
                        format!("must be 0 for {m} (a motion in the y-z plane)"),
                    ));
                }
                (0.0, dy.unwrap_or(m.travel_sign() * default_travel))
            }
            MotionPlane::Yaw => {
                for (f, v) in [("dx_m", dx), ("dy_m", dy)] {
                    if v.is_some_and(|v| v != 0.0) {
                        return Err(task_err(f, "must be 0 for yaw-spin (a jump in place)"));
                    }
                }
                (0.0, 0.0)
            }
        };
        let travel = match m.plane() {
            MotionPlane::Sagittal => dx,
            MotionPlane::Lateral => dy,
            MotionPlane::Yaw => 0.0,
        };
        let travel_field = if m.plane() == MotionPlane::Lateral {
            "dy_m"
        } else {
            "dx_m"
        };
        if travel.abs() > MAX_TRAVEL_M {
            return Err(task_err(
                travel_field,
                format!("|{travel}| m is more than the {MAX_TRAVEL_M} m the planner supports"),
            ));
        }
        // A jump that travels must travel its own way: a front jump with a negative dx is a rear jump.
        if !m.is_flip() && m.plane() != MotionPlane::Yaw && travel * m.travel_sign() < 0.0 {
            return Err(task_err(
                travel_field,
                format!(
                    "{m} travels {} the axis, got {travel} m",
                    if m.travel_sign() > 0.0 {
                        "along +"
                    } else {
                        "along -"
                    }
                ),
            ));
        }
        if m.is_flip() && rot <= 0.0 {
            return Err(task_err(
                "rotation_deg",
                format!("a flip must turn by a positive angle, got {rot}"),
            ));
        }
        if rot.abs() > MAX_ROTATION_DEG {
            return Err(task_err(
                "rotation_deg",
                format!("|rotation| must be at most {MAX_ROTATION_DEG} deg, got {rot}"),
            ));
        }
        if m == MotionKind::YawSpin && rot.abs() < 1.0 {
            return Err(task_err(
                "rotation_deg",
                "a yaw spin must turn (|rotation| >= 1 deg)",
            ));
        }
        if !m.is_flip() && m != MotionKind::YawSpin && rot.abs() > 45.0 {
            return Err(task_err(
                "rotation_deg",
                format!("a jump may land rotated by at most 45 deg, got {rot}"),
            ));
        }
        let edge = edge.unwrap_or(0.5 * travel);
        if dz != 0.0 {
            if m.plane() == MotionPlane::Yaw {
                return Err(task_err(
                    "dz_m",
                    "yaw-spin lands where it starts: dz must be 0",
                ));
            }
            let (lo, hi) = if travel >= 0.0 {
                (0.0, travel)
            } else {
                (travel, 0.0)
            };
            if !(edge > lo && edge < hi) {
                return Err(task_err(
                    "platform_edge_m",
                    format!("must lie strictly between the start (0) and the landing ({travel}) along the travel axis, got {edge}"),
                ));
            }
        }
        let check_obstacles = |field: &str,
                               list: &[Obstacle],
                               aerial: bool|
         -> Result<(), TaskError> {
            if !list.is_empty() && m.plane() == MotionPlane::Yaw {
                return Err(task_err(field, "yaw-spin takes no obstacles"));
            }
            for (i, o) in list.iter().enumerate() {
                let f = |name: &str| format!("{field}[{i}].{name}");
                for (name, v) in [
                    ("start_m", o.start_m),
                    ("end_m", o.end_m),
                    ("height_m", o.height_m),
                    ("margin_m", o.margin_m),
                ] {
                    if !v.is_finite() {
                        return Err(task_err(&f(name), format!("must be finite, got {v}")));
                    }
                }
                if o.end_m <= o.start_m {
                    return Err(task_err(
                        &f("end_m"),
                        format!(
                            "must be greater than start_m ({} <= {})",
                            o.end_m, o.start_m
                        ),
                    ));
                }
                if o.margin_m < 0.0 {
                    return Err(task_err(
                        &f("margin_m"),
                        format!("must be >= 0, got {}", o.margin_m),
                    ));
                }
                if aerial {
                    if o.height_m <= 0.3 {
                        return Err(task_err(
                            &f("height_m"),
                            format!(
                                "an aerial bar lower than 0.3 m leaves no room to pass, got {}",
                                o.height_m
                            ),
                        ));
                    }
                } else if o.height_m <= 0.0 || o.height_m > MAX_GROUND_OBSTACLE_M {
                    return Err(task_err(
                        &f("height_m"),
                        format!(
                            "a ground obstacle must be in (0, {MAX_GROUND_OBSTACLE_M}] m high, got {}",
                            o.height_m
                        ),
                    ));
                }
                let (lo, hi) = if travel >= 0.0 {
                    (0.0, travel)
                } else {
                    (travel, 0.0)
                };
                let mid = 0.5 * (o.start_m + o.end_m);
                if !(mid > lo && mid < hi) {
                    return Err(task_err(
                        &f("start_m"),
                        format!("the obstacle must lie between the start (0) and the landing ({travel}) along the travel axis"),
                    ));
                }
            }
            Ok(())
        };
        check_obstacles("ground_obstacles", &self.ground_obstacles, false)?;
        check_obstacles("aerial_obstacles", &self.aerial_obstacles, true)?;
        for (i, a) in self.aerial_obstacles.iter().enumerate() {
            for g in &self.ground_obstacles {
                let overlap = a.start_m < g.end_m && g.start_m < a.end_m;
                if overlap && a.height_m - a.margin_m <= g.height_m + g.margin_m + 0.25 {
                    return Err(task_err(
                        &format!("aerial_obstacles[{i}].height_m"),
                        "the opening between this bar and the ground obstacle below it is narrower than 0.25 m with margins",
                    ));
                }
            }
        }
        let takeoff = match (m, self.takeoff) {
            (MotionKind::YawSpin, Some(Takeoff::LastPair)) => return Err(task_err(
                "takeoff",
                "yaw-spin pushes with all four feet until takeoff: use all-feet or leave it out",
            )),
            (MotionKind::YawSpin, _) => Takeoff::AllFeet,
            (m, Some(Takeoff::AllFeet)) if m.is_flip() => {
                return Err(task_err(
                    "takeoff",
                    format!(
                    "{m} takes off from the pair it rotates over: use last-pair or leave it out"
                ),
                ))
            }
            (_, t) => t.unwrap_or(self.takeoffs()[0]),
        };
        Ok(ResolvedTask {
            motion: m,
            dx_m: dx,
            dy_m: dy,
            dz_m: dz,
            rotation_deg: rot,
            platform_edge_m: edge,
            start_height_m: h0,
            takeoff,
            ground_friction: mu,
            ground_obstacles: self.ground_obstacles.clone(),
            aerial_obstacles: self.aerial_obstacles.clone(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obstacle_syntax_parses_and_names_errors() {
        let o: Obstacle = "start=0.1,end=0.2,height=0.3,margin=0.01".parse().unwrap();
        assert_eq!(
            o,
            Obstacle {
                start_m: 0.1,
                end_m: 0.2,
                height_m: 0.3,
                margin_m: 0.01
            }
        );
        let o: Obstacle = "start=0.1,end=0.2,height=0.3".parse().unwrap();
        assert_eq!(o.margin_m, DEFAULT_OBSTACLE_MARGIN_M);
        let e = "start=0.1,end=0.2".parse::<Obstacle>().unwrap_err();
        assert!(e.to_string().contains("height"), "{e}");
        let e = "start=0.1,end=x,height=1".parse::<Obstacle>().unwrap_err();
        assert!(e.to_string().contains("not a finite number"), "{e}");
        for bad in ["start=nan,end=0.2,height=0.1", "start=0,end=inf,height=0.1"] {
            let e = bad.parse::<Obstacle>().unwrap_err();
            assert!(e.to_string().contains("not a finite number"), "{e}");
        }
    }

    #[test]
    fn invalid_tasks_name_the_field() {
        let l = 0.411;
        let mut t = Task::new(MotionKind::FrontJump);
        t.dx_m = Some(-0.3);
        assert_eq!(t.resolve(l).unwrap_err().field, "dx_m");
        t.dx_m = Some(f64::NAN);
        assert_eq!(t.resolve(l).unwrap_err().field, "dx_m");
        let mut t = Task::new(MotionKind::LeftJump);
        t.dx_m = Some(0.1);
        assert_eq!(t.resolve(l).unwrap_err().field, "dx_m");
        let mut t = Task::new(MotionKind::FrontJump);
        t.dx_m = Some(0.5);
        t.ground_obstacles.push(Obstacle {
            start_m: 0.3,
            end_m: 0.2,
            height_m: 0.1,
            margin_m: 0.0,
        });
        assert_eq!(t.resolve(l).unwrap_err().field, "ground_obstacles[0].end_m");
        let mut t = Task::new(MotionKind::BackFlip);
        t.rotation_deg = Some(-10.0);
        assert_eq!(t.resolve(l).unwrap_err().field, "rotation_deg");
        assert!("hop".parse::<MotionKind>().is_err());
        let mut t = Task::new(MotionKind::YawSpin);
        t.takeoff = Some(Takeoff::LastPair);
        assert_eq!(t.resolve(l).unwrap_err().field, "takeoff");
        let mut t = Task::new(MotionKind::LeftFlip);
        t.takeoff = Some(Takeoff::AllFeet);
        assert_eq!(t.resolve(l).unwrap_err().field, "takeoff");
        assert!("both".parse::<Takeoff>().is_err());
    }

    #[test]
    fn defaults_fill_in() {
        let r = Task::new(MotionKind::BackFlip).resolve(0.4).unwrap();
        assert_eq!(r.rotation_deg, 360.0);
        assert_eq!(r.dx_m, -DEFAULT_FLIP_TRAVEL_M);
        let r = Task::new(MotionKind::YawSpin).resolve(0.4).unwrap();
        assert_eq!(r.rotation_deg, 180.0);
        assert_eq!(r.start_height_m, None);
        let t: Task = serde_json::from_str(r#"{"motion":"front-jump","dx_m":0.3}"#).unwrap();
        assert_eq!(t.resolve(0.4).unwrap().dx_m, 0.3);
        assert_eq!(t.resolve(0.4).unwrap().takeoff, Takeoff::AllFeet);
        let t: Task = serde_json::from_str(r#"{"motion":"left-jump","dy_m":0.2}"#).unwrap();
        assert_eq!(t.resolve(0.4).unwrap().takeoff, Takeoff::AllFeet);
        assert_eq!(
            r.takeoff,
            Takeoff::AllFeet,
            "the spin has no two-feet phase"
        );
        let t: Task =
            serde_json::from_str(r#"{"motion":"front-jump","dx_m":0.5,"takeoff":"all-feet"}"#)
                .unwrap();
        assert_eq!(t.resolve(0.4).unwrap().takeoff, Takeoff::AllFeet);
    }
}
