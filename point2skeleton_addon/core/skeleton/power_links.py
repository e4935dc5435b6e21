"""Skeletal-mesh links from geometry: the dual of the restricted power diagram of the spheres.

Once the spheres are final, each surface sample belongs to the sphere of least power
``|s - c|^2 - r^2`` (its cell of the power diagram restricted to the surface, as in Q-MAT and
Coverage Axis). Two spheres are linked where their cells meet on the surface (two neighbouring
samples of different cells, ``samples.sample_graph``), three make a triangle where three cells
meet (a sample whose neighbourhood holds exactly its own three least-power spheres, or a junction
on a sample's tangent disc). Then (``cleanup``):

- triangles lower than their spheres (ribbons along a tube's axis) go, so a tube is a curve and
  a plate stays a sheet; of two triangles that cross or lie folded, the one with less support
  goes; a sheet's small holes are filled and shortcut links dropped;
- links that leave the shape (``inside``, when it is known) go;
- the pieces of one connected part of the input (its samples linked by distance alone,
  ``samples.part_labels``) are joined by their shortest links, so each part has one connected
  skeleton, and a sphere whose cell is empty (no sample is nearest to it: it covers nothing of
  its own) is removed.

Everything is vectorized over samples, pairs and triangles; only the pieces are visited one by
one.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..geometry.measure import cross3, dot3, norm3
from ..geometry.neighbours import Neighbours
from ..surface.samples import SAMPLE_NEIGHBOURS, distance_parts, sample_graph
from .cleanup import drop_ribbons_and_conflicts, drop_shortcuts, fill_small_holes, join_pieces, minus
from .meshing import triangles
from .skeletal_mesh import face_edges

MIN_FACE_SUPPORT = 2  # samples that must see a triple junction for it to be a triangle
DISC_REACH = 0.5  # a sample's tangent disc: this many times the distance to its SAMPLE_NEIGHBOURS-th neighbour
DISC_SPHERES = 5  # the triples of a sample's this many least-power spheres are tried on its disc
MIN_EDGE_SUPPORT = 3  # neighbouring sample pairs across two cells for them to be linked (fewer: cells that
# only touch at a point, as two spheres of a tube's axis with one between them); pieces are joined later

LinkFilter = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass
class PowerMesh:
    """The kept spheres ``keep`` ``(N,)`` bool of the input spheres, and the curve ``edges``
    ``(E, 2)`` and ``faces`` ``(F, 3)`` int64 indexing the kept spheres (in order)."""

    keep: np.ndarray
    edges: np.ndarray
    faces: np.ndarray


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
    lift = dot3(c, c) - r * r  # power equality |x - a|^2 - ra^2 = |x - b|^2 - rb^2 is linear in x
    la, lb, lc = lift[tri[..., 0]], lift[tri[..., 1]], lift[tri[..., 2]]
    u, v = 2.0 * (cb - ca), 2.0 * (cc - ca)
    w = np.broadcast_to(tangent[:, None], u.shape)
    rhs = np.stack([lb - la, lc - la, dot3(w, samples[:, None])], axis=-1)  # (M, T, 3)
    vw, wu, uv = cross3(v, w), cross3(w, u), cross3(u, v)
    det = dot3(u, vw)
    scale = norm3(u) * norm3(v)
    ok = np.abs(det) > 1e-9 * np.maximum(scale, 1e-30)
    det = np.where(ok, det, 1.0)[..., None]
    x = (rhs[..., :1] * vw + rhs[..., 1:2] * wu + rhs[..., 2:] * uv) / det  # Cramer's rule, (M, T, 3)
    ok &= norm3(x - samples[:, None]) <= reach[:, None]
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
        faces, face_support = drop_ribbons_and_conflicts(c, r, faces, face_support)
        faces = fill_small_holes(c, edges, faces, face_support)
        edges = drop_shortcuts(c, r, edges, faces)
    if keep_links is not None:
        curve, faces = keep_links(edges, faces)
        edges = np.unique(np.concatenate([curve.reshape(-1, 2), face_edges(faces)]), axis=0)

    used = np.zeros(len(c), dtype=bool)
    used[label] = True
    # Parts by distance alone, as the engine splits its input (network.predict.part_spheres): the normals'
    # cut above also separates a stretch of a thin leg whose estimated normals face each other.
    parts = distance_parts(search)
    edges = join_pieces(c, r, edges, faces, parts, label, used)
    keep = used.copy()
    keep[edges.ravel()] = True
    keep[faces.ravel()] = True
    remap = np.cumsum(keep) - 1
    curve = minus(edges, face_edges(faces))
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
