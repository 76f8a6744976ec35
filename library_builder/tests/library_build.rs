//! `jump-library build`, `merge`, `verify --library`, `report` and `export-dat` on a four-task
//! spec (two front jumps, a right jump, a left jump too far to plan; DE cut to 60 generations, one
//! seed): every entry of a build is proved in the closed loop and `verify --library` lands them
//! all; a build run again plans nothing; two shards merged equal the unsharded build; a build
//! killed by SIGKILL and resumed equals an uninterrupted one; a corrupted index, entry, trajectory
//! or task record is refused naming the file (or planned again, for the build's own journal); an
//! index written before the proof fields loads; an exported `.dat` reads back through the importer
//! as the same joint trajectory.
use cheetah_jump::dat::{DatPlan, DAT_FRAME_DT_S};
use cheetah_jump::library::Index;
use cheetah_jump::trajectory::Trajectory;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const SPEC: &str = "\
robot: mini-cheetah-paper
base_seed: 1
seeds_per_task: 1
max_generations: 60
families:
  - motion: front-jump
    dx_m: [0.2, 0.3]
  - motion: right-jump
    dy_m: -0.2
  # No feasible design (leg reach) within 60 generations on seed 1: exercises the failed list.
  - motion: left-jump
    dy_m: 0.8
";
const TASKS: usize = 4;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_jump-library"))
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("jump-lib-build-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str], dirs: &[&Path]) -> Output {
    bin().args(args).args(dirs).output().unwrap()
}

