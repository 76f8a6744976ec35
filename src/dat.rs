//! Import of Cheetah-Software's offline jump plans (`mc_flip.dat`, `front_jump_pitchup_v2.dat`):
//! raw little-endian float32, 22 columns a frame, no header, 1 ms a frame, planned for a planar
//! two-pair model (front pair, rear pair). Columns (upstream's
//! `FSM_State_BackFlip`, mit-biomimetics/Cheetah-Software c71c5a1; copies in `data/cheetah-software/`):
//! 0-2 body x, z, pitch; 3-6 front hip, front knee, rear hip, rear knee; 7-13 the rates of 0-6;
//! 14-17 the four pair torques; 18-21 front Fx, Fz, rear Fx, Fz (zero in flight). The per-leg
//! mapping (`1.2 tau / 2`, ab/ad at zero) is the stock controller's.
//!
//! Export ([`DatPlan::from_trajectory`], `jump-library export-dat`) is the inverse, so that
//! upstream's `FSM_State_BackFlip`/`FrontJump` can play our sagittal plans: the plan resampled at
//! 1 ms, a pair's joints those of its legs (equal in a sagittal plan: the export refuses one whose
//! left and right legs differ or whose ab/ad angles leave zero; the ab/ad feed-forward, which holds
//! the legs' weight sideways, has no column and is dropped: upstream holds ab/ad at zero by its
//! joint PD), a pair's torque the sum of its two legs'
//! (the stock controller then sends `1.2 tau / 2` per leg: 1.2 times our torque), a pair's force
//! minus the sum of its feet's ground reaction (upstream's files hold the force the legs push with:
//! Fz < 0 in stance), the body x, z and pitch from the start of the plan.
use crate::controller::JointTargets;
use crate::planner::task::MotionPlane;
use crate::robot::NUM_LEGS;
use crate::trajectory::Trajectory;
use std::path::Path;

/// Floats in a frame.
pub const DAT_COLUMNS: usize = 22;
/// Bytes in a frame.
pub const DAT_FRAME_BYTES: usize = 4 * DAT_COLUMNS;
/// Time between frames, s.
pub const DAT_FRAME_DT_S: f64 = 0.001;
/// The stock controller's feed-forward multiplier (it sends `1.2 * tau / 2` per leg).
pub const STOCK_TAU_SCALE: f64 = 1.2;

pub const COL_BODY_X: usize = 0;
pub const COL_BODY_Z: usize = 1;
pub const COL_BODY_PITCH: usize = 2;
pub const COL_FRONT_HIP: usize = 3;
pub const COL_FRONT_KNEE: usize = 4;
pub const COL_REAR_HIP: usize = 5;
pub const COL_REAR_KNEE: usize = 6;
/// Rate of column c (c in 0..7) is column c + `COL_RATE_OFFSET`.
pub const COL_RATE_OFFSET: usize = 7;
pub const COL_TAU_FRONT_HIP: usize = 14;
pub const COL_TAU_FRONT_KNEE: usize = 15;
pub const COL_TAU_REAR_HIP: usize = 16;
pub const COL_TAU_REAR_KNEE: usize = 17;
pub const COL_FORCE_FRONT_X: usize = 18;
pub const COL_FORCE_FRONT_Z: usize = 19;
pub const COL_FORCE_REAR_X: usize = 20;
pub const COL_FORCE_REAR_Z: usize = 21;

/// A pair force above this is planned contact, N.
pub const CONTACT_FORCE_N: f64 = 1e-3;

/// A plan file could not be imported.
#[derive(Debug, thiserror::Error)]
pub enum DatError {
    #[error("{path}: cannot read: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: {len} bytes is not a positive whole number of {DAT_FRAME_BYTES}-byte frames ({DAT_COLUMNS} float32)")]
    Length { path: String, len: usize },
    #[error("{path}: frame {frame} column {column} is not finite")]
    NonFinite {
        path: String,
        frame: usize,
        column: usize,
    },
    #[error("{path}: cannot write: {source}")]
    Write {
        path: String,
        source: std::io::Error,
    },
    #[error("a {motion} is not a sagittal motion: a .dat holds a planar plan (front jump, rear jump, front or back flip)")]
    NotSagittal {
        motion: crate::planner::task::MotionKind,
    },
    #[error("frame at {t_s} s: {what} (a .dat holds one front and one rear pair, ab/ad at zero)")]
    NotPlanar { t_s: f64, what: String },
}

/// Largest difference between the two legs of a pair (hip and knee angle, rate, torque), and
/// largest ab/ad angle or rate, a plan may have and still be exported (rad, rad/s, N m).
pub const PLANAR_TOL: f64 = 1e-6;

/// An imported plan (f64 inside).
#[derive(Clone, Debug, PartialEq)]
pub struct DatPlan {
    frames: Vec<[f64; DAT_COLUMNS]>,
}

