#!/usr/bin/env python3
"""The README's transfer table: one policy in gait and in MuJoCo under the same changes.

    python3 tools/transfer_table.py CHECKPOINT POLICY.onnx [--gait target/release/gait]
        [--envs 32] [--seeds 7 8 9] [--mjcf SCENE.xml]

Rows: gait at its nominal physics; gait with Menagerie's actuator (joint damping 2, friction
loss 0.2) and with damping 0 and 4; MuJoCo on Menagerie's Go2 as it ships, with damping 0,
with damping 4, and with a pyramidal cone and impratio 1. Every row is the mean over the
seeds (gait eval's start seeds). Prints a Markdown table of the eval metrics.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import sim2sim_mujoco as s2s  # noqa: E402

KEYS = ["lin_vel_error", "yaw_rate_error", "height_error", "fall_rate", "push_survival",
        "jump_apex_m", "upright_landings"]


def gait_row(binary, checkpoint, envs, seed, sets):
    with tempfile.TemporaryDirectory() as out:
        cmd = [binary, "eval", "--checkpoint", checkpoint, "--envs", str(envs), "--seed", str(seed),
               "--json", "--out", out]
        for s in sets:
            cmd += ["--set", s]
        return json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)


def mujoco_row(onnx, mjcf, envs, seed, **changes):
    report, _, _, _ = s2s.evaluate(onnx, mjcf, changes, envs, seed, jobs=os.cpu_count() or 1,
                                   progress=False)
    return report


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("checkpoint")
    ap.add_argument("onnx")
    ap.add_argument("--gait", default="target/release/gait")
    ap.add_argument("--envs", type=int, default=32)
    ap.add_argument("--seeds", type=int, nargs="+", default=[7, 8, 9])
    ap.add_argument("--mjcf", default=s2s.default_mjcf())
    ap.add_argument("--json", default=None, help="also write the rows as JSON here")
    a = ap.parse_args()
    menagerie = ["sim.damping=2.0", "sim.frictionloss=0.2"]
    rows = [
        ("gait", lambda s: gait_row(a.gait, a.checkpoint, a.envs, s, [])),
        ("gait, Menagerie's actuator (damping 2, friction loss 0.2)",
         lambda s: gait_row(a.gait, a.checkpoint, a.envs, s, menagerie)),
        ("gait, damping 0, friction loss 0.2",
         lambda s: gait_row(a.gait, a.checkpoint, a.envs, s, ["sim.damping=0.0", "sim.frictionloss=0.2"])),
        ("gait, damping 4, friction loss 0.2",
         lambda s: gait_row(a.gait, a.checkpoint, a.envs, s, ["sim.damping=4.0", "sim.frictionloss=0.2"])),
        ("MuJoCo Menagerie", lambda s: mujoco_row(a.onnx, a.mjcf, a.envs, s)),
        ("Menagerie, damping 0", lambda s: mujoco_row(a.onnx, a.mjcf, a.envs, s, damping=0.0)),
        ("Menagerie, damping 4 (doubled)", lambda s: mujoco_row(a.onnx, a.mjcf, a.envs, s, damping=4.0)),
        ("Menagerie, pyramidal cone, impratio 1",
         lambda s: mujoco_row(a.onnx, a.mjcf, a.envs, s, cone="pyramidal", impratio=1.0)),
    ]
    results = []
    print("| setting | lin error (m/s) | yaw error (rad/s) | height error (m) | falls | worst scenario's falls "
          "| push survival | jump apex (m) | upright landings | forward 0.5 / 1.0 / 1.5 / 2.0 (m/s) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, run in rows:
        reports = [run(s) for s in a.seeds]
        mean = {k: sum(r[k] for r in reports) / len(reports) for k in KEYS}
        worst = max(max(sc["fall_rate"] for sc in r["scenarios"]) for r in reports)
        fwd = []
        for target in ["forward 0.5", "forward 1.0", "forward 1.5", "forward 2.0"]:
            vals = [sc["mean_vx"] for r in reports for sc in r["scenarios"] if sc["name"] == target]
            fwd.append(sum(vals) / len(vals))
        results.append({"setting": name, "seeds": a.seeds, "envs": a.envs, **mean,
                        "worst_scenario_fall_rate": worst, "forward": fwd})
        print(f"| {name} | {mean['lin_vel_error']:.3f} | {mean['yaw_rate_error']:.3f} | "
              f"{mean['height_error']:.3f} | {mean['fall_rate'] * 100:.1f} % | {worst * 100:.1f} % | "
              f"{mean['push_survival'] * 100:.0f} % | {mean['jump_apex_m']:.3f} | "
              f"{mean['upright_landings'] * 100:.0f} % | {' / '.join(f'{v:.2f}' for v in fwd)} |", flush=True)
    if a.json:
        with open(a.json + ".tmp", "w") as f:
            json.dump(results, f, indent=2)
        os.replace(a.json + ".tmp", a.json)


if __name__ == "__main__":
    main()
