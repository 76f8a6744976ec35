//! The world file: ground friction, axis-aligned boxes (desks, bars, obstacles), contact
//! parameters, the initial posture and sensor noise (off by default). Read through
//! `cheetah_jump::yaml`, checked before use, errors name the file and the field.
use cheetah_jump::yaml::{self, YamlError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A world file was refused.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error(transparent)]
    Yaml(#[from] YamlError),
    #[error("{origin}: field `{field}`: {reason}")]
    Invalid {
        origin: PathBuf,
        field: String,
        reason: String,
    },
}

/// An axis-aligned box, world frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxObstacle {
    pub name: String,
    /// Lower corner, m.
    pub min_m: [f64; 3],
    /// Upper corner, m.
    pub max_m: [f64; 3],
    /// Coulomb friction coefficient of the box surface; the ground's when absent.
    #[serde(default)]
    pub friction: Option<f64>,
}

/// Compliant contact: a normal spring-damper and a tangential anchor spring-damper whose force is
/// capped by the Coulomb cone (stick-slip).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactParams {
    pub normal_stiffness_n_per_m: f64,
    pub normal_damping_n_s_per_m: f64,
    pub tangential_stiffness_n_per_m: f64,
    pub tangential_damping_n_s_per_m: f64,
}

impl Default for ContactParams {
    fn default() -> Self {
        Self {
            normal_stiffness_n_per_m: 5.0e4,
            normal_damping_n_s_per_m: 300.0,
            tangential_stiffness_n_per_m: 2.0e4,
            tangential_damping_n_s_per_m: 100.0,
        }
    }
}

/// Initial posture.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Posture {
    /// Legs folded, trunk resting on the ground.
    Lying,
    /// Joints at the robot's `stand_q_rad`, feet on the ground.
    Standing,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialState {
    pub posture: Posture,
    #[serde(default)]
    pub x_m: f64,
    #[serde(default)]
    pub y_m: f64,
    #[serde(default)]
    pub yaw_rad: f64,
    /// Height of the trunk origin, m; when absent the robot is placed so that its lowest contact
    /// point just touches the ground.
    #[serde(default)]
    pub height_m: Option<f64>,
}

/// Standard deviations of Gaussian noise added to the published measurements (not to the
/// physics). All zero by default.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorNoise {
    #[serde(default)]
    pub q_rad: f64,
    #[serde(default)]
    pub qd_rad_s: f64,
    #[serde(default)]
    pub position_m: f64,
    #[serde(default)]
    pub velocity_m_s: f64,
    #[serde(default)]
    pub rpy_rad: f64,
    #[serde(default)]
    pub omega_rad_s: f64,
    #[serde(default)]
    pub seed: u64,
}

impl SensorNoise {
    pub fn is_off(&self) -> bool {
        [
            self.q_rad,
            self.qd_rad_s,
            self.position_m,
            self.velocity_m_s,
            self.rpy_rad,
            self.omega_rad_s,
        ]
        .iter()
        .all(|v| *v == 0.0)
    }
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

fn default_dt() -> f64 {
    5.0e-4
}

/// How the physics steps are taken (docs/simulator.md, "Integrator").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StepMode {
    /// Every pair of `physics_dt_s` steps is one step of twice the length, with the joint losses
    /// (viscous damping and dry friction) taken implicitly after an RK4 step of the rest, kept
    /// when the stiffness its RK4 stages detect is within RK4's stability region with a margin;
    /// otherwise the two fixed steps.
    #[default]
    Adaptive,
    /// Classical RK4 at `physics_dt_s`, joint losses inside the derivative, always.
    Fixed,
}

