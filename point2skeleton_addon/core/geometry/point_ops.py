"""Point-cloud operations of the inference path in plain numpy, for one cloud (no batch axis).

They mirror ``network/ops.py`` and ``network/graph.py`` (torch, batched, used for training) and are what the
engine uses with either network backend, so inference has one code path outside the network.
"""

from __future__ import annotations

import numpy as np

from ..errors import InternalError
from .measure import dot3

CANDIDATE_EXTRA = 8  # candidates beyond the k nearest in nearest_candidates
CANDIDATE_POINTS = 500  # points from which a KD-tree's candidates beat sorting whole rows (2000: 9 -> 2.4 ms)
SQUARE_ROUNDING = 2.0**-20  # bounds square_distance's float32 rounding, as a share of (|a| + |b|)^2 (about 8
# float32 epsilons, 2^-21, for its five roundings; twice that)


def farthest_point_order(points: np.ndarray, n: int) -> np.ndarray:
    """Indices ``(n,)`` int64 of ``n`` farthest-point samples of ``points`` ``(M, 3)``, in
    sampling order, starting at point 0 (as ``ops.farthest_point_order``): every prefix is
    itself the farthest-point sample of its size."""
    m = len(points)
    if not 1 <= n <= m:
        raise InternalError(f"cannot take {n} farthest points from {m}")
    # (x - cx)^2 + (y - cy)^2 + (z - cz)^2 in float32, summed in torch's order, so both give one
    # order; the coordinates as rows ``(3, M)``, so that a step is six numpy calls
    xyz = np.ascontiguousarray(np.asarray(points).T, dtype=np.float32)
    order = np.empty(n, dtype=np.int64)
    nearest = np.full(m, np.inf, dtype=np.float32)
    squares, d = np.empty((3, m), np.float32), np.empty(m, np.float32)
    x, y, z = squares
    farthest = 0
    for i in range(n):  # greedy: each sample depends on the previous one
        order[i] = farthest
        np.subtract(xyz, xyz[:, farthest : farthest + 1], out=squares)
        np.multiply(squares, squares, out=squares)
        np.add(x, y, out=d)
        d += z
        np.minimum(nearest, d, out=nearest)
        farthest = int(nearest.argmax())
    return order


def farthest_first_order(points: np.ndarray, n: int) -> np.ndarray:
    """An order ``(M,)`` of all the points ``(M, 3)``: the ``n`` farthest-point samples first, in
    sampling order, then the others in their own order (as ``ops.farthest_first_order``)."""
    first = farthest_point_order(points, n)
    rest = np.ones(len(points), dtype=bool)
    rest[first] = False
    return np.concatenate([first, np.flatnonzero(rest)])


def square_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise squared distances ``(N, M)`` between ``(N, 3)`` and ``(M, 3)``, clamped at 0."""
    d = dot3(a, a)[:, None] + dot3(b, b)[None, :] - 2 * a @ b.T
    return np.maximum(d, 0, out=d)


def nearest_neighbours(
    d2: np.ndarray, k: int, candidates: tuple[np.ndarray, np.ndarray] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` nearest points ``(S, k)`` of each center, nearest first, and their squared
    distances ``(S, k)``, from the float32 squared distances ``d2`` ``(S, M)`` of the centers to
    the searched points; equal distances are ordered by index (as ``ops.nearest_neighbours``), so
    the first ``k' < k`` columns are the ``k'`` nearest.

    ``candidates`` (``nearest_candidates``): each center's ``c >= k`` candidate points ``(S, c)``
    and the least value ``(S,)`` that ``d2`` can take at any other point. A center whose ``k``-th
    nearest candidate is below that least value has its ``k`` nearest among the candidates, which
    are sorted instead of its whole row; the other centers' rows are searched whole. The same
    result as without them, in a fraction of the time for ``M`` much larger than ``c``."""
    m = d2.shape[1]
    k = min(k, m)
    d2 = np.ascontiguousarray(d2, np.float32) + np.float32(0)  # never -0.0: its bits sort as the values
    if candidates is None or candidates[0].shape[1] < k or candidates[0].shape[1] >= m:
        return _nearest_in_rows(d2, k)
    near, floor = candidates
    key = (np.take_along_axis(d2, near, 1).view(np.int32).astype(np.int64) << 32) | near
    key.sort(axis=1)
    idx = key[:, :k] & 0xFFFFFFFF
    sq = np.take_along_axis(d2, idx, 1)
    whole = np.flatnonzero(sq[:, -1] >= floor)  # another point may be as near as the k-th candidate
    if len(whole):
        idx[whole], sq[whole] = _nearest_in_rows(d2[whole], k)
    return idx, sq


