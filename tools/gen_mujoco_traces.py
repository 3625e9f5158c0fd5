#!/usr/bin/env python3
"""Regenerates crates/gait-sim/tests/data/mujoco_traces.json: MuJoCo runs of gait's Go2
URDF (and a box) on a floor, which the simulator's tests compare against.

    pip install mujoco numpy
    python3 tools/gen_mujoco_traces.py

Settings are gait's defaults (gait_sim::SimConfig): policy dt 0.02 s in 4 substeps
(timestep 0.005 s), implicitfast, pyramidal cone, friction 1, default solref/solimp,
joint armature 0.1 (Genesis'), PD as position actuators (kp 20, kv 0.5) with force
limits from the URDF efforts, robot-robot contacts off. MuJoCo's own solver (Newton,
converged) is the reference.
"""
import json
import pathlib
import sys

import mujoco
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = ROOT / "crates/gait-sim/tests/data/mujoco_traces.json"
TIMESTEP = 0.005
SUBSTEPS = 4
ARMATURE = 0.1
KP, KV = 20.0, 0.5
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from mujoco_go2 import COMPILER as COMPILER_TAG  # noqa: E402
from mujoco_go2 import default_pose as pose_list, load_urdf_text  # noqa: E402


def load(urdf_path, actuated, cone=mujoco.mjtCone.mjCONE_PYRAMIDAL):
    return load_urdf_text(urdf_path.read_text(), actuated, TIMESTEP, ARMATURE, KP, KV, cone)


def default_pose(model):
    return np.array(pose_list(model))


def run(model, data, steps, ctrl_fn=None, record=None):
    rows = []
    t_start = data.time
    for step in range(steps):
        if ctrl_fn is not None:
            data.ctrl[:] = ctrl_fn(t_start + step * TIMESTEP * SUBSTEPS)
        for _ in range(SUBSTEPS):
            mujoco.mj_step(model, data)
        rows.append(record(data))
    return rows


def base(data):
    return {"t": round(data.time, 10), "pos": data.qpos[:3].tolist(), "quat_wxyz": data.qpos[3:7].tolist()}


