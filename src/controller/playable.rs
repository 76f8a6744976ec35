//! What the jump state plays: a trajectory sampled at any time with joint targets, the planned body
//! attitude (for the attitude envelope check) and the planned contacts (for touchdown detection).
//! Implemented for upstream's imported `.dat` plans and for the planner's trajectory files.
use super::{JointTargets, RequestMotion, NUM_JOINTS};
use crate::dat::{DatPlan, DAT_FRAME_DT_S, STOCK_TAU_SCALE};
use crate::planner::task::MotionKind;
use crate::robot::NUM_LEGS;
use crate::trajectory::Trajectory;
use nalgebra::{Quaternion, Rotation3, Unit, UnitQuaternion, Vector3};

/// The planned motion of the body at one instant, in the trajectory's start frame: what the stance
/// feedback tracks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannedBody {
    /// The planner's CoM, which is the trunk origin the estimator reports, world, m.
    pub com_pos_world_m: Vector3<f64>,
    pub com_vel_world_m_s: Vector3<f64>,
    pub omega_body_rad_s: Vector3<f64>,
    /// Planned ground force on each foot (from the ground), world, N.
    pub grf_world_n: [Vector3<f64>; NUM_LEGS],
    /// A plan with held stance feet (`Trajectory::held_feet_inertia_kg_m2`): the trunk axis
    /// (0 x, 1 y, 2 z) and the inertia about it, kg m^2, that carry the plan's momentum in this
    /// phase. `None`: the rigid body's inertia does.
    pub held_inertia_axis: Option<(usize, f64)>,
}

/// One instant of a trajectory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaybackSample {
    pub joints: JointTargets,
    /// Planned body attitude, world from body, in the trajectory's start frame (yaw 0 at the start
    /// for the stock plans).
    pub rot_world_body: Rotation3<f64>,
    /// Planned ground contact per leg.
    pub contact: [bool; NUM_LEGS],
    /// The planned body motion and forces (None: the plan has none to track, as upstream's `.dat`
    /// files, which are played open loop).
    pub body: Option<PlannedBody>,
}

impl Default for PlaybackSample {
    fn default() -> Self {
        Self {
            joints: JointTargets::default(),
            rot_world_body: Rotation3::identity(),
            contact: [true; NUM_LEGS],
            body: None,
        }
    }
}

/// A playable jump. `sample` must not allocate (it runs in the control tick) and clamps `t_s` to
/// `[0, duration_s]`; all values are finite (implementations validate at load time).
pub trait Playable: Send {
    /// Time from the first frame to the end of the playback, s.
    fn duration_s(&self) -> f64;
    /// Targets at `t_s` after the first frame, linearly interpolated between frames.
    fn sample(&self, t_s: f64, out: &mut PlaybackSample);
    /// The request motion this trajectory serves (`None`: only `RequestMotion::Loaded`).
    fn motion(&self) -> Option<RequestMotion>;
    /// Joint posture the landing filter converges to, rad.
    fn landing_q_rad(&self) -> [f64; NUM_JOINTS];
    /// Planned body attitude at `t_s`, which may lie past `duration_s`: a plan that hands over to
    /// the landing state in mid-air (the stock back flip at frame 600 of 760) keeps rotating, and
    /// the landing state's attitude check follows it. Default: the attitude at the end.
    fn planned_attitude(&self, t_s: f64) -> Rotation3<f64> {
        let mut s = PlaybackSample::default();
        self.sample(t_s, &mut s);
        s.rot_world_body
    }
    /// Coulomb friction coefficient of the ground the plan is for. Default: the default world's.
    fn ground_friction(&self) -> f64 {
        crate::planner::task::DEFAULT_GROUND_FRICTION
    }
    /// Height of the ground the robot lands on above the ground it starts from, m.
    fn landing_ground_m(&self) -> f64 {
        0.0
    }
    /// The plan turns or travels sideways (a left or right jump or flip: the lateral plane).
    fn sideways(&self) -> bool {
        false
    }
    /// The plan is a front or back flip (the sagittal plane, a whole turn).
    fn sagittal_flip(&self) -> bool {
        false
    }
    /// The turn by which the plan's attitude is aimed past the task's target (the start frame,
    /// about the plan's rotation axis; applied on the left of `planned_attitude`): a plan refined
    /// against the closed loop turns further than the robot is expected to, by its aim, and the
    /// robot trails the planned attitude by up to that turn at touchdown. Default: none.
    fn aim_turn(&self) -> Rotation3<f64> {
        Rotation3::identity()
    }
}

/// Fractional frame index: (lower frame, upper frame, weight of the upper).
fn frame_weights(t_s: f64, dt_s: f64, last: usize) -> (usize, usize, f64) {
    let x = (t_s / dt_s).clamp(0.0, last as f64);
    let x = if x.is_finite() { x } else { 0.0 };
    let k0 = (x.floor() as usize).min(last);
    let k1 = (k0 + 1).min(last);
    (k0, k1, x - k0 as f64)
}