def _nearest_in_rows(d2: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """``nearest_neighbours`` over whole rows of ``d2`` (float32, no -0.0)."""
    m = d2.shape[1]
    key = (d2.view(np.int32).astype(np.int64) << 32) | np.arange(m)  # (distance, index) as one int64
    part = np.partition(key, k - 1, axis=1)[:, :k] if k < m else key
    idx = np.sort(part, axis=1) & 0xFFFFFFFF
    return idx, np.take_along_axis(d2, idx, 1)


def nearest_candidates(centers: np.ndarray, points: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Candidates for ``nearest_neighbours`` of centers ``(S, 3)`` among ``points`` ``(M, 3)``
    (float32, as ``square_distance`` reads them): the ``k + CANDIDATE_EXTRA`` nearest by exact
    distance (a KD-tree) ``(S, c)``, and ``(S,)`` the least that ``square_distance`` can give for
    any other point: the exact squared distance of the farthest candidate, less the float32
    rounding of its expanded form (``SQUARE_ROUNDING`` times the squared sum of the norms).
    None for fewer than ``CANDIDATE_POINTS`` points, whose whole rows are searched faster."""
    if len(points) < CANDIDATE_POINTS:
        return None
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue] (scipy loads lazily)

    a, b = np.asarray(centers, np.float64).reshape(-1, 3), np.asarray(points, np.float64).reshape(-1, 3)
    c = min(k + CANDIDATE_EXTRA, len(b))
    dist, near = cKDTree(b).query(a, k=c)
    dist, near = np.asarray(dist).reshape(len(a), c), np.asarray(near, np.int64).reshape(len(a), c)
    reach = np.sqrt(dot3(a, a)) + np.sqrt(dot3(b, b).max(initial=0.0))
    return near, dist[:, -1] ** 2 - SQUARE_ROUNDING * reach * reach


def within_ball(index: np.ndarray, square_dist: np.ndarray, radius: float) -> np.ndarray:
    """Neighbours ``(S, k)`` from ``nearest_neighbours`` with those farther than ``radius``
    replaced by the nearest (PointNet++'s ball query padding)."""
    return np.where(square_dist > radius * radius, index[:, :1], index)


def ball_query(d2: np.ndarray, radius: float, k: int) -> np.ndarray:
    """Up to ``k`` neighbours ``(S, k)`` of each center within ``radius``, nearest first and
    padded with the nearest, from the squared distances ``d2`` ``(S, M)`` (as ``ops.ball_query``)."""
    return within_ball(*nearest_neighbours(d2, k), radius)


def nearest_distance(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each point of ``a`` ``(N, 3)``: distance ``(N,)`` and index ``(N,)`` of its nearest in
    ``b`` ``(M, 3)``, the distance from the coordinate differences (as ``ops.nearest_distance``)."""
    idx = square_distance(a, b).argmin(1)
    diff = a - b[idx]
    return np.sqrt(np.maximum(dot3(diff, diff), 1e-12)), idx


def prior_links(centers: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Known existing links ``(N, N)`` bool, symmetric, empty diagonal, of the graph priors of
    paper §3.2 (``graph.initial_graph(...).existing``): each of the skeletal points ``(N, 3)``
    links to its nearest, and the two skeletal points nearest to each input point ``(K, 3)``
    are linked."""
    n = len(centers)
    out = np.zeros((n, n), dtype=bool)
    d = square_distance(centers, centers)
    np.fill_diagonal(d, np.inf)
    rows, nearest = np.arange(n), d.argmin(1)
    out[rows, nearest] = out[nearest, rows] = True
    if n >= 2:
        two = np.argpartition(square_distance(points, centers), 1, axis=1)[:, :2]
        out[two[:, 0], two[:, 1]] = out[two[:, 1], two[:, 0]] = True
    np.fill_diagonal(out, False)
    return out
