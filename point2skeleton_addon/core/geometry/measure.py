"""Small vectorized geometry helpers (numpy): distances to segments and triangles, metrics, point
areas and the winding number."""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

from .neighbours import Neighbours

WINDING_CHUNK = 64  # queries per block of the O(Q P) winding-number sum, at most
WINDING_BLOCK = 1 << 17  # float32 values per (chunk, P) block (64 queries of 2000 points: 8 % faster per query than
# 32, no faster beyond); kept between calls (a fresh block is mapped and faulted in on every call, which tripled a
# small call's time). A query's sum does not depend on the block it is in, so the size changes no value

# Named tolerances (float64 unless said): below these a quantity counts as zero.
ZERO_LENGTH = 1e-12  # a length, a squared length or an area
ZERO_SQUARED = 1e-20  # a squared length or a cross product's norm, as a divisor
ZERO_WEIGHT = 1e-30  # a sum of non-negative weights, as a divisor
ZERO_EXTENT = 1e-9  # a bounding box's size relative to its coordinates' magnitude (at least 1)
MIN_RADIUS = 1e-4  # a sphere's smallest radius in the normalized frame (longest side 2)


def dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot products ``(...)`` of 3-vectors ``a`` and ``b`` ``(..., 3)`` (broadcast): bit for bit
    ``(a * b).sum(-1)``, whose sum starts from zero (so it is never -0.0), as three products of
    whole components: numpy's reduction over a last axis of 3 runs its loop once per vector,
    several times slower (2000 x 16 vectors: 0.60 -> 0.11 ms). Other vectors: ``(a * b).sum(-1)``."""
    if np.shape(a)[-1] != 3 or np.shape(b)[-1] != 3:
        return (a * b).sum(-1)
    out = a[..., 0] * b[..., 0]
    out += a[..., 1] * b[..., 1]
    out += a[..., 2] * b[..., 2]
    out += 0.0  # -0.0 -> 0.0, as the sum from zero gives
    return out


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products ``(..., 3)`` of 3-vectors ``a`` and ``b`` ``(..., 3)`` (broadcast): bit for
    bit ``np.cross(a, b)`` (the same products and differences), from whole components."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def group_max(a: np.ndarray) -> np.ndarray:
    """The largest of each row's ``K`` entries of ``a`` ``(S, K, ...)``: ``(S, ...)``, bit for bit
    ``a.max(axis=1)`` (numpy takes them in order along that axis too), one ``(S, ...)`` slice at
    a time: 2-7 times faster for the network's and the orientation head's groups."""
    out = a[:, 0].copy()
    for k in range(1, a.shape[1]):
        np.maximum(out, a[:, k], out=out)
    return out


def group_sum(a: np.ndarray) -> np.ndarray:
    """The sum of each row's ``K`` entries of ``a`` ``(S, K, ...)``: ``(S, ...)``, bit for bit
    ``a.sum(axis=1)`` (in order from zero along that axis), one slice at a time."""
    out = np.zeros(a[:, 0].shape, a.dtype)
    for k in range(a.shape[1]):
        out += a[:, k]
    return out


def group_mean(a: np.ndarray) -> np.ndarray:
    """``group_sum(a)`` over ``K``: bit for bit ``a.mean(axis=1)`` of floats ``(S, K, ...)``."""
    return np.true_divide(group_sum(a), a.shape[1])


def norm3(v: np.ndarray) -> np.ndarray:
    """Lengths ``(...)`` of 3-vectors ``(..., 3)``: bit for bit ``np.linalg.norm(v, axis=-1)``
    (the root of ``dot3(v, v)``)."""
    return np.sqrt(dot3(v, v))


def unitize(v: np.ndarray, *, short: float = ZERO_LENGTH) -> np.ndarray:
    """Unit vectors ``(..., 3)`` along the last axis; vectors not longer than ``short`` become zero
    (an unknown direction)."""
    length = norm3(v)[..., None]
    return np.where(length > short, v / np.maximum(length, short), 0.0)


def bounds(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The least and greatest coordinates ``(C,)``, ``(C,)`` of points ``(P, C)`` (NaN where a
    column has one), a column at a time: numpy's reduction over the rows of a narrow array is
    about 12 times slower (180 ms for 5 million points, against 15)."""
    a = np.asarray(points)
    return np.array([a[:, k].min() for k in range(a.shape[1])]), np.array([a[:, k].max() for k in range(a.shape[1])])


def bbox_diagonal(points: np.ndarray) -> float:
    """Length of the bounding-box diagonal of points ``(P, 3)``."""
    lo, hi = bounds(points)
    return float(np.linalg.norm(hi - lo))