/// A world.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct World {
    /// Coulomb friction coefficient of the ground plane z = 0.
    pub ground_friction: f64,
    #[serde(default)]
    pub boxes: Vec<BoxObstacle>,
    #[serde(default)]
    pub contact: ContactParams,
    pub initial: InitialState,
    #[serde(default)]
    pub sensor_noise: SensorNoise,
    /// Gravity acceleration in the world frame, m/s^2.
    #[serde(default = "default_gravity")]
    pub gravity_m_s2: [f64; 3],
    /// Physics step, s (the control period is a whole number of steps).
    #[serde(default = "default_dt")]
    pub physics_dt_s: f64,
    /// `adaptive` (the default) or `fixed`.
    #[serde(default)]
    pub step: StepMode,
    /// The boxes' coordinates are from the robot's whole-body CoM where it stands when its first
    /// jump is requested (x and y; z from the ground), not from the world origin: a task's
    /// obstacles and platform are measured from the robot, as a user measures them before asking
    /// for the jump ([`Self::for_task`]). An in-process proof (`jump-library verify`) moves the
    /// boxes there at the request; the stand-up before it leaves the robot a few cm from where it
    /// was placed (`mini-cheetah` 3.4 cm behind), which would otherwise move every obstacle by as
    /// much. Not a field of the YAML: a world file's boxes are where it puts them.
    #[serde(skip)]
    pub boxes_from_standing_robot: bool,
}

impl World {
    /// Flat ground, friction 0.5 (upstream's), robot standing.
    pub fn flat() -> Self {
        Self {
            ground_friction: 0.5,
            boxes: Vec::new(),
            contact: ContactParams::default(),
            initial: InitialState {
                posture: Posture::Standing,
                x_m: 0.0,
                y_m: 0.0,
                yaw_rad: 0.0,
                height_m: None,
            },
            sensor_noise: SensorNoise::default(),
            gravity_m_s2: default_gravity(),
            physics_dt_s: default_dt(),
            step: StepMode::Adaptive,
            boxes_from_standing_robot: false,
        }
    }

    /// The world a task is for: flat ground of the task's friction, and as boxes its landing
    /// platform (from the edge, 1.5 m deep along the travel axis, 1.5 m wide, `dz` high), its ground
    /// obstacles (the band along the travel axis, 1 m wide, as high as given) and its aerial
    /// obstacles (a 5 cm bar whose lower edge is at the given height); the margins are the plan's
    /// and not part of the boxes. A landing below the start ground (`dz < 0`) is refused: the
    /// robot would have to start on a box.
    pub fn for_task(task: &cheetah_jump::planner::task::ResolvedTask) -> Result<Self, String> {
        let mut w = Self::flat();
        w.ground_friction = task.ground_friction;
        w.boxes_from_standing_robot = true;
        let Some(along) = task.motion.plane().travel_axis() else {
            return Ok(w);
        };
        // A box spanning [a, b] along the travel axis, `half_width` across it, z in [z0, z1].
        let boxed = |name: String, a: f64, b: f64, half_width: f64, z0: f64, z1: f64| {
            let (lo, hi) = (a.min(b), a.max(b));
            let mut min_m = [-half_width, -half_width, z0];
            let mut max_m = [half_width, half_width, z1];
            min_m[along] = lo;
            max_m[along] = hi;
            BoxObstacle {
                name,
                min_m,
                max_m,
                friction: None,
            }
        };
        if task.dz_m < 0.0 {
            return Err(format!(
                "dz {} m: a landing below the start ground has no world here (the robot would start on a box)",
                task.dz_m
            ));
        }
        if task.dz_m > 0.0 {
            let e = task.platform_edge_m;
            let depth = 1.5 * task.travel_m().signum();
            w.boxes
                .push(boxed("platform".into(), e, e + depth, 0.75, 0.0, task.dz_m));
        }
        for (i, o) in task.ground_obstacles.iter().enumerate() {
            w.boxes.push(boxed(
                format!("ground_obstacle_{i}"),
                o.start_m,
                o.end_m,
                0.5,
                0.0,
                o.height_m,
            ));
        }
        for (i, o) in task.aerial_obstacles.iter().enumerate() {
            w.boxes.push(boxed(
                format!("aerial_obstacle_{i}"),
                o.start_m,
                o.end_m,
                0.5,
                o.height_m,
                o.height_m + 0.05,
            ));
        }
        Ok(w)
    }

