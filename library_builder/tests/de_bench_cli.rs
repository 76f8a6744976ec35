//! `jump-library de-bench` as `scripts/bench` runs it: the planner's DE reaches the known optima
//! of the CEC 2006 problems and Ackley, reports what the SciPy comparison reads, refuses bad flags.
use std::process::Command;

fn de_bench(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_jump-library"))
        .arg("de-bench")
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn de_reaches_the_known_optima_and_reports_json() {
    // The comparison's settings (rand1bin, F 0.7, CR 0.9, 15 per dimension) at its budgets, the
    // first three seeds; both constraint handlings.
    for fitness in ["deb", "priority-sum"] {
        let o = de_bench(&[
            "--problems",
            "g04,g06,g08,g24,ackley-12",
            "--seeds",
            "3",
            "--fitness",
            fitness,
            "--json",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let problems = v["problems"].as_array().unwrap();
        assert_eq!(problems.len(), 5);
        for p in problems {
            let name = p["problem"].as_str().unwrap();
            assert_eq!(p["runs"], 3, "{name}");
            assert_eq!(p["successes"], 3, "{fitness} {name}: {p}");
            let dim = p["dim"].as_u64().unwrap();
            assert_eq!(p["population"].as_u64().unwrap(), 15 * dim);
            let budget =
                p["population"].as_u64().unwrap() * (p["max_generations"].as_u64().unwrap() + 1);
            for s in p["seeds"].as_array().unwrap() {
                let evals = s["evaluations_to_target"].as_u64().unwrap();
                assert!(evals > 0 && evals <= budget, "{name}: {s}");
                assert!(s["best_feasible"].as_bool().unwrap(), "{name}: {s}");
                let err = s["best_f"].as_f64().unwrap() - p["f_opt"].as_f64().unwrap();
                assert!(err <= 1e-4, "{name}: {s}");
                assert!(s["wall_s"].as_f64().unwrap() > 0.0);
            }
            assert_eq!(
                p["g_at_x_opt"].as_array().unwrap().len() as u64,
                p["constraints"].as_u64().unwrap()
            );
        }
    }
}

#[test]
fn a_budget_too_small_fails_and_says_so() {
    // Ten generations of Rosenbrock-12 are nowhere near 1e-4: no success, no evaluation count.
    let o = de_bench(&[
        "--problems",
        "rosenbrock-12",
        "--seeds",
        "2",
        "--generations-12d",
        "10",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let p = &v["problems"][0];
    assert_eq!(p["successes"], 0);
    assert!(p["median_evaluations_to_target"].is_null());
    assert_eq!(p["seeds"][0]["generations"], 10);
}

#[test]
fn bad_flags_are_named() {
    let o = de_bench(&["--problems", "g99"]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--problems") && e.contains("g99"), "{e}");
    let o = de_bench(&["--cr", "1.5"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--cr"));
    let o = de_bench(&["--strategy", "nope"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("nope"));
    let o = de_bench(&["--help"]);
    let h = String::from_utf8_lossy(&o.stdout);
    assert!(
        h.contains("[default: 25]") && h.contains("[default: rand1bin]"),
        "{h}"
    );
}