def nonfinite_rows(a: np.ndarray) -> np.ndarray:
    """``(M,)`` bool: the rows of ``a`` ``(M, C)`` with a NaN or inf."""
    return ~np.isfinite(a).all(axis=1)


def sphere_radii(combination, distances):
    """Radii ``R = Wᵀ D``: ``combination`` W ``(..., K', N)`` of the convex combination and the
    context points' distances D ``(..., K')`` to the skeleton -> ``(..., N)`` (torch or numpy)."""
    return (combination.swapaxes(-1, -2) @ distances[..., None])[..., 0]


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distances ``(P, S)`` from points ``(P, 3)`` to segments ``a``-``b`` ``(S, 3)``, and the
    segment parameters ``t`` ``(P, S)`` in [0, 1] of the closest points."""
    ab = b - a
    l2 = np.maximum((ab * ab).sum(-1), ZERO_SQUARED)
    t = np.clip(((p[:, None] - a[None]) * ab[None]).sum(-1) / l2, 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(p[:, None] - closest, axis=-1), t


def point_triangle_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distances ``(P, T)`` from points ``(P, 3)`` to triangles ``(a, b, c)``, each ``(T, 3)``.

    Inside the triangle's prism it is the distance to the plane, elsewhere the distance to the
    nearest edge; degenerate (collinear) triangles reduce to their edges.
    """
    n = np.cross(b - a, c - a)
    area2 = np.linalg.norm(n, axis=-1)
    n = n / np.maximum(area2, ZERO_SQUARED)[:, None]
    ap = p[:, None] - a[None]  # (P, T, 3)
    h = (ap * n[None]).sum(-1)
    q = p[:, None] - h[..., None] * n[None]
    inside = np.broadcast_to(area2[None] > ZERO_LENGTH, h.shape).copy()
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= (np.cross(v - u, q - u[None]) * n[None]).sum(-1) >= 0
    edge = np.minimum.reduce([point_segment_distance(p, u, v)[0] for u, v in ((a, b), (b, c), (c, a))])
    return np.where(inside, np.abs(h), edge)


def nearest_points(a: np.ndarray, b: np.ndarray, chunk: int = 4096) -> tuple[np.ndarray, np.ndarray]:
    """Distance ``(A,)`` from each point of ``a`` ``(A, 3)`` to its nearest in ``b`` ``(B, 3)``,
    and that point's index ``(A,)``."""
    a, b = np.asarray(a, np.float64).reshape(-1, 3), np.asarray(b, np.float64).reshape(-1, 3)
    dist, idx = np.empty(len(a)), np.empty(len(a), np.int64)
    bb = (b * b).sum(-1)
    for s in range(0, len(a), chunk):
        x = a[s : s + chunk]
        d = (x * x).sum(-1)[:, None] + bb[None] - 2 * x @ b.T
        idx[s : s + chunk] = d.argmin(1)
        dist[s : s + chunk] = np.sqrt(np.maximum(np.take_along_axis(d, idx[s : s + chunk, None], 1)[:, 0], 0))
    return dist, idx


def nearest_distances(a: np.ndarray, b: np.ndarray, chunk: int = 4096) -> np.ndarray:
    """Distance ``(A,)`` from each point of ``a`` ``(A, 3)`` to its nearest in ``b`` ``(B, 3)``."""
    return nearest_points(a, b, chunk)[0]


