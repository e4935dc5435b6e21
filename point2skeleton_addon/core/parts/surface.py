"""Part labels carried from the skeleton to the surface: each point's cost for each part by the
power cells (the least ``|x - c|^2 - r^2``), parts whose surface another's spheres explain
merged, and the surface's neighbour graph (a mesh's face adjacency, a cloud's nearest
neighbours, with a bare cloud's normals), its links weakened across concave creases, over which
``boundaries`` grows the parts and the labels are smoothed by majority vote and stray patches
absorbed, so that boundaries follow creases and necks instead of the power diagram's zigzag."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix

CHUNK = 8192  # points per block of the (points, spheres) power-distance matrix
MAX_COST = 4.0  # a part's cost at a point, in the point's own squared distance to its sphere, is clipped here
NEIGHBOURS = 8  # a cloud's neighbour graph links each point to this many nearest
NORMAL_NEIGHBOURS = 12  # a bare cloud's normal is fitted to this many nearest points
CREASE = 0.35  # radians: a concave crease of this angle keeps exp(-1) of the link across it
MEDIAN_SAMPLES = 1000  # a part's cost quantile is taken over about this many of its points
EXPLAINED_SHARE = 0.5  # ... the quantile: this share of a part's surface must be reached by the other's spheres
CONVEX = 0.5  # a link between opposed normals is convex when their turn is within 60 degrees of it
CREASE_FLOOR = 1e-3  # the least crease factor of a link (a crease weakens a link, never removes it)
ISLAND = 0.25  # a patch of a part smaller than this share of the part's largest patch takes its neighbours' part


def _blocks(points: np.ndarray, centers: np.ndarray, radii: np.ndarray):
    """Blocks of ``CHUNK`` points: ``(start, xx, d)`` with ``d`` ``(B, N)`` float32 each point's power
    distance to each sphere less ``|x|^2`` (the same for every sphere of a point, so left out),
    in a frame centred on the spheres for precision."""
    origin = centers.mean(0)
    c = np.asarray(centers, np.float64) - origin
    x_all = np.asarray(points, np.float64) - origin
    bias = ((c * c).sum(1) - np.asarray(radii, np.float64) ** 2).astype(np.float32)
    c32 = (2 * c).astype(np.float32)  # float32 products: labels and costs need no more, and they take half the time
    for s in range(0, len(x_all), CHUNK):  # blocks of points, to bound the memory of the (M, N) matrix
        x = x_all[s : s + CHUNK]
        yield s, (x * x).sum(1), bias[None] - x.astype(np.float32) @ c32.T


def power_sphere(points: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """``(M,)`` int64: the sphere (of ``centers`` ``(N, 3)``, ``radii`` ``(N,)``) whose power cell
    holds each of ``points`` ``(M, 3)``: the least ``|x - c|^2 - r^2``."""
    best = np.empty(len(points), np.int64)
    for s, _, d in _blocks(points, centers, radii):
        best[s : s + len(d)] = d.argmin(1)
    return best


def power_cells(
    points: np.ndarray, centers: np.ndarray, radii: np.ndarray, labels: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The sphere whose power cell holds each point and each part's cost there.

    Args:
        points: ``(M, 3)`` float, surface points. ``centers`` ``(N, 3)``, ``radii`` ``(N,)``: the spheres.
        labels: ``(N,)`` int64 part of each sphere, 0..P-1, every part used.

    Returns:
        ``(M,)`` int64 sphere index and ``(M, P)`` float32 cost: a part's least power distance less the
        point's own, over the point's squared distance to its own sphere's center (0 for its own part,
        clipped to ``MAX_COST``).
    """
    order = np.argsort(labels, kind="stable")  # spheres sorted by part: each part's columns contiguous
    starts = np.flatnonzero(np.r_[True, np.diff(labels[order]) != 0])
    r = np.asarray(radii, np.float64)[order]
    best = np.empty(len(points), np.int64)
    cost = np.empty((len(points), len(starts)), np.float32)
    for s, xx, d in _blocks(points, np.asarray(centers)[order], r):
        i = d.argmin(1)
        own = d[np.arange(len(d)), i]
        scale = np.maximum(own + xx + r[i] ** 2, 1e-30)  # |x - c_i|^2
        per_part = np.minimum.reduceat(d, starts, axis=1)
        best[s : s + len(d)] = order[i]
        cost[s : s + len(d)] = np.clip((per_part - own[:, None]) / scale[:, None], 0.0, MAX_COST)
    return best, cost


