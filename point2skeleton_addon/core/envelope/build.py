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
Before the union, primitives that the others cover are left out and pairs whose hull is their
union become one primitive, each within the spheres' tessellation error (``COVER_DEPTHS`` chord
depths, measured at samples of the true surfaces with the closed-form distances below): the union
takes fewer primitives. The boolean still leaves a few needle triangles and vertices a hair apart
where caps cross, which merging close vertices (trimesh's default load, Blender's Merge by Distance) would tear, so the
result is welded (``weld.weld``): edges shorter than ``WELD_FRACTION`` of the diagonal and the short
sides of needle triangles are collapsed, and needles that remain get their longest edge flipped,
each only where the surface stays a closed 2-manifold, no triangle turns over and the shape stays
(a vertex only moves onto a neighbour within that distance of its new triangles' planes).
"""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np
import trimesh

from ..skeleton.skeletal_mesh import SkeletalMesh
from ..timing import timed
from .weld import weld

MIN_RADIUS_FRACTION = 1e-3  # of the skeletal mesh's bounding-box diagonal


MAX_RESOLUTION = 5
EDGE_FRACTION = 0.03  # default longest edge on a primitive's spheres, of the bounding-box diagonal
COVER_DEPTHS = 1.0  # watertight: primitives covered or merged within this many chord depths of their spheres
CONE_LINES, CONE_POINTS, PLANE_DIVISIONS = 16, 8, 9  # samples of a cone (lines, points per line), of a tangent triangle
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


@functools.lru_cache(maxsize=8)
def _polytope_depth(resolution: int) -> float:
    """How far inside the unit sphere an icosphere's faces reach at most: 1 - the least distance
    of a face's plane from the center."""
    v, f, _ = _unit_sphere(resolution)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return float(1 - (np.abs((n * v[f[:, 0]]).sum(1)) / np.linalg.norm(n, axis=1)).min())


def _ragged(starts: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For runs ``(R,)`` of ``counts`` positions from ``starts``: each position's run and the
    positions, concatenated."""
    run = np.repeat(np.arange(len(counts)), counts)
    first = np.repeat(np.cumsum(counts) - counts, counts)
    return run, np.arange(len(run)) - first + np.repeat(starts, counts)


def _group_pairs(key: np.ndarray, owner: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``(i, j)``, ``i != j``, of entries with equal ``key`` and different ``owner``."""
    order = np.argsort(key, kind="stable")
    _, start, count = np.unique(key[order], return_index=True, return_counts=True)
    group = np.repeat(np.arange(len(count)), count)  # per sorted entry
    run, pos = _ragged(start[group], count[group])
    i, j = order[run], order[pos]
    keep = owner[i] != owner[j]
    return i[keep], j[keep]


def _cone_samples(
    centers: np.ndarray, radii: np.ndarray, depth: np.ndarray, ei: np.ndarray, ej: np.ndarray, others: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Points on the round cones of sphere pairs ``ei``, ``ej`` ``(E,)``: ``CONE_POINTS`` on each
    of ``CONE_LINES`` generator lines, where none of the spheres ``others`` ``(E, m)`` is farther out along the
    line's normal (the cone is on the hull's surface there).

    Returns each point's pair ``(K,)``, the points ``(K, 3)``, their interpolated ``depth``
    ``(K,)`` and whether each pair has any such line ``(E,)``.
    """
    axis = centers[ej] - centers[ei]
    length = np.linalg.norm(axis, axis=1)
    axis /= np.maximum(length, 1e-20)[:, None]
    s = (radii[ei] - radii[ej]) / np.maximum(length, 1e-20)
    exists = (np.abs(s) < 1) & (length > 0)
    e1 = np.cross(axis, np.where(np.abs(axis[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    e1 /= np.maximum(np.linalg.norm(e1, axis=1, keepdims=True), 1e-20)
    e2 = np.cross(axis, e1)
    phi = np.linspace(0, 2 * np.pi, CONE_LINES, endpoint=False)
    k = np.sqrt(np.maximum(1 - s * s, 0))[:, None, None]
    n = s[:, None, None] * axis[:, None] + k * (np.cos(phi)[:, None] * e1[:, None] + np.sin(phi)[:, None] * e2[:, None])
    hi = (n * centers[ei][:, None]).sum(-1) + radii[ei][:, None]  # (E, A)
    ho = np.einsum("eak,emk->eam", n, centers[others]) + radii[others][:, None]  # (E, A, m)
    same = ((others == ei[:, None]) | (others == ej[:, None]))[:, None]
    seen = exists[:, None] & ((ho <= hi[..., None] + 1e-9 * length[:, None, None]) | same).all(-1)  # (E, A)
    t = np.arange(1, CONE_POINTS + 1) / (CONE_POINTS + 1)
    i, a = np.nonzero(seen)
    pi, pj = centers[ei[i]] + radii[ei[i], None] * n[i, a], centers[ej[i]] + radii[ej[i], None] * n[i, a]
    points = (pi[:, None] + t[:, None] * (pj - pi)[:, None]).reshape(-1, 3)
    tol = (depth[ei[i]][:, None] + t * (depth[ej[i]] - depth[ei[i]])[:, None]).ravel()
    return np.repeat(i, len(t)), points, tol, seen.any(1)


def _plane_samples(
    centers: np.ndarray, radii: np.ndarray, depth: np.ndarray, tri: np.ndarray, others: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points on the two tangent triangles of sphere triples ``tri`` ``(T, 3)``: the interior
    points of a barycentric grid of ``PLANE_DIVISIONS`` steps (28), on the sides where none of the
    spheres ``others`` ``(T, m)`` reaches past the plane. Returns each point's triple ``(K,)``, the
    points ``(K, 3)`` and their interpolated ``depth`` ``(K,)``."""
    m = PLANE_DIVISIONS
    g = np.array([(a, b, m - a - b) for a in range(1, m - 1) for b in range(1, m - a)]) / m  # (G, 3)
    normals, tangent, ok = _tangent_planes(centers[tri], radii[tri])  # (T, 2, 3), (T, 2, 3, 3), (T,)
    level = np.einsum("tsk,tk->ts", normals, centers[tri[:, 0]]) + radii[tri[:, 0], None]
    reach = np.einsum("tsk,tmk->tsm", normals, centers[others]) + radii[others][:, None]
    side = ok[:, None] & (reach <= level[..., None] + 1e-12).all(-1)  # (T, 2)
    i, sd = np.nonzero(side)
    points = np.einsum("gk,nkx->ngx", g, tangent[i, sd]).reshape(-1, 3)
    return np.repeat(i, len(g)), points, (depth[tri[i]] @ g.T).ravel()


def _planes_of(
    planes: tuple[np.ndarray, np.ndarray, np.ndarray], index: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``_tangent_planes`` of the primitives ``index``."""
    normals, tangent, ok = planes
    return normals[index], tangent[index], ok[index]


def _sample_hits(
    pts: np.ndarray, tol: np.ndarray, owner: np.ndarray, adj, c: np.ndarray, r: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Which neighbours cover which samples: pairs of a sample ``(Q,)`` and a primitive whose
    distance at it is at most its tolerance ``tol`` ``(Q,)``.

    Samples ``(Q, 3)`` of primitive ``owner`` ``(Q,)`` are tested against its neighbours (``adj``,
    a CSR adjacency ``(P, P)``) whose bounding ball holds them, first against their spheres, then
    in closed form where no sphere of any neighbour covers it. A sixteenth of the samples go
    first, then a quarter, then the rest, each only of the primitives whose samples so far are all
    covered (the others stay in any case).
    """
    mid = c.mean(1)
    reach = (np.linalg.norm(c - mid[:, None], axis=-1) + r).max(1)
    planes = _tangent_planes(c, r)
    failed = np.zeros(len(c), bool)
    every = np.arange(len(pts))
    hits_s, hits_q = [], []
    for stage in (every % 16 == 0, (every % 16 != 0) & (every % 4 == 0), every % 4 != 0):
        sel = np.flatnonzero(stage & ~failed[owner])
        run, pos = _ragged(adj.indptr[owner[sel]], np.diff(adj.indptr)[owner[sel]])
        s, q = sel[run], adj.indices[pos]
        near = np.linalg.norm(pts[s] - mid[q], axis=1) <= reach[q] + tol[s]
        s, q = s[near], q[near]
        hit = (np.linalg.norm(pts[s, None] - c[q], axis=-1) - r[q]).min(1) <= tol[s]
        by_sphere = np.zeros(len(pts), bool)
        by_sphere[s[hit]] = True
        rest = np.flatnonzero(~by_sphere[s])
        sr, qr = s[rest], q[rest]
        hit[rest] = _primitive_distance(pts[sr], c[qr], r[qr], _planes_of(planes, qr)) <= tol[sr]
        hits_s.append(s[hit])
        hits_q.append(q[hit])
        covered = np.zeros(len(pts), bool)
        covered[s[hit]] = True
        failed[owner[sel[~covered[sel]]]] = True
    return np.concatenate(hits_s), np.concatenate(hits_q)


def _covered_primitives(
    centers: np.ndarray, radii: np.ndarray, prims: np.ndarray, depth: np.ndarray, priority: np.ndarray
) -> np.ndarray:
    """Which primitives ``(P,)`` bool the others cover: each dropped one's surface lies within its
    spheres' tessellation error of the union of the kept primitives that share a sphere with it.

    Args:
        centers, radii: the spheres ``(N, 3)``, ``(N,)``.
        prims: sphere triples ``(P, 3)`` (``primitive_spheres``).
        depth: each sphere's tessellation error ``(N,)``: how far its polytope's faces lie inside it.
        priority: ``(P,)``, higher first: the order in which covered primitives are dropped.

    The surface of each cone and slab is sampled exactly: its spheres' caps (the directions of a
    level-1 icosphere where that sphere alone is the support), its cones' generator lines
    (``CONE_LINES`` per tie circle, ``CONE_POINTS`` points each) and its tangent triangles (the
    interior of a barycentric grid of ``PLANE_DIVISIONS`` steps, 28 points each). A sample is
    covered by a neighbour whose closed-form distance (``_primitive_distance``) is at most the
    sample's interpolated tessellation error there; a cap or a cone that a neighbour shares is
    covered by it exactly. Primitives are dropped in rounds, the highest priority first among
    neighbours, and each dropped one locks one cover of each of its samples, which stays.
    """
    import scipy.sparse

    n_prim, n_sph = len(prims), len(centers)
    distinct = np.stack(
        [
            np.ones(n_prim, bool),
            prims[:, 1] != prims[:, 0],
            (prims[:, 2] != prims[:, 0]) & (prims[:, 2] != prims[:, 1]),
        ],
        1,
    )
    slab = distinct.all(1)
    cand = distinct[:, 1]  # cones and slabs
    c, r = centers[prims], radii[prims]  # (P, 3, 3), (P, 3)
    owner, points, tol = [], [], []  # geometric samples
    v_owner, v_key = [], []  # shared caps and cones: covered by the primitives holding the same key

    # Caps: the directions where one sphere alone is the support.
    dirs = _unit_sphere(1)[0]
    ip, ic = np.nonzero(distinct & cand[:, None])
    k = prims[ip, ic]
    h = np.einsum("pmk,vk->pvm", c[ip], dirs) + r[ip][:, None]  # (I, D, 3)
    other = np.where((prims[ip] != k[:, None])[:, None], h, -np.inf).max(-1)
    visible = h[np.arange(len(ip)), :, ic] > other  # (I, D)
    shared = np.bincount(prims[distinct], minlength=n_sph)[k] > 1
    pick = shared & visible.any(1)
    v_owner.append(ip[pick])
    v_key.append(k[pick])
    i, d = np.nonzero(visible & ~shared[:, None])
    owner.append(ip[i])
    points.append(centers[k[i]] + radii[k[i], None] * dirs[d])
    tol.append(depth[k[i]])

    # Cones: the generator lines of each sphere pair's tie circle where the third sphere is not the support.
    pairs = np.array([[0, 1], [1, 2], [2, 0]])
    ep = np.concatenate([np.flatnonzero(cand), np.flatnonzero(slab), np.flatnonzero(slab)])
    ea = np.concatenate([np.zeros(cand.sum(), int), np.ones(slab.sum(), int), np.full(slab.sum(), 2)])
    ei, ej = prims[ep, pairs[ea, 0]], prims[ep, pairs[ea, 1]]
    key = np.minimum(ei, ej) * n_sph + np.maximum(ei, ej)
    _, inv, count = np.unique(key, return_inverse=True, return_counts=True)
    shared = count[inv] > 1
    which, x, xt, seen = _cone_samples(centers, radii, depth, ei, ej, prims[ep, 3 - pairs[ea].sum(1)][:, None])
    pick = shared & seen
    v_owner.append(ep[pick])
    v_key.append(n_sph + key[pick])
    private = ~shared[which]
    owner.append(ep[which[private]])
    points.append(x[private])
    tol.append(xt[private])

    # Tangent triangles.
    sp = np.flatnonzero(slab)
    which, x, xt = _plane_samples(centers, radii, depth, prims[sp], np.zeros((len(sp), 0), np.int64))
    owner.append(sp[which])
    points.append(x)
    tol.append(xt)

    owner_g, pts, tol_g = np.concatenate(owner), np.concatenate(points), np.concatenate(tol)
    # Neighbours: the primitives sharing a sphere.
    ip, ic = np.nonzero(distinct)
    inc = scipy.sparse.csr_matrix((np.ones(len(ip)), (ip, prims[ip, ic])), shape=(n_prim, n_sph))
    adj = (inc @ inc.T).tocsr()
    adj.setdiag(0)
    adj.eliminate_zeros()
    hit_s, hit_q = _sample_hits(pts, tol_g, owner_g, adj, c, r)

    # Shared caps and cones: one sample each, covered by every other primitive with the same key.
    v_owner_a, v_key_a = np.concatenate(v_owner), np.concatenate(v_key)
    holder_p = np.concatenate([ip, ep])
    holder_key = np.concatenate([prims[ip, ic], n_sph + key])
    vs = len(owner_g) + np.arange(len(v_owner_a))
    key_all = np.concatenate([v_key_a, holder_key])
    own_all = np.concatenate([v_owner_a, holder_p])
    is_v = np.arange(len(key_all)) < len(v_owner_a)
    i, j = _group_pairs(key_all, own_all)
    keep = is_v[i] & ~is_v[j]
    hit_s = np.concatenate([hit_s, vs[i[keep]]])
    hit_q = np.concatenate([hit_q, holder_p[j[keep] - len(v_owner_a)]])
    sample_owner = np.concatenate([owner_g, v_owner_a])

    # Rounds: drop the covered candidates that outrank every covered candidate they touch.
    rank = np.empty(n_prim, np.int64)
    rank[np.lexsort((-np.arange(n_prim), priority))] = np.arange(n_prim)
    kept, locked = np.ones(n_prim, bool), ~cand
    hit_p = sample_owner[hit_s]
    while True:
        live = kept[hit_q]
        covered = np.zeros(len(sample_owner), bool)
        covered[hit_s[live]] = True
        open_ = ~locked & kept & (np.bincount(sample_owner[~covered], minlength=n_prim) == 0)
        locked |= kept & ~open_  # uncovered now, uncovered for good: only covers leave
        if not open_.any():
            break
        both = open_[hit_p] & open_[hit_q]
        top = rank.copy()
        np.maximum.at(top, hit_p[both], rank[hit_q[both]])
        np.maximum.at(top, hit_q[both], rank[hit_p[both]])
        drop = open_ & (top == rank)
        kept[drop] = False
        # Each dropped sample keeps one cover: a locked one if it has it, else its lowest-ranked kept one.
        mine = drop[hit_p] & live
        has = np.zeros(len(sample_owner), bool)
        has[hit_s[mine & locked[hit_q]]] = True
        free = mine & ~has[hit_s]
        low = np.full(len(sample_owner), n_prim)
        np.minimum.at(low, hit_s[free], rank[hit_q[free]])
        chosen = np.zeros(n_prim, bool)
        chosen[hit_q[free & (rank[hit_q] == low[hit_s])]] = True
        locked |= chosen
    return ~kept


def _merged_pairs(centers: np.ndarray, radii: np.ndarray, prims: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Pairs ``(M, 2)`` of primitives (rows of ``prims`` ``(P, 3)``), each in one pair at most, that
    one convex primitive can replace: two slabs that share an edge, or two cones that meet at a
    sphere no other cone holds, whose spheres' hull lies within ``depth`` ``(N,)`` (interpolated)
    of the two primitives' union.

    The hull's surface beyond the two is the round cone of the two unshared spheres and the
    tangent planes of the triples holding both, sampled (``_cone_samples``, ``_plane_samples``)
    and measured to the two in closed form. Pairs are matched greedily, those whose shared spheres
    are the largest (most polytope vertices) first.
    """
    n_sph = len(centers)
    slab = np.flatnonzero((prims[:, 0] != prims[:, 1]) & (prims[:, 1] != prims[:, 2]) & (prims[:, 2] != prims[:, 0]))
    cone = np.flatnonzero((prims[:, 0] != prims[:, 1]) & (prims[:, 1] == prims[:, 2]))
    # Slabs across an edge of exactly two: spheres i, j shared, ka and kb their own.
    f = prims[slab]
    ends = np.concatenate([f[:, [0, 1, 2]], f[:, [1, 2, 0]], f[:, [2, 0, 1]]])  # (3S, 3): an edge's ends, the third
    key = np.minimum(ends[:, 0], ends[:, 1]) * n_sph + np.maximum(ends[:, 0], ends[:, 1])
    a, b = _two_of(key)
    owner = np.tile(slab, 3)
    i, j, ka, kb = ends[a, 0], ends[a, 1], ends[a, 2], ends[b, 2]
    pa, pb, ok = owner[a], owner[b], ends[a, 2] != ends[b, 2]
    # Cones meeting at a sphere j that no other cone holds: i and kb their other ends (ka = i marks them).
    ce = np.concatenate([prims[cone][:, [0, 1]], prims[cone][:, [1, 0]]])  # (2C, 2): the end, the other end
    a, b = _two_of(ce[:, 0])
    owner = np.tile(cone, 2)
    pa, pb = np.concatenate([pa, owner[a]]), np.concatenate([pb, owner[b]])
    i, j, ka = np.concatenate([i, ce[a, 1]]), np.concatenate([j, ce[a, 0]]), np.concatenate([ka, ce[a, 1]])
    kb = np.concatenate([kb, ce[b, 1]])
    ok = np.concatenate([ok, ce[a, 1] != ce[b, 1]])
    pa, pb, i, j, ka, kb = pa[ok], pb[ok], i[ok], j[ok], ka[ok], kb[ok]
    n = len(pa)
    if not n:
        return np.zeros((0, 2), np.int64)
    is_slab = ka != i  # a cone pair has ka == i (both its ends are i and kb around j)
    # New surface: cone (ka, kb) with i, j around; planes (i, ka, kb) and (j, ka, kb) (cones: (i, j, kb)).
    ci, xc, tc, _ = _cone_samples(centers, radii, depth, ka, kb, np.stack([i, j], 1))
    tri = np.concatenate([np.stack([i, np.where(is_slab, ka, j), kb], 1), np.stack([j, ka, kb], 1)[is_slab]])
    opp = np.concatenate([j, i[is_slab]])  # the sphere to be behind each plane (a cone pair's own j)
    ti, xp, tp = _plane_samples(centers, radii, depth, tri, opp[:, None])
    which = np.concatenate([ci, np.concatenate([np.arange(n), np.flatnonzero(is_slab)])[ti]])
    x, tol = np.concatenate([xc, xp]), np.concatenate([tc, tp])
    c, r = centers[prims], radii[prims]
    planes = _tangent_planes(c, r)
    bad = np.zeros(n, bool)
    every = np.arange(len(x))
    for stage in (every % 4 == 0, every % 4 != 0):
        sel = np.flatnonzero(stage & ~bad[which])
        w = which[sel]
        d = np.minimum(
            _primitive_distance(x[sel], c[pa[w]], r[pa[w]], _planes_of(planes, pa[w])),
            _primitive_distance(x[sel], c[pb[w]], r[pb[w]], _planes_of(planes, pb[w])),
        )
        bad[w[d > tol[sel]]] = True
    good = np.flatnonzero(~bad)
    rank = np.empty(len(good), np.int64)
    rank[np.lexsort((good, radii[i[good]] + radii[j[good]]))] = np.arange(len(good))
    pa, pb = pa[good], pb[good]
    alive = np.ones(len(good), bool)
    chosen = np.zeros(len(good), bool)
    while alive.any():
        top = np.full(len(prims), -1)
        np.maximum.at(top, pa[alive], rank[alive])
        np.maximum.at(top, pb[alive], rank[alive])
        sel = alive & (top[pa] == rank) & (top[pb] == rank)
        chosen |= sel
        taken = np.zeros(len(prims), bool)
        taken[pa[sel]] = taken[pb[sel]] = True
        alive &= ~taken[pa] & ~taken[pb]
    return np.stack([pa[chosen], pb[chosen]], 1)


def _two_of(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For the values held by exactly two entries of ``key``: the two entries' indices."""
    order = np.argsort(key, kind="stable")
    _, start, count = np.unique(key[order], return_index=True, return_counts=True)
    two = start[count == 2]
    return order[two], order[two + 1]


def _hull_primitives(
    skel: SkeletalMesh, resolution: int, edge_fraction: float, drop_covered: bool = True, timings: dict | None = None
) -> tuple[list, float]:
    """manifold3d Manifolds of the primitives, each the convex hull of its spheres' polytopes (one
    rotated icosphere per skeletal sphere, shared by all its primitives), and the diagonal.

    ``drop_covered``: leave out the primitives that the others cover (``_covered_primitives``) and
    give pairs whose hull is their union one hull (``_merged_pairs``), both within ``COVER_DEPTHS``
    chord depths of the spheres. ``timings``: filled with the ``cover`` and ``hulls`` stages.
    """
    import manifold3d

    with timed(timings, "cover"):
        prims = primitive_spheres(skel)
        c = skel.centers.astype(np.float64)
        radii, diag = _safe_radii(skel)
        used = np.unique(prims)
        level = _sphere_levels(radii[used], diag, resolution, edge_fraction)
        groups = prims.tolist()
        if drop_covered:
            depth = np.zeros(len(c))
            depth[used] = radii[used] * np.array([_polytope_depth(lv) for lv in range(resolution + 1)])[level]
            size = np.zeros(len(c))
            size[used] = np.array([len(_unit_sphere(lv)[0]) for lv in range(resolution + 1)])[level]
            prims = prims[~_covered_primitives(c, radii, prims, COVER_DEPTHS * depth, size[prims].sum(1))]
            pairs = _merged_pairs(c, radii, prims, COVER_DEPTHS * depth)
            alone = np.ones(len(prims), bool)
            alone[pairs.ravel()] = False
            groups = [*prims[alone].tolist(), *np.concatenate([prims[pairs[:, 0]], prims[pairs[:, 1]]], 1).tolist()]
    with timed(timings, "hulls"):
        rot = _rotations(len(used))
        polytopes: dict[int, np.ndarray] = {}
        for lv in np.unique(level):
            sel = level == lv
            unit = _unit_sphere(int(lv))[0]
            pts = c[used[sel], None] + radii[used[sel], None, None] * np.einsum("sij,vj->svi", rot[sel], unit)
            polytopes.update(zip(used[sel].tolist(), pts))
        parts = [
            manifold3d.Manifold.hull_points(np.concatenate([polytopes[i] for i in sorted(set(p))])) for p in groups
        ]
    return parts, diag


def envelope(
    skel: SkeletalMesh,
    *,
    resolution: int = 3,
    edge_fraction: float = EDGE_FRACTION,
    watertight: bool = True,
    drop_covered: bool = True,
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
        drop_covered: watertight: leave out the cones and slabs that the primitives sharing a
            sphere with them cover, and replace pairs of slabs across an edge (or of cones at a
            sphere) by the hull of their spheres where that hull is their union, both within
            ``COVER_DEPTHS`` chord depths of the spheres (fewer primitives: a faster union).
        timings: if given and watertight, filled with the milliseconds (wall, and ``" cpu"``:
            the process's CPU time) of its stages: ``cover`` (which primitives to leave out or
            merge), ``hulls`` (the primitives' convex hulls),
            ``union`` (the batch boolean and the inner shells' removal) and ``weld``.

    Primitives: every vertex lies on the true envelope. Watertight: every vertex lies on or inside
    it, on the spheres' polytopes, at most their chord depth ``r (1 - cos(edge angle))`` deep;
    most vertices are the polytopes' own, on a sphere. With ``drop_covered``, where a primitive
    was left out the surface lies up to ``COVER_DEPTHS`` polytope depths deeper, and where a pair
    was merged up to as much outside. Zero or tiny radii are raised to 0.1% of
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
    # built about the skeleton's middle and moved back: far from the origin (a georeferenced scan)
    # the hulls and the union would lose the digits that the offset takes up
    origin = (skel.centers.min(0) + skel.centers.max(0)) / 2
    skel = replace(skel, centers=skel.centers - origin)
    if not watertight:
        verts, faces, offset = [], [], 0
        for v, tris in _primitive_meshes(skel, resolution, edge_fraction):
            p, n, _ = v.shape
            verts.append(v.reshape(-1, 3))
            faces.append((tris[None] + offset + n * np.arange(p)[:, None, None]).reshape(-1, 3))
            offset += p * n
        return trimesh.Trimesh(np.concatenate(verts) + origin, np.concatenate(faces), process=False)

    import manifold3d

    parts, diag = _hull_primitives(skel, resolution, edge_fraction, drop_covered, timings)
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
    return trimesh.Trimesh(v + origin, f, process=False)


def _round_cone_distance(q: np.ndarray, c1: np.ndarray, c2: np.ndarray, r1: np.ndarray, r2: np.ndarray) -> np.ndarray:
    """Signed distance from points ``(..., 3)`` to the hulls of sphere pairs (centers ``(..., 3)``,
    radii ``(...)``), all broadcast together: ``(...)``.

    In the plane of the axis, the tangent line touches sphere 1 at ``r1 (s, k)`` and sphere 2 at
    ``(L, 0) + r2 (s, k)`` with ``s = (r1 - r2) / L``; points whose projection falls between the
    two tangent points are measured to that line, the others to their nearer sphere.
    """
    d = c2 - c1
    length = np.linalg.norm(d, axis=-1)
    axis = d / np.maximum(length, 1e-20)[..., None]
    w = q - c1
    to1 = np.linalg.norm(w, axis=-1) - r1
    to2 = np.linalg.norm(q - c2, axis=-1) - r2
    x = (w * axis).sum(-1)
    y = np.sqrt(np.maximum((w * w).sum(-1) - x * x, 0.0))
    s = (r1 - r2) / np.maximum(length, 1e-20)
    k = np.sqrt(np.maximum(1 - s * s, 0.0))
    u = x * k - y * s
    side = x * s + y * k - r1
    cone = np.where(u < 0, to1, np.where(u > length * k, to2, side))
    return np.where(np.abs(r1 - r2) >= length, np.minimum(to1, to2), cone)


def _tangent_planes(c: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The two planes tangent to sphere triples (centers ``(..., 3, 3)``, radii ``(..., 3)``): their
    unit normals ``(..., 2, 3)``, tangent points ``(..., 2, 3, 3)`` and whether they exist ``(...)``
    (no sphere holds the others' tangent cone and the centers are not collinear)."""
    u, v = c[..., 1, :] - c[..., 0, :], c[..., 2, :] - c[..., 0, :]
    m = np.cross(u, v)
    m_len = np.linalg.norm(m, axis=-1)
    uu, uv, vv = (u * u).sum(-1), (u * v).sum(-1), (v * v).sum(-1)
    ok = m_len > 1e-12
    det = np.where(ok, uu * vv - uv * uv, 1.0)
    d1, d2 = r[..., 0] - r[..., 1], r[..., 0] - r[..., 2]
    n_plane = ((vv * d1 - uv * d2) / det)[..., None] * u + ((uu * d2 - uv * d1) / det)[..., None] * v
    gamma2 = 1 - (n_plane * n_plane).sum(-1)
    ok &= gamma2 > 0
    lift = (np.sqrt(np.maximum(gamma2, 0)) / np.maximum(m_len, 1e-20))[..., None] * m
    normals = n_plane[..., None, :] + np.array([1.0, -1.0])[:, None] * lift[..., None, :]
    return normals, c[..., None, :, :] + r[..., None, :, None] * normals[..., :, None, :], ok


def _slab_plane_distance(
    q: np.ndarray, c: np.ndarray, r: np.ndarray, planes: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """Signed distance from points ``(..., 3)`` to the two planes tangent to sphere triples
    (``(..., 3, 3)``, ``(..., 3)``, broadcast with the points), where the point's foot lies inside
    the triangle of tangent points; ``inf`` elsewhere: ``(...)``. ``planes``: their
    ``_tangent_planes``, if known."""
    normals, tangent, ok = _tangent_planes(c, r) if planes is None else planes
    out = np.full(np.broadcast_shapes(q.shape[:-1], ok.shape), np.inf)
    for side in (0, 1):
        n, t = normals[..., side, :], tangent[..., side, :, :]
        val = (q * n).sum(-1) - ((n * c[..., 0, :]).sum(-1) + r[..., 0])
        foot = q - val[..., None] * n
        # Barycentric coordinates of the foot in the tangent triangle.
        e1, e2 = t[..., 1, :] - t[..., 0, :], t[..., 2, :] - t[..., 0, :]
        f = foot - t[..., 0, :]
        d11, d12, d22 = (e1 * e1).sum(-1), (e1 * e2).sum(-1), (e2 * e2).sum(-1)
        det = np.maximum(d11 * d22 - d12 * d12, 1e-30)
        f1, f2 = (f * e1).sum(-1), (f * e2).sum(-1)
        b1 = (d22 * f1 - d12 * f2) / det
        b2 = (d11 * f2 - d12 * f1) / det
        b0 = 1 - b1 - b2
        r_w = b0 * r[..., 0] + b1 * r[..., 1] + b2 * r[..., 2]
        valid = ok & (b0 >= 0) & (b1 >= 0) & (b2 >= 0) & (val + r_w >= 0)
        out = np.where(valid, np.minimum(out, val), out)
    return out


def _primitive_distance(
    q: np.ndarray, c: np.ndarray, r: np.ndarray, planes: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """Signed distance from points ``(..., 3)`` to the hulls of sphere triples (centers
    ``(..., 3, 3)``, radii ``(..., 3)``, broadcast with the points): ``(...)``. Its tangent planes
    and the round cones of its three sphere pairs (``planes``: its ``_tangent_planes``, if known)."""
    best = _slab_plane_distance(q, c, r, planes)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        best = np.minimum(best, _round_cone_distance(q, c[..., a, :], c[..., b, :], r[..., a], r[..., b]))
    return best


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
    return _primitive_distance(q[:, None], c[None], r[None]).min(1)
