//! Random requests (any field, any value, any order, bursts) through the node's per-period slot
//! into the controller's request handler, on the synthetic robot of `controller_common`: every
//! request gets exactly one reply, is a repeat of the last number acted on (no reply, by design),
//! or is dropped and counted by the slot; a cancel of a period is the request its tick acts on;
//! nothing panics; offering, taking and ticking never allocate.
mod alloc_counter;
mod controller_common;
use cheetah_jump::controller::request::{stops_or_holds, RequestSlot, REQUEST_NUMBER_WINDOW};
use cheetah_jump::controller::{Detail, FaultCode, JumpRequest, RequestMotion, StateId};
use controller_common::Rig;
use proptest::prelude::*;

/// One random request: how its number relates to the last one acted on, its motion code, and
/// which target (if any) is made absurd.
#[derive(Clone, Debug)]
struct Spec {
    number: NumberKind,
    motion: i8,
    bad_field: u8,
    bad_value: f64,
    obstacles_valid: bool,
}

#[derive(Clone, Debug)]
enum NumberKind {
    Next(i64),
    Repeat,
    Any(i64),
}

fn spec() -> impl Strategy<Value = Spec> {
    let number = prop_oneof![
        4 => (1i64..4).prop_map(NumberKind::Next),
        1 => Just(NumberKind::Repeat),
        1 => prop_oneof![
            Just(i64::MAX),
            Just(i64::MIN),
            Just(0i64),
            Just(REQUEST_NUMBER_WINDOW + 1),
            any::<i64>()
        ]
        .prop_map(NumberKind::Any),
    ];
    let bad_value = prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(1e30),
        Just(-3.4e38),
        -2.0f64..2.0
    ];
    (
        number,
        prop_oneof![4 => 0i8..5, 1 => any::<i8>()],
        0u8..16,
        bad_value,
        prop::bool::weighted(0.9),
    )
        .prop_map(
            |(number, motion, bad_field, bad_value, obstacles_valid)| Spec {
                number,
                motion,
                bad_field,
                bad_value,
                obstacles_valid,
            },
        )
}

fn request(s: &Spec, last: i64) -> JumpRequest {
    let n = match s.number {
        NumberKind::Next(d) => last.saturating_add(d),
        NumberKind::Repeat => last,
        NumberKind::Any(n) => n,
    };
    let mut r = JumpRequest::new(n, RequestMotion::from_code(s.motion));
    r.obstacles_valid = s.obstacles_valid;
    let v = s.bad_value;
    match s.bad_field {
        0 => r.target_dx_m = v,
        1 => r.target_dy_m = v,
        2 => r.target_dz_m = v,
        3 => r.target_yaw_rad = v,
        4 => r.target_pitch_rad = v,
        5..=9 => r.obstacle_extent_m[(s.bad_field - 5) as usize] = v.abs(),
        _ => {}
    }
    r
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn every_request_is_answered_repeated_or_counted(
        bursts in prop::collection::vec(
            prop::collection::vec(spec(), 0..6),
            400..900,
        )
    ) {
        let mut rig = Rig::flip();
        rig.history.reserve(8192);
        // Past passive and stand-up, so that requests meet standing, crouching and jumping.
        rig.run_until(StateId::Stand, 5.0);
        let mut slot = RequestSlot::default();
        let mut requests: Vec<JumpRequest> = Vec::with_capacity(8);
        let (mut replies, mut repeats) = (0u64, 0u64);
        let mut states = [false; 7];
        for burst in &bursts {
            let last = rig.ctrl.last_request_number();
            requests.clear();
            for s in burst {
                requests.push(request(s, last.unwrap_or(0)));
            }
            let before = alloc_counter::thread_allocations();
            for r in &requests {
                slot.offer(*r, ());
            }
            let taken = slot.take().map(|(r, ())| r);
            let out = *rig.tick_with(taken);
            prop_assert_eq!(alloc_counter::thread_allocations(), before, "allocation in a tick");
            states[out.status.state as usize] = true;
            // Nothing waits for a later tick.
            prop_assert_eq!(slot.pending(), 0);
            // The period's last cancel (or stand or passive), if it had one, is what its tick acted
            // on, else its last
            // request (compared by number and motion: a NaN target is not equal to itself).
            let id = |r: Option<&JumpRequest>| r.map(|r| (r.request_number, r.motion));
            let cancel = requests.iter().rev().find(|r| stops_or_holds(r.motion));
            prop_assert_eq!(id(taken.as_ref()), id(cancel.or(requests.last())));
            match (taken, out.reply) {
                (Some(r), Some(reply)) => {
                    replies += 1;
                    prop_assert_eq!(reply.request_number, r.request_number);
                    // A refused number is not recorded: no request can lock the next ones out.
                    if matches!(reply.detail, Detail::RequestNumberRefused { .. }) {
                        prop_assert_eq!(reply.code, FaultCode::BadRequest);
                        prop_assert_eq!(rig.ctrl.last_request_number(), last);
                    } else {
                        prop_assert_eq!(rig.ctrl.last_request_number(), Some(r.request_number));
                    }
                    if r.motion == RequestMotion::Cancel {
                        prop_assert!(reply.code != FaultCode::Busy);
                    }
                }
                (Some(r), None) => {
                    repeats += 1;
                    prop_assert_eq!(Some(r.request_number), last, "only a repeat goes unanswered");
                }
                (None, reply) => prop_assert!(reply.is_none()),
            }
            prop_assert!(out.command.first_non_finite().is_none());
        }
        prop_assert_eq!(slot.offered, replies + repeats + slot.superseded);
        prop_assert!(states[StateId::Stand as usize]);
    }
}

