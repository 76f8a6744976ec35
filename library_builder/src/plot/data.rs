//! What the plots and the animation draw, read once: the simulated run from an LCM log
//! (`simulator_state`, the ground truth, tagged with the controller's last `jump_status` state,
//! decoded with the generated `cheetah-lcm` types), the plan from a trajectory file, and the DE
//! convergence history (CSV of `jump-library plan --history`). Times are put on the plan's clock:
//! t = 0 where the jump starts (the plan's first frame; in the log, the sample before the first
//! TAKEOFF status, as `scripts/demo` and `jump-library verify` take it).
use super::PlotError;
use cheetah_jump::robot::{rot_world_body_from_quat_wxyz, rpy_from_rot_world_body};
use cheetah_jump::trajectory::Trajectory;
use cheetah_lcm::log::{LogError, LogReader};
use cheetah_lcm::{JumpStatusLcmt, SimulatorLcmt};
use nalgebra::{Rotation3, Vector3};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The channel of the simulator's ground truth.
pub const CH_SIMULATOR: &str = "simulator_state";
/// The channel of the controller's status.
pub const CH_STATUS: &str = "jump_status";

/// One pose of the robot: trunk origin, attitude and joint angles (plan or simulation).
#[derive(Clone, Copy, Debug)]
pub struct Pose {
    pub pos_world_m: Vector3<f64>,
    pub rot_world_body: Rotation3<f64>,
    pub q_rad: [f64; 12],
}

/// One sample of the simulated run.
#[derive(Clone, Debug)]
pub struct SimSample {
    /// Time on the plan's clock, s.
    pub t_s: f64,
    pub pose: Pose,
    /// ZYX Euler angles (roll, pitch, yaw) of the attitude, rad.
    pub rpy_rad: [f64; 3],
    /// World angular velocity, rad/s.
    pub omega_world_rad_s: [f64; 3],
    /// Joint torque after the joint losses, N m, index leg * 3 + joint.
    pub tau_n_m: [f64; 12],
    /// Contact force of the ground on each foot, world frame, N.
    pub f_foot_world_n: [[f64; 3]; 4],
    /// `jump_status.state` last published before this sample (None before any status).
    pub wire_state: Option<i8>,
}

/// The simulated run of an LCM log.
#[derive(Clone, Debug)]
pub struct SimRun {
    pub path: PathBuf,
    pub samples: Vec<SimSample>,
    /// Index of the sample at which the jump started (None: the controller never jumped).
    pub jump_start: Option<usize>,
    /// `jump_status` messages in the log.
    pub statuses: usize,
    /// Events per channel, for the report.
    pub channels: BTreeMap<String, usize>,
    /// Why the log ended early, if it did (a truncated last event).
    pub truncated: Option<String>,
}

impl SimRun {
    /// Reads `path`: every `simulator_state` and `jump_status` event, decoded with the generated
    /// types; other channels are counted and skipped. A log without events, or without
    /// `simulator_state`, is an error naming the file.
    pub fn load(path: &Path) -> Result<Self, PlotError> {
        let p = path.display().to_string();
        let mut reader = LogReader::open(path)?;
        let mut channels: BTreeMap<String, usize> = BTreeMap::new();
        let mut raw: Vec<(SimulatorLcmt, Option<i8>)> = Vec::new();
        let mut wire = None;
        let mut statuses = 0;
        let mut truncated = None;
        loop {
            let event = match reader.next_event() {
                Ok(Some(e)) => e,
                Ok(None) => break,
                // lcm-logger stopped mid-write: keep what came before.
                Err(e @ LogError::Truncated { .. }) => {
                    truncated = Some(e.to_string());
                    break;
                }
                Err(e) => return Err(e.into()),
            };
            *channels.entry(event.channel.clone()).or_default() += 1;
            let bad = |source| PlotError::Decode {
                path: p.clone(),
                channel: event.channel.clone(),
                event: event.event_number,
                source,
            };
            match event.channel.as_str() {
                CH_SIMULATOR => raw.push((event.decode::<SimulatorLcmt>().map_err(bad)?, wire)),
                CH_STATUS => {
                    wire = Some(event.decode::<JumpStatusLcmt>().map_err(bad)?.state);
                    statuses += 1;
                }
                _ => {}
            }
        }
        if channels.is_empty() {
            return Err(PlotError::EmptyLog { path: p });
        }
        if raw.is_empty() {
            return Err(PlotError::MissingChannel {
                path: p,
                channel: CH_SIMULATOR,
                found: channels.keys().cloned().collect::<Vec<_>>().join(", "),
            });
        }
        let takeoff = raw
            .iter()
            .position(|(_, w)| *w == Some(JumpStatusLcmt::STATE_TAKEOFF));
        // The state the controller saw when it entered the jump is the sample before.
        let jump_start = takeoff.map(|i| i.saturating_sub(1));
        let t0 = raw[jump_start.unwrap_or(0)].0.time;
        let mut samples = Vec::with_capacity(raw.len());
        for (k, (m, wire_state)) in raw.iter().enumerate() {
            let rot = rot_world_body_from_quat_wxyz(&m.quat).map_err(|e| PlotError::Field {
                path: p.clone(),
                what: format!("{CH_SIMULATOR} sample {k}: quat"),
                reason: e.to_string(),
            })?;
            let all =
                m.p.iter()
                    .chain(&m.omega)
                    .chain(m.q.iter().flatten())
                    .chain(m.tau.iter().flatten())
                    .chain(m.f_foot.iter().flatten())
                    .chain(std::iter::once(&m.time));
            if all.into_iter().any(|v| !v.is_finite()) {
                return Err(PlotError::Field {
                    path: p.clone(),
                    what: format!("{CH_SIMULATOR} sample {k}"),
                    reason: "holds a non-finite number".into(),
                });
            }
            let flat = |a: &[[f64; 3]; 4]| std::array::from_fn(|i| a[i / 3][i % 3]);
            let rpy = rpy_from_rot_world_body(&rot);
            samples.push(SimSample {
                t_s: m.time - t0,
                pose: Pose {
                    pos_world_m: Vector3::from(m.p),
                    rot_world_body: rot,
                    q_rad: flat(&m.q),
                },
                rpy_rad: [rpy[0], rpy[1], rpy[2]],
                omega_world_rad_s: m.omega,
                tau_n_m: flat(&m.tau),
                f_foot_world_n: m.f_foot,
                wire_state: *wire_state,
            });
        }
        Ok(SimRun {
            path: path.to_path_buf(),
            samples,
            jump_start,
            statuses,
            channels,
            truncated,
        })
    }

