//! The control tick allocates nothing: a counting global allocator over a whole run (passive,
//! stand-up, stand, crouch, the stock back flip, landing, stand) and a fault.
mod alloc_counter;
mod controller_common;
use cheetah_jump::controller::{RequestMotion, StateId};
use controller_common::*;

#[test]
fn the_tick_does_not_allocate() {
    let mut rig = Rig::flip();
    rig.history.reserve(64);
    let mut inp = rig.input;
    let mut out = rig.out;
    // Warm up, then count only the controller's ticks (the rig itself may allocate).
    rig.ctrl.tick(&inp, &mut out);
    let mut counted = 0u64;
    let mut ticks = 0u64;
    let mut states = [false; 7];
    for k in 0..6000 {
        rig.tick_with(if k == 1500 {
            Some(cheetah_jump::controller::JumpRequest::new(
                1,
                RequestMotion::BackFlip,
            ))
        } else {
            None
        });
        inp = rig.input;
        inp.t_s += 1e-6;
        inp.request = None;
        if k == 5000 {
            inp.leg.q_rad[3] = f64::NAN;
        }
        let before = alloc_counter::thread_allocations();
        rig.ctrl.tick(&inp, &mut out);
        counted += alloc_counter::thread_allocations() - before;
        ticks += 1;
        states[out.status.state as usize] = true;
    }
    assert_eq!(counted, 0, "allocations in {ticks} ticks");
    for (i, seen) in states.iter().enumerate() {
        assert!(
            seen,
            "state {i} never reached, so its tick was not measured"
        );
    }
    let _ = StateId::Fault;
}

/// The planner's trajectories go through the body controllers (the stance feedback's QP while
/// feet push, the landing's balance QP once feet are down): no allocation there either. A front
/// jump planned in the test (seed 1) on the synthetic robot, from stand to stand.
#[test]
fn the_body_controllers_do_not_allocate() {
    use cheetah_jump::planner::constraints::planner_de_settings;
    use cheetah_jump::planner::plan;
    use cheetah_jump::planner::task::{MotionKind, Task};
    let robot = robot();
    let mut task = Task::new(MotionKind::FrontJump);
    task.dx_m = Some(0.3);
    let planned = plan::plan(&robot, &task, &planner_de_settings(1)).unwrap();
    assert!(planned.result.feasible());
    let traj = planned
        .problem
        .trajectory(&planned.result.best_x, planned.result.best_eval.energy_j)
        .unwrap();
    let mut rig = Rig::new(
        cheetah_jump::controller::ControllerConfig::default(),
        Some(traj),
    );
    rig.history.reserve(64);
    rig.run_until(StateId::Stand, 5.0);
    let mut counted = 0u64;
    let mut states = [false; 7];
    for k in 0..4000 {
        let request =
            (k == 10).then(|| cheetah_jump::controller::JumpRequest::new(1, RequestMotion::Loaded));
        // The rig prepares the next input (it may allocate); then one more tick of the
        // controller alone, counted.
        let mut out = rig.out;
        rig.tick_with(request);
        let mut inp = rig.input;
        inp.t_s += 1e-6;
        inp.request = None;
        let before = alloc_counter::thread_allocations();
        rig.ctrl.tick(&inp, &mut out);
        counted += alloc_counter::thread_allocations() - before;
        states[out.status.state as usize] = true;
    }
    assert_eq!(counted, 0, "allocations in the body controllers' ticks");
    for s in [
        StateId::Crouch,
        StateId::Jump,
        StateId::Landing,
        StateId::Stand,
    ] {
        assert!(states[s as usize], "{s:?} never reached");
    }
}
