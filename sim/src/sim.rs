//! The simulator: state, contact with the ground plane and the world's boxes, the motor boards,
//! and the integrator. One `step` is one classical RK4 step of `World::physics_dt_s` with
//! contact forces, joint torques and joint losses in the derivative. `advance` takes, in the
//! adaptive mode, each pair of such steps as one step of twice the length when the stiffness
//! estimate of the state allows: RK4 without the joint losses, then the losses by a linearised
//! backward-Euler step solved exactly by the articulated-body recursion (docs/simulator.md).
use crate::dynamics::{Accel, JointCosSin, JointVec, State, Workspace};
use crate::model::{Model, PointKind, NUM_POINTS};
use crate::motor::{actuator_torque, joint_losses, leg_law, DRY_FRICTION_SMOOTHING_RAD_S};
use crate::world::{Posture, StepMode, World};
use cheetah_jump::controller::LegCommand;
use cheetah_jump::robot::{RobotDescription, NUM_LEGS};
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3, Vector6};

/// A long step of the adaptive mode is kept when `h * rho <= LONG_STEP_LIMIT`, `rho` (1/s) the
/// stiffness its own RK4 stages detect. RK4's stability region contains the closed left
/// half-disc of radius 2.61 (its real-axis limit is 2.785); the limit keeps 8 % below that
/// (docs/simulator.md, "Integrator").
pub const LONG_STEP_LIMIT: f64 = 2.4;

/// Velocity difference between RK4 stages (the Euclidean norm over the trunk twist and the joint
/// speeds, SI units) below which the stiffness detection sees rounding noise, not dynamics.
pub const STIFFNESS_DETECTION_FLOOR: f64 = 1e-9;

/// After a rejected long step, this many step pairs are taken as fixed steps before a long step
/// is tried again, so that a stiff phase does not pay for a rejected step every time.
pub const LONG_STEP_HOLDOFF_PAIRS: u32 = 8;

/// A surface a point touches.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Surface {
    Ground,
    Box(usize),
}

/// A body corner or knee came into contact with a surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CollisionEvent {
    pub time_s: f64,
    pub point: PointKind,
    pub surface: Surface,
}

#[derive(Clone, Copy, Debug)]
struct ContactState {
    surface: Option<Surface>,
    anchor_world_m: Vector3<f64>,
}

/// Contact of one point in the current step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PointContact {
    pub in_contact: bool,
    pub force_world_n: Vector3<f64>,
    pub depth_m: f64,
}

/// What drives the joints. Not boxed: a box would allocate on every received command.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Drive {
    /// Motors off: zero torque (joint damping and friction still act).
    ZeroTorque,
    /// The leg law of this command.
    Command(LegCommand),
}

/// Error from [`Simulator::new`].
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("the robot description has {0} links; the simulator needs 4 legs of 3 joints")]
    Shape(usize),
}

/// The simulator.
#[derive(Clone, Debug)]
pub struct Simulator {
    pub model: Model,
    pub world: World,
    pub state: State,
    pub ws: Workspace,
    pub time_s: f64,
    pub drive: Drive,
    /// Torque of each drive after the torque-speed curve and the clamp (before joint losses), N m.
    pub tau_motor_n_m: JointVec,
    /// A drive gave less than the commanded torque (the torque-speed curve or the joint's clamp)
    /// at the start of a step since this was last cleared: the node counts such periods.
    pub drive_clamped: bool,
    pub contacts: [PointContact; NUM_POINTS],
    contact_state: [ContactState; NUM_POINTS],
    events: [Option<CollisionEvent>; NUM_POINTS],
    /// Collision events of the whole run (knees and trunk), counted.
    pub collision_count: u64,
    gravity: Vector3<f64>,
    last_accel: Option<Accel>,
    /// Adaptive mode: long steps taken, and pairs of fixed steps taken because the stiffness
    /// estimate did not allow the long step.
    pub long_steps: u64,
    pub fallback_pairs: u64,
    /// The stiffness detected by the last long-step attempt, 1/s.
    pub last_detected_stiffness_per_s: f64,
    /// Long steps rejected by the stiffness detection.
    pub rejected_long_steps: u64,
    /// Step pairs still to take as fixed steps after a rejection.
    holdoff_pairs: u32,
}

