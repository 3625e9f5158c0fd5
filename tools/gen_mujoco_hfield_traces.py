#!/usr/bin/env python3
"""Regenerates crates/gait-sim/tests/data/mujoco_hfield_traces.json: MuJoCo runs on
height fields, which gait's height-field collision is compared against
(crates/gait-sim/tests/heightfield.rs).

    pip install mujoco numpy
    python3 tools/gen_mujoco_hfield_traces.py

Scenes (settings as tools/gen_mujoco_traces.py: timestep 0.005 s, implicitfast,
pyramidal cone, default solref/solimp, MuJoCo's converged Newton solver):
- a ball dropped onto a 20 degree slope, rolling down it;
- a box sliding down a 25 degree slope (friction 0.3);
- a ball rolling off a 10 cm stair edge;
- a bar (box), a rod (capsule) and a can (cylinder) dropped across a 10 cm ridge
  that only their middles can meet;
- the Go2 standing across a 5 cm step (front feet up), PD holding its pose.

Each scene but the Go2's is also run on the same surface made of MuJoCo's exact
primitives (a tilted plane; boxes for the stair): MuJoCo's height-field collider
gives one contact per triangular prism, and a ball rolling on a flat field slows
down and drifts sideways (0.93 m/s after 1 s from 1 m/s, where the plane keeps
0.999), so the primitives are the reference, the field a looser check.

Each field is written with its samples (rows along y, row-major, row 0 at the
lowest y: gait's and MuJoCo's convention), so that the test builds the same
surface. MuJoCo normalises a field's data to [0, 1] times size[2] above the
geom's z, which this script undoes exactly by placing the geom at the lowest
sample.
"""
import json
import math
import pathlib
import sys

import mujoco
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = ROOT / "crates/gait-sim/tests/data/mujoco_hfield_traces.json"
DATA = ROOT / "crates/gait-sim/tests/data"
TIMESTEP = 0.005
SUBSTEPS = 4
ARMATURE = 0.1
KP, KV = 20.0, 0.5
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from mujoco_go2 import default_pose, urdf_spec  # noqa: E402


def field(rows, cols, spacing, origin, height):
    """Samples of height(x, y) on the grid, row-major, rows along y."""
    h = [[height(origin[0] + c * spacing, origin[1] + r * spacing) for c in range(cols)]
         for r in range(rows)]
    return {"rows": rows, "cols": cols, "spacing": spacing, "origin": list(origin),
            "heights": [float(np.float32(v)) for row in h for v in row]}


def add_field(spec, f, friction):
    lo, hi = min(f["heights"]), max(f["heights"])
    top = max(hi - lo, 1e-6)
    rx = (f["cols"] - 1) * f["spacing"] / 2
    ry = (f["rows"] - 1) * f["spacing"] / 2
    hf = spec.add_hfield()
    hf.name = "ground"
    hf.nrow, hf.ncol = f["rows"], f["cols"]
    hf.size = [rx, ry, top, 0.1]
    hf.userdata = [(h - lo) / top for h in f["heights"]]
    g = spec.worldbody.add_geom()
    g.type = mujoco.mjtGeom.mjGEOM_HFIELD
    g.hfieldname = "ground"
    g.pos = [f["origin"][0] + rx, f["origin"][1] + ry, lo]
    g.contype, g.conaffinity = 1, 1
    g.friction = [friction, 0.005, 0.0001]


def compile_with_field(urdf, f, actuated=False, friction=1.0):
    spec = urdf_spec(urdf.read_text(), actuated, TIMESTEP, ARMATURE, KP, KV, floor=False,
                     friction=friction)
    add_field(spec, f, friction)
    model = spec.compile()
    # The field's samples, normalised as compiled (mjCHField rescales to [0, 1]).
    lo, hi = min(f["heights"]), max(f["heights"])
    model.hfield_data[:] = (np.array(f["heights"]) - lo) / max(hi - lo, 1e-6)
    return model


def compile_with_geoms(urdf, geoms, friction=1.0):
    """The robot on exact primitives: (type, size, pos, quat_wxyz) tuples."""
    spec = urdf_spec(urdf.read_text(), False, TIMESTEP, ARMATURE, KP, KV, floor=False,
                     friction=friction)
    for kind, size, pos, quat in geoms:
        g = spec.worldbody.add_geom()
        g.type = kind
        g.size = size
        g.pos = pos
        g.quat = quat
        g.contype, g.conaffinity = 1, 1
        g.friction = [friction, 0.005, 0.0001]
    return spec.compile()