impl DatPlan {
    /// A sagittal trajectory as upstream's frames: 1 ms apart from the plan's first frame to its
    /// last (linear interpolation between the plan's frames), columns as in the module docs.
    pub fn from_trajectory(traj: &Trajectory) -> Result<Self, DatError> {
        let motion = traj.task.motion;
        if motion.plane() != MotionPlane::Sagittal {
            return Err(DatError::NotSagittal { motion });
        }
        let first = traj.frames.first().ok_or(DatError::NotPlanar {
            t_s: 0.0,
            what: "the plan has no frames".into(),
        })?;
        let last_t = traj.frames.last().map_or(0.0, |f| f.t_s);
        let n = (last_t / DAT_FRAME_DT_S + 1e-9).floor() as usize + 1;
        // Pitch about +y: the plan's rotation about its axis, which is +-y for a sagittal motion.
        let pitch_sign = traj.rotation_axis_world[1];
        let mut frames = Vec::with_capacity(n);
        for k in 0..n {
            let t = k as f64 * DAT_FRAME_DT_S;
            let u = (t / traj.dt_s).max(0.0);
            let i = (u.floor() as usize).min(traj.frames.len() - 1);
            let j = (i + 1).min(traj.frames.len() - 1);
            let w = if i == j { 0.0 } else { u - i as f64 };
            let (a, b) = (&traj.frames[i], &traj.frames[j]);
            let lerp = |x: f64, y: f64| x + w * (y - x);
            for leg in 0..NUM_LEGS {
                let o = 3 * leg;
                let abad = [a.q_rad[o], a.qd_rad_s[o]];
                if abad.iter().any(|v| v.abs() > PLANAR_TOL) {
                    return Err(DatError::NotPlanar {
                        t_s: a.t_s,
                        what: format!("leg {leg}'s ab/ad is not at zero ({abad:?})"),
                    });
                }
            }
            for (left, right) in [(0, 1), (2, 3)] {
                for c in 1..3 {
                    let (l, r) = (3 * left + c, 3 * right + c);
                    let d = (a.q_rad[l] - a.q_rad[r])
                        .abs()
                        .max((a.qd_rad_s[l] - a.qd_rad_s[r]).abs())
                        .max((a.tau_n_m[l] - a.tau_n_m[r]).abs());
                    if d > PLANAR_TOL {
                        return Err(DatError::NotPlanar {
                            t_s: a.t_s,
                            what: format!("legs {left} and {right} differ by {d} at joint {c}"),
                        });
                    }
                }
            }
            let mut row = [0.0; DAT_COLUMNS];
            row[COL_BODY_X] =
                lerp(a.com_pos_world_m[0], b.com_pos_world_m[0]) - first.com_pos_world_m[0];
            row[COL_BODY_Z] =
                lerp(a.com_pos_world_m[2], b.com_pos_world_m[2]) - first.com_pos_world_m[2];
            row[COL_BODY_PITCH] =
                pitch_sign * (lerp(a.rotation_rad, b.rotation_rad) - first.rotation_rad);
            row[COL_BODY_X + COL_RATE_OFFSET] =
                lerp(a.com_vel_world_m_s[0], b.com_vel_world_m_s[0]);
            row[COL_BODY_Z + COL_RATE_OFFSET] =
                lerp(a.com_vel_world_m_s[2], b.com_vel_world_m_s[2]);
            row[COL_BODY_PITCH + COL_RATE_OFFSET] =
                lerp(a.omega_body_rad_s[1], b.omega_body_rad_s[1]);
            for (leg, hip, knee, tau_hip) in [
                (0, COL_FRONT_HIP, COL_FRONT_KNEE, COL_TAU_FRONT_HIP),
                (2, COL_REAR_HIP, COL_REAR_KNEE, COL_TAU_REAR_HIP),
            ] {
                for (c, col) in [(1, hip), (2, knee)] {
                    let q = 3 * leg + c;
                    row[col] = lerp(a.q_rad[q], b.q_rad[q]);
                    row[col + COL_RATE_OFFSET] = lerp(a.qd_rad_s[q], b.qd_rad_s[q]);
                    let pair = |f: &crate::trajectory::Frame| f.tau_n_m[q] + f.tau_n_m[q + 3];
                    row[tau_hip + c - 1] = lerp(pair(a), pair(b));
                }
            }
            for (leg, fx) in [(0, COL_FORCE_FRONT_X), (2, COL_FORCE_REAR_X)] {
                for (axis, col) in [(0, fx), (2, fx + 1)] {
                    let pair = |f: &crate::trajectory::Frame| {
                        -(f.grf_world_n[leg][axis] + f.grf_world_n[leg + 1][axis])
                    };
                    row[col] = lerp(pair(a), pair(b));
                }
            }
            if let Some(c) = row
                .iter()
                .position(|v| !v.is_finite() || v.abs() > f32::MAX as f64)
            {
                return Err(DatError::NonFinite {
                    path: "the plan".into(),
                    frame: k,
                    column: c,
                });
            }
            frames.push(row);
        }
        Ok(Self { frames })
    }