impl Simulator {
    /// A simulator with the world's initial posture, motors off.
    pub fn new(robot: &RobotDescription, world: &World) -> Result<Self, SimError> {
        let model = Model::new(robot);
        if model.links.len() != 12 {
            return Err(SimError::Shape(model.links.len()));
        }
        let q = initial_joints(robot, world.initial.posture);
        let mut sim = Self {
            state: State::at_rest(
                Vector3::new(world.initial.x_m, world.initial.y_m, 0.0),
                world.initial.yaw_rad,
                q,
            ),
            model,
            world: world.clone(),
            ws: Workspace::default(),
            time_s: 0.0,
            drive: Drive::ZeroTorque,
            tau_motor_n_m: JointVec::zeros(),
            drive_clamped: false,
            contacts: [PointContact::default(); NUM_POINTS],
            contact_state: [ContactState {
                surface: None,
                anchor_world_m: Vector3::zeros(),
            }; NUM_POINTS],
            events: [None; NUM_POINTS],
            collision_count: 0,
            gravity: Vector3::from(world.gravity_m_s2),
            last_accel: None,
            long_steps: 0,
            fallback_pairs: 0,
            last_detected_stiffness_per_s: 0.0,
            rejected_long_steps: 0,
            holdoff_pairs: 0,
        };
        let z = match world.initial.height_m {
            Some(h) => h,
            None => -sim.lowest_point_z(),
        };
        sim.state.pos_world_m.z = z;
        sim.ws.update_kinematics(&sim.model, &sim.state);
        Ok(sim)
    }

