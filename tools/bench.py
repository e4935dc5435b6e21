"""Per-stage CPU timings of skeletonize and envelope, medians over validation shapes.

The engine gets each shape's normals, so the medial refinement runs, as for a mesh.

    python tools/bench.py            # 30 shapes, torch's default thread count
    python tools/bench.py --threads 1
    python tools/bench.py --backend numpy   # the torch-free inference path (Linux x64 + Blender 5.1+)
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import shapenet  # noqa: E402

from point2skeleton_addon.core import envelope, skeletonize  # noqa: E402
from point2skeleton_addon.core.inference import load_network  # noqa: E402

STAGES = ("prepare", "network", "graph", "refine", "mesh")
ENGINE = "network+graph+refine+mesh"
FIXED_LEVEL_2 = {"resolution": 2, "edge_fraction": 0.0}  # every primitive an icosphere of level 2


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, default=shapenet.DEFAULT_DATA)
    p.add_argument("--shapes", type=int, default=30)
    p.add_argument("--threads", type=int, default=0)
    p.add_argument("--backend", choices=("torch", "numpy"), help="network backend (default: torch if it imports)")
    args = p.parse_args(argv)
    if args.backend:
        os.environ["POINT2SKELETON_BACKEND"] = args.backend
    if args.threads:
        torch.set_num_threads(args.threads)
    data = shapenet.load(args.data, "val")
    pick = np.random.default_rng(0).choice(len(data.points), args.shapes, replace=False)
    skeletonize(data.points[pick[0]], normals=data.normals[pick[0]])  # load the model, warm up
    rows, env_wt, env_wt1, env_prim = [], [], [], []
    for i in pick:
        t: dict = {}
        skel = skeletonize(data.points[i], normals=data.normals[i], timings=t)
        t["total"] = sum(t[s] for s in STAGES)
        t[ENGINE] = t["total"] - t["prepare"]
        rows.append(t)
        for watertight, kw, out in ((True, {}, env_wt), (True, FIXED_LEVEL_2, env_wt1), (False, {}, env_prim)):
            start = time.perf_counter()
            envelope(skel, watertight=watertight, **kw)
            out.append(1000 * (time.perf_counter() - start))
    big = np.random.default_rng(1).normal(size=(100_000, 3))
    t_big: dict = {}
    skeletonize(big, timings=t_big)

    print(f"backend: {load_network().backend}, torch threads: {torch.get_num_threads()}, {len(rows)} validation "
          "shapes of 2000 points, median ms")
    print("| stage | median ms | p90 ms |")
    print("| --- | --- | --- |")
    for key in (*STAGES, ENGINE, "total"):
        v = [r[key] for r in rows]
        print(f"| {key} | {np.median(v):.1f} | {np.percentile(v, 90):.1f} |")
    print(f"| envelope, watertight (default levels) | {np.median(env_wt):.1f} | {np.percentile(env_wt, 90):.1f} |")
    print(f"| envelope, watertight, every primitive level 2 | {np.median(env_wt1):.1f} | "
          f"{np.percentile(env_wt1, 90):.1f} |")
    print(f"| envelope, primitives | {np.median(env_prim):.1f} | {np.percentile(env_prim, 90):.1f} |")
    print(f"| prepare, 100k points | {t_big['prepare']:.1f} | |")


if __name__ == "__main__":
    main()
