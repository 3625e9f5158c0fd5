"""gait eval's terrain courses in MuJoCo, for `tools/sim2sim_mujoco.py --terrain DIR`.

DIR is what `gait export --terrain DIR --courses` writes: terrain.bin (the
height field), terrain.xml (its asset and geom) and terrain.json (the course
names and starts). The scene's floor plane is replaced by that height field
(with the floor's friction and contact parameters), and each robot runs the
protocol of `gait eval --terrain` (crates/gait/src/eval.rs): from a standing
start at its course's start (the robots of a course spread evenly over
±--spread m across it, 1 m by default), 0.6 m/s ahead for 15 s with the heading held
(ωz = clip(−yaw, ±1)), crossed when the base gets 6 m ahead without a fall,
the linear-velocity error scored after 2 s until then.

A policy that reads a height scan gets it as gait computes it, from the
contract's `height_scan` grid: points turned with the base's yaw around the
base, each base z − ground z − offset, clipped, times the block's scale; the
ground height is MuJoCo's, a ray cast straight down onto the height field
geom alone (mj_rayHfield), never the robot.
"""

import math
import os
import sys
import xml.etree.ElementTree as ET

import numpy as np
import mujoco

import sim2sim_mujoco as s2s

COURSE_SPEED = 0.6
COURSE_S = 15.0
CROSSED_M = 6.0
SETTLE_S = 2.0
# gait's spawn: the start lifted by the highest ground within this radius.
SPAWN_RADIUS = 0.3
# gait eval --terrain's default --spread (eval::COURSE_SPREAD_M).
COURSE_SPREAD_M = 1.0


def lateral_offset(i, k, spread):
    """Robot i of a course's k: its start's sideways offset, the middles of k
    equal parts of [-spread, +spread] (gait's eval::lateral_offset)."""
    return spread * (2.0 * (i + 0.5) / max(k, 1) - 1.0)


def load_terrain(directory):
    """terrain.json's courses and the hfield's asset and geom from terrain.xml."""
    import json

    meta_path = os.path.join(directory, "terrain.json")
    xml_path = os.path.join(directory, "terrain.xml")
    for p in [meta_path, xml_path, os.path.join(directory, "terrain.bin")]:
        if not os.path.isfile(p):
            raise s2s.InputError(f"{p}: no such file (write it with `gait export --terrain DIR --courses`)")
    try:
        meta = json.load(open(meta_path))
    except json.JSONDecodeError as e:
        raise s2s.InputError(f"{meta_path}: not JSON ({e})")
    if not meta.get("courses"):
        raise s2s.InputError(
            f"{meta_path}: a terrain grid, not courses; the courses are written by "
            "`gait export --terrain DIR --courses`"
        )
    root = ET.parse(xml_path).getroot()
    hfield = root.find("./asset/hfield")
    geom = root.find("./worldbody/geom")
    if hfield is None or geom is None:
        raise s2s.InputError(f"{xml_path}: no <hfield> asset or no <geom> in <worldbody>")
    return {
        "courses": meta["courses"],
        "starts": [t["origin"] for t in meta["tiles"]],
        "file": os.path.join(directory, hfield.get("file")),
        "size": [float(x) for x in hfield.get("size").split()],
        "pos": [float(x) for x in geom.get("pos").split()],
        "range": meta["range"],
    }


def model_on_terrain(mjcf, terrain):
    """The scene with its floor planes replaced by the terrain's height field."""
    spec = mujoco.MjSpec.from_file(mjcf)
    floors = [g for g in spec.worldbody.geoms if g.type == mujoco.mjtGeom.mjGEOM_PLANE]
    hf = spec.add_hfield()
    hf.name = "gait_terrain"
    hf.file = os.path.abspath(terrain["file"])
    hf.size = terrain["size"]
    g = spec.worldbody.add_geom()
    g.name = "gait_terrain"
    g.type = mujoco.mjtGeom.mjGEOM_HFIELD
    g.hfieldname = "gait_terrain"
    g.pos = terrain["pos"]
    if floors:
        f = floors[0]
        g.friction, g.condim, g.solref, g.solimp, g.priority = f.friction, f.condim, f.solref, f.solimp, f.priority
    for f in floors:
        spec.delete(f)
    try:
        return spec.compile()
    except Exception as e:
        raise s2s.InputError(f"{mjcf} on {terrain['file']}: MuJoCo cannot compile it ({e})")


class Ground:
    """MuJoCo's height of the terrain geom under (x, y), by a ray straight down."""

    def __init__(self, m, top):
        self.m = m
        self.geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "gait_terrain")
        self.top = top
        self.down = np.array([0.0, 0.0, -1.0])

    def height(self, d, x, y):
        dist = mujoco.mj_rayHfield(self.m, d, self.geom, np.array([x, y, self.top]), self.down)
        if dist < 0:  # off the field: gait's field holds its edge; none here
            return 0.0
        return self.top - dist


