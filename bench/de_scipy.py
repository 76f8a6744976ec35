"""The DE test problems of `jump-library de-bench` for scipy.optimize.differential_evolution.

The problems are the ones of library_builder/src/de_bench.rs (Rastrigin, Rosenbrock, Ackley in 12-D;
CEC 2006 g04, g06, g08, g24). `check_same_problems` compares the objective and constraint values
here with the ones `jump-library de-bench --json` reports at the published optimal points, so a
typo on either side stops the comparison instead of comparing two different problems.

SciPy runs with the same population (`popsize` per dimension), strategy (rand1bin), constant F
(`mutation`, no dithering), CR (`recombination`), generation limit (`maxiter`) and a Latin-hypercube
start as the project's DE; `updating='deferred'` (synchronous generations, like the project's),
`polish=False` (no local search after DE), `tol=0, atol=0` (no early stop on the population's
spread), one worker. Constraints go in as one `NonlinearConstraint(g, -inf, 0)`: SciPy's
feasibility rules (Lampinen's). A run stops at the first generation whose best member is feasible
and within the target error (the callback), as the project's run does.
"""
import math
import time

import numpy as np

TWO_PI = 2.0 * math.pi


def rastrigin(x):
    return 10.0 * x.size + float(np.sum(x * x - 10.0 * np.cos(TWO_PI * x)))


def rosenbrock(x):
    return float(np.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2))


def ackley(x):
    n = x.size
    return float(
        -20.0 * np.exp(-0.2 * np.sqrt(np.sum(x * x) / n))
        - np.exp(np.sum(np.cos(TWO_PI * x)) / n)
        + 20.0
        + math.e
    )


def g04(x):
    return 5.3578547 * x[2] ** 2 + 0.8356891 * x[0] * x[4] + 37.293239 * x[0] - 40792.141


def g04_g(x):
    u = 85.334407 + 0.0056858 * x[1] * x[4] + 0.0006262 * x[0] * x[3] - 0.0022053 * x[2] * x[4]
    v = 80.51249 + 0.0071317 * x[1] * x[4] + 0.0029955 * x[0] * x[1] + 0.0021813 * x[2] ** 2
    w = 9.300961 + 0.0047026 * x[2] * x[4] + 0.0012547 * x[0] * x[2] + 0.0019085 * x[2] * x[3]
    return np.array([u - 92.0, -u, v - 110.0, -v + 90.0, w - 25.0, -w + 20.0])


def g06(x):
    return (x[0] - 10.0) ** 3 + (x[1] - 20.0) ** 3


def g06_g(x):
    return np.array([
        -((x[0] - 5.0) ** 2) - (x[1] - 5.0) ** 2 + 100.0,
        (x[0] - 6.0) ** 2 + (x[1] - 5.0) ** 2 - 82.81,
    ])


def g08(x):
    return -(math.sin(TWO_PI * x[0]) ** 3) * math.sin(TWO_PI * x[1]) / (x[0] ** 3 * (x[0] + x[1]))


def g08_g(x):
    return np.array([x[0] ** 2 - x[1] + 1.0, 1.0 - x[0] + (x[1] - 4.0) ** 2])


def g24(x):
    return -x[0] - x[1]


def g24_g(x):
    a = x[0]
    return np.array([
        -2.0 * a ** 4 + 8.0 * a ** 3 - 8.0 * a ** 2 + x[1] - 2.0,
        -4.0 * a ** 4 + 32.0 * a ** 3 - 88.0 * a ** 2 + 96.0 * a + x[1] - 36.0,
    ])


# name: (objective, constraints or None, bounds)
PROBLEMS = {
    "rastrigin-12": (rastrigin, None, [(-5.12, 5.12)] * 12),
    "rosenbrock-12": (rosenbrock, None, [(-5.0, 10.0)] * 12),
    "ackley-12": (ackley, None, [(-32.768, 32.768)] * 12),
    "g04": (g04, g04_g, [(78, 102), (33, 45), (27, 45), (27, 45), (27, 45)]),
    "g06": (g06, g06_g, [(13, 100), (0, 100)]),
    "g08": (g08, g08_g, [(0, 10), (0, 10)]),
    "g24": (g24, g24_g, [(0, 3), (0, 4)]),
}


