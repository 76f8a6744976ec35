//! The controller playing a library (`Controller::with_library`, the worker of
//! `library::runtime`) on the synthetic robot of the controller tests: a request at an entry is
//! answered by the worker with the entry and its distance and played (crouch, jump, landing,
//! stand); one between entries is answered "planning", then played from the plan made for it;
//! one beyond the reach and one of a motion the library lacks are refused with FAULT_NO_TRAJECTORY
//! and the reason; a request the controller cannot read as a query is refused at once; a cancel
//! while the worker plans leaves the robot standing and its late answer unplayed. The library's
//! one entry is a front jump of 0.3 m planned here (seed 1), as the allocation test plans it.
mod controller_common;
use cheetah_jump::controller::{
    Detail, FaultCode, JumpRequest, Reply, RequestMotion, StateId, TrajectoryRef,
};
use cheetah_jump::library::runtime::PlayOptions;
use cheetah_jump::planner::task::MotionKind;
use controller_common::*;
use std::time::{Duration, Instant};

/// Sends `req` and returns the reply, which may come in the same tick (the worker can answer
/// before the tick looks) or a later one.
fn ask(rig: &mut Rig, req: JumpRequest) -> Reply {
    match rig.tick_with(Some(req)).reply {
        Some(r) => r,
        None => next_reply(rig),
    }
}

/// Ticks (the robot standing) until the controller replies, at most 60 s of wall time.
fn next_reply(rig: &mut Rig) -> Reply {
    let t0 = Instant::now();
    loop {
        if let Some(r) = rig.tick().reply {
            return r;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no reply from the library's worker"
        );
        assert_eq!(rig.state(), StateId::Stand, "{}", rig.out.status.detail);
    }
}

#[test]
fn a_request_at_an_entry_plays_it() {
    let mut rig = library_rig(PlayOptions::default());
    let r = ask(&mut rig, front(1, 0.3));
    assert!(r.accepted, "{}", r.detail);
    let Detail::LibraryEntry {
        entry, distance, ..
    } = r.detail
    else {
        panic!("{}", r.detail)
    };
    assert_eq!(entry, 0);
    assert!(distance < 1e-9, "{distance}");
    assert_eq!(rig.state(), StateId::Crouch);
    let st = rig.out.status;
    assert_eq!(st.trajectory, TrajectoryRef::Entry(0));
    assert_eq!(st.request_number, 1);
    assert_eq!(
        rig.ctrl.trajectory_name(st.trajectory),
        Some("front-jump_dx0.300")
    );
    rig.run_until(StateId::Jump, 3.0);
    rig.run_until(StateId::Landing, 3.0);
    rig.run_until(StateId::Stand, 5.0);
}

#[test]
fn requests_the_library_cannot_serve_are_refused_with_the_reason() {
    let mut rig = library_rig(PlayOptions::default());
    // 0.6 m from the 0.3 m entry: distance 6, beyond the reach of 1.5.
    let r = ask(&mut rig, front(1, 0.9));
    assert_eq!((r.accepted, r.code), (false, FaultCode::NoTrajectory));
    match r.detail {
        Detail::TooFarFromLibrary {
            distance, limit, ..
        } => {
            assert!((distance - 6.0).abs() < 1e-9, "{distance}");
            assert_eq!(limit, PlayOptions::default().reach);
        }
        d => panic!("{d}"),
    }
    assert!(r
        .detail
        .to_string()
        .contains("no trajectory in the library fits"));
    let mut flip = JumpRequest::new(2, RequestMotion::BackFlip);
    flip.target_pitch_rad = -std::f64::consts::TAU;
    let r = ask(&mut rig, flip);
    assert_eq!(r.code, FaultCode::NoTrajectory);
    assert_eq!(
        r.detail,
        Detail::NoEntryForMotion {
            motion: MotionKind::BackFlip,
            with_obstacles: false
        }
    );
    // Not a query at all: refused in the tick, at once.
    let mut diagonal = front(3, 0.3);
    diagonal.target_dy_m = 0.1;
    let r = rig
        .tick_with(Some(diagonal))
        .reply
        .expect("a reply at once");
    assert_eq!(r.code, FaultCode::BadRequest);
    assert!(r.detail.to_string().contains("target_dy_m"), "{}", r.detail);
    assert_eq!(rig.state(), StateId::Stand);
}

