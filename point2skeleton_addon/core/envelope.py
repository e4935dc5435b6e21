"""The envelope of a skeletal mesh: the union of its interpolated spheres (paper §3,
"Recoverability"), i.e. spheres at vertices, round cones along edges and slabs over faces.

Each primitive is the convex hull of its 1, 2 or 3 spheres.

*Primitives* (``watertight=False``): each hull is meshed through its Gauss map: for every
direction ``n`` of an icosphere the hull's support point is ``c_i + r_i n`` with
``i = argmax_i (c_i·n + r_i)``, so every vertex lies exactly on the primitive's surface and the
icosphere's triangles close it. All primitives are built at once with numpy.

*Watertight*: every skeletal sphere gets one polytope, an icosphere with its own fixed
pseudo-random rotation, and each primitive is the convex hull of its spheres' polytopes
(manifold3d). Primitives that share a sphere share its polytope's vertices and triangles exactly,
so their union (manifold3d's batch boolean) keeps them instead of crossing two tessellations of
the same sphere; only cones and slabs of different primitives cross, and in general position.
The boolean still leaves a few needle triangles and vertices a hair apart where caps cross, which
merging close vertices (trimesh's default load, Blender's Merge by Distance) would tear, so the
result is welded (``weld``): edges shorter than ``WELD_FRACTION`` of the diagonal and the short
sides of needle triangles are collapsed, and needles that remain get their longest edge flipped,
each only where the surface stays a closed 2-manifold, no triangle turns over and the shape stays
(a vertex only moves onto a neighbour within that distance of its new triangles' planes).
"""

from __future__ import annotations

import functools

import numpy as np
import trimesh

from .skeletal_mesh import SkeletalMesh
from .timing import timed

MIN_RADIUS_FRACTION = 1e-3  # of the skeletal mesh's bounding-box diagonal


MAX_RESOLUTION = 5
EDGE_FRACTION = 0.03  # default longest edge on a primitive's spheres, of the bounding-box diagonal
WELD_FRACTION = 1e-5  # watertight: no edge shorter, no triangle thinner, of the bounding-box diagonal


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


