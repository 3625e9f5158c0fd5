#!/usr/bin/env python3
"""Regenerates crates/gait-sim/tests/data/pinocchio_dynamics.json: Pinocchio's mass
matrix, bias forces and forward dynamics for gait's test robots at random states.

    pip install pin numpy
    python3 tools/gen_pinocchio_dynamics.py

States use the layout of the shared Go2 reference: q in Pinocchio's convention
(x-y-z-w quaternion, a continuous joint as cos, sin), v in the base frame, joints in
Pinocchio's depth-first order.
"""
import json
import pathlib

import numpy as np
import pinocchio as pin

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = ROOT / "crates/gait-sim/tests/data/pinocchio_dynamics.json"
ROBOTS = [
    # (urdf, floating base, armature on every joint)
    ("robots/go2/go2.urdf", True, 0.0),
    ("robots/go2/go2.urdf", True, 0.1),  # Genesis' default armature
    ("crates/gait-model/tests/data/crane.urdf", False, 0.0),
    ("crates/gait-sim/tests/data/arm6.urdf", False, 0.05),
    ("crates/gait-sim/tests/data/eel.urdf", True, 0.0),
]


def random_state(model, first, rng):
    q = []
    if first == 2:  # free flyer
        quat = rng.normal(size=4)
        q += list(rng.uniform(-1, 1, 3)) + list(quat / np.linalg.norm(quat))
    for jid in range(first, model.njoints):
        j = model.joints[jid]
        if j.nq == 2:
            a = rng.uniform(-np.pi, np.pi)
            q += [np.cos(a), np.sin(a)]
        else:
            lo, hi = model.lowerPositionLimit[j.idx_q], model.upperPositionLimit[j.idx_q]
            q.append(rng.uniform(max(lo, -3.0), min(hi, 3.0)))
    v = rng.uniform(-3, 3, model.nv)
    tau = rng.uniform(-20, 20, model.nv)
    return np.array(q), v, tau


def main():
    rng = np.random.default_rng(20261213)
    out = {"generator": f"pinocchio {pin.__version__}, tools/gen_pinocchio_dynamics.py", "robots": []}
    for rel, floating, armature in ROBOTS:
        path = str(ROOT / rel)
        model = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer()) if floating else pin.buildModelFromUrdf(path)
        base_nv = 6 if floating else 0
        model.armature[base_nv:] = armature
        data = model.createData()
        first = 2 if floating else 1
        states = []
        for _ in range(12):
            q, v, tau = random_state(model, first, rng)
            m = pin.crba(model, data, q)
            m = np.triu(m) + np.triu(m, 1).T
            nle = pin.nonLinearEffects(model, data, q, v)
            ddq = pin.aba(model, data, q, v, tau)
            states.append({
                "q": q.tolist(), "v": v.tolist(), "tau": tau.tolist(),
                "M": m.tolist(), "nle": nle.tolist(), "ddq_aba": ddq.tolist(),
            })
        out["robots"].append({
            "urdf": rel,
            "floating_base": floating,
            "armature": armature,
            "joint_order": list(model.names)[first:],
            "nq": model.nq,
            "nv": model.nv,
            "states": states,
        })
        print(f"{rel}: nq {model.nq}, nv {model.nv}, armature {armature}")
    OUT.write_text(json.dumps(out) + "\n")
    print(f"wrote {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
