//! Criterion benchmarks of the simulator: one articulated-body evaluation, one physics step
//! standing on four feet, one 1 kHz control period with the adaptive step (the default) and
//! with the fixed 0.5 ms step. See docs/benchmarks.md.
use cheetah_jump::robot::RobotDescription;
use cheetah_sim::dynamics::JointVec;
use cheetah_sim::world::StepMode;
use cheetah_sim::{LegCommand, Simulator, World};
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

fn standing_sim() -> Simulator {
    standing_sim_in(World::flat())
}

fn standing_sim_in(world: World) -> Simulator {
    let r = RobotDescription::resolve("mini-cheetah").unwrap();
    let mut sim = Simulator::new(&r, &world).unwrap();
    let mut q = [0.0; 12];
    for (i, v) in q.iter_mut().enumerate() {
        *v = r.stand_q_rad[i % 3];
    }
    sim.set_command(&LegCommand::joint_pd(q, 80.0, 2.0))
        .unwrap();
    sim.advance(0.5, |_| {});
    sim
}

fn benches(c: &mut Criterion) {
    let mut sim = standing_sim();
    let tau = JointVec::from_element(1.0);
    let g = sim.gravity();
    c.bench_function("kinematics_plus_aba_18dof", |b| {
        b.iter(|| {
            sim.ws.update_kinematics(&sim.model, black_box(&sim.state));
            black_box(sim.ws.aba(&sim.model, &tau, &g))
        })
    });
    let mut sim = standing_sim();
    c.bench_function("rk4_step_standing_4_contacts", |b| b.iter(|| sim.step()));
    let mut sim = standing_sim();
    c.bench_function("control_period_1khz", |b| {
        b.iter(|| sim.advance(1e-3, |_| {}))
    });
    let mut fixed = World::flat();
    fixed.step = StepMode::Fixed;
    let mut sim = standing_sim_in(fixed);
    c.bench_function("control_period_1khz_fixed", |b| {
        b.iter(|| sim.advance(1e-3, |_| {}))
    });
}

criterion_group!(sim_benches, benches);
criterion_main!(sim_benches);
