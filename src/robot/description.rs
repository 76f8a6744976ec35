//! The robot description: every physical number of the robot that the planner, the controller and
//! the simulator use, loaded from a YAML file a user can copy and edit. Nothing has a silent default:
//! a missing or unknown field is refused with the file and the field, and `validate` checks the
//! physics (positive masses, positive-definite inertias, ordered limits) before anyone uses it.
use crate::yaml::{self, YamlError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Legs in Cheetah-Software order.
pub const NUM_LEGS: usize = 4;
/// Front right.
pub const LEG_FR: usize = 0;
/// Front left.
pub const LEG_FL: usize = 1;
/// Hind right.
pub const LEG_HR: usize = 2;
/// Hind left.
pub const LEG_HL: usize = 3;
/// Joints per leg: ab/ad, hip, knee; the flat index is `leg * 3 + joint`.
pub const JOINTS_PER_LEG: usize = 3;

/// +1 for the left legs, -1 for the right legs (right side is -y).
pub const fn side_sign(leg: usize) -> f64 {
    if leg % 2 == 0 {
        -1.0
    } else {
        1.0
    }
}

/// +1 for the front legs, -1 for the hind legs.
pub const fn front_sign(leg: usize) -> f64 {
    if leg < 2 {
        1.0
    } else {
        -1.0
    }
}

/// Mass properties of one rigid link, in the link's own frame (for leg links: the left-leg frame;
/// right legs mirror y).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkInertia {
    pub mass_kg: f64,
    /// Centre of mass in the link frame, m.
    pub com_link_m: [f64; 3],
    /// Rotational inertia about the centre of mass, in the link frame, kg m^2 (row-major 3x3).
    pub inertia_com_kg_m2: [[f64; 3]; 3],
}

/// The lumped single-rigid-body model of the planner (the paper's equations (5)-(6)).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SrbParams {
    /// Total mass of the robot, kg.
    pub mass_kg: f64,
    /// Diagonal of the body-frame inertia about the CoM, kg m^2 (Ixx, Iyy, Izz), to use instead
    /// of the multibody's composite inertia at the stand posture
    /// (`RobotDescription::srb_inertia_body_diag_kg_m2`); absent in the built-in robots.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia_body_diag_kg_m2: Option<[f64; 3]>,
}

/// Leg geometry, for the front-left leg; the others follow by the side and front signs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegGeometry {
    /// l1: ab/ad pivot to hip pivot along y, m.
    pub abad_link_m: f64,
    /// l2: hip to knee (thigh), m.
    pub hip_link_m: f64,
    /// l3: knee to foot (shank), m.
    pub knee_link_m: f64,
    /// l4: knee y-offset, m.
    pub knee_offset_y_m: f64,
    /// Ab/ad pivot of the front-left leg in the body frame, m (x > 0, y > 0).
    pub abad_pivot_body_m: [f64; 3],
    /// Ab/ad rotor of the front-left leg in the body frame, m.
    pub abad_rotor_body_m: [f64; 3],
    /// Hip rotor in the ab/ad link frame (left leg), m.
    pub hip_rotor_abad_m: [f64; 3],
    /// Knee rotor in the thigh frame (left leg), m.
    pub knee_rotor_thigh_m: [f64; 3],
    /// Radius of the foot sphere, m (0 for a point foot).
    pub foot_radius_m: f64,
}

/// Rotors of the three joint motors of a leg.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotorParams {
    pub mass_kg: f64,
    /// Rotor inertia about its centre, rotor frame with the spin axis along z, kg m^2 (diagonal).
    pub inertia_diag_kg_m2: [f64; 3],
    /// Gear ratios (ab/ad, hip, knee): joint speed = rotor speed / ratio.
    pub gear_ratio: [f64; 3],
}

/// The motor and drive model (Cheetah-Software's `ActuatorModel`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorParams {
    /// Torque constant, N m / A (motor side).
    pub kt_n_m_per_a: f64,
    /// Winding resistance, ohm.
    pub resistance_ohm: f64,
    /// Battery (bus) voltage, V.
    pub battery_voltage_v: f64,
    /// Peak motor-side torque, N m.
    pub motor_tau_max_n_m: f64,
    /// Viscous joint damping, N m s / rad.
    pub joint_damping_n_m_s: f64,
    /// Dry joint friction, N m.
    pub joint_dry_friction_n_m: f64,
}

