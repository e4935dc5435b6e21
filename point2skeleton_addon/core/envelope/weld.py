"""Welding a mesh that a boolean union left with needle triangles and vertices a hair apart,
keeping it a closed 2-manifold (``weld``, used by ``envelope``'s watertight union).

Merging close vertices blindly (trimesh's default load, Blender's Merge by Distance) tears such a
mesh where caps cross; here edges shorter than ``eps`` and the short sides of needle triangles are
collapsed, and needles that remain get their longest edge flipped, each only where the surface
stays a closed 2-manifold, no triangle turns over and the shape stays (a vertex only moves onto a
neighbour within ``eps`` of its new triangles' planes). Vectorized in rounds: the collapses of
one round touch no triangle twice (``_independent``).
"""

from __future__ import annotations

import numpy as np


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
