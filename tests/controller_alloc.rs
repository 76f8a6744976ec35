//! The control tick allocates nothing: a counting global allocator over a whole run (passive,
//! stand-up, stand, crouch, the stock back flip, landing, stand) and a fault; the body controllers;
//! a library's requests, chosen and planned on its worker.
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
        rig.tick_with(if k == 2000 {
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

/// A library's requests (`Controller::with_library`): the tick hands the query to the worker and
/// picks its answers up (an entry, "planning", a plan made for the request, moved in without a
/// copy; the plan it replaces goes back to the worker to be freed), without allocating. Requests:
/// the 0.3 m entry, then 0.33 m (between entries: planned), then 0.36 m (planned again, the first
/// plan recycled), each played from stand to stand.
#[test]
fn a_library_request_does_not_allocate() {
    use cheetah_jump::library::runtime::PlayOptions;
    let mut rig = library_rig(PlayOptions::default());
    rig.history.reserve(64);
    let mut counted = 0u64;
    let mut ticks = 0u64;
    let mut replies = Vec::with_capacity(16);
    let mut states = [false; 7];
    let wall = std::time::Instant::now();
    for (n, dx) in [(1, 0.3), (2, 0.33), (3, 0.36)] {
        let mut sent = false;
        let mut left_stand = false;
        loop {
            let request = (!sent).then(|| front(n, dx));
            sent = true;
            let mut out = rig.out;
            // Both ticks are counted (the rig's own code does not allocate either), so that
            // whichever tick picks the worker's answer up is measured.
            let before = alloc_counter::thread_allocations();
            rig.tick_with(request);
            counted += alloc_counter::thread_allocations() - before;
            if let Some(r) = rig.out.reply {
                replies.push((r.request_number, r.detail));
            }
            let mut inp = rig.input;
            inp.t_s += 1e-6;
            inp.request = None;
            let before = alloc_counter::thread_allocations();
            rig.ctrl.tick(&inp, &mut out);
            counted += alloc_counter::thread_allocations() - before;
            ticks += 1;
            if let Some(r) = out.reply {
                replies.push((r.request_number, r.detail));
            }
            states[out.status.state as usize] = true;
            left_stand |= out.status.state != StateId::Stand;
            if left_stand && out.status.state == StateId::Stand {
                break;
            }
            assert!(
                wall.elapsed() < std::time::Duration::from_secs(120),
                "request {n} not played: {replies:?}"
            );
        }
    }
    assert_eq!(counted, 0, "allocations in {ticks} ticks");
    let planned = replies
        .iter()
        .filter(|(_, d)| {
            matches!(
                d,
                cheetah_jump::controller::Detail::PlannedForRequest { .. }
            )
        })
        .count();
    assert_eq!(planned, 2, "two requests played from plans: {replies:?}");
    for s in [StateId::Crouch, StateId::Jump, StateId::Landing] {
        assert!(states[s as usize], "{s:?} never reached");
    }
}
