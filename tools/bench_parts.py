"""What segmentation adds to skeletonize: ``core.parts.segment`` timed on a given skeleton, for a
2000-point cloud and a mesh of about 100k faces (a subdivided union). Run:
``.venv/bin/python -m tools.bench_parts [--write-docs]`` (into docs/performance.md)."""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import trimesh

from tools import docs_page
from tools.evaluate_parts import labelled_cloud, labelled_union

REPEATS = 5


def _best(fn) -> float:
    """The least of ``REPEATS`` wall-clock milliseconds of ``fn()``."""
    out = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        fn()
        out.append(1000 * (time.perf_counter() - t))
    return min(out)


def main() -> None:
    from point2skeleton_addon.core.engine import skeletonize
    from point2skeleton_addon.core.parts import segment

    p = argparse.ArgumentParser(description="Segmentation timings.")
    docs_page.add_options(p, "performance.md")
    args = p.parse_args()
    points, _ = labelled_cloud("animal", 2000)
    mesh, _ = labelled_union("animal")
    while len(mesh.faces) < 100_000:
        mesh = mesh.subdivide()
    mesh = trimesh.Trimesh(mesh.vertices, mesh.faces)
    rows = []
    for name, data in (("2000-point cloud", points), (f"{len(mesh.faces)}-face mesh", mesh)):
        skel = skeletonize(data)
        skel_ms = _best(lambda data=data: skeletonize(data)) if isinstance(data, np.ndarray) else float("nan")
        seg_ms = _best(lambda data=data, skel=skel: segment(data, skel))
        rows.append((name, skel_ms, seg_ms))
    with docs_page.capture() as out:
        print("| input | skeletonize ms | segment ms (given the skeleton) |")
        print("|---|---|---|")
        for name, a, b in rows:
            print(f"| {name} | {'-' if np.isnan(a) else f'{a:.0f}'} | {b:.0f} |")
    load = os.getloadavg()[0]
    docs_page.publish(args, "bench_parts", "parts", out.getvalue(), f"2 shared CPU cores, load average {load:.1f}")


if __name__ == "__main__":
    main()