def main():
    go2_urdf = ROOT / "robots/go2/go2.urdf"
    out = {"generator": f"mujoco {mujoco.__version__}, tools/gen_mujoco_traces.py",
           "timestep": TIMESTEP, "substeps": SUBSTEPS, "armature": ARMATURE, "kp": KP, "kv": KV}

    model = load(go2_urdf, actuated=True)
    stand = default_pose(model)
    out["joint_order"] = [model.joint(j).name for j in range(1, model.njnt)]
    out["effort"] = [float(model.actuator(a).forcerange[1]) for a in range(model.nu)]

    def fresh(z=0.42):
        data = mujoco.MjData(model)
        data.qpos[:3] = [0, 0, z]
        data.qpos[3:7] = [1, 0, 0, 0]
        data.qpos[7:] = stand
        data.ctrl[:] = stand
        return data

    # a. drop from 0.42 m, PD holding the default pose, 2 s.
    data = fresh()
    out["drop"] = run(model, data, 100, record=base)

    # c. standing (after the drop), then a 1 m/s sideways base velocity, 1 s.
    data.qvel[1] += 1.0  # world-frame y
    out["side_push"] = {"start_qpos": data.qpos.tolist(), "start_qvel": data.qvel.tolist(),
                        "trace": run(model, data, 50, record=base)}

    # d. open-loop trot-like targets, 3 s, from standing.
    data = fresh()
    run(model, data, 50, record=base)
    start_q, start_v, t0 = data.qpos.tolist(), data.qvel.tolist(), data.time
    # Diagonal pairs in phase; a leg lifts (its calf folds) in the half cycle its
    # thigh angle rises. This open-loop pattern walks the Go2 backwards at about
    # 0.45 m/s, steadily (1 % change for a 5 % change of friction).
    freq, amp_thigh, amp_calf = 2.0, 0.3, 0.6
    phase = {"FL": 0.0, "RR": 0.0, "FR": np.pi, "RL": np.pi}

    def trot(t):
        target = stand.copy()
        for k, name in enumerate(out["joint_order"]):
            w = 2 * np.pi * freq * (t - t0) + phase[name[:2]]  # t - t0: time since the trot began
            if "thigh" in name:
                target[k] += amp_thigh * np.sin(w)
            elif "calf" in name:
                target[k] -= amp_calf * max(0.0, np.sin(w))
        return target

    # Targets are set once per policy step (0.02 s), from the time at its start.
    out["trot"] = {"start_qpos": start_q, "start_qvel": start_v, "freq": freq,
                   "amp_thigh": amp_thigh, "amp_calf": amp_calf,
                   "phase": phase, "trace": run(model, data, 150, ctrl_fn=trot, record=base)}

    # b. passive collapse: no actuation, from 0.42 m in the default pose, 3 s.
    passive = load(go2_urdf, actuated=False)
    data = mujoco.MjData(passive)
    data.qpos[:3] = [0, 0, 0.42]
    data.qpos[3:7] = [1, 0, 0, 0]
    data.qpos[7:] = stand
    out["passive"] = run(passive, data, 150, record=base)

    # e. a box sliding from 1 m/s.
    box = load(ROOT / "crates/gait-sim/tests/data/box.urdf", actuated=False)
    data = mujoco.MjData(box)
    data.qpos[:3] = [0, 0, 0.05]
    data.qpos[3:7] = [1, 0, 0, 0]
    run(box, data, 25, record=base)  # settle
    data.qvel[0] = 1.0
    start = data.qpos[:3].copy()
    out["box_slide"] = {"start_qpos": data.qpos.tolist(), "start_qvel": data.qvel.tolist(),
                        "trace": run(box, data, 25, record=base)}
    dist = data.qpos[0] - start[0]

    # The same drop and slide with the elliptic cone.
    elliptic = mujoco.mjtCone.mjCONE_ELLIPTIC
    model_e = load(go2_urdf, actuated=True, cone=elliptic)
    data = mujoco.MjData(model_e)
    data.qpos[:3] = [0, 0, 0.42]
    data.qpos[3:7] = [1, 0, 0, 0]
    data.qpos[7:] = stand
    data.ctrl[:] = stand
    out["drop_elliptic"] = run(model_e, data, 100, record=base)
    box_e = load(ROOT / "crates/gait-sim/tests/data/box.urdf", actuated=False, cone=elliptic)
    data = mujoco.MjData(box_e)
    data.qpos[:3] = [0, 0, 0.05]
    data.qpos[3:7] = [1, 0, 0, 0]
    run(box_e, data, 25, record=base)
    data.qvel[0] = 1.0
    out["box_slide_elliptic"] = {"start_qpos": data.qpos.tolist(), "start_qvel": data.qvel.tolist(),
                                 "trace": run(box_e, data, 25, record=base)}
    # f. friction loss: a turntable driven by PD (kv 0) towards two targets, 1 s.
    spec = mujoco.MjSpec.from_string((ROOT / "crates/gait-sim/tests/data/turntable.urdf").read_text().replace(
        '<robot name="turntable">', '<robot name="turntable">' + COMPILER_TAG, 1))
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.iterations, spec.option.tolerance = 200, 1e-12
    act = spec.add_actuator()
    act.target, act.trntype = "spin", mujoco.mjtTrn.mjTRN_JOINT
    act.set_to_position(kp=KP, kv=0.0)
    table = spec.compile()
    out["friction_loss"] = []
    for target in [0.01, 0.5]:
        data = mujoco.MjData(table)
        data.ctrl[:] = target
        for _ in range(50 * SUBSTEPS):
            mujoco.mj_step(table, data)
        out["friction_loss"].append({"target": target, "final_q": float(data.qpos[0])})

    print(f"box stops after {dist:.5f} m; v^2/(2 mu g) = {1 / (2 * 9.81):.5f} m")
    print("drop final z", out["drop"][-1]["pos"][2], "passive final z", out["passive"][-1]["pos"][2])
    tr = out["trot"]["trace"]
    print("trot mean vx", (tr[-1]["pos"][0] - start_q[0]) / 3.0, "final z", tr[-1]["pos"][2])
    sp = out["side_push"]["trace"]
    print("side push displacement", np.array(sp[-1]["pos"][:2]) - np.array(out["side_push"]["start_qpos"][:2]))
    OUT.write_text(json.dumps(out) + "\n")
    print(f"wrote {OUT.relative_to(ROOT)}; model nv {model.nv}, ngeom {model.ngeom}, mass {sum(model.body_mass):.4f}")


if __name__ == "__main__":
    main()
