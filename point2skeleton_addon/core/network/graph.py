"""Graph initialization priors of paper §3.2, batched.

Skeletal points are ``(B, N, 3)``, input points ``(B, K, 3)``; adjacency matrices are
``(B, N, N)`` bool, symmetric, with an empty diagonal.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from .ops import square_distance


@dataclass
class InitialGraph:
    """``existing``: known existing links A. ``known``: mask M of known links (existing or absent)."""

    existing: Tensor
    known: Tensor


def _symmetric_scatter(shape: tuple[int, int, int], i: Tensor, j: Tensor, device) -> Tensor:
    """Bool ``(B, N, N)`` with ones at ``[b, i, j]`` and ``[b, j, i]``; ``i``, ``j`` are ``(B, L)``."""
    out = torch.zeros(shape, dtype=torch.bool, device=device)
    b = torch.arange(shape[0], device=device)[:, None].expand_as(i)
    out[b, i, j] = True
    out[b, j, i] = True
    return out


def initial_graph(centers: Tensor, points: Tensor, farthest: int | None = None) -> InitialGraph:
    """Known links from the topology and recovery priors.

    Topology prior: each node links to its closest node, and not to its ``farthest`` farthest
    nodes (default N // 2). Recovery prior: the two skeletal points closest to each input
    point are linked.
    """
    b, n, _ = centers.shape
    shape = (b, n, n)
    farthest = n // 2 if farthest is None else min(farthest, n - 2)
    d = square_distance(centers, centers)
    d_self = d.masked_fill(torch.eye(n, dtype=torch.bool, device=d.device), float("inf"))
    nearest = d_self.argmin(-1)  # (B, N)
    rows = torch.arange(n, device=d.device).expand(b, n)
    existing = _symmetric_scatter(shape, rows, nearest, d.device)
    two = square_distance(points, centers).topk(2, dim=-1, largest=False).indices  # (B, K, 2)
    existing |= _symmetric_scatter(shape, two[..., 0], two[..., 1], d.device)
    existing &= ~torch.eye(n, dtype=torch.bool, device=d.device)
    absent = torch.zeros(shape, dtype=torch.bool, device=d.device)
    if farthest > 0:
        far = d.topk(farthest, dim=-1).indices  # (B, N, k)
        absent = _symmetric_scatter(shape, rows[..., None].expand_as(far).flatten(1), far.flatten(1), d.device)
    absent &= ~existing
    return InitialGraph(existing=existing, known=existing | absent)