#[test]
fn the_next_number_is_accepted_after_i64_max_was_refused() {
    let mut rig = Rig::flip();
    rig.run_until(StateId::Stand, 5.0);
    let r = rig
        .request(i64::MAX, RequestMotion::BackFlip)
        .reply
        .unwrap();
    assert_eq!(r.code, FaultCode::BadRequest);
    assert_eq!(
        r.detail,
        Detail::RequestNumberRefused {
            number: i64::MAX,
            last: 0
        }
    );
    assert!(format!("{}", r.detail).contains("send 1 to 1048576"));
    assert_eq!(rig.state(), StateId::Stand);
    let r = rig.request(1, RequestMotion::BackFlip).reply.unwrap();
    assert!(r.accepted, "{}", r.detail);
    assert_eq!(rig.state(), StateId::Crouch);
}

#[test]
fn absurd_targets_are_refused_with_the_field_and_its_range() {
    let mut rig = Rig::flip();
    rig.run_until(StateId::Stand, 5.0);
    let mut n = 0;
    let mut send = |rig: &mut Rig, f: &dyn Fn(&mut JumpRequest)| {
        n += 1;
        let mut r = JumpRequest::new(n, RequestMotion::BackFlip);
        r.target_pitch_rad = -std::f64::consts::TAU;
        f(&mut r);
        rig.tick_with(Some(r)).reply.unwrap()
    };
    for (field, f) in [
        (
            "target_dx_m",
            &(|r: &mut JumpRequest| r.target_dx_m = 1e30) as &dyn Fn(&mut _),
        ),
        ("target_dz_m", &|r: &mut JumpRequest| r.target_dz_m = -1e30),
        ("target_pitch_rad", &|r: &mut JumpRequest| {
            r.target_pitch_rad = 3e38
        }),
        ("obstacle_height_m", &|r: &mut JumpRequest| {
            r.obstacle_extent_m[4] = 1e30
        }),
    ] {
        let reply = send(&mut rig, f);
        assert_eq!(reply.code, FaultCode::BadRequest, "{field}");
        assert!(
            matches!(reply.detail, Detail::TargetOutOfRange { field: got, .. } if got == field),
            "{field}: {:?}",
            reply.detail
        );
        assert_eq!(rig.state(), StateId::Stand);
    }
    // A plain back flip still goes.
    assert!(send(&mut rig, &|_| {}).accepted);
}