def chamfer_hausdorff(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Symmetric Chamfer distance (mean of the two mean nearest distances, unsquared) and
    Hausdorff distance (the larger of the two maximum nearest distances) between point sets."""
    ab, ba = nearest_distances(a, b), nearest_distances(b, a)
    return float((ab.mean() + ba.mean()) / 2), float(max(ab.max(), ba.max()))


def gram(a: np.ndarray, b: np.ndarray | None = None) -> np.ndarray:
    """Per row ``p`` of ``a`` ``(P, K, M)`` and ``b`` ``(P, K, N)`` (default ``a``), the ``(M, N)``
    sums over ``k`` of ``a[p, k, i] * b[p, k, j]``: ``(P, M, N)`` float64, the covariances and
    normal equations of the points' neighbourhoods.

    Bit for bit ``np.einsum("pki,pkj->pij", a, b)``, whose sum runs over ``k`` in order from zero,
    and so is this one, but a whole ``(M, N, P)`` block per ``k`` rather than one small matrix per
    row: five times faster for the 2000 neighbourhoods of 16 points of a prepared cloud (1.2 ->
    0.22 ms)."""
    at = np.ascontiguousarray(np.moveaxis(np.asarray(a, np.float64), 0, -1))  # (K, M, P)
    bt = at if b is None else np.ascontiguousarray(np.moveaxis(np.asarray(b, np.float64), 0, -1))  # (K, N, P)
    out = np.zeros((at.shape[1], bt.shape[1], at.shape[2]))
    term = np.empty_like(out)
    for k in range(len(at)):  # a loop over the neighbourhood's size (16), not over points
        np.multiply(at[k][:, None], bt[k][None], out=term)
        out += term
    return np.ascontiguousarray(out.transpose(2, 0, 1))


def point_areas(points: np.ndarray, k: int = 8, neighbours: Neighbours | None = None) -> np.ndarray:
    """Surface area ``(P,)`` each point of a cloud ``(P, 3)`` stands for: ``pi r^2 / k`` with ``r``
    the distance to its ``k``-th nearest neighbour (the disc holding its k neighbours).
    ``neighbours``: the cloud's nearest-neighbour search, if already made."""
    kk = min(k, len(points) - 1)
    near = neighbours if neighbours is not None else Neighbours.of(points, kk + 1)
    r = near.first(kk + 1)[1][:, kk]
    return np.pi * r * r / k


def winding_field(
    points: np.ndarray, normals: np.ndarray, k: int = 8, areas: np.ndarray | None = None
) -> Callable[[np.ndarray], np.ndarray]:
    """``w(query)``: the generalized winding number ``(Q,)`` of an oriented point cloud at
    points ``(Q, 3)``, with the cloud's arrays prepared once (see ``winding_number``)."""
    p = np.asarray(points, np.float64).reshape(-1, 3)
    n = np.asarray(normals, np.float64).reshape(-1, 3)
    a = np.asarray(point_areas(p, k) if areas is None else areas, np.float64) / (4 * np.pi)
    an = a[:, None] * n
    # a query x lifted to (x, |x|^2, 1): one product each gives |x - p|^2 and a (p - x) . n
    lift = np.vstack([-2 * p.T, np.ones((1, len(p))), (p * p).sum(1)[None]]).astype(np.float32)  # (5, P)
    dipole = np.vstack([-an.T, np.zeros((1, len(p))), (an * p).sum(1)[None]]).astype(np.float32)  # (5, P)

    chunk = max(2, min(WINDING_CHUNK, WINDING_BLOCK // max(len(p), 1)))
    floor = np.full(len(p), ZERO_LENGTH, np.float32)  # np.maximum against a row is twice as fast as a scalar
    scratch = threading.local()  # two (chunk, P) blocks per thread, reused by every call

    def field(query: np.ndarray) -> np.ndarray:
        q = np.asarray(query, np.float32).reshape(-1, 3)
        if not len(q):
            return np.empty(0)
        x = np.empty((max(len(q), 2), 5), np.float32)  # two rows at least: BLAS takes another path for one
        x[: len(q), :3], x[len(q) :, :3] = q, q[-1:]
        x[:, 3], x[:, 4] = dot3(x[:, :3], x[:, :3]), 1
        out = np.empty(len(x))
        blocks = getattr(scratch, "blocks", None)
        if blocks is None:  # separate arrays: numpy divides two views of one array several times slower
            blocks = scratch.blocks = (np.empty((chunk, len(p)), np.float32), np.empty((chunk, len(p)), np.float32))
        for s in range(0, len(x), chunk):
            lo = min(s, len(x) - 2)  # with two rows or more, a query's sum is that of any batch
            xs = x[lo : s + chunk]
            dist2, num = blocks[0][: len(xs)], blocks[1][: len(xs)]
            np.matmul(xs, lift, out=dist2)
            np.maximum(dist2, floor, out=dist2)
            np.matmul(xs, dipole, out=num)
            num /= dist2
            num /= np.sqrt(dist2, out=dist2)
            out[lo : lo + len(xs)] = np.einsum("qp->q", num)  # a row at a time, as sum(1) but 3 times faster
        return out[: len(q)]

    return field


def winding_number(
    query: np.ndarray, points: np.ndarray, normals: np.ndarray, k: int = 8, areas: np.ndarray | None = None
) -> np.ndarray:
    """Generalized winding number ``(Q,)`` of an oriented point cloud at ``query`` ``(Q, 3)``.

    The dipole sum of Barill et al. 2018 ("Fast winding numbers for soups and clouds"):
    ``w(q) = sum_i a_i (p_i - q) . n_i / (4 pi |p_i - q|^3)`` over points ``(P, 3)`` with outward
    unit ``normals`` ``(P, 3)``; each point's area ``a_i`` is ``point_areas(points, k)`` unless
    ``areas`` ``(P,)`` are given. About 1 inside the sampled surface and 0 outside; the robust
    inside test is ``w > 0.5``. Exact sum in float32 (numpy, BLAS for the products), O(Q P) time; use for up
    to ~10^4 points.
    """
    return winding_field(points, normals, k, areas)(query)
