"""The envelope's primitives and their meshes: each is the convex hull of its 1, 2 or 3 spheres
(a sphere at a lone vertex, a round cone along an edge, a slab over a face; paper §3,
"Recoverability").

A primitive's own mesh (``primitive_meshes``) is built through its Gauss map: for every direction
``n`` of an icosphere the hull's support point is ``c_i + r_i n`` with
``i = argmax_i (c_i·n + r_i)``, so every vertex lies exactly on the primitive's surface and the
icosphere's triangles close it. All primitives are built at once with numpy.
"""

from __future__ import annotations

import functools

import numpy as np

from ..skeleton.skeletal_mesh import SkeletalMesh

MIN_RADIUS_FRACTION = 1e-3  # of the skeletal mesh's bounding-box diagonal
MAX_RESOLUTION = 5
EDGE_FRACTION = 0.03  # default longest edge on a primitive's spheres, of the bounding-box diagonal
MAX_SCALE = 1.1  # watertight: a polytope is scaled by at most this to hold its ball's volume


@functools.lru_cache(maxsize=8)
def unit_sphere(resolution: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Icosphere vertices and faces, and its longest edge (unit radius)."""
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=resolution)
    v, f = np.asarray(s.vertices), np.asarray(s.faces, dtype=np.int64)
    return v, f, float(s.edges_unique_length.max())


def primitive_spheres(skel: SkeletalMesh) -> np.ndarray:
    """Sphere triples ``(P, 3)`` int64: one per face, one per curve edge (last index repeated)
    and one per vertex that no edge or face uses (index repeated). Spheres of used vertices are
    inside their edges' and faces' hulls, so they need no primitive of their own."""
    used = np.zeros(skel.num_vertices, dtype=bool)
    used[skel.edges.ravel()] = True
    used[skel.faces.ravel()] = True
    lone = np.flatnonzero(~used)
    return np.concatenate(
        [
            skel.faces,
            skel.edges[:, [0, 1, 1]],
            np.repeat(lone[:, None], 3, axis=1),
        ]
    ).astype(np.int64)


def safe_radii(skel: SkeletalMesh) -> tuple[np.ndarray, float]:
    """Radii raised to a minimum, and the bounding-box diagonal of the spheres."""
    c = skel.centers.astype(np.float64)
    r = np.maximum(np.nan_to_num(skel.radii.astype(np.float64)), 0.0)
    diag = float(np.linalg.norm((c + r[:, None]).max(0) - (c - r[:, None]).min(0)))
    return np.maximum(r, max(MIN_RADIUS_FRACTION * diag, 1e-9)), diag


def rotations(count: int, seed: int = 0) -> np.ndarray:
    """``(count, 3, 3)`` rotation matrices from seeded uniform random unit quaternions; the first
    is the identity (one sphere alone keeps the icosphere's own frame)."""
    q = np.random.default_rng(seed).normal(size=(count, 4))
    q[:1] = [1, 0, 0, 0]
    w, x, y, z = (q / np.linalg.norm(q, axis=1, keepdims=True)).T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def primitive_meshes(skel: SkeletalMesh, resolution: int, edge_fraction: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Closed meshes of every primitive, grouped by subdivision level: a list of vertices
    ``(P_l, V_l, 3)`` with the faces ``(T_l, 3)`` they share.

    A primitive gets the coarsest level whose edges on its largest sphere are at most
    ``edge_fraction`` times the diagonal long, and at most ``resolution``.
    """
    prims = primitive_spheres(skel)
    c = skel.centers.astype(np.float64)[prims]  # (P, 3, 3)
    radii, diag = safe_radii(skel)
    r = radii[prims]  # (P, 3)
    level = sphere_levels(r.max(1), diag, resolution, edge_fraction)
    groups = []
    for lv in np.unique(level):
        unit, tris, _ = unit_sphere(int(lv))
        sel = level == lv
        dirs = np.broadcast_to(unit, (int(sel.sum()), *unit.shape))  # (P_l, V, 3)
        cl, rl = c[sel], r[sel]
        best = (np.einsum("psk,pvk->psv", cl, dirs) + rl[..., None]).argmax(1)  # support sphere (P_l, V)
        cb = np.take_along_axis(cl, best[..., None], axis=1)  # (P_l, V, 3)
        rb = np.take_along_axis(rl, best, axis=1)  # (P_l, V)
        groups.append((cb + rb[..., None] * dirs, tris))
    return groups


def sphere_levels(radii: np.ndarray, diag: float, resolution: int, edge_fraction: float) -> np.ndarray:
    """The icosphere level ``(N,)`` of spheres of radii ``(N,)``: the coarsest whose edges are at
    most ``edge_fraction * diag`` long on the sphere, at most ``resolution``. A coarse level's
    lost share of its ball (the icosahedron's 39 %) is made up in the watertight envelope by
    scaling its polytope (``polytope_scale``), not by more triangles."""
    edge = np.array([unit_sphere(level)[2] for level in range(resolution + 1)])
    fine_enough = edge[None] * radii[:, None] <= edge_fraction * diag  # (N, levels)
    return np.where(fine_enough.any(1), fine_enough.argmax(1), resolution)


@functools.lru_cache(maxsize=8)
def polytope_scale(resolution: int) -> float:
    """The factor by which the watertight envelope scales a sphere's level-``resolution``
    icosphere: the one that gives it its ball's volume (level 1: 1.046, 2: 1.012, 3: 1.003), at
    most ``MAX_SCALE``. An inscribed polytope loses a share of its ball that depends on the level
    only (the icosahedron 39 %), so scaled coarse levels keep a thin part's volume without a fine
    level's triangles (the union's cost). The icosahedron's own factor (1.182) is capped: the
    hulls between spheres whose vertices poke out grow more than the spheres do, and the
    part-labelled shapes' envelopes would lie up to 15 % outside their source (capped, 9 %)."""
    v, f, _ = unit_sphere(resolution)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    volume = float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum()) / 6
    return min(float((4 / 3 * np.pi / volume) ** (1 / 3)), MAX_SCALE)


@functools.lru_cache(maxsize=8)
def polytope_depth(resolution: int) -> float:
    """How far inside the unit sphere an icosphere's faces reach at most: 1 - the least distance
    of a face's plane from the center."""
    v, f, _ = unit_sphere(resolution)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return float(1 - (np.abs((n * v[f[:, 0]]).sum(1)) / np.linalg.norm(n, axis=1)).min())
