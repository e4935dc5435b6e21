"""The envelope of a skeletal mesh: the union of its interpolated spheres (paper §3,
"Recoverability"), i.e. spheres at vertices, round cones along edges and slabs over faces.

Each primitive is the convex hull of its 1, 2 or 3 spheres. We mesh it through its Gauss map:
for every direction ``n`` of an icosphere the hull's support point is ``c_i + r_i n`` with
``i = argmax_i (c_i·n + r_i)``, so every vertex lies exactly on the primitive's surface and the
icosphere's triangles close it. All primitives are built at once with numpy; the watertight
union is manifold3d's batch boolean.

For the union every primitive gets its own fixed pseudo-random rotation of the icosphere.
Primitives that share a sphere would otherwise put vertices at exactly the same points and
triangles on exactly the same planes; the boolean resolves such ties symbolically and leaves
pinched vertices, zero-length edges and zero-area faces, so that merging close vertices (trimesh's
default load, Blender's Merge by Distance) tears the surface. Rotated, the caps cross in general
position and the union is a clean 2-manifold.
"""

from __future__ import annotations

import functools

import numpy as np
import trimesh

from .skeletal_mesh import SkeletalMesh

MIN_RADIUS_FRACTION = 1e-3  # of the skeletal mesh's bounding-box diagonal


MAX_RESOLUTION = 5
EDGE_FRACTION = 0.03  # default longest edge on a primitive's spheres, of the bounding-box diagonal


