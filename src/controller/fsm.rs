//! The state machine: configuration, the per-tick order (input checks, requests, the state's
//! command, limit checks, the final guard, the status) and the transitions
//! passive -> stand_up -> stand -> crouch -> jump -> landing -> stand, any -> fault -> passive.
use super::body_control::BodyControl;
use super::crouch::Crouch;
use super::fault::Fault;
use super::force_qp::{ForceQp, QpWeights};
use super::jump::Jump;
use super::landing::Landing;
use super::passive::Passive;
use super::playable::{Playable, PlaybackSample};
use super::request::{self, NumberCheck, RequestLimits};
use super::safety::{self, JointBounds};
use super::stand::Stand;
use super::stand_up::StandUp;
use super::{
    Detail, FaultCode, JumpRequest, LegCommand, Reply, RequestMotion, StateId, Status, TickInput,
    TickOutput, TrajectoryRef, WireState, NUM_JOINTS,
};
use crate::library::runtime::{Answer, LibraryWorker, PlannedTrajectory, Repertoire, RequestQuery};
use crate::robot::{LegKinematics, RobotDescription, NUM_LEGS};
use crate::trajectory::Trajectory;
use nalgebra::{Matrix3, Rotation3};

/// Smallest normal force of a foot the body controllers count as in contact, N.
const FZ_MIN_N: f64 = 2.0;

/// Joint PD gains per joint kind (ab/ad, hip, knee).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    /// N m / rad.
    pub kp: [f64; 3],
    /// N m s / rad.
    pub kd: [f64; 3],
}

impl Gains {
    pub const fn uniform(kp: f64, kd: f64) -> Self {
        Self {
            kp: [kp; 3],
            kd: [kd; 3],
        }
    }

    pub fn apply(&self, cmd: &mut LegCommand) {
        for i in 0..NUM_JOINTS {
            cmd.kp_joint_n_m_rad[i] = self.kp[i % 3];
            cmd.kd_joint_n_m_s_rad[i] = self.kd[i % 3];
        }
    }
}