def tilted_plane(deg):
    return [(mujoco.mjtGeom.mjGEOM_PLANE, [0, 0, 1], [0, 0, 0], tilted_quat(deg))]


def stair_geoms():
    """The stair of ball_off_step: tread z = 0.1 for x < 0, a 45 degree ramp to
    x = 0.1, floor z = 0 beyond (as the field's triangles make it)."""
    k = math.sqrt(0.5)
    ramp_normal = np.array([k, 0.0, k])
    ramp_centre = np.array([0.05, 0.0, 0.05]) - ramp_normal * 0.05
    a = math.radians(45) / 2
    return [
        (mujoco.mjtGeom.mjGEOM_PLANE, [0, 0, 1], [0, 0, 0], [1, 0, 0, 0]),
        (mujoco.mjtGeom.mjGEOM_BOX, [1.0, 1.0, 0.05], [-1.0, 0.0, 0.05], [1, 0, 0, 0]),
        (mujoco.mjtGeom.mjGEOM_BOX, [0.1 * k, 1.0, 0.05], list(ramp_centre),
         [math.cos(a), 0.0, math.sin(a), 0.0]),
    ]


def ridge_geoms():
    """The ridge of the across_ridge scenes as exact primitives: a plateau z = 0.1
    for |x| <= 0.1, 45 degree ramps down to the floor at |x| = 0.2 (as the
    field's triangles make it)."""
    k = math.sqrt(0.5)
    geoms = [
        (mujoco.mjtGeom.mjGEOM_PLANE, [0, 0, 1], [0, 0, 0], [1, 0, 0, 0]),
        (mujoco.mjtGeom.mjGEOM_BOX, [0.1, 1.0, 0.05], [0.0, 0.0, 0.05], [1, 0, 0, 0]),
    ]
    for side in (1.0, -1.0):
        normal = np.array([side * k, 0.0, k])
        centre = np.array([side * 0.15, 0.0, 0.05]) - normal * 0.05
        a = side * math.radians(45) / 2
        geoms.append((mujoco.mjtGeom.mjGEOM_BOX, [0.1 * k, 1.0, 0.05], list(centre),
                      [math.cos(a), 0.0, math.sin(a), 0.0]))
    return geoms


def run(model, data, steps, ctrl=None):
    rows = []
    for _ in range(steps):
        if ctrl is not None:
            data.ctrl[:] = ctrl
        for _ in range(SUBSTEPS):
            mujoco.mj_step(model, data)
        rows.append({"t": round(data.time, 10), "pos": data.qpos[:3].tolist(),
                     "quat_wxyz": data.qpos[3:7].tolist(), "ncon": int(data.ncon)})
    return rows


def scene(model, f, qpos, qvel, steps, ctrl=None):
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    data.qvel[:] = qvel
    mujoco.mj_forward(model, data)
    return {"field": f, "start_qpos": data.qpos.tolist(), "start_qvel": data.qvel.tolist(),
            "trace": run(model, data, steps, ctrl)}


def slope(deg, rows, cols, spacing, origin):
    k = math.tan(math.radians(deg))
    return field(rows, cols, spacing, origin, lambda x, y: k * x)


def tilted_quat(deg):
    """The box's z axis along the slope's normal (-sin, 0, cos): a turn of -deg about y."""
    a = -math.radians(deg) / 2
    return [math.cos(a), 0.0, math.sin(a), 0.0]


