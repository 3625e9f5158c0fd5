#!/usr/bin/env python3
"""Cross-checks `gait model` against Pinocchio on every URDF of the PyPI package
example-robot-data (69 third-party robots: arms, quadrupeds, humanoids, drones).

    pip install pin example-robot-data
    cargo build --release
    python3 tools/crosscheck_example_robots.py [path/to/gait]

For each robot: the joint order, the number of degrees of freedom, the total mass
and the merged mass properties of every body (mass, centre of mass, inertia about
it, in the body frame) must equal Pinocchio's. A few files are known to be
rejected, for the reason given; they must still be rejected with an error that
names the file and line. Exit status 1 on any difference.
"""
import glob
import json
import os
import subprocess
import sys

import numpy as np
import pinocchio as pin

GAIT = sys.argv[1] if len(sys.argv) > 1 else "target/release/gait"
# Known rejections: (file, the text the error must contain).
EXPECTED_ERRORS = {
    "ur_description/urdf/ur3.urdf": "the robot has no links",  # an empty xacro output
    "romeo_description/urdf/romeo_laas_small.urdf": "link 'body': the inertia tensor is not positive",
    "tiago_description/robots/tiago.urdf": "link 'base_antenna_left_link': the inertia tensor is not positive",
    "tiago_description/robots/tiago_dual.urdf": "link 'base_antenna_left_link': the inertia tensor is not positive",
    "tiago_description/robots/tiago_no_hand.urdf": "link 'base_antenna_left_link': the inertia tensor is not positive",
}


def robots_dir():
    import cmeel  # installed with pin

    for base in [os.path.dirname(os.path.dirname(cmeel.__file__))]:
        d = os.path.join(base, "cmeel.prefix", "share", "example-robot-data", "robots")
        if os.path.isdir(d):
            return d
    sys.exit("example-robot-data not found: pip install example-robot-data")


def main():
    erd = robots_dir()
    files = sorted(glob.glob(erd + "/**/*.urdf", recursive=True))
    failures, checked = [], 0
    for path in files:
        rel = os.path.relpath(path, erd)
        run = subprocess.run([GAIT, "model", "--json", "--urdf", path, "--package-path", erd],
                             capture_output=True, text=True, env={**os.environ, "RUST_BACKTRACE": "0"})
        if rel in EXPECTED_ERRORS:
            want = EXPECTED_ERRORS[rel]
            if run.returncode == 0 or want not in run.stderr or path not in run.stderr:
                failures.append(f"{rel}: expected an error containing {want!r}, got: {run.stderr.strip()[-300:]}")
            continue
        if run.returncode != 0:
            failures.append(f"{rel}: gait failed: {run.stderr.strip()[-300:]}")
            continue
        g = json.loads(run.stdout)
        floating = g["root_joint"] == "floating"
        m = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer()) if floating else pin.buildModelFromUrdf(path)
        first = 2 if floating else 1
        problems = []
        names = list(m.names)[first:]
        if names != [j["name"] for j in g["joints"]]:
            problems.append("joint order differs")
        if m.nv != g["nv"]:
            problems.append(f"nv {g['nv']} vs {m.nv}")
        mass = sum(i.mass for i in m.inertias)
        if abs(mass - g["total_mass_kg"]) > 1e-9 * max(1.0, mass):
            problems.append(f"total mass {g['total_mass_kg']} vs {mass}")
        for body, jid in zip(g["bodies"], range(first - 1, m.njoints)):
            ref = m.inertias[jid]
            scale = max(1.0, ref.mass)
            if abs(body["mass_kg"] - ref.mass) > 1e-9 * scale:
                problems.append(f"body {body['name']} mass {body['mass_kg']} vs {ref.mass}")
            elif ref.mass > 0 and np.abs(np.array(body["com"]) - ref.lever).max() > 1e-9:
                problems.append(f"body {body['name']} com {body['com']} vs {ref.lever}")
            elif np.abs(np.array(body["inertia"]) - ref.inertia).max() > 1e-9 * max(1e-6, np.abs(ref.inertia).max()):
                problems.append(f"body {body['name']} inertia differs")
        if problems:
            failures.append(f"{rel}: " + "; ".join(problems[:4]))
        checked += 1
    print(f"example-robot-data: {checked} robots equal to Pinocchio, "
          f"{len(EXPECTED_ERRORS)} rejected as expected, {len(failures)} failures, of {len(files)} files")
    for f in failures:
        print("  FAIL", f)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