    /// Moves every box by `by_m` along x and y (z stays: boxes stand on the ground).
    pub fn move_boxes(&mut self, by_m: [f64; 2]) {
        for b in &mut self.boxes {
            for (axis, by) in by_m.into_iter().enumerate() {
                b.min_m[axis] += by;
                b.max_m[axis] += by;
            }
        }
    }

    pub fn load(path: &Path) -> Result<Self, WorldError> {
        let w: Self = yaml::load(path)?;
        w.validate(path)?;
        Ok(w)
    }

    pub fn from_yaml_str(text: &str, origin: &Path) -> Result<Self, WorldError> {
        let w: Self = yaml::from_str(text, origin)?;
        w.validate(origin)?;
        Ok(w)
    }

    pub fn validate(&self, origin: &Path) -> Result<(), WorldError> {
        let bad = |field: String, reason: String| WorldError::Invalid {
            origin: origin.to_path_buf(),
            field,
            reason,
        };
        let non_negative = |field: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(bad(
                    field.to_string(),
                    format!("must be a finite number >= 0, got {v}"),
                ))
            }
        };
        non_negative("ground_friction", self.ground_friction)?;
        let c = &self.contact;
        for (f, v) in [
            (
                "contact.normal_stiffness_n_per_m",
                c.normal_stiffness_n_per_m,
            ),
            (
                "contact.normal_damping_n_s_per_m",
                c.normal_damping_n_s_per_m,
            ),
            (
                "contact.tangential_stiffness_n_per_m",
                c.tangential_stiffness_n_per_m,
            ),
            (
                "contact.tangential_damping_n_s_per_m",
                c.tangential_damping_n_s_per_m,
            ),
        ] {
            non_negative(f, v)?;
        }
        if c.normal_stiffness_n_per_m <= 0.0 || c.tangential_stiffness_n_per_m <= 0.0 {
            return Err(bad(
                "contact".into(),
                "the normal and tangential stiffness must be > 0".into(),
            ));
        }
        for (i, b) in self.boxes.iter().enumerate() {
            for k in 0..3 {
                if !(b.min_m[k].is_finite() && b.max_m[k].is_finite() && b.min_m[k] < b.max_m[k]) {
                    return Err(bad(
                        format!("boxes[{i}] ({}).min_m[{k}]", b.name),
                        format!(
                            "must be finite and below max_m[{k}] ({} vs {})",
                            b.min_m[k], b.max_m[k]
                        ),
                    ));
                }
            }
            if let Some(mu) = b.friction {
                non_negative(&format!("boxes[{i}].friction"), mu)?;
            }
        }
        let ini = &self.initial;
        for (f, v) in [
            ("initial.x_m", ini.x_m),
            ("initial.y_m", ini.y_m),
            ("initial.yaw_rad", ini.yaw_rad),
        ] {
            if !v.is_finite() {
                return Err(bad(f.into(), format!("must be finite, got {v}")));
            }
        }
        if let Some(h) = ini.height_m {
            non_negative("initial.height_m", h)?;
        }
        let n = &self.sensor_noise;
        for (f, v) in [
            ("sensor_noise.q_rad", n.q_rad),
            ("sensor_noise.qd_rad_s", n.qd_rad_s),
            ("sensor_noise.position_m", n.position_m),
            ("sensor_noise.velocity_m_s", n.velocity_m_s),
            ("sensor_noise.rpy_rad", n.rpy_rad),
            ("sensor_noise.omega_rad_s", n.omega_rad_s),
        ] {
            non_negative(f, v)?;
        }
        if !self.gravity_m_s2.iter().all(|g| g.is_finite()) {
            return Err(bad(
                "gravity_m_s2".into(),
                format!("must be finite, got {:?}", self.gravity_m_s2),
            ));
        }
        if !(self.physics_dt_s.is_finite() && self.physics_dt_s > 0.0 && self.physics_dt_s <= 1e-3)
        {
            return Err(bad(
                "physics_dt_s".into(),
                format!("must be in (0, 0.001] s, got {}", self.physics_dt_s),
            ));
        }
        Ok(())
    }
}