fn lerp12(a: &[f64; NUM_JOINTS], b: &[f64; NUM_JOINTS], w: f64, out: &mut [f64; NUM_JOINTS]) {
    for i in 0..NUM_JOINTS {
        out[i] = a[i] + w * (b[i] - a[i]);
    }
}

/// An imported `.dat` plan played with the stock per-leg mapping.
#[derive(Clone, Debug)]
pub struct DatPlayback {
    plan: DatPlan,
    /// Feed-forward multiplier (`STOCK_TAU_SCALE` = 1.2 upstream).
    pub tau_scale: f64,
    /// The last frame played; the landing state takes over after it.
    end_frame: usize,
    motion: Option<RequestMotion>,
    landing_q: [f64; NUM_JOINTS],
}

/// Frame at which the stock back flip hands over to its landing ramp.
pub const STOCK_BACKFLIP_LANDING_FRAME: usize = 600;
/// Frame at which the stock front jump hands over to its landing ramp.
pub const STOCK_FRONT_JUMP_LANDING_FRAME: usize = 610;

impl DatPlayback {
    /// The stock timeline of the plan's motion: a back flip (final pitch below -pi) ends at frame
    /// 600 and lands on front (0, -0.8425, 1.70), rear (0, -1.0525, 1.65); a jump (|pitch| < pi)
    /// ends at frame 610 and lands on (0, -0.45, 1.3); anything else plays every frame and lands
    /// on its last frame.
    pub fn stock(plan: DatPlan) -> Self {
        let last = plan.len() - 1;
        let pitch_end = plan.pitch_rad(last);
        let pi = std::f64::consts::PI;
        let (motion, end_frame, front, rear) = if pitch_end < -pi {
            (
                Some(RequestMotion::BackFlip),
                STOCK_BACKFLIP_LANDING_FRAME,
                [0.0, -0.8425, 1.70],
                [0.0, -1.0525, 1.65],
            )
        } else if pitch_end.abs() < pi {
            (
                Some(RequestMotion::FrontJump),
                STOCK_FRONT_JUMP_LANDING_FRAME,
                [0.0, -0.45, 1.3],
                [0.0, -0.45, 1.3],
            )
        } else {
            let mut t = JointTargets::default();
            plan.leg_targets(last, 0.0, &mut t);
            let f = [t.q_rad[0], t.q_rad[1], t.q_rad[2]];
            let r = [t.q_rad[6], t.q_rad[7], t.q_rad[8]];
            (None, last, f, r)
        };
        let mut landing_q = [0.0; NUM_JOINTS];
        for leg in 0..NUM_LEGS {
            let src = if leg < 2 { &front } else { &rear };
            landing_q[leg * 3..leg * 3 + 3].copy_from_slice(src);
        }
        Self {
            end_frame: end_frame.min(last),
            plan,
            tau_scale: STOCK_TAU_SCALE,
            motion,
            landing_q,
        }
    }

    /// Plays up to frame `k` (clamped to the last frame) instead of the stock hand-over frame.
    pub fn with_end_frame(mut self, k: usize) -> Self {
        self.end_frame = k.min(self.plan.len() - 1);
        self
    }

    pub fn plan(&self) -> &DatPlan {
        &self.plan
    }

    pub fn end_frame(&self) -> usize {
        self.end_frame
    }
}

impl Playable for DatPlayback {
    fn duration_s(&self) -> f64 {
        self.end_frame as f64 * DAT_FRAME_DT_S
    }

    fn sample(&self, t_s: f64, out: &mut PlaybackSample) {
        let (k0, k1, w) = frame_weights(t_s, DAT_FRAME_DT_S, self.end_frame);
        let mut a = JointTargets::default();
        let mut b = JointTargets::default();
        self.plan.leg_targets(k0, self.tau_scale, &mut a);
        self.plan.leg_targets(k1, self.tau_scale, &mut b);
        lerp12(&a.q_rad, &b.q_rad, w, &mut out.joints.q_rad);
        lerp12(&a.qd_rad_s, &b.qd_rad_s, w, &mut out.joints.qd_rad_s);
        lerp12(&a.tau_n_m, &b.tau_n_m, w, &mut out.joints.tau_n_m);
        let p0 = self.plan.pitch_rad(k0);
        let pitch = p0 + w * (self.plan.pitch_rad(k1) - p0);
        out.rot_world_body = Rotation3::from_axis_angle(&Vector3::y_axis(), pitch);
        out.contact = self.plan.contact(if w < 0.5 { k0 } else { k1 });
    }

    fn motion(&self) -> Option<RequestMotion> {
        self.motion
    }

    fn landing_q_rad(&self) -> [f64; NUM_JOINTS] {
        self.landing_q
    }

    /// The pitch of every frame of the file, also those after the hand-over frame.
    fn planned_attitude(&self, t_s: f64) -> Rotation3<f64> {
        let (k0, k1, w) = frame_weights(t_s, DAT_FRAME_DT_S, self.plan.len() - 1);
        let p0 = self.plan.pitch_rad(k0);
        let pitch = p0 + w * (self.plan.pitch_rad(k1) - p0);
        Rotation3::from_axis_angle(&Vector3::y_axis(), pitch)
    }
}