def main():
    out = {"generator": f"mujoco {mujoco.__version__}, tools/gen_mujoco_hfield_traces.py",
           "timestep": TIMESTEP, "substeps": SUBSTEPS, "armature": ARMATURE, "kp": KP, "kv": KV}
    ball, box = DATA / "ball.urdf", DATA / "box.urdf"

    # A ball dropped from 10 cm above a 20 degree slope (off the grid's lines), 1 s.
    f = slope(20, 21, 41, 0.1, (-2.0, -1.0))
    m = compile_with_field(ball, f)
    z0 = math.tan(math.radians(20)) * 0.53 + 0.05 + 0.1
    out["ball_on_slope"] = scene(m, f, [0.53, 0.07, z0, 1, 0, 0, 0], np.zeros(6), 50)
    m = compile_with_geoms(ball, tilted_plane(20))
    out["ball_on_slope"]["exact"] = scene(m, None, [0.53, 0.07, z0, 1, 0, 0, 0], np.zeros(6), 50)["trace"]

    # A box released on a 25 degree slope with friction 0.3 (tan 25 = 0.47): it slides, 0.6 s.
    deg = 25
    f = slope(deg, 21, 41, 0.1, (-2.0, -1.0))
    m = compile_with_field(box, f, friction=0.3)
    n = np.array([-math.sin(math.radians(deg)), 0.0, math.cos(math.radians(deg))])
    x0 = 0.51
    centre = np.array([x0, 0.04, math.tan(math.radians(deg)) * x0]) + n * (0.05 + 0.001)
    out["box_down_slope"] = scene(m, f, list(centre) + tilted_quat(deg), np.zeros(6), 30)
    m = compile_with_geoms(box, tilted_plane(deg), friction=0.3)
    out["box_down_slope"]["exact"] = scene(m, None, list(centre) + tilted_quat(deg), np.zeros(6),
                                           30)["trace"]

    # A ball rolling at 1 m/s along a 10 cm tread and off its edge (the riser
    # spans one 0.1 m cell, x from 0 to 0.1), 1 s.
    f = field(11, 41, 0.1, (-2.0, -0.5), lambda x, y: 0.1 if x < 0.05 else 0.0)
    m = compile_with_field(ball, f)
    v = 1.0
    start = [-0.4, 0.03, 0.1 + 0.05 - 0.0005, 1, 0, 0, 0]
    out["ball_off_step"] = scene(m, f, start, [v, 0, 0, 0, v / 0.05, 0], 50)
    m = compile_with_geoms(ball, stair_geoms())
    out["ball_off_step"]["exact"] = scene(m, None, start, [v, 0, 0, 0, v / 0.05, 0], 50)["trace"]

    # A bar (box), a rod (capsule) and a can (cylinder), each 0.5-0.6 m long,
    # dropped from 1 cm onto a 10 cm ridge 0.2 m across (0.4 m at its foot), turned
    # 0.15 rad, so that only its middle can meet the ridge, 1 s: they come to
    # rest on the ridge's edges (a box's corners or a capsule's ends would let
    # it fall through to the floor).
    f = field(11, 41, 0.1, (-2.0, -0.5), lambda x, y: 0.1 if abs(x) < 0.15 else 0.0)
    yaw = 0.15
    quat = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    for name, urdf, half_height in [("bar", "bar.urdf", 0.02), ("rod", "rod.urdf", 0.02),
                                    ("can", "can.urdf", 0.025)]:
        start = [0.013, 0.047, 0.1 + half_height + 0.01] + quat
        key = f"{name}_across_ridge"
        m = compile_with_field(DATA / urdf, f)
        out[key] = scene(m, f, start, np.zeros(6), 50)
        m = compile_with_geoms(DATA / urdf, ridge_geoms())
        out[key]["exact"] = scene(m, None, start, np.zeros(6), 50)["trace"]

    # The Go2 with its front feet on a 5 cm step (edge at x = 0 to 0.1), PD
    # holding the default pose, dropped from just above, 1.5 s.
    f = field(21, 41, 0.1, (-2.0, -1.0), lambda x, y: 0.05 if x > 0.05 else 0.0)
    go2 = ROOT / "robots/go2/go2.urdf"
    m = compile_with_field(go2, f, actuated=True)
    stand = default_pose(m)
    qpos = [0.0, 0.0, 0.42, 1, 0, 0, 0] + stand
    out["go2_across_step"] = scene(m, f, qpos, np.zeros(m.nv), 75, ctrl=stand)
    out["go2_across_step"]["joint_order"] = [m.joint(j).name for j in range(1, m.njnt)]

    tmp = OUT.with_suffix(".tmp")
    tmp.write_text(json.dumps(out, indent=1) + "\n")
    tmp.replace(OUT)
    for k in ("ball_on_slope", "box_down_slope", "ball_off_step", "bar_across_ridge",
              "rod_across_ridge", "can_across_ridge", "go2_across_step"):
        t = out[k]["trace"]
        print(k, "end", [round(x, 4) for x in t[-1]["pos"]],
              "contacts", [r["ncon"] for r in t[::10]])
        if "exact" in out[k]:
            t = out[k]["exact"]
            print("  on primitives: end", [round(x, 4) for x in t[-1]["pos"]],
                  "contacts", [r["ncon"] for r in t[::10]])


if __name__ == "__main__":
    main()