    /// Replaces the state (for tests and resets); contact anchors are forgotten.
    pub fn set_state(&mut self, state: State) {
        self.state = state;
        for c in &mut self.contact_state {
            c.surface = None;
        }
        self.ws.update_kinematics(&self.model, &self.state);
    }

    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }

    pub fn set_gravity(&mut self, g: Vector3<f64>) {
        self.gravity = g;
    }

    /// Lowest z of all contact points (radius included) at the current joint angles with the trunk
    /// origin at z = 0, m.
    fn lowest_point_z(&mut self) -> f64 {
        let mut s = self.state.clone();
        s.pos_world_m.z = 0.0;
        self.ws.update_kinematics(&self.model, &s);
        self.model
            .points
            .iter()
            .map(|p| self.ws.point_world(p.body, &p.offset_m).0.z - p.radius_m)
            .fold(f64::INFINITY, f64::min)
    }

    /// Applies a command from now on. A command with NaN or infinite values is refused and the
    /// previous drive stays.
    pub fn set_command(&mut self, cmd: &LegCommand) -> Result<(), RejectedCommand> {
        if cmd.is_finite() {
            self.drive = Drive::Command(*cmd);
            Ok(())
        } else {
            Err(RejectedCommand)
        }
    }

    /// Collision events (knees and trunk corners) of the last step.
    pub fn events(&self) -> impl Iterator<Item = &CollisionEvent> {
        self.events.iter().flatten()
    }

    /// Advances by `duration_s` (a whole number of physics steps, at least one), collecting the
    /// collision events of every step into `on_event`. In the adaptive mode each pair of steps
    /// is one long step when its stiffness detection keeps it (see [`Self::try_long_step`]).
    pub fn advance(&mut self, duration_s: f64, mut on_event: impl FnMut(&CollisionEvent)) {
        let n = (duration_s / self.world.physics_dt_s).round().max(1.0) as usize;
        let mut done = 0;
        while done < n {
            if self.world.step == StepMode::Adaptive && n - done >= 2 {
                if self.holdoff_pairs > 0 {
                    self.holdoff_pairs -= 1;
                } else if self.try_long_step() {
                    for e in self.events.iter().flatten() {
                        on_event(e);
                    }
                    done += 2;
                    continue;
                }
                self.fallback_pairs += 1;
                for _ in 0..2 {
                    self.step();
                    for e in self.events.iter().flatten() {
                        on_event(e);
                    }
                }
                done += 2;
                continue;
            }
            self.step();
            for e in self.events.iter().flatten() {
                on_event(e);
            }
            done += 1;
        }
    }

    /// One step of `2 * physics_dt_s`, kept if it is not limited by stability: RK4 on the
    /// dynamics without the joint losses, then the joint losses over the whole step by
    /// linearised backward Euler (exact articulated-body solve of `(H + h C) du = h tau_loss`).
    /// The stiffness is detected from the RK4 stages themselves (see `detected_stiffness`);
    /// above `LONG_STEP_LIMIT / h` the step is rejected and this returns false with the state,
    /// contacts and events as they were, and the next `LONG_STEP_HOLDOFF_PAIRS` pairs of
    /// [`Self::advance`] are fixed steps.
    pub fn try_long_step(&mut self) -> bool {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { self.try_long_step_avx2() };
        }
        self.try_long_step_impl::<false>()
    }

    /// [`Self::try_long_step`] compiled for AVX2, as [`Self::step_avx2`].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn try_long_step_avx2(&mut self) -> bool {
        self.try_long_step_impl::<true>()
    }

    /// The stage derivative of a long step: with `AVX2`, one copy out of line in its AVX2 build
    /// instead of four inlined ones, so that the step's code fits the instruction cache better.
    #[inline(always)]
    fn long_step_derivative<const AVX2: bool>(
        &mut self,
        s: &State,
        commit: bool,
        near: Option<(&JointCosSin, &JointVec)>,
    ) -> Deriv {
        #[cfg(target_arch = "x86_64")]
        if AVX2 {
            // SAFETY: `AVX2` is only true on the path `try_long_step` takes after checking that
            // the CPU has AVX2.
            return unsafe { self.long_step_derivative_avx2(s, commit, near) };
        }
        self.derivative::<false>(s, commit, near)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline(never)]
    unsafe fn long_step_derivative_avx2(
        &mut self,
        s: &State,
        commit: bool,
        near: Option<(&JointCosSin, &JointVec)>,
    ) -> Deriv {
        self.derivative::<false>(s, commit, near)
    }

    #[inline(always)]
    fn try_long_step_impl<const AVX2: bool>(&mut self) -> bool {
        let h = 2.0 * self.world.physics_dt_s;
        let saved_contact_state = self.contact_state;
        let saved_events = self.events;
        let saved_contacts = self.contacts;
        let saved_count = self.collision_count;
        let saved_tau = self.tau_motor_n_m;
        let s0 = self.state.clone();
        let k1 = self.long_step_derivative::<AVX2>(&s0, true, None);
        // The stages' joint angles are s0's plus h qd: their cosines and sines by the angle sum.
        let base = *self.ws.joint_cos_sin();
        let s1 = add_scaled(&s0, &k1, 0.5 * h);
        let dq = k1.qd * (0.5 * h);
        let k2 = self.long_step_derivative::<AVX2>(&s1, false, Some((&base, &dq)));
        let s2 = add_scaled(&s0, &k2, 0.5 * h);
        let dq = k2.qd * (0.5 * h);
        let k3 = self.long_step_derivative::<AVX2>(&s2, false, Some((&base, &dq)));
        let s3 = add_scaled(&s0, &k3, h);
        let dq = k3.qd * h;
        let k4 = self.long_step_derivative::<AVX2>(&s3, false, Some((&base, &dq)));
        let rho = detected_stiffness(h, &k1, &k2, &k3, &k4);
        self.last_detected_stiffness_per_s = rho;
        // A NaN stiffness compares false and rejects the step.
        let stable = h * rho <= LONG_STEP_LIMIT;
        if !stable {
            self.contact_state = saved_contact_state;
            self.events = saved_events;
            self.contacts = saved_contacts;
            self.collision_count = saved_count;
            self.tau_motor_n_m = saved_tau;
            self.rejected_long_steps += 1;
            self.holdoff_pairs = LONG_STEP_HOLDOFF_PAIRS;
            return false;
        }
        let sum = rk4_sum(&k1, &k2, &k3, &k4);
        self.state = add_scaled(&s0, &sum, h / 6.0);
        let du = self.joint_loss_step(h);
        self.time_s += h;
        self.long_steps += 1;
        self.last_accel = Some(Accel {
            base: k1.twist_dot + du.base / h,
            qdd: k1.qdd + du.qdd / h,
        });
        true
    }

    /// The joint losses (viscous damping and the smoothed dry friction) over `h` by one
    /// linearised backward-Euler step: `(H + h C) du = h tau_loss(qd)` with `C` the loss slope
    /// `d(-tau_loss)/d qd` on the joint diagonal, solved exactly by the articulated-body
    /// recursion. Unconditionally stable for the stiff friction slope at rest, and the reaction
    /// on the trunk keeps the momentum. Returns the velocity change.
    #[inline(always)]
    fn joint_loss_step(&mut self, h: f64) -> Accel {
        let m = &self.model.robot.motor;
        let (b, f) = (m.joint_damping_n_m_s, m.joint_dry_friction_n_m);
        let mut impulse = JointVec::zeros();
        let mut extra_d = JointVec::zeros();
        for k in 0..impulse.len() {
            let qd = self.state.qd_rad_s[k];
            let t = (qd / DRY_FRICTION_SMOOTHING_RAD_S).tanh();
            impulse[k] = -h * (b * qd + f * t);
            extra_d[k] = h * (b + f / DRY_FRICTION_SMOOTHING_RAD_S * (1.0 - t * t));
        }
        self.ws.update_transforms(&self.model, &self.state);
        let du = self
            .ws
            .joint_impulse_response(&self.model, &impulse, &extra_d);
        self.state.twist_body += du.base;
        self.state.qd_rad_s += du.qdd;
        du
    }

    /// One physics step: classical fourth-order Runge-Kutta on (position, quaternion, twist, q,
    /// qd). Contact anchors, slip and collision events are committed from the first stage (the
    /// state at the start of the step); the later stages see the anchors of that stage.
    pub fn step(&mut self) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            unsafe { self.step_avx2() };
            return;
        }
        self.step_impl();
    }

    /// [`Self::step`] compiled for AVX2 (4-wide f64): the whole step is inlined here so that the
    /// 6-vector and 6x6 loops of the dynamics are vectorised for it. The results are bitwise the
    /// same as the baseline build: Rust never fuses or reorders floating-point operations, so
    /// only the instruction width changes.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn step_avx2(&mut self) {
        self.step_impl();
    }

    #[inline(always)]
    fn step_impl(&mut self) {
        let h = self.world.physics_dt_s;
        let s0 = self.state.clone();
        let k1 = self.derivative::<true>(&s0, true, None);
        let acc = Accel {
            base: k1.twist_dot,
            qdd: k1.qdd,
        };
        let s1 = add_scaled(&s0, &k1, 0.5 * h);
        let k2 = self.derivative::<true>(&s1, false, None);
        let s2 = add_scaled(&s0, &k2, 0.5 * h);
        let k3 = self.derivative::<true>(&s2, false, None);
        let s3 = add_scaled(&s0, &k3, h);
        let k4 = self.derivative::<true>(&s3, false, None);
        let sum = rk4_sum(&k1, &k2, &k3, &k4);
        self.state = add_scaled(&s0, &sum, h / 6.0);
        self.time_s += h;
        self.last_accel = Some(acc);
    }

    /// Time derivative of a state: kinematics, contact, motors (with the joint losses when
    /// `LOSSES`), articulated-body dynamics. `near`: the joint angles' cosines and sines at
    /// angles `q - dq` and `dq`, for [`Workspace::update_kinematics_near`].
    #[inline(always)]
    fn derivative<const LOSSES: bool>(
        &mut self,
        s: &State,
        commit: bool,
        near: Option<(&JointCosSin, &JointVec)>,
    ) -> Deriv {
        match near {
            Some((base, dq)) => self.ws.update_kinematics_near(&self.model, s, base, dq),
            None => self.ws.update_kinematics(&self.model, s),
        }
        self.ws.clear_forces();
        self.contact_forces(commit);
        let tau = self.joint_torques::<LOSSES>(s, commit);
        // The long steps (without losses) use the inlined root solve; the fixed steps keep the
        // earlier nalgebra one, so that they stay bitwise as before.
        let acc = if LOSSES {
            self.ws.aba(&self.model, &tau, &self.gravity)
        } else {
            self.ws.aba_fast_root(&self.model, &tau, &self.gravity)
        };
        let omega = Vector3::new(s.twist_body[0], s.twist_body[1], s.twist_body[2]);
        let v_body = Vector3::new(s.twist_body[3], s.twist_body[4], s.twist_body[5]);
        let qw = Quaternion::from_imag(omega);
        Deriv {
            pos_dot: s.rot_world_body * v_body,
            quat_dot: s.rot_world_body.quaternion() * qw * 0.5,
            twist_dot: acc.base,
            qd: s.qd_rad_s,
            qdd: acc.qdd,
        }
    }

    /// Jacobian of the state derivative at the current state with the contact anchors and the
    /// drive of this moment held fixed, by central differences, in the tangent coordinates
    /// `[position world (3), rotation vector body (3), twist (6), q (12), qd (12)]`. For checking
    /// the step against the stability region of RK4 (tests, `examples/stiffness.rs`); not used
    /// by the step. Commits the contact anchors of the current state first.
    /// With `with_losses` false, the joint losses are left out: the part the long step of the
    /// adaptive mode integrates by RK4.
    pub fn linearisation(&mut self, with_losses: bool) -> nalgebra::SMatrix<f64, 36, 36> {
        let s0 = self.state.clone();
        let _ = self.derivative::<true>(&s0, true, None);
        let tangent = |sim: &mut Self, s: &State| -> nalgebra::SVector<f64, 36> {
            let d = if with_losses {
                sim.derivative::<true>(s, false, None)
            } else {
                sim.derivative::<false>(s, false, None)
            };
            let mut out = nalgebra::SVector::<f64, 36>::zeros();
            out.fixed_rows_mut::<3>(0).copy_from(&d.pos_dot);
            for k in 0..3 {
                out[3 + k] = s.twist_body[k];
            }
            out.fixed_rows_mut::<6>(6).copy_from(&d.twist_dot);
            out.fixed_rows_mut::<12>(12).copy_from(&d.qd);
            out.fixed_rows_mut::<12>(24).copy_from(&d.qdd);
            out
        };
        let perturbed = |k: usize, e: f64| -> State {
            let mut s = s0.clone();
            match k {
                0..=2 => s.pos_world_m[k] += e,
                3..=5 => {
                    let mut w = Vector3::zeros();
                    w[k - 3] = e;
                    s.rot_world_body *= UnitQuaternion::from_scaled_axis(w);
                }
                6..=11 => s.twist_body[k - 6] += e,
                12..=23 => s.q_rad[k - 12] += e,
                _ => s.qd_rad_s[k - 24] += e,
            }
            s
        };
        let mut jac = nalgebra::SMatrix::<f64, 36, 36>::zeros();
        for k in 0..36 {
            let e = 1e-7;
            let fp = tangent(self, &perturbed(k, e));
            let fm = tangent(self, &perturbed(k, -e));
            jac.set_column(k, &((fp - fm) / (2.0 * e)));
        }
        self.ws.update_kinematics(&self.model, &self.state);
        jac
    }

    /// Accelerations of the last step.
    pub fn last_accel(&self) -> Option<&Accel> {
        self.last_accel.as_ref()
    }

    /// Joint torques: motor boards then joint losses. Stores the drive torque in `tau_motor_n_m`.
    #[inline(always)]
    fn joint_torques<const LOSSES: bool>(&mut self, state: &State, commit: bool) -> JointVec {
        let robot = &self.model.robot;
        let mut tau = JointVec::zeros();
        for leg in 0..NUM_LEGS {
            let o = leg * 3;
            let q = Vector3::new(state.q_rad[o], state.q_rad[o + 1], state.q_rad[o + 2]);
            let qd = Vector3::new(
                state.qd_rad_s[o],
                state.qd_rad_s[o + 1],
                state.qd_rad_s[o + 2],
            );
            let des = match &self.drive {
                Drive::ZeroTorque => Vector3::zeros(),
                Drive::Command(cmd) if cmd.uses_cartesian(leg) => {
                    let k = self.ws.leg_foot_hip(&self.model, leg);
                    let v = k.jac * qd;
                    leg_law(cmd, leg, &q, &qd, &k.pos_hip, &v, &k.jac)
                }
                Drive::Command(cmd) => {
                    let z = Vector3::zeros();
                    leg_law(cmd, leg, &q, &qd, &z, &z, &Matrix3::zeros())
                }
            };
            for j in 0..3 {
                // The fixed steps keep the drive law bitwise as it was.
                let m = if LOSSES {
                    actuator_torque(robot, j, des[j], qd[j])
                } else {
                    self.model.drives[j].torque(des[j], qd[j])
                };
                if commit {
                    self.tau_motor_n_m[o + j] = m;
                    // Unclamped, both drive laws give the command back up to rounding.
                    self.drive_clamped |= (m - des[j]).abs() > 1e-9 * (1.0 + des[j].abs());
                }
                tau[o + j] = if LOSSES {
                    m - joint_losses(robot, qd[j])
                } else {
                    m
                };
            }
        }
        tau
    }

    /// Deepest penetration of a point into the ground or a box: (surface, depth, outward normal).
    /// Broad phase: bit `i` is set when box `i` (of the first 64; later ones are always tested)
    /// is within the model's reach of the trunk origin, so that a contact point may touch it.
    #[inline(always)]
    fn boxes_near(&self) -> u64 {
        let o = self.ws.pos_world[0];
        let reach = self.model.reach_m;
        let mut near = 0u64;
        for (i, b) in self.world.boxes.iter().take(64).enumerate() {
            let mut d2 = 0.0;
            for k in 0..3 {
                let gap = (b.min_m[k] - o[k]).max(o[k] - b.max_m[k]).max(0.0);
                d2 += gap * gap;
            }
            if d2 <= reach * reach {
                near |= 1 << i;
            }
        }
        near
    }

    #[inline(always)]
    fn penetration(
        &self,
        p: &Vector3<f64>,
        radius: f64,
        near: u64,
    ) -> Option<(Surface, f64, Vector3<f64>)> {
        let mut best: Option<(Surface, f64, Vector3<f64>)> = None;
        let ground = radius - p.z;
        if ground > 0.0 {
            best = Some((Surface::Ground, ground, Vector3::z()));
        }
        for (i, b) in self.world.boxes.iter().enumerate() {
            if i < 64 && near & (1 << i) == 0 {
                continue;
            }
            let mut depth = f64::INFINITY;
            let mut normal = Vector3::zeros();
            let mut inside = true;
            for k in 0..3 {
                let lo = p[k] - (b.min_m[k] - radius);
                let hi = (b.max_m[k] + radius) - p[k];
                if lo <= 0.0 || hi <= 0.0 {
                    inside = false;
                    break;
                }
                if hi < depth {
                    depth = hi;
                    normal = Vector3::zeros();
                    normal[k] = 1.0;
                }
                if lo < depth {
                    depth = lo;
                    normal = Vector3::zeros();
                    normal[k] = -1.0;
                }
            }
            if inside && best.is_none_or(|(_, d, _)| depth > d) {
                best = Some((Surface::Box(i), depth, normal));
            }
        }
        best
    }

    fn friction(&self, surface: Surface) -> f64 {
        match surface {
            Surface::Ground => self.world.ground_friction,
            Surface::Box(i) => self.world.boxes[i]
                .friction
                .unwrap_or(self.world.ground_friction),
        }
    }

    /// Compliant contact: normal spring-damper (never pulling), tangential anchor spring-damper
    /// capped by the Coulomb cone; the anchor slides with the point while slipping.
    #[inline(always)]
    fn contact_forces(&mut self, commit: bool) {
        let c = self.world.contact.clone();
        let near = self.boxes_near();
        for idx in 0..NUM_POINTS {
            if commit {
                self.events[idx] = None;
            }
            let pdef = self.model.points[idx];
            // The velocity is only needed in contact, and most points are not.
            let p = self.ws.point_pos_world(pdef.body, &pdef.offset_m);
            let Some((surface, depth, n)) = self.penetration(&p, pdef.radius_m, near) else {
                if commit {
                    self.contact_state[idx].surface = None;
                    self.contacts[idx] = PointContact::default();
                }
                continue;
            };
            let v = self.ws.point_vel_world(pdef.body, &pdef.offset_m);
            let mu = self.friction(surface);
            let cs = self.contact_state[idx];
            let mut anchor = cs.anchor_world_m;
            if cs.surface != Some(surface) {
                if commit && cs.surface.is_none() && !matches!(pdef.kind, PointKind::Foot(_)) {
                    self.events[idx] = Some(CollisionEvent {
                        time_s: self.time_s,
                        point: pdef.kind,
                        surface,
                    });
                    self.collision_count += 1;
                }
                anchor = p;
            }
            let vn = v.dot(&n);
            let fn_ =
                (c.normal_stiffness_n_per_m * depth - c.normal_damping_n_s_per_m * vn).max(0.0);
            let disp = p - anchor;
            let disp_t = disp - n * disp.dot(&n);
            let v_t = v - n * vn;
            let mut ft =
                -c.tangential_stiffness_n_per_m * disp_t - c.tangential_damping_n_s_per_m * v_t;
            let limit = mu * fn_;
            let norm = ft.norm();
            if norm > limit {
                ft *= if norm > 0.0 { limit / norm } else { 0.0 };
                // Slip: put the anchor where the spring alone gives the capped force.
                let a = p + ft / c.tangential_stiffness_n_per_m;
                anchor = a - n * (a - p).dot(&n);
            }
            if commit {
                self.contact_state[idx] = ContactState {
                    surface: Some(surface),
                    anchor_world_m: anchor,
                };
            }
            let f = n * fn_ + ft;
            self.ws.add_point_force(pdef.body, &p, &f);
            if commit {
                self.contacts[idx] = PointContact {
                    in_contact: true,
                    force_world_n: f,
                    depth_m: depth,
                };
            }
        }
    }
}