/// Joint limits per joint kind (ab/ad, hip, knee), the same for all legs in the upstream sign
/// convention.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointLimits {
    pub q_min_rad: [f64; 3],
    pub q_max_rad: [f64; 3],
    pub qd_max_rad_s: [f64; 3],
    /// Per-joint torque clamp applied after the motor model, N m.
    pub tau_max_n_m: [f64; 3],
}

/// A complete robot description.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotDescription {
    pub name: String,
    pub srb: SrbParams,
    /// The trunk alone (without legs) for the multibody simulator, body frame at the trunk's origin.
    pub body: LinkInertia,
    /// Box of the trunk (length, width, height), m, for body-corner contacts.
    pub body_size_m: [f64; 3],
    pub legs: LegGeometry,
    pub abad_link: LinkInertia,
    pub hip_link: LinkInertia,
    pub knee_link: LinkInertia,
    pub rotors: RotorParams,
    pub motor: MotorParams,
    pub joints: JointLimits,
    /// Nominal standing joint angles (ab/ad, hip, knee), rad, the same for all legs.
    pub stand_q_rad: [f64; 3],
}

/// Largest mass of the whole robot, kg: far beyond any legged robot this project models, and
/// below the magnitudes where the dynamics' products lose their precision.
pub const MAX_ROBOT_MASS_KG: f64 = 1000.0;
/// How far the lumped model's mass may differ from the multibody model's total, kg: both describe
/// the same robot, so the planner plans for the mass the simulator moves.
pub const SRB_MASS_TOL_KG: f64 = 1e-3;

/// A robot description was refused.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    #[error(transparent)]
    Yaml(#[from] YamlError),
    #[error("{origin}: field `{field}`: {reason}")]
    Invalid {
        origin: PathBuf,
        field: String,
        reason: String,
    },
    #[error("unknown robot `{name}`: give a path to a YAML file or one of: {known}")]
    Unknown { name: String, known: String },
}

/// Built-in descriptions, shipped in `robots/` and compiled in so the binaries need no data files.
pub const BUILTIN_ROBOTS: &[(&str, &str)] = &[
    (
        "mini-cheetah",
        include_str!("../../robots/mini-cheetah.yaml"),
    ),
    (
        "mini-cheetah-paper",
        include_str!("../../robots/mini-cheetah-paper.yaml"),
    ),
];

impl RobotDescription {
    /// Loads and validates a description file.
    pub fn load(path: &Path) -> Result<Self, RobotError> {
        let robot: Self = yaml::load(path)?;
        robot.validate(path)?;
        Ok(robot)
    }

    /// Parses and validates a description from text; `origin` names it in errors.
    pub fn from_yaml_str(text: &str, origin: &Path) -> Result<Self, RobotError> {
        let robot: Self = yaml::from_str(text, origin)?;
        robot.validate(origin)?;
        Ok(robot)
    }

