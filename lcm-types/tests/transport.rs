//! The liblcm transport on the in-process `memq://` provider (no network needed): typed and raw
//! subscriptions, the 1.3.1 guards, panics in handlers, decode errors, channel limits.

use std::cell::RefCell;
use std::rc::Rc;
use std::time::Duration;

use cheetah_lcm::wire::{Sample, SampleRng};
use cheetah_lcm::*;

const T: Duration = Duration::from_millis(200);

fn memq() -> Rc<Lcm> {
    Rc::new(Lcm::new(Some("memq://")).expect("memq provider"))
}

#[test]
fn typed_publish_and_subscribe() {
    let lcm = memq();
    let got = Rc::new(RefCell::new(Vec::new()));
    let g = Rc::clone(&got);
    let sub = lcm
        .subscribe(
            "leg_control_data",
            move |ch: &str, m: LegControlDataLcmt, _| g.borrow_mut().push((ch.to_string(), m)),
        )
        .unwrap();
    let msg = LegControlDataLcmt::sample(&mut SampleRng::new(3));
    lcm.publish("leg_control_data", &msg).unwrap();
    lcm.publish("other_channel", &msg).unwrap();
    assert!(lcm.handle_timeout(T).unwrap());
    assert!(!lcm.handle_timeout(Duration::from_millis(20)).unwrap());
    assert_eq!(*got.borrow(), vec![("leg_control_data".to_string(), msg)]);
    assert_eq!(sub.received(), 1);
    assert_eq!(sub.decode_errors(), 0);
    assert!(lcm.fileno().unwrap() >= 0);
}

#[test]
fn regex_subscriptions_and_raw_bytes() {
    let lcm = memq();
    let got = Rc::new(RefCell::new(Vec::new()));
    let g = Rc::clone(&got);
    lcm.subscribe_raw("jump_.*", move |ch, data, info| {
        assert!(info.recv_utime > 0);
        g.borrow_mut().push((ch.to_string(), data.to_vec()))
    })
    .unwrap();
    lcm.publish_raw("jump_status", b"xyz").unwrap();
    lcm.publish_raw("xjump_status", b"no").unwrap();
    lcm.publish_raw("jump_request", b"").unwrap();
    while lcm.handle_timeout(Duration::from_millis(50)).unwrap() {}
    assert_eq!(
        *got.borrow(),
        vec![
            ("jump_status".to_string(), b"xyz".to_vec()),
            ("jump_request".to_string(), Vec::new())
        ]
    );
}

#[test]
fn decode_errors_are_counted_not_delivered() {
    let lcm = memq();
    let calls = Rc::new(RefCell::new(0));
    let c = Rc::clone(&calls);
    let sub = lcm
        .subscribe(
            "state_estimator",
            move |_: &str, _m: StateEstimatorLcmt, _| *c.borrow_mut() += 1,
        )
        .unwrap();
    // Another type on the channel, and garbage.
    lcm.publish("state_estimator", &LegControlDataLcmt::default())
        .unwrap();
    lcm.publish_raw("state_estimator", &[1, 2, 3]).unwrap();
    lcm.publish("state_estimator", &StateEstimatorLcmt::default())
        .unwrap();
    while lcm.handle_timeout(Duration::from_millis(50)).unwrap() {}
    assert_eq!(*calls.borrow(), 1);
    assert_eq!(sub.received(), 3);
    assert_eq!(sub.decode_errors(), 2);
    assert!(matches!(
        sub.last_decode_error(),
        Some(DecodeError::ShortBuffer { .. })
    ));
}

#[test]
fn unsubscribe_subscribe_and_handle_are_refused_inside_a_handler() {
    let lcm = memq();
    let results = Rc::new(RefCell::new(Vec::new()));
    let victim = Rc::new(lcm.subscribe_raw("a", |_, _, _| {}).unwrap());
    let (l, r, v) = (Rc::clone(&lcm), Rc::clone(&results), Rc::clone(&victim));
    lcm.subscribe_raw("b", move |_, _, _| {
        r.borrow_mut()
            .push(format!("{}", l.unsubscribe(&v).unwrap_err()));
        r.borrow_mut().push(format!(
            "{}",
            l.subscribe_raw("c", |_, _, _| {}).unwrap_err()
        ));
        r.borrow_mut()
            .push(format!("{}", l.handle_timeout(T).unwrap_err()));
        // Publishing from a handler is allowed.
        l.publish_raw("a", b"1").unwrap();
    })
    .unwrap();
    lcm.publish_raw("b", b"").unwrap();
    assert!(lcm.handle_timeout(T).unwrap());
    let r = results.borrow();
    assert_eq!(r.len(), 3);
    assert!(
        r[0].contains("cannot unsubscribe inside an LCM message handler"),
        "{}",
        r[0]
    );
    assert!(r[1].contains("cannot subscribe inside"), "{}", r[1]);
    assert!(r[2].contains("cannot handle inside"), "{}", r[2]);
    // Outside the handler the same unsubscribe works, once.
    assert!(lcm.handle_timeout(T).unwrap());
    lcm.unsubscribe(&victim).unwrap();
    assert!(matches!(
        lcm.unsubscribe(&victim),
        Err(LcmError::UnknownSubscription { .. })
    ));
    lcm.publish_raw("a", b"2").unwrap();
    assert!(!lcm.handle_timeout(Duration::from_millis(30)).unwrap());
}

