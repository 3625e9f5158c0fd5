#!/usr/bin/env python3
"""Checks a terrain written by `gait export --terrain DIR` in MuJoCo: loads
DIR/terrain.xml (the height field DIR/terrain.bin), casts a ray straight down
at each probe point of DIR/terrain.json and compares MuJoCo's surface height
there with gait's. Prints one JSON object; exit status 1 when any differs by
more than 0.1 mm.

    pip install mujoco numpy
    python3 tools/check_terrain_mujoco.py DIR
"""
import json
import pathlib
import sys

import mujoco
import numpy as np


def main():
    d = pathlib.Path(sys.argv[1])
    meta = json.loads((d / "terrain.json").read_text())
    model = mujoco.MjModel.from_xml_path(str(d / "terrain.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    top = meta["range"][1] + 1.0
    geomid = np.zeros(1, dtype=np.int32)
    worst = 0.0
    for x, y, z in meta["probes"]:
        dist = mujoco.mj_ray(model, data, np.array([x, y, top]), np.array([0.0, 0.0, -1.0]),
                             None, 1, -1, geomid)
        hit = top - dist if dist >= 0 else float("nan")
        worst = max(worst, abs(hit - z)) if hit == hit else float("inf")
    out = {"mujoco_version": mujoco.__version__, "probes": len(meta["probes"]),
           "hfield_rows_cols": [int(model.hfield_nrow[0]), int(model.hfield_ncol[0])],
           "max_height_error_m": worst}
    print(json.dumps(out))
    sys.exit(0 if worst <= 1e-4 else 1)


if __name__ == "__main__":
    main()
