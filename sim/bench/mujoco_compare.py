#!/usr/bin/env python3
"""Speed comparison of cheetah-sim with MuJoCo on the same stand task, in the same run.

MuJoCo steps the Mini Cheetah of `pybullet_data` (mini_cheetah/mini_cheetah.urdf), loaded through
MuJoCo's URDF compiler. The meshes are replaced by the contact geometry cheetah-sim uses: a sphere
at each toe (the URDF's own 15 mm toe spheres), a sphere at each knee and a box for the trunk, all
colliding with the floor only. The task is cheetah-sim's `--bench` task: stand on flat ground
under joint PD (Kp 80 N m/rad, Kd 2 N m s/rad, per-joint torque clamp 17/17/26 N m, reflected
rotor inertia as armature) with the command set every 1 ms control period, for --duration
simulated seconds. Physics step 0.5 ms, RK4, like cheetah-sim (--integrator and --timestep to
change it).

Then, unless --no-ours, it runs `cheetah-sim --bench --rate 1000 --duration D --json` (with
`--fixed-step` when --ours-fixed-step is given: RK4 at 0.5 ms; without it cheetah-sim's default
adaptive step, 1 ms steps with implicit joint losses where stable) and prints both real-time factors (simulated s per wall s) and their ratio. Needs the Python packages
`mujoco` and `pybullet` (for pybullet_data), from PyPI; the CI does not run it. See
docs/benchmarks.md.
"""
import argparse
import json
import os
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

# Joint order of the URDF: per leg ab/ad, hip, knee; legs FR, FL, HR, HL like the project.
LEGS = ["fr", "fl", "hr", "hl"]
STAND_Q_RAD = [0.0, -0.8, 1.6]  # robots/mini-cheetah.yaml stand_q_rad (upstream sign convention)
KP_N_M_PER_RAD = 80.0
KD_N_M_S_PER_RAD = 2.0
TAU_MAX_N_M = [17.0, 17.0, 26.0]
GEAR = [6.0, 6.0, 9.33]
ROTOR_SPIN_INERTIA_KG_M2 = 63.0e-6
FRICTION = 0.5  # cheetah-sim's flat world


