#!/usr/bin/env python3
"""Writes crates/gait-sim/tests/data/mujoco_leg_traces.json: gait's Go2 URDF in
MuJoCo with its base welded in the air, the front-left leg's PD targets stepped
from the default pose, with and without Menagerie's joint damping (2 N·m·s/rad)
and friction loss (0.2 N·m). gait-sim's tests compare the joint trajectories
(the passive damping and friction loss acting on a moving, saturating leg; the
`rough` preset's gains).

    pip install mujoco numpy
    python3 tools/gen_mujoco_leg_traces.py

Settings: timestep 0.005 s, implicitfast, joint armature 0.01, position
actuators (kp 35, kv 0.5) force-limited to the URDF efforts, no floor, MuJoCo's
solver converged (Newton, 200 iterations, tolerance 1e-12).
"""
import json
import pathlib
import sys

import mujoco
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = ROOT / "crates/gait-sim/tests/data/mujoco_leg_traces.json"
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from mujoco_go2 import default_pose, urdf_spec  # noqa: E402

TIMESTEP = 0.005
ARMATURE = 0.01
KP, KV = 35.0, 0.5
STEPS = 60  # 0.3 s
# (damping N·m·s/rad, friction loss N·m) and the FL (thigh, calf) steps (rad):
# one action of the rough preset (0.5 rad), and a large one that saturates.
ACTUATORS = [(0.0, 0.0), (2.0, 0.2)]
STEPS_RAD = [(-0.5, -0.5), (-2.0, -1.2)]


def main():
    urdf = (ROOT / "robots/go2/go2.urdf").read_text()
    out = {"generator": f"mujoco {mujoco.__version__}, tools/gen_mujoco_leg_traces.py",
           "timestep": TIMESTEP, "armature": ARMATURE, "kp": KP, "kv": KV, "cases": []}
    for damping, frictionloss in ACTUATORS:
        spec = urdf_spec(urdf, True, TIMESTEP, ARMATURE, KP, KV, floor=False, floating=False)
        for j in spec.joints:
            # MuJoCo 4 keeps damping as polynomial coefficients: linear first.
            j.damping = [damping, 0.0, 0.0] if np.size(j.damping) > 1 else damping
            j.frictionloss = frictionloss
        model = spec.compile()
        names = [model.joint(j).name for j in range(model.njnt)]
        out["joint_order"] = names
        stand = np.array(default_pose(model, first=0))
        thigh, calf = names.index("FL_thigh_joint"), names.index("FL_calf_joint")
        for d_thigh, d_calf in STEPS_RAD:
            data = mujoco.MjData(model)
            data.qpos[:] = stand
            target = stand.copy()
            target[thigh] += d_thigh
            target[calf] += d_calf
            data.ctrl[:] = target
            qpos = []
            for _ in range(STEPS):
                mujoco.mj_step(model, data)
                qpos.append(data.qpos.tolist())
            out["cases"].append({"damping": damping, "frictionloss": frictionloss,
                                 "step": [d_thigh, d_calf], "target": target.tolist(),
                                 "start": stand.tolist(), "qpos": qpos})
            q = np.array(qpos)
            print(f"damping {damping} floss {frictionloss} step {d_thigh:+} {d_calf:+}: "
                  f"FL thigh at 50/100 ms {q[9, thigh]:.4f} {q[19, thigh]:.4f}, "
                  f"calf {q[9, calf]:.4f} {q[19, calf]:.4f}")
    OUT.write_text(json.dumps(out) + "\n")
    print(f"wrote {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
