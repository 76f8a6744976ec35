//! Import of Cheetah-Software's offline jump plans (`mc_flip.dat`, `front_jump_pitchup_v2.dat`):
//! raw little-endian float32, 22 columns a frame, no header, 1 ms a frame, planned for a planar
//! two-pair model (front pair, rear pair). Columns (upstream's
//! `FSM_State_BackFlip`, mit-biomimetics/Cheetah-Software c71c5a1; copies in `data/cheetah-software/`):
//! 0-2 body x, z, pitch; 3-6 front hip, front knee, rear hip, rear knee; 7-13 the rates of 0-6;
//! 14-17 the four pair torques; 18-21 front Fx, Fz, rear Fx, Fz (zero in flight). The per-leg
//! mapping (`1.2 tau / 2`, ab/ad at zero) is the stock controller's.
use crate::controller::JointTargets;
use crate::robot::NUM_LEGS;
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
}

/// An imported plan (f64 inside).
#[derive(Clone, Debug, PartialEq)]
pub struct DatPlan {
    frames: Vec<[f64; DAT_COLUMNS]>,
}

impl DatPlan {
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
