#!/usr/bin/env python3
"""Run a policy exported by `gait export` in MuJoCo, with gait eval's scenarios.

    python3 tools/sim2sim_mujoco.py POLICY.onnx [--mjcf SCENE.xml] [--json]
        [--gait-eval eval_model_950.json] [--envs 32] [--seed 7]
        [--damping X] [--frictionloss X] [--friction X] [--payload KG]
        [--cone pyramidal|elliptic] [--impratio X] [--plot OUT.png] [--out REPORT.json]
    python3 tools/sim2sim_mujoco.py POLICY.onnx --terrain DIR [--gait-eval-terrain JSON]
        [--envs 32] [--seed 7] [--json] [--out REPORT.json]

The second form runs gait eval --terrain's courses on the height field that
`gait export --terrain DIR --courses` writes (tools/sim2sim_terrain.py); a
policy that reads a height scan gets it from MuJoCo's ground.

The plot (commanded against actual velocity in both simulators) is drawn by
`gait plot sim2sim` from the JSON report; the script finds gait's binary
(--gait, $GAIT, this checkout's target/release/gait, or PATH) and does
without the plot, saying so, when there is none.

Needs `pip install mujoco onnxruntime` (numpy comes with them) and nothing else.

Everything about the robot comes from the deploy contract that `gait export`
writes into the ONNX's metadata (key `gait_deploy`) and beside it
(`*.deploy.json`): joint names in policy order, default angles, PD gains,
effort limits, action scale and clip, policy period, the action delay, the
observation blocks and their scales, the command layout, the jump state
machine, and the bodies whose ground contact is a fall. No robot's number or
name is written here. The MJCF must have a free-floating base and the
contract's joints and bodies under the same names.

The PD law runs at every MuJoCo step, inside MuJoCo: each joint's actuator
becomes `τ = clamp(kp (q* − q) − kd q̇, ±effort)` (an affine-bias servo with a
force limit; the model's own motor range also bounds it). The target of step t
is the action of step t − delay, as the contract says.

The scenarios, seeds and metrics are gait eval's (crates/gait/src/eval.rs):
14 scenarios of one 20 s episode per environment, each environment starting
from the contract's pose with the same seeded joint and velocity noise as gait
(SplitMix64 streams per environment), the same push directions, tracking
scored after 2 s and after each reset, a fall being a termination contact or
roll or pitch past 45°. With `--gait-eval` (gait eval's JSON of the same
checkpoint) it prints the two side by side and checks the transfer targets:
no falls in any scenario, push survival ≥ 95 %, mean linear-velocity error
≤ 0.2 m/s and yaw-rate error ≤ 0.25 rad/s, each at most 1.5× gait's. It exits
with status 1 when a target is missed, 2 on bad input.
"""

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

try:
    import mujoco
    import onnxruntime as ort
except ImportError as e:  # pragma: no cover - a message, not a traceback
    sys.exit(f"sim2sim_mujoco: {e}; pip install mujoco onnxruntime")

MASK = (1 << 64) - 1
EPISODE_S = 20.0
SETTLE_S = 2.0
EVENT_EVERY_S = 4.0
FALL_TILT_DEG = 45.0
INIT_JOINT_NOISE = 0.1
INIT_VELOCITY_NOISE = 0.2
GAIT_EVAL_SPREAD_M = 1.0  # gait eval --spread's default (eval::COURSE_SPREAD_M)

TARGETS = {
    "lin_vel_error_max": 0.2,
    "yaw_rate_error_max": 0.25,
    "ratio_to_gait_max": 1.5,
    "fall_rate_max": 0.0,
    "push_survival_min": 0.95,
}


class InputError(Exception):
    pass


# --- gait's random streams -------------------------------------------------


class SplitMix:
    """gait_env's per-environment stream (rng.rs)."""

    def __init__(self, seed, stream):
        self.s = (seed ^ ((stream * 0x9E3779B97F4A7C15) & MASK)) & MASK
        self.next()

    def next(self):
        self.s = (self.s + 0x9E3779B97F4A7C15) & MASK
        z = self.s
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        return z ^ (z >> 31)

    def unit(self):
        return (self.next() >> 11) / float(1 << 53)


class XorShift:
    """gait eval's push-direction stream."""

    def __init__(self, seed):
        self.s = (seed ^ 0x5851F42D4C957F2D) & MASK

    def unit(self):
        s = self.s
        s ^= (s << 13) & MASK
        s ^= s >> 7
        s ^= (s << 17) & MASK
        self.s = s
        return (s >> 11) / float(1 << 53)


# --- the contract ----------------------------------------------------------


def load_contract(onnx_path):
    if not os.path.isfile(onnx_path):
        raise InputError(f"{onnx_path}: no such file")
    try:
        session = ort.InferenceSession(onnx_path, providers=["CPUExecutionProvider"])
    except Exception as e:  # onnxruntime raises its own types
        raise InputError(f"{onnx_path}: not an ONNX model onnxruntime can load ({e})")
    meta = session.get_modelmeta().custom_metadata_map
    text = meta.get("gait_deploy")
    origin = f"{onnx_path} (metadata gait_deploy)"
    if text is None:
        side = os.path.splitext(onnx_path)[0] + ".deploy.json"
        if not os.path.isfile(side):
            raise InputError(
                f"{onnx_path}: no deploy contract: neither metadata 'gait_deploy' nor {side} "
                "(export it with a current `gait export`)"
            )
        text, origin = open(side).read(), side
    try:
        contract = json.loads(text)
    except json.JSONDecodeError as e:
        raise InputError(f"{origin}: the deploy contract is not JSON ({e})")
    for key in ["format", "joints", "control", "observation", "commands", "bodies"]:
        if key not in contract:
            raise InputError(f"{origin}: the deploy contract has no '{key}'")
    if not str(contract["format"]).startswith("gait-deploy/1"):
        raise InputError(f"{origin}: unknown contract format {contract['format']!r}")
    return session, contract