/// Every tunable of the controller. SI units; defaults in [`ControllerConfig::default`].
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    /// Nominal control period, s (the first tick's dt).
    pub dt_s: f64,
    /// Passive: inputs good and body upright for this long before standing up, s.
    pub passive_settle_s: f64,
    /// Faults after which passive no longer stands up by itself.
    pub max_faults: u32,
    /// Stand-up: first the fold, a ramp from the measured angles to `fold_q_rad` over `fold_s`
    /// (0: no fold), held for `fold_hold_s` with a quarter of the stand gains' kp, so that the
    /// trunk rests on the ground and the feet come off it; then the rise to the stand posture
    /// over `stand_up_s`. The fold is what puts the feet where every plan starts from, whatever
    /// the robot stood or lay on before (upstream's recovery stand folds its legs first too).
    pub fold_s: f64,
    pub fold_hold_s: f64,
    /// Fold posture of every leg (ab/ad, hip, knee), rad; clamped to the robot's joint limits.
    pub fold_q_rad: [f64; 3],
    /// Stand-up ramp from the fold (or the measured angles without one) to the stand, s.
    pub stand_up_s: f64,
    /// After a landing, fold and stand up again (the recovery stand) before the stand: the next
    /// jump then starts from the feet the proofs start from. Off: straight to the stand, on the
    /// feet where the landing left them (a flip played from there lands 3 in 40; docs/controller.md).
    pub recovery_stand_after_landing: bool,
    /// Stand: ramp from the previous posture to the stand posture, s.
    pub stand_ramp_s: f64,
    pub stand_gains: Gains,
    /// Feed-forward torque for a quarter of the weight per foot in stand-up, stand and crouch.
    pub gravity_feed_forward: bool,
    /// Crouch ramp to the first frame, then a hold, s.
    pub crouch_s: f64,
    pub crouch_hold_s: f64,
    pub crouch_gains: Gains,
    /// Playback gains: the legs in flight, and a sideways plan's stance legs. Upstream's back flip
    /// plays with Kp 10, Kd 1; a swing that follows its plan turns the trunk as planned, and with
    /// Kp 40, Kd 1.5 and the stance attitude gains of `stance_control` the side flips landed 17 of
    /// 31 against 5 of 31 (docs/controller.md, "Which plans land").
    pub jump_gains: Gains,
    /// Playback gains of an upstream `.dat` file (no body motion: played open loop with
    /// upstream's back flip gains, Kp 10, Kd 1, as its own state plays it).
    pub dat_gains: Gains,
    /// Joint PD of a stance leg while the stance feedback pushes through it (plans with a body;
    /// a sideways plan keeps `jump_gains`): its foot holds its joints to the body's motion, so a
    /// hip or knee rate error is the body's, which the feedback wrench corrects, and a rate gain
    /// turns it into a force against the push (docs/controller.md, "Stance feedback").
    pub jump_stance_gains: Gains,
    /// The same for a front or back flip. Its ab/ad, a joint the plan holds still (out of the
    /// flip's plane), is held stiff: the two legs of a pair splaying apart against each other is
    /// an internal force the body feedback cannot see (no net force or moment), and at the soft
    /// gain a back flip's rear legs splayed 0.14 rad near lift-off, their feet slid 3 cm outward
    /// and the push left 7 % of the planned momentum behind (docs/controller.md, "Stance
    /// feedback").
    pub flip_stance_gains: Gains,
    /// Touchdown detection: feet needed, foot height above z = 0 (m), planned flight before it
    /// is armed (s).
    pub contact_min_feet: u8,
    pub contact_height_m: f64,
    pub min_flight_s: f64,
    /// Landing: gains (the paper's kp diag(25, 45, 45), kd diag(1.5, 2.5, 2.5)), low-pass time
    /// constant (s) and duration before stand (s).
    pub landing_gains: Gains,
    pub landing_filter_tau_s: f64,
    pub landing_s: f64,
    /// Fault: damping per joint kind (N m s / rad) and time before passive (s).
    pub fault_kd: [f64; 3],
    pub fault_hold_s: f64,
    /// Watchdog: oldest acceptable leg data and state estimate, s.
    pub leg_stale_s: f64,
    pub est_stale_s: f64,
    /// Tilt from upright allowed in stand-up, stand, crouch (and to leave passive), rad.
    pub tilt_limit_rad: f64,
    /// Tilt from the planned attitude allowed during the jump, rad, plus the plan's aim when it
    /// has one (`Playable::aim_turn`).
    pub attitude_tol_rad: f64,
    /// Landing: tilt from the planned end attitude or upright (the smaller counts), rad.
    pub landing_tilt_limit_rad: f64,
    /// Measured joint angles may exceed the robot's limits by this much, rad.
    pub joint_limit_margin_rad: f64,
    /// Body feedback in stance: while the plan has feet down, the jump state tracks the plan's CoM
    /// and attitude with a feedback wrench added to the planned forces, distributed over the
    /// stance feet by the force QP (plans with a body only; `.dat` files play open loop).
    pub stance_control: BodyControl,
    /// The stance feedback's momentum gains (`stance_control.kd_omega_1_s`'s) of a sideways plan
    /// (a left or right jump or flip), per axis of the plan's heading frame, 1/s: the pitch a side
    /// flip's push leaves is off the motion's axis, and its flight carries it to touchdown. A
    /// front jump, whose pitch is its motion's, keeps `stance_control`'s.
    pub sideways_kd_omega_1_s: [f64; 3],
    /// The stance feedback's rate term acts on the whole robot's angular momentum about its CoM
    /// (from the trunk's rate and the joints' motion) against the plan's rigid body's, instead of
    /// on the trunk's rate against the plan's.
    pub stance_tracks_momentum: bool,
    /// The stance feedback measures the whole robot's CoM (trunk and legs) against the plan's
    /// CoM, and the feet's lever arms about it, instead of the trunk origin's.
    pub stance_about_com: bool,
    /// The landing's balance controller: the feet that are down hold the body with forces from the
    /// QP towards rest over them (level, stand height); the others swing to the landing posture.
    /// Off: the low-pass filter on the joint targets alone, for every leg.
    pub landing_control: BodyControl,
    /// The QP's friction pyramids use this fraction of the plan's ground friction.
    pub friction_fraction: f64,
    /// Touchdown and the landing's contacts: a foot is down when it is within
    /// `contact_height_m` of the landing ground and the ground force the drives' torques imply
    /// is at least this, N (0: by height alone).
    pub contact_force_n: f64,
    /// Joint PD of a leg under force control in the landing, towards the landing filter's target
    /// (N m / rad, N m s / rad): soft, so that the QP's forces carry the body while the ab/ad joint
    /// does not splay under the tangential force.
    pub landing_stance_kp: [f64; 3],
    pub landing_stance_kd: [f64; 3],
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            dt_s: 0.002,
            passive_settle_s: 0.5,
            max_faults: 3,
            fold_s: 1.0,
            fold_hold_s: 0.5,
            fold_q_rad: [0.0, -1.2, 2.7],
            stand_up_s: 1.5,
            recovery_stand_after_landing: true,
            stand_ramp_s: 0.5,
            stand_gains: Gains::uniform(40.0, 1.5),
            gravity_feed_forward: true,
            crouch_s: 1.0,
            crouch_hold_s: 0.3,
            crouch_gains: Gains::uniform(40.0, 1.5),
            jump_gains: Gains::uniform(40.0, 1.5),
            dat_gains: Gains::uniform(10.0, 1.0),
            jump_stance_gains: Gains {
                kp: [10.0; 3],
                kd: [1.0, 0.0, 0.0],
            },
            flip_stance_gains: Gains {
                kp: [80.0, 10.0, 10.0],
                kd: [1.0, 0.0, 0.0],
            },
            contact_min_feet: 2,
            contact_height_m: 0.02,
            min_flight_s: 0.05,
            landing_gains: Gains {
                kp: [25.0, 45.0, 45.0],
                kd: [1.5, 2.5, 2.5],
            },
            landing_filter_tau_s: 0.05,
            landing_s: 1.0,
            fault_kd: [1.0, 1.0, 1.0],
            fault_hold_s: 2.0,
            leg_stale_s: 0.02,
            est_stale_s: 0.05,
            tilt_limit_rad: 0.6,
            attitude_tol_rad: 1.0,
            landing_tilt_limit_rad: 1.2,
            joint_limit_margin_rad: 0.3,
            // On the one pair of feet of the two-feet phase the CoM drifts from its plan with
            // lower position gains (survey --seeds 5: 32 of 72 feasible plans land against 27 of
            // 72 at kp 60, kd 12); the attitude's and momentum's gains are a flip's (its push
            // speeds the trunk up at about 36 rad/s^2; docs/controller.md).
            stance_control: BodyControl {
                enabled: true,
                kp_pos_1_s2: [120.0, 120.0, 120.0],
                kd_vel_1_s: [20.0, 20.0, 20.0],
                kp_rot_1_s2: [250.0, 250.0, 250.0],
                kd_omega_1_s: [25.0, 25.0, 25.0],
                fz_max_n: 300.0,
                weights: QpWeights::default(),
            },
            // A side flip's push left the whole robot's momentum tilted 0.07 rad about the
            // plan's y, a pitch its flight carried to touchdown: 100 there lands 39 of 40 side
            // flips against 34 of 40 at 25. On a front jump pushed by the feedback alone (its
            // feed-forward taken away) the same gain about its own pitch tipped it over.
            sideways_kd_omega_1_s: [25.0, 100.0, 25.0],
            stance_tracks_momentum: true,
            stance_about_com: true,
            landing_control: BodyControl {
                enabled: true,
                kp_pos_1_s2: [30.0, 30.0, 80.0],
                kd_vel_1_s: [10.0, 10.0, 14.0],
                kp_rot_1_s2: [80.0, 80.0, 40.0],
                kd_omega_1_s: [12.0, 12.0, 8.0],
                fz_max_n: 300.0,
                weights: QpWeights::default(),
            },
            friction_fraction: 0.9,
            contact_force_n: 10.0,
            landing_stance_kp: [20.0, 3.0, 3.0],
            landing_stance_kd: [0.5, 0.3, 0.3],
        }
    }
}

