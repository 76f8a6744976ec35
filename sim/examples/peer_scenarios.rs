//! The simulator's side of the comparison with MuJoCo that `scripts/bench` runs
//! (`bench/mujoco_peer.py` is MuJoCo's; docs/benchmarks.md, "Side by side").
//!
//! `--export FILE` writes the Mini Cheetah model as cheetah-sim builds it (each body's mass,
//! centre of mass and inertia with the rotors it carries, joint frames and axes, the rotors'
//! reflected inertia as armature, joint damping and dry friction, torque clamps, contact points,
//! ground friction, gravity) and every scenario's initial state and command sequence, so that
//! MuJoCo is given the same model and plays the same commands, decided here once.
//!
//! `--scenario NAME` runs one scenario here and prints the trunk height and pitch after every
//! control tick, with the wall time of the tick loop (the fastest and every one of `--repeat`
//! runs). The metrics (landing height, apex, net rotation) are computed from those samples by
//! the harness, the same function for both simulators.
//!
//! Scenarios (control period 2 ms, the stock controller's):
//! - `stand`: standing under joint PD (Kp 80 N m/rad, Kd 2 N m s/rad) for 2 s;
//! - `drop`: released 0.3 m above the standing height, legs under the same PD, 1.5 s;
//! - `flip`: upstream's `mc_flip.dat` with the stock timeline (`playback::StockBackflip`) after
//!   0.5 s of settling, to 1.5 s after the playback starts (as `sim/tests/flip.rs`).
//!
//!     cargo run --release -p cheetah-sim --example peer_scenarios -- --help
use anyhow::{bail, Context, Result};
use cheetah_jump::robot::RobotDescription;
use cheetah_sim::model::PointKind;
use cheetah_sim::playback::{Plan, StockBackflip, STOCK_CONTROL_DT_S};
use cheetah_sim::world::StepMode;
use cheetah_sim::{LegCommand, Simulator, World};
use clap::Parser;
use nalgebra::{Matrix3, Matrix6, Vector3};
use serde_json::{json, Value};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// cheetah-sim's side of the MuJoCo comparison: export the model and scenarios, or run one.
#[derive(Parser, Debug)]
#[command(
    after_help = "Scenarios: stand (2 s under joint PD), drop (from 0.3 m, 1.5 s), \
                        flip (upstream's mc_flip.dat open loop)."
)]
struct Args {
    /// Write the model and every scenario's initial state and commands to this JSON file.
    #[arg(long, value_name = "FILE")]
    export: Option<PathBuf>,
    /// Run this scenario: stand, drop or flip.
    #[arg(long, value_name = "NAME")]
    scenario: Option<String>,
    /// Take every step as RK4 at --dt (the world's `step: fixed`); default the adaptive step.
    #[arg(long)]
    fixed_step: bool,
    /// Physics step, s (default 0.0005, the world's; the adaptive step takes pairs as one).
    #[arg(long, value_name = "S", default_value_t = 5.0e-4)]
    dt: f64,
    /// Timed runs of the tick loop (the samples are of the first; the runs are identical).
    #[arg(long, value_name = "N", default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=1000))]
    repeat: u64,
    /// Upstream's plan files (mc_flip.dat); default data/cheetah-software of this repository.
    #[arg(long, value_name = "DIR")]
    data: Option<PathBuf>,
    /// Robot: a built-in name or a description file.
    #[arg(long, default_value = "mini-cheetah")]
    robot: String,
}

/// Control period of every scenario, s.
const CONTROL_DT_S: f64 = STOCK_CONTROL_DT_S;
/// Height of the drop above the standing height, m.
const DROP_HEIGHT_M: f64 = 0.3;
const STAND_KP: f64 = 80.0;
const STAND_KD: f64 = 2.0;

/// A scenario: world (initial state), commands as (ticks, command) runs, and the first tick whose
/// samples the metrics read.
struct Scenario {
    name: &'static str,
    world: World,
    commands: Vec<(usize, LegCommand)>,
    metrics_from_tick: usize,
}

fn stand_q(robot: &RobotDescription) -> [f64; 12] {
    std::array::from_fn(|i| robot.stand_q_rad[i % 3])
}

