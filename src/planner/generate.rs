//! Turns a design vector into the trajectory file the controller plays, with the very sampling
//! code the fitness uses ([`JumpProblem::sample`]), then appends the landing hold.
use super::model::*;
use super::task::ResolvedTask;
use crate::robot::{GRAVITY_M_S2, JOINTS_PER_LEG, NUM_LEGS};
use crate::trajectory::{Frame, PhaseTimes, Trajectory, TRAJECTORY_FORMAT, TRAJECTORY_VERSION};
use nalgebra::{UnitQuaternion, Vector3};

impl JumpProblem {
    /// Unit axis (world) of the planar angle.
    pub fn rotation_axis_world(&self) -> [f64; 3] {
        self.plane.rotation_axis()
    }

    /// Where the plan's CoM touches down, world, m: the task's target plus the aim along the
    /// travel axis.
    pub fn landing_com_world(&self) -> [f64; 3] {
        let mut p = [
            self.task.dx_m,
            self.task.dy_m,
            self.land_height_m + self.task.dz_m,
        ];
        if let Some(axis) = self.plane.travel_axis() {
            p[axis] += self.aim.travel_m;
        }
        p
    }

    /// The trajectory of design `x`, or None if `x` does not decode to a touchdown.
    pub fn trajectory(&self, x: &[f64], energy_j: f64) -> Option<Trajectory> {
        let mut plan = Plan::default();
        if x.len() != self.lower.len()
            || !self.decode(x, &mut plan)
            || plan.landing_height_short_m > 0.0
        {
            return None;
        }
        let mut walker = Walker {
            q_prev: self.q_start,
            swing: Default::default(),
        };
        let mut s = Sample::default();
        let n = self.n_samples(&plan);
        let mut frames = Vec::with_capacity(n + (LANDING_HOLD_S / self.dt_s) as usize + 2);
        for k in 0..n {
            let t = k as f64 * self.dt_s;
            self.sample(&plan, t, &mut walker, &mut s);
            frames.push(frame_of(&s));
        }
        // Landing hold: the stand posture on the landing ground, each foot carrying m g / 4.
        let body = self.body_at(&plan, plan.t3);
        let rot = body.rot_world_body;
        let land = self.landing_com_world();
        let grf = Vector3::new(0.0, 0.0, self.mass_kg * GRAVITY_M_S2 / 4.0);
        let mut hold = s;
        hold.body.phase = Phase::Landing;
        hold.body.com_pos_world = Vector3::from(land);
        hold.body.com_vel_world = Vector3::zeros();
        hold.body.omega_body = Vector3::zeros();
        hold.body.theta_rad = self.theta_target_rad;
        hold.body.rot_world_body = rot;
        hold.body.contact = [true; NUM_LEGS];
        for leg in 0..NUM_LEGS {
            // The swing has arrived (at rest) at the landing posture by the last flight sample.
            hold.q[leg] = s.q[leg];
            hold.qd[leg] = Vector3::zeros();
            hold.body.grf_world[leg] = grf;
            let f_foot_hip = -rot.inverse_transform_vector(&grf);
            hold.tau[leg] = self
                .kin
                .joint_torque_from_foot_force(leg, &hold.q[leg], &f_foot_hip);
        }
        let mut k = n;
        while (k as f64) * self.dt_s <= plan.t3 + LANDING_HOLD_S {
            hold.t_s = k as f64 * self.dt_s;
            frames.push(frame_of(&hold));
            k += 1;
        }
        Some(Trajectory {
            format: TRAJECTORY_FORMAT.to_string(),
            version: TRAJECTORY_VERSION,
            robot: self.robot.name.clone(),
            task: ResolvedTask {
                start_height_m: Some(plan.h0),
                ..self.task.clone()
            },
            dt_s: self.dt_s,
            rotation_axis_world: self.rotation_axis_world(),
            phase_times: PhaseTimes {
                four_feet_end_s: plan.t1,
                takeoff_s: plan.t2,
                touchdown_s: plan.t3,
                end_s: (k - 1) as f64 * self.dt_s,
            },
            design: x.to_vec(),
            design_names: self.names.iter().map(|s| s.to_string()).collect(),
            energy_j,
            landing_com_world_m: land,
            landing_rotation_rad: self.theta_target_rad,
            aim: (!self.aim.is_zero()).then_some(self.aim),
            held_feet_inertia_kg_m2: plan.held_feet_inertia_kg_m2,
            frames,
        })
    }
}

fn frame_of(s: &Sample) -> Frame {
    let b = &s.body;
    let q = UnitQuaternion::from_rotation_matrix(&b.rot_world_body);
    let mut f = Frame {
        t_s: s.t_s,
        phase: b.phase,
        com_pos_world_m: b.com_pos_world.into(),
        com_vel_world_m_s: b.com_vel_world.into(),
        quat_wxyz: [q.w, q.i, q.j, q.k],
        rotation_rad: b.theta_rad,
        omega_body_rad_s: b.omega_body.into(),
        q_rad: [0.0; 12],
        qd_rad_s: [0.0; 12],
        tau_n_m: [0.0; 12],
        grf_world_n: [[0.0; 3]; 4],
        contact: b.contact,
    };
    for leg in 0..NUM_LEGS {
        for j in 0..JOINTS_PER_LEG {
            f.q_rad[leg * 3 + j] = s.q[leg][j];
            f.qd_rad_s[leg * 3 + j] = s.qd[leg][j];
            f.tau_n_m[leg * 3 + j] = s.tau[leg][j];
        }
        f.grf_world_n[leg] = b.grf_world[leg].into();
    }
    f
}
