//! `jump-library plan` as a user runs it: JSON output, the trajectory file, refusals.
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_jump-library"))
}

#[test]
fn yaw_spin_plans_writes_the_file_and_reports_json() {
    let dir = std::env::temp_dir().join(format!("jump-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("spin.json");
    let hist = dir.join("spin.csv");
    let o = bin()
        .args([
            "plan", "--motion", "yaw-spin", "--seed", "1", "--json", "--out",
        ])
        .arg(&out)
        .arg("--history")
        .arg(&hist)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["feasible"], true);
    assert_eq!(v["checker_passed"], true);
    assert!(v["energy_j"].as_f64().unwrap() > 0.0);
    assert!(
        v["evaluations_to_first_feasible"].as_u64().unwrap() <= v["evaluations"].as_u64().unwrap()
    );
    let t = cheetah_jump::trajectory::Trajectory::load(&out).unwrap();
    assert_eq!(
        t.task.motion,
        cheetah_jump::planner::task::MotionKind::YawSpin
    );
    let csv = std::fs::read_to_string(&hist).unwrap();
    assert!(csv.starts_with("generation,evaluations,best_fitness"));
    assert!(csv.lines().count() >= 2);
}

#[test]
fn invalid_task_is_refused_naming_the_flag() {
    let o = bin()
        .args(["plan", "--motion", "front-jump", "--dx", "-0.3"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--dx") && err.contains("dx_m"), "{err}");
    let o = bin().args(["plan", "--motion", "hop"]).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown motion"));
    let o = bin()
        .args(["plan", "--motion", "front-jump", "--dx", "NaN"])
        .output()
        .unwrap();
    assert!(!o.status.success());
}

#[test]
fn infeasible_task_exits_nonzero_naming_the_level() {
    // Two generations of a small population cannot find a back flip.
    let o = bin()
        .args([
            "plan",
            "--motion",
            "back-flip",
            "--population",
            "8",
            "--generations",
            "2",
            "--out",
        ])
        .arg(std::env::temp_dir().join("never-written.json"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(3));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("stopped at level") && err.contains("worst excess"),
        "{err}"
    );
}

#[test]
fn task_file_in_yaml_is_read_and_bad_fields_are_named() {
    let dir = std::env::temp_dir().join(format!("jump-cli-task-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let task = dir.join("spin.yaml");
    std::fs::write(&task, "motion: yaw-spin\nrotation_deg: 90\n").unwrap();
    let o = bin()
        .args(["plan", "--json", "--task"])
        .arg(&task)
        .arg("--out")
        .arg(dir.join("t.json"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let t = cheetah_jump::trajectory::Trajectory::load(&dir.join("t.json")).unwrap();
    assert_eq!(t.task.rotation_deg, 90.0);
    std::fs::write(&task, "motion: yaw-spin\ndx_m: 0.2\n").unwrap();
    let o = bin().args(["plan", "--task"]).arg(&task).output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("dx_m") && err.contains("spin.yaml"), "{err}");
}

#[test]
fn out_of_range_budgets_and_populations_are_refused_naming_the_flag() {
    for (args, flag, range) in [
        (
            &["--time-budget", "nan"][..],
            "--time-budget",
            "(0, 86400] s",
        ),
        (&["--time-budget", "inf"], "--time-budget", "(0, 86400] s"),
        (&["--time-budget", "1e30"], "--time-budget", "(0, 86400] s"),
        (&["--time-budget", "-1"], "--time-budget", "(0, 86400] s"),
        (&["--population", "0"], "--population", "4..=10000"),
        (&["--population", "1000000000"], "--population", "4..=10000"),
        (&["--seeds", "0"], "--seeds", "1..=10000"),
        (&["--start-height", "nan"], "--start-height", "finite"),
        (&["--friction", "nan"], "--friction", "[0.1, 2]"),
        (&["--friction", "1e30"], "--friction", "[0.1, 2]"),
    ] {
        let o = bin()
            .args(["plan", "--motion", "front-jump", "--dx", "0.3"])
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        // Exit 2: clap's usage error, before anything is planned (not 101, a panic).
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(flag) && err.contains(range), "{args:?}: {err}");
    }
}

#[test]
fn plot_refuses_a_frame_rate_out_of_range_naming_the_flag() {
    for fps in ["nan", "0", "-1", "1e30"] {
        let o = bin()
            .args([
                "plot",
                "--out",
                "unused",
                "--fps",
                fps,
                "--trajectory",
                "none.json",
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{fps}: {err}");
        assert!(
            err.contains("--fps") && err.contains("(0, 100] Hz"),
            "{fps}: {err}"
        );
    }
}

/// The `--help` of `jump-library SUBCOMMAND`.
fn help(sub: &str) -> String {
    let o = bin().args([sub, "--help"]).output().unwrap();
    assert!(o.status.success(), "{sub} --help");
    String::from_utf8(o.stdout).unwrap()
}

/// The help paragraph of `flag` in a `--help` text: its line and the indented lines after it.
fn flag_help<'a>(help: &'a str, flag: &str) -> Vec<&'a str> {
    let mut lines = help
        .lines()
        .skip_while(|l| !l.trim_start().starts_with(flag));
    let first = lines
        .next()
        .unwrap_or_else(|| panic!("no {flag} in\n{help}"));
    std::iter::once(first)
        .chain(lines.take_while(|l| l.starts_with("          ")))
        .collect()
}

#[test]
fn every_subcommand_lists_its_exit_statuses() {
    let subs = [
        "plan",
        "build",
        "merge",
        "report",
        "export-dat",
        "select",
        "verify",
        "survey",
        "judge",
        "plot",
        "de-bench",
    ];
    for sub in subs {
        let h = help(sub);
        for line in [
            "Exit status:",
            "  0  success",
            "  1  error",
            "  2  usage error",
        ] {
            assert!(h.contains(line), "{sub} --help lacks `{line}`:\n{h}");
        }
    }
    assert!(help("plan").contains("  3  no feasible trajectory"));
    assert!(help("plan").contains("  4  the independent checker"));
    assert!(help("verify").contains("  5  the plan does not land"));
    assert!(help("select").contains("  6  no library entry"));
    assert!(!help("select").contains("  3  "));
}

#[test]
fn plan_and_select_share_the_task_flags_and_their_help() {
    let (plan, select) = (help("plan"), help("select"));
    for flag in [
        "--motion",
        "--dx",
        "--dy",
        "--dz",
        "--rotation",
        "--ground-obstacle",
        "--aerial-obstacle",
    ] {
        assert_eq!(flag_help(&plan, flag), flag_help(&select, flag), "{flag}");
    }
    // A request names no takeoff, friction or task file.
    for flag in ["--takeoff <FEET>", "--friction <MU>", "--task <FILE>"] {
        assert!(plan.contains(flag) && !select.contains(flag), "{flag}");
    }
    // --motion is required by select (clap's usage error), not by plan (--task FILE will do).
    let o = bin()
        .args(["select", "--library", "none"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
}

/// Refinement keeps the start feet where the stand leaves them: the crouch cannot move a foot, so
/// neither the plan nor an aimed design may move them. `mini-cheetah`'s seed-3 left jump is refined
/// (it is written aimed, after a warm-started DE) and both its written plan and the unrefined one
/// have their foot offsets at zero.
#[test]
fn refinement_keeps_the_start_feet_where_the_stand_leaves_them() {
    let dir = std::env::temp_dir().join(format!("jump-cli-feet-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let plan = |extra: &[&str], name: &str| {
        let out = dir.join(name);
        let o = bin()
            .args([
                "plan",
                "--motion",
                "left-jump",
                "--dy",
                "0.2",
                "--robot",
                "mini-cheetah",
                "--seed",
                "3",
                "--json",
                "--out",
            ])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        cheetah_jump::trajectory::Trajectory::load(&out).unwrap()
    };
    let refined = plan(&[], "refined.json");
    let unrefined = plan(&["--no-refine"], "unrefined.json");
    let aim = refined.aim.expect("the written plan is an aimed one");
    assert!(aim.travel_m != 0.0 || aim.rotation_rad != 0.0, "{aim:?}");
    let feet = |t: &cheetah_jump::trajectory::Trajectory| -> Vec<f64> {
        t.design_names
            .iter()
            .zip(&t.design)
            .filter(|(n, _)| n.starts_with("foot_offset"))
            .map(|(_, v)| *v)
            .collect()
    };
    assert_eq!(feet(&refined), [0.0, 0.0]);
    assert_eq!(feet(&unrefined), [0.0, 0.0]);
    assert!(
        refined.design != unrefined.design,
        "the refinement changed nothing"
    );
    std::fs::remove_dir_all(dir).unwrap();
}