fn scenario(name: &str, robot: &RobotDescription, data: &Path) -> Result<Scenario> {
    let stand = LegCommand::joint_pd(stand_q(robot), STAND_KP, STAND_KD);
    Ok(match name {
        "stand" => Scenario {
            name: "stand",
            world: World::flat(),
            commands: vec![((2.0 / CONTROL_DT_S).round() as usize, stand)],
            metrics_from_tick: 0,
        },
        "drop" => {
            let standing = Simulator::new(robot, &World::flat())?;
            let mut world = World::flat();
            world.initial.height_m = Some(standing.state.pos_world_m.z + DROP_HEIGHT_M);
            Scenario {
                name: "drop",
                world,
                commands: vec![((1.5 / CONTROL_DT_S).round() as usize, stand)],
                metrics_from_tick: 0,
            }
        }
        "flip" => {
            let file = data.join("mc_flip.dat");
            let plan = Plan::load(&file)?;
            let q_entry = stand_q(robot);
            let settle = (0.5 / CONTROL_DT_S).round() as usize;
            let mut commands = vec![(settle, LegCommand::joint_pd(q_entry, 20.0, 2.0))];
            let flip = StockBackflip::new(plan, q_entry);
            let start = flip.playback_start_tick();
            let end = start + (1.5 / CONTROL_DT_S).round() as usize;
            for tick in 0..end {
                let c = flip.command(tick);
                match commands.last_mut() {
                    Some((n, last)) if *last == c => *n += 1,
                    _ => commands.push((1, c)),
                }
            }
            Scenario {
                name: "flip",
                world: World::flat(),
                commands,
                metrics_from_tick: settle + start,
            }
        }
        other => bail!("--scenario: unknown scenario `{other}` (expected stand, drop or flip)"),
    })
}

/// Mass, centre of mass and inertia about it of a spatial inertia (Featherstone's form, the
/// inverse of `spatial::spatial_inertia`).
fn rigid_body(i6: &Matrix6<f64>) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let m = i6[(3, 3)];
    let mc = i6.fixed_view::<3, 3>(0, 3).into_owned();
    // m * skew(c): c = (mc[2,1], mc[0,2], mc[1,0]) / m.
    let c = Vector3::new(mc[(2, 1)], mc[(0, 2)], mc[(1, 0)]) / m;
    let cs = cheetah_sim::spatial::skew(&c);
    let i_com = i6.fixed_view::<3, 3>(0, 0).into_owned() - m * cs * cs.transpose();
    (m, c, i_com)
}

fn v3(v: &Vector3<f64>) -> Value {
    json!([v.x, v.y, v.z])
}

