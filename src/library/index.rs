//! The library index (`<library>/index.yaml`): the paper's YAML file of name -> trajectory, here
//! with a versioned header, the spec, robot and builder it was built from, one entry per proved
//! trajectory (it landed in the closed loop) sorted by energy (lowest first), the tasks that
//! failed with the level that stopped them, and the tasks whose plans did not land, with the
//! reason. Loading checks every entry, so the selector can trust what it reads. Fields added after
//! version 1 was first written have serde defaults, so older indexes still load (their entries
//! then carry no proof: `Entry::proved` is false).
use super::spec::LibrarySpec;
use super::LibraryError;
use crate::planner::model::Aim;
use crate::planner::task::{MotionKind, Obstacle};
use crate::trajectory::Trajectory;
use serde::{Deserialize, Serialize};
use std::path::{Component, Path, PathBuf};

/// Value of the `format` field.
pub const INDEX_FORMAT: &str = "cheetah-jump-library";
/// Current version; readers refuse others.
pub const INDEX_VERSION: u32 = 1;
/// File name of the index inside a library directory.
pub const INDEX_FILE: &str = "index.yaml";
/// Directory of the trajectory files inside a library directory.
pub const TRAJECTORY_DIR: &str = "trajectories";

/// The index file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Index {
    pub format: String,
    pub version: u32,
    /// Name of the robot description the trajectories were planned for.
    pub robot: String,
    /// FNV-1a 64 (hex) of the spec file the library was built from, and a copy of the spec.
    pub spec_hash: String,
    pub spec: LibrarySpec,
    /// FNV-1a 64 (hex) of the robot description as JSON (`spec::robot_hash`), and the version of
    /// the builder (`jump-library`) that built it: `merge` joins only shards that agree on both
    /// and on the spec. Empty in indexes written before they were recorded.
    #[serde(default)]
    pub robot_hash: String,
    #[serde(default)]
    pub builder_version: String,
    /// The slice of the spec this index holds, for a build with `--shard K/N`; absent for a whole
    /// library (a merged one too).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
    /// Tasks of the spec not yet planned (0 when the build finished; a checkpoint written during a
    /// build has more).
    pub pending: usize,
    /// Feasible trajectories, energy ascending.
    pub entries: Vec<Entry>,
    /// Tasks without a feasible trajectory after every seed, by name.
    pub failed: Vec<Failure>,
    /// Tasks with a feasible, checked plan that did not land in the closed loop on any seed, even
    /// refined, by name (absent in indexes written before the build proved its entries).
    #[serde(default)]
    pub not_landed: Vec<NotLanded>,
}

/// Shard `k` of `n` (1-based): the tasks whose position in the spec's expansion is `k - 1`
/// modulo `n`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shard {
    pub k: usize,
    pub n: usize,
    /// Tasks of the spec in this shard.
    pub tasks: usize,
}

/// A task whose plans were feasible and passed the checker but did not land in the closed loop
/// (the judge of `cheetah_jump::judge`), on any seed, after refinement.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NotLanded {
    pub name: String,
    pub task: crate::planner::task::Task,
    /// Seeds tried.
    pub seeds: Vec<u64>,
    /// Of the best proved plan (landed closest, `pipeline`'s order): its seed, energy (J), the
    /// simulated touchdown error (m) and rotation error (rad), and why the judge refused it (the
    /// seed and energy are null for a task nothing was planned for: no world to prove it in).
    pub seed: Option<u64>,
    pub energy_j: Option<f64>,
    pub touchdown_error_m: Option<f64>,
    pub rotation_error_rad: Option<f64>,
    pub reason: String,
}

