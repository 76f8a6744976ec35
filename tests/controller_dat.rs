//! Import of upstream's `.dat` offline plans: `mc_flip.dat` against the facts in
//! `cheetah-interface.md` (760 frames, frame 0 crouch hip -1.2566 knee 2.3562, end x -0.33 m and
//! pitch -5.34 rad), the per-leg mapping 1.2 tau / 2, planned contacts, and typed errors for broken
//! files.
mod controller_common;
use cheetah_jump::controller::{
    DatPlayback, JointTargets, Playable, PlaybackSample, RequestMotion,
};
use cheetah_jump::dat::*;
use controller_common::*;

#[test]
fn mc_flip_columns_match_the_reference() {
    let plan = mc_flip();
    assert_eq!(plan.len(), 760);
    let f0 = plan.frame(0);
    assert!((f0[COL_FRONT_HIP] + 1.2566).abs() < 1e-4);
    assert!((f0[COL_FRONT_KNEE] - 2.3562).abs() < 1e-4);
    assert!((f0[COL_REAR_HIP] + 1.2566).abs() < 1e-4);
    assert!((f0[COL_REAR_KNEE] - 2.3562).abs() < 1e-4);
    for c in [COL_BODY_X, COL_BODY_Z, COL_BODY_PITCH] {
        assert!(f0[c].abs() < 1e-9, "frame 0 column {c} = {}", f0[c]);
    }
    let last = plan.frame(759);
    assert!(
        (last[COL_BODY_X] + 0.33).abs() < 0.005,
        "{}",
        last[COL_BODY_X]
    );
    assert!((last[COL_BODY_PITCH] + 5.34).abs() < 0.005);
    // Stance at the start (pair forces push down on the ground), flight near the apex.
    assert_eq!(plan.contact(0), [true; 4]);
    assert!(plan.frame(0)[COL_FORCE_FRONT_Z] < 0.0);
    assert_eq!(plan.contact(550), [false; 4]);
    // The front legs leave before the rear ones in a back flip: front at frame 253, rear at 456.
    assert_eq!(plan.contact(252), [true; 4]);
    assert_eq!(plan.contact(253), [false, false, true, true]);
    assert_eq!(plan.contact(455), [false, false, true, true]);
    assert_eq!(plan.contact(456), [false; 4]);
}

#[test]
fn per_leg_mapping_is_1_2_tau_over_2() {
    let plan = mc_flip();
    let mut t = JointTargets::default();
    for k in [0usize, 120, 400] {
        plan.leg_targets(k, STOCK_TAU_SCALE, &mut t);
        let f = plan.frame(k);
        for leg in 0..4 {
            let (hip, knee, th, tk) = if leg < 2 {
                (
                    COL_FRONT_HIP,
                    COL_FRONT_KNEE,
                    COL_TAU_FRONT_HIP,
                    COL_TAU_FRONT_KNEE,
                )
            } else {
                (
                    COL_REAR_HIP,
                    COL_REAR_KNEE,
                    COL_TAU_REAR_HIP,
                    COL_TAU_REAR_KNEE,
                )
            };
            let o = leg * 3;
            assert_eq!(t.q_rad[o], 0.0);
            assert_eq!(t.q_rad[o + 1], f[hip]);
            assert_eq!(t.q_rad[o + 2], f[knee]);
            assert_eq!(t.qd_rad_s[o + 1], f[hip + COL_RATE_OFFSET]);
            assert_eq!(t.tau_n_m[o + 1], 1.2 * f[th] / 2.0);
            assert_eq!(t.tau_n_m[o + 2], 1.2 * f[tk] / 2.0);
        }
    }
}

#[test]
fn stock_playback_interpolates_and_ends_at_the_hand_over_frame() {
    let pb = DatPlayback::stock(mc_flip());
    assert_eq!(pb.motion(), Some(RequestMotion::BackFlip));
    assert_eq!(pb.end_frame(), 600);
    assert!((pb.duration_s() - 0.6).abs() < 1e-12);
    let landing = pb.landing_q_rad();
    assert_eq!(&landing[0..3], &[0.0, -0.8425, 1.70]);
    assert_eq!(&landing[6..9], &[0.0, -1.0525, 1.65]);
    let plan = pb.plan().clone();
    let mut s = PlaybackSample::default();
    // Half way between frames 200 and 201.
    pb.sample(0.2005, &mut s);
    let mid = 0.5 * (plan.frame(200)[COL_FRONT_HIP] + plan.frame(201)[COL_FRONT_HIP]);
    assert!((s.joints.q_rad[1] - mid).abs() < 1e-12);
    // Planned attitude: pitch about body y, a back flip goes nose up (body x towards +z).
    pb.sample(0.45, &mut s);
    let pitch = plan.frame(450)[COL_BODY_PITCH];
    let x = s.rot_world_body * nalgebra::Vector3::x();
    assert!((x.z - (-pitch).sin()).abs() < 1e-9);
    // Past the end: the last played frame.
    pb.sample(5.0, &mut s);
    assert_eq!(s.joints.q_rad[1], plan.frame(600)[COL_FRONT_HIP]);
    let front = DatPlayback::stock(
        DatPlan::load(&upstream_data().join("front_jump_pitchup_v2.dat")).unwrap(),
    );
    assert_eq!(front.plan().len(), 950);
    assert_eq!(front.motion(), Some(RequestMotion::FrontJump));
    assert_eq!(front.end_frame(), 610);
    assert!((front.plan().frame(949)[COL_BODY_X] - 0.70).abs() < 0.01);
}

#[test]
fn broken_files_are_typed_errors() {
    let bytes = std::fs::read(upstream_data().join("mc_flip.dat")).unwrap();
    let e = DatPlan::from_bytes(&bytes[..bytes.len() - 3], "cut.dat").unwrap_err();
    assert!(matches!(e, DatError::Length { .. }), "{e}");
    assert!(e.to_string().contains("cut.dat"));
    assert!(matches!(
        DatPlan::from_bytes(&[], "empty.dat").unwrap_err(),
        DatError::Length { len: 0, .. }
    ));
    let mut nan = bytes[..2 * DAT_FRAME_BYTES].to_vec();
    nan[DAT_FRAME_BYTES + 4 * 5..DAT_FRAME_BYTES + 4 * 6].copy_from_slice(&f32::NAN.to_le_bytes());
    match DatPlan::from_bytes(&nan, "nan.dat").unwrap_err() {
        DatError::NonFinite { frame, column, .. } => assert_eq!((frame, column), (1, 5)),
        e => panic!("{e}"),
    }
    let e = DatPlan::load(std::path::Path::new("/nonexistent/x.dat")).unwrap_err();
    assert!(matches!(e, DatError::Read { .. }));
}
