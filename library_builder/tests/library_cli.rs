//! `jump-library build` and `select` as a user runs them: a two-task build with a JSON summary,
//! a resumed build, selection in text and JSON, and the refusals (no entry, no library, bad spec).
use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_jump-library"))
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("jump-lib-cli-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn build_then_select() {
    let dir = temp_dir("build");
    let spec = dir.join("spec.yaml");
    std::fs::write(
        &spec,
        "robot: mini-cheetah-paper\nseeds_per_task: 1\nmax_generations: 60\nfamilies:\n  - motion: front-jump\n    dx_m: [0.2, 0.3]\n",
    )
    .unwrap();
    let lib = dir.join("lib");
    let run = |extra: &[&str]| {
        let o = bin()
            .arg("build")
            .arg("--spec")
            .arg(&spec)
            .arg("--out")
            .arg(&lib)
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()
    };
    let v = run(&["--json", "--threads", "2"]);
    assert_eq!(v["tasks"], 2);
    // Both plans land on seed 1 (the selection below needs both entries).
    assert_eq!(v["landed"], 2, "{v}");
    assert_eq!(v["planned"], 2);
    assert_eq!(v["per_motion"]["front-jump"]["landed"], 2);
    let v = run(&["--json", "--quiet"]);
    assert_eq!(v["planned"], 0);
    assert_eq!(v["reused"], 2);

    let o = bin()
        .args([
            "select",
            "--motion",
            "front-jump",
            "--dx",
            "0.27",
            "--json",
            "--library",
        ])
        .arg(&lib)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["name"], "front-jump_dx0.300");
    assert!((v["distance"].as_f64().unwrap() - 0.03 / 0.1).abs() < 1e-9);
    let file = PathBuf::from(v["file"].as_str().unwrap());
    assert!(cheetah_jump::trajectory::Trajectory::load(&file).is_ok());

    let o = bin()
        .args(["select", "--motion", "back-flip", "--library"])
        .arg(&lib)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(6));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no entry for back-flip"));

    // A request no plan could have been made for is refused, naming the flag, before selection.
    for (args, flag) in [
        (&["--motion", "yaw-spin", "--dx", "1e308"][..], "--dx"),
        (&["--motion", "front-jump", "--dx", "-5"], "--dx"),
        (
            &["--motion", "front-jump", "--dx", "0.3", "--dz", "1e30"],
            "--dz",
        ),
        (&["--motion", "yaw-spin", "--rotation", "inf"], "--rotation"),
        (
            &[
                "--motion",
                "front-jump",
                "--dx",
                "0.5",
                "--ground-obstacle",
                "start=nan,end=0.3,height=0.1",
            ],
            "--ground-obstacle",
        ),
    ] {
        let o = bin()
            .arg("select")
            .args(args)
            .arg("--library")
            .arg(&lib)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success(),
            "{args:?} was answered: {}",
            String::from_utf8_lossy(&o.stdout)
        );
        assert!(
            err.contains(flag) && !err.contains("no entry") && !err.contains("clears"),
            "{args:?}: not a validation error: {err}"
        );
    }
    checked_on_use(&lib);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `select --motion front-jump --dx 0.27` on the two-jump library `lib` (0.2 and 0.3 m): the
/// chosen entry's file is checked against the index before it is handed out.
fn checked_on_use(lib: &std::path::Path) {
    use cheetah_jump::library::Index;
    let index_path = lib.join("index.yaml");
    let original: Index = cheetah_jump::yaml::load(&index_path).unwrap();
    let select = || {
        bin()
            .args([
                "select",
                "--motion",
                "front-jump",
                "--dx",
                "0.27",
                "--library",
            ])
            .arg(lib)
            .output()
            .unwrap()
    };
    let refused = |what: &str| {
        let o = select();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success(),
            "{what}: handed out: {}",
            String::from_utf8_lossy(&o.stdout)
        );
        err.to_string()
    };
    assert!(select().status.success());
    let near = original
        .entries
        .iter()
        .find(|e| e.name == "front-jump_dx0.300")
        .unwrap();
    let other = original
        .entries
        .iter()
        .find(|e| e.name != near.name)
        .unwrap();
    let near_file = lib.join(&near.file);
    let near_bytes = std::fs::read(&near_file).unwrap();
    // The file replaced by random bytes.
    std::fs::write(
        &near_file,
        (0..5000)
            .map(|i| (i * 7919 % 251) as u8)
            .collect::<Vec<_>>(),
    )
    .unwrap();
    let err = refused("random bytes");
    assert!(
        err.contains("checksum") && err.contains("front-jump_dx0.300"),
        "{err}"
    );
    // The file replaced by another entry's (a valid trajectory of another task).
    std::fs::copy(lib.join(&other.file), &near_file).unwrap();
    assert!(refused("another entry's file").contains("checksum"));
    // The same, with an index that recorded no checksum: the file's own task gives it away.
    let mut no_sums = original.clone();
    no_sums.entries.iter_mut().for_each(|e| e.checksum = None);
    cheetah_jump::yaml::save(&no_sums, &index_path).unwrap();
    let err = refused("another entry's file, no checksum");
    assert!(err.contains("dx_m"), "{err}");
    // The right file, with the entry relabelled to another target in the index.
    std::fs::write(&near_file, &near_bytes).unwrap();
    let mut relabelled = no_sums.clone();
    relabelled
        .entries
        .iter_mut()
        .filter(|e| e.name == near.name)
        .for_each(|e| e.dx_m = 0.27);
    cheetah_jump::yaml::save(&relabelled, &index_path).unwrap();
    assert!(refused("relabelled entry").contains("dx_m"));
    // The right file, with an aim in the index that the file does not hold (planning between
    // entries aims by the index's aims).
    let mut misaimed = no_sums.clone();
    misaimed
        .entries
        .iter_mut()
        .filter(|e| e.name == near.name)
        .for_each(|e| {
            let mut aim = e.aim.unwrap_or_default();
            aim.rotation_rad += 0.1;
            e.aim = Some(aim);
        });
    cheetah_jump::yaml::save(&misaimed, &index_path).unwrap();
    let err = refused("another aim");
    assert!(
        err.contains("aim") && err.contains("front-jump_dx0.300"),
        "{err}"
    );
    cheetah_jump::yaml::save(&original, &index_path).unwrap();
    assert!(select().status.success());
}

#[test]
fn refusals_name_what_is_wrong() {
    let dir = temp_dir("refuse");
    let o = bin()
        .args(["select", "--motion", "yaw-spin", "--library"])
        .arg(dir.join("nowhere"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no library here"));

    let spec = dir.join("bad.yaml");
    std::fs::write(
        &spec,
        "robot: mini-cheetah-paper\nfamilies:\n  - motion: front-jump\n    dx_m: {from: 0.1, to: 0.5, step: 0}\n",
    )
    .unwrap();
    let o = bin()
        .arg("build")
        .arg("--spec")
        .arg(&spec)
        .arg("--out")
        .arg(dir.join("lib"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("bad.yaml") && err.contains("families[0].dx_m.step"),
        "{err}"
    );

    let o = bin()
        .args(["build", "--dry-run", "--json", "--out", "unused", "--spec"])
        .arg(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../library/quick.yaml"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["tasks"], 20);
    std::fs::remove_dir_all(&dir).unwrap();
}