/// The controller could not be built (or could not take on a saved state).
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    #[error("cannot resume a controller's state: {0}")]
    Resume(&'static str),
    #[error("controller config field `{field}`: {reason}")]
    Config { field: &'static str, reason: String },
    #[error("trajectory: {0}")]
    Trajectory(String),
    #[error(transparent)]
    File(#[from] crate::yaml::YamlError),
    #[error("{path}: {source}")]
    InFile {
        path: std::path::PathBuf,
        source: Box<ControllerError>,
    },
}

impl ControllerConfig {
    /// Reads a configuration file (YAML, every field) and checks it: an unknown or missing field
    /// and a value out of range are refused, naming the file and the field.
    pub fn load(path: &std::path::Path) -> Result<Self, ControllerError> {
        let cfg: Self = crate::yaml::load(path)?;
        cfg.validate().map_err(|e| ControllerError::InFile {
            path: path.to_path_buf(),
            source: Box::new(e),
        })?;
        Ok(cfg)
    }

    pub fn validate(&self) -> Result<(), ControllerError> {
        let pos = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ControllerError::Config {
                    field,
                    reason: format!("must be finite and > 0, got {v}"),
                })
            }
        };
        let nonneg = |field: &'static str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(ControllerError::Config {
                    field,
                    reason: format!("must be finite and >= 0, got {v}"),
                })
            }
        };
        pos("dt_s", self.dt_s)?;
        nonneg("passive_settle_s", self.passive_settle_s)?;
        nonneg("fold_s", self.fold_s)?;
        nonneg("fold_hold_s", self.fold_hold_s)?;
        for v in &self.fold_q_rad {
            if !v.is_finite() {
                return Err(ControllerError::Config {
                    field: "fold_q_rad",
                    reason: format!("must be finite, got {v}"),
                });
            }
        }
        pos("stand_up_s", self.stand_up_s)?;
        nonneg("stand_ramp_s", self.stand_ramp_s)?;
        nonneg("crouch_s", self.crouch_s)?;
        nonneg("crouch_hold_s", self.crouch_hold_s)?;
        nonneg("contact_height_m", self.contact_height_m)?;
        nonneg("min_flight_s", self.min_flight_s)?;
        pos("landing_filter_tau_s", self.landing_filter_tau_s)?;
        pos("landing_s", self.landing_s)?;
        pos("fault_hold_s", self.fault_hold_s)?;
        pos("leg_stale_s", self.leg_stale_s)?;
        pos("est_stale_s", self.est_stale_s)?;
        pos("tilt_limit_rad", self.tilt_limit_rad)?;
        pos("attitude_tol_rad", self.attitude_tol_rad)?;
        pos("landing_tilt_limit_rad", self.landing_tilt_limit_rad)?;
        nonneg("joint_limit_margin_rad", self.joint_limit_margin_rad)?;
        for (name, g) in [
            ("stand_gains", &self.stand_gains),
            ("crouch_gains", &self.crouch_gains),
            ("jump_gains", &self.jump_gains),
            ("dat_gains", &self.dat_gains),
            ("jump_stance_gains", &self.jump_stance_gains),
            ("flip_stance_gains", &self.flip_stance_gains),
            ("landing_gains", &self.landing_gains),
        ] {
            for v in g.kp.iter().chain(&g.kd) {
                nonneg(name, *v)?;
            }
        }
        for v in &self.fault_kd {
            nonneg("fault_kd", *v)?;
        }
        for v in &self.sideways_kd_omega_1_s {
            nonneg("sideways_kd_omega_1_s", *v)?;
        }
        for (name, c) in [
            ("stance_control", &self.stance_control),
            ("landing_control", &self.landing_control),
        ] {
            for v in c.numbers() {
                nonneg(name, v)?;
            }
            pos(name, c.fz_max_n)?;
        }
        pos("friction_fraction", self.friction_fraction)?;
        nonneg("contact_force_n", self.contact_force_n)?;
        for v in &self.landing_stance_kp {
            nonneg("landing_stance_kp", *v)?;
        }
        for v in &self.landing_stance_kd {
            nonneg("landing_stance_kd", *v)?;
        }
        if self.contact_min_feet == 0 || self.contact_min_feet > 4 {
            return Err(ControllerError::Config {
                field: "contact_min_feet",
                reason: format!("must be 1..4, got {}", self.contact_min_feet),
            });
        }
        Ok(())
    }
}

/// What a state hands back after its tick.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Step {
    pub next: Option<StateId>,
    pub detail: Detail,
}

impl Step {
    pub fn stay(detail: Detail) -> Self {
        Self { next: None, detail }
    }
    pub fn go(next: StateId) -> Self {
        Self {
            next: Some(next),
            detail: Detail::None,
        }
    }
}

/// Read-only data of one tick, shared by the states.
pub(crate) struct Ctx<'a> {
    pub cfg: &'a ControllerConfig,
    pub kin: &'a LegKinematics,
    pub bounds: &'a JointBounds,
    pub stand_q_rad: [f64; NUM_JOINTS],
    pub weight_per_foot_n: f64,
    pub pivots_body_m: [[f64; 3]; NUM_LEGS],
    pub foot_radius_m: f64,
    /// The robot's multibody (the whole-body momentum of the stance feedback).
    pub robot: &'a RobotDescription,
    /// The lumped body the body controllers act on: mass, kg, and inertia, body frame, kg m^2.
    pub mass_kg: f64,
    pub inertia_body_kg_m2: Matrix3<f64>,
    /// Trunk height above the feet at the stand posture, m.
    pub stand_height_m: f64,
    pub playable: Option<&'a dyn Playable>,
    /// Measured attitude (identity when the estimate is unusable).
    pub rot: Rotation3<f64>,
    pub tilt_rad: f64,
    pub inputs_fresh: bool,
    pub faults: u32,
}

// The states live in place: boxing the jump's (its playback sample with the planned body) would
// allocate at a transition, inside the tick.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug)]
enum State {
    Passive(Passive),
    StandUp(StandUp),
    Stand(Stand),
    Crouch(Crouch),
    Jump(Jump),
    Landing(Landing),
    Fault(Fault),
}

impl State {
    fn id(&self) -> StateId {
        match self {
            State::Passive(_) => StateId::Passive,
            State::StandUp(_) => StateId::StandUp,
            State::Stand(_) => StateId::Stand,
            State::Crouch(_) => StateId::Crouch,
            State::Jump(_) => StateId::Jump,
            State::Landing(_) => StateId::Landing,
            State::Fault(_) => StateId::Fault,
        }
    }
}

/// What does not change after construction.
struct Fixed {
    cfg: ControllerConfig,
    kin: LegKinematics,
    bounds: JointBounds,
    stand_q_rad: [f64; NUM_JOINTS],
    weight_per_foot_n: f64,
    pivots_body_m: [[f64; 3]; NUM_LEGS],
    foot_radius_m: f64,
    robot: RobotDescription,
    mass_kg: f64,
    inertia_body_kg_m2: Matrix3<f64>,
    stand_height_m: f64,
    playable: Option<Box<dyn Playable>>,
    /// The library's trajectories and names, in index order (`Controller::with_library`).
    library: Option<LibraryTrajectories>,
    request_limits: RequestLimits,
}

/// The library's entries as the controller plays them.
struct LibraryTrajectories {
    trajectories: Vec<Trajectory>,
    names: Vec<String>,
}

/// The trajectory `which` names: the loaded one, a library entry or the plan for a request.
fn active_playable<'a>(
    fixed: &'a Fixed,
    planned: &'a Option<Box<PlannedTrajectory>>,
    which: TrajectoryRef,
) -> Option<&'a dyn Playable> {
    match which {
        TrajectoryRef::None => None,
        TrajectoryRef::Loaded => fixed.playable.as_deref(),
        TrajectoryRef::Entry(i) => fixed
            .library
            .as_ref()
            .and_then(|l| l.trajectories.get(i as usize))
            .map(|t| t as &dyn Playable),
        TrajectoryRef::Planned(_) => planned.as_deref().map(|p| &p.trajectory as &dyn Playable),
    }
}

