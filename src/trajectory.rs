//! The trajectory file: a planned jump as frames at a fixed rate (time, phase, body pose and
//! velocity, per-joint q, qd, tau, foot forces, contact flags) with a versioned header. JSON, written
//! atomically, read in one call by the controller; the format is documented in
//! `docs/task-format.md`.
use crate::planner::model::{Aim, Phase};
use crate::planner::task::ResolvedTask;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Value of the `format` field.
pub const TRAJECTORY_FORMAT: &str = "cheetah-jump-trajectory";
/// Current version of the format; readers refuse other versions.
pub const TRAJECTORY_VERSION: u32 = 1;
/// Largest step of a joint angle or of the rotation between two frames beyond what the frames'
/// own rates explain, rad; the checker applies the same rule, and the planner's stance IK in a
/// flip (docs/task-format.md).
pub const MAX_FRAME_STEP_RAD: f64 = 0.1;
/// How far joint `i` moves from frame `a` to the next frame `b` beyond what their rates explain
/// (`|dq| - max |qd| dt`), rad: the file may hold at most [`MAX_FRAME_STEP_RAD`]
/// (`Trajectory::validate`, and the planner's checker).
pub fn unexplained_joint_step_rad(a: &Frame, b: &Frame, i: usize, dt_s: f64) -> f64 {
    let rate = a.qd_rad_s[i].abs().max(b.qd_rad_s[i].abs());
    (b.q_rad[i] - a.q_rad[i]).abs() - rate * dt_s
}
/// Tolerance on the norm of a frame's quaternion and of the rotation axis.
pub const UNIT_TOL: f64 = 1e-6;

/// One frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Frame {
    /// Time since the start of the push, s.
    pub t_s: f64,
    pub phase: Phase,
    pub com_pos_world_m: [f64; 3],
    pub com_vel_world_m_s: [f64; 3],
    /// Body orientation, quaternion (w, x, y, z), world from body.
    pub quat_wxyz: [f64; 4],
    /// Rotation about the motion's axis (`Trajectory::rotation_axis_world`), unwrapped, rad.
    pub rotation_rad: f64,
    pub omega_body_rad_s: [f64; 3],
    /// Joint angles, rates and feed-forward torques, index leg * 3 + joint (0 FR, 1 FL, 2 HR, 3 HL;
    /// ab/ad, hip, knee).
    pub q_rad: [f64; 12],
    pub qd_rad_s: [f64; 12],
    pub tau_n_m: [f64; 12],
    /// Ground reaction force on each foot (the force the ground applies), world frame, N.
    pub grf_world_n: [[f64; 3]; 4],
    pub contact: [bool; 4],
}

/// Phase boundaries, s.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhaseTimes {
    /// End of the four-feet phase.
    pub four_feet_end_s: f64,
    /// Takeoff (end of the two-feet phase; equal to four_feet_end_s for the yaw spin).
    pub takeoff_s: f64,
    /// Touchdown.
    pub touchdown_s: f64,
    /// End of the file (touchdown plus the landing hold).
    pub end_s: f64,
}

/// A planned jump.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trajectory {
    pub format: String,
    pub version: u32,
    /// Name of the robot description it was planned for.
    pub robot: String,
    /// The task with its defaults filled in.
    pub task: ResolvedTask,
    /// Frame period, s (frames are at t = k * dt_s).
    pub dt_s: f64,
    /// Unit axis (world) of `Frame::rotation_rad`.
    pub rotation_axis_world: [f64; 3],
    pub phase_times: PhaseTimes,
    /// The design vector and the names of its components.
    pub design: Vec<f64>,
    pub design_names: Vec<String>,
    /// Joint energy of the plan up to touchdown, J.
    pub energy_j: f64,
    /// The plan's CoM position at touchdown, world, m, and its rotation then, rad: the task's
    /// target plus `aim` (see [`Trajectory::target`]).
    pub landing_com_world_m: [f64; 3],
    pub landing_rotation_rad: f64,
    /// How far from the task's target the plan aims, when it was refined against the closed loop.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aim: Option<Aim>,
    /// The inertia about the rotation axis the plan's four-feet and two-feet phases turn the trunk
    /// against, kg m^2, when the planner held the stance feet (`JumpProblem::held_feet_stance`);
    /// absent, the rigid body's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub held_feet_inertia_kg_m2: Option<[f64; 2]>,
    pub frames: Vec<Frame>,
}

/// A trajectory file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: not a trajectory file: {source}")]
    Parse {
        path: String,
        source: serde_json::Error,
    },
    #[error("{path}: field `{field}`: {reason}")]
    Invalid {
        path: String,
        field: String,
        reason: String,
    },
}