fn ok_json(o: Output) -> serde_json::Value {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

fn build(spec: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let o = bin()
        .args(["build", "--json", "--quiet", "--spec"])
        .arg(spec)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    ok_json(o)
}

fn load_index(dir: &Path) -> Index {
    cheetah_jump::yaml::load(&dir.join("index.yaml")).unwrap()
}

/// The index without what differs from run to run: the wall time of each plan.
fn timeless(mut i: Index) -> Index {
    for e in &mut i.entries {
        e.plan_time_s = None;
    }
    i
}

fn assert_same_library(a: &Path, b: &Path, what: &str) {
    let (ia, ib) = (timeless(load_index(a)), timeless(load_index(b)));
    assert_eq!(ia, ib, "{what}: the indexes differ");
    for e in &ia.entries {
        assert_eq!(
            std::fs::read(a.join(&e.file)).unwrap(),
            std::fs::read(b.join(&e.file)).unwrap(),
            "{what}: {} differs",
            e.file
        );
    }
}

#[test]
fn build_proves_merges_resumes_and_refuses() {
    let dir = temp_dir("all");
    let spec = dir.join("spec.yaml");
    std::fs::write(&spec, SPEC).unwrap();

    // The whole spec: every task in exactly one list, every entry proved within the judge's limits.
    let whole = dir.join("whole");
    let v = build(&spec, &whole, &["--threads", "2"]);
    assert_eq!(v["tasks"], TASKS);
    assert_eq!(v["planned"], TASKS);
    let index = load_index(&whole);
    assert_eq!(index.pending, 0);
    assert_eq!(index.shard, None);
    assert!(!index.robot_hash.is_empty() && !index.builder_version.is_empty());
    let mut names: Vec<&str> = index
        .entries
        .iter()
        .map(|e| e.name.as_str())
        .chain(index.not_landed.iter().map(|n| n.name.as_str()))
        .chain(index.failed.iter().map(|f| f.name.as_str()))
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "front-jump_dx0.200",
            "front-jump_dx0.300",
            "left-jump_dy0.800",
            "right-jump_dy-0.200"
        ]
    );
    assert!(!index.entries.is_empty(), "nothing landed: {index:?}");
    assert_eq!(index.failed.len(), 1);
    assert_eq!(index.failed[0].name, "left-jump_dy0.800");
    let limits = cheetah_jump::judge::LIMITS;
    for e in &index.entries {
        let (err, rot) = (e.touchdown_error_m.unwrap(), e.rotation_error_rad.unwrap());
        assert!(
            err <= limits.position_m && rot <= limits.attitude_rad,
            "{}: {err} m, {rot} rad",
            e.name
        );
        assert!(whole.join(&e.file).is_file());
    }
    for n in &index.not_landed {
        assert!(!n.reason.is_empty(), "{n:?}");
        assert!(
            !whole
                .join(format!("trajectories/{}.traj.json", n.name))
                .exists(),
            "a plan that did not land left its trajectory"
        );
    }
    for w in index.entries.windows(2) {
        assert!(w[0].energy_j <= w[1].energy_j, "not sorted by energy");
    }

    // verify --library: the same judge lands every entry.
    let v = ok_json(run(&["verify", "--json", "--library"], &[&whole]));
    assert_eq!(v["entries"], index.entries.len());
    assert_eq!(v["landed"], index.entries.len(), "{v}");

    // Run again: nothing planned, the very same index.
    let v = build(&spec, &whole, &[]);
    assert_eq!(v["planned"], 0);
    assert_eq!(v["reused"], TASKS);
    assert_eq!(load_index(&whole), index);

    // report: the counts of the index, and the pictures.
    let pics = dir.join("pics");
    let o = bin()
        .args(["report", "--json"])
        .arg(&whole)
        .arg("--out")
        .arg(&pics)
        .output()
        .unwrap();
    let r = ok_json(o);
    assert_eq!(r["tasks"], TASKS);
    assert_eq!(r["landed"], index.entries.len());
    let fj = &r["per_motion"]["front-jump"];
    let fj_entries: Vec<_> = index
        .entries
        .iter()
        .filter(|e| e.name.starts_with("front-jump"))
        .collect();
    assert_eq!(fj["tasks"], 2);
    assert_eq!(fj["landed"], fj_entries.len());
    assert_eq!(r["per_motion"]["left-jump"]["failed"], 1);
    if let Some(lo) = fj_entries.iter().map(|e| e.energy_j).reduce(f64::min) {
        assert_eq!(fj["energy_j_min"].as_f64(), Some(lo));
    }
    for name in ["reach.png", "energy.png"] {
        let img = image::open(pics.join(name)).unwrap();
        assert_eq!(img.width(), 1200, "{name}");
    }
    for name in ["reach.svg", "energy.svg"] {
        let svg = std::fs::read_to_string(pics.join(name)).unwrap();
        assert!(
            svg.contains("front-jump") && svg.contains("</svg>"),
            "{name}"
        );
    }

    export_dat_round_trips(&whole, &index, &dir);

    // Two shards merged equal the unsharded build.
    let (s1, s2) = (dir.join("shard1"), dir.join("shard2"));
    let v1 = build(&spec, &s1, &["--shard", "1/2", "--threads", "1"]);
    let v2 = build(&spec, &s2, &["--shard", "2/2", "--threads", "1"]);
    let (n1, n2) = (v1["tasks"].as_u64().unwrap(), v2["tasks"].as_u64().unwrap());
    assert_eq!(n1 + n2, TASKS as u64);
    assert!(n1.abs_diff(n2) <= 1, "shards of {n1} and {n2} tasks");
    assert_eq!(load_index(&s1).shard.map(|s| (s.k, s.n)), Some((1, 2)));
    let merged = dir.join("merged");
    let m = ok_json(run(&["merge", "--json", "--out"], &[&merged, &s2, &s1]));
    assert_eq!(m["shards"], 2);
    assert_same_library(&whole, &merged, "merged shards");
    // The merged library resumes like the unsharded one: nothing to plan.
    assert_eq!(build(&spec, &merged, &[])["planned"], 0);
    merge_refusals(&dir, &s1, &s2);

    // SIGKILL after the first finished task, then resume: the uninterrupted build's library.
    let killed = dir.join("killed");
    let mut child = bin()
        .args(["build", "--quiet", "--threads", "1", "--spec"])
        .arg(&spec)
        .arg("--out")
        .arg(&killed)
        .spawn()
        .unwrap();
    let records = killed.join("tasks");
    let started = Instant::now();
    let finished = |d: &Path| {
        std::fs::read_dir(d).map_or(0, |r| {
            r.filter_map(Result::ok)
                .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
                .count()
        })
    };
    while finished(&records) == 0 {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the build ended before it was killed"
        );
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "no task finished in 300 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        child.try_wait().unwrap().is_none(),
        "the build ended before it was killed"
    );
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let done_before = finished(&records);
    assert!(
        done_before < TASKS,
        "every task had finished before the kill"
    );
    let v = build(&spec, &killed, &["--threads", "2"]);
    assert_eq!(v["reused"], done_before);
    assert_eq!(v["planned"], TASKS - done_before);
    assert_same_library(&whole, &killed, "killed and resumed");

    corruption_is_refused(&spec, &whole, &index);
    old_index_loads(&whole, &index);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A front jump of the library, exported and imported: the same joints at every 1 ms frame.
