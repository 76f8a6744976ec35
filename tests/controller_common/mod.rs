//! A synthetic robot for the controller tests: joints track the previous command perfectly, the
//! body stands on its lowest foot (or floats while the plan is in flight), and the attitude
//! follows the plan during the jump unless a test overrides it.
#![allow(dead_code)]
use cheetah_jump::controller::{
    Controller, ControllerConfig, DatPlayback, JumpRequest, Playable, PlaybackSample,
    RequestMotion, StateId, TickInput, TickOutput, WireState,
};
use cheetah_jump::dat::DatPlan;
use cheetah_jump::library::index::Entry;
use cheetah_jump::library::runtime::{LibraryWorker, PlayOptions, Repertoire};
use cheetah_jump::library::Library;
use cheetah_jump::planner::constraints::planner_de_settings;
use cheetah_jump::planner::plan;
use cheetah_jump::planner::task::{MotionKind, Task};
use cheetah_jump::robot::{quat_wxyz_from_rot_world_body, LegKinematics, RobotDescription};
use nalgebra::{Rotation3, Vector3};
use std::path::PathBuf;
use std::sync::OnceLock;

/// Upstream's `.dat` plans and their licence, kept in the repository (`data/cheetah-software/`).
pub fn upstream_data() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/cheetah-software")
}

pub fn mc_flip() -> DatPlan {
    DatPlan::load(&upstream_data().join("mc_flip.dat")).unwrap()
}

pub fn robot() -> RobotDescription {
    RobotDescription::builtin("mini-cheetah").unwrap()
}

/// Joint angles of a robot lying on its belly with folded legs.
pub const LYING_Q: [f64; 3] = [0.0, -1.3, 2.6];

pub struct Rig {
    pub ctrl: Controller,
    pub out: TickOutput,
    pub input: TickInput,
    pub kin: LegKinematics,
    pub robot: RobotDescription,
    pub dt_s: f64,
    /// Reference copy of the loaded plan (to make the attitude follow it).
    pub plan: Option<Box<dyn Playable>>,
    pub jump_start_s: Option<f64>,
    /// Attitude override (None: upright, or the plan during the jump).
    pub attitude: Option<Rotation3<f64>>,
    /// Body height override.
    pub body_z_m: Option<f64>,
    pub track: bool,
    /// Lift the body 0.3 m while the plan is in flight (no touchdown before the plan ends).
    pub float_in_flight: bool,
    /// Lift the body 0.3 m until this long after the jump's start, whatever the plan's phase (a
    /// robot that comes down later than planned); None: `float_in_flight` decides.
    pub airborne_until_s: Option<f64>,
    pub history: Vec<(f64, StateId, WireState)>,
}

