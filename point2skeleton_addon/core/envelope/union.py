"""The watertight union of the primitives: every skeletal sphere gets one polytope, an icosphere
with its own fixed pseudo-random rotation, scaled to hold its ball's volume
(``primitives.polytope_scale``: coarse levels for small spheres keep their volume), and each
primitive is the convex hull of its spheres' polytopes (manifold3d).

Primitives that share a sphere share its polytope's vertices and triangles exactly, so their
union (manifold3d's batch boolean) keeps them instead of crossing two tessellations of the same
sphere; only cones and slabs of different primitives cross, and in general position. Before the
union, the primitives that the others cover are left out and pairs merged (``cover``), within
``COVER_DEPTHS`` chord depths of the spheres.
"""

from __future__ import annotations

import numpy as np

from ..skeleton.skeletal_mesh import SkeletalMesh
from ..timing import timed
from .cover import covered_primitives, merged_pairs
from .primitives import (
    polytope_depth,
    polytope_scale,
    primitive_spheres,
    rotations,
    safe_radii,
    sphere_levels,
    unit_sphere,
)

COVER_DEPTHS = 1.0  # primitives covered or merged within this many chord depths of their spheres


def hull_primitives(
    skel: SkeletalMesh, resolution: int, edge_fraction: float, drop_covered: bool = True, timings: dict | None = None
) -> tuple[list, float]:
    """manifold3d Manifolds of the primitives, each the convex hull of its spheres' polytopes (one
    rotated icosphere per skeletal sphere, scaled by ``polytope_scale`` of its level and shared by
    all its primitives), and the diagonal.

    ``drop_covered``: leave out the primitives that the others cover (``covered_primitives``) and
    give pairs whose hull is their union one hull (``merged_pairs``), both within ``COVER_DEPTHS``
    chord depths of the spheres. ``timings``: filled with the ``cover`` and ``hulls`` stages.
    """
    import manifold3d

    with timed(timings, "cover"):
        prims = primitive_spheres(skel)
        c = skel.centers.astype(np.float64)
        radii, diag = safe_radii(skel)
        used = np.unique(prims)
        level = sphere_levels(radii[used], diag, resolution, edge_fraction)
        groups = prims.tolist()
        if drop_covered:
            depth = np.zeros(len(c))
            depth[used] = radii[used] * np.array([polytope_depth(lv) for lv in range(resolution + 1)])[level]
            size = np.zeros(len(c))
            size[used] = np.array([len(unit_sphere(lv)[0]) for lv in range(resolution + 1)])[level]
            prims = prims[~covered_primitives(c, radii, prims, COVER_DEPTHS * depth, size[prims].sum(1))]
            pairs = merged_pairs(c, radii, prims, COVER_DEPTHS * depth)
            alone = np.ones(len(prims), bool)
            alone[pairs.ravel()] = False
            groups = [*prims[alone].tolist(), *np.concatenate([prims[pairs[:, 0]], prims[pairs[:, 1]]], 1).tolist()]
    with timed(timings, "hulls"):
        rot = rotations(len(used))
        polytopes: dict[int, np.ndarray] = {}
        for lv in np.unique(level):
            sel = level == lv
            unit = unit_sphere(int(lv))[0] * polytope_scale(int(lv))
            pts = c[used[sel], None] + radii[used[sel], None, None] * np.einsum("sij,vj->svi", rot[sel], unit)
            polytopes.update(zip(used[sel].tolist(), pts))
        parts = [
            manifold3d.Manifold.hull_points(np.concatenate([polytopes[i] for i in sorted(set(p))])) for p in groups
        ]
    return parts, diag


def manifold_union(parts: list, timings: dict[str, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The union of manifold3d Manifolds ``parts`` as vertices ``(V, 3)`` float64 and triangles
    ``(T, 3)`` int64: closed, 2-manifold, outward-oriented, one body per connected group of parts,
    without the inner shells of enclosed pockets. ``timings``: filled with the ``union`` stage."""
    import manifold3d

    with timed(timings, "union"):
        union = manifold3d.Manifold.batch_boolean(parts, manifold3d.OpType.Add)
        # Criss-crossing sheets can enclose empty pockets; their inner shells (negative volume) would
        # be bodies of their own. Filling them keeps the outer surface: one body per connected skeleton.
        shells = union.decompose()
        if len(shells) > 1:
            union = manifold3d.Manifold.compose([m for m in shells if m.volume() > 0])
        out = union.to_mesh64()
    return np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts, dtype=np.int64)