/// The joint angles of a trajectory's first frame (what the crouch ramps to).
fn first_frame_q_rad(p: Option<&dyn Playable>) -> [f64; NUM_JOINTS] {
    let mut s = PlaybackSample::default();
    match p {
        Some(p) => {
            p.sample(0.0, &mut s);
            s.joints.q_rad
        }
        None => [0.0; NUM_JOINTS],
    }
}

/// A library request the worker has not answered for good yet.
#[derive(Clone, Copy, Debug)]
struct Pending {
    request_number: i64,
    motion: RequestMotion,
    /// Planning between entries (from the nearest, its distance).
    planning: Option<(u32, f64)>,
}

impl Fixed {
    fn ctx<'a>(
        &'a self,
        playable: Option<&'a dyn Playable>,
        rot: Rotation3<f64>,
        inputs_fresh: bool,
        faults: u32,
    ) -> Ctx<'a> {
        Ctx {
            cfg: &self.cfg,
            kin: &self.kin,
            bounds: &self.bounds,
            stand_q_rad: self.stand_q_rad,
            weight_per_foot_n: self.weight_per_foot_n,
            pivots_body_m: self.pivots_body_m,
            foot_radius_m: self.foot_radius_m,
            robot: &self.robot,
            mass_kg: self.mass_kg,
            inertia_body_kg_m2: self.inertia_body_kg_m2,
            stand_height_m: self.stand_height_m,
            playable,
            tilt_rad: safety::tilt_from_upright(&rot),
            rot,
            inputs_fresh,
            faults,
        }
    }
}

/// A controller's state before its first jump request ([`Controller::before_request`]), with the
/// robot and configuration it holds for.
#[derive(Clone, Debug)]
pub struct BeforeRequest {
    cfg: ControllerConfig,
    robot: RobotDescription,
    state: State,
    t_prev_s: Option<f64>,
    last_q_des_rad: [f64; NUM_JOINTS],
    last_good_q_rad: [f64; NUM_JOINTS],
    active_request: i64,
    faults: u32,
    torque_clamps: u64,
}

/// The jump controller. Build once (this allocates), then call [`Controller::tick`] every control
/// period (this does not).
pub struct Controller {
    fixed: Fixed,
    state: State,
    t_prev_s: Option<f64>,
    last_q_des_rad: [f64; NUM_JOINTS],
    last_good_q_rad: [f64; NUM_JOINTS],
    last_request_number: Option<i64>,
    active_request: i64,
    faults: u32,
    torque_clamps: u64,
    /// The body controllers' force distribution (built once, solved without allocating).
    qp: ForceQp,
    /// The library's worker thread (`with_library`), the request it works on, the plan it made
    /// for the last planned request, and a plan it could not take back to free.
    worker: Option<LibraryWorker>,
    pending: Option<Pending>,
    planned: Option<Box<PlannedTrajectory>>,
    kept: Option<Box<PlannedTrajectory>>,
    /// The trajectory a request plays (and its distance from the request in the library).
    active: TrajectoryRef,
    active_distance: Option<f64>,
}

impl Controller {
    /// A controller for `robot`, playing `playable` on request (none: requests are refused).
    /// Checks the configuration, and that the trajectory is finite and inside the joint limits at
    /// every millisecond.
    pub fn new(
        robot: &RobotDescription,
        cfg: ControllerConfig,
        playable: Option<Box<dyn Playable>>,
    ) -> Result<Self, ControllerError> {
        let bounds = JointBounds::from_robot(robot);
        if let Some(p) = playable.as_deref() {
            check_playable(p, &bounds)?;
        }
        let friction = playable.as_deref().map(|p| p.ground_friction());
        let active = if playable.is_some() {
            TrajectoryRef::Loaded
        } else {
            TrajectoryRef::None
        };
        let mut c = Self::build(robot, cfg, playable, None, friction)?;
        c.active = active;
        Ok(c)
    }

    /// A controller that plays `repertoire` (`library::runtime::Repertoire::load`): each
    /// `jump_request` goes to `worker`, which picks the nearest entry (or plans between entries,
    /// or refuses) off the tick; the tick plays its answer. Every entry's trajectory is checked
    /// as `new` checks one (finite, inside the joint limits at every millisecond), and the entries
    /// must share one ground friction (the force QP is built for it); a refusal names the entry's
    /// file.
    pub fn with_library(
        robot: &RobotDescription,
        cfg: ControllerConfig,
        repertoire: Repertoire,
        worker: LibraryWorker,
    ) -> Result<Self, ControllerError> {
        let bounds = JointBounds::from_robot(robot);
        let lib = &repertoire.library;
        let friction = repertoire.trajectories.first().map(|t| t.ground_friction());
        for (e, t) in lib.index.entries.iter().zip(&repertoire.trajectories) {
            let in_file = |source| ControllerError::InFile {
                path: lib.file_path(e),
                source: Box::new(source),
            };
            check_playable(t, &bounds).map_err(in_file)?;
            if Some(t.ground_friction()) != friction {
                return Err(in_file(ControllerError::Trajectory(format!(
                    "planned for ground friction {}, the library's first entry for {}: one controller plays one ground",
                    t.ground_friction(),
                    friction.unwrap_or_default()
                ))));
            }
        }
        let names = lib.index.entries.iter().map(|e| e.name.clone()).collect();
        let library = LibraryTrajectories {
            trajectories: repertoire.trajectories,
            names,
        };
        let mut c = Self::build(robot, cfg, None, Some(library), friction)?;
        c.worker = Some(worker);
        Ok(c)
    }

