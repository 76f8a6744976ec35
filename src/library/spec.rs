//! The library spec: which tasks a pre-motion library holds. A YAML file (format in
//! `docs/library-format.md`) naming the robot, the seeds and a list of families; each family is a
//! motion with value lists or ranges for its targets and optional obstacle sets, and the Cartesian
//! product of a family's values gives its tasks. Expansion validates every task against the
//! planner's own rules and gives each a stable, descriptive name.
use super::LibraryError;
use crate::planner::model::JumpProblem;
use crate::planner::task::{MotionKind, MotionPlane, Obstacle, ResolvedTask, Task};
use crate::robot::RobotDescription;
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};

/// Default number of seeds tried per task (`base_seed`, `base_seed + 1`, ...).
pub const DEFAULT_SEEDS_PER_TASK: u32 = 3;
/// Default first seed.
pub const DEFAULT_BASE_SEED: u64 = 1;
/// A range may expand to at most this many values (a typo like `step: 0.0001` should fail loudly).
pub const MAX_RANGE_VALUES: usize = 10_000;
/// A spec may expand to at most this many tasks.
pub const MAX_TASKS: usize = 100_000;

/// A library spec as written in its YAML file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LibrarySpec {
    /// A built-in robot name (`mini-cheetah`, `mini-cheetah-paper`) or a robot YAML file, relative
    /// to the spec's directory.
    pub robot: String,
    /// First DE seed of every task.
    #[serde(default = "default_base_seed")]
    pub base_seed: u64,
    /// Seeds tried per task until one gives a feasible trajectory.
    #[serde(default = "default_seeds_per_task")]
    pub seeds_per_task: u32,
    /// Overrides the DE generation limit of `planner_de_settings` (500).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_generations: Option<usize>,
    pub families: Vec<Family>,
}

fn default_base_seed() -> u64 {
    DEFAULT_BASE_SEED
}

fn default_seeds_per_task() -> u32 {
    DEFAULT_SEEDS_PER_TASK
}

/// One family: a motion and the values of its targets. An absent field takes the task default
/// (docs/task-format.md); each obstacle list is a list of obstacle *sets* (one set per task
/// variant, `[]` = no obstacle).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Family {
    pub motion: MotionKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dx_m: Option<Values>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dy_m: Option<Values>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dz_m: Option<Values>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation_deg: Option<Values>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_obstacles: Option<Vec<Vec<Obstacle>>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aerial_obstacles: Option<Vec<Vec<Obstacle>>>,
}

/// The values of one target field: a number, a list of numbers, or `{from, to, step}` (both ends
/// included when `to` is reached to within a millionth of a step).
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Values {
    List(Vec<f64>),
    Range(Range),
}

/// An arithmetic range.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    pub from: f64,
    pub to: f64,
    pub step: f64,
}

