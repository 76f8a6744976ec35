//! The physics step allocates nothing: a counting global allocator watches `Simulator::step` and
//! a control period with contact, a box in the world and the leg law active.
#[path = "../../tests/alloc_counter/mod.rs"]
mod alloc_counter;
use cheetah_jump::robot::RobotDescription;
use cheetah_sim::world::BoxObstacle;
use cheetah_sim::{LegCommand, Simulator, World};

/// Waits until the process's allocation count has stood still for 50 ms (at most 2 s). The
/// counter counts every thread, and the test harness's main thread is still allocating for
/// this test after it has started it (4 allocations, 48 to 608 bytes, seen from a thread-aware
/// counter): without the wait they fell into the window in about half of the runs.
fn settle() {
    let mut last = alloc_counter::allocations();
    for _ in 0..40 {
        std::thread::sleep(std::time::Duration::from_millis(50));
        let now = alloc_counter::allocations();
        if now == last {
            return;
        }
        last = now;
    }
}

#[test]
fn physics_steps_do_not_allocate() {
    let r = RobotDescription::resolve("mini-cheetah").unwrap();
    let mut w = World::flat();
    w.boxes.push(BoxObstacle {
        name: "step".into(),
        min_m: [0.1, -0.5, 0.0],
        max_m: [0.5, 0.5, 0.02],
        friction: Some(0.8),
    });
    let mut sim = Simulator::new(&r, &w).unwrap();
    let mut cmd = LegCommand::joint_pd([0.0, -0.8, 1.6].repeat(4).try_into().unwrap(), 80.0, 2.0);
    cmd.kp_cartesian_n_m = [100.0; 12];
    cmd.kd_cartesian_n_s_m = [5.0; 12];
    cmd.p_des_m = [0.0, 0.0, -0.28].repeat(4).try_into().unwrap();
    sim.set_command(&cmd).unwrap();
    sim.advance(0.05, |_| {});
    settle();
    let before = alloc_counter::allocations();
    let mut events = 0;
    for _ in 0..500 {
        sim.step();
        sim.advance(1e-3, |_| events += 1);
    }
    let after = alloc_counter::allocations();
    assert!(sim.contacts.iter().any(|c| c.in_contact));
    assert_eq!(
        after - before,
        0,
        "{} allocations in 500 steps",
        after - before
    );
}
