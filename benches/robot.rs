//! Speed of the robot model's hot paths, the ones the planner calls millions of times: forward
//! kinematics with the foot Jacobian for four legs, inverse kinematics for four legs, and one
//! single-rigid-body RK4 step with four feet in contact; and the whole robot's centroidal sums the
//! stance feedback takes once per control tick. Results go to docs/benchmarks.md.
use cheetah_jump::robot::{KneeDirection, LegKinematics, RobotDescription, NUM_LEGS};
use cheetah_jump::srb::{Contact, SrbModel, SrbState};
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Matrix3, Vector3};
use std::hint::black_box;

fn robot_benches(c: &mut Criterion) {
    let robot = RobotDescription::builtin("mini-cheetah").expect("built-in robot");
    let kin = LegKinematics::new(&robot);
    let q = [
        Vector3::new(0.05, -0.8, 1.6),
        Vector3::new(-0.05, -0.75, 1.55),
        Vector3::new(0.1, -0.9, 1.7),
        Vector3::new(-0.1, -0.85, 1.65),
    ];

    c.bench_function("fk_jacobian_4_legs", |b| {
        b.iter(|| {
            let q = black_box(&q);
            let mut acc = (Vector3::zeros(), Matrix3::zeros());
            for (leg, q) in q.iter().enumerate().take(NUM_LEGS) {
                let (p, j) = kin.foot_pos_and_jacobian_hip(leg, q);
                acc.0 += p;
                acc.1 += j;
            }
            acc
        })
    });

    let feet: Vec<Vector3<f64>> = (0..NUM_LEGS).map(|l| kin.foot_pos_hip(l, &q[l])).collect();
    c.bench_function("ik_4_legs", |b| {
        b.iter(|| {
            let feet = black_box(&feet);
            let mut acc = Vector3::zeros();
            for (leg, p) in feet.iter().enumerate() {
                if let Ok(q) = kin.inverse_kinematics(leg, p, KneeDirection::Backward) {
                    acc += q;
                }
            }
            acc
        })
    });

    let model = SrbModel::from_description(&robot);
    let state = SrbState::at_rest(Vector3::new(0.0, 0.0, 0.28), Vector3::new(0.02, -0.1, 0.3));
    let weight = model.mass_kg * 9.81 / 4.0;
    let contacts: Vec<Contact> = [(0.19, -0.11), (0.19, 0.11), (-0.19, -0.11), (-0.19, 0.11)]
        .iter()
        .map(|&(x, y)| Contact {
            foot_pos_world: Vector3::new(x, y, 0.0),
            force_world: Vector3::new(2.0, -1.0, 1.3 * weight),
        })
        .collect();
    c.bench_function("srb_rk4_step_4_contacts", |b| {
        b.iter(|| {
            let mut s = black_box(state);
            model.step_rk4(&mut s, black_box(&contacts), black_box(1e-3));
            s
        })
    });

    let q12: [f64; 12] = std::array::from_fn(|i| q[i / 3][i % 3]);
    let qd12: [f64; 12] = std::array::from_fn(|i| 0.1 * i as f64 - 0.5);
    c.bench_function("centroidal_body_4_legs", |b| {
        b.iter(|| {
            cheetah_jump::robot::com::centroidal_body(&robot, black_box(&q12), black_box(&qd12))
        })
    });
}

criterion_group!(benches, robot_benches);
criterion_main!(benches);