    /// One of [`BUILTIN_ROBOTS`] by name.
    pub fn builtin(name: &str) -> Result<Self, RobotError> {
        match BUILTIN_ROBOTS.iter().find(|(n, _)| *n == name) {
            Some((n, text)) => Self::from_yaml_str(text, Path::new(&format!("builtin:{n}"))),
            None => Err(RobotError::Unknown {
                name: name.to_string(),
                known: BUILTIN_ROBOTS
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", "),
            }),
        }
    }

    /// A `--robot` argument: a built-in name, or else a path to a YAML file.
    pub fn resolve(name_or_path: &str) -> Result<Self, RobotError> {
        if BUILTIN_ROBOTS.iter().any(|(n, _)| *n == name_or_path) {
            return Self::builtin(name_or_path);
        }
        let path = Path::new(name_or_path);
        if path.exists() {
            Self::load(path)
        } else {
            Self::builtin(name_or_path)
        }
    }

    /// The single rigid body's inertia, body frame about the CoM, diagonal (Ixx, Iyy, Izz),
    /// kg m^2: the multibody's with its joints locked at the stand posture
    /// (`com::composite_inertia_body`), unless the description gives its own.
    pub fn srb_inertia_body_diag_kg_m2(&self) -> [f64; 3] {
        if let Some(d) = self.srb.inertia_body_diag_kg_m2 {
            return d;
        }
        // Every leg at the stand posture, as the controller stands.
        let q = std::array::from_fn(|i| self.stand_q_rad[i % 3]);
        let (_, _, i) = super::com::composite_inertia_body(self, &q);
        [i[(0, 0)], i[(1, 1)], i[(2, 2)]]
    }

    /// Total mass of the multibody model (trunk, links and rotors of four legs), kg.
    pub fn multibody_mass_kg(&self) -> f64 {
        self.body.mass_kg
            + NUM_LEGS as f64
                * (self.abad_link.mass_kg
                    + self.hip_link.mass_kg
                    + self.knee_link.mass_kg
                    + 3.0 * self.rotors.mass_kg)
    }

    /// Ab/ad pivot of `leg` in the body frame, m.
    pub fn abad_pivot_body_m(&self, leg: usize) -> [f64; 3] {
        let p = self.legs.abad_pivot_body_m;
        [front_sign(leg) * p[0], side_sign(leg) * p[1], p[2]]
    }

    /// Checks the physics of the numbers; `origin` names the description in errors.
    pub fn validate(&self, origin: &Path) -> Result<(), RobotError> {
        let bad = |field: &str, reason: String| RobotError::Invalid {
            origin: origin.to_path_buf(),
            field: field.to_string(),
            reason,
        };
        let positive = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(field, format!("must be a finite number > 0, got {v}")))
            }
        };
        let non_negative = |field: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(bad(field, format!("must be a finite number >= 0, got {v}")))
            }
        };
        let finite3 = |field: &str, v: &[f64; 3]| {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(bad(field, format!("must be finite, got {v:?}")))
            }
        };
        if self.name.trim().is_empty() {
            return Err(bad("name", "must not be empty".into()));
        }
        positive("srb.mass_kg", self.srb.mass_kg)?;
        for (i, v) in self
            .srb
            .inertia_body_diag_kg_m2
            .iter()
            .flatten()
            .enumerate()
        {
            positive(&format!("srb.inertia_body_diag_kg_m2[{i}]"), *v)?;
        }
        if let Some(d) = self.srb.inertia_body_diag_kg_m2 {
            check_triangle(d).map_err(|reason| bad("srb.inertia_body_diag_kg_m2", reason))?;
        }
        for (name, link) in [
            ("body", &self.body),
            ("abad_link", &self.abad_link),
            ("hip_link", &self.hip_link),
            ("knee_link", &self.knee_link),
        ] {
            positive(&format!("{name}.mass_kg"), link.mass_kg)?;
            finite3(&format!("{name}.com_link_m"), &link.com_link_m)?;
            check_inertia(&link.inertia_com_kg_m2)
                .map_err(|reason| bad(&format!("{name}.inertia_com_kg_m2"), reason))?;
        }
        // The trunk is one rigid body: its principal moments obey the triangle inequality (the
        // leg links are exempt, see check_inertia).
        let trunk = nalgebra::Matrix3::from_fn(|r, c| self.body.inertia_com_kg_m2[r][c]);
        let principal = trunk.symmetric_eigenvalues();
        check_triangle([principal[0], principal[1], principal[2]])
            .map_err(|reason| bad("body.inertia_com_kg_m2", reason))?;
        let total = self.multibody_mass_kg();
        if total > MAX_ROBOT_MASS_KG {
            return Err(bad(
                "body.mass_kg",
                format!(
                    "the robot's links and rotors add up to {total} kg, more than {MAX_ROBOT_MASS_KG} kg"
                ),
            ));
        }
        if (self.srb.mass_kg - total).abs() > SRB_MASS_TOL_KG {
            return Err(bad(
                "srb.mass_kg",
                format!(
                    "{} kg, but the multibody model (body, links and rotors) weighs {total} kg: they describe one robot",
                    self.srb.mass_kg
                ),
            ));
        }
        for (i, v) in self.body_size_m.iter().enumerate() {
            positive(&format!("body_size_m[{i}]"), *v)?;
        }
        let g = &self.legs;
        positive("legs.abad_link_m", g.abad_link_m)?;
        positive("legs.hip_link_m", g.hip_link_m)?;
        positive("legs.knee_link_m", g.knee_link_m)?;
        non_negative("legs.knee_offset_y_m", g.knee_offset_y_m)?;
        non_negative("legs.foot_radius_m", g.foot_radius_m)?;
        finite3("legs.abad_pivot_body_m", &g.abad_pivot_body_m)?;
        finite3("legs.abad_rotor_body_m", &g.abad_rotor_body_m)?;
        finite3("legs.hip_rotor_abad_m", &g.hip_rotor_abad_m)?;
        finite3("legs.knee_rotor_thigh_m", &g.knee_rotor_thigh_m)?;
        if g.abad_pivot_body_m[0] <= 0.0 || g.abad_pivot_body_m[1] <= 0.0 {
            return Err(bad(
                "legs.abad_pivot_body_m",
                "is the front-left pivot: x and y must be > 0".into(),
            ));
        }
        non_negative("rotors.mass_kg", self.rotors.mass_kg)?;
        for i in 0..3 {
            non_negative(
                &format!("rotors.inertia_diag_kg_m2[{i}]"),
                self.rotors.inertia_diag_kg_m2[i],
            )?;
            positive(
                &format!("rotors.gear_ratio[{i}]"),
                self.rotors.gear_ratio[i],
            )?;
        }
        let m = &self.motor;
        positive("motor.kt_n_m_per_a", m.kt_n_m_per_a)?;
        positive("motor.resistance_ohm", m.resistance_ohm)?;
        positive("motor.battery_voltage_v", m.battery_voltage_v)?;
        positive("motor.motor_tau_max_n_m", m.motor_tau_max_n_m)?;
        non_negative("motor.joint_damping_n_m_s", m.joint_damping_n_m_s)?;
        non_negative("motor.joint_dry_friction_n_m", m.joint_dry_friction_n_m)?;
        let j = &self.joints;
        for i in 0..3 {
            finite3("joints.q_min_rad", &j.q_min_rad)?;
            finite3("joints.q_max_rad", &j.q_max_rad)?;
            if j.q_min_rad[i] >= j.q_max_rad[i] {
                return Err(bad(
                    &format!("joints.q_min_rad[{i}]"),
                    format!(
                        "must be below joints.q_max_rad[{i}] ({} >= {})",
                        j.q_min_rad[i], j.q_max_rad[i]
                    ),
                ));
            }
            positive(&format!("joints.qd_max_rad_s[{i}]"), j.qd_max_rad_s[i])?;
            positive(&format!("joints.tau_max_n_m[{i}]"), j.tau_max_n_m[i])?;
            let q = self.stand_q_rad[i];
            if !(q.is_finite() && q >= j.q_min_rad[i] && q <= j.q_max_rad[i]) {
                return Err(bad(
                    &format!("stand_q_rad[{i}]"),
                    format!(
                        "{q} is outside the joint limits [{}, {}]",
                        j.q_min_rad[i], j.q_max_rad[i]
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// The principal moments of a rigid body: each at most the sum of the other two (relative slack
/// 1e-9 for rounding).
fn check_triangle(m: [f64; 3]) -> Result<(), String> {
    for k in 0..3 {
        let (a, b, c) = (m[k], m[(k + 1) % 3], m[(k + 2) % 3]);
        if a > (b + c) * (1.0 + 1e-9) {
            return Err(format!(
                "principal moments {m:?} break the triangle inequality ({a} > {b} + {c}): no rigid body has them"
            ));
        }
    }
    Ok(())
}

/// A rotational inertia must be symmetric and positive definite (Sylvester's criterion). The
/// triangle inequality of the principal moments is not enforced: upstream's own thigh inertia
/// (principal moments 1.79e-3, 2.30e-3, 0.41e-3) violates it, and the description keeps upstream's
/// numbers as they are.
fn check_inertia(i: &[[f64; 3]; 3]) -> Result<(), String> {
    if i.iter().flatten().any(|v| !v.is_finite()) {
        return Err("must be finite".into());
    }
    for (r, row) in i.iter().enumerate() {
        for (c, &a) in row.iter().enumerate() {
            let b = i[c][r];
            if (a - b).abs() > 1e-12 * (1.0 + a.abs()) {
                return Err(format!(
                    "must be symmetric: [{r}][{c}] = {a} but [{c}][{r}] = {b}"
                ));
            }
        }
    }
    let m = nalgebra::Matrix3::from_fn(|r, c| i[r][c]);
    let d1 = m[(0, 0)];
    let d2 = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
    let d3 = m.determinant();
    if d1 <= 0.0 || d2 <= 0.0 || d3 <= 0.0 {
        return Err("must be positive definite".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_load_and_validate() {
        for (name, _) in BUILTIN_ROBOTS {
            let r = RobotDescription::builtin(name).unwrap();
            assert_eq!(&r.name, name);
        }
    }

    #[test]
    fn upstream_multibody_mass_is_about_nine_kg() {
        let r = RobotDescription::builtin("mini-cheetah").unwrap();
        let m = r.multibody_mass_kg();
        // 3.3 + 4 * (0.54 + 0.634 + 0.064 + 3 * 0.055) = 8.912 kg
        assert!((m - 8.912).abs() < 1e-9, "{m}");
    }

    #[test]
    fn missing_field_names_file_and_field() {
        let text = BUILTIN_ROBOTS[0]
            .1
            .replace("battery_voltage_v", "battery_volts");
        let e = RobotDescription::from_yaml_str(&text, Path::new("edited.yaml")).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("edited.yaml"), "{msg}");
        assert!(
            msg.contains("battery_volts") || msg.contains("battery_voltage_v"),
            "{msg}"
        );
    }

    #[test]
    fn negative_mass_is_refused_with_field() {
        let mut r = RobotDescription::builtin("mini-cheetah").unwrap();
        r.knee_link.mass_kg = -0.1;
        let msg = r.validate(Path::new("r.yaml")).unwrap_err().to_string();
        assert!(msg.contains("knee_link.mass_kg"), "{msg}");
        let mut r = RobotDescription::builtin("mini-cheetah").unwrap();
        r.joints.q_min_rad[2] = f64::NAN;
        assert!(r.validate(Path::new("r.yaml")).is_err());
        let mut r = RobotDescription::builtin("mini-cheetah").unwrap();
        r.body.inertia_com_kg_m2[0][0] = -1.0e-3;
        let msg = r.validate(Path::new("r.yaml")).unwrap_err().to_string();
        assert!(
            msg.contains("body.inertia_com_kg_m2") && msg.contains("definite"),
            "{msg}"
        );
    }

    #[test]
    fn nan_and_wrong_types_in_yaml_are_refused() {
        let text = BUILTIN_ROBOTS[0].1;
        for (from, to, field) in [
            ("  mass_kg: 3.3", "  mass_kg: .nan", "body.mass_kg"),
            (
                "  hip_link_m: 0.209",
                "  hip_link_m: .inf",
                "legs.hip_link_m",
            ),
            (
                "stand_q_rad: [0.0, -0.8, 1.6]",
                "stand_q_rad: [0.0, .nan, 1.6]",
                "stand_q_rad[1]",
            ),
            ("  knee_link_m: 0.195", "  knee_link_m: long", "knee_link_m"),
            (
                "  gear_ratio: [6.0, 6.0, 9.33]",
                "  gear_ratio: [6.0, 6.0]",
                "gear_ratio",
            ),
        ] {
            assert!(text.contains(from), "{from}");
            let edited = text.replacen(from, to, 1);
            let msg = RobotDescription::from_yaml_str(&edited, Path::new("bad.yaml"))
                .unwrap_err()
                .to_string();
            assert!(
                msg.contains("bad.yaml") && msg.contains(field),
                "{to}: {msg}"
            );
        }
    }

    proptest::proptest! {
        /// Truncated or corrupted files give an error or a validated description, never a panic.
        #[test]
        fn corrupted_yaml_never_panics(cut in 0usize..4000, at in 0usize..4000, byte in 0u8..128) {
            let text = BUILTIN_ROBOTS[0].1;
            let cut = cut.min(text.len());
            let mut bytes = text.as_bytes()[..cut].to_vec();
            if !bytes.is_empty() {
                let i = at % bytes.len();
                bytes[i] = byte;
            }
            let edited = String::from_utf8_lossy(&bytes);
            if let Ok(r) = RobotDescription::from_yaml_str(&edited, Path::new("x.yaml")) {
                proptest::prop_assert!(r.validate(Path::new("x.yaml")).is_ok());
            }
        }
    }

    #[test]
    fn impossible_masses_and_inertias_are_refused_with_field() {
        let refused = |edit: fn(&mut RobotDescription), field: &str| {
            let mut r = RobotDescription::builtin("mini-cheetah").unwrap();
            edit(&mut r);
            let msg = r.validate(Path::new("r.yaml")).unwrap_err().to_string();
            assert!(msg.contains(&format!("field `{field}`")), "{field}: {msg}");
        };
        refused(|r| r.body.mass_kg = 1e300, "body.mass_kg");
        refused(|r| r.srb.mass_kg = 5.0, "srb.mass_kg");
        refused(
            |r| r.srb.inertia_body_diag_kg_m2 = Some([0.01, 0.02, 0.5]),
            "srb.inertia_body_diag_kg_m2",
        );
        refused(
            |r| r.body.inertia_com_kg_m2 = [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.5]],
            "body.inertia_com_kg_m2",
        );
    }

    #[test]
    fn unknown_name_lists_builtins() {
        let msg = RobotDescription::resolve("no-such-robot")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("mini-cheetah-paper"), "{msg}");
    }
}