fn export_dat_round_trips(lib: &Path, index: &Index, dir: &Path) {
    let Some(e) = index
        .entries
        .iter()
        .find(|e| e.name.starts_with("front-jump"))
    else {
        panic!("no front jump landed: {index:?}");
    };
    let traj = Trajectory::load(&lib.join(&e.file)).unwrap();
    let dat_path = dir.join("front.dat");
    let o = bin()
        .args(["export-dat", "--json", "--trajectory"])
        .arg(lib.join(&e.file))
        .arg("--out")
        .arg(&dat_path)
        .output()
        .unwrap();
    let v = ok_json(o);
    let dat = DatPlan::load(&dat_path).unwrap();
    assert_eq!(v["frames"], dat.len());
    let end_s = traj.frames.last().unwrap().t_s;
    assert_eq!(dat.len(), (end_s / DAT_FRAME_DT_S).round() as usize + 1);
    // The plan's frames are 1, 2 or more ms apart: frame k of the .dat at t = k ms is the plan's
    // frame there, or the linear blend of the two around it.
    let per = (traj.dt_s / DAT_FRAME_DT_S).round() as usize;
    assert!(per >= 1 && ((per as f64) * DAT_FRAME_DT_S - traj.dt_s).abs() < 1e-12);
    // float32 in the file: half an ulp of the value.
    let close =
        |got: f64, want: f64| (got - want).abs() <= f64::from(f32::EPSILON) * want.abs().max(1e-30);
    let mut targets = cheetah_jump::controller::JointTargets::default();
    for k in 0..dat.len() {
        let (i, w) = (k / per, (k % per) as f64 / per as f64);
        let (a, b) = (
            &traj.frames[i],
            &traj.frames[(i + 1).min(traj.frames.len() - 1)],
        );
        let blend = |x: f64, y: f64| x + w * (y - x);
        dat.leg_targets(k, 1.0, &mut targets);
        for leg in 0..4 {
            for j in 1..3 {
                let q = 3 * leg + j;
                let want_q = blend(a.q_rad[q], b.q_rad[q]);
                let want_qd = blend(a.qd_rad_s[q], b.qd_rad_s[q]);
                let want_tau = blend(a.tau_n_m[q], b.tau_n_m[q]);
                assert!(
                    close(targets.q_rad[q], want_q),
                    "frame {k} joint {q}: q {} vs {want_q}",
                    targets.q_rad[q]
                );
                assert!(
                    close(targets.qd_rad_s[q], want_qd),
                    "frame {k} joint {q}: qd {} vs {want_qd}",
                    targets.qd_rad_s[q]
                );
                // The pair's torque is the sum of its legs' (equal), halved on import.
                assert!(
                    (targets.tau_n_m[q] - want_tau).abs()
                        <= 2.0 * f64::from(f32::EPSILON) * want_tau.abs().max(1e-30) + 1e-12,
                    "frame {k} joint {q}: tau {} vs {want_tau}",
                    targets.tau_n_m[q]
                );
            }
            assert_eq!(targets.q_rad[3 * leg], 0.0);
        }
        if w == 0.0 {
            let c = dat.contact(k);
            assert_eq!(
                c[0],
                a.contact[0] || a.contact[1],
                "frame {k}: front contact"
            );
            assert_eq!(
                c[2],
                a.contact[2] || a.contact[3],
                "frame {k}: rear contact"
            );
        }
    }
    // Not a sagittal motion: refused, naming the motion.
    let mut spin = traj.clone();
    spin.task.motion = cheetah_jump::planner::task::MotionKind::LeftJump;
    let spin_path = dir.join("lateral.traj.json");
    spin.save(&spin_path).unwrap();
    let o = bin()
        .args(["export-dat", "--trajectory"])
        .arg(&spin_path)
        .arg("--out")
        .arg(dir.join("lateral.dat"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("left-jump is not a sagittal motion"));
    assert!(!dir.join("lateral.dat").exists());
}

/// Shards of another spec, robot or version, a missing shard and a shard given twice.
fn merge_refusals(dir: &Path, s1: &Path, s2: &Path) {
    let forged = dir.join("forged");
    let refused = |edit: &dyn Fn(&mut Index), want: &str| {
        let _ = std::fs::remove_dir_all(&forged);
        std::fs::create_dir_all(forged.join("trajectories")).unwrap();
        for f in std::fs::read_dir(s2.join("trajectories")).unwrap() {
            let f = f.unwrap().path();
            std::fs::copy(&f, forged.join("trajectories").join(f.file_name().unwrap())).unwrap();
        }
        let mut i = load_index(s2);
        edit(&mut i);
        cheetah_jump::yaml::save(&i, &forged.join("index.yaml")).unwrap();
        let o = run(&["merge", "--out"], &[&dir.join("never"), s1, &forged]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "merged despite {want}");
        assert!(err.contains(want), "{want}: {err}");
        assert!(!dir.join("never").join("index.yaml").exists());
    };
    refused(
        &|i| i.spec_hash = "0123456789abcdef".into(),
        "cannot be merged",
    );
    refused(&|i| i.spec_hash = "0123456789abcdef".into(), "spec_hash");
    refused(
        &|i| i.robot_hash = "0123456789abcdef".into(),
        "another robot",
    );
    refused(
        &|i| i.builder_version = "9.9.9".into(),
        "another builder version",
    );
    refused(&|i| i.shard = None, "not a shard");
    refused(&|i| i.pending = 1, "did not finish");
    let o = run(&["merge", "--out"], &[&dir.join("never"), s1]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("shard(s) 2/2 missing"));
    let o = run(&["merge", "--out"], &[&dir.join("never"), s1, s1]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("given twice"));
}

/// Bad files: the index (garbage, a bad field), an entry's trajectory, a task record.
fn corruption_is_refused(spec: &Path, lib: &Path, index: &Index) {
    let index_path = lib.join("index.yaml");
    let good = std::fs::read(&index_path).unwrap();
    let refused = |what: &str, wants: &[&str]| {
        for cmd in [&["verify", "--library"][..], &["report"]] {
            let o = run(cmd, &[lib]);
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(!o.status.success(), "{what}: {cmd:?} went ahead");
            for w in wants {
                assert!(err.contains(w), "{what}: {cmd:?}: no `{w}` in {err}");
            }
        }
    };
    std::fs::write(&index_path, b"format: [\x01 not yaml").unwrap();
    refused("garbage index", &[&index_path.display().to_string()]);
    let mut bad = index.clone();
    bad.entries[0].energy_j = -1.0;
    cheetah_jump::yaml::save(&bad, &index_path).unwrap();
    refused(
        "negative energy",
        &["index.yaml", "entries[0].energy_j", "must be >= 0"],
    );
    std::fs::write(&index_path, &good).unwrap();

    // A trajectory changed after the build: refused naming the entry, and planned again by build.
    let e = &index.entries[0];
    let path = lib.join(&e.file);
    let bytes = std::fs::read(&path).unwrap();
    let mut changed = bytes.clone();
    let at = changed.len() / 2;
    changed[at] = if changed[at] == b'1' { b'2' } else { b'1' };
    std::fs::write(&path, &changed).unwrap();
    let o = run(&["verify", "--library"], &[lib]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains(&e.name) && err.contains("checksum"),
        "{err}"
    );
    let v = build(spec, lib, &[]);
    assert_eq!(v["planned"], 1);
    assert_eq!(std::fs::read(&path).unwrap(), bytes);
    assert_eq!(timeless(load_index(lib)), timeless(index.clone()));

    // A task record that does not parse, or was made for another generation limit: planned again.
    let record = lib.join(format!("tasks/{}.json", index.failed[0].name));
    let text = std::fs::read_to_string(&record).unwrap();
    std::fs::write(&record, &text[..text.len() / 2]).unwrap();
    assert_eq!(build(spec, lib, &[])["planned"], 1);
    let other = text.replace("\"max_generations\":60", "\"max_generations\":61");
    assert_ne!(other, text);
    std::fs::write(&record, other).unwrap();
    assert_eq!(build(spec, lib, &[])["planned"], 1);
    assert_eq!(timeless(load_index(lib)), timeless(index.clone()));
}

/// An index as written before the build proved its entries and recorded shards: it loads (serde
/// defaults), selects, and its entries count as unproved.
fn old_index_loads(lib: &Path, index: &Index) {
    let index_path = lib.join("index.yaml");
    let good = std::fs::read(&index_path).unwrap();
    let mut v = serde_json::to_value(index).unwrap();
    for k in ["robot_hash", "builder_version", "not_landed", "shard"] {
        v.as_object_mut().unwrap().remove(k);
    }
    for e in v["entries"].as_array_mut().unwrap() {
        e.as_object_mut().unwrap().remove("touchdown_error_m");
        e.as_object_mut().unwrap().remove("rotation_error_rad");
    }
    let text = cheetah_jump::yaml::to_string(&v, &index_path).unwrap();
    assert!(!text.contains("touchdown_error_m") && !text.contains("not_landed"));
    std::fs::write(&index_path, text).unwrap();
    let e = &index.entries[0];
    let o = bin()
        .args(["select", "--json", "--motion", e.motion.name(), "--library"])
        .arg(lib)
        .args(["--dx", &e.dx_m.to_string(), "--dy", &e.dy_m.to_string()])
        .output()
        .unwrap();
    assert_eq!(ok_json(o)["name"], e.name.as_str());
    let r = ok_json(run(&["report", "--json"], &[lib]));
    let unproved: u64 = r["per_motion"]
        .as_object()
        .unwrap()
        .values()
        .map(|c| c["unproved"].as_u64().unwrap())
        .sum();
    assert_eq!(unproved, index.entries.len() as u64);
    assert_eq!(r["landed"], 0);
    std::fs::write(&index_path, &good).unwrap();
}

/// `scripts/slurm/build-library.sbatch` as Slurm runs it (array tasks 1 and 2 of 2, then the merge
/// job), without Slurm: the environment variables are the ones Slurm sets.
#[test]
fn slurm_script_builds_shards_and_merges() {
    let dir = temp_dir("slurm");
    let spec = dir.join("spec.yaml");
    std::fs::write(
        &spec,
        "robot: mini-cheetah-paper\nseeds_per_task: 1\nmax_generations: 60\nfamilies:\n  - motion: front-jump\n    dx_m: 0.2\n  - motion: left-jump\n    dy_m: 0.8\n",
    )
    .unwrap();
    let script =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/slurm/build-library.sbatch");
    let out = dir.join("lib");
    let job = |task: Option<&str>, merge: bool| {
        let mut c = Command::new("bash");
        c.arg(&script)
            .env("JUMP_LIBRARY", env!("CARGO_BIN_EXE_jump-library"))
            .env("SPEC", &spec)
            .env("OUT", &out)
            .env("SLURM_ARRAY_TASK_COUNT", "2")
            .env("SLURM_CPUS_PER_TASK", "1")
            .env_remove("SLURM_ARRAY_JOB_ID")
            .current_dir(&dir);
        if let Some(k) = task {
            c.env("SLURM_ARRAY_TASK_ID", k);
        }
        if merge {
            c.arg("--merge");
        }
        let o = c.output().unwrap();
        assert!(
            o.status.success(),
            "{task:?} merge {merge}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    };
    job(Some("1"), false);
    job(Some("2"), false);
    assert_eq!(
        load_index(&dir.join("lib.shards/2-of-2"))
            .shard
            .map(|s| s.k),
        Some(2)
    );
    job(None, true);
    let merged = load_index(&out);
    assert_eq!(merged.shard, None);
    assert_eq!(
        merged.entries.len() + merged.not_landed.len() + merged.failed.len(),
        2
    );
    assert_eq!(merged.failed.len(), 1);
    let _ = std::fs::remove_dir_all(&dir);
}