impl Rig {
    pub fn new<P: Playable + Clone + 'static>(cfg: ControllerConfig, plan: Option<P>) -> Self {
        let robot = robot();
        let playable: Option<Box<dyn Playable>> =
            plan.clone().map(|p| Box::new(p) as Box<dyn Playable>);
        let plan = plan.map(|p| Box::new(p) as Box<dyn Playable>);
        let ctrl = Controller::new(&robot, cfg, playable).unwrap();
        Self::with_controller(ctrl, plan)
    }

    /// A rig around a controller built elsewhere (a library's), with the plan the attitude
    /// follows in the jump (None: upright).
    pub fn with_controller(ctrl: Controller, plan: Option<Box<dyn Playable>>) -> Self {
        let robot = robot();
        let dt_s = ctrl.config().dt_s;
        let mut input = TickInput::default();
        for i in 0..12 {
            input.leg.q_rad[i] = LYING_Q[i % 3];
        }
        Self {
            ctrl,
            out: TickOutput::default(),
            input,
            kin: LegKinematics::new(&robot),
            robot,
            dt_s,
            plan,
            jump_start_s: None,
            attitude: None,
            body_z_m: None,
            track: true,
            float_in_flight: true,
            airborne_until_s: None,
            history: Vec::new(),
        }
    }

    pub fn flip() -> Self {
        Self::new(
            ControllerConfig::default(),
            Some(DatPlayback::stock(mc_flip())),
        )
    }

    pub fn state(&self) -> StateId {
        self.out.status.state
    }

    /// Prepares the next input from the last command, then ticks.
    pub fn tick_with(&mut self, request: Option<JumpRequest>) -> &TickOutput {
        let c = &self.out.command;
        if self.track && c.kp_joint_n_m_rad.iter().any(|&k| k > 0.0) {
            self.input.leg.q_rad = c.q_des_rad;
            self.input.leg.qd_rad_s = c.qd_des_rad_s;
        }
        let t = self.input.t_s + self.dt_s;
        self.input.t_s = t;
        if self.state() == StateId::Jump {
            self.jump_start_s.get_or_insert(t - self.dt_s);
        }
        let planned = match (&self.plan, self.jump_start_s, self.state()) {
            (Some(p), Some(t0), StateId::Jump) => {
                let mut s = PlaybackSample::default();
                p.sample(t - t0, &mut s);
                Some(s.rot_world_body)
            }
            _ => None,
        };
        let rot = self
            .attitude
            .or(planned)
            .unwrap_or_else(Rotation3::identity);
        let mut lowest = f64::INFINITY;
        let mut foot_z = [0.0; 4];
        for (leg, z) in foot_z.iter_mut().enumerate() {
            let o = leg * 3;
            let q = Vector3::new(
                self.input.leg.q_rad[o],
                self.input.leg.q_rad[o + 1],
                self.input.leg.q_rad[o + 2],
            );
            let p = self.kin.foot_pos_hip(leg, &q);
            for j in 0..3 {
                self.input.leg.foot_pos_hip_m[o + j] = p[j];
            }
            let piv = self.robot.abad_pivot_body_m(leg);
            let pb = Vector3::new(piv[0] + p[0], piv[1] + p[1], piv[2] + p[2]);
            *z = (rot * pb).z;
            lowest = lowest.min(*z);
        }
        let airborne = match (self.airborne_until_s, self.jump_start_s) {
            (Some(until), Some(t0)) => self.state() == StateId::Jump && t - t0 < until,
            _ => self.float_in_flight && self.out.status.wire_state == WireState::Flight,
        };
        // The drives report the torque that holds the weight on the feet that stand (within 5 mm
        // of the lowest), an equal share each; nothing in the air.
        // (No allocation here: tests count the allocations of a whole tick of the rig.)
        let standing = foot_z.map(|z| !airborne && z <= lowest + 0.005);
        let n_standing = standing.iter().filter(|&&s| s).count().max(1);
        self.input.leg.tau_est_n_m = [0.0; 12];
        for leg in (0..4).filter(|&l| standing[l]) {
            let o = leg * 3;
            let q = Vector3::new(
                self.input.leg.q_rad[o],
                self.input.leg.q_rad[o + 1],
                self.input.leg.q_rad[o + 2],
            );
            let grf = Vector3::new(0.0, 0.0, self.robot.srb.mass_kg * 9.81 / n_standing as f64);
            let tau = self
                .kin
                .joint_torque_from_foot_force(leg, &q, &-(rot.inverse() * grf));
            for j in 0..3 {
                self.input.leg.tau_est_n_m[o + j] = tau[j];
            }
        }
        let z = self
            .body_z_m
            .unwrap_or(-lowest + if airborne { 0.3 } else { 0.0 });
        self.input.est.pos_world_m = [0.0, 0.0, z];
        self.input.est.quat_wxyz = quat_wxyz_from_rot_world_body(&rot);
        self.input.request = request;
        self.ctrl.tick(&self.input, &mut self.out);
        if self.history.last().map(|h| h.1) != Some(self.out.status.state) {
            self.history
                .push((t, self.out.status.state, self.out.status.wire_state));
        }
        &self.out
    }

    pub fn tick(&mut self) -> &TickOutput {
        self.tick_with(None)
    }

    /// Ticks until `state` (at most `max_s` of controller time); returns the time it took.
    pub fn run_until(&mut self, state: StateId, max_s: f64) -> f64 {
        let t0 = self.input.t_s;
        while self.state() != state {
            assert!(
                self.input.t_s - t0 <= max_s,
                "not in {state:?} after {max_s} s; now {:?}: {}",
                self.state(),
                self.out.status.detail
            );
            self.tick();
        }
        self.input.t_s - t0
    }

    /// Asserts that a timed exit after `expect_s` happened at the first tick at or after it.
    pub fn assert_timed(&self, took_s: f64, expect_s: f64, what: &str) {
        assert!(
            took_s >= expect_s - 1e-9 && took_s <= expect_s + self.dt_s + 1e-9,
            "{what} took {took_s} s, expected {expect_s} s (one tick of {} s late at most)",
            self.dt_s
        );
    }

    pub fn run_for(&mut self, s: f64) {
        let n = (s / self.dt_s).round() as usize;
        for _ in 0..n {
            self.tick();
        }
    }

    pub fn request(&mut self, n: i64, motion: RequestMotion) -> &TickOutput {
        self.tick_with(Some(JumpRequest::new(n, motion)))
    }
}

/// True when the routing table has a route for 224.0.0.0/4 (LCM's udpm needs one).
pub fn multicast_route() -> bool {
    let Ok(t) = std::fs::read_to_string("/proc/net/route") else {
        return false;
    };
    t.lines().skip(1).any(|l| {
        let f: Vec<&str> = l.split_whitespace().collect();
        f.len() > 7 && f[1] == "000000E0" && f[7] == "000000F0"
    })
}

/// `cheetah-sim` next to our own binary in the target directory.
pub fn sim_binary() -> Option<PathBuf> {
    let me = PathBuf::from(env!("CARGO_BIN_EXE_cheetah-jump"));
    let p = me.parent()?.join("cheetah-sim");
    p.is_file().then_some(p)
}