    fn build(
        robot: &RobotDescription,
        cfg: ControllerConfig,
        playable: Option<Box<dyn Playable>>,
        library: Option<LibraryTrajectories>,
        ground_friction: Option<f64>,
    ) -> Result<Self, ControllerError> {
        cfg.validate()?;
        let bounds = JointBounds::from_robot(robot);
        let stand_q_rad = std::array::from_fn(|i| robot.stand_q_rad[i % 3]);
        let kin = LegKinematics::new(robot);
        let stand_height_m = -kin
            .foot_pos_hip(0, &nalgebra::Vector3::from(robot.stand_q_rad))
            .z;
        let ground_friction =
            ground_friction.unwrap_or(crate::planner::task::DEFAULT_GROUND_FRICTION);
        let qp = ForceQp::new(cfg.friction_fraction * ground_friction, FZ_MIN_N).map_err(|e| {
            ControllerError::Config {
                field: "friction_fraction",
                reason: e.to_string(),
            }
        })?;
        Ok(Self {
            qp,
            fixed: Fixed {
                kin,
                mass_kg: robot.srb.mass_kg,
                inertia_body_kg_m2: Matrix3::from_diagonal(&nalgebra::Vector3::from(
                    robot.srb_inertia_body_diag_kg_m2(),
                )),
                stand_height_m,
                weight_per_foot_n: robot.srb.mass_kg * crate::robot::GRAVITY_M_S2 / NUM_LEGS as f64,
                pivots_body_m: std::array::from_fn(|leg| robot.abad_pivot_body_m(leg)),
                foot_radius_m: robot.legs.foot_radius_m,
                robot: robot.clone(),
                bounds,
                stand_q_rad,
                playable,
                library,
                request_limits: RequestLimits::for_robot(robot),
                cfg,
            },
            state: State::Passive(Passive::enter()),
            t_prev_s: None,
            last_q_des_rad: stand_q_rad,
            last_good_q_rad: stand_q_rad,
            last_request_number: None,
            active_request: 0,
            faults: 0,
            torque_clamps: 0,
            worker: None,
            pending: None,
            planned: None,
            kept: None,
            active: TrajectoryRef::None,
            active_distance: None,
        })
    }

    /// What this controller carries from one tick to the next, while it has not yet seen a jump
    /// request: `None` once it has (or while a library worker or a plan of its own is part of
    /// it). A controller built with the same robot and configuration that [`Self::resume`]s it
    /// ticks on exactly as this one would, whatever trajectory it was built with: before a
    /// request the states (passive, stand-up, stand, fault) read no trajectory, and the force QP,
    /// warm-started from tick to tick, is first solved in the jump. The closed-loop proof
    /// simulates the stand-up once for many plans (`jump-library`'s `verify::StandUpStart`).
    pub fn before_request(&self) -> Option<BeforeRequest> {
        let quiet = self.last_request_number.is_none()
            && self.worker.is_none()
            && self.pending.is_none()
            && self.planned.is_none()
            && self.kept.is_none();
        let state_reads_no_plan = matches!(
            self.state,
            State::Passive(_) | State::StandUp(_) | State::Stand(_) | State::Fault(_)
        );
        (quiet && state_reads_no_plan).then(|| BeforeRequest {
            cfg: self.fixed.cfg.clone(),
            robot: self.fixed.robot.clone(),
            state: self.state,
            t_prev_s: self.t_prev_s,
            last_q_des_rad: self.last_q_des_rad,
            last_good_q_rad: self.last_good_q_rad,
            active_request: self.active_request,
            faults: self.faults,
            torque_clamps: self.torque_clamps,
        })
    }

    /// Takes on the state of another controller [`Self::before_request`] saved. Refused (and this
    /// controller left as it was) unless both have the same robot and configuration and this one
    /// has not seen a request either.
    pub fn resume(&mut self, saved: &BeforeRequest) -> Result<(), ControllerError> {
        let refuse = |reason| Err(ControllerError::Resume(reason));
        if saved.cfg != self.fixed.cfg {
            return refuse("it was saved with another configuration");
        }
        if saved.robot != self.fixed.robot {
            return refuse("it was saved for another robot");
        }
        if self.before_request().is_none() {
            return refuse("this controller has seen a request");
        }
        self.state = saved.state;
        self.t_prev_s = saved.t_prev_s;
        self.last_q_des_rad = saved.last_q_des_rad;
        self.last_good_q_rad = saved.last_good_q_rad;
        self.active_request = saved.active_request;
        self.faults = saved.faults;
        self.torque_clamps = saved.torque_clamps;
        Ok(())
    }

    pub fn config(&self) -> &ControllerConfig {
        &self.fixed.cfg
    }

    pub fn state(&self) -> StateId {
        self.state.id()
    }

    pub fn bounds(&self) -> &JointBounds {
        &self.fixed.bounds
    }

    /// The trajectory the last request plays (the loaded one before any).
    pub fn playable(&self) -> Option<&dyn Playable> {
        active_playable(&self.fixed, &self.planned, self.active)
    }

    /// The name of a library entry or a planned trajectory (`Status::trajectory`); None for the
    /// loaded trajectory (the node knows its file) and for none.
    pub fn trajectory_name(&self, which: TrajectoryRef) -> Option<&str> {
        match which {
            TrajectoryRef::Entry(i) => self
                .fixed
                .library
                .as_ref()
                .and_then(|l| l.names.get(i as usize))
                .map(String::as_str),
            TrajectoryRef::Planned(n) if which == self.active || n == self.active_request => {
                self.planned.as_deref().map(|p| p.name.as_str())
            }
            _ => None,
        }
    }

    /// The library's entry names in index order (empty without a library).
    pub fn library_names(&self) -> &[String] {
        self.fixed.library.as_ref().map_or(&[], |l| &l.names)
    }

    /// The library request waiting for the worker's answer (its reply comes then).
    pub fn pending_request(&self) -> Option<i64> {
        self.pending.map(|p| p.request_number)
    }

    /// The last request number acted on (None before any): the node's `--auto-jump` sends the
    /// next one.
    pub fn last_request_number(&self) -> Option<i64> {
        self.last_request_number
    }

