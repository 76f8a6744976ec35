//! Conversions between the simulator and the Mini Cheetah LCM messages (the command in is the
//! controller's `wire::leg_command_from_lcm`): `leg_control_data`, `state_estimator` and the
//! ground truth `simulator_state` out, with optional Gaussian sensor noise on the measurements
//! (never on the ground truth).
use crate::model::PointKind;
use crate::sim::Simulator;
use crate::world::SensorNoise;
use cheetah_lcm::{LegControlDataLcmt, SimulatorLcmt, StateEstimatorLcmt};
use nalgebra::Vector3;

/// Channel names.
pub const CH_COMMAND: &str = "leg_control_command";
pub const CH_DATA: &str = "leg_control_data";
pub const CH_ESTIMATOR: &str = "state_estimator";
pub const CH_SIMULATOR: &str = "simulator_state";

/// A small deterministic Gaussian source (xorshift64* and Box-Muller) for sensor noise.
#[derive(Clone, Debug)]
pub struct Noise {
    cfg: SensorNoise,
    state: u64,
}

impl Noise {
    pub fn new(cfg: &SensorNoise) -> Self {
        Self {
            cfg: cfg.clone(),
            state: cfg.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1,
        }
    }

    fn uniform(&mut self) -> f64 {
        self.state ^= self.state >> 12;
        self.state ^= self.state << 25;
        self.state ^= self.state >> 27;
        let x = self.state.wrapping_mul(0x2545_F491_4F6C_DD1D);
        ((x >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn gauss(&mut self, std: f64) -> f64 {
        if std == 0.0 {
            return 0.0;
        }
        let (u1, u2) = (self.uniform(), self.uniform());
        std * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// `leg_control_data`: q, qd, foot p and v in the hip frame, tau_est = the drive torque.
pub fn leg_data(sim: &mut Simulator, noise: &mut Noise) -> LegControlDataLcmt {
    sim.ws.update_kinematics(&sim.model, &sim.state);
    let mut m = LegControlDataLcmt::default();
    for leg in 0..4 {
        let k = sim.ws.leg_foot_hip(&sim.model, leg);
        let o = leg * 3;
        let qd = Vector3::new(
            sim.state.qd_rad_s[o],
            sim.state.qd_rad_s[o + 1],
            sim.state.qd_rad_s[o + 2],
        );
        let v = k.jac * qd;
        for j in 0..3 {
            let i = o + j;
            m.q[i] = (sim.state.q_rad[i] + noise.gauss(noise.cfg.q_rad)) as f32;
            m.qd[i] = (sim.state.qd_rad_s[i] + noise.gauss(noise.cfg.qd_rad_s)) as f32;
            m.p[i] = k.pos_hip[j] as f32;
            m.v[i] = v[j] as f32;
            m.tau_est[i] = sim.tau_motor_n_m[i] as f32;
        }
    }
    m
}

/// (roll, pitch, yaw) of the ZYX Euler angles.
fn rpy(sim: &Simulator) -> (f64, f64, f64) {
    sim.state.rot_world_body.euler_angles()
}

/// `state_estimator`, every field, quaternion (w, x, y, z).
pub fn state_estimator(sim: &Simulator, noise: &mut Noise) -> StateEstimatorLcmt {
    let s = &sim.state;
    let r = s.rot_world_body;
    let w_b = Vector3::new(s.twist_body[0], s.twist_body[1], s.twist_body[2]);
    let v_b = Vector3::new(s.twist_body[3], s.twist_body[4], s.twist_body[5]);
    let (ro, pi, ya) = rpy(sim);
    let c = noise.cfg.clone();
    let mut n3 = |std: f64| Vector3::new(noise.gauss(std), noise.gauss(std), noise.gauss(std));
    let p = s.pos_world_m + n3(c.position_m);
    let v_body = v_b + n3(c.velocity_m_s);
    let omega_body = w_b + n3(c.omega_rad_s);
    let rpy = Vector3::new(ro, pi, ya) + n3(c.rpy_rad);
    let f3 = |v: Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
    let q = r.quaternion();
    StateEstimatorLcmt {
        p: f3(p),
        v_world: f3(r * v_body),
        v_body: f3(v_body),
        rpy: f3(rpy),
        omega_body: f3(omega_body),
        omega_world: f3(r * omega_body),
        quat: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
    }
}

/// `simulator_state`: the ground truth. `R` is the world-from-body rotation, `vbd` the trunk's
/// linear acceleration in body coordinates of the last step, `tau` the joint torque after joint
/// losses, `f_foot` / `p_foot` the contact force on and the position of each foot in the world.
pub fn simulator_state(sim: &mut Simulator, timesteps: i64) -> SimulatorLcmt {
    sim.ws.update_kinematics(&sim.model, &sim.state);
    let s = &sim.state;
    let r = s.rot_world_body;
    let w_b = Vector3::new(s.twist_body[0], s.twist_body[1], s.twist_body[2]);
    let v_b = Vector3::new(s.twist_body[3], s.twist_body[4], s.twist_body[5]);
    let (ro, pi, ya) = rpy(sim);
    let q = r.quaternion();
    let rm = r.to_rotation_matrix();
    let a3 = |v: Vector3<f64>| [v.x, v.y, v.z];
    let mut m = SimulatorLcmt {
        vb: a3(v_b),
        rpy: [ro, pi, ya],
        timesteps,
        time: sim.time_s,
        quat: [q.w, q.i, q.j, q.k],
        r: std::array::from_fn(|i| std::array::from_fn(|j| rm[(i, j)])),
        omegab: a3(w_b),
        omega: a3(r * w_b),
        p: a3(s.pos_world_m),
        v: a3(r * v_b),
        vbd: sim
            .last_accel()
            .map(|a| [a.base[3], a.base[4], a.base[5]])
            .unwrap_or_default(),
        ..SimulatorLcmt::default()
    };
    for leg in 0..4 {
        for j in 0..3 {
            let i = leg * 3 + j;
            m.q[leg][j] = s.q_rad[i];
            m.qd[leg][j] = s.qd_rad_s[i];
            m.qdd[leg][j] = sim.last_accel().map_or(0.0, |a| a.qdd[i]);
            m.tau[leg][j] =
                sim.tau_motor_n_m[i] - crate::motor::joint_losses(&sim.model.robot, s.qd_rad_s[i]);
        }
    }
    for (idx, p) in sim.model.points.iter().enumerate() {
        if let PointKind::Foot(leg) = p.kind {
            let (pos, _) = sim.ws.point_world(p.body, &p.offset_m);
            m.p_foot[leg] = a3(pos);
            m.f_foot[leg] = a3(sim.contacts[idx].force_world_n);
        }
    }
    m
}
