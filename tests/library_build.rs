//! Builds a tiny library (four quick tasks, DE cut to 60 generations) into a temporary directory:
//! the trajectories load, the index is sorted by energy and records the failure, a second build
//! plans nothing, a build with another thread count gives the same library, a damaged trajectory or
//! one the checker refuses is planned again, and the built library answers a selection.
use cheetah_jump::library::index::{INDEX_FILE, INDEX_FORMAT};
use cheetah_jump::library::{build, Index, Library, LoadedSpec, Progress, Query};
use cheetah_jump::planner::task::{MotionKind, Takeoff};
use cheetah_jump::trajectory::Trajectory;
use std::path::{Path, PathBuf};

const SPEC: &str = "\
robot: mini-cheetah-paper
base_seed: 1
seeds_per_task: 1
max_generations: 60
families:
  - motion: yaw-spin
    rotation_deg: [60, 90]
  - motion: right-jump
    dy_m: -0.2
  # Infeasible within 60 generations on seed 1 with either takeoff: exercises the failed list.
  - motion: left-jump
    dy_m: 0.8
";

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("cj-library-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn quiet(_: &Progress<'_>) {}

fn load_index(dir: &Path) -> Index {
    cheetah_jump::yaml::load(&dir.join(INDEX_FILE)).unwrap()
}

#[test]
fn build_resume_and_select() {
    let dir = temp_dir("build");
    let spec_path = dir.join("spec.yaml");
    std::fs::write(&spec_path, SPEC).unwrap();
    let spec = LoadedSpec::load(&spec_path).unwrap();
    let out = dir.join("lib");

    let first = build(&spec, &out, Some(2), &quiet).unwrap();
    assert_eq!(first.tasks, 4);
    assert_eq!(first.planned, 4);
    assert_eq!(first.reused, 0);
    let index = load_index(&out);
    assert_eq!(index, first.index, "the file holds what build returned");
    assert_eq!(index.format, INDEX_FORMAT);
    assert_eq!(index.pending, 0);
    assert_eq!(index.spec, spec.spec);
    assert_eq!(index.spec_hash, spec.hash);
    let names: Vec<&str> = index.entries.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(
        index.entries.len(),
        3,
        "feasible: {names:?}, failed: {:?}",
        index.failed
    );
    for want in [
        "yaw-spin_rot60.0",
        "yaw-spin_rot90.0",
        "right-jump_dy-0.200",
    ] {
        assert!(names.contains(&want), "{want} missing from {names:?}");
    }
    assert_eq!(index.failed.len(), 1);
    let f = &index.failed[0];
    assert_eq!(f.name, "left-jump_dy0.800");
    assert_eq!(f.seeds, vec![1]);
    assert_eq!(f.takeoffs, vec![Takeoff::LastPair, Takeoff::AllFeet]);
    assert!(f.violation > 0.0 && !f.level_name.is_empty(), "{f:?}");
    for w in index.entries.windows(2) {
        assert!(w[0].energy_j <= w[1].energy_j, "not sorted by energy");
    }
    for e in &index.entries {
        let traj = Trajectory::load(&out.join(&e.file)).unwrap();
        assert_eq!(traj.energy_j, e.energy_j);
        assert_eq!(traj.design, e.design);
        assert_eq!(traj.task.motion, e.motion);
        assert_eq!(e.seed, Some(1));
        assert!(e.evaluations.unwrap() > 0 && e.plan_time_s.unwrap() > 0.0);
        assert_eq!(e.file, format!("trajectories/{}.traj.json", e.name));
    }

    // Resume: nothing to plan, the same index (run figures carried over from the old index).
    let second = build(&spec, &out, Some(2), &quiet).unwrap();
    assert_eq!(second.planned, 0);
    assert_eq!(second.reused, 3);
    assert_eq!(second.reused_failures, 1);
    assert_eq!(second.index, index);

    // A damaged trajectory is planned again, to the same result (DE is reproducible), on one thread.
    let victim = index.entries[0].clone();
    std::fs::write(out.join(&victim.file), b"{ not json").unwrap();
    let third = build(&spec, &out, Some(1), &quiet).unwrap();
    assert_eq!(third.planned, 1);
    assert_eq!(third.reused, 2);
    let mut fresh = third.index.clone();
    let mut old = index.clone();
    for e in fresh.entries.iter_mut().chain(old.entries.iter_mut()) {
        e.plan_time_s = None; // wall time differs run to run
    }
    for (a, b) in fresh.entries.iter().zip(&old.entries) {
        assert_eq!(a, b, "entry {} differs", a.name);
    }
    assert_eq!(fresh, old, "re-planned entry differs");

    // A trajectory that loads but that the checker refuses (a torque past the drive's limit, as a
    // file planned before that constraint) is planned again too.
    let victim = &index.entries[1];
    let path = out.join(&victim.file);
    let mut traj = Trajectory::load(&path).unwrap();
    traj.frames[5].tau_n_m[2] += 30.0;
    traj.save(&path).unwrap();
    let fourth = build(&spec, &out, Some(1), &quiet).unwrap();
    assert_eq!(fourth.planned, 1);
    assert_eq!(fourth.reused, 2);
    assert!(
        cheetah_jump::planner::checker::check(&Trajectory::load(&path).unwrap(), &spec.robot)
            .passed()
    );

    // The built library loads and selects.
    let lib = Library::load(&out).unwrap();
    let mut q = Query::new(MotionKind::YawSpin);
    q.rotation_deg = 80.0;
    assert_eq!(lib.select(&q).unwrap().name, "yaw-spin_rot90.0");
    q.rotation_deg = 70.0;
    assert_eq!(lib.select(&q).unwrap().name, "yaw-spin_rot60.0");
    assert!(lib.select(&Query::new(MotionKind::LeftJump)).is_none());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn failures_are_retried_only_when_their_run_would_change() {
    let dir = temp_dir("respec");
    let spec_path = dir.join("spec.yaml");
    let small = "robot: mini-cheetah-paper\nseeds_per_task: 1\nmax_generations: 5\nfamilies:\n  - motion: yaw-spin\n    rotation_deg: 90\n  - motion: left-jump\n    dy_m: 0.3\n";
    std::fs::write(&spec_path, small).unwrap();
    let out = dir.join("lib");
    let first = build(
        &LoadedSpec::load(&spec_path).unwrap(),
        &out,
        Some(2),
        &quiet,
    )
    .unwrap();
    assert_eq!(first.index.failed.len(), 1, "{:?}", first.index);
    // Same tasks, another generation limit: the failure is retried.
    std::fs::write(
        &spec_path,
        small.replace("max_generations: 5", "max_generations: 6"),
    )
    .unwrap();
    let second = build(
        &LoadedSpec::load(&spec_path).unwrap(),
        &out,
        Some(2),
        &quiet,
    )
    .unwrap();
    assert_eq!(second.reused, first.index.entries.len());
    assert_eq!(second.reused_failures, 0);
    assert_eq!(second.planned, 1);
    // Another family added: the old failure stands (same task, seeds and generation limit).
    std::fs::write(
        &spec_path,
        format!(
            "{}  - motion: yaw-spin\n    rotation_deg: 120\n",
            small.replace("max_generations: 5", "max_generations: 6")
        ),
    )
    .unwrap();
    let third = build(
        &LoadedSpec::load(&spec_path).unwrap(),
        &out,
        Some(2),
        &quiet,
    )
    .unwrap();
    assert_eq!(third.reused_failures, second.index.failed.len());
    assert_eq!(third.planned, 1);
    // Another seed count: the failure is retried.
    std::fs::write(
        &spec_path,
        small
            .replace("max_generations: 5", "max_generations: 6")
            .replace("seeds_per_task: 1", "seeds_per_task: 2"),
    )
    .unwrap();
    let fourth = build(
        &LoadedSpec::load(&spec_path).unwrap(),
        &out,
        Some(2),
        &quiet,
    )
    .unwrap();
    assert_eq!(fourth.reused_failures, 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A build killed (here: a panic in its progress report) after its first planned tasks resumes
/// with everything those tasks found: the failure is not planned again, and the trajectory keeps
/// the seed and evaluations that found it (before, the index was written every 25 tasks only, and
/// a smaller build killed early resumed with neither).
#[test]
fn a_build_killed_early_forgets_nothing() {
    let dir = temp_dir("killed");
    let spec_path = dir.join("spec.yaml");
    // The failing task first, so that it is among the tasks finished before the kill.
    std::fs::write(
        &spec_path,
        "robot: mini-cheetah-paper\nbase_seed: 1\nseeds_per_task: 1\nmax_generations: 60\nfamilies:\n  - motion: left-jump\n    dy_m: 0.8\n  - motion: yaw-spin\n    rotation_deg: [60, 90]\n",
    )
    .unwrap();
    let spec = LoadedSpec::load(&spec_path).unwrap();
    let out = dir.join("lib");
    let kill_at_third = |p: &Progress<'_>| {
        if let Progress::Planned { done: 3, .. } = p {
            panic!("killed");
        }
    };
    let killed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        build(&spec, &out, Some(1), &kill_at_third)
    }));
    assert!(killed.is_err(), "the build was to be killed");
    let on_disk = load_index(&out);
    assert_eq!(on_disk.failed.len(), 1, "the failure was recorded at once");
    assert_eq!(on_disk.entries.len(), 1);
    let found = on_disk.entries[0].clone();
    assert!(
        found.seed.is_some() && found.evaluations.is_some(),
        "{found:?}"
    );
    let resumed = build(&spec, &out, Some(1), &quiet).unwrap();
    assert_eq!(
        resumed.reused_failures, 1,
        "the failure is not planned again"
    );
    // The recorded trajectory, and the one whose file was written when the build was killed
    // (before the index could record it: reused without its run figures).
    assert_eq!(resumed.reused, 2);
    assert_eq!(resumed.planned, 0);
    let kept = resumed
        .index
        .entries
        .iter()
        .find(|e| e.name == found.name)
        .unwrap();
    assert_eq!(kept.seed, found.seed);
    assert_eq!(kept.evaluations, found.evaluations);
    let _ = std::fs::remove_dir_all(&dir);
}
