"""The envelope of a skeletal mesh: the union of its interpolated spheres (paper §3,
"Recoverability"), i.e. spheres at vertices, round cones along edges and slabs over faces, each
primitive the convex hull of its 1, 2 or 3 spheres (``primitives``).

*Primitives* (``watertight=False``): each primitive's own closed mesh, every vertex on its
surface (``primitives.primitive_meshes``), concatenated.

*Watertight*: the primitives as convex hulls of their spheres' shared polytopes, fewer of them
where the others cover them or a pair merges (``cover``), joined by manifold3d's batch boolean
(``union``). The boolean still leaves a few needle triangles and vertices a hair apart where caps
cross, which merging close vertices (trimesh's default load, Blender's Merge by Distance) would
tear, so the result is welded (``weld.weld``): edges shorter than ``WELD_FRACTION`` of the
diagonal and the short sides of needle triangles are collapsed, and needles that remain get their
longest edge flipped, each only where the surface stays a closed 2-manifold, no triangle turns
over and the shape stays (a vertex only moves onto a neighbour within that distance of its new
triangles' planes).

The closed-form distance to the true envelope is ``distance.envelope_distance``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import trimesh

from ..errors import InputError
from ..skeleton.skeletal_mesh import SkeletalMesh
from ..timing import timed
from .primitives import EDGE_FRACTION, MAX_RESOLUTION, primitive_meshes
from .union import hull_primitives, manifold_union
from .weld import weld

WELD_FRACTION = 1e-5  # watertight: no edge shorter, no triangle thinner, of the bounding-box diagonal

__all__ = ["envelope"]


def envelope(
    skel: SkeletalMesh,
    *,
    resolution: int = 3,
    edge_fraction: float = EDGE_FRACTION,
    watertight: bool = True,
    drop_covered: bool = True,
    fitted: bool = True,
    timings: dict[str, float] | None = None,
) -> trimesh.Trimesh:
    """The interpolated sphere/cone/slab surface of a skeletal mesh.

    Args:
        skel: the skeletal mesh (its units are kept).
        resolution: the finest icosphere subdivision of a sphere (0-5; 2 has 162 directions).
        edge_fraction: the longest edge wanted on a primitive's spheres, as a fraction of the
            bounding-box diagonal; each sphere (watertight) or primitive takes the coarsest
            subdivision (at most ``resolution``) that meets it, so small spheres get fewer
            triangles (watertight, their polytopes scaled to keep the balls' volume). 0 gives
            every one ``resolution``.
        watertight: the union of all primitives as one closed, 2-manifold, outward-oriented
            surface (manifold3d), one body per connected part of the skeleton, without the inner
            shells of enclosed pockets, welded so that no edge is shorter and no triangle
            thinner than ``WELD_FRACTION`` of the diagonal wherever a collapse or a flip could
            remove it (see the module docstring): merging close vertices keeps it closed. False:
            the closed primitives concatenated, overlapping.
        drop_covered: watertight: leave out the cones and slabs that the primitives sharing a
            sphere with them cover, and replace pairs of slabs across an edge (or of cones at a
            sphere) by the hull of their spheres where that hull is their union, both within
            ``union.COVER_DEPTHS`` chord depths of the spheres (fewer primitives: a faster union).
        fitted: give the spheres the skeletal mesh's ``envelope_radii`` where it has them (fitted
            to the input's surface by ``skeletonize``: ``fit.envelope_radii``), so that parts
            whose section is not round keep their volume; False, or without them: the radii.
        timings: if given and watertight, filled with the milliseconds (wall, and ``" cpu"``:
            the process's CPU time) of its stages: ``cover`` (which primitives to leave out or
            merge), ``hulls`` (the primitives' convex hulls),
            ``union`` (the batch boolean and the inner shells' removal) and ``weld``.

    Primitives: every vertex lies on the true envelope. Watertight: every vertex lies on the
    spheres' polytopes, each scaled to hold its ball's volume (``primitives.polytope_scale``):
    at most ``(scale - 1) r`` outside the true envelope (an icosahedron, a small sphere's level
    0: a tenth of its radius; level 3: 0.3 %) and at most the chord depth
    ``r (1 - cos(edge angle))`` inside it; most vertices are the polytopes' own. With
    ``drop_covered``, where a primitive was left out the surface lies up to
    ``union.COVER_DEPTHS`` polytope depths deeper, and where a pair was merged up to as much
    outside. Zero or tiny radii are raised to 0.1% of
    the bounding-box diagonal so every primitive has volume.

    Raises:
        InputError: the skeletal mesh has no vertices or has non-finite centers, or
            ``resolution`` or ``edge_fraction`` is out of range.
    """
    if skel.num_vertices == 0:
        raise InputError("the skeletal mesh is empty: it has no vertices")
    if not np.isfinite(skel.centers).all():
        raise InputError("the skeletal mesh has NaN or infinite centers")
    if not 0 <= resolution <= MAX_RESOLUTION:
        raise InputError(f"envelope resolution must be 0..{MAX_RESOLUTION}, got {resolution}")
    if not edge_fraction >= 0:
        raise InputError(f"envelope edge_fraction must be >= 0, got {edge_fraction}")
    # built about the skeleton's middle and moved back: far from the origin (a georeferenced scan)
    # the hulls and the union would lose the digits that the offset takes up
    origin = (skel.centers.min(0) + skel.centers.max(0)) / 2
    radii = skel.radii if skel.envelope_radii is None or not fitted else skel.envelope_radii
    skel = replace(skel, centers=skel.centers - origin, radii=radii)
    if not watertight:
        verts, faces, offset = [], [], 0
        for v, tris in primitive_meshes(skel, resolution, edge_fraction):
            p, n, _ = v.shape
            verts.append(v.reshape(-1, 3))
            faces.append((tris[None] + offset + n * np.arange(p)[:, None, None]).reshape(-1, 3))
            offset += p * n
        return trimesh.Trimesh(np.concatenate(verts) + origin, np.concatenate(faces), process=False)

    parts, diag = hull_primitives(skel, resolution, edge_fraction, drop_covered, timings)
    v, f = manifold_union(parts, timings)
    with timed(timings, "weld"):
        v, f = weld(v, f, WELD_FRACTION * diag)
    return trimesh.Trimesh(v + origin, f, process=False)