class CourseEnv(s2s.Env):
    """One robot on its course: gait's draws, its spawn, the scan from MuJoCo's ground."""

    def __init__(self, robot, contract, index, seed, command, ground, start, lateral=0.0):
        self.ground, self.start, self.lateral = ground, start, lateral
        self.r, self.c = robot, contract
        # gait draws each robot's starting level on terrain before its first reset.
        self.rng = s2s.SplitMix(seed, index)
        self.rng.unit()
        self.d = mujoco.MjData(robot.m)
        self.command = command
        self.jump = s2s.Jump()
        self.default = np.array([j["default_angle"] for j in contract["joints"]])
        self.reset()
        self.reset()

    def reset(self):
        super().reset()
        # gait's spawn on a tile: two jitter draws (the jitter is 0 here),
        # then the start lifted by the highest ground near it.
        self.rng.unit()
        self.rng.unit()
        x, y = self.start[0], self.start[1]
        rr = SPAWN_RADIUS
        near = [(x + rr * a, y + rr * b) for a in (-1, 0, 1) for b in (-1, 0, 1)]
        z = max(self.ground.height(self.d, px, py) for px, py in near)
        b = self.r.base_qadr
        # Then moved sideways, as gait eval does after its reset (the start
        # area is level across the course: the height stays).
        self.d.qpos[b : b + 3] = [x, y + self.lateral, self.c["training"]["init_height"] + z]
        mujoco.mj_forward(self.r.m, self.d)

    def ground_height(self, x, y):
        return self.ground.height(self.d, x, y)


def evaluate_courses(session, contract, robot, ground, terrain, k, seed, spread=COURSE_SPREAD_M, progress=False):
    """gait eval --terrain's report, in MuJoCo: {courses: [{name, envs, success_rate, ...}]}."""
    dt = contract["control"]["dt"]
    nominal = contract["commands"]["nominal_height"]
    command = [COURSE_SPEED, 0.0, 0.0, nominal]
    envs, owner = [], []
    for c, start in enumerate(terrain["starts"]):
        for i in range(k):
            envs.append(CourseEnv(robot, contract, c * k + i, seed, list(command), ground, start,
                                  lateral_offset(i, k, spread)))
            owner.append(c)
    n = len(envs)
    x0 = [e.d.qpos[robot.base_qadr] for e in envs]
    fell, best = [False] * n, [0.0] * n
    err = [[0.0, 0] for _ in range(n)]
    settle = int(round(SETTLE_S / dt))
    limit = math.radians(s2s.FALL_TILT_DEG)
    out_name, in_name = contract["policy"]["output"], contract["policy"]["input"]
    steps = int(round(COURSE_S / dt))
    obs = np.stack([e.observe() for e in envs])
    for step in range(steps):
        actions = session.run([out_name], {in_name: obs})[0]
        for i, e in enumerate(envs):
            if fell[i]:
                continue
            e.act(actions[i])
            touching = e.physics()
            if not e.jump.active():
                e.rng.unit()  # gait's jump-trigger draw, as in the flat scenarios
            rot, _, v_base, _, _ = e.state()
            roll, pitch = s2s.roll_pitch(rot)
            finite = np.all(np.isfinite(e.d.qpos)) and np.all(np.isfinite(e.d.qvel))
            if not finite or (touching & robot.fall_bodies) or abs(roll) > limit or abs(pitch) > limit:
                fell[i] = True
                continue
            best[i] = max(best[i], e.d.qpos[robot.base_qadr] - x0[i])
            if step >= settle and best[i] < CROSSED_M:
                err[i][0] += math.hypot(v_base[0] - command[0], v_base[1] - command[1])
                err[i][1] += 1
            # The heading held along the course, for the next observation.
            yaw = math.atan2(rot[1, 0], rot[0, 0])
            e.command[2] = min(max(-yaw, -1.0), 1.0)
        obs = np.stack([e.observe() for e in envs])
        if progress and step % 50 == 0:
            print(f"\rmujoco courses: {step}/{steps} steps", end="", file=sys.stderr, flush=True)
    if progress:
        print("\r", end="", file=sys.stderr)
    courses = []
    for c, name in enumerate(terrain["courses"]):
        rows = [i for i in range(n) if owner[i] == c]
        total, count = sum(err[i][0] for i in rows), sum(err[i][1] for i in rows)
        courses.append(
            {
                "name": name,
                "envs": k,
                "success_rate": sum(1 for i in rows if not fell[i] and best[i] >= CROSSED_M) / k,
                "fall_rate": sum(1 for i in rows if fell[i]) / k,
                "lin_vel_error": total / count if count else float("nan"),
                "mean_progress_m": sum(best[i] for i in rows) / k,
            }
        )
    return {
        "seed": seed,
        "command_vx": COURSE_SPEED,
        "episode_s": COURSE_S,
        "crossed_m": CROSSED_M,
        "spread_m": spread,
        "courses": courses,
    }


def table(mj, gait, header):
    lines = [header, f"{'course':<20} {'':>7} {'success':>8} {'falls':>7} {'lin err':>8} {'progress':>9}"]
    rows = {r["name"]: r for r in gait["courses"]} if gait else {}
    for r in mj["courses"]:
        pairs = [("gait", rows.get(r["name"])), ("mujoco", r)] if gait else [("mujoco", r)]
        for j, (label, x) in enumerate(pairs):
            if x is None:
                continue
            lines.append(
                f"{r['name'] if j == 0 else '':<20} {label:>7} {x['success_rate'] * 100:>7.0f}% "
                f"{x['fall_rate'] * 100:>6.0f}% {x['lin_vel_error']:>8.3f} {x['mean_progress_m']:>8.2f}m"
            )
    return "\n".join(lines)