/// The stiffness an RK4 step sees, 1/s, from its own stages (the stiffness detection of Hairer
/// and Wanner, Solving ODEs II, IV.2): for the stage states `s_i` and derivatives `k_i`, the
/// ratios `|k3 - k2| / |s2 - s1|` and `|k4 - k3| / |s3 - s2|` of the velocity parts, whose
/// differences are dominated by the stiffest mode, which RK4 amplifies most. For a linear mode
/// `y' = lambda y` both equal `|lambda|` exactly. The larger of the two is returned. A ratio
/// whose velocity difference is below `STIFFNESS_DETECTION_FLOOR` counts as 0: there the stage
/// differences are rounding noise (standing still they are 1e-14), and a mode that small cannot
/// do harm before it grows past the floor and is detected.
#[inline(always)]
fn detected_stiffness(h: f64, k1: &Deriv, k2: &Deriv, k3: &Deriv, k4: &Deriv) -> f64 {
    // s2 - s1 = h/2 (k2 - k1) and s3 - s2 = h k3 - h/2 k2 in the velocities.
    let sq = |t: Vector6<f64>, q: JointVec| t.norm_squared() + q.norm_squared();
    let num1 = sq(k3.twist_dot - k2.twist_dot, k3.qdd - k2.qdd);
    let den1 = sq(k2.twist_dot - k1.twist_dot, k2.qdd - k1.qdd) * (0.25 * h * h);
    let num2 = sq(k4.twist_dot - k3.twist_dot, k4.qdd - k3.qdd);
    let den2 = sq(
        k3.twist_dot * h - k2.twist_dot * (0.5 * h),
        k3.qdd * h - k2.qdd * (0.5 * h),
    );
    let floor2 = STIFFNESS_DETECTION_FLOOR * STIFFNESS_DETECTION_FLOOR;
    let ratio = |n: f64, d: f64| if d > floor2 { (n / d).sqrt() } else { 0.0 };
    ratio(num1, den1).max(ratio(num2, den2))
}

