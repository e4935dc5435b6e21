"""Skeletal-mesh links from geometry: the dual of the restricted power diagram of the spheres.

Once the spheres are final, each surface sample belongs to the sphere of least power
``|s - c|^2 - r^2`` (its cell of the power diagram restricted to the surface, as in Q-MAT and
Coverage Axis). Two spheres are linked where their cells meet on the surface (two neighbouring
samples of different cells), three make a triangle where three cells meet (a sample whose
neighbourhood holds exactly its own three least-power spheres). Then:

- a triangle lower than its spheres (a smallest altitude under ``RIBBON`` times their mean
  radius: three spheres along a tube's axis) is not a sheet: it is dropped and its longest side
  too, so a tube is a curve and a plate, whose triangles are wide and whose spheres are thin,
  stays a sheet;
- of two triangles that cross, the one with less support goes;
- links that leave the shape (``inside``, when it is known) go;
- the pieces of one connected part of the input (its samples linked by distance alone) are
  joined by their shortest links, so each part has one connected skeleton, and a sphere whose
  cell is empty (no sample is nearest to it: it covers nothing of its own) is removed.

Everything is vectorized over samples, pairs and triangles; only the pieces are visited one by
one.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..geometry.neighbours import Neighbours
from ..geometry.point_ops import square_distance
from .meshing import triangles
from .skeletal_mesh import face_edges

SAMPLE_NEIGHBOURS = 8
JOIN_REACH = 2.5  # samples farther apart than this many local spacings are not neighbours
RIBBON = 0.5  # a triangle whose smallest altitude is below this many mean radii is not a sheet
MIN_FACE_SUPPORT = 2  # samples that must see a triple junction for it to be a triangle
DISC_REACH = 0.5  # a sample's tangent disc: this many times the distance to its SAMPLE_NEIGHBOURS-th neighbour
DISC_SPHERES = 5  # the triples of a sample's this many least-power spheres are tried on its disc
FOLD_DEGREES = 60.0  # two triangles sharing a side at a smaller angle about it lie folded onto each other
HOLE_SIDES = 4  # a loop of a sheet's rim with at most this many links is a hole to fill (6: no fewer open loops)
SLIVER = 0.1  # a triangle lower than this many times a side, over that side, is a sliver there (never folded)
MIN_PART_SHARE = 0.02  # a connected part of the samples with a smaller share of them is a speck of the nearest part
MIN_PART_SAMPLES = 8  # so is a part of fewer samples (a sparse cloud's lone points: 16 of them were 16 parts)
MIN_EDGE_SUPPORT = 3  # neighbouring sample pairs across two cells for them to be linked (fewer: cells that
# only touch at a point, as two spheres of a tube's axis with one between them); pieces are joined later


@dataclass
class PowerMesh:
    """The kept spheres ``keep`` ``(N,)`` bool of the input spheres, and the curve ``edges``
    ``(E, 2)`` and ``faces`` ``(F, 3)`` int64 indexing the kept spheres (in order)."""

    keep: np.ndarray
    edges: np.ndarray
    faces: np.ndarray


def sample_graph(
    samples: np.ndarray, normals: np.ndarray | None = None, neighbours: Neighbours | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Neighbour pairs ``(L, 2)`` of surface samples ``(M, 3)``: each sample and its
    ``SAMPLE_NEIGHBOURS`` nearest within ``JOIN_REACH`` local spacings, not facing each other
    (normals, when given, at more than 90 degrees: the two sides of a thin gap); and the
    ``(M, k)`` neighbour indices. ``neighbours``: the samples' search, if already made."""
    near = neighbours if neighbours is not None else Neighbours.of(samples, SAMPLE_NEIGHBOURS + 1)
    idx, d = near.first(SAMPLE_NEIGHBOURS + 1)
    idx, d = idx[:, 1:], d[:, 1:]  # without the sample itself
    spacing = np.maximum(d[:, -1:], 1e-12)
    ok = d <= JOIN_REACH * np.minimum(spacing, spacing[idx, 0])
    if normals is not None:
        n = np.asarray(normals, np.float32)
        known = np.abs(n).sum(1) > 0
        facing = ((n[:, None] * n[idx]).sum(-1) < 0) & known[:, None] & known[idx]
        ok &= ~facing
    rows = np.broadcast_to(np.arange(len(idx))[:, None], idx.shape)
    return np.column_stack([rows[ok], idx[ok]]).astype(np.int64), idx


