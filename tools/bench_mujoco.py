#!/usr/bin/env python3
"""Times MuJoCo on a URDF robot on a floor, for `gait bench sim` (which embeds this
file and tools/mujoco_go2.py and runs them in the same session): one thread,
mujoco.rollout (the stepping loop in C++), random PD targets held for each policy
step, MuJoCo's default solver settings. Prints one JSON object.

    python3 tools/bench_mujoco.py ROBOT.urdf TIMESTEP SUBSTEPS
"""
import json
import os
import sys
import time

import mujoco
import numpy as np
from mujoco import rollout

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from mujoco_go2 import default_pose, load_urdf_text  # noqa: E402


def main():
    path, timestep, substeps = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
    model = load_urdf_text(open(path).read(), True, timestep=timestep, iterations=100, tolerance=1e-8)
    data = mujoco.MjData(model)
    stand = np.array(default_pose(model))
    data.qpos[:3] = [0, 0, 0.42]
    data.qpos[3:7] = [1, 0, 0, 0]
    data.qpos[7:] = stand
    state = np.zeros(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    rng = np.random.default_rng(0)
    policy_steps = 500
    targets = stand + rng.uniform(-0.3, 0.3, (policy_steps, model.nu))
    control = np.repeat(targets, substeps, axis=0)[None]
    nstep = control.shape[1]
    samples = []
    with rollout.Rollout(nthread=0) as r:
        r.rollout(model, data, state[None], control, nstep=nstep)  # warm up
        for _ in range(5):
            start = time.perf_counter()
            r.rollout(model, data, state[None], control, nstep=nstep)
            samples.append((time.perf_counter() - start) / nstep * 1e6)
    print(json.dumps({
        "mujoco_version": mujoco.__version__,
        "us_per_substep": float(np.median(samples)),
        "samples_us_per_substep": samples,
        "substeps_timed": nstep,
        "threads": 1,
    }))


if __name__ == "__main__":
    main()