fn m3(m: &Matrix3<f64>) -> Value {
    json!([
        [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
        [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
        [m[(2, 0)], m[(2, 1)], m[(2, 2)]]
    ])
}

fn command_json(ticks: usize, c: &LegCommand) -> Value {
    json!({ "ticks": ticks, "q_des": c.q_des_rad, "qd_des": c.qd_des_rad_s, "tau_ff": c.tau_ff_n_m,
            "kp": c.kp_joint_n_m_rad, "kd": c.kd_joint_n_m_s_rad })
}

fn export(robot: &RobotDescription, data: &Path, path: &Path) -> Result<()> {
    let world = World::flat();
    let sim = Simulator::new(robot, &world)?;
    let model = &sim.model;
    let mut bodies = Vec::new();
    let (m, c, i) = rigid_body(&model.body_inertia_with_rotors[0]);
    bodies.push(
        json!({ "name": "trunk", "parent": null, "mass_kg": m, "com_m": v3(&c),
                        "inertia_com_kg_m2": m3(&i) }),
    );
    const LEGS: [&str; 4] = ["fr", "fl", "hr", "hl"];
    const JOINTS: [&str; 3] = ["abad", "hip", "knee"];
    for (k, l) in model.links.iter().enumerate() {
        let (m, c, i) = rigid_body(&model.body_inertia_with_rotors[k + 1]);
        let j = k % 3;
        // Featherstone's E is the coordinate rotation parent -> child; the child's orientation
        // in the parent is its transpose.
        let orientation = l.tree.e.transpose();
        let q = nalgebra::UnitQuaternion::from_matrix(&orientation);
        let axis = match l.axis {
            cheetah_sim::model::Axis::X => [1.0, 0.0, 0.0],
            cheetah_sim::model::Axis::Y => [0.0, 1.0, 0.0],
        };
        bodies.push(json!({
            "name": format!("{}_{}", JOINTS[j], LEGS[k / 3]),
            "parent": l.parent,
            "pos_parent_m": v3(&l.tree.r),
            "quat_parent_wxyz": [q.w, q.i, q.j, q.k],
            "joint_axis": axis,
            "mass_kg": m, "com_m": v3(&c), "inertia_com_kg_m2": m3(&i),
            "armature_kg_m2": l.rotor_d,
            "damping_n_m_s": robot.motor.joint_damping_n_m_s,
            "frictionloss_n_m": robot.motor.joint_dry_friction_n_m,
            "tau_max_n_m": robot.joints.tau_max_n_m[j],
        }));
    }
    // The bodies must add up to the model's robot (a wrong inversion of the spatial inertias
    // would show here first).
    let total: f64 = bodies
        .iter()
        .map(|b| b["mass_kg"].as_f64().unwrap_or(f64::NAN))
        .sum();
    if (total - model.total_mass_kg).abs() > 1e-9 {
        bail!(
            "exported bodies weigh {total} kg, the model {} kg",
            model.total_mass_kg
        );
    }
    let points: Vec<Value> = model
        .points
        .iter()
        .map(|p| {
            let kind = match p.kind {
                PointKind::Foot(_) => "foot",
                PointKind::Knee(_) => "knee",
                PointKind::Corner(_) => "corner",
            };
            json!({ "body": p.body, "offset_m": v3(&p.offset_m), "radius_m": p.radius_m, "kind": kind })
        })
        .collect();
    let mut scenarios = Vec::new();
    for name in ["stand", "drop", "flip"] {
        let s = scenario(name, robot, data)?;
        let sim = Simulator::new(robot, &s.world)?;
        let r = sim.state.rot_world_body;
        scenarios.push(json!({
            "name": s.name,
            "control_dt_s": CONTROL_DT_S,
            "metrics_from_tick": s.metrics_from_tick,
            "initial": { "pos_world_m": v3(&sim.state.pos_world_m),
                         "quat_world_body_wxyz": [r.w, r.i, r.j, r.k],
                         "q_rad": sim.state.q_rad.as_slice() },
            "commands": s.commands.iter().map(|(n, c)| command_json(*n, c)).collect::<Vec<_>>(),
        }));
    }
    let out = json!({
        "robot": robot.name,
        "gravity_m_s2": world.gravity_m_s2,
        "ground_friction": world.ground_friction,
        "contact": world.contact,
        "bodies": bodies,
        "points": points,
        "scenarios": scenarios,
        "drive": "joint PD plus feed-forward, clamped at tau_max; cheetah-sim's back-EMF voltage limit is not exported",
    });
    cheetah_jump::yaml::write_atomic(path, serde_json::to_string(&out)?.as_bytes())
        .with_context(|| format!("--export {}", path.display()))?;
    Ok(())
}

/// Trunk pitch about the world y axis, rad, from the rotation (wrapped to (-pi, pi]).
fn pitch(sim: &Simulator) -> f64 {
    let r = sim.state.rot_world_body.to_rotation_matrix();
    (-r[(2, 0)]).atan2(r[(0, 0)])
}

fn run(a: &Args, robot: &RobotDescription, data: &Path, name: &str) -> Result<()> {
    let s = scenario(name, robot, data)?;
    let mut world = s.world.clone();
    world.physics_dt_s = a.dt;
    world.step = if a.fixed_step {
        StepMode::Fixed
    } else {
        StepMode::Adaptive
    };
    let ticks: usize = s.commands.iter().map(|(n, _)| n).sum();
    let period_steps = CONTROL_DT_S / a.dt;
    if !(a.dt > 0.0 && (period_steps - period_steps.round()).abs() < 1e-9) {
        bail!(
            "--dt: {} s is not a whole fraction of the {CONTROL_DT_S} s control period",
            a.dt
        );
    }
    let mut z = vec![0.0; ticks];
    let mut p = vec![0.0; ticks];
    let mut walls = Vec::with_capacity(a.repeat as usize);
    let mut summary = json!({});
    for run in 0..a.repeat {
        let mut sim = Simulator::new(robot, &world)?;
        let t = Instant::now();
        let mut k = 0;
        for (n, cmd) in &s.commands {
            for _ in 0..*n {
                sim.set_command(cmd)
                    .map_err(|_| anyhow::anyhow!("{name}: a command is not finite"))?;
                sim.advance(CONTROL_DT_S, |_| {});
                z[k] = sim.state.pos_world_m.z;
                p[k] = pitch(&sim);
                k += 1;
            }
        }
        walls.push(t.elapsed().as_secs_f64());
        if run == 0 {
            summary = json!({ "long_steps": sim.long_steps, "fallback_pairs": sim.fallback_pairs,
                              "finite": sim.state.is_finite() });
        }
    }
    let out = json!({
        "simulator": "cheetah-sim",
        "scenario": name,
        "step": if a.fixed_step { "fixed" } else { "adaptive" },
        "physics_dt_s": a.dt,
        "control_dt_s": CONTROL_DT_S,
        "simulated_s": ticks as f64 * CONTROL_DT_S,
        "metrics_from_tick": s.metrics_from_tick,
        "wall_s": walls,
        "trunk_z_m": z,
        "pitch_rad": p,
        "run": summary,
    });
    writeln!(std::io::stdout().lock(), "{out}")?;
    Ok(())
}

fn main() -> Result<()> {
    let a = Args::parse();
    let robot =
        RobotDescription::resolve(&a.robot).with_context(|| format!("--robot {}", a.robot))?;
    let data = a.data.clone().unwrap_or_else(|| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/cheetah-software")
    });
    if a.export.is_none() && a.scenario.is_none() {
        bail!("nothing to do: give --export FILE and/or --scenario NAME (--help)");
    }
    if let Some(path) = &a.export {
        export(&robot, &data, path)?;
    }
    if let Some(name) = &a.scenario {
        run(&a, &robot, &data, name)?;
    }
    Ok(())
}