/// One trajectory of the library.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Entry {
    /// Unique name (see `spec::task_name`).
    pub name: String,
    /// Trajectory file, relative to the library directory.
    pub file: String,
    pub motion: MotionKind,
    /// The resolved task: displacement of the CoM at touchdown (m), rotation about the motion's
    /// axis in its own sense (deg), platform edge (m), obstacles.
    pub dx_m: f64,
    pub dy_m: f64,
    pub dz_m: f64,
    pub rotation_deg: f64,
    pub platform_edge_m: f64,
    /// The start crouch height the plan chose, m.
    pub start_height_m: f64,
    /// Which feet pushed until takeoff (indexes written before the field read as last-pair, the
    /// only takeoff of the jumps then).
    #[serde(default = "crate::planner::task::takeoff_of_older_files")]
    pub takeoff: crate::planner::task::Takeoff,
    #[serde(default)]
    pub ground_obstacles: Vec<Obstacle>,
    #[serde(default)]
    pub aerial_obstacles: Vec<Obstacle>,
    /// Joint energy up to touchdown, J.
    pub energy_j: f64,
    /// DE seed that found it, evaluations and wall time of that run (absent when the trajectory
    /// was reused from an earlier build whose index did not record them).
    pub seed: Option<u64>,
    pub evaluations: Option<u64>,
    pub plan_time_s: Option<f64>,
    /// The design vector and the names of its components.
    pub design: Vec<f64>,
    pub design_names: Vec<String>,
    /// FNV-1a 64 (hex) of the trajectory file's bytes, checked when the file is read for use
    /// ([`Library::trajectory`]); absent in indexes written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checksum: Option<String>,
    /// The closed-loop proof of the trajectory file as written (`jump-library verify`'s run: the
    /// node's controller with its defaults, in the task's world): the simulated touchdown error
    /// (m) and rotation error (rad) against the plan. Absent in indexes written before the build
    /// proved its entries.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub touchdown_error_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation_error_rad: Option<f64>,
    /// How far from the task's target the entry's plan aims: the trajectory file's `aim`, which
    /// its refinement against the closed loop found (absent when it needed none, and in indexes
    /// written before it was recorded). Planning between entries aims by the entries' aims
    /// (`runtime::replan`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aim: Option<Aim>,
}

/// A task the build could not plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Failure {
    pub name: String,
    pub task: crate::planner::task::Task,
    /// Seeds tried.
    pub seeds: Vec<u64>,
    /// Takeoffs tried, each with every seed (`planner::task::Task::takeoffs`); empty in indexes
    /// written before the all-feet takeoff, whose failures are planned again.
    #[serde(default)]
    pub takeoffs: Vec<crate::planner::task::Takeoff>,
    /// Of the best attempt (the one that got deepest into the hierarchy): the first violated
    /// level, its name, its unit, the violation measure DE minimised and the worst excess over the
    /// trajectory in that unit. Level 11 (`checker: <checks>`) means the planner found the design
    /// feasible but the independent checker refused it: `violation` is then the number of refused
    /// checks and `worst_excess` the largest excess over its allowance, each in its check's unit
    /// (listed in the name).
    pub level: usize,
    pub level_name: String,
    pub unit: String,
    pub violation: f64,
    pub worst_excess: f64,
}

/// Level number of a failure whose design the planner found feasible but the independent checker
/// refused.
pub const CHECKER_LEVEL: usize = crate::planner::model::N_LEVELS;

impl Entry {
    /// The entry of trajectory `traj` stored at `file` (relative to the library directory) under
    /// `name`: its task, energy and design; the run that found it and its proof left unset.
    pub fn of_trajectory(name: &str, file: String, traj: &Trajectory) -> Entry {
        let t = &traj.task;
        let start_height_m = t
            .start_height_m
            .or_else(|| traj.frames.first().map(|f| f.com_pos_world_m[2]))
            .unwrap_or(f64::NAN);
        Entry {
            name: name.to_string(),
            file,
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
            seed: None,
            evaluations: None,
            plan_time_s: None,
            design: traj.design.clone(),
            design_names: traj.design_names.clone(),
            checksum: None,
            touchdown_error_m: None,
            rotation_error_rad: None,
            aim: traj.aim.filter(|a| !a.is_zero()),
        }
    }

    /// The entry was proved in the closed loop when it was built (an index written before the
    /// build proved its entries has no proof).
    pub fn proved(&self) -> bool {
        self.touchdown_error_m.is_some()
    }

