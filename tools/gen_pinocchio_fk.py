#!/usr/bin/env python3
"""Regenerates crates/gait-model/tests/data/pinocchio_fk.json: world poses of every
link frame of gait's test robots at random states, computed by Pinocchio.

    pip install pin numpy
    python3 tools/gen_pinocchio_fk.py

Joint positions are stored one number per joint in Pinocchio's joint order (which
is gait's); the Pinocchio configuration is built from them here (a continuous joint
takes cos, sin in Pinocchio).
"""
import json
import pathlib

import numpy as np
import pinocchio as pin

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = ROOT / "crates/gait-model/tests/data/pinocchio_fk.json"
ROBOTS = [
    ("robots/go2/go2.urdf", "floating"),
    ("crates/gait-model/tests/data/crane.urdf", "fixed"),
]


def pin_configuration(model, base_pos, base_quat_xyzw, angles):
    q = []
    if base_pos is not None:
        q += list(base_pos) + list(base_quat_xyzw)
    joints = [j for j in model.joints][1:]
    if base_pos is not None:
        joints = joints[1:]
    for joint, a in zip(joints, angles):
        if joint.nq == 2:  # continuous: (cos, sin)
            q += [np.cos(a), np.sin(a)]
        else:
            q.append(a)
    return np.array(q)


def main():
    rng = np.random.default_rng(20261212)
    out = {"generator": f"pinocchio {pin.__version__}, tools/gen_pinocchio_fk.py", "robots": []}
    for rel, root in ROBOTS:
        path = str(ROOT / rel)
        if root == "floating":
            model = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())
        else:
            model = pin.buildModelFromUrdf(path)
        data = model.createData()
        first = 2 if root == "floating" else 1
        names = list(model.names)[first:]
        states = []
        for _ in range(10):
            angles = []
            for jid in range(first, model.njoints):
                j = model.joints[jid]
                lo = model.lowerPositionLimit[j.idx_q]
                hi = model.upperPositionLimit[j.idx_q]
                if j.nq == 2 or not np.isfinite(lo) or not np.isfinite(hi) or hi - lo > 1e6:
                    lo, hi = -np.pi, np.pi
                angles.append(float(rng.uniform(lo, hi)))
            if root == "floating":
                base_pos = rng.uniform(-1, 1, 3).tolist()
                quat = rng.normal(size=4)
                quat = (quat / np.linalg.norm(quat)).tolist()
            else:
                base_pos, quat = None, None
            q = pin_configuration(model, base_pos, quat, angles)
            pin.framesForwardKinematics(model, data, q)
            frames = {}
            for fid, f in enumerate(model.frames):
                if f.type == pin.FrameType.BODY:
                    m = data.oMf[fid]
                    frames[f.name] = {"pos": m.translation.tolist(), "rot": m.rotation.tolist()}
            states.append({
                "base_pos": base_pos,
                "base_quat_xyzw": quat,
                "joint_positions": angles,
                "frames": frames,
            })
        # Mass properties of each body (fixed links merged), in the body frame:
        # gait's body k is Pinocchio's joint k (fixed base: 0 is the universe)
        # or joint k + 1 (floating base: joint 1 is the free flyer).
        bodies = []
        for jid in range(first - 1, model.njoints):
            inertia = model.inertias[jid]
            bodies.append({
                "mass": float(inertia.mass),
                "com": inertia.lever.tolist(),
                "inertia_com": inertia.inertia.tolist(),
            })
        out["robots"].append({
            "urdf": rel, "root": root, "joint_order": names, "bodies": bodies, "states": states,
        })
    OUT.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