#[test]
fn a_request_between_entries_is_planned_then_played() {
    let mut rig = library_rig(PlayOptions::default());
    // 0.03 m from the entry: distance 0.3, beyond play_within 0.2.
    let r = ask(&mut rig, front(1, 0.33));
    assert!(r.accepted, "{}", r.detail);
    assert!(
        matches!(r.detail, Detail::Planning { nearest: 0, distance } if (distance - 0.3).abs() < 1e-9),
        "{}",
        r.detail
    );
    assert_eq!(rig.out.status.detail, r.detail, "the status says it plans");
    let r = next_reply(&mut rig);
    assert!(r.accepted, "{}", r.detail);
    match r.detail {
        Detail::PlannedForRequest {
            nearest, distance, ..
        } => assert!(nearest == 0 && (distance - 0.3).abs() < 1e-9),
        d => panic!("not played from a plan: {d}"),
    }
    let st = rig.out.status;
    assert_eq!(st.trajectory, TrajectoryRef::Planned(1));
    let name = rig.ctrl.trajectory_name(st.trajectory).unwrap();
    assert!(name.starts_with("planned:front-jump_dx0.330"), "{name}");
    let planned = rig.ctrl.playable().unwrap();
    assert!((planned.duration_s() - front_jump().duration_s()).abs() < 0.2);
    rig.run_until(StateId::Jump, 3.0);
    rig.run_until(StateId::Stand, 6.0);
}

#[test]
fn a_cancel_while_planning_keeps_the_robot_standing() {
    let mut rig = library_rig(PlayOptions::default());
    let r = ask(&mut rig, front(1, 0.33));
    assert!(matches!(r.detail, Detail::Planning { .. }), "{}", r.detail);
    assert_eq!(rig.ctrl.pending_request(), Some(1), "planning");
    let r = rig
        .tick_with(Some(JumpRequest::new(2, RequestMotion::Cancel)))
        .reply
        .unwrap();
    assert_eq!((r.accepted, r.detail), (true, Detail::Cancelled));
    assert_eq!(rig.ctrl.pending_request(), None);
    // The plan still comes; nobody plays it.
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(3) {
        let out = rig.tick();
        assert!(out.reply.is_none(), "{:?}", out.reply);
        assert_eq!(rig.state(), StateId::Stand);
    }
}

/// A library directory of the one entry, written as `jump-library build` writes one.
fn library_dir(name: &str) -> std::path::PathBuf {
    use cheetah_jump::library::index::{file_checksum, INDEX_FILE};
    let dir = std::env::temp_dir().join(format!("cheetah-lib-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("trajectories")).unwrap();
    let mut rep = one_entry_library();
    let entry = &mut rep.library.index.entries[0];
    let file = dir.join(&entry.file);
    front_jump().save(&file).unwrap();
    // As read back (the entry is made from the file, as the build makes it).
    let traj = cheetah_jump::trajectory::Trajectory::load(&file).unwrap();
    *entry = cheetah_jump::library::index::Entry {
        seed: Some(1),
        checksum: Some(file_checksum(&file).unwrap()),
        ..cheetah_jump::library::index::Entry::of_trajectory(
            &entry.name.clone(),
            entry.file.clone(),
            &traj,
        )
    };
    cheetah_jump::yaml::save(&rep.library.index, &dir.join(INDEX_FILE)).unwrap();
    dir
}

/// `cheetah-jump --library`: a good library loads (by its directory or its index file); a
/// changed trajectory file, a library of another robot and a missing index refuse the start with
/// status 1, naming the file and the reason, before anything is sent.
#[test]
fn a_bad_library_refuses_the_start_naming_the_file() {
    use cheetah_jump::library::runtime::Repertoire;
    let dir = library_dir("load");
    let rep = Repertoire::load(&dir, &robot(), true).unwrap();
    assert_eq!(rep.trajectories.len(), 1);
    let by_index = Repertoire::load(&dir.join("index.yaml"), &robot(), false).unwrap();
    assert_eq!(by_index.library.index, rep.library.index);
    let paper = cheetah_jump::robot::RobotDescription::builtin("mini-cheetah-paper").unwrap();
    let e = Repertoire::load(&dir, &paper, true)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("index.yaml") && e.contains("robot") && e.contains("mini-cheetah-paper"),
        "{e}"
    );
    let refused = |args: &[&std::ffi::OsStr]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_cheetah-jump"))
            .args(args)
            .args([
                "--duration",
                "0.1",
                "--lcm-url",
                "udpm://239.255.76.67:7667?ttl=0",
            ])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "{out:?}");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    // A trajectory file changed after the build.
    let file = dir.join("trajectories/front-jump_dx0.300.traj.json");
    let mut text = std::fs::read_to_string(&file).unwrap();
    text.push(' ');
    std::fs::write(&file, text).unwrap();
    let e = refused(&["--library".as_ref(), dir.as_os_str()]);
    assert!(
        e.contains("--library") && e.contains("front-jump_dx0.300") && e.contains("checksum"),
        "{e}"
    );
    let e = refused(&["--library".as_ref(), dir.join("nowhere").as_os_str()]);
    assert!(
        e.contains("nowhere") && e.contains("no library here"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
