//! The selector on hand-made indices (nearest entry, the normalised distance, ties, obstacle
//! compatibility, non-finite requests) and the errors of bad specs and bad indices, which must
//! name the file and the field.
use cheetah_jump::library::index::{Entry, Index, INDEX_FILE, INDEX_FORMAT, INDEX_VERSION};
use cheetah_jump::library::select::distance;
use cheetah_jump::library::{Library, LibraryError, LibrarySpec, LoadedSpec, Query};
use cheetah_jump::planner::task::{MotionKind, Obstacle};
use std::path::{Path, PathBuf};

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cj-libsel-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("trajectories")).unwrap();
    d
}

fn entry(name: &str, motion: MotionKind, dx: f64, dy: f64, rot: f64, energy: f64) -> Entry {
    Entry {
        name: name.into(),
        file: format!("trajectories/{name}.traj.json"),
        motion,
        dx_m: dx,
        dy_m: dy,
        dz_m: 0.0,
        rotation_deg: rot,
        platform_edge_m: 0.5 * (dx + dy),
        start_height_m: 0.2,
        takeoff: cheetah_jump::planner::task::Takeoff::LastPair,
        ground_obstacles: vec![],
        aerial_obstacles: vec![],
        energy_j: energy,
        seed: Some(1),
        evaluations: Some(100),
        plan_time_s: Some(0.5),
        design: vec![0.1, 0.2],
        design_names: vec!["a".into(), "b".into()],
        checksum: None,
        touchdown_error_m: Some(0.01),
        rotation_error_rad: Some(0.02),
        aim: None,
    }
}

fn spec() -> LibrarySpec {
    cheetah_jump::yaml::from_str(
        "robot: mini-cheetah-paper\nfamilies: [{motion: front-jump, dx_m: 0.3}]",
        Path::new("inline"),
    )
    .unwrap()
}

fn index(mut entries: Vec<Entry>) -> Index {
    entries.sort_by(|a, b| a.energy_j.total_cmp(&b.energy_j));
    Index {
        format: INDEX_FORMAT.into(),
        version: INDEX_VERSION,
        robot: "mini-cheetah-paper".into(),
        spec_hash: "0".into(),
        spec: spec(),
        robot_hash: "0".into(),
        builder_version: "0".into(),
        shard: None,
        pending: 0,
        entries,
        failed: vec![],
        not_landed: vec![],
    }
}

/// Writes the index and an empty file per entry, and loads it through `Library::load`.
fn library(tag: &str, idx: &Index) -> (PathBuf, Library) {
    let dir = temp_dir(tag);
    for e in &idx.entries {
        std::fs::write(dir.join(&e.file), b"").unwrap();
    }
    cheetah_jump::yaml::save(idx, &dir.join(INDEX_FILE)).unwrap();
    let lib = Library::load(&dir).unwrap();
    (dir, lib)
}

fn box_at(start: f64, end: f64, height: f64) -> Obstacle {
    Obstacle {
        start_m: start,
        end_m: end,
        height_m: height,
        margin_m: 0.02,
    }
}