    /// The file's bytes: every frame's 22 columns as little-endian float32.
    pub fn to_bytes(&self) -> Vec<u8> {
        self.frames
            .iter()
            .flat_map(|row| row.iter().flat_map(|v| (*v as f32).to_le_bytes()))
            .collect()
    }

    /// Writes the file atomically (temporary file, then rename).
    pub fn save(&self, path: &Path) -> Result<(), DatError> {
        crate::yaml::write_atomic(path, &self.to_bytes()).map_err(|source| DatError::Write {
            path: path.display().to_string(),
            source,
        })
    }

    /// Reads a `.dat` file.
    pub fn load(path: &Path) -> Result<Self, DatError> {
        let p = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| DatError::Read {
            path: p.clone(),
            source,
        })?;
        Self::from_bytes(&bytes, &p)
    }

    /// Parses the bytes of a `.dat` file; `origin` names it in errors.
    pub fn from_bytes(bytes: &[u8], origin: &str) -> Result<Self, DatError> {
        if bytes.is_empty() || bytes.len() % DAT_FRAME_BYTES != 0 {
            return Err(DatError::Length {
                path: origin.to_string(),
                len: bytes.len(),
            });
        }
        let mut frames = Vec::with_capacity(bytes.len() / DAT_FRAME_BYTES);
        for (k, chunk) in bytes.chunks_exact(DAT_FRAME_BYTES).enumerate() {
            let mut row = [0.0; DAT_COLUMNS];
            for (c, (v, b)) in row.iter_mut().zip(chunk.chunks_exact(4)).enumerate() {
                let x = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
                if !x.is_finite() {
                    return Err(DatError::NonFinite {
                        path: origin.to_string(),
                        frame: k,
                        column: c,
                    });
                }
                *v = x as f64;
            }
            frames.push(row);
        }
        Ok(Self { frames })
    }

    /// Frames (never empty).
    pub fn frames(&self) -> &[[f64; DAT_COLUMNS]] {
        &self.frames
    }

    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Always false: a plan has at least one frame.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// One frame; `k` past the end gives the last frame.
    pub fn frame(&self, k: usize) -> &[f64; DAT_COLUMNS] {
        &self.frames[k.min(self.frames.len() - 1)]
    }

    /// Joint targets of frame `k` for the four legs: the front pair's (hip, knee) for legs 0 and 1,
    /// the rear pair's for legs 2 and 3, ab/ad at 0 (planar plan), feed-forward
    /// `tau_scale * tau_pair / 2` (the stock controller uses `STOCK_TAU_SCALE`).
    pub fn leg_targets(&self, k: usize, tau_scale: f64, out: &mut JointTargets) {
        let row = self.frame(k);
        for leg in 0..NUM_LEGS {
            let (hip, knee, tau_hip, tau_knee) = if leg < 2 {
                (
                    COL_FRONT_HIP,
                    COL_FRONT_KNEE,
                    COL_TAU_FRONT_HIP,
                    COL_TAU_FRONT_KNEE,
                )
            } else {
                (
                    COL_REAR_HIP,
                    COL_REAR_KNEE,
                    COL_TAU_REAR_HIP,
                    COL_TAU_REAR_KNEE,
                )
            };
            let o = leg * 3;
            out.q_rad[o] = 0.0;
            out.q_rad[o + 1] = row[hip];
            out.q_rad[o + 2] = row[knee];
            out.qd_rad_s[o] = 0.0;
            out.qd_rad_s[o + 1] = row[hip + COL_RATE_OFFSET];
            out.qd_rad_s[o + 2] = row[knee + COL_RATE_OFFSET];
            out.tau_n_m[o] = 0.0;
            out.tau_n_m[o + 1] = tau_scale * row[tau_hip] / 2.0;
            out.tau_n_m[o + 2] = tau_scale * row[tau_knee] / 2.0;
        }
    }

    /// Planned ground contact of each leg at frame `k`: its pair's force exceeds
    /// `CONTACT_FORCE_N`. (In flight `mc_flip.dat` holds not zeros but 2e-17 N and 7e-9 N.)
    pub fn contact(&self, k: usize) -> [bool; NUM_LEGS] {
        let row = self.frame(k);
        let on = |x: usize, z: usize| row[x].hypot(row[z]) > CONTACT_FORCE_N;
        let front = on(COL_FORCE_FRONT_X, COL_FORCE_FRONT_Z);
        let rear = on(COL_FORCE_REAR_X, COL_FORCE_REAR_Z);
        [front, front, rear, rear]
    }

    /// Planned body pitch at frame `k`, rad (about body y; a back flip goes negative).
    pub fn pitch_rad(&self, k: usize) -> f64 {
        self.frame(k)[COL_BODY_PITCH]
    }
}