def load_model(urdf_path, timestep_s, integrator):
    import mujoco

    tree = ET.parse(urdf_path)
    robot = tree.getroot()
    # Strip meshes: the comparison is about dynamics and point contact, not mesh collision.
    for link in robot.findall("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                if el.find("geometry/mesh") is not None or tag == "visual":
                    link.remove(el)
    ext = ET.SubElement(robot, "mujoco")
    ET.SubElement(ext, "compiler", {"discardvisual": "true", "fusestatic": "false", "balanceinertia": "true"})
    spec = mujoco.MjSpec.from_string(ET.tostring(robot, encoding="unicode"))
    spec.option.timestep = timestep_s
    spec.option.integrator = {
        "rk4": mujoco.mjtIntegrator.mjINT_RK4,
        "euler": mujoco.mjtIntegrator.mjINT_EULER,
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    }[integrator]
    world = spec.worldbody
    floor = world.add_geom()
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [0, 0, 0.05]
    floor.friction = [FRICTION, 0.005, 0.0001]
    floor.contype = 1
    floor.conaffinity = 0
    trunk = world.first_body()
    trunk.add_freejoint()
    body_geom = trunk.add_geom()
    body_geom.type = mujoco.mjtGeom.mjGEOM_BOX
    body_geom.size = [0.19, 0.07, 0.05]  # half of upstream's 0.38 x 0.14 x 0.10 m trunk box
    for g in spec.geoms:
        if g is not floor:
            g.contype = 0
            g.conaffinity = 1
            g.friction = [FRICTION, 0.005, 0.0001]
    for leg in LEGS:
        knee = spec.body(f"shank_{leg}")
        s = knee.add_geom()
        s.type = mujoco.mjtGeom.mjGEOM_SPHERE
        s.size = [0.01, 0, 0]
        s.mass = 0.0
        s.contype = 0
        s.conaffinity = 1
    names = []
    for leg in LEGS:
        names += [
            f"torso_to_abduct_{leg}_j",
            f"abduct_{leg}_to_thigh_{leg}_j",
            f"thigh_{leg}_to_knee_{leg}_j",
        ]
    for k, name in enumerate(names):
        j = k % 3
        joint = spec.joint(name)
        joint.armature = GEAR[j] ** 2 * ROTOR_SPIN_INERTIA_KG_M2
        act = spec.add_actuator()
        act.name = name + "_pd"
        act.target = name
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_position(kp=KP_N_M_PER_RAD, kv=KD_N_M_S_PER_RAD)
        act.forcelimited = True
        act.forcerange = [-TAU_MAX_N_M[j], TAU_MAX_N_M[j]]
    model = spec.compile()
    return model, names


def stand_targets(model, names):
    """Joint targets of the stand posture in the URDF's joint convention: hip and knee axes of
    the URDF point along -y where the project's point along +y for the left legs, so the sign is
    chosen so that each knee sits behind its hip (the Mini Cheetah's knees point backward)."""
    import mujoco
    import numpy as np

    data = mujoco.MjData(model)
    best = None
    for sign in (1.0, -1.0):
        q = np.zeros(12)
        for k in range(12):
            j = k % 3
            q[k] = STAND_Q_RAD[j] * (sign if j > 0 else 1.0)
        for k, name in enumerate(names):
            data.qpos[model.joint(name).qposadr[0]] = q[k]
        data.qpos[2] = 0.0
        data.qpos[3:7] = [1, 0, 0, 0]
        mujoco.mj_kinematics(model, data)
        behind = all(
            data.xpos[model.body(f"shank_{leg}").id][0]
            < data.xpos[model.body(f"thigh_{leg}").id][0]
            for leg in LEGS
        )
        if behind:
            best = q
    if best is None:
        raise SystemExit("mujoco_compare: no stand posture with the knees behind the hips")
    return best


def run_mujoco(urdf_path, duration_s, timestep_s, integrator, rate_hz):
    import mujoco
    import numpy as np

    model, names = load_model(urdf_path, timestep_s, integrator)
    q = stand_targets(model, names)
    data = mujoco.MjData(model)
    for k, name in enumerate(names):
        data.qpos[model.joint(name).qposadr[0]] = q[k]
    data.qpos[3:7] = [1, 0, 0, 0]
    mujoco.mj_kinematics(model, data)
    toes = [model.body(f"toe_{leg}").id for leg in LEGS]
    toe_r = 0.015
    data.qpos[2] = -min(data.xpos[t][2] for t in toes) + toe_r
    act_of = [model.actuator(n + "_pd").id for n in names]
    period = 1.0 / rate_hz
    steps = max(1, round(period / timestep_s))
    periods = round(duration_s / period)
    ctrl = np.zeros(model.nu)
    for k in range(12):
        ctrl[act_of[k]] = q[k]
    start = time.perf_counter()
    for _ in range(periods):
        data.ctrl[:] = ctrl  # the command is set again every period, like cheetah-sim --bench
        mujoco.mj_step(model, data, nstep=steps)
    wall = time.perf_counter() - start
    return {
        "simulated_s": data.time,
        "wall_s": wall,
        "real_time_factor": data.time / wall,
        "physics_dt_s": timestep_s,
        "integrator": integrator,
        "trunk_height_m": float(data.qpos[2]),
        "mujoco_version": mujoco.__version__,
        "nv": model.nv,
    }


def run_ours(binary, duration_s, rate_hz, fixed_step):
    cmd = [binary, "--bench", "--rate", str(rate_hz), "--duration", str(duration_s), "--json"]
    if fixed_step:
        cmd.append("--fixed-step")
    out = subprocess.run(
        cmd,
        check=True,
        capture_output=True,
        text=True,
    )
    for line in out.stdout.splitlines():
        v = json.loads(line)
        if v.get("event") == "bench":
            return v
    raise SystemExit(f"mujoco_compare: no bench line from {binary}: {out.stdout!r}")


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    default_bin = os.path.join(here, "..", "..", "target", "release", "cheetah-sim")
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds (default 20)")
    ap.add_argument("--rate", type=float, default=1000.0, help="control rate, Hz (default 1000)")
    ap.add_argument("--timestep", type=float, default=0.0005, help="MuJoCo physics step, s (default 0.0005)")
    ap.add_argument("--integrator", choices=["rk4", "euler", "implicitfast"], default="rk4",
                    help="MuJoCo integrator (default rk4, like cheetah-sim)")
    ap.add_argument("--sim-binary", default=os.environ.get("CHEETAH_SIM", default_bin),
                    help="cheetah-sim binary (default $CHEETAH_SIM or target/release/cheetah-sim)")
    ap.add_argument("--urdf", default=None, help="URDF (default: pybullet_data mini_cheetah)")
    ap.add_argument("--no-ours", action="store_true", help="run MuJoCo only")
    ap.add_argument("--ours-fixed-step", action="store_true",
                    help="run cheetah-sim with --fixed-step (RK4 at 0.5 ms) instead of its adaptive default")
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    a = ap.parse_args()
    urdf = a.urdf
    if urdf is None:
        try:
            import pybullet_data
        except ImportError:
            raise SystemExit("mujoco_compare: needs pybullet (for pybullet_data) or --urdf FILE")
        urdf = os.path.join(pybullet_data.getDataPath(), "mini_cheetah", "mini_cheetah.urdf")
    try:
        import mujoco  # noqa: F401
    except ImportError:
        raise SystemExit("mujoco_compare: needs the Python package mujoco (pip install mujoco)")
    mj = run_mujoco(urdf, a.duration, a.timestep, a.integrator, a.rate)
    result = {"mujoco": mj, "load_average": os.getloadavg()[0]}
    if not a.no_ours:
        ours = run_ours(a.sim_binary, a.duration, a.rate, a.ours_fixed_step)
        result["cheetah_sim"] = ours
        result["ratio_cheetah_sim_over_mujoco"] = ours["real_time_factor"] / mj["real_time_factor"]
    if a.json:
        print(json.dumps(result))
        return
    print(
        f"MuJoCo {mj['mujoco_version']} ({mj['integrator']}, step {mj['physics_dt_s']} s, nv {mj['nv']}): "
        f"{mj['real_time_factor']:.1f}x real time, trunk at {mj['trunk_height_m']:.3f} m"
    )
    if not a.no_ours:
        o = result["cheetah_sim"]
        print(
            f"cheetah-sim ({o.get('step', 'fixed')} step, base step {o['physics_dt_s']} s): "
            f"{o['real_time_factor']:.1f}x real time, "
            f"trunk at {o['trunk_height_m']:.3f} m"
        )
        print(f"ratio cheetah-sim / MuJoCo: {result['ratio_cheetah_sim_over_mujoco']:.2f}")
    print(f"load average {result['load_average']:.2f}")


if __name__ == "__main__":
    sys.exit(main())