def component_labels(n: int, pairs: np.ndarray) -> np.ndarray:
    """Connected-component labels ``(n,)`` int64 (0, 1, ... in order of first node) of a graph
    of ``n`` nodes with edges ``pairs`` ``(L, 2)`` (scipy's ``connected_components``)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
    graph = coo_matrix((np.ones(len(pairs), np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    label = connected_components(graph, directed=False)[1]
    _, first, inverse = np.unique(label, return_index=True, return_inverse=True)
    rank = np.empty(len(first), np.int64)
    rank[np.argsort(first)] = np.arange(len(first))
    return rank[inverse.reshape(-1)]


def part_labels(samples: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """Connected parts ``(M,)`` int64 of samples ``(M, 3)`` linked by ``pairs`` ``(L, 2)``.

    A part with less than ``MIN_PART_SHARE`` of the samples, or fewer than ``MIN_PART_SAMPLES``
    distinct ones (a speck, or a tail's tip that the sample graph cut off at a sparse spot), belongs to the part
    of its nearest sample in a larger one, so that it is not a skeleton of its own; where every
    part is that small (a sparse cloud: a few dozen vertices, each alone), the samples are one part.
    """
    s = np.asarray(samples, np.float64)
    label = component_labels(len(s), pairs)
    place = np.unique(s, axis=0, return_inverse=True)[1].reshape(-1)  # repeated samples (an upsampled input) count once
    distinct = np.bincount(np.unique(np.column_stack([label, place]), axis=0)[:, 0], minlength=label.max() + 1)
    small = (np.bincount(label)[label] < MIN_PART_SHARE * len(s)) | (distinct[label] < MIN_PART_SAMPLES)
    if small.all():
        label[:] = 0
    elif small.any():
        label[small] = label[~small][square_distance(s[small], s[~small]).argmin(1)]
    return np.unique(label, return_inverse=True)[1].astype(np.int64)


def _unique_counts(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows ``(U, k)`` of non-negative int ``rows`` ``(L, k)``, each sorted, in
    lexicographic order, and how often each occurs ``(U,)`` (``np.unique`` of one int64 key per row)."""
    if len(rows) == 0:
        return rows, np.zeros(0, np.int64)
    rows = np.sort(np.asarray(rows, np.int64), axis=1)
    base = int(rows.max()) + 1
    key = rows[:, 0]
    for col in range(1, rows.shape[1]):
        key = key * base + rows[:, col]
    keys, counts = np.unique(key, return_counts=True)
    out = np.empty((len(keys), rows.shape[1]), np.int64)
    for col in range(rows.shape[1] - 1, -1, -1):
        keys, out[:, col] = np.divmod(keys, base)
    return out, counts


def triangle_altitude(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Smallest altitude ``(F,)`` of triangles with corners ``(F, 3)`` each: twice the area over
    the longest side."""
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    longest = np.max(
        [np.linalg.norm(b - a, axis=1), np.linalg.norm(c - b, axis=1), np.linalg.norm(a - c, axis=1)], axis=0
    )
    return area2 / np.maximum(longest, 1e-30)


def crossing_pairs(vertices: np.ndarray, faces: np.ndarray, first: int = 0) -> np.ndarray:
    """Pairs ``(X, 2)`` of triangles ``faces`` ``(F, 3)`` over ``vertices`` ``(V, 3)`` that cross:
    an edge of one passes through the other's interior (Moller-Trumbore). Triangles sharing an
    edge never cross; of two sharing one vertex only the edges away from it are tested.
    ``first``: only pairs with a triangle from this index on (the triangles before it are known
    not to cross each other)."""
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    if len(f) < 2:
        return np.empty((0, 2), np.int64)
    if first:  # each later triangle with every one before it
        j, i = np.nonzero(np.arange(len(f))[None] < np.arange(first, len(f))[:, None])
        j = j + first
    else:
        i, j = np.triu_indices(len(f), 1)
    v = np.asarray(vertices, np.float64)
    tri = v[f]  # (F, 3, 3)
    lo, hi = tri.min(1), tri.max(1)
    overlap = ((lo[i] <= hi[j]) & (lo[j] <= hi[i])).all(1)  # bounding boxes first
    i, j = i[overlap], j[overlap]
    same = f[i][:, :, None] == f[j][:, None, :]  # (P, 3, 3): corner a of i is corner b of j
    keep = same.any(2).sum(1) <= 1
    i, j, same = i[keep], j[keep], same[keep]
    on_i, on_j = same.any(2), same.any(1)  # (P, 3): corners shared with the other triangle
    hit = np.zeros(len(i), dtype=bool)
    for a, b, on_a in ((i, j, on_i), (j, i, on_j)):
        for e0, e1 in ((0, 1), (1, 2), (2, 0)):
            away = ~(on_a[:, e0] | on_a[:, e1])  # an edge through the shared corner lies in the other's plane
            hit |= away & _segment_hits_triangle(tri[a, e0], tri[a, e1], tri[b])
    return np.column_stack([i[hit], j[hit]])


def _segment_hits_triangle(p: np.ndarray, q: np.ndarray, tri: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    """``(S,)`` bool: segment ``p``-``q`` ``(S, 3)`` passes through the interior of ``tri`` ``(S, 3, 3)``."""
    d = q - p
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    h = np.cross(d, e2)
    det = (e1 * h).sum(1)
    ok = np.abs(det) > eps * np.linalg.norm(d, axis=1) * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    inv = 1.0 / np.where(ok, det, 1.0)
    s = p - tri[:, 0]
    u = (s * h).sum(1) * inv
    qv = np.cross(s, e1)
    w = (d * qv).sum(1) * inv
    t = (e2 * qv).sum(1) * inv
    return ok & (u > eps) & (w > eps) & (u + w < 1 - eps) & (t > eps) & (t < 1 - eps)


LinkFilter = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def least_power(samples: np.ndarray, centers: np.ndarray, radii: np.ndarray, k: int) -> np.ndarray:
    """The ``k`` spheres ``(N, 3)``, ``(N,)`` of least power ``|s - c|^2 - r^2`` at each sample
    ``(M, 3)``: indices ``(M, k)``, least first. The power is a squared distance in 4D, to the
    center lifted by ``sqrt(R^2 - r^2)`` (``R`` the largest radius) plus ``R^2``, so a KD-tree
    of the lifted centers finds them."""
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

    r = np.asarray(radii, np.float64)
    lifted = np.column_stack([centers, np.sqrt(np.maximum(r.max(initial=0.0) ** 2 - r * r, 0.0))])
    _, idx = cKDTree(lifted).query(np.column_stack([samples, np.zeros(len(samples))]), k=k)
    return np.asarray(idx, np.int64).reshape(len(samples), k)


def tangent_normals(samples: np.ndarray, near: np.ndarray, normals: np.ndarray | None = None) -> np.ndarray:
    """Unit normals ``(M, 3)`` of the tangent planes at samples ``(M, 3)``: the given ``normals``
    where known (non-zero), else the least-variance axis of the sample and its neighbours
    ``near`` ``(M, k)`` (sign arbitrary)."""
    s = np.asarray(samples, np.float64)
    n = np.zeros_like(s) if normals is None else np.asarray(normals, np.float64).reshape(-1, 3)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    out = n / np.maximum(length, 1e-30)
    unknown = np.flatnonzero(length[:, 0] == 0)
    if len(unknown):
        around = np.concatenate([s[unknown, None], s[near[unknown]]], axis=1)  # (U, k + 1, 3)
        d = around - around.mean(1, keepdims=True)
        out[unknown] = np.linalg.eigh(np.einsum("mki,mkj->mij", d, d))[1][:, :, 0]
    return out


def disc_junctions(
    centers: np.ndarray,
    radii: np.ndarray,
    samples: np.ndarray,
    tangent: np.ndarray,
    reach: np.ndarray,
    order: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Triple junctions of the spheres' power cells ``(N, 3)``, ``(N,)`` on the samples' tangent
    discs: for each sample ``(M, 3)``, its tangent plane (unit normal ``tangent`` ``(M, 3)``) and
    each triple of its ``DISC_SPHERES`` least-power spheres, the point of the plane where the three powers
    are equal (their radical line meets the plane there); a junction when it lies within
    ``reach`` ``(M,)`` of the sample and the three are its least-power spheres. So a junction
    that falls between the samples is still found. ``order``: the samples' least-power spheres
    ``(M, k)``, least first, if already found. Returns the triples ``(F, 3)`` (sorted rows) and
    how many samples' discs hold each ``(F,)``."""
    c = np.asarray(centers, np.float64)
    r = np.asarray(radii, np.float64)
    if len(c) < 4:
        return np.empty((0, 3), np.int64), np.zeros(0, np.int64)
    k = min(DISC_SPHERES, len(c))
    order = least_power(samples, c, r, k) if order is None or order.shape[1] < k else order[:, :k]
    # the triples with the sample's own sphere: a junction of three others is another sample's
    tri = order[:, np.array([(0, *pair) for pair in itertools.combinations(range(1, k), 2)])]  # (M, T, 3)
    ca, cb, cc = c[tri[..., 0]], c[tri[..., 1]], c[tri[..., 2]]  # (M, T, 3)
    lift = (c * c).sum(1) - r * r  # power equality |x - a|^2 - ra^2 = |x - b|^2 - rb^2 is linear in x
    la, lb, lc = lift[tri[..., 0]], lift[tri[..., 1]], lift[tri[..., 2]]
    u, v = 2.0 * (cb - ca), 2.0 * (cc - ca)
    w = np.broadcast_to(tangent[:, None], u.shape)
    rhs = np.stack([lb - la, lc - la, (w * samples[:, None]).sum(-1)], axis=-1)  # (M, T, 3)
    vw, wu, uv = np.cross(v, w), np.cross(w, u), np.cross(u, v)
    det = (u * vw).sum(-1)
    scale = np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1)
    ok = np.abs(det) > 1e-9 * np.maximum(scale, 1e-30)
    det = np.where(ok, det, 1.0)[..., None]
    x = (rhs[..., :1] * vw + rhs[..., 1:2] * wu + rhs[..., 2:] * uv) / det  # Cramer's rule, (M, T, 3)
    ok &= np.linalg.norm(x - samples[:, None], axis=-1) <= reach[:, None]
    cand, seen = tri[ok], x[ok]
    if len(cand) == 0:
        return np.empty((0, 3), np.int64), np.zeros(0, np.int64)
    there = np.sort(least_power(seen, c, r, 3), axis=1)
    cand = np.sort(cand, axis=1)
    ok = (there == cand).all(1)
    return _unique_counts(cand[ok])


def power_links(
    centers: np.ndarray,
    radii: np.ndarray,
    samples: np.ndarray,
    normals: np.ndarray | None = None,
    keep_links: LinkFilter | None = None,
    neighbours: Neighbours | None = None,
) -> PowerMesh:
    """Link spheres ``(N, 3)``, ``(N,)`` by the dual of their power diagram restricted to the
    surface samples ``(M, 3)`` (with outward ``normals`` ``(M, 3)`` when known).

    ``keep_links(edges, faces)``, when given, returns the links to keep (``medial.inside_links``:
    those inside the shape) before the pieces of each part are joined. ``neighbours``: the
    samples' nearest-neighbour search, if already made (``neighbours.Neighbours``).
    """
    c = np.asarray(centers, np.float64)
    r = np.asarray(radii, np.float64)
    s = np.asarray(samples, np.float64)
    ranked = least_power(s, c, r, min(DISC_SPHERES, len(c)))  # (M, k) least power first
    order = ranked[:, :3]
    k3 = order.shape[1]
    label = order[:, 0]
    search = neighbours if neighbours is not None else Neighbours.of(s, SAMPLE_NEIGHBOURS + 1)
    pairs, near = sample_graph(s, normals, search)

    la, lb = label[pairs[:, 0]], label[pairs[:, 1]]
    edges, edge_support = _unique_counts(np.column_stack([la, lb])[la != lb])
    edges = edges[edge_support >= MIN_EDGE_SUPPORT]
    faces = np.empty((0, 3), np.int64)
    if k3 == 3:
        around = np.concatenate([label[:, None], label[near]], axis=1)  # (M, k + 1)
        present = (around[:, :, None] == order[:, None, :]).any(1).all(1)
        distinct = np.sort(around, axis=1)
        count = 1 + (np.diff(distinct, axis=1) != 0).sum(1)
        faces, face_support = _unique_counts(order[present & (count == 3)])
        faces = faces[face_support >= MIN_FACE_SUPPORT]
        face_support = face_support[face_support >= MIN_FACE_SUPPORT]
        reach = DISC_REACH * search.first(SAMPLE_NEIGHBOURS + 1)[1][:, -1]
        found, found_support = disc_junctions(c, r, s, tangent_normals(s, near, normals), reach, ranked)
        faces, face_support = _merge_faces(len(c), faces, face_support, found, found_support)
        faces, face_support = _with_closed_triangles(len(c), edges, faces, face_support)
        faces, face_support = _drop_ribbons_and_conflicts(c, r, faces, face_support)
        faces = _fill_small_holes(c, edges, faces, face_support)
        edges = _drop_shortcuts(c, r, edges, faces)
    if keep_links is not None:
        curve, faces = keep_links(edges, faces)
        edges = np.unique(np.concatenate([curve.reshape(-1, 2), face_edges(faces)]), axis=0)

    used = np.zeros(len(c), dtype=bool)
    used[label] = True
    # Parts by distance alone, as the engine splits its input (engine._part_spheres): the normals'
    # cut above also separates a stretch of a thin leg whose estimated normals face each other.
    parts = part_labels(s, sample_graph(s, None, search)[0])
    edges = _join_pieces(c, r, edges, faces, parts, label, used)
    keep = used.copy()
    keep[edges.ravel()] = True
    keep[faces.ravel()] = True
    remap = np.cumsum(keep) - 1
    curve = _minus(edges, face_edges(faces))
    return PowerMesh(keep=keep, edges=remap[curve].reshape(-1, 2), faces=remap[faces].reshape(-1, 3))


def _merge_faces(
    n: int, faces: np.ndarray, support: np.ndarray, more: np.ndarray, more_support: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The union of two sets of sorted triangles ``(F, 3)``, ``(G, 3)`` over ``n`` spheres, with
    their supports added ``(U,)``."""
    both = np.concatenate([faces.reshape(-1, 3), more.reshape(-1, 3)])
    weight = np.concatenate([support, more_support]).astype(np.int64)
    key = both @ np.array([n * n, n, 1], np.int64)
    keys, inverse = np.unique(key, return_inverse=True)
    total = np.bincount(inverse.reshape(-1), weights=weight, minlength=len(keys)).astype(np.int64)
    return np.column_stack([keys // (n * n), keys // n % n, keys % n]), total


def _minus(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rows of sorted pairs ``a`` not in ``b``."""
    if len(a) == 0 or len(b) == 0:
        return a.reshape(-1, 2)
    n = int(max(a.max(), b.max())) + 1
    return a[~np.isin(a[:, 0] * n + a[:, 1], b[:, 0] * n + b[:, 1])]


def _with_closed_triangles(
    n: int, edges: np.ndarray, faces: np.ndarray, support: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The triple-junction faces plus every triangle of three linked spheres (a sheet's
    triangle whose junction the sparse samples missed), the latter with the least support; the
    ribbon and crossing tests that follow decide which stay."""
    adj = np.zeros((n, n), dtype=bool)
    adj[edges[:, 0], edges[:, 1]] = adj[edges[:, 1], edges[:, 0]] = True
    closed = triangles(adj)
    if len(faces):
        closed = closed[~np.isin(closed @ np.array([n * n, n, 1]), np.sort(faces, axis=1) @ np.array([n * n, n, 1]))]
    return np.concatenate([faces.reshape(-1, 3), closed]), np.concatenate([support, np.zeros(len(closed), np.int64)])


def folded_pairs(vertices: np.ndarray, faces: np.ndarray, max_degrees: float = FOLD_DEGREES) -> np.ndarray:
    """Pairs ``(X, 2)`` of triangles ``faces`` ``(F, 3)`` over ``vertices`` ``(V, 3)`` that share
    a side and lie folded onto each other: their angle about that side (180 degrees where one
    continues the other's sheet) is below ``max_degrees``, so one covers part of the other,
    which ``crossing_pairs`` does not see (triangles sharing a side never cross)."""
    f = np.sort(np.asarray(faces, np.int64).reshape(-1, 3), axis=1)
    v = np.asarray(vertices, np.float64)
    sides = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [0, 2]]])
    third = np.concatenate([f[:, 2], f[:, 0], f[:, 1]])
    owner = np.tile(np.arange(len(f)), 3)
    key = sides[:, 0] * len(v) + sides[:, 1]
    order = np.argsort(key, kind="stable")
    key, sides, third, owner = key[order], sides[order], third[order], owner[order]
    most = int(np.unique(key, return_counts=True)[1].max(initial=1))  # triangles on one side, at most
    same = [np.flatnonzero(key[gap:] == key[:-gap]) for gap in range(1, most)]  # each pair of them
    i = np.concatenate([np.zeros(0, np.int64), *same])
    j = i + np.concatenate([np.zeros(0, np.int64), *(np.full(len(k), gap) for gap, k in enumerate(same, 1))])
    a, b = v[sides[i, 0]], v[sides[i, 1]]
    axis = (b - a) / np.maximum(np.linalg.norm(b - a, axis=1, keepdims=True), 1e-30)

    def across(x: np.ndarray) -> np.ndarray:
        d = v[x] - a
        return d - (d * axis).sum(1, keepdims=True) * axis

    ui, uj = across(third[i]), across(third[j])
    hi, hj = np.linalg.norm(ui, axis=1), np.linalg.norm(uj, axis=1)
    length = np.linalg.norm(b - a, axis=1)
    # a sliver (its third corner within SLIVER sides of the side's line) covers next to nothing
    tall = (hi > SLIVER * length) & (hj > SLIVER * length)
    folded = tall & ((ui * uj).sum(1) > np.cos(np.radians(max_degrees)) * hi * hj)
    return np.column_stack([owner[i][folded], owner[j][folded]])


def _conflicts(c: np.ndarray, faces: np.ndarray, first: int = 0) -> np.ndarray:
    """Pairs ``(X, 2)`` of triangles that cannot both stay: they cross or lie folded (``first``:
    only pairs with a triangle from this index on, as in ``crossing_pairs``)."""
    folded = folded_pairs(c, faces).reshape(-1, 2)
    folded = folded[folded.max(1, initial=0) >= first] if first else folded
    return np.concatenate([crossing_pairs(c, faces, first).reshape(-1, 2), folded])


def _winners(conflicts: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """``(F,)`` bool: the triangles kept where ``conflicts`` ``(X, 2)`` pairs cannot both stay,
    the stronger first (lower ``rank`` ``(F,)``): in rounds, a triangle without a stronger
    undecided rival stays and its rivals go (the greedy by strength, a round per step of a
    chain of rivals)."""
    alive = np.ones(len(rank), dtype=bool)
    kept = np.zeros(len(rank), dtype=bool)
    x = np.asarray(conflicts, np.int64).reshape(-1, 2)
    while True:
        x = x[alive[x[:, 0]] & alive[x[:, 1]] & ~kept[x[:, 0]] & ~kept[x[:, 1]]]
        if len(x) == 0:
            break
        weak = np.where(rank[x[:, 0]] < rank[x[:, 1]], x[:, 1], x[:, 0])
        beaten = np.zeros(len(rank), dtype=bool)
        beaten[weak] = True
        win = alive & ~kept & ~beaten
        kept |= win
        lose = np.concatenate([x[win[x[:, 0]], 1], x[win[x[:, 1]], 0]])
        alive[lose] = False
    return alive


def _support_rank(support: np.ndarray) -> np.ndarray:
    """``(F,)`` each triangle's rank by ``support`` ``(F,)``, 0 the strongest (ties: the earlier)."""
    rank = np.empty(len(support), np.int64)
    rank[np.lexsort((np.arange(len(support)), -np.asarray(support)))] = np.arange(len(support))
    return rank


def _drop_ribbons_and_conflicts(c, r, faces, support):
    """Without the ribbons (triangles lower than ``RIBBON`` mean radii) and, of triangles that
    cross or lie folded onto each other, the weaker (less support; ties: the later)."""
    if len(faces) == 0:
        return faces, support
    alt = triangle_altitude(c[faces[:, 0]], c[faces[:, 1]], c[faces[:, 2]])
    sheet = alt >= RIBBON * r[faces].mean(1)
    faces, support = faces[sheet], support[sheet]
    keep = _winners(_conflicts(c, faces), _support_rank(support))
    return faces[keep], support[keep]


def _fill_small_holes(c: np.ndarray, edges: np.ndarray, faces: np.ndarray, support: np.ndarray) -> np.ndarray:
    """The faces ``(F, 3)`` plus the triangles that close a sheet's small holes: a loop of 3 to
    ``HOLE_SIDES`` links without a chord, each a side of one triangle only (a sheet's rim) but
    one, which may be a curve link ``edges`` ``(E, 2)`` (two close spheres of the sheet),
    filled by the fan of triangles from the corner whose diagonals are shortest (so a sliver
    between two close spheres, which the ribbon test dropped, is closed too). A fill stays
    where it neither crosses nor folds onto a triangle (so a rim around a patch of triangles is
    not covered twice) or a stronger fill; a tube, whose links are all curves, gets none.
    ``support`` ``(F,)`` ranks the faces (a fill ranks below them all)."""
    f = np.sort(np.asarray(faces, np.int64).reshape(-1, 3), axis=1)
    n = len(c)
    if len(f) < 2:
        return f
    sides, count = np.unique(face_edges(f), axis=0, return_counts=True)
    rim = sides[count == 1]
    curve = _minus(np.sort(np.asarray(edges, np.int64).reshape(-1, 2), axis=1), sides)
    on = np.unique(rim)  # the rim's spheres, numbered 0.. for the loop search
    local = np.full(n, -1, np.int64)
    local[on] = np.arange(len(on))
    curve = curve[(local[curve] >= 0).all(1)]
    is_rim = np.zeros((len(on), len(on)), dtype=bool)
    is_rim[local[rim[:, 0]], local[rim[:, 1]]] = is_rim[local[rim[:, 1]], local[rim[:, 0]]] = True
    adj = is_rim.copy()
    adj[local[curve[:, 0]], local[curve[:, 1]]] = adj[local[curve[:, 1]], local[curve[:, 0]]] = True
    fills = [np.empty((0, 3), np.int64)]
    for sides_ in range(3, HOLE_SIDES + 1):
        loops = chordless_loops(adj, sides_)
        loops = loops[is_rim[loops, np.roll(loops, -1, axis=1)].sum(1) >= sides_ - 1]
        fills.append(on[_fan(c[on], loops)])
    fills = np.sort(np.concatenate(fills), axis=1)
    fills = np.unique(fills.reshape(-1, 3), axis=0)
    key = np.array([n * n, n, 1])
    fills = fills[~np.isin(fills @ key, f @ key)]
    area2 = np.linalg.norm(np.cross(c[fills[:, 1]] - c[fills[:, 0]], c[fills[:, 2]] - c[fills[:, 0]]), axis=1)
    fills = fills[area2 > 1e-12]
    if len(fills) == 0:
        return f
    both = np.concatenate([f, fills])
    rank = np.concatenate([_support_rank(support), len(f) + np.arange(len(fills))])
    return both[_winners(_conflicts(c, both, len(f)), rank)]  # the faces, free of conflicts already, all stay


def chordless_loops(adj: np.ndarray, k: int) -> np.ndarray:
    """The loops of ``k`` nodes ``(L, k)`` of a graph ``adj`` ``(n, n)`` bool without a chord
    (a link between two nodes not next to each other on the loop), in loop order, each once:
    its smallest node first, its second node below its last. Found by walks from each node
    through larger nodes, a node linked to an earlier one of the walk ending it."""
    n = len(adj)
    if n == 0 or k < 3:
        return np.empty((0, max(k, 0)), np.int64)
    most = max(int(adj.sum(1).max()), 1)
    order = np.argsort(~adj, axis=1, kind="stable")[:, :most]
    nbr = np.where(np.take_along_axis(adj, order, axis=1), order, -1)  # (n, most), -1: none
    walks = np.arange(n, dtype=np.int64)[:, None]
    for step in range(1, k):
        nxt = nbr[walks[:, -1]].ravel()
        walks = np.repeat(walks, most, axis=0)
        ok = nxt > walks[:, 0]
        ok[ok] = ~(walks[ok] == nxt[ok, None]).any(1)
        if step >= 2:  # no chord to an earlier node (the first one closes the loop at the end)
            earlier = walks[:, 1 : step - 1] if step == k - 1 else walks[:, : step - 1]
            ok[ok] = ~adj[earlier[ok], nxt[ok, None]].any(1)
        walks = np.column_stack([walks[ok], nxt[ok]])
    closed = adj[walks[:, -1], walks[:, 0]] & (walks[:, 1] < walks[:, -1])
    if k == 3:
        return walks[closed]
    return walks[closed & ~adj[walks[:, :1], walks[:, 2:-1]].any(1)]  # no chord from the first node


def _fan(c: np.ndarray, loops: np.ndarray) -> np.ndarray:
    """Triangles ``(L (k - 2), 3)`` filling loops ``(L, k)`` of points ``c`` ``(n, 3)``: for
    each, the fan from the corner whose diagonals are shortest in all."""
    count, k = loops.shape
    if count == 0:
        return np.empty((0, 3), np.int64)
    start = np.arange(k)[:, None]
    far = (start + np.arange(2, k - 1)[None]) % k  # (k, k - 3): the diagonals' far ends from each corner
    length = np.linalg.norm(c[loops[:, :, None]] - c[loops[:, far]], axis=-1).sum(-1)  # (L, k)
    best = np.argmin(length, axis=1) if k > 3 else np.zeros(count, np.int64)
    i = np.arange(1, k - 1)

    def corner(offset: np.ndarray) -> np.ndarray:
        return np.take_along_axis(loops, (best[:, None] + offset) % k, axis=1)

    apex = np.repeat(corner(np.zeros(1, np.int64)), k - 2, axis=1)
    return np.stack([apex, corner(i), corner(i + 1)], -1).reshape(-1, 3)


def _drop_shortcuts(c: np.ndarray, r: np.ndarray, edges: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Curve links ``(E', 2)`` of spheres ``c`` ``(N, 3)``, ``r`` ``(N,)`` without shortcuts: a
    link goes when a path of two or three links, each shorter than it, joins its ends (the small
    loops that neighbouring spheres along a tube's axis make; a face's sides stay), or when it
    closes a loop inside one sphere (``_loops_in_a_sphere``). A link's shorter path always
    survives, so the pieces stay connected; a true loop (a torus, a handle) has no shorter path
    and leaves every sphere, and stays."""
    e = np.asarray(edges, np.int64).reshape(-1, 2)
    if len(e) < 3:
        return e
    n = len(c)
    d = np.linalg.norm(c[:, None] - c[None], axis=-1)
    adj = np.zeros((n, n), dtype=bool)
    adj[e[:, 0], e[:, 1]] = adj[e[:, 1], e[:, 0]] = True
    length = d[e[:, 0], e[:, 1]][:, None]
    from_i = adj[e[:, 0]] & (d[e[:, 0]] < length)  # (E, N): links from one end shorter than link e
    from_j = adj[e[:, 1]] & (d[e[:, 1]] < length)
    two_hops = (from_i & from_j).any(1)
    # three hops i-a-b-j: each (link, a) continued along every link of a, then checked at b
    src = np.concatenate([e[:, 0], e[:, 1]])
    order = np.argsort(src, kind="stable")
    dst, start = np.concatenate([e[:, 1], e[:, 0]])[order], np.searchsorted(src[order], np.arange(n))
    link, a = np.nonzero(from_i)
    deg = np.bincount(src, minlength=n)[a]
    link, a = np.repeat(link, deg), np.repeat(a, deg)
    b = dst[start[a] + np.arange(len(a)) - np.repeat(np.cumsum(deg) - deg, deg)]
    ok = (d[a, b] < length[link, 0]) & from_j[link, b]
    three_hops = np.zeros(len(e), dtype=bool)
    three_hops[link[ok]] = True
    sides = face_edges(faces)
    protected = np.isin(e[:, 0] * n + e[:, 1], sides @ np.array([n, 1]))
    return e[protected | ~(two_hops | three_hops | _loops_in_a_sphere(r, d, e, sides))]


def _loops_in_a_sphere(r: np.ndarray, d: np.ndarray, edges: np.ndarray, sides: np.ndarray) -> np.ndarray:
    """``(E,)`` bool: the links ``edges`` ``(E, 2)`` (sorted pairs) of spheres of radii ``r``
    ``(N,)`` (center distances ``d`` ``(N, N)``) that close a loop lying inside one sphere: a
    path of links or faces' ``sides`` ``(S, 2)``, each shorter than the link, joins its ends
    through centers inside the larger end's sphere (ties in length: the later link is the
    longer). The loop then lies in that ball (it is
    convex), which is inside the shape: it encloses no hole of it. Such loops are the
    sampling's, where spheres sit closer together than the surface samples (their power cells,
    slices of a tube thinner than the sample spacing and tilted by centers slightly off the
    axis, meet in rings). Each such link is the longest of a loop, so no minimum spanning tree
    holds it: dropping them all keeps every piece connected. A true loop (a handle) leaves
    every sphere. Found as the connected parts of one graph of all the tested links' balls
    (node ``k N + v``: sphere ``v`` in link ``k``'s ball)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(r)
    length = d[edges[:, 0], edges[:, 1]]
    center = np.where(r[edges[:, 0]] >= r[edges[:, 1]], edges[:, 0], edges[:, 1])
    todo = np.flatnonzero(length < r[center])
    out = np.zeros(len(edges), dtype=bool)
    if not len(todo):
        return out
    key = np.unique(np.concatenate([edges, sides.reshape(-1, 2)]) @ np.array([n, 1]))
    links = np.column_stack(np.divmod(key, n))
    # shorter: lower in the order by length, ties by index (a strict order: one minimum spanning tree)
    rank = np.empty(len(links), np.int64)
    rank[np.lexsort((np.arange(len(links)), d[links[:, 0], links[:, 1]]))] = np.arange(len(links))
    own = rank[np.searchsorted(key, edges[todo, 0] * n + edges[todo, 1])]
    ball = d[center[todo]] < r[center[todo], None]  # (K, N): the spheres inside each tested link's ball
    k, j = np.nonzero((rank[None] < own[:, None]) & ball[:, links[:, 0]] & ball[:, links[:, 1]])
    size = len(todo) * n
    graph = coo_matrix((np.ones(len(k), np.int8), (k * n + links[j, 0], k * n + links[j, 1])), shape=(size, size))
    label = connected_components(graph, directed=False)[1]
    base = np.arange(len(todo)) * n
    out[todo] = label[base + edges[todo, 0]] == label[base + edges[todo, 1]]
    return out


def _join_pieces(c, r, edges, faces, part_of_sample, label, used) -> np.ndarray:
    """Edges plus, within each connected part of the surface samples (``part_of_sample``
    ``(M,)``, ``part_labels``), the shortest link (gap between sphere surfaces) between the pieces
    of the skeleton, along a spanning tree."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import minimum_spanning_tree

    # Each used sphere belongs to the part most of its cell's samples are on.
    n = len(c)
    votes = np.zeros((n, part_of_sample.max() + 1), np.int64)
    np.add.at(votes, (label, part_of_sample), 1)
    part = votes.argmax(1)
    used_idx = np.flatnonzero(used)
    pieces = component_labels(n, np.concatenate([edges.reshape(-1, 2), face_edges(faces)]))[used_idx]
    if len(np.unique(pieces)) <= 1:
        return edges
    gap = np.linalg.norm(c[used_idx][:, None] - c[used_idx][None], axis=-1) - r[used_idx][:, None] - r[used_idx][None]
    gap[(pieces[:, None] == pieces[None]) | (part[used_idx][:, None] != part[used_idx][None])] = np.inf
    # The shortest link between every two pieces of one part, then a minimum spanning tree.
    flat = np.argsort(gap, axis=None)
    flat = flat[np.isfinite(gap.ravel()[flat])]
    a, b = np.unravel_index(flat, gap.shape)
    pa, pb = pieces[a], pieces[b]
    k = int(pieces.max()) + 1
    key = np.minimum(pa, pb) * k + np.maximum(pa, pb)
    keys, first = np.unique(key, return_index=True)
    joins = np.empty((0, 2), np.int64)
    if len(keys):  # (none where every piece is a part of its own)
        weight = gap.ravel()[flat[first]]
        # shifted positive (a gap is negative where spheres overlap; a zero weight would be no edge)
        graph = csr_matrix((weight - weight.min() + 1.0, (keys // k, keys % k)), shape=(k, k))
        tree = minimum_spanning_tree(graph).tocoo()
        pick = first[np.searchsorted(keys, tree.row.astype(np.int64) * k + tree.col)]
        joins = np.column_stack([used_idx[a[pick]], used_idx[b[pick]]])
    extra = np.sort(joins.astype(np.int64).reshape(-1, 2), axis=1)
    return np.unique(np.concatenate([edges.reshape(-1, 2), extra]), axis=0)
