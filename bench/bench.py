#!/usr/bin/env python3
"""Every speed comparison of docs/benchmarks.md ("Side by side") in one run, one table, one JSON.

Run through `scripts/bench` (it builds the binaries and makes the virtual environment with SciPy,
NumPy and MuJoCo from PyPI). Sections:

- de: the planner's DE engine (`jump-library de-bench`) against scipy.optimize.differential_evolution
  on the same problems, population, strategy and generation limit (bench/de_scipy.py), 25 seeds;
  the headline is SciPy's median wall time over ours, per problem. With valgrind, also the
  instructions of 99 generations of each on Rastrigin-12 (load-independent).
- sim: cheetah-sim against MuJoCo on the same model and commands (sim/examples/peer_scenarios.rs,
  bench/mujoco_peer.py): stand, a drop from 0.3 m, upstream's mc_flip.dat open loop; each
  setting's error against its own converged reference (the same simulator at a 0.05 ms step)
  beside its speed, in interleaved rounds.
- planner: fitness evaluations per CPU second on one thread, cold `jump-library plan` wall time
  per motion on two threads (median and worst over seeds), the library build (library/quick.yaml)
  on 1 and 2 threads with its peak resident memory.
- controller: `jump-library verify`'s tick compute p50/p99, the LCM round trip p50/p99 over udpm
  (lcm-selfcheck inside scripts/lcm-sandbox), peak resident memory of cheetah-sim and cheetah-jump
  running as nodes.

`--smoke` runs every section at tiny budgets (CI; no timing is asserted, only that every part runs
and its output has the fields the table reads). The load average (1 min) is recorded before and
after every measurement.
"""
import argparse
import datetime
import json
import os
import platform
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, HERE)


def load():
    return round(os.getloadavg()[0], 2)


def median(v):
    return statistics.median(v) if v else None


def span(v):
    return [min(v), max(v)] if v else None


def run_json(cmd, env=None, cwd=None):
    """Runs a command that prints one JSON object (its last line) on stdout."""
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env, cwd=cwd)
    return json.loads(out.stdout.strip().splitlines()[-1])


# Exit codes of `jump-library plan` that still made a plan: 3 no feasible design, 4 refused by
# the checker.
PLAN_EXITS = (0, 3, 4)


