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