    /// The trunk position at the jump's start (the first sample without a jump), m.
    pub fn start_pos_world_m(&self) -> Vector3<f64> {
        self.samples[self.jump_start.unwrap_or(0)].pose.pos_world_m
    }

    /// Rotation about `axis_world` since the jump's start: the world angular velocity along the
    /// axis integrated (trapezoid), unwrapped, rad; one value per sample.
    pub fn rotation_about(&self, axis_world: &[f64; 3]) -> Vec<f64> {
        let a = Vector3::from(*axis_world);
        let mut out = Vec::with_capacity(self.samples.len());
        let mut acc = 0.0;
        out.push(0.0);
        for w in self.samples.windows(2) {
            let wa = a.dot(&Vector3::from(w[0].omega_world_rad_s));
            let wb = a.dot(&Vector3::from(w[1].omega_world_rad_s));
            acc += 0.5 * (wa + wb) * (w[1].t_s - w[0].t_s);
            out.push(acc);
        }
        let at_start = out[self.jump_start.unwrap_or(0)];
        out.iter_mut().for_each(|v| *v -= at_start);
        out
    }
}

/// The plan's pose at frame `k`.
pub fn plan_pose(traj: &Trajectory, k: usize) -> Result<Pose, PlotError> {
    let f = &traj.frames[k];
    let rot = rot_world_body_from_quat_wxyz(&f.quat_wxyz).map_err(|e| PlotError::Field {
        path: "trajectory".into(),
        what: format!("frames[{k}].quat_wxyz"),
        reason: e.to_string(),
    })?;
    Ok(Pose {
        pos_world_m: Vector3::from(f.com_pos_world_m),
        rot_world_body: rot,
        q_rad: f.q_rad,
    })
}

/// One row of the convergence history.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HistoryRow {
    pub generation: f64,
    pub evaluations: f64,
    pub best_fitness: f64,
    pub best_energy_j: f64,
    pub feasible_count: f64,
}

/// The header `jump-library plan --history` writes.
pub const HISTORY_HEADER: &str = "generation,evaluations,best_fitness,best_energy_j,feasible_count";

/// Reads a convergence history CSV; errors name the file and the line.
pub fn load_history(path: &Path) -> Result<Vec<HistoryRow>, PlotError> {
    let p = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| PlotError::Io {
        path: p.clone(),
        source,
    })?;
    let mut lines = text.lines();
    let bad = |line: usize, reason: String| PlotError::History {
        path: p.clone(),
        line,
        reason,
    };
    match lines.next() {
        Some(h) if h.trim() == HISTORY_HEADER => {}
        other => {
            return Err(bad(
                1,
                format!(
                    "expected the header `{HISTORY_HEADER}`, got `{}`",
                    other.unwrap_or("")
                ),
            ))
        }
    }
    let mut rows = Vec::new();
    for (i, l) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let v: Vec<f64> = l
            .split(',')
            .map(|s| s.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| bad(i + 2, format!("`{l}`: {e}")))?;
        let [generation, evaluations, best_fitness, best_energy_j, feasible_count] = v[..] else {
            return Err(bad(i + 2, format!("`{l}`: expected 5 columns")));
        };
        rows.push(HistoryRow {
            generation,
            evaluations,
            best_fitness,
            best_energy_j,
            feasible_count,
        });
    }
    if rows.is_empty() {
        return Err(bad(2, "no rows after the header".into()));
    }
    Ok(rows)
}
