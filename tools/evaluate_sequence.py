"""One skeleton across poses, measured by the meshes' own correspondence (the same vertex order
in every pose): how many surface vertices keep their sphere, whether the centers stay inside,
pieces, and the error of the rig fitted to the poses; beside the rigid-carry baseline.

Usage:
    .venv/bin/python -m tools.evaluate_sequence [--only crane wolf bend] [--no-rig] [--write-docs]

A vertex's sphere is the nearest by ``|x - c| - r``; agreement is the share of vertices whose
sphere in a pose is the one they have in the reference pose (the other poses' mean and
minimum). Inside is the exact winding number of the pose's triangles above 0.5
(``core.sequence.measure.mesh_winding(exact=True)``; the wolf is not watertight, where a ray
test is unreliable). The baseline carries each sphere of the same reference skeleton rigidly by
the Kabsch fit of its cell's vertices, radius kept. The rig error is the mean distance of the
posed rig's vertices to the pose, over the reference pose's bounding-box diagonal.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import trimesh

from point2skeleton_addon.core.engine import skeletonize
from point2skeleton_addon.core.geometry.measure import bbox_diagonal
from point2skeleton_addon.core.sequence import SequenceOptions, skeletonize_sequence
from point2skeleton_addon.core.sequence.measure import (
    mesh_winding,
    nearest_sphere,
    pieces,
    vertex_agreement,
    weighted_kabsch,
)
from point2skeleton_addon.core.skeleton.loops import betti1
from tools import docs_page

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "characters"
SEQUENCES = {"crane": "crane/mesh_*.obj", "wolf": "wolf/wolf-*.obj"}


def bent_capsule(poses: int = 4) -> list[trimesh.Trimesh]:
    """A procedural sequence: a capsule (radius 0.1, 1.6 long along z) bending at its middle
    by 0 to 90 degrees about x, the upper half rotated with a smooth blend over 0.2 around the
    joint, edges at most 0.03 long; the same vertices in every pose."""
    capsule = trimesh.creation.capsule(height=1.4, radius=0.1, count=[32, 16])
    fine = trimesh.remesh.subdivide_to_size(capsule.vertices, capsule.faces, max_edge=0.03)
    base = trimesh.Trimesh(fine[0], fine[1], process=True)
    z = base.vertices[:, 2]
    t = np.clip((z + 0.1) / 0.2, 0, 1)
    blend = t * t * (3 - 2 * t)
    out = []
    for angle in np.linspace(0, np.pi / 2, poses):
        a = angle * blend
        v = base.vertices.copy()
        v[:, 1], v[:, 2] = (
            np.cos(a) * base.vertices[:, 1] - np.sin(a) * z,
            np.sin(a) * base.vertices[:, 1] + np.cos(a) * z,
        )
        out.append(trimesh.Trimesh(v, base.faces, process=False))
    return out


def load(name: str) -> list[trimesh.Trimesh]:
    """The poses of sequence ``name`` (a folder of ``DATA``, or ``bend``: ``bent_capsule``)."""
    if name == "bend":
        return bent_capsule()
    files = sorted(DATA.glob(SEQUENCES[name]))
    if not files:
        raise SystemExit(f"no poses of {name} under {DATA}")
    return [read_mesh(f) for f in files]


def read_mesh(path: Path) -> trimesh.Trimesh:
    """The mesh in ``path``, its vertices in the file's order."""
    mesh = trimesh.load(path, force="mesh", process=False)
    assert isinstance(mesh, trimesh.Trimesh)
    return mesh