    /// One control tick: no allocation, no panic on any input.
    pub fn tick(&mut self, input: &TickInput, out: &mut TickOutput) {
        let state_before = self.state.id();
        out.reply = None;
        // A non-finite clock is a fault below; time the states with a synthetic one meanwhile.
        let mut inp = *input;
        let t_prev = self.t_prev_s.unwrap_or(input.t_s - self.fixed.cfg.dt_s);
        if !inp.t_s.is_finite() {
            inp.t_s = if t_prev.is_finite() {
                t_prev + self.fixed.cfg.dt_s
            } else {
                0.0
            };
        }
        self.t_prev_s = Some(inp.t_s);

        // 1. Inputs: finite, a unit quaternion. Failing either is a zero-torque fault.
        let bad_input = safety::non_finite_input(input).map(Err).unwrap_or(Ok(()));
        let rot = match bad_input.and_then(|_| safety::measured_attitude(&inp)) {
            Ok(r) => Some(r),
            Err(detail) => {
                self.fault(&inp, FaultCode::Internal, detail, true);
                None
            }
        };
        if rot.is_some() {
            self.last_good_q_rad = inp.leg.q_rad;
        }
        let rot_m = rot.unwrap_or_else(Rotation3::identity);
        let stale =
            safety::stale_input(&inp, self.fixed.cfg.leg_stale_s, self.fixed.cfg.est_stale_s);
        let active = !matches!(self.state.id(), StateId::Passive | StateId::Fault);
        if let (Some(detail), true) = (stale, active) {
            self.fault(&inp, FaultCode::StaleInput, detail, false);
        }

        // 2. Requests, then (if no request was answered this tick) the library worker's next
        // answer: one reply per tick.
        if let Some(req) = inp.request {
            out.reply = self.handle_request(&req, &inp, rot_m);
        }
        if out.reply.is_none() {
            if let Some(answer) = self.worker.as_ref().and_then(|w| w.poll()) {
                out.reply = self.handle_answer(answer, &inp, rot_m);
            }
        }

        // 3. The state's command (a transition runs the new state's first tick at once).
        let mut cmd = LegCommand::zero_torque();
        let mut detail = Detail::None;
        for _ in 0..4 {
            let playable = active_playable(&self.fixed, &self.planned, self.active);
            let ctx = self.fixed.ctx(
                playable,
                rot_m,
                stale.is_none() && rot.is_some(),
                self.faults,
            );
            let step = match &mut self.state {
                State::Passive(s) => s.run(&ctx, &inp, &mut cmd),
                State::StandUp(s) => s.run(&ctx, &inp, &mut cmd),
                State::Stand(s) => s.run(&ctx, &inp, &mut cmd),
                State::Crouch(s) => s.run(&ctx, &inp, &mut cmd),
                State::Jump(s) => s.run(&ctx, &inp, &mut cmd, &mut self.qp),
                State::Landing(s) => s.run(&ctx, &inp, &mut cmd, &mut self.qp),
                State::Fault(s) => s.run(&ctx, &inp, &mut cmd),
            };
            detail = step.detail;
            match step.next {
                None => break,
                Some(next) => self.transition(next, &inp, rot_m, &cmd),
            }
        }

        // 4. Limits in the active states: joint angles, attitude against the state's reference.
        let active = !matches!(self.state.id(), StateId::Passive | StateId::Fault);
        if active {
            let ctx = self.ctx(rot_m, true);
            let reference = match &self.state {
                State::StandUp(s) => s.attitude_reference(&ctx),
                State::Stand(s) => s.attitude_reference(&ctx),
                State::Crouch(s) => s.attitude_reference(&ctx),
                State::Jump(s) => s.attitude_reference(&ctx),
                State::Landing(s) => s.attitude_reference(&ctx),
                State::Passive(s) => s.attitude_reference(),
                State::Fault(s) => s.attitude_reference(),
            };
            // Stand-up starts wherever the robot lies, even beyond the limits (stand_up.rs).
            let joints = if matches!(self.state, State::StandUp(_)) {
                None
            } else {
                safety::joint_out_of_limits(
                    &inp.leg.q_rad,
                    &self.fixed.bounds,
                    self.fixed.cfg.joint_limit_margin_rad,
                )
            };
            let violation = joints.or_else(|| safety::attitude_violation(&reference, &rot_m));
            if let Some(d) = violation {
                self.fault(&inp, FaultCode::Limit, d, false);
                detail = self.run_fault(&inp, rot_m, &mut cmd);
            }
        }

        // 5. The final guard: clamp to the robot, and no NaN ever leaves.
        let mut bounds = self.fixed.bounds;
        if let State::StandUp(s) = &self.state {
            for (i, q) in s.q_start_rad().iter().enumerate() {
                bounds.q_min_rad[i] = bounds.q_min_rad[i].min(*q);
                bounds.q_max_rad[i] = bounds.q_max_rad[i].max(*q);
            }
        }
        match safety::guard_command(&mut cmd, &bounds) {
            Ok(n) => self.torque_clamps += (n > 0) as u64,
            Err((field, index)) => {
                let d = Detail::NonFiniteCommand { field, index };
                self.fault(&inp, FaultCode::Internal, d, true);
                detail = d;
                cmd = LegCommand::zero_torque();
            }
        }
        self.last_q_des_rad = cmd.q_des_rad;

        out.command = cmd;
        out.status = self.status(detail);
        out.state_changed = self.state.id() != state_before;
    }