def _primitive_meshes(skel: SkeletalMesh, resolution: int, edge_fraction: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Closed meshes of every primitive, grouped by subdivision level: a list of vertices
    ``(P_l, V_l, 3)`` with the faces ``(T_l, 3)`` they share.

    A primitive gets the coarsest level whose edges on its largest sphere are at most
    ``edge_fraction`` times the diagonal long, and at most ``resolution``.
    """
    prims = primitive_spheres(skel)
    c = skel.centers.astype(np.float64)[prims]  # (P, 3, 3)
    radii, diag = _safe_radii(skel)
    r = radii[prims]  # (P, 3)
    level = _sphere_levels(r.max(1), diag, resolution, edge_fraction)
    groups = []
    for lv in np.unique(level):
        unit, tris, _ = _unit_sphere(int(lv))
        sel = level == lv
        dirs = np.broadcast_to(unit, (int(sel.sum()), *unit.shape))  # (P_l, V, 3)
        cl, rl = c[sel], r[sel]
        best = (np.einsum("psk,pvk->psv", cl, dirs) + rl[..., None]).argmax(1)  # support sphere (P_l, V)
        cb = np.take_along_axis(cl, best[..., None], axis=1)  # (P_l, V, 3)
        rb = np.take_along_axis(rl, best, axis=1)  # (P_l, V)
        groups.append((cb + rb[..., None] * dirs, tris))
    return groups


def _sphere_levels(radii: np.ndarray, diag: float, resolution: int, edge_fraction: float) -> np.ndarray:
    """The icosphere level ``(N,)`` of spheres of radii ``(N,)``: the coarsest whose edges are at
    most ``edge_fraction * diag`` long on the sphere, and at most ``resolution``."""
    edge = np.array([_unit_sphere(level)[2] for level in range(resolution + 1)])
    fine_enough = edge[None] * radii[:, None] <= edge_fraction * diag  # (N, levels)
    return np.where(fine_enough.any(1), fine_enough.argmax(1), resolution)


def _hull_primitives(skel: SkeletalMesh, resolution: int, edge_fraction: float) -> tuple[list, float]:
    """manifold3d Manifolds of every primitive, each the convex hull of its spheres' polytopes
    (one rotated icosphere per skeletal sphere, shared by all its primitives), and the diagonal."""
    import manifold3d

    prims = primitive_spheres(skel)
    c = skel.centers.astype(np.float64)
    radii, diag = _safe_radii(skel)
    used = np.unique(prims)
    level = _sphere_levels(radii[used], diag, resolution, edge_fraction)
    rot = _rotations(len(used))
    polytopes: dict[int, np.ndarray] = {}
    for lv in np.unique(level):
        sel = level == lv
        unit = _unit_sphere(int(lv))[0]
        pts = c[used[sel], None] + radii[used[sel], None, None] * np.einsum("sij,vj->svi", rot[sel], unit)
        polytopes.update(zip(used[sel].tolist(), pts))
    parts = [
        manifold3d.Manifold.hull_points(np.concatenate([polytopes[i] for i in sorted(set(p))])) for p in prims.tolist()
    ]
    return parts, diag


def envelope(
    skel: SkeletalMesh,
    *,
    resolution: int = 3,
    edge_fraction: float = EDGE_FRACTION,
    watertight: bool = True,
    timings: dict[str, float] | None = None,
) -> trimesh.Trimesh:
    """The interpolated sphere/cone/slab surface of a skeletal mesh.

    Args:
        skel: the skeletal mesh (its units are kept).
        resolution: the finest icosphere subdivision of a sphere (0-5; 2 has 162 directions).
        edge_fraction: the longest edge wanted on a primitive's spheres, as a fraction of the
            bounding-box diagonal; each sphere (watertight) or primitive takes the coarsest
            subdivision (at most ``resolution``) that meets it, so small spheres get few
            triangles. 0 gives every one ``resolution``.
        watertight: the union of all primitives as one closed, 2-manifold, outward-oriented
            surface (manifold3d), one body per connected part of the skeleton, without the inner
            shells of enclosed pockets, welded so that no edge is shorter and no triangle
            thinner than ``WELD_FRACTION`` of the diagonal wherever a collapse or a flip could
            remove it (see the module docstring): merging close vertices keeps it closed. False:
            the closed primitives concatenated, overlapping.
        timings: if given and watertight, filled with the milliseconds (wall, and ``" cpu"``:
            the process's CPU time) of its stages: ``hulls`` (the primitives' convex hulls),
            ``union`` (the batch boolean and the inner shells' removal) and ``weld``.

    Primitives: every vertex lies on the true envelope. Watertight: every vertex lies on or inside
    it, on the spheres' polytopes, at most their chord depth ``r (1 - cos(edge angle))`` deep;
    most vertices are the polytopes' own, on a sphere. Zero or tiny radii are raised to 0.1% of
    the bounding-box diagonal so every primitive has volume.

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
    if not watertight:
        verts, faces, offset = [], [], 0
        for v, tris in _primitive_meshes(skel, resolution, edge_fraction):
            p, n, _ = v.shape
            verts.append(v.reshape(-1, 3))
            faces.append((tris[None] + offset + n * np.arange(p)[:, None, None]).reshape(-1, 3))
            offset += p * n
        return trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False)

    import manifold3d

    with timed(timings, "hulls"):
        parts, diag = _hull_primitives(skel, resolution, edge_fraction)
    with timed(timings, "union"):
        union = manifold3d.Manifold.batch_boolean(parts, manifold3d.OpType.Add)
        # Criss-crossing sheets can enclose empty pockets; their inner shells (negative volume) would
        # be bodies of their own. Filling them keeps the outer surface: one body per connected skeleton.
        shells = union.decompose()
        if len(shells) > 1:
            union = manifold3d.Manifold.compose([m for m in shells if m.volume() > 0])
        out = union.to_mesh64()
    with timed(timings, "weld"):
        v, f = weld(
            np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts, dtype=np.int64), WELD_FRACTION * diag
        )
    return trimesh.Trimesh(v, f, process=False)


