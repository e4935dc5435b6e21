"""Make the bundled sample: a procedurally built chair (sheets: seat and back; curves: legs),
sampled to 2000 surface points with their outward normals, written as a point-cloud PLY
(``x y z nx ny nz``).

    python -m tools.make_sample tools/samples/chair.ply
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import trimesh
from plyfile import PlyData, PlyElement


def chair() -> trimesh.Trimesh:
    seat = trimesh.creation.box(extents=[1.0, 1.0, 0.08])
    seat.apply_translation([0, 0, 0.9])
    back = trimesh.creation.box(extents=[1.0, 0.08, 1.0])
    back.apply_translation([0, 0.46, 1.44])
    legs = []
    for x in (-0.42, 0.42):
        for y in (-0.42, 0.42):
            leg = trimesh.creation.cylinder(radius=0.05, height=0.88, sections=24)
            leg.apply_translation([x, y, 0.44])
            legs.append(leg)
    return trimesh.boolean.union([seat, back, *legs], engine="manifold")


def main(out: str) -> None:
    mesh = chair()
    points, face = trimesh.sample.sample_surface(mesh, 2000, seed=7)
    table = np.hstack([points, mesh.face_normals[face]]).astype(np.float32)
    vertex = np.empty(len(table), dtype=[(k, "f4") for k in ("x", "y", "z", "nx", "ny", "nz")])
    for i, k in enumerate(vertex.dtype.names):
        vertex[k] = table[:, i]
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    PlyData([PlyElement.describe(vertex, "vertex")]).write(out)
    print(f"wrote {out}: {len(points)} points")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("output", nargs="?", default="tools/samples/chair.ply", help="the PLY file to write")
    main(parser.parse_args().output)