@functools.lru_cache(maxsize=8)
def _unit_sphere(resolution: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Icosphere vertices and faces, and its longest edge (unit radius)."""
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


def _safe_radii(skel: SkeletalMesh) -> tuple[np.ndarray, float]:
    """Radii raised to a minimum, and the bounding-box diagonal of the spheres."""
    c = skel.centers.astype(np.float64)
    r = np.maximum(np.nan_to_num(skel.radii.astype(np.float64)), 0.0)
    diag = float(np.linalg.norm((c + r[:, None]).max(0) - (c - r[:, None]).min(0)))
    return np.maximum(r, max(MIN_RADIUS_FRACTION * diag, 1e-9)), diag


def _rotations(count: int, seed: int = 0) -> np.ndarray:
    """``(count, 3, 3)`` rotation matrices from seeded uniform random unit quaternions; the first
    is the identity (one primitive alone keeps the icosphere's own frame)."""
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


def _primitive_meshes(
    skel: SkeletalMesh, resolution: int, edge_fraction: float, rotate: bool = False
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Closed meshes of every primitive, grouped by subdivision level: a list of vertices
    ``(P_l, V_l, 3)`` with the faces ``(T_l, 3)`` they share.

    A primitive gets the coarsest level whose edges on its largest sphere are at most
    ``edge_fraction`` times the diagonal long, and at most ``resolution``. ``rotate``: each
    primitive's icosphere directions get their own fixed rotation (see the module docstring).
    """
    prims = primitive_spheres(skel)
    c = skel.centers.astype(np.float64)[prims]  # (P, 3, 3)
    radii, diag = _safe_radii(skel)
    r = radii[prims]  # (P, 3)
    edge = np.array([_unit_sphere(level)[2] for level in range(resolution + 1)])
    fine_enough = edge[None] * r.max(1)[:, None] <= edge_fraction * diag  # (P, levels)
    level = np.where(fine_enough.any(1), fine_enough.argmax(1), resolution)
    rot = _rotations(len(prims)) if rotate else np.broadcast_to(np.eye(3), (len(prims), 3, 3))
    groups = []
    for lv in np.unique(level):
        unit, tris, _ = _unit_sphere(int(lv))
        sel = level == lv
        dirs = np.einsum("pij,vj->pvi", rot[sel], unit)  # (P_l, V, 3)
        cl, rl = c[sel], r[sel]
        best = (np.einsum("psk,pvk->psv", cl, dirs) + rl[..., None]).argmax(1)  # support sphere (P_l, V)
        cb = np.take_along_axis(cl, best[..., None], axis=1)  # (P_l, V, 3)
        rb = np.take_along_axis(rl, best, axis=1)  # (P_l, V)
        groups.append((cb + rb[..., None] * dirs, tris))
    return groups


def envelope(
    skel: SkeletalMesh, *, resolution: int = 3, edge_fraction: float = EDGE_FRACTION, watertight: bool = True
) -> trimesh.Trimesh:
    """The interpolated sphere/cone/slab surface of a skeletal mesh.

    Args:
        skel: the skeletal mesh (its units are kept).
        resolution: the finest icosphere subdivision of a primitive (0-5; 2 has 162 directions).
        edge_fraction: the longest edge wanted on a primitive's spheres, as a fraction of the
            bounding-box diagonal; each primitive takes the coarsest subdivision (at most
            ``resolution``) that meets it, so small spheres get few triangles. 0 gives every
            primitive ``resolution``.
        watertight: the union of all primitives as one closed, 2-manifold, outward-oriented
            surface (manifold3d), without the inner shells of enclosed pockets. False: the closed
            primitives concatenated, overlapping.

    Every vertex lies on the true envelope. Zero or tiny radii are raised to 0.1% of the
    bounding-box diagonal so every primitive has volume.

    Raises:
        ValueError: the skeletal mesh has no vertices, or ``resolution`` is out of range.
    """
    if skel.num_vertices == 0:
        raise ValueError("the skeletal mesh is empty: it has no vertices")
    if not np.isfinite(skel.centers).all():
        raise ValueError("the skeletal mesh has NaN or inf centers")
    if not 0 <= resolution <= MAX_RESOLUTION:
        raise ValueError(f"resolution must be 0..{MAX_RESOLUTION}, got {resolution}")
    if not edge_fraction >= 0:
        raise ValueError(f"edge_fraction must be >= 0, got {edge_fraction}")
    groups = _primitive_meshes(skel, resolution, edge_fraction, rotate=watertight)
    if not watertight:
        verts, faces, offset = [], [], 0
        for v, tris in groups:
            p, n, _ = v.shape
            verts.append(v.reshape(-1, 3))
            faces.append((tris[None] + offset + n * np.arange(p)[:, None, None]).reshape(-1, 3))
            offset += p * n
        return trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False)

    import manifold3d

    parts = [
        manifold3d.Manifold(manifold3d.Mesh64(vert_properties=vp, tri_verts=tris.astype(np.uint64)))
        for v, tris in groups
        for vp in v
    ]
    union = manifold3d.Manifold.batch_boolean(parts, manifold3d.OpType.Add)
    # Criss-crossing sheets can enclose empty pockets; their inner shells (negative volume) would be
    # bodies of their own. Filling them keeps the outer surface, so one body per connected skeleton.
    shells = union.decompose()
    if len(shells) > 1:
        union = manifold3d.Manifold.compose([m for m in shells if m.volume() > 0])
    out = union.to_mesh64()
    return trimesh.Trimesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts), process=False)


def _round_cone_distance(q: np.ndarray, c1: np.ndarray, c2: np.ndarray, r1: np.ndarray, r2: np.ndarray) -> np.ndarray:
    """Signed distance ``(Q, P)`` from points ``(Q, 3)`` to the hulls of sphere pairs ``(P, ...)``.

    In the plane of the axis, the tangent line touches sphere 1 at ``r1 (s, k)`` and sphere 2 at
    ``(L, 0) + r2 (s, k)`` with ``s = (r1 - r2) / L``; points whose projection falls between the
    two tangent points are measured to that line, the others to their nearer sphere.
    """
    d = c2 - c1
    length = np.linalg.norm(d, axis=-1)
    axis = d / np.maximum(length, 1e-20)[:, None]
    w = q[:, None] - c1[None]  # (Q, P, 3)
    to1 = np.linalg.norm(w, axis=-1) - r1
    to2 = np.linalg.norm(q[:, None] - c2[None], axis=-1) - r2
    x = (w * axis).sum(-1)
    y = np.sqrt(np.maximum((w * w).sum(-1) - x * x, 0.0))
    s = (r1 - r2) / np.maximum(length, 1e-20)
    k = np.sqrt(np.maximum(1 - s * s, 0.0))
    u = x * k - y * s
    side = x * s + y * k - r1
    cone = np.where(u < 0, to1, np.where(u > length * k, to2, side))
    return np.where(np.abs(r1 - r2) >= length, np.minimum(to1, to2), cone)


def _slab_plane_distance(q: np.ndarray, c: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Signed distance ``(Q, P)`` to the two planes tangent to each sphere triple ``(P, 3, 3)``,
    where the point's foot lies inside the triangle of tangent points; ``inf`` elsewhere."""
    u, v = c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]
    m = np.cross(u, v)
    m_len = np.linalg.norm(m, axis=-1)
    gram = np.stack(
        [np.stack([(u * u).sum(-1), (u * v).sum(-1)], -1), np.stack([(u * v).sum(-1), (v * v).sum(-1)], -1)], -2
    )
    rhs = np.stack([r[:, 0] - r[:, 1], r[:, 0] - r[:, 2]], -1)
    ok = m_len > 1e-12
    gram[~ok] = np.eye(2)
    ab = np.linalg.solve(gram, rhs[..., None])[..., 0]
    n_plane = ab[:, :1] * u + ab[:, 1:] * v
    gamma2 = 1 - (n_plane * n_plane).sum(-1)
    ok &= gamma2 > 0
    m_hat = m / np.maximum(m_len, 1e-20)[:, None]
    out = np.full((len(q), len(c)), np.inf)
    for sign in (1.0, -1.0):
        n = n_plane + sign * np.sqrt(np.maximum(gamma2, 0))[:, None] * m_hat
        t = c + r[..., None] * n[:, None]  # tangent points (P, 3, 3)
        val = q @ n.T - ((n * c[:, 0]).sum(-1) + r[:, 0])[None]  # (Q, P)
        foot = q[:, None] - val[..., None] * n[None]
        # Barycentric coordinates of the foot in the tangent triangle.
        e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
        f = foot - t[None, :, 0]
        d11, d12, d22 = (e1 * e1).sum(-1), (e1 * e2).sum(-1), (e2 * e2).sum(-1)
        det = np.maximum(d11 * d22 - d12 * d12, 1e-30)
        f1, f2 = (f * e1[None]).sum(-1), (f * e2[None]).sum(-1)
        b1 = (d22 * f1 - d12 * f2) / det
        b2 = (d11 * f2 - d12 * f1) / det
        b0 = 1 - b1 - b2
        r_w = b0 * r[:, 0] + b1 * r[:, 1] + b2 * r[:, 2]
        valid = ok[None] & (b0 >= 0) & (b1 >= 0) & (b2 >= 0) & (val + r_w >= 0)
        out = np.where(valid, np.minimum(out, val), out)
    return out


def envelope_distance(skel: SkeletalMesh, query: np.ndarray) -> np.ndarray:
    """Signed distance ``(Q,)`` of points ``(Q, 3)`` to the true envelope, in closed form.

    Per primitive, ``min over interpolation weights w of |q - Σ w_i c_i| - Σ w_i r_i``: the
    three round cones of its sphere pairs and its two tangent planes; then the minimum over
    primitives. 0 on the envelope, negative inside. Radii are used as given.
    """
    prims = primitive_spheres(skel)
    c = skel.centers.astype(np.float64)[prims]  # (P, 3, 3)
    r = np.maximum(skel.radii.astype(np.float64), 0)[prims]
    q = np.asarray(query, dtype=np.float64).reshape(-1, 3)
    best = _slab_plane_distance(q, c, r)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        best = np.minimum(best, _round_cone_distance(q, c[:, a], c[:, b], r[:, a], r[:, b]))
    return best.min(1)