#[test]
fn nearest_same_motion_entry_is_chosen() {
    use MotionKind::*;
    let idx = index(vec![
        entry("f2", FrontJump, 0.2, 0.0, 0.0, 30.0),
        entry("f3", FrontJump, 0.3, 0.0, 0.0, 35.0),
        entry("f5", FrontJump, 0.5, 0.0, 0.0, 40.0),
        entry("r3", RearJump, -0.3, 0.0, 0.0, 20.0),
        entry("s90", YawSpin, 0.0, 0.0, 90.0, 11.0),
        entry("s180", YawSpin, 0.0, 0.0, 180.0, 23.0),
    ]);
    let (dir, lib) = library("nearest", &idx);
    let mut q = Query::new(FrontJump);
    for (dx, want) in [
        (0.0, "f2"),
        (0.26, "f3"),
        (0.39, "f3"),
        (0.41, "f5"),
        (9.0, "f5"),
    ] {
        q.dx_m = dx;
        assert_eq!(lib.select(&q).unwrap().name, want, "dx {dx}");
    }
    // The rear jump is never a candidate for a front-jump request, however close.
    q.dx_m = -0.3;
    assert_eq!(lib.select(&q).unwrap().name, "f2");
    // Default spin request: 180 deg.
    assert_eq!(lib.select(&Query::new(YawSpin)).unwrap().name, "s180");
    let (e, d) = lib
        .select_with_distance(&Query {
            rotation_deg: 120.0,
            ..Query::new(YawSpin)
        })
        .unwrap();
    assert_eq!(e.name, "s90");
    assert!((d - 1.0).abs() < 1e-12, "30 deg is one unit, got {d}");
    assert!(lib.select(&Query::new(BackFlip)).is_none());
    // Non-finite requests select nothing rather than an arbitrary entry.
    q.dx_m = f64::NAN;
    assert!(lib.select(&q).is_none());
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn distance_is_normalised_per_coordinate() {
    let e = entry("e", MotionKind::FrontJump, 0.3, 0.0, 0.0, 1.0);
    let mut q = Query::new(MotionKind::FrontJump);
    q.dx_m = 0.4;
    assert!((distance(&q, &e) - 1.0).abs() < 1e-12);
    q.dx_m = 0.3;
    q.dz_m = 0.05;
    assert!((distance(&q, &e) - 1.0).abs() < 1e-12);
    q.dz_m = 0.0;
    q.rotation_deg = -30.0;
    assert!((distance(&q, &e) - 1.0).abs() < 1e-12);
    q.dx_m = 0.4;
    q.dz_m = 0.05;
    assert!((distance(&q, &e) - 3f64.sqrt()).abs() < 1e-12);
}

#[test]
fn ties_go_to_the_lower_energy() {
    use MotionKind::*;
    // Two entries 0.1 m either side of the request: same distance.
    for (e_lo, e_hi, want) in [(30.0, 40.0, "near-a"), (40.0, 30.0, "near-b")] {
        let idx = index(vec![
            entry("near-a", FrontJump, 0.2, 0.0, 0.0, e_lo),
            entry("near-b", FrontJump, 0.4, 0.0, 0.0, e_hi),
        ]);
        let (dir, lib) = library("ties", &idx);
        let q = Query {
            dx_m: 0.3,
            ..Query::new(FrontJump)
        };
        let a = distance(&q, &lib.index.entries[0]);
        let b = distance(&q, &lib.index.entries[1]);
        assert!((a - b).abs() < 1e-9, "the test needs a tie: {a} {b}");
        assert_eq!(lib.select(&q).unwrap().name, want);
        std::fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn obstacles_must_be_covered() {
    use MotionKind::*;
    let mut low = entry("box10", FrontJump, 0.6, 0.0, 0.0, 40.0);
    low.ground_obstacles = vec![box_at(0.28, 0.30, 0.10)];
    let mut high = entry("box30", FrontJump, 0.6, 0.0, 0.0, 50.0);
    high.ground_obstacles = vec![box_at(0.27, 0.31, 0.30)];
    let mut far = entry("box30-far", FrontJump, 0.7, 0.0, 0.0, 45.0);
    far.ground_obstacles = vec![box_at(0.40, 0.42, 0.30)];
    let mut bar = entry("bar", FrontJump, 0.6, 0.0, 0.0, 60.0);
    bar.aerial_obstacles = vec![box_at(0.25, 0.35, 0.60)];
    let free = entry("free", FrontJump, 0.6, 0.0, 0.0, 30.0);
    let idx = index(vec![low, high, far, bar, free]);
    let (dir, lib) = library("obstacles", &idx);
    let sel = |g: &[Obstacle], a: &[Obstacle]| {
        lib.select(&Query {
            dx_m: 0.6,
            ground_obstacles: g,
            aerial_obstacles: a,
            ..Query::new(FrontJump)
        })
        .map(|e| e.name.clone())
    };
    // No obstacle asked: every entry qualifies; all at distance 0 but "far", the cheapest wins.
    assert_eq!(sel(&[], &[]).as_deref(), Some("free"));
    // A 5 cm box where both boxed entries stand: the cheaper one that covers it.
    assert_eq!(
        sel(&[box_at(0.28, 0.30, 0.05)], &[]).as_deref(),
        Some("box10")
    );
    // 20 cm: only the 30 cm box covers it.
    assert_eq!(
        sel(&[box_at(0.28, 0.30, 0.20)], &[]).as_deref(),
        Some("box30")
    );
    // 10 cm but wider than the 10 cm entry's box (with margins): again only box30.
    assert_eq!(
        sel(&[box_at(0.275, 0.30, 0.10)], &[]).as_deref(),
        Some("box30")
    );
    // Same box, a larger margin: the entry's margin band no longer contains it.
    let mut wide = box_at(0.28, 0.30, 0.10);
    wide.margin_m = 0.03;
    assert_eq!(sel(&[wide], &[]).as_deref(), Some("box30"));
    // Taller than every box in place: nothing.
    assert_eq!(sel(&[box_at(0.28, 0.30, 0.35)], &[]), None);
    // Elsewhere along x: only the entry with a box there, however far its target.
    assert_eq!(
        sel(&[box_at(0.40, 0.42, 0.30)], &[]).as_deref(),
        Some("box30-far")
    );
    // A bar at 0.7 m: the entry that passed under a 0.6 m bar qualifies; one at 0.5 m does not.
    assert_eq!(
        sel(&[], &[box_at(0.28, 0.32, 0.70)]).as_deref(),
        Some("bar")
    );
    assert_eq!(sel(&[], &[box_at(0.28, 0.32, 0.50)]), None);
    // Box and bar together: no entry has both.
    assert_eq!(
        sel(&[box_at(0.28, 0.30, 0.05)], &[box_at(0.28, 0.32, 0.70)]),
        None
    );
    std::fs::remove_dir_all(dir).unwrap();
}

fn spec_error(text: &str) -> String {
    match LoadedSpec::from_str(text, Path::new("specs/bad.yaml")).and_then(|s| s.expand()) {
        Ok(t) => panic!("accepted ({} tasks): {text}", t.len()),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_specs_name_the_file_and_field() {
    let head = "robot: mini-cheetah-paper\nfamilies:\n  - motion: front-jump\n";
    for (body, field) in [
        ("    dx_m: {from: 0.1, to: 0.3, step: 0}\n", "families[0].dx_m.step"),
        ("    dx_m: {from: 0.1, to: 0.3, step: -0.1}\n", "families[0].dx_m.step"),
        ("    dx_m: {from: 0.1, to: .nan, step: 0.1}\n", "families[0].dx_m.to"),
        ("    dx_m: {from: 0.3, to: 0.1, step: 0.1}\n", "families[0].dx_m.to"),
        ("    dx_m: [0.1, .inf]\n", "families[0].dx_m[1]"),
        ("    dx_m: []\n", "families[0].dx_m"),
        ("    dx_m: {from: 0.1, to: 0.3, stp: 0.1}\n", "stp"),
        ("    dxx_m: 0.3\n", "dxx_m"),
        ("    dx_m: -0.3\n", "families[0].dx_m"),
        ("    dx_m: 0.3\n    dy_m: 0.1\n", "families[0].dy_m"),
        ("    dx_m: 0.3\n    ground_obstacles: []\n", "families[0].ground_obstacles"),
        (
            "    dx_m: 0.3\n    ground_obstacles:\n      - []\n      - [{start_m: 0.2, end_m: 0.1, height_m: 0.1}]\n",
            "families[0].ground_obstacles[1][0].end_m",
        ),
        ("    dx_m: [0.3, 0.3]\n", "families[0]"),
    ] {
        let msg = spec_error(&format!("{head}{body}"));
        assert!(
            msg.contains("specs/bad.yaml") && msg.contains(field),
            "`{field}` not named in: {msg}"
        );
    }
    for (text, field) in [
        ("robot: mini-cheetah-paper\nfamilies: []\n", "families"),
        ("families: [{motion: yaw-spin}]\n", "robot"),
        (
            "robot: no-such-robot\nfamilies: [{motion: yaw-spin}]\n",
            "robot",
        ),
        (
            "robot: mini-cheetah-paper\nseeds_per_task: 0\nfamilies: [{motion: yaw-spin}]\n",
            "seeds_per_task",
        ),
        (
            "robot: mini-cheetah-paper\nfamilies: [{motion: moon-jump}]\n",
            "moon-jump",
        ),
    ] {
        let msg = spec_error(text);
        assert!(
            msg.contains("specs/bad.yaml") && msg.contains(field),
            "`{field}` not named in: {msg}"
        );
    }
}

#[test]
fn ranges_expand_with_both_ends() {
    let s = LoadedSpec::from_str(
        "robot: mini-cheetah-paper\nfamilies:\n  - motion: front-jump\n    dx_m: {from: 0.1, to: 0.4, step: 0.1}\n    dz_m: [0.0]\n",
        Path::new("ok.yaml"),
    )
    .unwrap();
    let names: Vec<String> = s.expand().unwrap().into_iter().map(|t| t.name).collect();
    assert_eq!(
        names,
        [
            "front-jump_dx0.100",
            "front-jump_dx0.200",
            "front-jump_dx0.300",
            "front-jump_dx0.400"
        ]
    );
}

#[test]
fn shipped_specs_expand() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let quick = LoadedSpec::load(&root.join("library/quick.yaml")).unwrap();
    let n_quick = quick.expand().unwrap().len();
    assert!((15..=30).contains(&n_quick), "quick.yaml: {n_quick} tasks");
    let paper = LoadedSpec::load(&root.join("library/paper.yaml")).unwrap();
    let tasks = paper.expand().unwrap();
    assert!(
        (800..=1200).contains(&tasks.len()),
        "paper.yaml: {} tasks",
        tasks.len()
    );
    for m in MotionKind::ALL {
        assert!(
            tasks.iter().any(|t| t.task.motion == m),
            "no {m} in paper.yaml"
        );
    }
    for t in &tasks {
        assert!(
            t.name
                .bytes()
                .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b"._-".contains(&b)),
            "{}",
            t.name
        );
    }
}

fn index_error(tag: &str, text: &str) -> String {
    let dir = temp_dir(tag);
    std::fs::write(dir.join(INDEX_FILE), text).unwrap();
    let e = Library::load(&dir).unwrap_err();
    std::fs::remove_dir_all(&dir).unwrap();
    e.to_string()
}

#[test]
fn bad_indices_name_the_file_and_field() {
    let good = index(vec![
        entry("a", MotionKind::FrontJump, 0.3, 0.0, 0.0, 30.0),
        entry("b", MotionKind::FrontJump, 0.4, 0.0, 0.0, 35.0),
    ]);
    let text = cheetah_jump::yaml::to_string(&good, Path::new("x")).unwrap();
    // The good one loads (with its files).
    let (dir, lib) = library("good", &good);
    assert_eq!(lib.index, good);
    std::fs::remove_dir_all(dir).unwrap();
    let cases: Vec<(String, &str)> = vec![
        (
            text.replace("format: cheetah-jump-library", "format: other"),
            "format",
        ),
        (text.replace("version: 1", "version: 2"), "version"),
        (
            text.replace("file: trajectories/a.traj.json", "file: ../a.traj.json"),
            "entries[0].file",
        ),
        (
            text.replace("file: trajectories/a.traj.json", "file: /etc/passwd"),
            "entries[0].file",
        ),
        (
            text.replace("energy_j: 35.0", "energy_j: 20.0"),
            "entries[1].energy_j",
        ),
        (
            text.replace("energy_j: 30.0", "energy_j: .nan"),
            "entries[0].energy_j",
        ),
        (text.replace("name: b", "name: a"), "entries[1].name"),
        (
            text.replacen("touchdown_error_m: 0.01", "touchdown_error_m: -0.01", 1),
            "entries[0].touchdown_error_m",
        ),
        (
            text.replacen("rotation_error_rad: 0.02", "rotation_error_rad: .inf", 1),
            "entries[0].rotation_error_rad",
        ),
        (
            format!("{text}shard:\n  k: 3\n  n: 2\n  tasks: 1\n"),
            "shard",
        ),
        (text.replace("seed: 1", "seedz: 1"), "seedz"),
        (text.replace("\n  - b\n", "\n"), "entries[0].design"),
        // Every entry's file must exist: none was written for this one.
        (text.clone(), "entries[0].file"),
        ("[1, 2]".to_string(), "index.yaml"),
    ];
    for (i, (t, field)) in cases.iter().enumerate() {
        let msg = index_error(&format!("bad{i}"), t);
        assert!(
            msg.contains(INDEX_FILE) && msg.contains(field),
            "case {i}: `{field}` not named in: {msg}"
        );
    }
    let missing = std::env::temp_dir().join("cj-libsel-does-not-exist");
    match Library::load(&missing) {
        Err(LibraryError::NotFound { path }) => assert_eq!(path, missing),
        other => panic!("{other:?}"),
    }
}
