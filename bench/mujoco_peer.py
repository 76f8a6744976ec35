"""MuJoCo's side of the simulator comparison: the Mini Cheetah that cheetah-sim builds, given to
MuJoCo, playing the same commands (both come from `peer_scenarios --export`, see
sim/examples/peer_scenarios.rs), and the one metric function that reads both simulators' samples.

The model: one MuJoCo body per cheetah-sim body with its mass, centre of mass and full inertia
(rotors included), hinge joints with the rotors' reflected inertia as armature, the joint damping
and dry friction (`frictionloss`), and a sphere at each of cheetah-sim's contact points (feet,
knees, trunk corners; radius `POINT_RADIUS_M` where cheetah-sim's is 0, since MuJoCo needs one),
colliding with the floor only, friction as the world's. Each joint has one actuator that is the
leg law itself: force = tau_ff + kp (q_des - q) + kd (qd_des - qd), clamped at the joint's torque
limit (an affine-bias actuator; kp and kd are set per command). Not modelled: cheetah-sim's
back-EMF voltage limit of the drives and the rotors' gyroscopic coupling (armature is only the
reflected inertia); MuJoCo's own soft contact (default solref/solimp) stands for cheetah-sim's
spring-damper contact. Upstream's inertias break the triangle inequality, so MuJoCo's
`balanceinertia` raises the shank's smaller moments (6e-6 to 124e-6 kg m^2) and the thigh's.
"""
import math
import time

import numpy as np

POINT_RADIUS_M = 0.002