/// `jump-library`, built next to `cheetah-jump` (scripts/test builds the whole workspace first).
pub fn jump_library_binary() -> Option<PathBuf> {
    let me = PathBuf::from(env!("CARGO_BIN_EXE_cheetah-jump"));
    let p = me.parent()?.join("jump-library");
    p.is_file().then_some(p)
}

/// Why the test cannot run here, if it cannot.
pub fn unavailable() -> Option<String> {
    let why = if !multicast_route() {
        "no multicast route (224.0.0.0/4) in this network namespace; run inside \
         scripts/lcm-sandbox or scripts/test"
            .to_string()
    } else if sim_binary().is_none() {
        format!(
            "cheetah-sim is not built next to {} (cargo build -p cheetah-sim --profile test)",
            env!("CARGO_BIN_EXE_cheetah-jump")
        )
    } else {
        return None;
    };
    if std::env::var("CHEETAH_REQUIRE_LCM").as_deref() == Ok("1") {
        panic!("CHEETAH_REQUIRE_LCM=1 but {why}");
    }
    println!("skipped: {why}");
    Some(why)
}

/// A front jump of 0.3 m on the test robot (planned once for every test of the file).
pub fn front_jump() -> &'static cheetah_jump::trajectory::Trajectory {
    static T: OnceLock<cheetah_jump::trajectory::Trajectory> = OnceLock::new();
    T.get_or_init(|| {
        let mut task = Task::new(MotionKind::FrontJump);
        task.dx_m = Some(0.3);
        let planned = plan::plan(&robot(), &task, &planner_de_settings(1)).unwrap();
        assert!(planned.result.feasible());
        planned
            .problem
            .trajectory(&planned.result.best_x, planned.result.best_eval.energy_j)
            .unwrap()
    })
}

/// A library of that one entry, in memory (no files: the controller reads none).
pub fn one_entry_library() -> Repertoire {
    let traj = front_jump().clone();
    let mut library = Library::synthetic(0);
    library.index.robot = robot().name;
    library.index.entries.push(Entry {
        seed: Some(1),
        ..Entry::of_trajectory(
            "front-jump_dx0.300",
            "trajectories/front-jump_dx0.300.traj.json".into(),
            &traj,
        )
    });
    Repertoire {
        library,
        trajectories: vec![traj],
    }
}

pub fn library_rig(opts: PlayOptions) -> Rig {
    let rep = one_entry_library();
    let worker = LibraryWorker::spawn(rep.library.clone(), robot(), opts, false).unwrap();
    let ctrl =
        Controller::with_library(&robot(), ControllerConfig::default(), rep, worker).unwrap();
    let mut rig = Rig::with_controller(ctrl, None);
    rig.run_until(StateId::Stand, 5.0);
    rig
}

pub fn front(n: i64, dx_m: f64) -> JumpRequest {
    let mut r = JumpRequest::new(n, RequestMotion::FrontJump);
    r.target_dx_m = dx_m;
    r
}

/// The controller's state names (`StateId::name`): a `jump_status` sent on a state change or the
/// 10 Hz beat begins with one and ": ".
pub const STATE_NAMES: [&str; 7] = [
    "passive", "stand_up", "stand", "crouch", "jump", "landing", "fault",
];

/// The state a state status is about (None: the status is a reply to a request).
pub fn status_state(m: &cheetah_lcm::JumpStatusLcmt) -> Option<&'static str> {
    STATE_NAMES
        .iter()
        .find(|s| m.reason.starts_with(&format!("{s}: ")))
        .copied()
}

/// A `jump_status` that answers a request (state statuses begin with the state's name).
pub fn is_reply(m: &cheetah_lcm::JumpStatusLcmt) -> bool {
    status_state(m).is_none()
}

/// A C program built from `lcm-gen -c` of `lcm_files` and `main_c` (in `dir`), linked with liblcm.
pub fn build_lcm_gen_client(dir: &std::path::Path, lcm_files: &[PathBuf], main_c: &str) -> PathBuf {
    use std::process::Command;
    let gen = dir.join("gen");
    std::fs::create_dir_all(&gen).unwrap();
    let st = Command::new("lcm-gen")
        .args(["-c", "--c-cpath"])
        .arg(&gen)
        .arg("--c-hpath")
        .arg(&gen)
        .args(lcm_files)
        .status()
        .expect("lcm-gen (Debian package liblcm-bin)");
    assert!(st.success(), "lcm-gen failed");
    let main_path = dir.join("client.c");
    std::fs::write(&main_path, main_c).unwrap();
    let exe = dir.join("client");
    let generated = lcm_files.iter().map(|f| {
        let stem = f.file_stem().unwrap().to_string_lossy().into_owned();
        gen.join(format!("{stem}.c"))
    });
    let out = Command::new("cc")
        .arg("-O1")
        .arg("-I")
        .arg(&gen)
        .arg("-o")
        .arg(&exe)
        .arg(&main_path)
        .args(generated)
        .arg("-llcm")
        .output()
        .expect("cc (Debian package gcc or clang)");
    assert!(
        out.status.success(),
        "cc failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    exe
}