def merge_explained(
    cost: np.ndarray, reach: np.ndarray, weight: np.ndarray, limit: float
) -> tuple[np.ndarray, np.ndarray]:
    """Parts whose surface another part's spheres already cover, merged into it.

    A part ``b`` is explained by a part ``a`` when ``a``'s cost over ``EXPLAINED_SHARE`` of the
    points whose own part is ``b`` (a weighted quantile) is under ``limit`` (``a``'s spheres reach ``b``'s surface
    nearly as well as ``b``'s own: the pieces of one thick body), while a limb's surface is far
    from the body's spheres. The best-explained part is merged first, then the costs are taken
    again (a merged part's cost is the least of its parts'), until none is under ``limit``.

    Args:
        cost: ``(M, P)`` float32 from ``power_cells``, which says each point's own part.
        reach: ``(M, P)`` the same from each part's spheres of its own thickness only, which says
            how well a part reaches another's points. ``weight``: ``(M,)`` each point's area.

    Returns:
        ``(P,)`` int64 each part's merged part (0..Q-1, the surviving parts in their order) and the
        merged ``(M, Q)`` cost.
    """
    cost, reach = cost.copy(), reach.copy()
    p = cost.shape[1]
    into = np.arange(p)
    alive = np.ones(p, bool)
    while alive.sum() > 1:
        live = np.flatnonzero(alive)
        sub = cost[:, live]
        mine = live[sub.argmin(1)]
        order = np.argsort(mine, kind="stable")
        # a weighted quantile of every part's cost over each part's own points
        score = np.full((len(live), len(live)), np.inf)
        for k, b in enumerate(live.tolist()):  # one per part (a few dozen at most)
            sel = order[np.searchsorted(mine[order], b) : np.searchsorted(mine[order], b, "right")]
            if not len(sel):
                continue
            sel = sel[:: max(1, len(sel) // MEDIAN_SAMPLES)]  # an even share of a large part's points
            w = weight[sel]
            vals = reach[sel][:, live]  # (S, L)
            idx = np.argsort(vals, axis=0)
            cum = np.cumsum(w[idx], axis=0)
            half = (cum >= EXPLAINED_SHARE * cum[-1]).argmax(0)
            score[k] = np.take_along_axis(vals, idx, 0)[half, np.arange(len(live))]
            score[k, k] = np.inf
        k, j = np.unravel_index(np.argmin(score), score.shape)
        if score[k, j] >= limit:
            break
        b, a = live[k], live[j]
        cost[:, a] = np.minimum(cost[:, a], cost[:, b])
        reach[:, a] = np.minimum(reach[:, a], reach[:, b])
        alive[b] = False
        into[into == b] = a
    _, merged = np.unique(into, return_inverse=True)
    keep = np.flatnonzero(alive)
    return merged.astype(np.int64), cost[:, keep]


def vote(label: np.ndarray, graph: Any, rounds: int) -> np.ndarray:
    """``label`` ``(M,)`` after ``rounds`` rounds of majority vote over ``graph`` (``(M, M)``,
    symmetric, its links weakened across creases): each point takes the part carrying most link
    weight among its neighbours and itself (its own label weighing as its mean link), so that
    interleaved labels (a thin leg whose spheres two parts share) settle into whole patches while
    a boundary on a crease, whose links are weak, stays. Returns a new ``(M,)`` int64 array."""
    label = np.asarray(label, np.int64).copy()
    m = len(label)
    if graph.nnz == 0 or rounds == 0:
        return label
    p = int(label.max()) + 1
    graph = graph.tocsr()
    own = np.asarray(graph.sum(1)).ravel() / np.maximum(np.diff(graph.indptr), 1)  # a point's mean link
    g = graph.tocoo()
    for _ in range(rounds):
        # only a point with a neighbour of another part can change: its row of votes is all that is counted
        edge = np.unique(g.row[label[g.row] != label[g.col]])
        if not len(edge):
            break
        onehot = csr_matrix((np.ones(m, np.float32), (np.arange(m), label)), shape=(m, p))
        votes = np.asarray((graph[edge] @ onehot).todense())
        votes[np.arange(len(edge)), label[edge]] += own[edge]
        new = votes.argmax(1).astype(np.int64)
        if np.array_equal(new, label[edge]):
            break
        label[edge] = new
    return label


def absorb_islands(label: np.ndarray, graph: Any, weight: np.ndarray, rounds: int = 3) -> np.ndarray:
    """``label`` ``(M,)`` with each part's stray patches given to their neighbours: a connected
    patch of one part over ``graph`` (``(M, M)``, symmetric) carrying less ``weight`` (area,
    points) than ``ISLAND`` times the part's largest patch takes the part it shares most link
    weight with. Every part keeps its largest patch, so no part disappears; a patch with no
    neighbour keeps its part. Returns a new ``(M,)`` int64 array."""
    from scipy.sparse.csgraph import connected_components

    label = np.asarray(label, np.int64).copy()
    m = len(label)
    g = graph.tocoo()
    if g.nnz == 0:
        return label
    p = int(label.max()) + 1
    for _ in range(rounds):
        same = label[g.row] == label[g.col]
        own = coo_matrix((np.ones(int(same.sum())), (g.row[same], g.col[same])), shape=(m, m))
        k, patch = connected_components(own, directed=False)
        carried = np.bincount(patch, weights=weight, minlength=k)
        part_of = np.zeros(k, np.int64)
        part_of[patch] = label
        largest = np.zeros(p)
        np.maximum.at(largest, part_of, carried)
        island = carried < ISLAND * largest[part_of]
        if not island.any():
            break
        slot = np.cumsum(island) - 1  # island patches numbered 0..I-1
        across = ~same & island[patch[g.row]]
        keys = slot[patch[g.row[across]]] * p + label[g.col[across]]
        votes = np.bincount(keys, weights=g.data[across], minlength=int(island.sum()) * p).reshape(-1, p)
        best, moved = np.zeros(k, np.int64), np.zeros(k, bool)
        best[island], moved[island] = votes.argmax(1), votes.max(1) > 0
        if not moved.any():
            break
        label = np.where(moved[patch], best[patch], label)
    return label


def nearest(points: np.ndarray, k: int) -> np.ndarray:
    """``(M, min(k, M))`` int64: each of ``points`` ``(M, 3)``'s nearest, itself first (scipy's
    ``cKDTree``), searched once for the normals and the links."""
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

    m = len(points)
    k = min(k, m)
    return np.asarray(cKDTree(points).query(points, k)[1], np.int64).reshape(m, k)


def cloud_normals(points: np.ndarray, outward: np.ndarray, near: np.ndarray | None = None) -> np.ndarray:
    """Unit normals ``(M, 3)`` float64 of a bare cloud ``(M, 3)``: the least principal axis of each
    point's ``NORMAL_NEIGHBOURS`` nearest (the first columns of ``near``, ``nearest``'s, when
    given), turned to agree with ``outward`` ``(M, 3)`` (a point less the center of the sphere
    whose power cell holds it: the skeleton says which side is out)."""
    idx = (nearest(points, NORMAL_NEIGHBOURS) if near is None else near)[:, :NORMAL_NEIGHBOURS]
    spread = points[idx] - points[idx].mean(1, keepdims=True)
    axes = np.linalg.eigh(np.einsum("mki,mkj->mij", spread, spread))[1]
    n = axes[:, :, 0]
    return n * np.where((n * outward).sum(1) < 0, -1.0, 1.0)[:, None]


def cloud_graph(
    points: np.ndarray, normals: np.ndarray | None = None, near: np.ndarray | None = None
) -> tuple[Any, Any]:
    """Symmetric ``(M, M)`` links of each point to its ``NEIGHBOURS`` nearest (after itself, the
    first columns of ``near``, ``nearest``'s, when given), weakened across concave creases by
    ``exp(-(angle / CREASE)^2)`` when outward ``normals`` ``(M, 3)`` are given (the normals turn
    towards each other along the link: where a limb meets a body; or they are opposed and do not
    part along it within ``CONVEX``: two surfaces back to back), as ``mesh_graph`` weakens a
    mesh's; 1 elsewhere. Returned twice: the links' weights and their crease factors (the same
    for a cloud, whose links weigh alike)."""
    m = len(points)
    idx = (nearest(points, NEIGHBOURS + 1) if near is None else near)[:, 1 : NEIGHBOURS + 1]
    rows, cols = np.repeat(np.arange(m), idx.shape[1]), idx.ravel()
    w = np.ones(len(rows), np.float32)
    if normals is not None and len(rows):
        n = np.asarray(normals, np.float64)
        angle = np.arccos(np.clip((n[rows] * n[cols]).sum(1), -1.0, 1.0))
        turn, step = n[cols] - n[rows], points[cols] - points[rows]
        part = (turn * step).sum(1)
        # concave where the normals turn towards each other along the link; so is a link between opposed
        # normals that does not clearly run apart along them (two faces that touch back to back)
        back = (angle > np.pi / 2) & (part <= CONVEX * np.linalg.norm(turn, axis=1) * np.linalg.norm(step, axis=1))
        concave = (part < 0) | back
        w = np.where(concave, np.maximum(np.exp(-((angle / CREASE) ** 2)), CREASE_FLOOR), 1.0).astype(np.float32)
    g = coo_matrix((w, (rows, cols)), shape=(m, m)).tocsr()
    g = g.maximum(g.T).tocsr()
    return g, g


def mesh_graph(mesh) -> tuple[Any, Any]:
    """Symmetric ``(F, F)`` links between a ``trimesh.Trimesh``'s faces that share an edge,
    weighted by the edge's length (over the mean) and weakened across concave creases by their
    crease factor ``exp(-(angle / CREASE)^2)`` (where two parts of a union meet; 1 where the
    surface is flat or convex): the weights and the crease factors, the same pattern."""
    f = len(mesh.faces)
    adj = np.asarray(mesh.face_adjacency, np.int64).reshape(-1, 2)
    if not len(adj):
        empty = csr_matrix((f, f), dtype=np.float32)
        return empty, empty
    v = np.asarray(mesh.vertices, np.float64)
    ends = np.asarray(mesh.face_adjacency_edges, np.int64)
    length = np.linalg.norm(v[ends[:, 0]] - v[ends[:, 1]], axis=1)
    angle = np.asarray(mesh.face_adjacency_angles, np.float64)
    # convex where the second face's centre lies behind the first's plane (trimesh's own test, by the
    # unshared vertex, has the same sign and costs several times more)
    normals, centers = np.asarray(mesh.face_normals), np.asarray(mesh.triangles_center)
    convex = ((centers[adj[:, 1]] - centers[adj[:, 0]]) * normals[adj[:, 0]]).sum(1) <= 1e-12
    crease = np.where(convex, 1.0, np.maximum(np.exp(-((angle / CREASE) ** 2)), CREASE_FLOOR)).astype(np.float32)
    w = (length / max(float(length.mean()), 1e-30) * crease).astype(np.float32)
    rows, cols = np.r_[adj[:, 0], adj[:, 1]], np.r_[adj[:, 1], adj[:, 0]]
    g = coo_matrix((np.r_[w, w], (rows, cols)), shape=(f, f)).tocsr()
    return g, coo_matrix((np.r_[crease, crease], (rows, cols)), shape=(f, f)).tocsr()


def vertex_labels(faces: np.ndarray, face_label: np.ndarray, area: np.ndarray, vertices: int, parts: int) -> np.ndarray:
    """``(V,)`` int64: each mesh vertex takes the part of most area among its faces (0 for a
    vertex of no face)."""
    rows = np.asarray(faces, np.int64).ravel()
    cols = np.repeat(np.asarray(face_label, np.int64), 3)
    w = np.repeat(np.maximum(area, 1e-30), 3)
    votes = np.bincount(rows * parts + cols, weights=w, minlength=vertices * parts).reshape(vertices, parts)
    return votes.argmax(1).astype(np.int64)
