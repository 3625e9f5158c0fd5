#!/usr/bin/env python3
"""Regenerates crates/gait-sim/tests/data/mujoco_go2.json: MuJoCo's mass matrix,
bias forces and free accelerations of gait's Go2 URDF at random states, in MuJoCo's
own coordinates (w-first quaternion, world-frame base linear velocity), so that the
tests check gait's conversions (gait_sim::conventions) against MuJoCo itself.

    pip install mujoco numpy
    python3 tools/gen_mujoco_conventions.py
"""
import json
import pathlib

import mujoco
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = ROOT / "crates/gait-sim/tests/data/mujoco_go2.json"


def load_go2():
    urdf = (ROOT / "robots/go2/go2.urdf").read_text()
    compiler = ('<mujoco><compiler inertiafromgeom="false" discardvisual="true" '
                'fusestatic="true" balanceinertia="false"/></mujoco>')
    urdf = urdf.replace('<robot name="go2">', '<robot name="go2">' + compiler, 1)
    spec = mujoco.MjSpec.from_string(urdf)
    spec.worldbody.first_body().add_freejoint()
    model = spec.compile()
    # Free dynamics: no contacts, no joint-limit constraints.
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    model.opt.gravity[:] = [0, 0, -9.81]
    return model


def main():
    model = load_go2()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    states = []
    for _ in range(10):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)  # (w, x, y, z)
        data.qpos[:3] = rng.uniform(-1, 1, 3)
        data.qpos[3:7] = quat
        for j in range(1, model.njnt):
            lo, hi = model.jnt_range[j]
            data.qpos[model.jnt_qposadr[j]] = rng.uniform(lo, hi)
        data.qvel[:] = rng.uniform(-2, 2, model.nv)
        data.qfrc_applied[:] = rng.uniform(-10, 10, model.nv)
        mujoco.mj_forward(model, data)
        m = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, m)
        states.append({
            "qpos": data.qpos.tolist(),
            "qvel": data.qvel.tolist(),
            "qfrc_applied": data.qfrc_applied.tolist(),
            "M": m.tolist(),
            "qfrc_bias": data.qfrc_bias.tolist(),
            "qacc": data.qacc.tolist(),
        })
    out = {
        "generator": f"mujoco {mujoco.__version__}, tools/gen_mujoco_conventions.py",
        "joint_order": [model.joint(j).name for j in range(1, model.njnt)],
        "states": states,
    }
    OUT.write_text(json.dumps(out) + "\n")
    print(f"wrote {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