def default_mjcf():
    here = os.path.dirname(os.path.abspath(__file__))
    shared = os.environ.get("GAIT_SHARED_DIR") or os.path.join(here, "..", "..", "shared")
    return os.path.join(shared, "robots", "go2", "mjcf-menagerie", "scene_primitives.xml")


# --- the MuJoCo side -------------------------------------------------------


class Robot:
    """The MJCF, with the contract's joints driven by PD servos."""

    def __init__(self, mjcf, contract, args, model=None):
        if not os.path.isfile(mjcf):
            raise InputError(f"{mjcf}: no such MJCF file (pass --mjcf SCENE.xml)")
        try:
            m = model if model is not None else mujoco.MjModel.from_xml_path(mjcf)
        except Exception as e:
            raise InputError(f"{mjcf}: MuJoCo cannot load it ({e})")
        self.m = m
        joints = contract["joints"]
        self.nj = len(joints)
        free = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        if not free:
            raise InputError(f"{mjcf}: no free joint (the policy needs a floating base)")
        self.base_body = m.jnt_bodyid[free[0]]
        self.base_qadr = m.jnt_qposadr[free[0]]
        self.base_dadr = m.jnt_dofadr[free[0]]
        self.qadr, self.dadr, self.act = [], [], []
        for spec in joints:
            name = spec["name"]
            jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise InputError(f"{mjcf}: the MJCF has no joint '{name}' (named in the contract)")
            self.qadr.append(m.jnt_qposadr[jid])
            self.dadr.append(m.jnt_dofadr[jid])
            acts = [
                a
                for a in range(m.nu)
                if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and m.actuator_trnid[a, 0] == jid
            ]
            if not acts:
                raise InputError(f"{mjcf}: no actuator drives joint '{name}'")
            self.act.append(acts[0])
        self.qadr, self.dadr, self.act = map(np.array, (self.qadr, self.dadr, self.act))
        # Each joint's actuator becomes the contract's PD servo:
        # force = kp ctrl − kp q − kd q̇, clamped to ±effort (and the motor's own range).
        for i, spec in enumerate(joints):
            a = self.act[i]
            gear = m.actuator_gear[a, 0]
            limit = spec["effort_limit"]
            if m.actuator_ctrllimited[a]:
                limit = min(limit, float(np.max(np.abs(m.actuator_ctrlrange[a]))) * abs(gear))
            m.actuator_gaintype[a] = mujoco.mjtGain.mjGAIN_FIXED
            m.actuator_biastype[a] = mujoco.mjtBias.mjBIAS_AFFINE
            m.actuator_gainprm[a, :] = 0
            m.actuator_biasprm[a, :] = 0
            m.actuator_gainprm[a, 0] = spec["kp"] / gear
            m.actuator_biasprm[a, 1] = -spec["kp"] / gear
            m.actuator_biasprm[a, 2] = -spec["kd"] / gear
            m.actuator_ctrllimited[a] = 0
            m.actuator_forcelimited[a] = 1
            m.actuator_forcerange[a] = [-limit / abs(gear), limit / abs(gear)]
            m.actuator_gear[a, 0] = 1.0
        # What differs, on request.
        if args.damping is not None:
            m.dof_damping[self.dadr] = args.damping
        if args.frictionloss is not None:
            m.dof_frictionloss[self.dadr] = args.frictionloss
        if args.friction is not None:
            m.geom_friction[:, 0] = args.friction
        if args.payload:
            m.body_mass[self.base_body] += args.payload
        if args.cone is not None:
            m.opt.cone = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}[args.cone]
        if args.impratio is not None:
            m.opt.impratio = args.impratio
        dt = contract["control"]["dt"]
        self.nsub = max(1, int(round(dt / m.opt.timestep)))
        if abs(self.nsub * m.opt.timestep - dt) > 1e-9:
            raise InputError(f"{mjcf}: timestep {m.opt.timestep} does not divide the policy period {dt}")

        def body(name):
            b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
            if b < 0:
                raise InputError(f"{mjcf}: the MJCF has no body '{name}' (named in the contract)")
            return b

        bodies = contract["bodies"]
        self.feet = [body(b) for b in bodies["feet"]]
        self.fall_bodies = set(body(b) for b in bodies["termination_contact"])
        self.mass = float(np.sum(m.body_mass))


def world_ground_contacts(m, d):
    """Bodies in contact with the world body (the ground)."""
    touching = set()
    for c in d.contact[: d.ncon]:
        b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
        if b1 == 0 and b2 != 0:
            touching.add(int(b2))
        elif b2 == 0 and b1 != 0:
            touching.add(int(b1))
    return touching