/// The request motion a planner motion answers to.
pub fn request_motion_of(kind: MotionKind) -> Option<RequestMotion> {
    match kind {
        MotionKind::FrontJump | MotionKind::RearJump => Some(RequestMotion::FrontJump),
        MotionKind::LeftJump | MotionKind::RightJump => Some(RequestMotion::SideJump),
        MotionKind::YawSpin => Some(RequestMotion::SpinJump),
        MotionKind::BackFlip => Some(RequestMotion::BackFlip),
        MotionKind::FrontFlip | MotionKind::LeftFlip | MotionKind::RightFlip => None,
    }
}

fn unit_quat(q: &[f64; 4]) -> UnitQuaternion<f64> {
    let raw = Quaternion::new(q[0], q[1], q[2], q[3]);
    if raw.norm() > 1e-9 {
        UnitQuaternion::from_quaternion(raw)
    } else {
        UnitQuaternion::identity()
    }
}

/// The planner's trajectory file (validated by `Trajectory::load`: finite, frames at k dt).
impl Playable for Trajectory {
    fn duration_s(&self) -> f64 {
        Trajectory::duration_s(self)
    }

    fn sample(&self, t_s: f64, out: &mut PlaybackSample) {
        if self.frames.is_empty() {
            // Refused by `Trajectory::validate` and `Controller::new`; never index an empty file.
            *out = PlaybackSample::default();
            return;
        }
        let (k0, k1, w) = frame_weights(t_s, self.dt_s, self.frames.len() - 1);
        let (a, b) = (&self.frames[k0], &self.frames[k1]);
        lerp12(&a.q_rad, &b.q_rad, w, &mut out.joints.q_rad);
        lerp12(&a.qd_rad_s, &b.qd_rad_s, w, &mut out.joints.qd_rad_s);
        lerp12(&a.tau_n_m, &b.tau_n_m, w, &mut out.joints.tau_n_m);
        let qa = unit_quat(&a.quat_wxyz);
        let mut qb = unit_quat(&b.quat_wxyz);
        if qa.coords.dot(&qb.coords) < 0.0 {
            qb = UnitQuaternion::new_unchecked(-qb.into_inner());
        }
        // Normalised linear interpolation: frames are close, and unlike slerp it has no
        // antipodal failure case.
        let mixed = qa.coords * (1.0 - w) + qb.coords * w;
        let q = Quaternion::from(mixed);
        out.rot_world_body = if q.norm() > 1e-9 {
            UnitQuaternion::from_quaternion(q).to_rotation_matrix()
        } else {
            qa.to_rotation_matrix()
        };
        out.contact = if w < 0.5 { a.contact } else { b.contact };
        let lerp3 = |x: &[f64; 3], y: &[f64; 3]| {
            Vector3::from(*x) + (Vector3::from(*y) - Vector3::from(*x)) * w
        };
        out.body = Some(PlannedBody {
            com_pos_world_m: lerp3(&a.com_pos_world_m, &b.com_pos_world_m),
            com_vel_world_m_s: lerp3(&a.com_vel_world_m_s, &b.com_vel_world_m_s),
            omega_body_rad_s: lerp3(&a.omega_body_rad_s, &b.omega_body_rad_s),
            // The forces of the frame whose contacts are played (a lift-off is a step in both).
            grf_world_n: std::array::from_fn(|leg| {
                Vector3::from(if w < 0.5 {
                    a.grf_world_n[leg]
                } else {
                    b.grf_world_n[leg]
                })
            }),
            held_inertia_axis: self.held_inertia_axis(if w < 0.5 { a } else { b }.phase),
        });
    }

    fn motion(&self) -> Option<RequestMotion> {
        request_motion_of(self.task.motion)
    }

    fn ground_friction(&self) -> f64 {
        self.task.ground_friction
    }

    fn sideways(&self) -> bool {
        self.task.motion.plane() == crate::planner::task::MotionPlane::Lateral
    }

    fn sagittal_flip(&self) -> bool {
        use crate::planner::task::MotionKind;
        matches!(
            self.task.motion,
            MotionKind::FrontFlip | MotionKind::BackFlip
        )
    }

    fn landing_ground_m(&self) -> f64 {
        self.task.dz_m
    }

    fn aim_turn(&self) -> Rotation3<f64> {
        match (
            self.aim,
            Unit::try_new(Vector3::from(self.rotation_axis_world), 1e-9),
        ) {
            (Some(aim), Some(axis)) => Rotation3::from_axis_angle(&axis, aim.rotation_rad),
            _ => Rotation3::identity(),
        }
    }

    fn landing_q_rad(&self) -> [f64; NUM_JOINTS] {
        self.frames.last().map_or([0.0; NUM_JOINTS], |f| f.q_rad)
    }
}
