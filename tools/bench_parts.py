"""What segmentation adds to skeletonize: ``core.parts.segment`` timed on a given skeleton, for a
2000-point cloud (the animal union's samples) and a mesh of about 100k faces (the chair union
subdivided four times), beside skeletonize's own time. Run:
``.venv/bin/python -m tools.bench_parts [--write-docs]`` (into docs/performance.md)."""

from __future__ import annotations

import argparse
import os
import time

import trimesh

from tools import docs_page
from tools.evaluate_parts import labelled_cloud, labelled_union

REPEATS = 5


def _best(fn, repeats: int = REPEATS) -> tuple[float, float]:
    """The least of ``repeats`` runs of ``fn()``: wall-clock and this process's CPU milliseconds
    (the CPU time does not grow when other work shares the cores)."""
    wall, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(1000 * (time.perf_counter() - t))
        cpu.append(1000 * (time.process_time() - c))
    return min(wall), min(cpu)


def _fresh(data):
    """A mesh rebuilt without trimesh's caches (its face adjacency is part of what segment costs);
    points as they are."""
    if isinstance(data, trimesh.Trimesh):
        return trimesh.Trimesh(data.vertices, data.faces, process=False)
    return data


def main() -> None:
    from point2skeleton_addon.core.engine import skeletonize
    from point2skeleton_addon.core.parts import segment

    p = argparse.ArgumentParser(description="Segmentation timings.")
    docs_page.add_options(p, "performance.md")
    args = p.parse_args()
    points, _ = labelled_cloud("animal", 2000)
    mesh, _ = labelled_union("chair")
    while len(mesh.faces) < 100_000:
        mesh = mesh.subdivide()
    mesh = trimesh.Trimesh(mesh.vertices, mesh.faces)
    rows = []
    for name, data, repeats in (("2000-point cloud", points, REPEATS), (f"{len(mesh.faces)}-face mesh", mesh, 1)):
        skel = skeletonize(data)
        skel_ms, skel_cpu = _best(lambda data=data: skeletonize(data), repeats)
        seg_ms, seg_cpu = _best(lambda data=data, skel=skel: segment(_fresh(data), skel))
        rows.append((name, skel_ms, skel_cpu, seg_ms, seg_cpu))
    with docs_page.capture() as out:
        print("| input | skeletonize ms (CPU ms) | segment ms, given the skeleton (CPU ms) | added |")
        print("|---|---|---|---|")
        for name, a, a_cpu, b, b_cpu in rows:
            print(f"| {name} | {a:.0f} ({a_cpu:.0f}) | {b:.0f} ({b_cpu:.0f}) | {b / a:.0%} |")
    load = os.getloadavg()[0]
    docs_page.publish(args, "bench_parts", "parts", out.getvalue(), f"2 shared CPU cores, load average {load:.1f}")


if __name__ == "__main__":
    main()
