"""The envelope of a skeletal mesh: the union of its interpolated spheres (paper §3,
"Recoverability"), i.e. spheres at vertices, round cones along edges and slabs over faces.

Each primitive is the convex hull of its 1, 2 or 3 spheres. We mesh it through its Gauss map:
for every direction ``n`` of an icosphere the hull's support point is ``c_i + r_i n`` with
``i = argmax_i (c_i·n + r_i)``, so every vertex lies exactly on the primitive's surface and the
icosphere's triangles close it. All primitives are built at once with numpy; the watertight
union is manifold3d's batch boolean.
"""

from __future__ import annotations

import functools

import numpy as np
import trimesh

from .skeletal_mesh import SkeletalMesh

MIN_RADIUS_FRACTION = 1e-3  # of the skeletal mesh's bounding-box diagonal


@functools.lru_cache(maxsize=8)
def _unit_sphere(resolution: int) -> tuple[np.ndarray, np.ndarray]:
    s = trimesh.creation.icosphere(subdivisions=resolution)
    return np.asarray(s.vertices), np.asarray(s.faces, dtype=np.int64)


def primitive_spheres(skel: SkeletalMesh) -> np.ndarray:
    """Sphere triples ``(P, 3)`` int64: one per face, one per curve edge (last index repeated)
    and one per vertex that no edge or face uses (index repeated). Spheres of used vertices are
    inside their edges' and faces' hulls, so they need no primitive of their own."""
    used = np.zeros(skel.num_vertices, dtype=bool)
    used[skel.edges.ravel()] = True
    used[skel.faces.ravel()] = True
    lone = np.flatnonzero(~used)
    return np.concatenate([
        skel.faces,
        skel.edges[:, [0, 1, 1]],
        np.repeat(lone[:, None], 3, axis=1),
    ]).astype(np.int64)


def _safe_radii(skel: SkeletalMesh) -> np.ndarray:
    c = skel.centers.astype(np.float64)
    r = np.maximum(np.nan_to_num(skel.radii.astype(np.float64)), 0.0)
    diag = np.linalg.norm((c + r[:, None]).max(0) - (c - r[:, None]).min(0))
    return np.maximum(r, max(MIN_RADIUS_FRACTION * diag, 1e-9))


def _primitive_meshes(skel: SkeletalMesh, resolution: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(P, V, 3)`` and the shared faces ``(T, 3)`` of every primitive."""
    dirs, tris = _unit_sphere(resolution)
    prims = primitive_spheres(skel)
    c = skel.centers.astype(np.float64)[prims]  # (P, 3, 3)
    r = _safe_radii(skel)[prims]  # (P, 3)
    support = np.einsum("psk,vk->psv", c, dirs) + r[..., None]  # (P, 3, V)
    best = support.argmax(1)  # (P, V)
    cb = np.take_along_axis(c, best[..., None], axis=1)  # (P, V, 3)
    rb = np.take_along_axis(r, best, axis=1)  # (P, V)
    return cb + rb[..., None] * dirs[None], tris


def envelope(skel: SkeletalMesh, *, resolution: int = 2, watertight: bool = True) -> trimesh.Trimesh:
    """The interpolated sphere/cone/slab surface of a skeletal mesh.

    Args:
        skel: the skeletal mesh (its units are kept).
        resolution: icosphere subdivisions per primitive (0-5; 2 has 162 directions).
        watertight: the union of all primitives as one closed, 2-manifold, outward-oriented
            surface (manifold3d). False: the closed primitives concatenated, overlapping.

    Zero or tiny radii are raised to 0.1% of the bounding-box diagonal so every primitive
    has volume.

    Raises:
        ValueError: the skeletal mesh has no vertices, or ``resolution`` is out of range.
    """
    if skel.num_vertices == 0:
        raise ValueError("the skeletal mesh is empty: it has no vertices")
    if not np.isfinite(skel.centers).all():
        raise ValueError("the skeletal mesh has NaN or inf centers")
    if not 0 <= resolution <= 5:
        raise ValueError(f"resolution must be 0..5, got {resolution}")
    verts, tris = _primitive_meshes(skel, resolution)
    p, v, _ = verts.shape
    if not watertight:
        faces = (tris[None] + v * np.arange(p)[:, None, None]).reshape(-1, 3)
        return trimesh.Trimesh(verts.reshape(-1, 3), faces, process=False)

    import manifold3d

    tri32 = tris.astype(np.uint32)
    parts = [manifold3d.Manifold(manifold3d.Mesh(vert_properties=vp, tri_verts=tri32))
             for vp in verts.astype(np.float32)]
    union = manifold3d.Manifold.batch_boolean(parts, manifold3d.OpType.Add)
    out = union.to_mesh()
    return trimesh.Trimesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts), process=False)


def _ternary(f, lo, hi, iters: int = 40):
    """Minimize a convex function elementwise over ``[lo, hi]`` (arrays); returns the minimum."""
    for _ in range(iters):
        a = lo + (hi - lo) / 3
        b = hi - (hi - lo) / 3
        left = f(a) < f(b)
        hi = np.where(left, b, hi)
        lo = np.where(left, lo, a)
    return f((lo + hi) / 2)


def envelope_distance(skel: SkeletalMesh, query: np.ndarray) -> np.ndarray:
    """Signed distance-like value ``(Q,)`` of points ``(Q, 3)`` to the true envelope.

    For each primitive, ``min over interpolation weights w of |q - Σ w_i c_i| - Σ w_i r_i``
    (convex in ``w``, minimized by nested ternary search), then the minimum over primitives:
    0 on the envelope, negative inside, and equal to the Euclidean distance outside a
    round cone. Radii are used as given.
    """
    prims = primitive_spheres(skel)
    c = skel.centers.astype(np.float64)[prims]  # (P, 3, 3)
    r = np.maximum(skel.radii.astype(np.float64), 0)[prims]
    q = np.asarray(query, dtype=np.float64)[:, None, None]  # (Q, 1, 1, 3)

    def value(u, v):
        w0 = 1 - u - v
        cw = w0[..., None] * c[:, 0] + u[..., None] * c[:, 1] + v[..., None] * c[:, 2]
        rw = w0 * r[:, 0] + u * r[:, 1] + v * r[:, 2]
        return np.linalg.norm(q[:, :, 0] - cw, axis=-1) - rw

    shape = (len(q), len(prims))
    zeros, ones = np.zeros(shape), np.ones(shape)

    def inner(u):
        return _ternary(lambda v: value(u, v), zeros, 1 - u, iters=30)

    return _ternary(inner, zeros, ones, iters=30).min(1)
