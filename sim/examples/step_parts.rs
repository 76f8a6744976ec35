//! Where a 1 kHz control period of the standing bench goes, for docs/benchmarks.md: the period
//! itself (adaptive step, 60 batches of 2000 periods: the fastest and the median batch), then
//! the parts of a long step in their AVX2 builds, each the fastest of 20 batches: the forward
//! kinematics with `sin_cos` (a new joint state) and with the joint transforms reused, one
//! articulated-body evaluation (`aba_fast_root`) and the loss solve
//! (`joint_impulse_response`). The fastest batch is the least disturbed by the other core.
//!
//!     cargo run --release -p cheetah-sim --example step_parts [period]
//!
//! `period` prints the period's figures only. x86_64 with AVX2 only.
use cheetah_jump::robot::RobotDescription;
use cheetah_sim::{LegCommand, Simulator, World};
use std::time::Instant;

#[cfg(target_arch = "x86_64")]
mod parts {
    use cheetah_sim::dynamics::JointVec;
    use cheetah_sim::Simulator;
    use std::hint::black_box;
    use std::time::Instant;

    /// Microseconds per call of `kinematics (with sin_cos), kinematics (reused transforms), ABA,
    /// loss solve`, each over `n` calls.
    #[target_feature(enable = "avx2")]
    pub unsafe fn time(sim: &mut Simulator, n: usize) -> [f64; 4] {
        let per_call = |t: Instant| t.elapsed().as_secs_f64() / n as f64 * 1e6;
        let mut s = sim.state.clone();
        let t = Instant::now();
        for i in 0..n {
            s.q_rad[i % 12] += 1e-9;
            sim.ws.update_kinematics(&sim.model, black_box(&s));
        }
        let kin = per_call(t);
        let t = Instant::now();
        for _ in 0..n {
            sim.ws.update_kinematics(&sim.model, black_box(&s));
        }
        let kin_reused = per_call(t);
        let tau = JointVec::from_element(1.0);
        let g = sim.gravity();
        let t = Instant::now();
        for _ in 0..n {
            black_box(sim.ws.aba_fast_root(&sim.model, black_box(&tau), &g));
        }
        let aba = per_call(t);
        let t = Instant::now();
        for _ in 0..n {
            black_box(
                sim.ws
                    .joint_impulse_response(&sim.model, black_box(&tau), &tau),
            );
        }
        [kin, kin_reused, aba, per_call(t)]
    }
}

fn main() {
    let r = RobotDescription::resolve("mini-cheetah").expect("built-in robot");
    let mut sim = Simulator::new(&r, &World::flat()).expect("simulator");
    let q: [f64; 12] = std::array::from_fn(|i| r.stand_q_rad[i % 3]);
    let cmd = LegCommand::joint_pd(q, 80.0, 2.0);
    sim.set_command(&cmd).expect("finite command");
    sim.advance(0.5, |_| {});
    let mut batches: Vec<f64> = (0..60)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..2000 {
                sim.set_command(&cmd).ok();
                sim.advance(1e-3, |_| {});
            }
            t.elapsed().as_secs_f64() / 2000.0 * 1e6
        })
        .collect();
    batches.sort_by(f64::total_cmp);
    println!(
        "period: fastest batch {:.3} us ({:.1}x real time), median {:.3} us ({:.1}x)",
        batches[0],
        1e3 / batches[0],
        batches[30],
        1e3 / batches[30]
    );
    if std::env::args().nth(1).as_deref() == Some("period") {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        let mut best = [f64::INFINITY; 4];
        for _ in 0..20 {
            // SAFETY: the CPU has AVX2, checked just above.
            let t = unsafe { parts::time(&mut sim, 20_000) };
            for (b, x) in best.iter_mut().zip(t) {
                *b = b.min(x);
            }
        }
        println!(
            "kinematics {:.3} us, with the transforms reused {:.3} us, ABA {:.3} us, loss solve {:.3} us",
            best[0], best[1], best[2], best[3]
        );
    }
}