def build_model(export, integrator, timestep_s):
    import mujoco

    spec = mujoco.MjSpec()
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    # Upstream's link inertias break the triangle inequality (the shank's 6e-6, 248e-6, 6e-6
    # kg m^2; the thigh's with its rotor by 5.5e-5), which MuJoCo refuses; balanceinertia raises
    # the smaller moments until A + B >= C. cheetah-sim keeps upstream's numbers.
    spec.compiler.balanceinertia = True
    spec.option.timestep = timestep_s
    spec.option.gravity = export["gravity_m_s2"]
    spec.option.integrator = {
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
        "rk4": mujoco.mjtIntegrator.mjINT_RK4,
        "euler": mujoco.mjtIntegrator.mjINT_EULER,
        "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    }[integrator]
    mu = export["ground_friction"]
    floor = spec.worldbody.add_geom()
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [0, 0, 0.05]
    floor.friction = [mu, 0.005, 0.0001]
    floor.contype = 1
    floor.conaffinity = 0
    bodies = []
    for k, b in enumerate(export["bodies"]):
        parent = spec.worldbody if b["parent"] is None else bodies[b["parent"]]
        body = parent.add_body()
        body.name = b["name"]
        if b["parent"] is None:
            body.add_freejoint()
        else:
            body.pos = b["pos_parent_m"]
            body.quat = b["quat_parent_wxyz"]
            j = body.add_joint()
            j.name = b["name"]
            j.type = mujoco.mjtJoint.mjJNT_HINGE
            j.axis = b["joint_axis"]
            j.armature = b["armature_kg_m2"]
            j.damping = [b["damping_n_m_s"], 0.0, 0.0]  # MuJoCo 4: a vector (the first is viscous)
            j.frictionloss = b["frictionloss_n_m"]
        body.mass = b["mass_kg"]
        body.ipos = b["com_m"]
        i = b["inertia_com_kg_m2"]
        body.fullinertia = [i[0][0], i[1][1], i[2][2], i[0][1], i[0][2], i[1][2]]
        body.explicitinertial = True
        bodies.append(body)
    for p in export["points"]:
        g = bodies[p["body"]].add_geom()
        g.type = mujoco.mjtGeom.mjGEOM_SPHERE
        g.size = [max(p["radius_m"], POINT_RADIUS_M), 0, 0]
        g.pos = p["offset_m"]
        g.contype = 0
        g.conaffinity = 1
        g.friction = [mu, 0.005, 0.0001]
    for b in export["bodies"][1:]:
        a = spec.add_actuator()
        a.name = b["name"]
        a.target = b["name"]
        a.trntype = mujoco.mjtTrn.mjTRN_JOINT
        a.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        a.gainprm = [1.0] + [0.0] * 9
        a.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        a.biasprm = [0.0] * 10
        a.forcelimited = True
        a.forcerange = [-b["tau_max_n_m"], b["tau_max_n_m"]]
    return spec.compile()


def run_scenario(export, name, integrator, timestep_s, repeat):
    """Plays scenario `name`; samples trunk z and pitch after every control tick."""
    import mujoco

    sc = next(s for s in export["scenarios"] if s["name"] == name)
    model = build_model(export, integrator, timestep_s)
    dt = sc["control_dt_s"]
    steps = round(dt / timestep_s)
    if abs(steps * timestep_s - dt) > 1e-12:
        raise SystemExit(f"mujoco_peer: step {timestep_s} s does not divide the control period {dt} s")
    # Per command: the affine bias (-kp, -kd) and the control tau_ff + kp q_des + kd qd_des.
    cmds = []
    for c in sc["commands"]:
        kp, kd = np.array(c["kp"]), np.array(c["kd"])
        ctrl = np.array(c["tau_ff"]) + kp * np.array(c["q_des"]) + kd * np.array(c["qd_des"])
        cmds.append((c["ticks"], -kp, -kd, ctrl))
    ticks = sum(c[0] for c in cmds)
    trunk = model.body("trunk").id
    walls = []
    for r in range(repeat):
        data = mujoco.MjData(model)
        init = sc["initial"]
        data.qpos[0:3] = init["pos_world_m"]
        data.qpos[3:7] = init["quat_world_body_wxyz"]
        data.qpos[7:19] = init["q_rad"]
        mujoco.mj_forward(model, data)
        z = np.empty(ticks)
        p = np.empty(ticks)
        k = 0
        t = time.perf_counter()
        for n, bkp, bkd, ctrl in cmds:
            model.actuator_biasprm[:, 1] = bkp
            model.actuator_biasprm[:, 2] = bkd
            data.ctrl[:] = ctrl
            for _ in range(n):
                mujoco.mj_step(model, data, nstep=steps)
                z[k] = data.qpos[2]
                m = data.xmat[trunk]
                p[k] = math.atan2(-m[6], m[0])
                k += 1
        walls.append(time.perf_counter() - t)
        if r == 0:
            samples = (z.tolist(), p.tolist())
            finite = bool(np.all(np.isfinite(data.qpos)))
    return {
        "simulator": f"mujoco {mujoco.__version__}",
        "scenario": name,
        "step": integrator,
        "physics_dt_s": timestep_s,
        "control_dt_s": dt,
        "simulated_s": ticks * dt,
        "metrics_from_tick": sc["metrics_from_tick"],
        "wall_s": walls,
        "trunk_z_m": samples[0],
        "pitch_rad": samples[1],
        "run": {"finite": finite},
    }


def metrics(run):
    """What the comparison reads from one run's samples (the same for both simulators).

    stand: trunk height at the end. drop: landing height (the lowest trunk height, the impact)
    and the height at rest (end). flip: apex (highest trunk height after the playback starts),
    net rotation (the unwrapped pitch from the playback's start to the end, rad; a backflip is
    about -2 pi) and the landing height (trunk height at the end)."""
    z = np.array(run["trunk_z_m"])
    p = np.unwrap(np.array(run["pitch_rad"]))
    k0 = run["metrics_from_tick"]
    name = run["scenario"]
    if name == "stand":
        return {"final_height_m": float(z[-1])}
    if name == "drop":
        return {"landing_height_m": float(z.min()), "final_height_m": float(z[-1])}
    if name == "flip":
        return {
            "apex_m": float(z[k0:].max()),
            "net_rotation_rad": float(p[-1] - p[k0 - 1]),
            "final_height_m": float(z[-1]),
        }
    raise ValueError(name)