def _unique_edges(f: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The unique edges ``(E, 2)`` (sorted pairs) of triangles ``(F, 3)`` over ``n`` vertices, and
    each face's edge indices ``(F, 3)`` (edge k joins corners k and k+1)."""
    he = np.sort(f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    key, inv = np.unique(he[:, 0] * n + he[:, 1], return_inverse=True)
    return np.stack([key // n, key % n], 1), inv.reshape(-1, 3)


def _independent(items: np.ndarray, order: np.ndarray, corners: np.ndarray, f: np.ndarray, n: int) -> np.ndarray:
    """Which of the candidate ``items`` to take at once: those whose priority ``order`` (distinct,
    lower first) is the lowest among the candidates within one triangle of any of their vertices
    ``corners`` ``(K, c)``, so that no triangle is touched by two of them."""
    big = np.iinfo(np.int64).max
    m1 = np.full(n, big)
    np.minimum.at(m1, corners.ravel(), np.repeat(order, corners.shape[1]))
    m2 = np.full(n, big)
    np.minimum.at(m2, f.ravel(), np.repeat(m1[f].min(1), 3))
    return items[(m2[corners] == order[:, None]).all(1)]


def _normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Unnormalized face normals ``(F, 3)`` (twice the area)."""
    return np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])


def _collapse_fails(
    v: np.ndarray, f: np.ndarray, old: np.ndarray, keep: np.ndarray, drop: np.ndarray, eps: float
) -> np.ndarray:
    """For independent edge collapses moving vertices ``drop`` ``(K,)`` onto ``keep``: whether
    each ``(K,)`` would turn a remaining face over, make one thinner than ``eps`` or leave the
    moved vertex farther than ``eps`` from a new face's plane. ``old``: face normals ``(F, 3)``."""
    n = len(v)
    target = np.arange(n)
    target[drop] = keep
    nf = target[f]
    moved = (nf != f).any(1)
    gone = (nf[:, 0] == nf[:, 1]) | (nf[:, 1] == nf[:, 2]) | (nf[:, 2] == nf[:, 0])
    chk = np.flatnonzero(moved & ~gone)
    new = _normals(v, nf[chk])
    owner = np.full(n, -1)
    owner[drop] = np.arange(len(drop))
    moved_corner = owner[f[chk]].max(1)  # the collapse each checked face belongs to
    offset = v[drop[moved_corner]] - v[keep[moved_corner]]
    off_plane = np.abs((new * offset).sum(1)) > eps * np.linalg.norm(new, axis=1)
    bad = ((new * old[chk]).sum(1) <= 0) | (_thin(v, nf[chk], eps) & ~_thin(v, f[chk], eps)) | off_plane
    corner = owner[f[chk[bad]]]
    out = np.zeros(len(drop), bool)
    out[corner[corner >= 0]] = True
    return out


def _collapse_round(v: np.ndarray, f: np.ndarray, eps: float, stuck: set[int]) -> np.ndarray | None:
    """One round of edge collapses: the new faces, or None if no candidate is left.

    Candidates are the edges shorter than ``eps`` and the two shorter sides of triangles lower
    than ``eps`` over their longest edge (needles, whose third vertex lies on that edge), shortest
    first, as many at once as touch no common triangle. An edge collapses onto either end if the
    link condition holds (the ends share exactly the two opposite vertices: the surface stays a
    closed 2-manifold), no remaining triangle turns over or gets thinner than ``eps``, and the
    moved vertex lies within ``eps`` of the planes of its new triangles (the shape stays).
    ``stuck``: keys ``a * V + b`` of candidates that could not collapse, skipped; this round's
    are added.
    """
    import scipy.sparse

    n = len(v)
    e, fe = _unique_edges(f, n)
    length = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1)
    thin = _thin(v, f, eps)
    shorter_two = np.argsort(length[fe[thin]], axis=1)[:, :2]
    needle_side = np.zeros(len(e), bool)
    needle_side[np.take_along_axis(fe[thin], shorter_two, axis=1).ravel()] = True
    keys = e[:, 0] * n + e[:, 1]
    free = ~np.isin(keys, np.fromiter(stuck, np.int64, len(stuck)))
    cand = np.flatnonzero(((length < eps) | needle_side) & free)
    if not len(cand):
        return None
    order = np.empty(len(cand), np.int64)
    order[np.argsort(length[cand], kind="stable")] = np.arange(len(cand))
    a, b = e[cand[_independent(np.arange(len(cand)), order, e[cand], f, n)]].T
    adj = scipy.sparse.coo_matrix((np.ones(2 * len(e)), (e.ravel(), e[:, ::-1].ravel())), shape=(n, n)).tocsr()
    link = np.asarray(adj[a].multiply(adj[b]).sum(1)).ravel() == 2
    old = _normals(v, f)
    bad_ab, bad_ba = _collapse_fails(v, f, old, a, b, eps), _collapse_fails(v, f, old, b, a, eps)
    ab, ba = link & ~bad_ab, link & bad_ab & ~bad_ba
    stuck.update((a * n + b)[~(ab | ba)].tolist())
    if not (ab | ba).any():
        return f
    target = np.arange(n)
    target[np.concatenate([b[ab], a[ba]])] = np.concatenate([a[ab], b[ba]])
    nf = target[f]
    return nf[(nf[:, 0] != nf[:, 1]) & (nf[:, 1] != nf[:, 2]) & (nf[:, 2] != nf[:, 0])]


def _thin(v: np.ndarray, f: np.ndarray, eps: float) -> np.ndarray:
    """Whether each triangle ``(F, 3)`` is lower than ``eps`` over its longest edge."""
    longest = np.linalg.norm(v[f[:, [1, 2, 0]]] - v[f], axis=2).max(1)
    return np.linalg.norm(_normals(v, f), axis=1) < eps * longest


def _flip_needles(v: np.ndarray, f: np.ndarray, eps: float) -> np.ndarray | None:
    """One round of flips of the longest edge of triangles thinner than ``eps`` (height over the
    longest edge): the new faces, or None if none could be flipped."""
    n = len(v)
    e, fe = _unique_edges(f, n)
    side = np.linalg.norm(v[f[:, [1, 2, 0]]] - v[f], axis=2)  # (F, 3): edge k from corner k to k+1
    longest = side.argmax(1)
    area2 = np.linalg.norm(_normals(v, f), axis=1)
    thin = np.flatnonzero(area2 < eps * side.max(1))
    if not len(thin):
        return None
    # The face across each thin face's longest edge.
    edge_id = fe[thin, longest[thin]]
    faces_of_edge = np.full((len(e), 2), -1)
    flat = fe.ravel()
    first = np.ones(len(flat), bool)
    order_e = np.argsort(flat, kind="stable")
    sorted_e = flat[order_e]
    first[1:] = sorted_e[1:] != sorted_e[:-1]
    faces_of_edge[sorted_e[first], 0] = order_e[first] // 3
    faces_of_edge[sorted_e[~first], 1] = order_e[~first] // 3
    pair = faces_of_edge[edge_id]
    other = np.where(pair[:, 0] == thin, pair[:, 1], pair[:, 0])
    k = longest[thin]
    ia, ib, ic = f[thin, k], f[thin, (k + 1) % 3], f[thin, (k + 2) % 3]  # thin = (a, b, c), edge a-b
    # The other face is (b, a, d): d is its corner that is neither a nor b.
    of = f[other]
    d = of[np.arange(len(thin)), ((of == ia[:, None]) | (of == ib[:, None])).argmin(1)]
    order = np.empty(len(thin), np.int64)
    order[np.argsort(area2[thin] / side[thin].max(1), kind="stable")] = np.arange(len(thin))
    pick = _independent(np.arange(len(thin)), order, np.stack([ia, ib, ic, d], 1), f, n)
    ia, ib, ic, d, t1, t2 = ia[pick], ib[pick], ic[pick], d[pick], thin[pick], other[pick]
    # The new edge c-d must not exist already; the new faces (a, d, c) and (d, b, c) must face
    # the way the other face did and not be thin themselves.
    key = np.sort(np.stack([ic, d], 1), axis=1)
    exists = np.isin(key[:, 0] * n + key[:, 1], e[:, 0] * n + e[:, 1])
    f1, f2 = np.stack([ia, d, ic], 1), np.stack([d, ib, ic], 1)
    ref = _normals(v, f[t2])
    n1, n2 = _normals(v, f1), _normals(v, f2)
    ok = ~exists & (ic != d) & ((n1 * ref).sum(1) > 0) & ((n2 * ref).sum(1) > 0)
    ok &= ~_thin(v, f1, eps) & ~_thin(v, f2, eps)
    if not ok.any():
        return None
    f = f.copy()
    f[t1[ok]] = f1[ok]
    f[t2[ok]] = f2[ok]
    return f


def weld(v: np.ndarray, f: np.ndarray, eps: float, max_rounds: int = 100) -> tuple[np.ndarray, np.ndarray]:
    """Clean a closed 2-manifold ``(V, 3)``, ``(F, 3)`` of short edges and needle triangles.

    Collapses edges shorter than ``eps`` and the short sides of triangles lower than ``eps`` over
    their longest edge (``_collapse_round``), then flips the longest edge of the needles left
    (``_flip_needles``), until nothing changes. Each step keeps a closed 2-manifold (the link
    condition; a flip's new edge must not exist yet) and turns no triangle over; vertices keep
    their positions (a collapse moves one onto its neighbour). Returns the used vertices and the
    faces over them."""
    f = np.asarray(f, dtype=np.int64)
    for _ in range(max_rounds):
        changed, stuck = False, set()
        while (nf := _collapse_round(v, f, eps, stuck)) is not None:
            changed |= len(nf) < len(f)
            f = nf
        if (nf := _flip_needles(v, f, eps)) is not None:
            f, changed = nf, True
        if not changed:
            break
    used = np.unique(f)
    remap = np.zeros(len(v), np.int64)
    remap[used] = np.arange(len(used))
    return np.asarray(v)[used], remap[f]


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