    fn ctx(&self, rot: Rotation3<f64>, inputs_fresh: bool) -> Ctx<'_> {
        let playable = active_playable(&self.fixed, &self.planned, self.active);
        self.fixed.ctx(playable, rot, inputs_fresh, self.faults)
    }

    fn run_fault(&mut self, inp: &TickInput, rot: Rotation3<f64>, cmd: &mut LegCommand) -> Detail {
        let playable = active_playable(&self.fixed, &self.planned, self.active);
        let ctx = self.fixed.ctx(playable, rot, false, self.faults);
        match &mut self.state {
            State::Fault(f) => f.run(&ctx, inp, cmd).detail,
            _ => Detail::None,
        }
    }

    /// Enters the fault state (or, already there, switches it to zero torque if asked).
    fn fault(&mut self, inp: &TickInput, code: FaultCode, detail: Detail, zero_torque: bool) {
        if let State::Fault(f) = &mut self.state {
            if zero_torque {
                f.renew_zero_torque(inp.t_s, code, detail);
            }
            return;
        }
        self.faults = self.faults.saturating_add(1);
        self.state = State::Fault(Fault::enter(
            inp,
            code,
            detail,
            zero_torque,
            &self.last_good_q_rad,
        ));
    }

    fn transition(
        &mut self,
        next: StateId,
        inp: &TickInput,
        rot: Rotation3<f64>,
        cmd: &LegCommand,
    ) {
        let ctx = self.ctx(rot, true);
        let new = match (next, &self.state) {
            (StateId::Passive, _) => State::Passive(Passive::enter()),
            (StateId::StandUp, prev) => {
                let after_jump = matches!(prev, State::Landing(_));
                State::StandUp(StandUp::enter(&ctx, inp, after_jump))
            }
            (StateId::Stand, prev) => {
                // After a landing the ramp starts from the measured angles: the balance
                // controller held the feet that were down by force with soft joint gains, so its
                // joint targets (reached for the ground, below it) are not where the legs are,
                // and the stand gains on them would kick the body off its feet.
                let from_landing = matches!(prev, State::Landing(_));
                let after_jump = from_landing || matches!(prev, State::StandUp(s) if s.after_jump);
                let from = if from_landing {
                    &inp.leg.q_rad
                } else {
                    &cmd.q_des_rad
                };
                State::Stand(Stand::enter(&ctx, inp, from, after_jump))
            }
            (StateId::Crouch, _) => State::Crouch(Crouch::enter(
                &ctx,
                inp,
                &self.last_q_des_rad,
                &first_frame_q_rad(ctx.playable),
            )),
            (StateId::Jump, _) => State::Jump(Jump::enter(&ctx, inp)),
            (StateId::Landing, prev) => {
                let (t0, heading, by_contact, feet, ground, balance) = match prev {
                    State::Jump(j) => (
                        j.t0_s,
                        j.heading,
                        j.by_contact,
                        j.feet_down,
                        j.landing_ground_z_m(&ctx),
                        j.anchor_world_m.is_some(),
                    ),
                    _ => (
                        inp.t_s,
                        Rotation3::identity(),
                        false,
                        super::contact::feet_down(&ctx, inp, 0.0),
                        0.0,
                        false,
                    ),
                };
                let landing = Landing::enter(&ctx, inp, t0, heading, by_contact, feet, ground);
                State::Landing(if balance {
                    landing
                } else {
                    landing.filter_only()
                })
            }
            (StateId::Fault, _) => State::Fault(Fault::enter(
                inp,
                FaultCode::Internal,
                Detail::None,
                false,
                &self.last_good_q_rad,
            )),
        };
        self.state = new;
    }

    fn handle_request(
        &mut self,
        req: &JumpRequest,
        inp: &TickInput,
        rot: Rotation3<f64>,
    ) -> Option<Reply> {
        let reply = reply_for(req.request_number);
        match request::check_number(req.request_number, self.last_request_number) {
            // Acted on once: the same number again is ignored without a reply.
            NumberCheck::Repeat => return None,
            // Not recorded, so that no number can lock later requests out.
            NumberCheck::Refused => {
                let last = self.last_request_number.unwrap_or(0);
                let number = req.request_number;
                let detail = Detail::RequestNumberRefused { number, last };
                return reply(false, FaultCode::BadRequest, detail);
            }
            NumberCheck::New => self.last_request_number = Some(req.request_number),
        }
        let state = self.state.id();
        match req.motion {
            RequestMotion::Unknown(code) => {
                return reply(false, FaultCode::BadRequest, Detail::UnknownMotion { code })
            }
            RequestMotion::Unavailable {
                mode,
                name,
                available,
            } => {
                let d = Detail::ModeUnavailable {
                    mode,
                    name,
                    available,
                };
                return reply(false, FaultCode::BadRequest, d);
            }
            RequestMotion::Invalid { reason } => {
                return reply(
                    false,
                    FaultCode::BadRequest,
                    Detail::InvalidRequest { reason },
                )
            }
            // Passive is always allowed, as upstream's mode 0: zero torque, held until a stand.
            RequestMotion::Passive => {
                self.pending = None;
                self.state = State::Passive(Passive::held());
                return reply(true, FaultCode::None, Detail::PassiveRequested);
            }
            _ => {}
        }
        // Stand and cancel start nothing: their targets are not read.
        if req.motion == RequestMotion::Stand {
            return match state {
                StateId::Passive => {
                    // Released from a requested hold: passive's own checks decide when to stand.
                    self.state = State::Passive(Passive::enter());
                    reply(true, FaultCode::None, Detail::StandRequested)
                }
                StateId::StandUp | StateId::Stand => {
                    reply(true, FaultCode::None, Detail::AlreadyStanding { state })
                }
                StateId::Crouch => {
                    self.crouch_to_stand(inp, rot);
                    reply(true, FaultCode::None, Detail::Cancelled)
                }
                StateId::Jump | StateId::Landing | StateId::Fault => {
                    reply(false, FaultCode::Busy, Detail::NotReady { state })
                }
            };
        }
        if req.motion == RequestMotion::Cancel {
            // A request the library's worker still works on: its answer will be ignored.
            if self.pending.take().is_some() {
                return reply(true, FaultCode::None, Detail::Cancelled);
            }
            if state == StateId::Crouch {
                self.crouch_to_stand(inp, rot);
                return reply(true, FaultCode::None, Detail::Cancelled);
            }
            return reply(false, FaultCode::None, Detail::NothingToCancel { state });
        }
        if let Some(detail) = self.fixed.request_limits.check(req) {
            return reply(false, FaultCode::BadRequest, detail);
        }
        if self.worker.is_some() {
            return self.library_request(req);
        }
        if state != StateId::Stand {
            return reply(false, FaultCode::Busy, Detail::NotReady { state });
        }
        let Some(p) = self.fixed.playable.as_deref() else {
            return reply(false, FaultCode::NoTrajectory, Detail::NoTrajectoryLoaded);
        };
        let loaded = p.motion();
        if req.motion != RequestMotion::Loaded && Some(req.motion) != loaded {
            return reply(
                false,
                FaultCode::NoTrajectory,
                Detail::MotionMismatch {
                    requested: req.motion,
                    loaded,
                },
            );
        }
        self.start_crouch(req.request_number, TrajectoryRef::Loaded, None, inp, rot);
        reply(
            true,
            FaultCode::None,
            Detail::Accepted { motion: req.motion },
        )
    }

    /// A jump request with a library: mapped to the selector's query here (a malformed request is
    /// refused at once) and handed to the worker, in any state: a request no trajectory fits is
    /// refused as such even while the robot is busy, and one the library can serve is played only
    /// from stand. The reply comes with the worker's answer ([`Self::handle_answer`]).
    fn library_request(&mut self, req: &JumpRequest) -> Option<Reply> {
        let reply = reply_for(req.request_number);
        let query = match RequestQuery::of(req) {
            Ok(q) => q,
            Err(detail) => return reply(false, FaultCode::BadRequest, detail),
        };
        if self.pending.is_some() {
            return reply(false, FaultCode::Busy, Detail::Choosing);
        }
        let submitted = self
            .worker
            .as_ref()
            .is_some_and(|w| w.submit(req.request_number, query));
        if !submitted {
            return reply(false, FaultCode::Internal, Detail::LibraryUnavailable);
        }
        self.pending = Some(Pending {
            request_number: req.request_number,
            motion: req.motion,
            planning: None,
        });
        None
    }

    /// The library worker's answer to the pending request: play the entry or the plan it names
    /// (crouch, then the jump), say that it plans, or pass its refusal on. An answer to a request
    /// no longer pending (cancelled, or the robot left stand) is dropped; a plan in it goes back
    /// to the worker to be freed.
    fn handle_answer(
        &mut self,
        answer: Answer,
        inp: &TickInput,
        rot: Rotation3<f64>,
    ) -> Option<Reply> {
        let n = answer.request_number();
        let Some(pending) = self.pending.filter(|p| p.request_number == n) else {
            if let Answer::Planned { plan, .. } = answer {
                self.recycle(plan);
            }
            return None;
        };
        let reply = reply_for(n);
        if let Answer::Refused { code, detail, .. } = answer {
            self.pending = None;
            return reply(false, code, detail);
        }
        let state = self.state.id();
        if state != StateId::Stand {
            self.pending = None;
            if let Answer::Planned { plan, .. } = answer {
                self.recycle(plan);
            }
            return reply(false, FaultCode::Busy, Detail::NotReady { state });
        }
        let motion = pending.motion;
        match answer {
            Answer::Refused { .. } => None,
            Answer::Planning {
                nearest, distance, ..
            } => {
                let nearest = nearest as u32;
                self.pending = Some(Pending {
                    planning: Some((nearest, distance)),
                    ..pending
                });
                reply(
                    true,
                    FaultCode::None,
                    Detail::Planning { nearest, distance },
                )
            }
            Answer::Entry {
                entry,
                distance,
                why,
                ..
            } => {
                let count = self
                    .fixed
                    .library
                    .as_ref()
                    .map_or(0, |l| l.trajectories.len());
                if entry >= count {
                    self.pending = None;
                    return reply(false, FaultCode::Internal, Detail::LibraryUnavailable);
                }
                let entry = entry as u32;
                self.start_crouch(n, TrajectoryRef::Entry(entry), Some(distance), inp, rot);
                let detail = match why {
                    None => Detail::LibraryEntry {
                        motion,
                        entry,
                        distance,
                    },
                    Some(why) => Detail::NearestAfterFailedPlan {
                        motion,
                        entry,
                        distance,
                        why,
                    },
                };
                reply(true, FaultCode::None, detail)
            }
            Answer::Planned { plan, .. } => {
                let detail = Detail::PlannedForRequest {
                    motion,
                    nearest: plan.nearest as u32,
                    distance: plan.distance,
                    plan_s: plan.plan_s,
                };
                let distance = plan.distance;
                if let Some(old) = self.planned.replace(plan) {
                    self.recycle(old);
                }
                self.start_crouch(n, TrajectoryRef::Planned(n), Some(distance), inp, rot);
                reply(true, FaultCode::None, detail)
            }
        }
    }

    /// Accepted: crouch towards the first frame of `which`, then play it.
    fn start_crouch(
        &mut self,
        request_number: i64,
        which: TrajectoryRef,
        distance: Option<f64>,
        inp: &TickInput,
        rot: Rotation3<f64>,
    ) {
        self.pending = None;
        self.active = which;
        self.active_distance = distance;
        self.active_request = request_number;
        let ctx = self.ctx(rot, true);
        self.state = State::Crouch(Crouch::enter(
            &ctx,
            inp,
            &self.last_q_des_rad,
            &first_frame_q_rad(ctx.playable),
        ));
    }

    /// A plan no longer played goes back to the worker to be freed off the tick (kept here if
    /// the worker's queue is full).
    fn recycle(&mut self, plan: Box<PlannedTrajectory>) {
        let back = match &self.worker {
            Some(w) => w.recycle(plan),
            None => Some(plan),
        };
        if back.is_some() {
            self.kept = back;
        }
    }

    /// A cancelled crouch: back to stand from the last command.
    fn crouch_to_stand(&mut self, inp: &TickInput, rot: Rotation3<f64>) {
        let ctx = self.ctx(rot, true);
        self.state = State::Stand(Stand::enter(&ctx, inp, &self.last_q_des_rad, false));
    }

    fn status(&self, detail: Detail) -> Status {
        let duration = self.playable().map_or(0.0, |p| p.duration_s());
        let (wire_state, progress, fault_code) = match &self.state {
            State::Passive(_) | State::StandUp(_) => (WireState::Idle, 0.0, FaultCode::None),
            State::Stand(_) if self.pending.is_some() => (WireState::Prepare, 0.0, FaultCode::None),
            State::Stand(s) if s.after_jump => (WireState::Done, 1.0, FaultCode::None),
            State::Stand(_) => (WireState::Idle, 0.0, FaultCode::None),
            State::Crouch(_) => (WireState::Prepare, 0.0, FaultCode::None),
            State::Jump(j) => {
                let progress = if duration > 0.0 {
                    (j.t_play_s / duration).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                let w = if j.in_planned_flight() {
                    WireState::Flight
                } else {
                    WireState::Takeoff
                };
                (w, progress, FaultCode::None)
            }
            State::Landing(_) => (WireState::Landing, 1.0, FaultCode::None),
            State::Fault(f) => (WireState::Fault, 0.0, f.code),
        };
        let detail = match (&self.state, self.pending) {
            (State::Fault(f), _) => f.detail,
            (State::Stand(_), Some(p)) => match p.planning {
                Some((nearest, distance)) => Detail::Planning { nearest, distance },
                None => Detail::Choosing,
            },
            _ => detail,
        };
        Status {
            state: self.state.id(),
            wire_state,
            request_number: self.active_request,
            progress,
            fault_code,
            detail,
            faults: self.faults,
            torque_clamps: self.torque_clamps,
            // While the library chooses, no trajectory is the request's yet.
            trajectory: match self.pending {
                Some(_) => TrajectoryRef::None,
                None => self.active,
            },
            library_distance: self.pending.map_or(self.active_distance, |_| None),
        }
    }
}

