#!/usr/bin/env python3
"""Times Pinocchio on a URDF, for `gait bench dynamics` (which embeds this file and
runs it in the same session): M (crba) + nle + Cholesky factor and solve, and aba,
per call, median over repeats. Prints one JSON object.

    python3 tools/bench_pinocchio.py ROBOT.urdf [floating|fixed]
"""
import json
import sys
import time

import numpy as np
import pinocchio as pin


def per_call_us(fn, calls=20000, repeats=7):
    fn()
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        samples.append((time.perf_counter() - start) / calls * 1e6)
    return float(np.median(samples))


def main():
    path, root = sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else "floating"
    model = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer()) if root == "floating" else pin.buildModelFromUrdf(path)
    data = model.createData()
    rng = np.random.default_rng(1)
    q = pin.neutral(model)
    v = rng.uniform(-1, 1, model.nv)
    tau = rng.uniform(-1, 1, model.nv)

    def m_nle_cholesky():
        pin.crba(model, data, q)
        pin.nonLinearEffects(model, data, q, v)
        pin.cholesky.decompose(model, data)
        pin.cholesky.solve(model, data, tau - data.nle)

    noop = per_call_us(lambda: model.nv)
    print(json.dumps({
        "pinocchio_version": pin.__version__,
        "us_per_call_m_nle_cholesky": per_call_us(m_nle_cholesky),
        "us_per_call_aba": per_call_us(lambda: pin.aba(model, data, q, v, tau)),
        "us_python_overhead_per_call": noop,
    }))


if __name__ == "__main__":
    main()
