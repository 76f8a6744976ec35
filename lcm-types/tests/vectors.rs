//! The byte vectors of cheetah-interface.md, and the typed errors of decode and encode.

mod common;

use cheetah_lcm::wire::StringError;
use cheetah_lcm::*;
use common::test_types::*;
use sha2::{Digest, Sha256};

fn sha256_hex(b: &[u8]) -> String {
    Sha256::digest(b)
        .iter()
        .map(|x| format!("{x:02x}"))
        .collect()
}

/// Fingerprint then `fields` float arrays of 12, field k element i holding k*100+i.
fn pattern_bytes(fp: u64, fields: usize) -> Vec<u8> {
    let mut v = fp.to_be_bytes().to_vec();
    for k in 0..fields {
        for i in 0..12 {
            v.extend_from_slice(&((k * 100 + i) as f32).to_be_bytes());
        }
    }
    v
}

#[test]
fn leg_control_command_vector() {
    let bytes = pattern_bytes(LegControlCommandLcmt::FINGERPRINT, 10);
    assert_eq!(bytes.len(), 488);
    assert_eq!(
        sha256_hex(&bytes),
        "3bc251836aeb3109565931d52f66d0e6692a6911cfea786255205973a8ac54a5"
    );
    let m = LegControlCommandLcmt::decode(&bytes).unwrap();
    assert_eq!(m.tau_ff[3], 3.0);
    assert_eq!(m.f_ff[0], 100.0);
    assert_eq!(m.q_des[5], 205.0);
    assert_eq!(m.kp_joint[11], 811.0);
    assert_eq!(m.kd_joint[11], 911.0);
    assert_eq!(m.encode_to_vec().unwrap(), bytes);
}

#[test]
fn leg_control_data_vector() {
    let bytes = pattern_bytes(LegControlDataLcmt::FINGERPRINT, 5);
    assert_eq!(bytes.len(), 248);
    assert_eq!(
        sha256_hex(&bytes),
        "f32c0f914f6c387d91927c759df4bc061ca9824f869c08281793cdd5b9f144db"
    );
    let m = LegControlDataLcmt::decode(&bytes).unwrap();
    assert_eq!((m.q[0], m.qd[1], m.tau_est[11]), (0.0, 101.0, 411.0));
    assert_eq!(m.encode_to_vec().unwrap(), bytes);
}

#[test]
fn state_estimator_vector() {
    let mut m = StateEstimatorLcmt::default();
    let mut x = 0.0f32;
    for a in [
        &mut m.p[..],
        &mut m.v_world[..],
        &mut m.v_body[..],
        &mut m.rpy[..],
        &mut m.omega_body[..],
        &mut m.omega_world[..],
        &mut m.quat[..],
    ] {
        for v in a.iter_mut() {
            *v = x;
            x += 0.5;
        }
    }
    let b = m.encode_to_vec().unwrap();
    let hex: String = b.iter().map(|x| format!("{x:02x}")).collect();
    assert!(hex.starts_with("86530874c8755cb7000000003f0000003f8000003fc0000040000000"));
    assert!(hex.ends_with("4120000041280000"));
    assert_eq!(b.len(), 96);
}

#[test]
fn wrong_fingerprint_short_buffer_and_trailing_bytes() {
    let b = LegControlDataLcmt::default().encode_to_vec().unwrap();
    let err = LegControlCommandLcmt::decode(&b).unwrap_err();
    assert!(matches!(
        err,
        DecodeError::WrongFingerprint {
            expected: 0x277f792b531376cf,
            found: 0x4fa4eeb480fbd94f,
            ..
        }
    ));
    for n in 0..b.len() {
        match LegControlDataLcmt::decode(&b[..n]) {
            Err(DecodeError::ShortBuffer { .. }) => {}
            other => panic!("prefix {n}: {other:?}"),
        }
    }
    let mut longer = b.clone();
    longer.push(7);
    assert!(matches!(
        LegControlDataLcmt::decode(&longer),
        Err(DecodeError::TrailingBytes {
            used: 248,
            extra: 1,
            ..
        })
    ));
    let (m, used) = LegControlDataLcmt::decode_prefix(&longer).unwrap();
    assert_eq!((m, used), (LegControlDataLcmt::default(), 248));
}

fn status_with(reason: &str) -> Vec<u8> {
    let s = JumpStatusLcmt {
        reason: reason.to_string(),
        ..Default::default()
    };
    s.encode_to_vec().unwrap()
}

