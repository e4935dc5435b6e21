"""Time the Skeletonize operator from click to result under the bpy module (this checkout's code).

python -m tools.bench_blender   # a 100k-point cloud (not refined: no normals) and a capsule quadruped
                                # mesh (refined with its face normals), without and with an envelope
"""

from __future__ import annotations

import argparse
import os
import time

import bpy
import numpy as np

from point2skeleton_addon import blender
from tests.support.procedural import QUADRUPED, capsules
from tools import docs_page


def cloud(n: int, seed: int) -> bpy.types.Object:
    """A vertex-only mesh of ``n`` points on a chair-like shape (a seat plate and four legs)."""
    rng = np.random.default_rng(seed)
    k = n // 2
    seat = rng.uniform([-0.5, -0.5, 0.86], [0.5, 0.5, 0.94], size=(k, 3))
    a = rng.uniform(0, 2 * np.pi, n - k)
    leg = rng.integers(4, size=n - k)
    cx, cy = np.where(leg % 2, 0.42, -0.42), np.where(leg // 2, 0.42, -0.42)
    legs = np.column_stack([cx + 0.05 * np.cos(a), cy + 0.05 * np.sin(a), rng.uniform(0, 0.86, n - k)])
    mesh = bpy.data.meshes.new("cloud")
    pts = np.vstack([seat, legs]).astype(np.float32)
    mesh.vertices.add(len(pts))
    mesh.vertices.foreach_set("co", pts.ravel())
    obj = bpy.data.objects.new("cloud", mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    docs_page.add_options(p, "performance.md")
    args = p.parse_args(argv)
    blender.register("point2skeleton_addon")
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    rows: dict[str, list[float]] = {}
    for rep in range(6):
        animal = capsules("animal", QUADRUPED)
        faces = len(animal.data.polygons)
        for obj, what in ((cloud(100_000, rep), "100k-point cloud"), (animal, f"mesh of {faces} faces, refined")):
            for label, env in ((what, False), (f"{what} + watertight envelope", True)):
                for o in bpy.context.scene.objects:
                    o.select_set(False)
                obj.select_set(True)
                bpy.context.view_layer.objects.active = obj
                start = time.perf_counter()
                assert bpy.ops.point2skeleton.skeletonize(envelope=env) == {"FINISHED"}
                elapsed = time.perf_counter() - start
                if rep:  # the first run loads the model
                    rows.setdefault(label, []).append(1000 * elapsed)
                for o in list(bpy.data.objects):
                    if o.name.startswith(f"{obj.name}_"):
                        bpy.data.objects.remove(o)
            bpy.data.objects.remove(obj)
    with docs_page.capture() as out:
        print("| operator run (click to result) | median ms | max ms |")
        print("| --- | --- | --- |")
        for label, v in rows.items():
            print(f"| {label} | {np.median(v):.0f} | {np.max(v):.0f} |")
    docs_page.publish(
        args,
        "bench_blender",
        "operator",
        out.getvalue(),
        f"bpy {bpy.app.version_string}, load average {os.getloadavg()[0]:.1f}",
    )


if __name__ == "__main__":
    main()