impl<'de> Deserialize<'de> for Values {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Values;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number, a list of numbers or {from, to, step}")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Values, E> {
                Ok(Values::List(vec![v]))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Values, E> {
                Ok(Values::List(vec![v as f64]))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Values, E> {
                Ok(Values::List(vec![v as f64]))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Values, A::Error> {
                let mut out = Vec::new();
                while let Some(v) = seq.next_element::<f64>()? {
                    out.push(v);
                }
                Ok(Values::List(out))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Values, A::Error> {
                Range::deserialize(de::value::MapAccessDeserializer::new(map)).map(Values::Range)
            }
        }
        d.deserialize_any(V)
    }
}

impl Values {
    /// The values in order; `field` names the spec field in errors.
    pub fn expand(&self, field: &str) -> Result<Vec<f64>, (String, String)> {
        let bad = |f: String, r: String| Err((f, r));
        match self {
            Values::List(v) => {
                if v.is_empty() {
                    return bad(field.into(), "empty list".into());
                }
                for (i, x) in v.iter().enumerate() {
                    if !x.is_finite() {
                        return bad(format!("{field}[{i}]"), format!("must be finite, got {x}"));
                    }
                }
                Ok(v.clone())
            }
            Values::Range(r) => {
                for (name, x) in [("from", r.from), ("to", r.to), ("step", r.step)] {
                    if !x.is_finite() {
                        return bad(
                            format!("{field}.{name}"),
                            format!("must be finite, got {x}"),
                        );
                    }
                }
                if r.step <= 0.0 {
                    return bad(
                        format!("{field}.step"),
                        format!("must be > 0, got {}", r.step),
                    );
                }
                if r.to < r.from {
                    return bad(
                        format!("{field}.to"),
                        format!("must be >= from ({} < {})", r.to, r.from),
                    );
                }
                // Values are from + k * step (not accumulated) so that a long range does not drift.
                let n = ((r.to - r.from) / r.step + 1e-6).floor();
                if n + 1.0 > MAX_RANGE_VALUES as f64 {
                    return bad(
                        format!("{field}.step"),
                        format!("the range has more than {MAX_RANGE_VALUES} values"),
                    );
                }
                Ok((0..=n as usize)
                    .map(|k| round_nano(r.from + k as f64 * r.step))
                    .collect())
            }
        }
    }
}

/// Rounds to 1e-9 so that `0.1 + 2 * 0.05` names and compares like `0.2`.
fn round_nano(x: f64) -> f64 {
    (x * 1e9).round() / 1e9 + 0.0
}

/// One task of a library, with its name and the planner's resolution of it.
#[derive(Clone, Debug, PartialEq)]
pub struct LibraryTask {
    /// Stable, descriptive, file-name safe: see [`task_name`].
    pub name: String,
    /// Index of the family in the spec (for error messages).
    pub family: usize,
    pub task: Task,
    pub resolved: ResolvedTask,
}

/// A spec loaded from its file, with the robot resolved.
#[derive(Clone, Debug)]
pub struct LoadedSpec {
    pub path: PathBuf,
    pub spec: LibrarySpec,
    pub robot: RobotDescription,
    /// FNV-1a 64 of the spec file's bytes, hex: the index records which spec it was built from.
    pub hash: String,
    /// [`robot_hash`] of the resolved robot.
    pub robot_hash: String,
}

/// FNV-1a 64 (hex) of a robot description as JSON: two builds agree on the robot when this
/// agrees, whatever file or built-in name it came from.
pub fn robot_hash(robot: &RobotDescription) -> String {
    // A description is plain data (no maps), so its JSON is the same on every run.
    let json = serde_json::to_vec(robot).unwrap_or_default();
    format!("{:016x}", fnv1a64(&json))
}

/// FNV-1a, 64 bit: stable across Rust versions (std's hasher is not).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

impl LoadedSpec {
    /// Reads, parses and checks a spec file, and resolves its robot.
    pub fn load(path: &Path) -> Result<Self, LibraryError> {
        let text = std::fs::read_to_string(path).map_err(|source| LibraryError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_str(&text, path)
    }

    /// Parses spec text; `path` names it in errors and anchors a relative robot file.
    pub fn from_str(text: &str, path: &Path) -> Result<Self, LibraryError> {
        let spec: LibrarySpec = crate::yaml::from_str(text, path)?;
        let bad = |field: &str, reason: String| LibraryError::Spec {
            path: path.to_path_buf(),
            field: field.to_string(),
            reason,
        };
        if spec.seeds_per_task == 0 {
            return Err(bad("seeds_per_task", "must be at least 1".into()));
        }
        if spec.max_generations == Some(0) {
            return Err(bad("max_generations", "must be at least 1".into()));
        }
        if spec.families.is_empty() {
            return Err(bad(
                "families",
                "no family: the library would be empty".into(),
            ));
        }
        let robot_ref = if crate::robot::description::BUILTIN_ROBOTS
            .iter()
            .any(|(n, _)| *n == spec.robot)
        {
            spec.robot.clone()
        } else {
            let dir = path.parent().unwrap_or(Path::new(""));
            dir.join(&spec.robot).display().to_string()
        };
        let robot = RobotDescription::resolve(&robot_ref)
            .map_err(|e| bad("robot", format!("`{}`: {e}", spec.robot)))?;
        Ok(LoadedSpec {
            path: path.to_path_buf(),
            spec,
            robot_hash: robot_hash(&robot),
            robot,
            hash: format!("{:016x}", fnv1a64(text.as_bytes())),
        })
    }

    /// The tasks of the spec in family order, each family's product in the order dx, dy, dz,
    /// rotation, ground set, aerial set (the last varies fastest). Every task is checked by the
    /// planner's setup; an invalid one is an error naming the family and the field. Two tasks with
    /// the same name are refused.
    pub fn expand(&self) -> Result<Vec<LibraryTask>, LibraryError> {
        let bad = |field: String, reason: String| LibraryError::Spec {
            path: self.path.clone(),
            field,
            reason,
        };
        let mut out: Vec<LibraryTask> = Vec::new();
        let mut seen = std::collections::HashMap::new();
        for (fi, fam) in self.spec.families.iter().enumerate() {
            let field = |name: &str| format!("families[{fi}].{name}");
            let values =
                |name: &str, v: &Option<Values>| -> Result<Vec<Option<f64>>, LibraryError> {
                    match v {
                        None => Ok(vec![None]),
                        Some(v) => v
                            .expand(&field(name))
                            .map(|v| v.into_iter().map(Some).collect())
                            .map_err(|(f, r)| bad(f, r)),
                    }
                };
            let sets = |name: &str,
                        v: &Option<Vec<Vec<Obstacle>>>|
             -> Result<Vec<Vec<Obstacle>>, LibraryError> {
                match v {
                    None => Ok(vec![Vec::new()]),
                    Some(v) if v.is_empty() => Err(bad(
                        field(name),
                        "empty list of obstacle sets (write [[]] for no obstacle)".into(),
                    )),
                    Some(v) => Ok(v.clone()),
                }
            };
            let dxs = values("dx_m", &fam.dx_m)?;
            let dys = values("dy_m", &fam.dy_m)?;
            let dzs = values("dz_m", &fam.dz_m)?;
            let rots = values("rotation_deg", &fam.rotation_deg)?;
            let grounds = sets("ground_obstacles", &fam.ground_obstacles)?;
            let aerials = sets("aerial_obstacles", &fam.aerial_obstacles)?;
            let count =
                dxs.len() * dys.len() * dzs.len() * rots.len() * grounds.len() * aerials.len();
            if out.len() + count > MAX_TASKS {
                return Err(bad(
                    field("motion"),
                    format!("the spec expands to more than {MAX_TASKS} tasks"),
                ));
            }
            for &dx in &dxs {
                for &dy in &dys {
                    for &dz in &dzs {
                        for &rot in &rots {
                            for (gi, g) in grounds.iter().enumerate() {
                                for (ai, a) in aerials.iter().enumerate() {
                                    let task =
                                        Task::with_targets(fam.motion, [dx, dy, dz, rot], g, a);
                                    let problem = JumpProblem::new(&self.robot, &task).map_err(
                                        |e| match e {
                                            crate::planner::model::SetupError::Task(te) => {
                                                let f = spec_field(&te.field, gi, ai);
                                                bad(
                                                    field(&f),
                                                    format!(
                                                        "task {}: {}",
                                                        describe(&task),
                                                        te.reason
                                                    ),
                                                )
                                            }
                                            other => bad(field("motion"), other.to_string()),
                                        },
                                    )?;
                                    let name = task_name(&problem.task);
                                    if let Some(prev) = seen.insert(name.clone(), fi) {
                                        return Err(bad(
                                            field("motion"),
                                            format!("task `{name}` is already in families[{prev}]"),
                                        ));
                                    }
                                    out.push(LibraryTask {
                                        name,
                                        family: fi,
                                        task,
                                        resolved: problem.task,
                                    });
                                }
                            }
                        }
                    }
                }
            }
        }
        Ok(out)
    }
}

/// Maps a task field (`ground_obstacles[0].height_m`) to the spec field of the set it came from
/// (`ground_obstacles[gi][0].height_m`).
fn spec_field(task_field: &str, gi: usize, ai: usize) -> String {
    if let Some(rest) = task_field.strip_prefix("ground_obstacles") {
        format!("ground_obstacles[{gi}]{rest}")
    } else if let Some(rest) = task_field.strip_prefix("aerial_obstacles") {
        format!("aerial_obstacles[{ai}]{rest}")
    } else {
        task_field.to_string()
    }
}

fn describe(task: &Task) -> String {
    let f = |v: Option<f64>| v.map_or("default".to_string(), |v| v.to_string());
    format!(
        "{} dx {} dy {} dz {} rotation {}",
        task.motion,
        f(task.dx_m),
        f(task.dy_m),
        f(task.dz_m),
        f(task.rotation_deg)
    )
}

/// `-0.000` would make two names for one task.
fn num(x: f64) -> f64 {
    let r = (x * 1000.0).round() / 1000.0;
    if r == 0.0 {
        0.0
    } else {
        r
    }
}

fn push_obstacle(name: &mut String, tag: char, o: &Obstacle) {
    name.push_str(&format!(
        "_{tag}{:.3}-{:.3}h{:.3}",
        num(o.start_m),
        num(o.end_m),
        num(o.height_m)
    ));
    if (o.margin_m - crate::planner::task::DEFAULT_OBSTACLE_MARGIN_M).abs() > 1e-12 {
        name.push_str(&format!("m{:.3}", num(o.margin_m)));
    }
}

/// The name of a resolved task: the motion, the travel (`dx` for sagittal motions, `dy` for
/// lateral ones, in m, 3 decimals), `dz` when not 0, the rotation (deg, 1 decimal) for the spin or
/// when it is not the motion's default, `pe` the platform edge when not half way, `h0` a fixed start
/// height, and each obstacle as `_g<start>-<end>h<height>` (ground) or `_a...` (aerial), with
/// `m<margin>` when not the default 0.02 m. Example: `front-jump_dx0.300`,
/// `left-flip_dy0.300_g0.140-0.160h0.100`. Only `[a-z0-9._-]` occur.
pub fn task_name(t: &ResolvedTask) -> String {
    let mut name = t.motion.name().to_string();
    match t.motion.plane() {
        MotionPlane::Sagittal => name.push_str(&format!("_dx{:.3}", num(t.dx_m))),
        MotionPlane::Lateral => name.push_str(&format!("_dy{:.3}", num(t.dy_m))),
        MotionPlane::Yaw => {}
    }
    if num(t.dz_m) != 0.0 {
        name.push_str(&format!("_dz{:.3}", num(t.dz_m)));
        if (t.platform_edge_m - 0.5 * t.travel_m()).abs() > 1e-9 {
            name.push_str(&format!("_pe{:.3}", num(t.platform_edge_m)));
        }
    }
    if t.motion == MotionKind::YawSpin
        || (t.rotation_deg - t.motion.default_rotation_deg()).abs() > 1e-9
    {
        let r = (t.rotation_deg * 10.0).round() / 10.0;
        name.push_str(&format!("_rot{:.1}", if r == 0.0 { 0.0 } else { r }));
    }
    if let Some(h) = t.start_height_m {
        name.push_str(&format!("_h0{:.3}", num(h)));
    }
    for o in &t.ground_obstacles {
        push_obstacle(&mut name, 'g', o);
    }
    for o in &t.aerial_obstacles {
        push_obstacle(&mut name, 'a', o);
    }
    name
}