def rigid_carry(vertices: np.ndarray, reference: int, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """The baseline's centers ``(P, N, 3)``: each sphere carried by the Kabsch fit of its cell."""
    cell = nearest_sphere(vertices[reference], centers, radii)
    member = (cell[None, :] == np.arange(len(centers))[:, None]).astype(np.float64)  # (N, V)
    out = np.empty((len(vertices), len(centers), 3))
    for p in range(len(vertices)):  # the poses; spheres and vertices are vectorized
        rot, trans, _ = weighted_kabsch(vertices[reference][None], vertices[p][None], member)
        out[p] = np.einsum("nij,nj->ni", rot, centers) + trans
    return out


def inside_share(vertices: np.ndarray, faces: np.ndarray, centers: np.ndarray) -> np.ndarray:
    """Per pose ``(P,)``: the share of centers inside the pose's mesh (exact winding number)."""
    return np.array([(mesh_winding(v, faces, c, exact=True) > 0.5).mean() for v, c in zip(vertices, centers)])


def evaluate(name: str, rig: bool) -> dict:
    meshes = load(name)
    vertices = np.stack([m.vertices for m in meshes]).astype(np.float64)
    faces = np.asarray(meshes[0].faces)
    skeletonize(meshes[0])  # the model loaded and warm: the seconds are the sequence's own
    start = time.perf_counter()
    seq = skeletonize_sequence(meshes, SequenceOptions(correspondence="vertices", rig=rig))
    seconds = time.perf_counter() - start
    others = np.arange(len(meshes)) != seq.reference
    agree = vertex_agreement(vertices, seq.centers, seq.radii, seq.reference)[others]
    ref = seq.pose(seq.reference)
    base_c = rigid_carry(vertices, seq.reference, ref.centers, ref.radii)
    base_r = np.broadcast_to(ref.radii, base_c.shape[:2])
    base_agree = vertex_agreement(vertices, base_c, base_r, seq.reference)[others]
    errors = seq.rig.errors[others] if seq.rig is not None else np.full(1, np.nan)
    return {
        "name": name,
        "poses": len(meshes),
        "vertices": vertices.shape[1],
        "spheres": seq.centers.shape[1],
        "reference": seq.reference,
        "agree": agree,
        "base_agree": base_agree,
        "inside": inside_share(vertices, faces, seq.centers),
        "base_inside": inside_share(vertices, faces, base_c),
        "pieces": pieces(seq.centers.shape[1], seq.edges, seq.faces),
        "loops": betti1(seq.centers[seq.reference], seq.edges, seq.faces),  # one set of links for every pose
        "rig": errors,
        "bones": len(seq.rig.names) if seq.rig is not None else 0,
        "seconds": seconds,
        "diag": bbox_diagonal(vertices[seq.reference]),
    }


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--only", nargs="*", default=None, help="sequences: crane, wolf, bend (default all)")
    p.add_argument("--no-rig", action="store_true", help="leave the rig out (faster)")
    docs_page.add_options(p, "quality.md")
    args = p.parse_args(argv)
    rows = [evaluate(n, not args.no_rig) for n in (args.only or [*SEQUENCES, "bend"])]
    with docs_page.capture() as out:
        print(
            "| sequence | poses | vertices | spheres | reference | vertex agreement mean (min) | baseline mean (min) "
            "| centers inside, worst pose | baseline inside, worst | pieces per pose | unfilled loops "
            "| rig error mean (max) | bones | seconds |"
        )
        print("| --- " * 14 + "|")
        for r in rows:
            print(
                f"| {r['name']} | {r['poses']} | {r['vertices']} | {r['spheres']} | {r['reference']} "
                f"| {r['agree'].mean():.3f} ({r['agree'].min():.3f}) "
                f"| {r['base_agree'].mean():.3f} ({r['base_agree'].min():.3f}) "
                f"| {r['inside'].min():.3f} | {r['base_inside'].min():.3f} | {r['pieces']} | {r['loops']} "
                f"| {100 * r['rig'].mean():.2f} % ({100 * r['rig'].max():.2f} %) | {r['bones']} | {r['seconds']:.1f} |"
            )
        print(
            "\nagreement: share of surface vertices whose sphere (nearest by |x - c| - r) is their sphere in the "
            "reference pose, over the other poses; unfilled loops: the links' first Betti number over GF(2) "
            "(the same in every pose; 0 for these genus-0 bodies); rig error: mean vertex distance over the diagonal."
        )
    name = docs_page.slug("sequences", args.only and "+".join(args.only), args.no_rig and "no-rig")
    docs_page.publish(args, "evaluate_sequence", name, out.getvalue(), "2 CPU cores")


if __name__ == "__main__":
    main()