    /// Checks one entry; `i` and `path` name it in errors.
    fn validate(&self, i: usize, path: &Path) -> Result<(), LibraryError> {
        let bad = |field: &str, reason: String| LibraryError::Index {
            path: path.to_path_buf(),
            field: format!("entries[{i}].{field}"),
            reason,
        };
        if self.name.is_empty() {
            return Err(bad("name", "empty".into()));
        }
        relative_inside(&self.file).map_err(|r| bad("file", r))?;
        for (f, v) in [
            ("dx_m", self.dx_m),
            ("dy_m", self.dy_m),
            ("dz_m", self.dz_m),
            ("rotation_deg", self.rotation_deg),
            ("platform_edge_m", self.platform_edge_m),
            ("start_height_m", self.start_height_m),
            ("energy_j", self.energy_j),
            ("aim.travel_m", self.aim.unwrap_or_default().travel_m),
            (
                "aim.rotation_rad",
                self.aim.unwrap_or_default().rotation_rad,
            ),
        ] {
            if !v.is_finite() {
                return Err(bad(f, format!("must be finite, got {v}")));
            }
        }
        if self.energy_j < 0.0 {
            return Err(bad(
                "energy_j",
                format!("must be >= 0, got {}", self.energy_j),
            ));
        }
        for (f, v) in [
            ("plan_time_s", self.plan_time_s),
            ("touchdown_error_m", self.touchdown_error_m),
            ("rotation_error_rad", self.rotation_error_rad),
        ] {
            if v.is_some_and(|t| !t.is_finite() || t < 0.0) {
                return Err(bad(f, "must be finite and >= 0".into()));
            }
        }
        for (field, list) in [
            ("ground_obstacles", &self.ground_obstacles),
            ("aerial_obstacles", &self.aerial_obstacles),
        ] {
            for (k, o) in list.iter().enumerate() {
                for (n, v) in [
                    ("start_m", o.start_m),
                    ("end_m", o.end_m),
                    ("height_m", o.height_m),
                    ("margin_m", o.margin_m),
                ] {
                    if !v.is_finite() {
                        return Err(bad(
                            &format!("{field}[{k}].{n}"),
                            format!("must be finite, got {v}"),
                        ));
                    }
                }
                if o.end_m <= o.start_m || o.margin_m < 0.0 {
                    return Err(bad(
                        &format!("{field}[{k}]"),
                        "needs end_m > start_m and margin_m >= 0".into(),
                    ));
                }
            }
        }
        if self.design.len() != self.design_names.len() {
            return Err(bad(
                "design",
                format!(
                    "{} values for {} names",
                    self.design.len(),
                    self.design_names.len()
                ),
            ));
        }
        if let Some(k) = self.design.iter().position(|v| !v.is_finite()) {
            return Err(bad(&format!("design[{k}]"), "must be finite".into()));
        }
        Ok(())
    }
}

/// `file` must be a relative path made only of normal components (no `..`, no root, no prefix),
/// so that it names a file inside the library directory.
pub fn relative_inside(file: &str) -> Result<(), String> {
    let p = Path::new(file);
    if file.is_empty() {
        return Err("empty path".into());
    }
    if p.components().any(|c| !matches!(c, Component::Normal(_))) {
        return Err(format!(
            "`{file}` must be a relative path inside the library (no `..`, `.`, or leading `/`)"
        ));
    }
    Ok(())
}

impl Index {
    /// Checks the header and every entry, that names are unique and that entries are sorted by
    /// energy. `path` names the file in errors.
    pub fn validate(&self, path: &Path) -> Result<(), LibraryError> {
        let bad = |field: String, reason: String| LibraryError::Index {
            path: path.to_path_buf(),
            field,
            reason,
        };
        if self.format != INDEX_FORMAT {
            return Err(bad(
                "format".into(),
                format!("expected `{INDEX_FORMAT}`, got `{}`", self.format),
            ));
        }
        if self.version != INDEX_VERSION {
            return Err(bad(
                "version".into(),
                format!("expected {INDEX_VERSION}, got {}", self.version),
            ));
        }
        if let Some(sh) = &self.shard {
            if sh.n == 0 || sh.k == 0 || sh.k > sh.n {
                return Err(bad(
                    "shard".into(),
                    format!("needs 1 <= k <= n, got k {} n {}", sh.k, sh.n),
                ));
            }
        }
        let mut names = std::collections::HashSet::new();
        for (i, e) in self.entries.iter().enumerate() {
            e.validate(i, path)?;
            if !names.insert(e.name.as_str()) {
                return Err(bad(
                    format!("entries[{i}].name"),
                    format!("`{}` appears twice", e.name),
                ));
            }
            if i > 0 && self.entries[i - 1].energy_j > e.energy_j {
                return Err(bad(
                    format!("entries[{i}].energy_j"),
                    "entries must be sorted by energy, lowest first".into(),
                ));
            }
        }
        Ok(())
    }
}