def rotation_wxyz(qw, qx, qy, qz):
    return np.array(
        [
            [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
            [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)],
            [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)],
        ]
    )


# --- the jump state machine (gait_env::jump) -------------------------------


class Jump:
    def __init__(self):
        self.reset()

    def reset(self):
        self.phase = "idle"
        self.in_phase = self.since_trigger = self.settled = 0.0
        self.rose = False
        self.apex = self.peak = 0.0

    def active(self):
        return self.phase != "idle"

    def trigger(self, apex):
        if not self.active():
            self.reset()
            self.phase, self.apex = "prepare", apex

    def fraction(self, cfg):
        return min(self.since_trigger / cfg["nominal_s"], 1.0) if self.active() else 0.0

    def step(self, vz, height, speed, feet, cfg, dt):
        if not self.active():
            return
        self.in_phase += dt
        self.since_trigger += dt
        if self.phase == "prepare":
            if self.in_phase >= cfg["prepare_s"]:
                self.phase, self.in_phase, self.peak = "takeoff", 0.0, height
        elif self.phase == "takeoff":
            self.rose |= vz > cfg["rise_speed"]
            self.peak = max(self.peak, height)
            touchdown = self.rose and vz <= 0.0 and feet > 0
            never_rose = not self.rose and self.in_phase >= cfg["takeoff_s"]
            if touchdown or never_rose or self.in_phase >= 2.0 * cfg["takeoff_s"]:
                self.phase, self.in_phase = "landing", 0.0
        elif self.phase == "landing":
            settled = feet >= cfg["min_feet"] and speed < cfg["settle_speed"]
            self.settled = self.settled + dt if settled else 0.0
            if self.settled >= cfg["settle_s"] or self.in_phase >= cfg["landing_s"]:
                self.reset()


# --- gait eval's scenarios -------------------------------------------------


def scenarios(height_range):
    def track(name, vx, vy, wz, kind="track", height=None):
        return {"name": name, "command": [vx, vy, wz], "height": height, "kind": kind}

    return [
        track("forward 0.5", 0.5, 0.0, 0.0),
        track("forward 1.0", 1.0, 0.0, 0.0),
        track("forward 1.5", 1.5, 0.0, 0.0),
        track("forward 2.0", 2.0, 0.0, 0.0),
        track("backward 0.5", -0.5, 0.0, 0.0),
        track("strafe left 0.5", 0.0, 0.5, 0.0),
        track("strafe right 0.5", 0.0, -0.5, 0.0),
        track("turn left 1.0", 0.0, 0.0, 1.0),
        track("turn right 1.0", 0.0, 0.0, -1.0),
        track("low", 0.0, 0.0, 0.0, height=height_range[0]),
        track("high", 0.0, 0.0, 0.0, height=height_range[1]),
        track("stand", 0.0, 0.0, 0.0),
        track("pushed at 0.5", 0.5, 0.0, 0.0, kind="push"),
        track("jump", 0.0, 0.0, 0.0, kind="jump"),
    ]


def trained_scenarios(height_range, ranges):
    """The scenarios whose velocity command lies in the trained ranges (gait
    eval leaves the others out), and the names of those left out."""
    def inside(x, r):
        return r[0] - 1e-9 <= x <= r[1] + 1e-9

    kept, left = [], []
    for s in scenarios(height_range):
        vx, vy, wz = s["command"]
        ok = inside(vx, ranges["vx"]) and inside(vy, ranges["vy"]) and inside(wz, ranges["wz"])
        (kept if ok else left).append(s if ok else s["name"])
    return kept, left


