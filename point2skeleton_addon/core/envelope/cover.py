"""Fewer primitives for the watertight union: those that the others cover are left out, and pairs
whose hull is their union become one primitive, each within the spheres' tessellation error.

Both are decided at samples of the true surfaces (their caps, the cones' generator lines and the
slabs' tangent triangles), measured to the neighbouring primitives with the closed-form distances
of ``distance``.
"""

from __future__ import annotations

import numpy as np

from .distance import planes_of, primitive_distance, tangent_planes
from .primitives import unit_sphere

CONE_LINES, CONE_POINTS, PLANE_DIVISIONS = 16, 8, 9  # samples of a cone (lines, points per line), of a tangent triangle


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
    normals, tangent, ok = tangent_planes(centers[tri], radii[tri])  # (T, 2, 3), (T, 2, 3, 3), (T,)
    level = np.einsum("tsk,tk->ts", normals, centers[tri[:, 0]]) + radii[tri[:, 0], None]
    reach = np.einsum("tsk,tmk->tsm", normals, centers[others]) + radii[others][:, None]
    side = ok[:, None] & (reach <= level[..., None] + 1e-12).all(-1)  # (T, 2)
    i, sd = np.nonzero(side)
    points = np.einsum("gk,nkx->ngx", g, tangent[i, sd]).reshape(-1, 3)
    return np.repeat(i, len(g)), points, (depth[tri[i]] @ g.T).ravel()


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
    planes = tangent_planes(c, r)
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
        hit[rest] = primitive_distance(pts[sr], c[qr], r[qr], planes_of(planes, qr)) <= tol[sr]
        hits_s.append(s[hit])
        hits_q.append(q[hit])
        covered = np.zeros(len(pts), bool)
        covered[s[hit]] = True
        failed[owner[sel[~covered[sel]]]] = True
    return np.concatenate(hits_s), np.concatenate(hits_q)


def covered_primitives(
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
    covered by a neighbour whose closed-form distance (``primitive_distance``) is at most the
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
    dirs = unit_sphere(1)[0]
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


def merged_pairs(centers: np.ndarray, radii: np.ndarray, prims: np.ndarray, depth: np.ndarray) -> np.ndarray:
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
    planes = tangent_planes(c, r)
    bad = np.zeros(n, bool)
    every = np.arange(len(x))
    for stage in (every % 4 == 0, every % 4 != 0):
        sel = np.flatnonzero(stage & ~bad[which])
        w = which[sel]
        d = np.minimum(
            primitive_distance(x[sel], c[pa[w]], r[pa[w]], planes_of(planes, pa[w])),
            primitive_distance(x[sel], c[pb[w]], r[pb[w]], planes_of(planes, pb[w])),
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