/// A loaded, checked library: the index and the directory its files are relative to.
#[derive(Clone, Debug)]
pub struct Library {
    pub dir: PathBuf,
    pub index: Index,
}

impl Library {
    /// Loads `<dir>/index.yaml`, checks it (header, every entry, relative file names inside the
    /// library, energy order) and checks that every entry's trajectory file exists.
    pub fn load(dir: &Path) -> Result<Self, LibraryError> {
        let path = dir.join(INDEX_FILE);
        if !dir.is_dir() {
            return Err(LibraryError::NotFound {
                path: dir.to_path_buf(),
            });
        }
        if !path.is_file() {
            return Err(LibraryError::NotFound { path });
        }
        let index: Index = crate::yaml::load(&path)?;
        Self::from_index(dir, index, &path)
    }

    /// Wraps an index already in memory (checked like [`Library::load`]); `path` names it in
    /// errors.
    pub fn from_index(dir: &Path, index: Index, path: &Path) -> Result<Self, LibraryError> {
        index.validate(path)?;
        for (i, e) in index.entries.iter().enumerate() {
            if !dir.join(&e.file).is_file() {
                return Err(LibraryError::Index {
                    path: path.to_path_buf(),
                    field: format!("entries[{i}].file"),
                    reason: format!("`{}` does not exist in {}", e.file, dir.display()),
                });
            }
        }
        Ok(Library {
            dir: dir.to_path_buf(),
            index,
        })
    }

    /// Path of an entry's trajectory file.
    pub fn file_path(&self, entry: &Entry) -> PathBuf {
        self.dir.join(&entry.file)
    }

    /// Reads an entry's trajectory for use, and checks it against the index: the file's checksum
    /// (when the index has one), and that the file holds the entry's task (motion, targets,
    /// obstacles, takeoff), energy and design, so that a replaced, corrupted or relabelled file
    /// is refused naming the entry and the field instead of being played.
    pub fn trajectory(&self, entry: &Entry) -> Result<Trajectory, LibraryError> {
        let path = self.file_path(entry);
        let index_path = self.dir.join(INDEX_FILE);
        let bad = |field: &str, reason: String| LibraryError::Index {
            path: index_path.clone(),
            field: format!("entry `{}`: {field}", entry.name),
            reason,
        };
        if let Some(want) = &entry.checksum {
            let got = file_checksum(&path)?;
            if &got != want {
                return Err(bad(
                    "checksum",
                    format!(
                        "{} has checksum {got}, the index recorded {want}: the file was changed after the build",
                        path.display()
                    ),
                ));
            }
        }
        let traj = Trajectory::load(&path)?;
        let t = &traj.task;
        if t.motion != entry.motion {
            return Err(bad(
                "motion",
                format!(
                    "the index says {}, {} holds a {}",
                    entry.motion,
                    path.display(),
                    t.motion
                ),
            ));
        }
        for (field, file, index) in [
            ("dx_m", t.dx_m, entry.dx_m),
            ("dy_m", t.dy_m, entry.dy_m),
            ("dz_m", t.dz_m, entry.dz_m),
            ("rotation_deg", t.rotation_deg, entry.rotation_deg),
            ("platform_edge_m", t.platform_edge_m, entry.platform_edge_m),
            ("energy_j", traj.energy_j, entry.energy_j),
        ] {
            if !close(file, index) {
                return Err(bad(
                    field,
                    format!("the index says {index}, {} holds {file}", path.display()),
                ));
            }
        }
        let same = t.takeoff == entry.takeoff
            && same_obstacles(&t.ground_obstacles, &entry.ground_obstacles)
            && same_obstacles(&t.aerial_obstacles, &entry.aerial_obstacles)
            && traj.design.len() == entry.design.len()
            && traj
                .design
                .iter()
                .zip(&entry.design)
                .all(|(a, b)| close(*a, *b));
        if !same {
            return Err(bad(
                "takeoff, obstacles or design",
                format!("{} does not hold the entry's", path.display()),
            ));
        }
        // An index written before aims were recorded has none; one that records an aim must hold
        // the file's.
        if let Some(want) = entry.aim {
            let got = traj.aim.unwrap_or_default();
            if !(close(got.travel_m, want.travel_m) && close(got.rotation_rad, want.rotation_rad)) {
                return Err(bad(
                    "aim",
                    format!("the index says {want:?}, {} holds {got:?}", path.display()),
                ));
            }
        }
        Ok(traj)
    }
}