def check_same_problems(rust_rows):
    """Objective and constraints here against the Rust side's at the published optima."""
    for row in rust_rows:
        f, g, bounds = PROBLEMS[row["problem"]]
        x = np.array(row["x_opt"], dtype=float)
        if len(bounds) != row["dim"]:
            raise SystemExit(f"de_scipy: {row['problem']}: dimension {len(bounds)} here, {row['dim']} in jump-library")
        fx = f(x)
        if abs(fx - row["f_at_x_opt"]) > 1e-9 * max(1.0, abs(fx)):
            raise SystemExit(f"de_scipy: {row['problem']}: f(x*) = {fx!r} here, {row['f_at_x_opt']!r} in jump-library")
        gx = g(x) if g is not None else np.zeros(0)
        if gx.size != len(row["g_at_x_opt"]) or np.any(np.abs(gx - np.array(row["g_at_x_opt"])) > 1e-9 * np.maximum(1.0, np.abs(gx))):
            raise SystemExit(f"de_scipy: {row['problem']}: g(x*) = {gx} here, {row['g_at_x_opt']} in jump-library")


def run_problem(name, seeds, pop_per_dim, max_generations, f_weight, cr, target_error, f_opt):
    from scipy.optimize import NonlinearConstraint, differential_evolution

    f, g, bounds = PROBLEMS[name]
    dim = len(bounds)
    population = pop_per_dim * dim
    constraints = () if g is None else (NonlinearConstraint(g, -np.inf, 0.0),)
    rows = []
    for seed in range(1, seeds + 1):
        state = {"generation": 0, "hit": None}

        def reached(x):
            if g is not None and np.any(g(x) > 0.0):
                return False
            return f(x) - f_opt <= target_error

        def callback(intermediate_result):
            state["generation"] += 1
            if reached(intermediate_result.x):
                state["hit"] = state["generation"]
                return True
            return False

        t = time.perf_counter()
        r = differential_evolution(
            f, bounds, strategy="rand1bin", maxiter=max_generations, popsize=pop_per_dim,
            tol=0.0, atol=0.0, mutation=f_weight, recombination=cr, rng=seed, callback=callback,
            disp=False, polish=False, init="latinhypercube", updating="deferred", workers=1,
            constraints=constraints,
        )
        wall = time.perf_counter() - t
        hit = state["hit"]
        feasible = g is None or bool(np.all(g(r.x) <= 0.0))
        rows.append({
            "seed": seed,
            "success": hit is not None,
            "evaluations_to_target": None if hit is None else (hit + 1) * population,
            "generations": state["generation"],
            "wall_s": wall,
            "best_f": float(f(r.x)),
            "best_feasible": feasible,
        })
    evals = sorted(s["evaluations_to_target"] for s in rows if s["success"])
    walls = sorted(s["wall_s"] for s in rows)
    return {
        "problem": name,
        "dim": dim,
        "population": population,
        "max_generations": max_generations,
        "successes": sum(1 for s in rows if s["success"]),
        "runs": len(rows),
        "median_evaluations_to_target": float(np.median(evals)) if evals else None,
        "median_wall_s": float(np.median(walls)),
        "seeds": rows,
    }


def main():
    """One SciPy run (seed 1) at a fixed generation limit, nothing printed: what callgrind counts."""
    import argparse

    ap = argparse.ArgumentParser(description="One scipy differential_evolution run of a de-bench problem (for instruction counts).")
    ap.add_argument("--problem", required=True, choices=sorted(PROBLEMS))
    ap.add_argument("--generations", type=int, required=True, help="generation limit (maxiter)")
    a = ap.parse_args()
    # The target error of -1 is never reached: every generation runs.
    run_problem(a.problem, 1, 15, a.generations, 0.7, 0.9, -1.0, 0.0)


if __name__ == "__main__":
    main()