def timed(cmd, env=None, ok=(0,)):
    """Runs a command; returns (wall s, CPU s of the child, stdout)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t
    if out.returncode not in ok:
        raise RuntimeError(f"{' '.join(cmd)}: exit {out.returncode}: {out.stderr[-400:]}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, out.stdout


def peak_rss_kib(time_v_file):
    with open(time_v_file) as f:
        m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", f.read())
    return int(m.group(1)) if m else None


# ---------------------------------------------------------------------------------------------
# DE against SciPy


def de_section(a, bins):
    import de_scipy

    common = ["--seeds", str(a.seeds), "--pop-per-dim", "15", "--strategy", "rand1bin",
              "--f", "0.7", "--cr", "0.9", "--target-error", "1e-4",
              "--generations-12d", str(a.de_generations_12d), "--generations-cec", str(a.de_generations_cec)]
    res = {"load_before": load(), "settings": {
        "seeds": a.seeds, "population": "15 x dimension", "strategy": "rand1bin", "F": 0.7, "CR": 0.9,
        "target_error": 1e-4, "generations_12d": a.de_generations_12d,
        "generations_cec": a.de_generations_cec, "threads": 1}}
    import scipy

    res["scipy_version"] = scipy.__version__
    rows = []
    # Problem by problem, ours just before SciPy's, so that both see about the same load.
    for name in de_scipy.PROBLEMS:
        ours = {f: run_json([bins["jump-library"], "de-bench", "--json", "--fitness", f, "--problems", name] + common)
                ["problems"][0] for f in ("deb", "priority-sum")}
        de_scipy.check_same_problems([ours["deb"]])
        row, ps = ours["deb"], ours["priority-sum"]
        sp = de_scipy.run_problem(name, a.seeds, 15, row["max_generations"], 0.7, 0.9, 1e-4, row["f_opt"])
        rows.append({
            "problem": name, "dim": row["dim"], "population": row["population"],
            "max_generations": row["max_generations"], "load": load(),
            "ours_deb": {k: row[k] for k in ("successes", "runs", "median_evaluations_to_target", "median_wall_s")},
            "ours_priority_sum": {k: ps[k] for k in ("successes", "runs", "median_evaluations_to_target", "median_wall_s")},
            "scipy": {k: sp[k] for k in ("successes", "runs", "median_evaluations_to_target", "median_wall_s")},
            "ours_deb_wall_range_s": span([s["wall_s"] for s in row["seeds"]]),
            "scipy_wall_range_s": span([s["wall_s"] for s in sp["seeds"]]),
            "wall_ratio_scipy_over_ours_deb": sp["median_wall_s"] / row["median_wall_s"],
            "wall_ratio_scipy_over_ours_priority_sum": sp["median_wall_s"] / ps["median_wall_s"],
        })
    res["rows"] = rows
    res["load_after"] = load()
    if a.instructions and shutil.which("valgrind"):
        res["instructions"] = de_instructions(bins)
    return res


def callgrind_instructions(cmd):
    """Instructions of a whole process under callgrind (its 'Collected' line)."""
    out = subprocess.run(["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null"] + cmd,
                         capture_output=True, text=True)
    m = re.search(r"Collected : (\d+)", out.stderr)
    if out.returncode != 0 or not m:
        raise RuntimeError(f"callgrind failed on {cmd[0]}: {out.stderr[-400:]}")
    return int(m.group(1))


def de_instructions(bins):
    """Rastrigin-12, seed 1, 100 generations minus 1 generation (neither reaches the target, so
    both run every generation): the instructions of 99 generations of 180 candidates, startup
    and imports cancelled."""
    def ours(g):
        return callgrind_instructions([bins["jump-library"], "de-bench", "--problems", "rastrigin-12",
                                       "--seeds", "1", "--generations-12d", str(g), "--json"])

    def scipy_(g):
        return callgrind_instructions([sys.executable, os.path.join(HERE, "de_scipy.py"),
                                       "--problem", "rastrigin-12", "--generations", str(g)])

    o = ours(100) - ours(1)
    s = scipy_(100) - scipy_(1)
    return {"what": "rastrigin-12, seed 1, instructions of generations 2-100 (99 x 180 candidates)",
            "ours": o, "scipy": s, "ratio_scipy_over_ours": s / o}


# ---------------------------------------------------------------------------------------------
# Simulator against MuJoCo


def sim_section(a, bins, out_dir):
    import mujoco_peer

    model_file = os.path.join(out_dir, "peer-model.json")
    subprocess.run([bins["peer_scenarios"], "--export", model_file], check=True)
    with open(model_file) as f:
        export = json.load(f)
    ref_dt = a.sim_reference_dt
    ours_settings = [("cheetah-sim adaptive 0.5/1 ms (default)", [], 5e-4),
                     ("cheetah-sim RK4 0.5 ms", ["--fixed-step"], 5e-4)]
    mj_settings = [("MuJoCo implicitfast 2 ms (usual)", "implicitfast", 2e-3),
                   ("MuJoCo implicitfast 1 ms", "implicitfast", 1e-3),
                   ("MuJoCo implicitfast 0.5 ms", "implicitfast", 5e-4),
                   ("MuJoCo RK4 0.5 ms", "rk4", 5e-4)]
    res = {"load_before": load(), "reference_dt_s": ref_dt, "scenarios": []}
    import mujoco

    res["mujoco_version"] = mujoco.__version__

    def ours_run(name, extra, dt):
        return run_json([bins["peer_scenarios"], "--scenario", name, "--dt", str(dt)] + extra)

    for name in a.scenarios:
        runs = {}

        def keep(label, r):
            """The first run's samples (the runs are deterministic) and every run's wall time."""
            runs.setdefault(label, dict(r, walls=[]))["walls"].extend(r["wall_s"])

        for _ in range(a.rounds):  # interleaved rounds: both simulators see the same load
            for label, extra, dt in ours_settings:
                keep(label, ours_run(name, extra, dt))
            for label, integrator, dt in mj_settings:
                keep(label, mujoco_peer.run_scenario(export, name, integrator, dt, 1))
        ref_ours = mujoco_peer.metrics(ours_run(name, ["--fixed-step"], ref_dt))
        ref_mj = mujoco_peer.metrics(mujoco_peer.run_scenario(export, name, "implicitfast", ref_dt, 1))
        rows = []
        for label, r in runs.items():
            m = mujoco_peer.metrics(r)
            ref = ref_ours if label.startswith("cheetah-sim") else ref_mj
            speeds = [r["simulated_s"] / w for w in r["walls"]]
            rows.append({"setting": label, "metrics": m,
                         "error": {k: abs(m[k] - ref[k]) for k in m},
                         "x_real_time_median": median(speeds), "x_real_time_range": span(speeds),
                         "finite": r["run"]["finite"]})
        usual = next(r for r in rows if r["setting"].endswith("(usual)"))
        default = next(r for r in rows if r["setting"].endswith("(default)"))
        res["scenarios"].append({
            "scenario": name, "simulated_s": runs[ours_settings[0][0]]["simulated_s"],
            "reference": {"cheetah-sim": ref_ours, "mujoco": ref_mj}, "rows": rows,
            "speed_ratio_default_over_mujoco_usual": default["x_real_time_median"] / usual["x_real_time_median"],
        })
    res["load_after"] = load()
    return res


# ---------------------------------------------------------------------------------------------
# Planner


MOTIONS = {
    "front-jump": ["--dx", "0.3"], "rear-jump": ["--dx", "-0.2"], "left-jump": ["--dy", "0.2"],
    "right-jump": ["--dy", "-0.2"], "yaw-spin": [], "front-flip": [], "back-flip": [],
    "left-flip": [], "right-flip": [],
}


def planner_section(a, bins, out_dir):
    jl = bins["jump-library"]
    res = {"load_before": load(), "robot": "mini-cheetah"}
    one = dict(os.environ, RAYON_NUM_THREADS="1")
    rates = []
    for motion in a.motions:
        traj = os.path.join(out_dir, f"rate-{motion}.traj.json")
        wall, cpu, out = timed([jl, "plan", "--robot", "mini-cheetah", "--motion", motion, "--seed", "1",
                                "--no-refine", "--json", "--out", traj] + MOTIONS[motion] + a.plan_extra,
                                env=one, ok=PLAN_EXITS)
        p = json.loads(out)
        rates.append({"motion": motion, "evaluations": p["total_evaluations"], "cpu_s": cpu,
                      "evaluations_per_cpu_s": p["total_evaluations"] / cpu, "load": load()})
    res["evaluation_rate"] = rates
    plans = []
    for motion in a.motions:
        walls, cpus = [], []
        for seed in range(1, a.plan_seeds + 1):
            traj = os.path.join(out_dir, f"plan-{motion}-{seed}.traj.json")
            cmd = [jl, "plan", "--robot", "mini-cheetah", "--motion", motion, "--seed", str(seed),
                   "--json", "--out", traj] + MOTIONS[motion] + a.plan_extra
            wall, cpu, _ = timed(cmd, ok=PLAN_EXITS)
            walls.append(wall)
            cpus.append(cpu)
        # The CPU seconds (both threads) say what a plan costs whatever the other users do.
        plans.append({"motion": motion, "seeds": a.plan_seeds, "median_s": median(walls),
                      "worst_s": max(walls), "walls_s": walls, "median_cpu_s": median(cpus),
                      "cpus_s": cpus, "load": load()})
    res["cold_plan"] = plans
    if a.library:
        builds = []
        for threads in (1, 2):
            lib = tempfile.mkdtemp(prefix="bench-lib-", dir=out_dir)
            tv = os.path.join(out_dir, f"build-{threads}.time")
            t = time.perf_counter()
            subprocess.run(["/usr/bin/time", "-v", "-o", tv, jl, "build", "--spec",
                            os.path.join(REPO, a.library), "--out", lib, "--threads", str(threads), "--quiet", "--json"],
                           check=True, capture_output=True, text=True)
            builds.append({"threads": threads, "wall_s": time.perf_counter() - t,
                           "peak_rss_kib": peak_rss_kib(tv), "load": load()})
            shutil.rmtree(lib)
        res["library_build"] = {"spec": a.library, "runs": builds,
                                "speed_up_2_over_1": builds[0]["wall_s"] / builds[1]["wall_s"]}
    res["load_after"] = load()
    return res


# ---------------------------------------------------------------------------------------------
# Controller


NODES_SCRIPT = r"""
set -euo pipefail
[ "$(ip -o link show | awk -F': ' '{print $2}')" = lo ] || { echo "not in a private network namespace" >&2; exit 1; }
url='udpm://239.255.76.67:7667?ttl=0'
/usr/bin/time -v -o "$OUT/sim.time" "$BIN/cheetah-sim" --lockstep --robot mini-cheetah --lcm-url "$url" >/dev/null 2>"$OUT/sim.stderr" &
sim=$!
sleep 0.3
/usr/bin/time -v -o "$OUT/node.time" timeout 120 "$BIN/cheetah-jump" --robot mini-cheetah --lcm-url "$url" \
    --trajectory "$TRAJ" --auto-jump --duration "$NODE_S" >/dev/null 2>"$OUT/node.stderr"