/// FNV-1a 64 (hex) of a file's bytes: the checksum of an index entry's trajectory file.
pub fn file_checksum(path: &Path) -> Result<String, LibraryError> {
    let bytes = std::fs::read(path).map_err(|source| LibraryError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(format!("{:016x}", super::spec::fnv1a64(&bytes)))
}

/// Equal to 1e-9 relative (values read back from YAML may differ in the last bit).
pub fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

/// The same obstacles, each number to 1e-9.
pub fn same_obstacles(a: &[Obstacle], b: &[Obstacle]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| {
            close(x.start_m, y.start_m)
                && close(x.end_m, y.end_m)
                && close(x.height_m, y.height_m)
                && close(x.margin_m, y.margin_m)
        })
}

impl Library {
    /// A synthetic, in-memory library of `n` entries for benches and allocation tests (no files):
    /// the nine motions in turn, travel in 1 cm steps per motion, every third entry planned over
    /// a 2 cm box at 0.28-0.30 m of 5 to 35 cm, energies shuffled then sorted.
    pub fn synthetic(n: usize) -> Library {
        let m = MotionKind::ALL.len();
        let mut entries: Vec<Entry> = (0..n)
            .map(|i| {
                let k = (i / m) as f64;
                Entry {
                    name: format!("e{i}"),
                    file: format!("{TRAJECTORY_DIR}/e{i}.traj.json"),
                    motion: MotionKind::ALL[i % m],
                    dx_m: 0.01 * k,
                    dy_m: 0.0,
                    dz_m: 0.0,
                    rotation_deg: 0.0,
                    platform_edge_m: 0.005 * k,
                    start_height_m: 0.2,
                    takeoff: crate::planner::task::Takeoff::LastPair,
                    ground_obstacles: if i % 3 == 0 {
                        vec![Obstacle {
                            start_m: 0.28,
                            end_m: 0.30,
                            height_m: 0.05 * (1 + i % 7) as f64,
                            margin_m: 0.02,
                        }]
                    } else {
                        Vec::new()
                    },
                    aerial_obstacles: Vec::new(),
                    energy_j: 10.0 + (i * 7919 % n.max(1)) as f64 * 0.01,
                    seed: None,
                    evaluations: None,
                    plan_time_s: None,
                    checksum: None,
                    design: Vec::new(),
                    design_names: Vec::new(),
                    touchdown_error_m: None,
                    rotation_error_rad: None,
                    aim: None,
                }
            })
            .collect();
        entries.sort_by(|a, b| a.energy_j.total_cmp(&b.energy_j));
        Library {
            dir: PathBuf::from("."),
            index: Index {
                format: INDEX_FORMAT.to_string(),
                version: INDEX_VERSION,
                robot: "synthetic".to_string(),
                spec_hash: String::new(),
                robot_hash: String::new(),
                builder_version: String::new(),
                shard: None,
                spec: LibrarySpec {
                    robot: "synthetic".to_string(),
                    base_seed: 1,
                    seeds_per_task: 1,
                    max_generations: None,
                    families: Vec::new(),
                },
                pending: 0,
                entries,
                failed: Vec::new(),
                not_landed: Vec::new(),
            },
        }
    }
}
