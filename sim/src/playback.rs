//! Open-loop playback of Cheetah-Software's offline jump plans (`mc_flip.dat` and friends) with
//! the stock backflip timeline of `FSM_State_BackFlip` / `BackFlipCtrl`, as the reference
//! (`cheetah-interface.md`) describes it: a short hold, the crouch to frame 0, playback of two
//! 1 ms frames per 2 ms tick with `1.2 tau / 2` per leg as feed-forward, then from frame 600 a
//! ramp over 50 frames to the landing posture with stiffer gains.
use cheetah_jump::controller::LegCommand;
use std::path::{Path, PathBuf};

/// Columns of a plan frame.
pub const PLAN_COLUMNS: usize = 22;
/// Control period of the stock controller, s.
pub const STOCK_CONTROL_DT_S: f64 = 0.002;

/// A plan file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error("{path}: cannot read: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {len} bytes is not a whole number of {PLAN_COLUMNS}-float frames")]
    Length { path: PathBuf, len: usize },
    #[error("{path}: frame {frame} column {column} is not finite")]
    NotFinite {
        path: PathBuf,
        frame: usize,
        column: usize,
    },
}

/// An offline plan: raw little-endian f32, 22 columns a frame, 1 ms a frame.
#[derive(Clone, Debug)]
pub struct Plan {
    pub frames: Vec<[f64; PLAN_COLUMNS]>,
}

impl Plan {
    pub fn load(path: &Path) -> Result<Self, PlanError> {
        let bytes = std::fs::read(path).map_err(|source| PlanError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_bytes(&bytes, path)
    }

    pub fn from_bytes(bytes: &[u8], origin: &Path) -> Result<Self, PlanError> {
        let frame_len = 4 * PLAN_COLUMNS;
        if bytes.is_empty() || bytes.len() % frame_len != 0 {
            return Err(PlanError::Length {
                path: origin.to_path_buf(),
                len: bytes.len(),
            });
        }
        let mut frames = Vec::with_capacity(bytes.len() / frame_len);
        for (f, chunk) in bytes.chunks_exact(frame_len).enumerate() {
            let mut row = [0.0; PLAN_COLUMNS];
            for (c, v) in row.iter_mut().enumerate() {
                let b = [
                    chunk[4 * c],
                    chunk[4 * c + 1],
                    chunk[4 * c + 2],
                    chunk[4 * c + 3],
                ];
                *v = f32::from_le_bytes(b) as f64;
                if !v.is_finite() {
                    return Err(PlanError::NotFinite {
                        path: origin.to_path_buf(),
                        frame: f,
                        column: c,
                    });
                }
            }
            frames.push(row);
        }
        Ok(Self { frames })
    }
}

/// Phases of the stock backflip.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FlipPhase {
    Hold,
    Crouch,
    Playback,
    Landing,
}

/// The stock backflip timeline over a plan.
#[derive(Clone, Debug)]
pub struct StockBackflip {
    pub plan: Plan,
    /// Joint angles the robot holds at entry (the first six ticks).
    pub q_entry: [f64; 12],
    pub hold_ticks: usize,
    /// Ticks of the crouch to frame 0 (2 s upstream).
    pub crouch_ticks: usize,
    pub tuck_frame: usize,
    pub ramp_end_frame: usize,
    pub tau_mult: f64,
}

impl StockBackflip {
    pub fn new(plan: Plan, q_entry: [f64; 12]) -> Self {
        Self {
            plan,
            q_entry,
            hold_ticks: 6,
            crouch_ticks: 1000,
            tuck_frame: 600,
            ramp_end_frame: 650,
            tau_mult: 1.2,
        }
    }

    /// First tick of the playback.
    pub fn playback_start_tick(&self) -> usize {
        self.hold_ticks + self.crouch_ticks
    }

    /// The plan frame that tick `tick` plays (two frames a tick), clamped to the last frame.
    pub fn frame_of_tick(&self, tick: usize) -> usize {
        let k = tick.saturating_sub(self.playback_start_tick());
        (2 * (k + 1)).min(self.plan.frames.len() - 1)
    }

    pub fn phase(&self, tick: usize) -> FlipPhase {
        if tick < self.hold_ticks {
            FlipPhase::Hold
        } else if tick < self.playback_start_tick() {
            FlipPhase::Crouch
        } else if self.frame_of_tick(tick) < self.tuck_frame {
            FlipPhase::Playback
        } else {
            FlipPhase::Landing
        }
    }

    /// The leg command of control tick `tick` (500 Hz).
    pub fn command(&self, tick: usize) -> LegCommand {
        let phase = self.phase(tick);
        if phase == FlipPhase::Hold {
            return LegCommand::joint_pd(self.q_entry, 20.0, 2.0);
        }
        let (frame, tau_mult) = match phase {
            FlipPhase::Crouch => (0, 0.0),
            _ => (self.frame_of_tick(tick), self.tau_mult),
        };
        let row = &self.plan.frames[frame];
        // Front pair: columns 3, 4 (angles), 10, 11 (rates), 14, 15 (torques); rear: 5, 6, 12,
        // 13, 16, 17.
        let mut q = [[0.0, row[3], row[4]], [0.0, row[5], row[6]]];
        let mut qd = [[0.0, row[10], row[11]], [0.0, row[12], row[13]]];
        let mut tau = [
            [0.0, tau_mult * row[14] / 2.0, tau_mult * row[15] / 2.0],
            [0.0, tau_mult * row[16] / 2.0, tau_mult * row[17] / 2.0],
        ];
        let (mut kp, mut kd) = (10.0, 1.0);
        let mut s = 0.0;
        if phase == FlipPhase::Landing {
            s = ((frame - self.tuck_frame) as f64 / (self.ramp_end_frame - self.tuck_frame) as f64)
                .min(1.0);
            let tuck = &self.plan.frames[self.tuck_frame];
            let q0 = [[0.0, tuck[3], tuck[4]], [0.0, tuck[5], tuck[6]]];
            let qf = [[0.0, -0.8425, 1.70], [0.0, -1.0525, 1.65]];
            for pair in 0..2 {
                for j in 0..3 {
                    q[pair][j] = (1.0 - s) * q0[pair][j] + s * qf[pair][j];
                }
            }
            qd = [[0.0; 3]; 2];
            tau = [[0.0; 3]; 2];
            kp = 25.0;
            kd = 1.5;
        }
        let mut cmd = LegCommand::default();
        for leg in 0..4 {
            let pair = leg / 2;
            for j in 0..3 {
                let i = leg * 3 + j;
                cmd.q_des_rad[i] = q[pair][j];
                cmd.qd_des_rad_s[i] = qd[pair][j];
                cmd.tau_ff_n_m[i] = tau[pair][j];
                cmd.kp_joint_n_m_rad[i] = kp;
                cmd.kd_joint_n_m_s_rad[i] = kd;
            }
            // Ab/ad splays outward by 0.2 rad over the landing ramp.
            cmd.q_des_rad[leg * 3] = s * 0.2 * cheetah_jump::robot::side_sign(leg);
        }
        cmd
    }
}