/// The request handlers' replies to request `request_number`.
fn reply_for(request_number: i64) -> impl Fn(bool, FaultCode, Detail) -> Option<Reply> {
    move |accepted, code, detail| {
        Some(Reply {
            request_number,
            accepted,
            code,
            detail,
        })
    }
}

/// The trajectory is finite and inside the joint limits at every millisecond (and at its end):
/// the check of every trajectory the controller plays, run before it is handed over (at start,
/// and on the library's worker for a plan made for a request).
pub fn check_playable(p: &dyn Playable, bounds: &JointBounds) -> Result<(), ControllerError> {
    let duration = p.duration_s();
    if !(duration.is_finite() && duration >= 0.0) {
        return Err(ControllerError::Trajectory(format!(
            "duration {duration} s is not finite and >= 0"
        )));
    }
    let n = (duration / 0.001).ceil() as usize;
    let mut s = PlaybackSample::default();
    for k in 0..=n {
        let t = (k as f64 * 0.001).min(duration);
        p.sample(t, &mut s);
        let j = &s.joints;
        let all = j.q_rad.iter().chain(&j.qd_rad_s).chain(&j.tau_n_m);
        if all.into_iter().any(|v| !v.is_finite()) {
            return Err(ControllerError::Trajectory(format!(
                "non-finite target at t = {t:.3} s"
            )));
        }
        for i in 0..NUM_JOINTS {
            let q = j.q_rad[i];
            if q < bounds.q_min_rad[i] - 1e-9 || q > bounds.q_max_rad[i] + 1e-9 {
                return Err(ControllerError::Trajectory(format!(
                    "joint {i} at {q:.4} rad at t = {t:.3} s is outside the robot's limits [{}, {}] rad",
                    bounds.q_min_rad[i], bounds.q_max_rad[i]
                )));
            }
        }
    }
    for (i, q) in p.landing_q_rad().iter().enumerate() {
        if !(q.is_finite() && *q >= bounds.q_min_rad[i] && *q <= bounds.q_max_rad[i]) {
            return Err(ControllerError::Trajectory(format!(
                "landing posture joint {i} = {q} rad is outside the robot's limits"
            )));
        }
    }
    Ok(())
}