/// A command with NaN or infinite values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("command rejected: it holds NaN or infinite values")]
pub struct RejectedCommand;

/// Joint angles of a posture, the same for all legs.
pub fn initial_joints(robot: &RobotDescription, posture: Posture) -> JointVec {
    let leg = match posture {
        Posture::Standing => robot.stand_q_rad,
        // Folded: thigh forward-up, knee fully bent, within the joint limits.
        Posture::Lying => [
            0.0,
            (-1.2f64).clamp(robot.joints.q_min_rad[1], robot.joints.q_max_rad[1]),
            robot.joints.q_max_rad[2],
        ],
    };
    JointVec::from_fn(|i, _| leg[i % 3])
}

/// Time derivative of a [`State`].
#[derive(Clone, Copy, Debug)]
struct Deriv {
    pos_dot: Vector3<f64>,
    quat_dot: Quaternion<f64>,
    twist_dot: Vector6<f64>,
    qd: JointVec,
    qdd: JointVec,
}

/// `k1 + 2 (k2 + k3) + k4`.
#[inline(always)]
fn rk4_sum(k1: &Deriv, k2: &Deriv, k3: &Deriv, k4: &Deriv) -> Deriv {
    Deriv {
        pos_dot: k1.pos_dot + 2.0 * (k2.pos_dot + k3.pos_dot) + k4.pos_dot,
        quat_dot: k1.quat_dot + 2.0 * (k2.quat_dot + k3.quat_dot) + k4.quat_dot,
        twist_dot: k1.twist_dot + 2.0 * (k2.twist_dot + k3.twist_dot) + k4.twist_dot,
        qd: k1.qd + 2.0 * (k2.qd + k3.qd) + k4.qd,
        qdd: k1.qdd + 2.0 * (k2.qdd + k3.qdd) + k4.qdd,
    }
}

/// `s + h * d`, the quaternion renormalised.
fn add_scaled(s: &State, d: &Deriv, h: f64) -> State {
    State {
        pos_world_m: s.pos_world_m + d.pos_dot * h,
        rot_world_body: UnitQuaternion::new_normalize(
            s.rot_world_body.into_inner() + d.quat_dot * h,
        ),
        twist_body: s.twist_body + d.twist_dot * h,
        q_rad: s.q_rad + d.qd * h,
        qd_rad_s: s.qd_rad_s + d.qdd * h,
    }
}