#[test]
fn bad_strings_are_typed_errors() {
    let good = status_with("abc");
    // The reason string is last: int32 length 4, "abc", NUL.
    let n = good.len();
    assert_eq!(&good[n - 8..], &[0, 0, 0, 4, b'a', b'b', b'c', 0]);
    let reason_err = |bytes: &[u8]| match JumpStatusLcmt::decode(bytes) {
        Err(DecodeError::BadString { reason, field, .. }) => {
            assert_eq!(field, "reason");
            reason
        }
        other => panic!("{other:?}"),
    };
    let mut no_nul = good.clone();
    no_nul[n - 1] = b'd';
    assert_eq!(reason_err(&no_nul), StringError::MissingNul);
    let mut bad_utf8 = good.clone();
    bad_utf8[n - 3] = 0xff;
    assert_eq!(reason_err(&bad_utf8), StringError::InvalidUtf8);
    let mut interior = good.clone();
    interior[n - 3] = 0;
    assert_eq!(reason_err(&interior), StringError::InteriorNul(1));
    let mut negative = good.clone();
    negative[n - 8..n - 4].copy_from_slice(&(-5i32).to_be_bytes());
    assert_eq!(reason_err(&negative), StringError::BadLength(-5));
    let mut zero = good[..n - 4].to_vec();
    zero[n - 8..n - 4].copy_from_slice(&0i32.to_be_bytes());
    assert_eq!(reason_err(&zero), StringError::BadLength(0));
    let mut huge = good.clone();
    huge[n - 8..n - 4].copy_from_slice(&i32::MAX.to_be_bytes());
    assert!(matches!(
        JumpStatusLcmt::decode(&huge),
        Err(DecodeError::ShortBuffer {
            field: "reason",
            ..
        })
    ));
}

#[test]
fn negative_array_length_is_a_typed_error() {
    let req = JumpRequestLcmt::default();
    let mut b = req.encode_to_vec().unwrap();
    // num_obstacles is the last member with no obstacles after it.
    let n = b.len();
    b[n - 4..].copy_from_slice(&(-1i32).to_be_bytes());
    assert!(matches!(
        JumpRequestLcmt::decode(&b),
        Err(DecodeError::NegativeLength {
            length_member: "num_obstacles",
            value: -1,
            ..
        })
    ));
}

#[test]
fn encode_checks_lengths_strings_and_buffer() {
    let mut req = JumpRequestLcmt {
        num_obstacles: 2,
        obstacle_x_m: vec![0.3, 0.5],
        obstacle_y_m: vec![0.0, 0.0],
        obstacle_length_m: vec![0.1, 0.1],
        obstacle_width_m: vec![1.0, 1.0],
        obstacle_height_m: vec![0.05],
        ..Default::default()
    };
    match req.encode_to_vec() {
        Err(EncodeError::LengthMismatch {
            field: "obstacle_height_m",
            length_member: "num_obstacles",
            declared: 2,
            actual: 1,
            ..
        }) => {}
        other => panic!("{other:?}"),
    }
    req.obstacle_height_m.push(0.05);
    let b = req.encode_to_vec().unwrap();
    assert_eq!(JumpRequestLcmt::decode(&b).unwrap(), req);
    req.num_obstacles = -2;
    assert!(matches!(
        req.encode_to_vec(),
        Err(EncodeError::LengthMismatch { declared: -2, .. })
    ));
    let mut small = vec![0u8; b.len() - 1];
    req.num_obstacles = 2;
    assert!(matches!(
        req.encode(&mut small),
        Err(EncodeError::BufferTooSmall { .. })
    ));
    let st = JumpStatusLcmt {
        trajectory_name: "a\0b".into(),
        ..Default::default()
    };
    assert!(matches!(
        st.encode_to_vec(),
        Err(EncodeError::StringContainsNul {
            field: "trajectory_name",
            ..
        })
    ));
}

#[test]
fn constants_and_names() {
    assert_eq!(JumpRequestLcmt::MOTION_FRONT_JUMP, 0i8);
    assert_eq!(JumpRequestLcmt::MOTION_BACK_FLIP, 1i8);
    assert_eq!(JumpStatusLcmt::STATE_FAULT, 6i8);
    assert_eq!(AllPrimitivesT::ANSWER, 42i32);
    assert_eq!(AllPrimitivesT::NEGATIVE, -7i32);
    assert_eq!(AllPrimitivesT::HALF, 0.5f64);
    assert_eq!(
        LegControlCommandLcmt::LCM_TYPE_NAME,
        "leg_control_command_lcmt"
    );
    let names: Vec<&str> = ALL_TYPES.iter().map(|t| t.lcm_name).collect();
    for n in [
        "leg_control_command_lcmt",
        "leg_control_data_lcmt",
        "state_estimator_lcmt",
        "gamepad_lcmt",
        "control_parameter_request_lcmt",
        "control_parameter_respones_lcmt",
        "simulator_lcmt",
        "jump_request_lcmt",
        "jump_status_lcmt",
    ] {
        assert!(names.contains(&n), "{n}");
    }
    assert_eq!(names.len(), 9);
}

#[test]
fn nested_structs_are_inline_without_fingerprint() {
    let t = TemperatureT {
        utime: 1,
        deg_celsius: 2.0,
    };
    let n = NestedT {
        n: 1,
        readings: vec![t.clone()],
        grid: [vec![1.0], vec![2.0]],
        ..Default::default()
    };
    let b = n.encode_to_vec().unwrap();
    let tb = t.encode_to_vec().unwrap();
    // utime (8) n (2) m (1) then the reading body.
    assert_eq!(&b[8 + 11..8 + 11 + 16], &tb[8..]);
    assert_eq!(NestedT::decode(&b).unwrap(), n);
}