impl Trajectory {
    /// Time of the last frame, s (0 for a trajectory without frames).
    pub fn duration_s(&self) -> f64 {
        self.frames.len().saturating_sub(1) as f64 * self.dt_s
    }

    /// For a plan with held stance feet, the trunk axis (0 x, 1 y, 2 z) of the motion's rotation
    /// and the inertia about it, kg m^2, that phase `phase` turns the trunk against
    /// (`held_feet_inertia_kg_m2`); `None` for a rigid body's plan and outside the stance.
    pub fn held_inertia_axis(&self, phase: Phase) -> Option<(usize, f64)> {
        let [four, two] = self.held_feet_inertia_kg_m2?;
        let inertia = match phase {
            Phase::FourFeet => four,
            Phase::TwoFeet => two,
            Phase::Flight | Phase::Landing => return None,
        };
        Some((self.task.motion.plane().rotation_axis_index(), inertia))
    }

    /// The task's target: the CoM position at touchdown, world, m, and the rotation about
    /// `rotation_axis_world`, rad (the plan's landing without its aim).
    pub fn target(&self) -> ([f64; 3], f64) {
        let mut p = self.landing_com_world_m;
        let Some(aim) = self.aim else {
            return (p, self.landing_rotation_rad);
        };
        if let Some(axis) = self.task.motion.plane().travel_axis() {
            p[axis] -= aim.travel_m;
        }
        (p, self.landing_rotation_rad - aim.rotation_rad)
    }

