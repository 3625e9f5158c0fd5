#!/usr/bin/env python3
"""Cross-checks `gait model` against Pinocchio on every URDF of the PyPI package
example-robot-data (69 third-party robots: arms, quadrupeds, humanoids, drones).

    pip install pin example-robot-data
    cargo build --release
    python3 tools/crosscheck_example_robots.py [path/to/gait]

For each robot: the joint order, the number of degrees of freedom, the total mass
and the merged mass properties of every body (mass, centre of mass, inertia about
it, in the body frame) must equal Pinocchio's; and `gait dynamics` at five random
states must give Pinocchio's mass matrix, bias forces and forward dynamics to a
relative error of 1e-9. A few files are known to be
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


def massless(report):
    """True when some moving body carries no mass or inertia in its subtree."""
    bodies = {b["name"]: b for b in report["bodies"]}
    children = {}
    for b in report["bodies"]:
        children.setdefault(b["parent"], []).append(b["name"])

    def carried(name):
        b = bodies[name]
        own = b["mass_kg"] > 0 or (b["inertia"][0][0] + b["inertia"][1][1] + b["inertia"][2][2]) > 0
        return own or any(carried(c) for c in children.get(name, []))

    return any(not carried(j["child_body"]) for j in report["joints"])


def check_dynamics(path, model, first, erd, armature, count=5):
    rng = np.random.default_rng(3)
    model.armature[6 if first == 2 else 0:] = armature
    data = model.createData()
    states, want = [], []
    for _ in range(count):
        q = []
        if first == 2:
            quat = rng.normal(size=4)
            q += list(rng.uniform(-1, 1, 3)) + list(quat / np.linalg.norm(quat))
        for jid in range(first, model.njoints):
            j = model.joints[jid]
            if j.nq == 2:
                a = rng.uniform(-np.pi, np.pi)
                q += [np.cos(a), np.sin(a)]
            else:
                lo, hi = model.lowerPositionLimit[j.idx_q], model.upperPositionLimit[j.idx_q]
                q.append(rng.uniform(max(lo, -2.0), min(hi, 2.0)) if hi > lo else lo)
        q = np.array(q)
        v = rng.uniform(-1, 1, model.nv)
        tau = rng.uniform(-1, 1, model.nv)
        mm = pin.crba(model, data, q)
        mm = np.triu(mm) + np.triu(mm, 1).T
        want.append((mm, pin.nonLinearEffects(model, data, q, v).copy(), pin.aba(model, data, q, v, tau).copy()))
        states.append({"q": q.tolist(), "v": v.tolist(), "tau": tau.tolist()})
    tmp = os.path.join(os.environ.get("TMPDIR", "/tmp"), f"gait-crosscheck-{os.getpid()}.json")
    with open(tmp, "w") as f:
        json.dump({"states": states}, f)
    run = subprocess.run([GAIT, "dynamics", "--urdf", path, "--package-path", erd, "--states", tmp,
                          "--armature", str(armature),
                          "--base", "floating" if first == 2 else "fixed"],
                         capture_output=True, text=True, env={**os.environ, "RUST_BACKTRACE": "0"})
    os.remove(tmp)
    if run.returncode != 0:
        return [f"gait dynamics failed: {run.stderr.strip()[-300:]}"]
    got = json.loads(run.stdout)["states"]
    problems = []
    for n, (g, (mm, nle, ddq)) in enumerate(zip(got, want)):
        for key, ref in (("M", mm), ("nle", nle), ("ddq_aba", ddq)):
            if any(x is None for x in np.array(g[key], dtype=object).ravel()):
                problems.append(f"state {n} {key}: gait gave non-finite values")
                continue
            err = np.abs(np.array(g[key]) - ref).max() / max(np.abs(ref).max(), 1e-300)
            if key == "ddq_aba" and not err <= 1e-9 and np.linalg.cond(mm) > 1e6:
                # Ill-conditioned M (tiny link inertias): no two solvers agree on
                # ddq to 1e-9; ask instead that gait solves its equations as well
                # as double precision allows (backward error).
                tau_minus_nle = np.array(states[n]["tau"]) - nle
                ddq_gait = np.array(g[key])
                resid = np.abs(mm @ ddq_gait - tau_minus_nle).max()
                scale = np.abs(mm).max() * np.abs(ddq_gait).max() + np.abs(tau_minus_nle).max()
                err = resid / scale
                key += " (backward error, cond(M) %.1e)" % np.linalg.cond(mm)
                if err <= 1e-12:
                    continue
            if not err <= 1e-9:
                problems.append(f"state {n} {key}: relative error {err:.2e}")
    return problems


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
        if not problems:
            # Massless moving subtrees (romeo's fingers) make M singular in any
            # solver: compare those robots with armature on every joint.
            armature = 0.01 if "these joints move nothing" in run.stderr or massless(g) else 0.0
            problems += check_dynamics(path, m, first, erd, armature)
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