#[test]
fn a_panicking_handler_becomes_an_error_and_the_instance_keeps_working() {
    let lcm = memq();
    let ok_count = Rc::new(RefCell::new(0));
    let oc = Rc::clone(&ok_count);
    lcm.subscribe_raw("boom", |_, data, _| {
        if data == b"panic" {
            panic!("handler exploded on purpose");
        }
    })
    .unwrap();
    lcm.subscribe_raw("fine", move |_, _, _| *oc.borrow_mut() += 1)
        .unwrap();
    lcm.publish_raw("boom", b"panic").unwrap();
    match lcm.handle_timeout(T) {
        Err(LcmError::HandlerPanicked { channel, message }) => {
            assert_eq!(channel, "boom");
            assert_eq!(message, "handler exploded on purpose");
        }
        other => panic!("{other:?}"),
    }
    lcm.publish_raw("fine", b"").unwrap();
    assert!(lcm.handle_timeout(T).unwrap());
    assert_eq!(*ok_count.borrow(), 1);
}

#[test]
fn channel_limits_and_encode_errors() {
    let lcm = memq();
    let long = "c".repeat(64);
    assert!(matches!(
        lcm.publish_raw(&long, b""),
        Err(LcmError::InvalidChannel { .. })
    ));
    lcm.publish_raw(&"c".repeat(63), b"").unwrap();
    assert!(matches!(
        lcm.publish_raw("", b""),
        Err(LcmError::InvalidChannel { .. })
    ));
    assert!(matches!(
        lcm.publish_raw("a\0b", b""),
        Err(LcmError::InvalidChannel { .. })
    ));
    let bad = JumpRequestLcmt {
        num_obstacles: 1,
        ..Default::default()
    };
    let e = lcm.publish("jump_request", &bad).unwrap_err();
    assert!(e.to_string().contains("jump_request"), "{e}");
    assert!(matches!(e, LcmError::Encode { .. }));
}

#[test]
fn queue_capacity_is_set_on_live_subscriptions_only() {
    // memq ignores the capacity (udpm honours it: see tests/udpm.rs); here the API contract.
    let lcm = memq();
    let sub = lcm.subscribe_raw("q", |_, _, _| {}).unwrap();
    lcm.set_queue_capacity(&sub, 2).unwrap();
    lcm.unsubscribe(&sub).unwrap();
    assert!(matches!(
        lcm.set_queue_capacity(&sub, 2),
        Err(LcmError::UnknownSubscription { .. })
    ));
    let other = memq();
    let sub2 = other.subscribe_raw("q", |_, _, _| {}).unwrap();
    assert!(matches!(
        lcm.unsubscribe(&sub2),
        Err(LcmError::UnknownSubscription { .. })
    ));
}

#[test]
fn create_failure_names_the_route_and_no_fd_is_guarded() {
    let e = Lcm::new(Some("nonexistent-provider://x")).unwrap_err();
    let s = e.to_string();
    assert!(
        s.contains("nonexistent-provider://x") && s.contains("ip route add 224.0.0.0/4 dev lo"),
        "{s}"
    );
    assert!(matches!(
        Lcm::new(Some("a\0b")),
        Err(LcmError::InvalidUrl { .. })
    ));
    assert_eq!(
        cheetah_lcm::transport::effective_url(Some("memq://")),
        "memq://"
    );
}

#[test]
fn tcpq_without_server_has_no_descriptor_and_handle_is_refused() {
    // Port 1 on loopback: the connection is refused at once and nothing leaves the host.
    let Ok(lcm) = Lcm::new(Some("tcpq://127.0.0.1:1")) else {
        return; // Some liblcm builds fail the create instead; that is also safe.
    };
    assert!(matches!(
        lcm.fileno(),
        Err(LcmError::NoFileDescriptor { .. })
    ));
    assert!(matches!(
        lcm.handle_timeout(Duration::from_millis(10)),
        Err(LcmError::NoFileDescriptor { .. })
    ));
    assert!(matches!(
        lcm.handle(),
        Err(LcmError::NoFileDescriptor { .. })
    ));
}