class Env:
    """One robot: MuJoCo state, gait's random stream, the delayed action."""

    def __init__(self, robot, contract, index, seed, command):
        self.r, self.c = robot, contract
        self.d = mujoco.MjData(robot.m)
        self.rng = SplitMix(seed, index)
        self.command = command
        self.jump = Jump()
        self.default = np.array([j["default_angle"] for j in contract["joints"]])
        # gait eval resets every environment twice before its first step
        # (when the task is built, then to start the scenarios): the same draws.
        self.reset()
        self.reset()

    def reset(self):
        r, d = self.r, self.d
        mujoco.mj_resetData(r.m, d)
        q0 = self.default.copy()
        for p in range(r.nj):  # gait draws the joint noise in policy order
            q0[p] += INIT_JOINT_NOISE * (2.0 * self.rng.unit() - 1.0)
        v0 = [INIT_VELOCITY_NOISE * (2.0 * self.rng.unit() - 1.0) for _ in range(6)]
        b = r.base_qadr
        d.qpos[b : b + 7] = [0, 0, self.c["training"]["init_height"], 1, 0, 0, 0]
        d.qpos[r.qadr] = q0
        # gait's base velocities are base-frame; at the identity pose they are the world's.
        d.qvel[r.base_dadr : r.base_dadr + 6] = v0
        self.action = np.zeros(r.nj)
        self.previous = np.zeros(r.nj)
        # Past observations, newest first (the contract's `steps_ago` blocks);
        # empty after a reset, when those blocks hold the present values.
        self.history = []
        self.jump.reset()
        d.ctrl[r.act] = self.default
        mujoco.mj_forward(r.m, d)

    def state(self):
        r, d = self.r, self.d
        b, v = r.base_qadr, r.base_dadr
        rot = rotation_wxyz(*d.qpos[b + 3 : b + 7])
        v_world = d.qvel[v : v + 3].copy()
        v_base = rot.T @ v_world
        omega = d.qvel[v + 3 : v + 6].copy()  # MuJoCo's free joint: body frame
        return rot, v_world, v_base, omega, float(d.qpos[b + 2])

    def observe(self):
        c, r, d = self.c, self.r, self.d
        rot, _, v_base, omega, _ = self.state()
        gravity = -rot[2, :]
        cmd = self.c["commands"]
        h = self.jump.apex if self.jump.active() else self.command[3]
        commands = [self.command[0], self.command[1], self.command[2], h,
                    1.0 if self.jump.active() else 0.0, self.jump.fraction(cmd["jump"])]
        parts = {
            "base_ang_vel": omega,
            "projected_gravity": gravity,
            "commands": np.array(commands),
            "dof_pos": d.qpos[r.qadr] - self.default,
            "dof_vel": d.qvel[r.dadr],
            "last_action": self.action,
            # What a state estimator gives on the robot; here MuJoCo's truth.
            "base_lin_vel": v_base,
        }
        if any(b["name"] == "height_scan" for b in c["observation"]):
            parts["height_scan"] = self.height_scan(rot)
        obs = np.zeros(c["policy"]["obs_dim"], dtype=np.float32)
        depth = 0
        for block in c["observation"]:
            if block["name"] not in parts:
                raise InputError(f"the contract's observation block '{block['name']}' is unknown to this tool")
            ago = block.get("steps_ago", 0)
            depth = max(depth, ago)
            # Before k steps have passed, gait repeats the oldest it has: the present after a reset.
            seen = self.history[min(ago, len(self.history)) - 1] if ago > 0 and self.history else parts
            x = np.asarray(seen[block["name"]], dtype=np.float64)
            obs[block["start"] : block["start"] + block["size"]] = x * np.asarray(block["scale"])
        if depth > 0:
            self.history = [{k: np.array(v, dtype=np.float64) for k, v in parts.items()}] + self.history[: depth - 1]
        return obs

    def ground_height(self, x, y):
        """The ground under (x, y): the scene's floor plane, at z = 0 (a
        terrain run asks MuJoCo's height field instead)."""
        return 0.0

    def height_scan(self, rot):
        """The scan as gait computes it, before the block's scale: on the
        contract's grid turned with the base's yaw, base z − ground z −
        offset, clipped."""
        sc = self.c["height_scan"]
        nx, ny = sc["points"]
        sx, sy = sc["size"]
        base = self.d.qpos[self.r.base_qadr : self.r.base_qadr + 3]
        yaw = math.atan2(rot[1, 0], rot[0, 0])
        c, s = math.cos(yaw), math.sin(yaw)
        step = lambda i, n, size: 0.0 if n <= 1 else -0.5 * size + size * i / (n - 1)
        out = np.zeros(nx * ny)
        for k in range(nx * ny):
            px, py = step(k % nx, nx, sx), step(k // nx, ny, sy)
            x, y = base[0] + c * px - s * py, base[1] + s * px + c * py
            out[k] = min(max(base[2] - self.ground_height(x, y) - sc["offset"], -sc["clip"]), sc["clip"])
        return out

    def act(self, raw):
        ctl = self.c["control"]
        clip = ctl["clip_actions"]
        self.previous, self.action = self.action, np.clip(raw.astype(np.float64), -clip, clip)
        delayed = self.previous if ctl["action_delay_steps"] >= 1 else self.action
        self.d.ctrl[self.r.act] = self.default + ctl["action_scale"] * delayed

    def physics(self):
        """One policy step; returns the bodies on the ground at its end."""
        mujoco.mj_step(self.r.m, self.d, nstep=self.r.nsub)
        return world_ground_contacts(self.r.m, self.d)


def roll_pitch(rot):
    return math.atan2(rot[2, 1], rot[2, 2]), math.asin(max(-1.0, min(1.0, -rot[2, 0])))


def tilt_deg(rot):
    return math.degrees(math.acos(max(-1.0, min(1.0, rot[2, 2]))))


def run_scenarios(session, contract, robot, k, seed, indices, progress=False):
    """gait eval's loop over the scenarios `indices` (of `scenarios()`), `k`
    environments each, indexed as gait indexes them (scenario × k + i)."""
    cmd = contract["commands"]
    nominal = cmd["nominal_height"]
    dt = contract["control"]["dt"]
    jump_cfg = cmd["jump"]
    listing, _ = trained_scenarios(cmd["ranges"]["height"], cmd["ranges"])
    apex_command = 0.5 * (cmd["jump_apex"][0] + cmd["jump_apex"][1])
    envs, owner = [], []
    for s in indices:
        for i in range(k):
            envs.append(Env(robot, contract, s * k + i, seed, command_of(listing[s], nominal)))
            owner.append(s)
    n = len(envs)
    steps = int(round(EPISODE_S / dt))
    event_steps = int(round(EVENT_EVERY_S / dt))
    settle_steps = int(round(SETTLE_S / dt))
    since_reset = [0] * n
    fell = [False] * n
    sums = np.zeros((n, 8))
    pushes = [[0, 0] for _ in range(n)]
    pending_push = [None] * n
    jump_window = [None] * n
    jumps = []
    traces = {s: np.zeros((steps, 6)) for s in indices}
    stand_heights = []
    # The push directions: one stream over the push scenario's environments
    # in gait's order (only they draw from it).
    pusher = XorShift(seed)
    out_name = contract["policy"]["output"]
    in_name = contract["policy"]["input"]
    obs = np.stack([e.observe() for e in envs])
    for step in range(steps):
        if step > 0 and step % event_steps == 0:
            for i, e in enumerate(envs):
                kind = listing[owner[i]]["kind"]
                if kind == "push":
                    angle = 2.0 * math.pi * pusher.unit()
                    e.d.qvel[robot.base_dadr : robot.base_dadr + 2] += [math.cos(angle), math.sin(angle)]
                    pending_push[i] = step
                    pushes[i][1] += 1
                elif kind == "jump":
                    z = e.state()[4]
                    e.jump.trigger(apex_command)
                    jump_window[i] = [step, z, z]
        actions = session.run([out_name], {in_name: obs})[0]
        for i, e in enumerate(envs):
            e.act(actions[i])
            touching = e.physics()
            rot, v_world, v_base, omega, z = e.state()
            feet = sum(1 for b in robot.feet if b in touching)
            speed = float(np.linalg.norm(v_world))
            e.jump.step(v_world[2], z, speed, feet, jump_cfg, dt)
            # gait's stream: one draw per step while no jump runs (the jump trigger).
            if not e.jump.active():
                e.rng.unit()
            roll, pitch = roll_pitch(rot)
            limit = math.radians(FALL_TILT_DEG)
            finite = np.all(np.isfinite(e.d.qpos)) and np.all(np.isfinite(e.d.qvel))
            down = bool(touching & robot.fall_bodies)
            s = owner[i]
            if not finite or down or abs(roll) > limit or abs(pitch) > limit:
                fell[i] = True
                since_reset[i] = 0
                pending_push[i] = None
                if jump_window[i] is not None:
                    jumps.append((0.0, False))
                    jump_window[i] = None
                e.reset()
                continue
            since_reset[i] += 1
            if pending_push[i] is not None and step - pending_push[i] >= event_steps - 1:
                pushes[i][0] += 1
                pending_push[i] = None
            if jump_window[i] is not None:
                w = jump_window[i]
                w[2] = max(w[2], z)
                if step - w[0] >= int(2.0 / dt):
                    jumps.append((w[2] - w[1], tilt_deg(rot) < 30.0))
                    jump_window[i] = None
            c = e.command
            traces[s][step] += np.array([c[0], c[1], c[2], v_base[0], v_base[1], omega[2]]) / k
            if since_reset[i] < settle_steps:
                continue
            tau = e.d.qfrc_actuator[robot.dadr]
            power = float(np.sum(np.abs(tau * e.d.qvel[robot.dadr])))
            vx, vy, wz = v_base[0], v_base[1], omega[2]
            sums[i] += [
                math.hypot(vx - c[0], vy - c[1]),
                abs(wz - c[2]),
                abs(z - c[3]),
                power,
                vx,
                vy,
                wz,
                1.0,
            ]
            if listing[s]["name"] == "stand":
                stand_heights.append(z)
        obs = np.stack([e.observe() for e in envs])
        if progress and step % 100 == 0:
            print(f"\rmujoco: {step}/{steps} steps", end="", file=sys.stderr, flush=True)
    if progress:
        print("\r", end="", file=sys.stderr)
    per = {}
    for s in indices:
        rows = [i for i in range(n) if owner[i] == s]
        per[s] = {
            "sums": sums[rows].sum(axis=0),
            "falls": sum(1 for i in rows if fell[i]),
            "survived": sum(pushes[i][0] for i in rows),
            "given": sum(pushes[i][1] for i in rows),
        }
    return {"per": per, "jumps": jumps, "stand_heights": stand_heights, "traces": traces}


def command_of(s, nominal):
    h = s["height"] if s["height"] is not None else nominal
    return [s["command"][0], s["command"][1], s["command"][2], h]


def _worker(job):
    onnx, mjcf, changes, k, seed, indices = job
    session, contract = load_contract(onnx)
    robot = Robot(mjcf, contract, changes_namespace(changes))
    return run_scenarios(session, contract, robot, k, seed, indices)


def changes_namespace(changes):
    ns = argparse.Namespace(damping=None, frictionloss=None, friction=None, payload=0.0, cone=None, impratio=None)
    for key, value in changes.items():
        setattr(ns, key, value)
    return ns


def evaluate(onnx, mjcf, changes, envs_per, seed, jobs=1, progress=True):
    """gait eval's report, in MuJoCo; the scenarios shared out over `jobs`
    processes (they are independent: each has its own environments and
    random streams)."""
    session, contract = load_contract(onnx)
    robot = Robot(mjcf, contract, changes_namespace(changes))
    cmd = contract["commands"]
    nominal = cmd["nominal_height"]
    listing, _ = trained_scenarios(cmd["ranges"]["height"], cmd["ranges"])
    k = max(1, envs_per)
    everything = list(range(len(listing)))
    if jobs > 1:
        import multiprocessing

        groups = [everything[j::jobs] for j in range(jobs)]
        with multiprocessing.get_context("spawn").Pool(jobs) as pool:
            parts = pool.map(_worker, [(onnx, mjcf, changes, k, seed, g) for g in groups])
    else:
        parts = [run_scenarios(session, contract, robot, k, seed, everything, progress)]
    per, jumps, stand_heights = {}, [], []
    traces = np.zeros((len(listing), int(round(EPISODE_S / contract["control"]["dt"])), 6))
    for part in parts:
        per.update(part["per"])
        jumps += part["jumps"]
        stand_heights += part["stand_heights"]
        for s, t in part["traces"].items():
            traces[s] = t
    results = []
    for s, sc in enumerate(listing):
        p = per[s]
        mean = p["sums"] / max(p["sums"][7], 1.0)
        speed = math.hypot(mean[4], mean[5])
        results.append(
            {
                "name": sc["name"],
                "command": command_of(sc, nominal),
                "envs": k,
                "lin_vel_error": mean[0],
                "yaw_rate_error": mean[1],
                "height_error": mean[2],
                "mean_vx": mean[4],
                "mean_vy": mean[5],
                "mean_wz": mean[6],
                "fall_rate": p["falls"] / k,
                "mechanical_power_w": mean[3],
                "cost_of_transport": (mean[3] / (robot.mass * 9.81 * speed))
                if sc["kind"] == "track" and sc["command"][0] > 0 and speed > 0.05
                else None,
                "push_survival": p["survived"] / max(p["given"], 1) if sc["kind"] == "push" else None,
                "jump_apex_m": None,
                "upright_landings": None,
            }
        )
    apex = sum(j[0] for j in jumps) / len(jumps) if jumps else 0.0
    upright = sum(1 for j in jumps if j[1]) / len(jumps) if jumps else 0.0
    for r in results:
        if r["name"] == "jump":
            r["jump_apex_m"], r["upright_landings"] = apex, upright
    tracking = [r for r in results if r["name"].split()[0] in ("forward", "backward", "strafe", "turn")]
    avg = lambda key, rs: sum(r[key] for r in rs) / max(len(rs), 1)
    report = {
        "envs_per_scenario": k,
        "episode_s": EPISODE_S,
        "seed": seed,
        "standing_height_m": sum(stand_heights) / len(stand_heights) if stand_heights else nominal,
        "lin_vel_error": avg("lin_vel_error", tracking),
        "yaw_rate_error": avg("yaw_rate_error", tracking),
        "height_error": avg("height_error", [r for r in results if r["name"] in ("low", "high")]),
        "fall_rate": avg("fall_rate", results),
        "push_survival": next((r["push_survival"] for r in results if r["push_survival"] is not None), 0.0),
        "jump_apex_m": apex,
        "upright_landings": upright,
        "mechanical_power_w": avg("mechanical_power_w", tracking),
        "scenarios": results,
    }
    return report, traces, listing, robot


# --- report ----------------------------------------------------------------


def checks(mj, gait):
    t = TARGETS
    out = [
        ("falls in every scenario", max(r["fall_rate"] for r in mj["scenarios"]), t["fall_rate_max"], True),
        ("push survival", mj["push_survival"], t["push_survival_min"], False),
        ("linear-velocity error", mj["lin_vel_error"], t["lin_vel_error_max"], True),
        ("yaw-rate error", mj["yaw_rate_error"], t["yaw_rate_error_max"], True),
    ]
    if gait is not None:
        for key, label in [("lin_vel_error", "lin error / gait's"), ("yaw_rate_error", "yaw error / gait's")]:
            out.append((label, mj[key] / max(gait[key], 1e-9), t["ratio_to_gait_max"], True))
    return [(label, float(value), bound, at_most, bool(value <= bound if at_most else value >= bound))
            for label, value, bound, at_most in out]


def table(mj, gait, header):
    lines = [header]
    lines.append(
        f"{'scenario':<18} {'':>7} {'vx':>6} {'vy':>6} {'wz':>6} {'v err':>7} {'wz err':>7} {'h err':>7} {'falls':>7} {'power':>6}"
    )
    gait_rows = {r["name"]: r for r in gait["scenarios"]} if gait else {}
    for r in mj["scenarios"]:
        pairs = [("gait", gait_rows.get(r["name"])), ("mujoco", r)] if gait else [("mujoco", r)]
        for label, x in pairs:
            if x is None:
                continue
            name = r["name"] if label == pairs[0][0] else ""
            lines.append(
                f"{name:<18} {label:>7} {x['mean_vx']:>6.2f} {x['mean_vy']:>6.2f} {x['mean_wz']:>6.2f} "
                f"{x['lin_vel_error']:>7.3f} {x['yaw_rate_error']:>7.3f} {x['height_error']:>7.3f} "
                f"{x['fall_rate'] * 100:>6.1f}% {x['mechanical_power_w']:>5.0f}W"
            )
    lines.append("")
    lines.append(f"{'mean':<26} {'gait':>10} {'mujoco':>10}")
    for key, label, unit in [
        ("lin_vel_error", "linear-velocity error", "m/s"),
        ("yaw_rate_error", "yaw-rate error", "rad/s"),
        ("height_error", "height error", "m"),
        ("fall_rate", "falls", ""),
        ("push_survival", "push survival", ""),
        ("jump_apex_m", "jump apex", "m"),
        ("upright_landings", "upright landings", ""),
        ("mechanical_power_w", "mechanical power", "W"),
    ]:
        g = f"{gait[key]:.3f}" if gait else "–"
        lines.append(f"{label + (' (' + unit + ')' if unit else ''):<26} {g:>10} {mj[key]:>10.3f}")
    lines.append("")
    for label, value, bound, at_most, ok in checks(mj, gait):
        op = "≤" if at_most else "≥"
        lines.append(f"{label:<26} {value:.3f} (target {op} {bound}) {'ok' if ok else 'MISSED'}")
    return "\n".join(lines)


TRACE_INTERVAL_S = 0.2  # gait eval's velocity_traces resolution


def interval_means(traces, dt):
    """Per-step traces [scenario, step, 6] as means over TRACE_INTERVAL_S, gait eval's JSON layout."""
    per = max(int(round(TRACE_INTERVAL_S / dt)), 1)
    n = traces.shape[1] // per
    return traces[:, : n * per].reshape(traces.shape[0], n, per, 6).mean(axis=2)


def find_gait(given):
    """The gait binary that draws the plot: --gait, $GAIT, this checkout's
    target/release/gait, or `gait` on PATH."""
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "target", "release", "gait")
    for c in [given, os.environ.get("GAIT"), here, shutil.which("gait")]:
        if c and os.path.isfile(c) and os.access(c, os.X_OK):
            return c
    return None


