//! The stiff part of the simulator's spectrum at chosen states: the eigenvalues of the
//! linearised state derivative (`Simulator::linearisation`), the largest RK4 amplification
//! `|R(h lambda)|` at 1 ms and 0.5 ms, and the stiffness a long step of the adaptive mode
//! detects from its stages (and whether it keeps the step). For the derivation
//! in docs/simulator.md; `cargo run --release -p cheetah-sim --example stiffness [mc_flip.dat]`.
//!
//! Environment switches (all optional):
//! - `SPLIT=1`: linearise the dynamics without the joint losses (what a long step's RK4 sees);
//! - `NO_LOSSES=1`: a robot with no joint damping and dry friction;
//! - `DT=S`: instead, the joint speeds over the last 0.5 s of a 2 s stand at the fixed step S
//!   (the chatter of plain RK4 at 1 ms);
//! - `TRACE=1`: instead, the detected stiffness along 12 s of the stand.
use cheetah_jump::robot::RobotDescription;
use cheetah_sim::playback::{Plan, StockBackflip, STOCK_CONTROL_DT_S};
use cheetah_sim::world::{BoxObstacle, Posture};
use cheetah_sim::{LegCommand, Simulator, World};
use nalgebra::Complex;

fn rk4_gain(z: Complex<f64>) -> f64 {
    let one = Complex::new(1.0, 0.0);
    (one + z + z * z / 2.0 + z * z * z / 6.0 + z * z * z * z / 24.0).norm()
}

fn report(name: &str, sim: &mut Simulator) {
    let mut probe = sim.clone();
    let kept = probe.try_long_step();
    let rho = probe.last_detected_stiffness_per_s;
    let jac = sim.linearisation(std::env::var_os("SPLIT").is_none());
    let ev = jac.complex_eigenvalues();
    let mut worst = ev[0];
    for e in ev.iter() {
        if e.norm() > worst.norm() {
            worst = *e;
        }
    }
    let g = |h: f64| ev.iter().map(|e| rk4_gain(e * h)).fold(0.0, f64::max);
    let in_contact = sim.contacts.iter().filter(|c| c.in_contact).count();
    println!(
        "{name:<28} contacts {in_contact:2}  largest |lambda| {:8.1} /s ({:9.1}{:+9.1}i)  max|R| 1 ms {:.4}  0.5 ms {:.4}  detected {rho:7.1} /s {}",
        worst.norm(),
        worst.re,
        worst.im,
        g(1e-3),
        g(5e-4),
        if kept { "kept" } else { "rejected" }
    );
}

fn stand(r: &RobotDescription, kp: f64, kd: f64) -> LegCommand {
    let mut q = [0.0; 12];
    for (i, v) in q.iter_mut().enumerate() {
        *v = r.stand_q_rad[i % 3];
    }
    LegCommand::joint_pd(q, kp, kd)
}

fn main() {
    let mut r = RobotDescription::resolve("mini-cheetah").unwrap();
    if std::env::var_os("NO_LOSSES").is_some() {
        r.motor.joint_dry_friction_n_m = 0.0;
        r.motor.joint_damping_n_m_s = 0.0;
    }
    if std::env::var_os("TRACE").is_some() {
        stand_trace(&r);
        return;
    }
    if let Ok(dt) = std::env::var("DT") {
        chatter(&r, dt.parse().unwrap());
        return;
    }
    let w = World::flat();
    let mut sim = Simulator::new(&r, &w).unwrap();
    sim.set_command(&stand(&r, 80.0, 2.0)).unwrap();
    report("stand t=0", &mut sim);
    sim.advance(0.5, |_| {});
    report("stand bench t=0.5 s", &mut sim);

    let mut wl = World::flat();
    wl.initial.posture = Posture::Lying;
    let mut sim = Simulator::new(&r, &wl).unwrap();
    sim.advance(0.5, |_| {});
    report("lying, motors off", &mut sim);

    // A box whose -x face the front-left foot presses into by 0.3 mm, standing.
    let mut sim = Simulator::new(&r, &w).unwrap();
    sim.set_command(&stand(&r, 80.0, 2.0)).unwrap();
    sim.advance(0.3, |_| {});
    let foot = sim.model.points[1];
    let p = sim.ws.point_pos_world(foot.body, &foot.offset_m);
    let mut wb = w.clone();
    wb.boxes.push(BoxObstacle {
        name: "wall".into(),
        min_m: [p.x + foot.radius_m - 3e-4, p.y - 0.05, 0.0],
        max_m: [p.x + 0.3, p.y + 0.05, 0.2],
        friction: None,
    });
    let st = sim.state.clone();
    let mut sim = Simulator::new(&r, &wb).unwrap();
    sim.set_command(&stand(&r, 80.0, 2.0)).unwrap();
    sim.set_state(st);
    report("foot on a box side", &mut sim);

    if let Some(path) = std::env::args().nth(1) {
        let plan = Plan::load(std::path::Path::new(&path)).unwrap();
        let mut sim = Simulator::new(&r, &w).unwrap();
        let mut q_entry = [0.0; 12];
        for (i, q) in q_entry.iter_mut().enumerate() {
            *q = r.stand_q_rad[i % 3];
        }
        sim.set_command(&LegCommand::joint_pd(q_entry, 20.0, 2.0))
            .unwrap();
        sim.advance(0.5, |_| {});
        let flip = StockBackflip::new(plan, q_entry);
        let start = flip.playback_start_tick();
        let end = start + (1.5 / STOCK_CONTROL_DT_S) as usize;
        for tick in 0..end {
            sim.set_command(&flip.command(tick)).unwrap();
            sim.advance(STOCK_CONTROL_DT_S, |_| {});
            if tick >= start && (tick - start) % 25 == 0 {
                report(&format!("flip tick +{}", tick - start), &mut sim);
            }
        }
    }
}

/// Joint-speed statistics of the stand bench over its last 0.5 s at physics step `dt`.
fn chatter(r: &RobotDescription, dt: f64) {
    let mut w = World::flat();
    w.physics_dt_s = dt;
    w.step = cheetah_sim::world::StepMode::Fixed;
    let mut sim = Simulator::new(r, &w).unwrap();
    sim.set_command(&stand(r, 80.0, 2.0)).unwrap();
    sim.advance(1.5, |_| {});
    let (mut max_qd, mut sum2, mut n) = (0.0f64, 0.0, 0);
    for _ in 0..500 {
        sim.advance(1e-3, |_| {});
        for v in sim.state.qd_rad_s.iter() {
            max_qd = max_qd.max(v.abs());
            sum2 += v * v;
            n += 1;
        }
    }
    println!(
        "dt {dt}: joint speed over the last 0.5 s: max {max_qd:.3e} rad/s, rms {:.3e} rad/s, height {:.6} m",
        (sum2 / n as f64).sqrt(),
        sim.state.pos_world_m.z
    );
}

/// The detected stiffness along the stand bench.
fn stand_trace(r: &RobotDescription) {
    let w = World::flat();
    let mut sim = Simulator::new(r, &w).unwrap();
    sim.set_command(&stand(r, 80.0, 2.0)).unwrap();
    for ms in 0..12000 {
        sim.advance(1e-3, |_| {});
        if ms % 250 == 0 || (ms > 7700 && ms < 7800) {
            println!(
                "t {:.3} detected {:.1} long {} rejected {} |qd| {:.2e} z {:.6}",
                sim.time_s,
                sim.last_detected_stiffness_per_s,
                sim.long_steps,
                sim.rejected_long_steps,
                sim.state.qd_rad_s.norm(),
                sim.state.pos_world_m.z
            );
        }
    }
}
