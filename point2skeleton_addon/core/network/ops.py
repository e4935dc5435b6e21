"""Batched point-cloud tensor operations: sampling, neighbour search and gathering.

All functions are pure PyTorch and run on any device. Shapes use B for the batch,
M or N for point counts and C for channels.
"""

from __future__ import annotations

import torch
from torch import Tensor

from ..errors import InternalError
from ..geometry.measure import ZERO_LENGTH


def farthest_point_order(points: Tensor, n: int) -> Tensor:
    """Indices of ``n`` farthest-point samples, in sampling order.

    The first sample is point 0, so the result is deterministic. Because farthest point
    sampling is greedy, every prefix ``order[:, :m]`` is itself the FPS sample of size ``m``;
    the encoder relies on this to take all its levels from one ordering.

    Args:
        points: ``(B, M, 3)`` float coordinates.
        n: number of samples, ``1 <= n <= M``.

    Returns:
        ``(B, n)`` int64 indices into ``M``.
    """
    b, m, _ = points.shape
    if not 1 <= n <= m:
        raise InternalError(f"cannot take {n} farthest points from {m}")
    order = torch.empty(b, n, dtype=torch.long, device=points.device)
    nearest = torch.full((b, m), float("inf"), dtype=points.dtype, device=points.device)
    farthest = torch.zeros(b, dtype=torch.long, device=points.device)
    rows = torch.arange(b, device=points.device)
    for i in range(n):
        order[:, i] = farthest
        d = (points - points[rows, farthest, None]).square().sum(-1)
        nearest = torch.minimum(nearest, d)
        farthest = nearest.argmax(-1)
    return order


def farthest_first_order(points: Tensor, n: int) -> Tensor:
    """An order ``(B, M)`` of all the points ``(B, M, 3)``: the ``n`` farthest-point samples first,
    in sampling order, then the others in their own order (the layout the encoder expects)."""
    first = farthest_point_order(points, n)
    rest = torch.ones(points.shape[:2], dtype=torch.bool, device=points.device).scatter_(1, first, False)
    return torch.cat([first, rest.nonzero()[:, 1].view(len(points), -1)], dim=1)


def gather(values: Tensor, index: Tensor) -> Tensor:
    """Gather rows of ``values`` ``(B, M, C)`` with ``index`` ``(B, ...)`` -> ``(B, ..., C)``."""
    b = values.shape[0]
    flat = index.reshape(b, -1)
    out = torch.gather(values, 1, flat[..., None].expand(-1, -1, values.shape[-1]))
    return out.reshape(*index.shape, values.shape[-1])


def square_distance(a: Tensor, b: Tensor) -> Tensor:
    """Pairwise squared distances between ``(B, N, 3)`` and ``(B, M, 3)`` -> ``(B, N, M)``."""
    d = a.square().sum(-1)[..., :, None] + b.square().sum(-1)[..., None, :] - 2 * a @ b.transpose(1, 2)
    return d.clamp_min_(0.0)


def nearest_neighbours(centers: Tensor, points: Tensor, k: int) -> tuple[Tensor, Tensor]:
    """The ``k`` nearest points of each center, nearest first.

    Args:
        centers: ``(B, S, 3)`` query points.
        points: ``(B, M, 3)`` searched points.
        k: neighbours per center (clamped to ``M``).

    Returns:
        ``(B, S, k)`` int64 indices into ``M`` and their squared distances ``(B, S, k)``. Equal
        distances (common: a center on a shape's mirror plane) are ordered by index, so the
        result does not depend on how a torch build breaks ties (``numpy_ops.nearest_neighbours``
        gives the same), and the first ``k' < k`` columns are the ``k'`` nearest.
    """
    k = min(k, points.shape[1])
    d = square_distance(centers, points) + 0.0  # >= 0 and never -0.0: its bits sort as the values
    index = torch.arange(points.shape[1], device=points.device)
    key = (d.contiguous().view(torch.int32).long() << 32) | index  # (distance, index) as one int64
    idx = key.topk(k, dim=-1, largest=False).values & 0xFFFFFFFF
    return idx, d.gather(-1, idx)


def within_ball(index: Tensor, square_dist: Tensor, radius: float) -> Tensor:
    """Neighbours ``(B, S, k)`` from ``nearest_neighbours`` with those farther than ``radius``
    replaced by the nearest (PointNet++'s ball query padding)."""
    return torch.where(square_dist > radius * radius, index[..., :1], index)


def ball_query(centers: Tensor, points: Tensor, radius: float, k: int) -> Tensor:
    """Up to ``k`` neighbours ``(B, S, k)`` (int64 indices into ``M``) of each center ``(B, S, 3)``
    among ``points`` ``(B, M, 3)`` within ``radius``, nearest first, padded with the nearest one
    (``nearest_neighbours`` then ``within_ball``)."""
    return within_ball(*nearest_neighbours(centers, points, k), radius)


def nearest_distance(a: Tensor, b: Tensor) -> tuple[Tensor, Tensor]:
    """For each point of ``a`` ``(B, N, 3)``, distance ``(B, N)`` and index ``(B, N)`` of its nearest in ``b``.

    The distance is taken from the coordinate differences: ``square_distance``'s expanded form
    loses ~1e-5 to cancellation at short range in float32."""
    idx = square_distance(a, b).argmin(-1)
    return (a - gather(b, idx)).square().sum(-1).clamp_min(ZERO_LENGTH).sqrt(), idx
