"""The surface samples' neighbour graph and its connected parts: which samples are next to each
other on the surface (not across a thin gap), and which belong to one piece of the input."""

from __future__ import annotations

import numpy as np

from ..geometry.measure import dot3
from ..geometry.neighbours import Neighbours
from ..geometry.point_ops import square_distance

SAMPLE_NEIGHBOURS = 8
JOIN_REACH = 2.5  # samples farther apart than this many local spacings are not neighbours
MIN_PART_SHARE = 0.02  # a connected part of the samples with a smaller share of them is a speck of the nearest part
MIN_PART_SAMPLES = 8  # so is a part of fewer samples (a sparse cloud's lone points, each alone, are no parts)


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
        facing = (dot3(n[:, None], n[idx]) < 0) & known[:, None] & known[idx]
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


def part_labels(samples: np.ndarray, pairs: np.ndarray, repeats: bool = True) -> np.ndarray:
    """Connected parts ``(M,)`` int64 of samples ``(M, 3)`` linked by ``pairs`` ``(L, 2)``;
    ``repeats=False``: no position is given twice (the repeats need not be sought).

    A part with less than ``MIN_PART_SHARE`` of the samples, or fewer than ``MIN_PART_SAMPLES``
    distinct ones (a speck, or a tail's tip that the sample graph cut off at a sparse spot), belongs to the part
    of its nearest sample in a larger one, so that it is not a skeleton of its own; where every
    part is that small (a sparse cloud: a few dozen vertices, each alone), the samples are one part.
    """
    s = np.asarray(samples, np.float64)
    label = component_labels(len(s), pairs)
    if repeats:  # repeated samples (an upsampled input) count once
        place = np.unique(s, axis=0, return_inverse=True)[1].reshape(-1)
        distinct = np.bincount(np.unique(np.column_stack([label, place]), axis=0)[:, 0], minlength=label.max() + 1)
    else:
        distinct = np.bincount(label, minlength=label.max() + 1)
    small = (np.bincount(label)[label] < MIN_PART_SHARE * len(s)) | (distinct[label] < MIN_PART_SAMPLES)
    if small.all():
        label[:] = 0
    elif small.any():
        label[small] = label[~small][square_distance(s[small], s[~small]).argmin(1)]
    return np.unique(label, return_inverse=True)[1].astype(np.int64)


def distance_parts(search: Neighbours) -> np.ndarray:
    """``part_labels`` ``(P,)`` of the searched points linked by distance alone (``sample_graph``
    without normals), found once per search (``Neighbours.memo``): the engine splits its input
    into parts by them, and the power links join each part's pieces by the same parts."""
    if "parts" not in search.memo:
        idx, distance = search.first(2)  # a repeated position's nearest other point is at distance 0
        repeats = idx.shape[1] > 1 and bool((distance[:, 1] == 0).any())
        search.memo["parts"] = part_labels(search.points, sample_graph(search.points, None, search)[0], repeats)
    return search.memo["parts"]
