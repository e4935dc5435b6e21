"""Point-cloud operations of the inference path in plain numpy, for one cloud (no batch axis).

They mirror ``network/ops.py`` and ``network/graph.py`` (torch, batched, used for training) and are what the
engine uses with either network backend, so inference has one code path outside the network.
"""

from __future__ import annotations

import numpy as np

from ..errors import InternalError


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
    d = (a * a).sum(-1)[:, None] + (b * b).sum(-1)[None, :] - 2 * a @ b.T
    return np.maximum(d, 0, out=d)


def nearest_neighbours(d2: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` nearest points ``(S, k)`` of each center, nearest first, and their squared
    distances ``(S, k)``, from the float32 squared distances ``d2`` ``(S, M)`` of the centers to
    the searched points; equal distances are ordered by index (as ``ops.nearest_neighbours``), so
    the first ``k' < k`` columns are the ``k'`` nearest."""
    m = d2.shape[1]
    k = min(k, m)
    d2 = np.ascontiguousarray(d2, np.float32) + np.float32(0)  # never -0.0: its bits sort as the values
    key = (d2.view(np.int32).astype(np.int64) << 32) | np.arange(m)  # (distance, index) as one int64
    part = np.partition(key, k - 1, axis=1)[:, :k] if k < m else key
    idx = np.sort(part, axis=1) & 0xFFFFFFFF
    return idx, np.take_along_axis(d2, idx, 1)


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
    return np.sqrt(np.maximum((diff * diff).sum(-1), 1e-12)), idx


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