    /// Reads and checks a trajectory file (one read, one parse).
    pub fn load(path: &Path) -> Result<Self, TrajectoryError> {
        let p = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| TrajectoryError::Io {
            path: p.clone(),
            source,
        })?;
        let t: Trajectory =
            serde_json::from_slice(&bytes).map_err(|source| TrajectoryError::Parse {
                path: p.clone(),
                source,
            })?;
        t.validate(&p)?;
        Ok(t)
    }

    /// Writes the file atomically (temporary file, then rename).
    pub fn save(&self, path: &Path) -> Result<(), TrajectoryError> {
        let p = path.display().to_string();
        let text = serde_json::to_string(self).map_err(|source| TrajectoryError::Parse {
            path: p.clone(),
            source,
        })?;
        crate::yaml::write_atomic(path, text.as_bytes())
            .map_err(|source| TrajectoryError::Io { path: p, source })
    }

    /// Header and frames consistent: format and version, a positive rate, frames at k * dt, every
    /// number finite (so no NaN reaches a motor command), and a content that agrees with itself:
    /// phases in order with a flight and the end at the last frame, a non-negative energy, one
    /// name per design value, unit quaternions and axis, no joint angle or rotation jumping
    /// between frames by more than their rates explain.
    pub fn validate(&self, path: &str) -> Result<(), TrajectoryError> {
        let bad = |field: &str, reason: String| TrajectoryError::Invalid {
            path: path.to_string(),
            field: field.to_string(),
            reason,
        };
        if self.format != TRAJECTORY_FORMAT {
            return Err(bad(
                "format",
                format!("expected `{TRAJECTORY_FORMAT}`, got `{}`", self.format),
            ));
        }
        if self.version != TRAJECTORY_VERSION {
            return Err(bad(
                "version",
                format!(
                    "this build reads version {TRAJECTORY_VERSION}, got {}",
                    self.version
                ),
            ));
        }
        if !(self.dt_s.is_finite() && self.dt_s > 0.0) {
            return Err(bad("dt_s", format!("must be > 0, got {}", self.dt_s)));
        }
        if self.frames.is_empty() {
            return Err(bad("frames", "no frames".into()));
        }
        if let Some(held) = self.held_feet_inertia_kg_m2 {
            if !held.iter().all(|i| i.is_finite() && *i > 0.0) {
                return Err(bad(
                    "held_feet_inertia_kg_m2",
                    format!("must be two inertias > 0 kg m^2, got {held:?}"),
                ));
            }
        }
        for (k, f) in self.frames.iter().enumerate() {
            if (f.t_s - k as f64 * self.dt_s).abs() > 1e-9 {
                return Err(bad(
                    &format!("frames[{k}].t_s"),
                    format!("{} is not {k} * dt_s", f.t_s),
                ));
            }
            let nums = f
                .com_pos_world_m
                .iter()
                .chain(&f.com_vel_world_m_s)
                .chain(&f.quat_wxyz)
                .chain(&f.omega_body_rad_s)
                .chain(&f.q_rad)
                .chain(&f.qd_rad_s)
                .chain(&f.tau_n_m)
                .chain(f.grf_world_n.iter().flatten())
                .chain(std::iter::once(&f.rotation_rad));
            if nums.into_iter().any(|v| !v.is_finite()) {
                return Err(bad(
                    &format!("frames[{k}]"),
                    "holds a non-finite number".into(),
                ));
            }
            let norm = f.quat_wxyz.iter().map(|v| v * v).sum::<f64>().sqrt();
            if (norm - 1.0).abs() > UNIT_TOL {
                return Err(bad(
                    &format!("frames[{k}].quat_wxyz"),
                    format!("is not a unit quaternion (norm {norm})"),
                ));
            }
        }
        for (k, w) in self.frames.windows(2).enumerate() {
            let (a, b) = (&w[0], &w[1]);
            for i in 0..a.q_rad.len() {
                if unexplained_joint_step_rad(a, b, i, self.dt_s) > MAX_FRAME_STEP_RAD {
                    let step = (b.q_rad[i] - a.q_rad[i]).abs();
                    let rate = a.qd_rad_s[i].abs().max(b.qd_rad_s[i].abs());
                    return Err(bad(
                        &format!("frames[{}].q_rad[{i}]", k + 1),
                        format!(
                            "jumps by {step:.3} rad from the frame before, at rates of at most {rate:.3} rad/s"
                        ),
                    ));
                }
            }
            let omega = |f: &Frame| f.omega_body_rad_s.iter().map(|v| v * v).sum::<f64>().sqrt();
            let step = (b.rotation_rad - a.rotation_rad).abs();
            if step > omega(a).max(omega(b)) * self.dt_s + MAX_FRAME_STEP_RAD {
                return Err(bad(
                    &format!("frames[{}].rotation_rad", k + 1),
                    format!("jumps by {step:.3} rad from the frame before"),
                ));
            }
        }
        let axis = self.rotation_axis_world;
        let axis_norm = axis.iter().map(|v| v * v).sum::<f64>().sqrt();
        let unit = (axis_norm - 1.0).abs() <= UNIT_TOL;
        if !unit {
            return Err(bad(
                "rotation_axis_world",
                format!("must be a unit vector, norm {axis_norm}"),
            ));
        }
        let pt = &self.phase_times;
        let last_t = self.duration_s();
        let times = [
            ("four_feet_end_s", pt.four_feet_end_s),
            ("takeoff_s", pt.takeoff_s),
            ("touchdown_s", pt.touchdown_s),
            ("end_s", pt.end_s),
        ];
        if let Some((name, v)) = times.iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
            return Err(bad(
                &format!("phase_times.{name}"),
                format!("must be finite and >= 0, got {v}"),
            ));
        }
        if !(pt.four_feet_end_s <= pt.takeoff_s && pt.takeoff_s < pt.touchdown_s) {
            return Err(bad(
                "phase_times",
                format!(
                    "four_feet_end_s <= takeoff_s < touchdown_s must hold, got {} {} {}",
                    pt.four_feet_end_s, pt.takeoff_s, pt.touchdown_s
                ),
            ));
        }
        if pt.touchdown_s > pt.end_s || (pt.end_s - last_t).abs() > 0.5 * self.dt_s {
            return Err(bad(
                "phase_times.end_s",
                format!(
                    "must be the last frame's time {last_t} s (after touchdown_s {}), got {}",
                    pt.touchdown_s, pt.end_s
                ),
            ));
        }
        if !(self.energy_j.is_finite() && self.energy_j >= 0.0) {
            return Err(bad(
                "energy_j",
                format!("must be finite and >= 0, got {}", self.energy_j),
            ));
        }
        if self.design.len() != self.design_names.len() {
            return Err(bad(
                "design",
                format!(
                    "{} values for {} names (design_names)",
                    self.design.len(),
                    self.design_names.len()
                ),
            ));
        }
        let header = self
            .design
            .iter()
            .chain(&self.landing_com_world_m)
            .chain(std::iter::once(&self.landing_rotation_rad));
        if header.into_iter().any(|v| !v.is_finite()) {
            return Err(bad(
                "design",
                "design, landing_com_world_m or landing_rotation_rad holds a non-finite number"
                    .into(),
            ));
        }
        if let Some(aim) = &self.aim {
            if !(aim.travel_m.is_finite() && aim.rotation_rad.is_finite()) {
                return Err(bad("aim", "holds a non-finite number".into()));
            }
        }
        Ok(())
    }
}