def velocity_plot(path, report_path, gait_eval, gait_bin):
    """Commanded against actual velocity in MuJoCo and, given gait eval's
    JSON, in gait: drawn by `gait plot sim2sim` (plotters, with a title, axes
    and a legend). Returns an error message, or None."""
    if gait_bin is None:
        return "no gait binary to draw the plot (pass --gait or build it: cargo build --release)"
    cmd = [gait_bin, "plot", "sim2sim", report_path, "--out", path]
    if gait_eval:
        cmd += ["--gait-eval", gait_eval]
    done = subprocess.run(cmd, capture_output=True, text=True)
    return None if done.returncode == 0 else f"{' '.join(cmd)}: {done.stderr.strip()}"


def write_json_atomic(path, report):
    """The report at `path`, written beside it first and renamed: never half a file."""
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(report, f, indent=2)
    os.replace(tmp, path)


def plain(x):
    """numpy scalars and arrays as JSON's numbers and lists."""
    if isinstance(x, dict):
        return {k: plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return plain(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    return x


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("policy", help="an ONNX policy written by `gait export`")
    ap.add_argument("--mjcf", default=None, help="the MuJoCo scene (default: Menagerie's Go2 in ../shared)")
    ap.add_argument("--json", action="store_true", help="print the JSON report instead of the table")
    ap.add_argument("--gait-eval", default=None, help="gait eval's JSON of the same checkpoint (side by side)")
    ap.add_argument("--envs", type=int, default=32, help="environments per scenario (gait eval's default: 32)")
    ap.add_argument("--seed", type=int, default=7, help="gait eval's seed (default 7)")
    ap.add_argument("--damping", type=float, default=None, help="joint damping of every driven joint (N·m·s/rad)")
    ap.add_argument("--frictionloss", type=float, default=None, help="joint friction loss of every driven joint (N·m)")
    ap.add_argument("--friction", type=float, default=None, help="sliding friction of every geom")
    ap.add_argument("--payload", type=float, default=0.0, help="mass added to the base (kg)")
    ap.add_argument("--cone", choices=["pyramidal", "elliptic"], default=None)
    ap.add_argument("--impratio", type=float, default=None)
    ap.add_argument("--plot", default=None,
                    help="PNG of commanded against actual velocity (default: POLICY_sim2sim.png beside the policy; "
                    "'' for none)")
    ap.add_argument("--out", default=None, help="write the JSON report here too")
    ap.add_argument("--gait", default=None,
                    help="the gait binary that draws the plot (default: $GAIT, target/release/gait, or gait on PATH)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                    help="processes to share the scenarios out over (default: every core)")
    ap.add_argument("--terrain", default=None, metavar="DIR",
                    help="instead: gait eval --terrain's courses, on the height field that "
                    "`gait export --terrain DIR --courses` wrote (see tools/sim2sim_terrain.py)")
    ap.add_argument("--gait-eval-terrain", default=None, metavar="JSON",
                    help="with --terrain: gait eval --terrain's JSON of the same checkpoint (side by side)")
    ap.add_argument("--spread", type=float, default=None, metavar="M",
                    help="with --terrain: each course's robots start spread evenly over ±M of its centre line "
                    "(gait eval --spread; default: the --gait-eval-terrain report's, else gait eval's 1)")
    args = ap.parse_args(argv)
    if args.terrain:
        return main_terrain(args)
    try:
        session, contract = load_contract(args.policy)
        mjcf = args.mjcf or default_mjcf()
        robot = Robot(mjcf, contract, args)
        gait = None
        if args.gait_eval:
            try:
                gait = json.load(open(args.gait_eval))
            except (OSError, json.JSONDecodeError) as e:
                raise InputError(f"{args.gait_eval}: not gait eval's JSON ({e})")
            for key in ["lin_vel_error", "yaw_rate_error", "scenarios"]:
                if key not in gait:
                    raise InputError(f"{args.gait_eval}: not gait eval's JSON (no '{key}')")
    except InputError as e:
        print(f"sim2sim_mujoco: {e}", file=sys.stderr)
        return 2
    changes = {k: getattr(args, k) for k in ["damping", "frictionloss", "friction", "payload", "cone", "impratio"]
               if getattr(args, k) is not None and not (k == "payload" and getattr(args, k) == 0.0)}
    report, traces, listing, robot = evaluate(
        args.policy, mjcf, changes, args.envs, args.seed, jobs=args.jobs, progress=not args.json
    )
    report["policy"] = args.policy
    report["mjcf"] = mjcf
    report["changes"] = changes
    report["checks"] = [
        {"label": l, "value": v, "bound": b, "at_most": a, "ok": ok} for l, v, b, a, ok in checks(report, gait)
    ]
    report["meets_targets"] = all(c["ok"] for c in report["checks"])
    if gait is not None:
        report["gait"] = {k: gait[k] for k in ["lin_vel_error", "yaw_rate_error", "fall_rate", "push_survival"]}
    report["trace_interval_s"] = TRACE_INTERVAL_S
    report["velocity_traces"] = interval_means(traces, contract["control"]["dt"])
    report = plain(report)
    if args.out:
        write_json_atomic(args.out, report)
    plot = os.path.splitext(args.policy)[0] + "_sim2sim.png" if args.plot is None else args.plot
    plot_error = None
    if plot:
        with tempfile.TemporaryDirectory() as d:
            report_path = args.out or os.path.join(d, "sim2sim.json")
            if not args.out:
                with open(report_path, "w") as f:
                    json.dump(report, f)
            plot_error = velocity_plot(plot, report_path, args.gait_eval, find_gait(args.gait))
        if plot_error:
            print(f"sim2sim_mujoco: no plot: {plot_error}", file=sys.stderr)
        else:
            report["plot"] = plot
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        header = (
            f"sim2sim: {args.policy} in MuJoCo {mujoco.__version__} on {mjcf}"
            f"{' with ' + ', '.join(f'{k}={v}' for k, v in changes.items()) if changes else ''}; "
            f"{report['envs_per_scenario']} environments per scenario, seed {args.seed}, "
            f"PD at every {robot.m.opt.timestep * 1000:g} ms step"
        )
        print(table(report, gait, header))
        if plot and not plot_error:
            print(f"wrote {plot}")
    return 0 if report["meets_targets"] else 1


def main_terrain(args):
    """`--terrain DIR`: the courses, side by side with gait eval --terrain's JSON."""
    # sim2sim_terrain imports this module by name: let it find this one
    # (run as __main__), so that both share one InputError and Env.
    sys.modules.setdefault("sim2sim_mujoco", sys.modules[__name__])
    import sim2sim_terrain as st

    try:
        session, contract = load_contract(args.policy)
        mjcf = args.mjcf or default_mjcf()
        terrain = st.load_terrain(args.terrain)
        model = st.model_on_terrain(mjcf, terrain)
        robot = Robot(mjcf, contract, args, model=model)
        ground = st.Ground(robot.m, terrain["range"][1] + 1.0)
        gait = None
        if args.gait_eval_terrain:
            try:
                gait = json.load(open(args.gait_eval_terrain))
            except (OSError, json.JSONDecodeError) as e:
                raise InputError(f"{args.gait_eval_terrain}: not gait eval --terrain's JSON ({e})")
            if "courses" not in gait:
                raise InputError(f"{args.gait_eval_terrain}: not gait eval --terrain's JSON (no 'courses')")
            # A report from before --spread put every robot on the centre line.
            gait_spread = gait.get("spread_m", 0.0)
            if args.spread is None:
                args.spread = gait_spread
            if abs(gait_spread - args.spread) > 1e-9:
                raise InputError(f"{args.gait_eval_terrain}: gait's robots started spread ±{gait_spread} m, "
                                 f"these ±{args.spread} m (give the same --spread to both)")
        if any(b["name"] == "height_scan" for b in contract["observation"]) and "height_scan" not in contract:
            raise InputError(f"{args.policy}: the policy reads a height scan but its contract has no "
                             "'height_scan' grid (export it with a current `gait export`)")
    except InputError as e:
        print(f"sim2sim_mujoco: {e}", file=sys.stderr)
        return 2
    if args.spread is None:
        args.spread = GAIT_EVAL_SPREAD_M
    if not 0.0 <= args.spread <= 2.0:
        print(f"sim2sim_mujoco: --spread {args.spread}: robots start within ±2 m of a course's centre line "
              "(the courses are 6 m wide)", file=sys.stderr)
        return 2
    report = st.evaluate_courses(session, contract, robot, ground, terrain, max(1, args.envs), args.seed,
                                 spread=args.spread, progress=not args.json)
    report.update({"policy": args.policy, "mjcf": mjcf, "terrain": args.terrain,
                   "mujoco_version": mujoco.__version__})
    if gait is not None:
        report["gait"] = gait["courses"]
    report = plain(report)
    if args.out:
        write_json_atomic(args.out, report)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        header = (f"sim2sim courses: {args.policy} in MuJoCo {mujoco.__version__} on {mjcf} with "
                  f"{args.terrain}; {args.envs} robots a course spread ±{args.spread} m, seed {args.seed}")
        print(st.table(report, gait, header))
    return 0


if __name__ == "__main__":
    sys.exit(main())