kill -INT $(pgrep -P "$sim") 2>/dev/null || kill -INT "$sim" 2>/dev/null || true
wait "$sim" 2>/dev/null || true
"""


def controller_section(a, bins, out_dir):
    jl = bins["jump-library"]
    res = {"load_before": load()}
    traj = os.path.join(out_dir, "controller-front-jump.traj.json")
    # The demo's jump (the smoke run leaves out the refinement: a few seconds).
    timed([jl, "plan", "--robot", "mini-cheetah", "--motion", "front-jump", "--dx", "0.3", "--seed", "1",
           "--json", "--out", traj] + (["--no-refine"] if a.smoke else []))
    ticks = []
    for _ in range(a.rounds):
        v = subprocess.run([jl, "verify", "--robot", "mini-cheetah", "--trajectory", traj, "--json"],
                           capture_output=True, text=True)
        ticks.append(json.loads(v.stdout.strip().splitlines()[-1])["tick_compute_us"])
    res["tick_compute_us"] = {
        "runs": len(ticks),
        "jump_and_landing_p50": span([t["jump_and_landing"]["p50"] for t in ticks]),
        "jump_and_landing_p99": span([t["jump_and_landing"]["p99"] for t in ticks]),
        "all_p50": span([t["p50"] for t in ticks]),
        "all_p99": span([t["p99"] for t in ticks]),
    }
    sandbox = os.path.join(REPO, "scripts", "lcm-sandbox")
    # lcm-selfcheck prints its report as one pretty-printed JSON object.
    lcm = json.loads(subprocess.run([sandbox, bins["lcm-selfcheck"], "--count", str(a.lcm_count), "--json"],
                                    check=True, capture_output=True, text=True).stdout)
    res["lcm_round_trip_us"] = {
        "count_per_type": a.lcm_count, "ok": lcm["ok"],
        "types": {t["type"]: {"p50": t["p50_round_trip_us"], "p99": t["p99_round_trip_us"]} for t in lcm["types"]},
    }
    with open(traj) as f:
        end_s = json.load(f)["phase_times"]["end_s"]
    env = dict(os.environ, OUT=out_dir, BIN=bins["dir"], TRAJ=traj, NODE_S=str(round(4.5 + end_s + 2.5, 3)))
    subprocess.run([sandbox, "bash", "-c", NODES_SCRIPT], check=True, env=env, capture_output=True)
    res["peak_rss_kib"] = {"cheetah-sim": peak_rss_kib(os.path.join(out_dir, "sim.time")),
                           "cheetah-jump": peak_rss_kib(os.path.join(out_dir, "node.time"))}
    res["load_after"] = load()
    return res


# ---------------------------------------------------------------------------------------------
# Table


def fmt(v, spec):
    return "-" if v is None else format(v, spec)


def table(r):
    lines = [f"cheetah-jump benchmarks, {r['date']}, {r['machine']}, load {r['load_start']} -> {r['load_end']}"
             + (" (SMOKE: tiny budgets, figures mean nothing)" if r["smoke"] else "")]
    if "de" in r:
        d = r["de"]
        lines += ["", f"DE against scipy {d['scipy_version']} differential_evolution ({d['settings']['seeds']} seeds, "
                  f"rand1bin F 0.7 CR 0.9, population 15 x dim, target error 1e-4, 1 thread; load "
                  f"{d['load_before']} -> {d['load_after']})",
                  "| problem | success ours deb / priority-sum / SciPy | median evaluations to target ours / SciPy "
                  "| median wall ours / SciPy, ms | SciPy / ours |",
                  "|---|---|---|---|---|"]
        for x in d["rows"]:
            o, p, s = x["ours_deb"], x["ours_priority_sum"], x["scipy"]
            lines.append(f"| {x['problem']} | {o['successes']}/{o['runs']} / {p['successes']}/{p['runs']} / "
                         f"{s['successes']}/{s['runs']} | {fmt(o['median_evaluations_to_target'], '.0f')} / "
                         f"{fmt(s['median_evaluations_to_target'], '.0f')} | {o['median_wall_s'] * 1e3:.2f} / "
                         f"{s['median_wall_s'] * 1e3:.1f} | {x['wall_ratio_scipy_over_ours_deb']:.0f}x |")
        if "instructions" in d:
            i = d["instructions"]
            lines.append(f"instructions ({i['what']}): ours {i['ours'] / 1e6:.1f} M, SciPy {i['scipy'] / 1e6:.1f} M, "
                         f"ratio {i['ratio_scipy_over_ours']:.1f}")
    if "sim" in r:
        s = r["sim"]
        lines += ["", f"Simulator against MuJoCo {s['mujoco_version']} (error against the same simulator at "
                  f"{s['reference_dt_s'] * 1e3:g} ms; load {s['load_before']} -> {s['load_after']})"]
        for sc in s["scenarios"]:
            keys = list(sc["rows"][0]["metrics"].keys())
            lines += [f"{sc['scenario']} ({sc['simulated_s']:g} s simulated): cheetah-sim default / MuJoCo usual "
                      f"speed = {sc['speed_ratio_default_over_mujoco_usual']:.2f}",
                      "| setting | x real time, median (range) | " + " | ".join(f"{k} (error)" for k in keys) + " |",
                      "|---|---|" + "---|" * len(keys)]
            for x in sc["rows"]:
                lo, hi = x["x_real_time_range"]
                lines.append(f"| {x['setting']} | {x['x_real_time_median']:.1f} ({lo:.1f}-{hi:.1f}) | "
                             + " | ".join(f"{x['metrics'][k]:.4f} ({x['error'][k]:.1e})" for k in keys) + " |")
    if "planner" in r:
        p = r["planner"]
        lines += ["", f"Planner (mini-cheetah; load {p['load_before']} -> {p['load_after']})",
                  "| motion | evaluations per CPU s, 1 thread, seed 1, no refinement | cold plan median / worst, s (2 threads) "
                  "| cold plan CPU s, median |",
                  "|---|---|---|---|"]
        for e, c in zip(p["evaluation_rate"], p["cold_plan"]):
            lines.append(f"| {e['motion']} | {e['evaluations_per_cpu_s']:.0f} | {c['median_s']:.2f} / {c['worst_s']:.2f} "
                         f"| {fmt(c.get('median_cpu_s'), '.2f')} |")
        if "library_build" in p:
            b = p["library_build"]
            lines.append(f"library build {b['spec']}: " + ", ".join(
                f"{x['threads']} thread(s) {x['wall_s']:.1f} s (peak RSS {x['peak_rss_kib'] / 1024:.0f} MiB)" for x in b["runs"])
                + f"; speed-up {b['speed_up_2_over_1']:.2f}")
    if "controller" in r:
        c = r["controller"]
        t = c["tick_compute_us"]
        def rng(v):
            return f"{v[0]:.1f}-{v[1]:.1f}"

        lines += ["", f"Controller (load {c['load_before']} -> {c['load_after']})",
                  f"tick compute, range over {t['runs']} verify runs: jump and landing p50 {rng(t['jump_and_landing_p50'])} us, "
                  f"p99 {rng(t['jump_and_landing_p99'])} us; all ticks p50 {rng(t['all_p50'])} us, p99 {rng(t['all_p99'])} us"]
        lc = c["lcm_round_trip_us"]["types"]
        for k in ("leg_control_command_lcmt", "leg_control_data_lcmt"):
            if k in lc:
                lines.append(f"LCM round trip {k}: p50 {lc[k]['p50']:.0f} us, p99 {lc[k]['p99']:.0f} us")
        rss = c["peak_rss_kib"]
        lines.append("peak RSS: " + ", ".join(f"{k} {fmt(v and v / 1024, '.1f')} MiB" for k, v in rss.items()))
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", required=True, help="directory of the release binaries (examples/ beneath it)")
    ap.add_argument("--out", default=os.path.join(REPO, "out", "bench"), help="output directory (default out/bench)")
    ap.add_argument("--smoke", action="store_true", help="tiny budgets: check that every part runs (CI)")
    ap.add_argument("--sections", default="de,sim,planner,controller", help="comma-separated (default all)")
    ap.add_argument("--json", action="store_true", help="print the result as one JSON object instead of the table")
    a = ap.parse_args()
    sections = a.sections.split(",")
    for s in sections:
        if s not in ("de", "sim", "planner", "controller"):
            ap.error(f"--sections: unknown section `{s}` (expected de, sim, planner, controller)")
    # Budgets: full and smoke.
    a.seeds, a.de_generations_12d, a.de_generations_cec = (2, 30, 30) if a.smoke else (25, 2000, 1000)
    a.instructions = not a.smoke
    a.scenarios = ["stand", "drop", "flip"]
    a.rounds = 1 if a.smoke else 5
    a.sim_reference_dt = 2.5e-4 if a.smoke else 5e-5
    a.motions = ["front-jump"] if a.smoke else list(MOTIONS)
    a.plan_seeds = 1 if a.smoke else 3
    a.plan_extra = ["--generations", "5"] if a.smoke else []
    a.library = None if a.smoke else "library/quick.yaml"
    a.lcm_count = 20 if a.smoke else 500
    bins = {"dir": a.bin}
    for name in ("jump-library", "cheetah-sim", "cheetah-jump", "lcm-selfcheck"):
        bins[name] = os.path.join(a.bin, name)
    bins["peer_scenarios"] = os.path.join(a.bin, "examples", "peer_scenarios")
    for name, path in bins.items():
        if name != "dir" and not os.access(path, os.X_OK):
            raise SystemExit(f"bench: {path} is missing (build first: scripts/bench builds it)")
    os.makedirs(a.out, exist_ok=True)
    work = tempfile.mkdtemp(prefix="run-", dir=a.out)
    try:
        cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), platform.machine())
    except OSError:
        cpu = platform.machine()
    r = {"date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
         "machine": f"{os.cpu_count()} cores, {cpu}", "python": platform.python_version(),
         "smoke": a.smoke, "load_start": load()}
    def save():
        """result.json and result.md as they stand (after every section: a long run that fails
        late keeps what it measured)."""
        r["load_end"] = load()
        for name, text in (("result.json", json.dumps(r)), ("result.md", table(r))):
            tmp = os.path.join(a.out, name + ".tmp")
            with open(tmp, "w") as f:
                f.write(text + "\n")
            os.replace(tmp, os.path.join(a.out, name))

    sections_run = {"de": lambda: de_section(a, bins), "sim": lambda: sim_section(a, bins, work),
                    "planner": lambda: planner_section(a, bins, work),
                    "controller": lambda: controller_section(a, bins, work)}
    try:
        for name in ("de", "sim", "planner", "controller"):
            if name in sections:
                r[name] = sections_run[name]()
                save()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(json.dumps(r) if a.json else table(r))


if __name__ == "__main__":
    main()
