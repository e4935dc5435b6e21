"""Training losses of paper §3.1 and §3.2. Every loss is a batch mean (a scalar tensor).

Point sets are ``(B, K, 3)`` input points and ``(B, N, 3)`` skeletal points with radii
``(B, N)``, all in the normalized frame.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

from .ops import gather, nearest_distance, square_distance

LAMBDA_POINT = 0.3
LAMBDA_RADIUS = 0.4

# The 8 unit directions (±η, ±η, ±η), 3η² = 1, of the sampling loss.
SPHERE_DIRECTIONS = (
    torch.tensor([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=torch.float32) / 3**0.5
)


def chamfer(a: Tensor, b: Tensor) -> Tensor:
    """Symmetric Chamfer distance (mean of unsquared nearest distances, both ways)."""
    return nearest_distance(a, b)[0].mean() + nearest_distance(b, a)[0].mean()


def sampling_loss(points: Tensor, centers: Tensor, radii: Tensor) -> Tensor:
    """L_s: Chamfer distance between 8 samples on every skeletal sphere and the input."""
    dirs = SPHERE_DIRECTIONS.to(centers)
    samples = centers[:, :, None] + radii[:, :, None, None] * dirs  # (B, N, 8, 3)
    return chamfer(samples.flatten(1, 2), points)


def point_to_sphere_loss(points: Tensor, centers: Tensor, radii: Tensor) -> Tensor:
    """L_p: input points on their closest sphere, and each sphere touching its closest point.

    The paper's two sums are taken as means of absolute deviations, so that a point inside
    its sphere is penalized like one outside it.
    """
    d_p, idx = nearest_distance(points, centers)  # (B, K)
    r_p = gather(radii[..., None], idx)[..., 0]
    d_c, _ = nearest_distance(centers, points)  # (B, N)
    return (d_p - r_p).abs().mean() + (d_c - radii).abs().mean()


def radius_loss(radii: Tensor) -> Tensor:
    """L_r = -mean(r): favours large spheres."""
    return -radii.mean()


def skeletal_loss(
    points: Tensor,
    centers: Tensor,
    radii: Tensor,
    lambda_point: float = LAMBDA_POINT,
    lambda_radius: float = LAMBDA_RADIUS,
) -> Tensor:
    """L_skel = L_s + λ1 L_p + λ2 L_r (λ1 = 0.3, λ2 = 0.4 by default)."""
    return (
        sampling_loss(points, centers, radii)
        + lambda_point * point_to_sphere_loss(points, centers, radii)
        + lambda_radius * radius_loss(radii)
    )


def inside_loss(points: Tensor, normals: Tensor, centers: Tensor, k: int = 4) -> Tensor:
    """Hinge on centers in front of the oriented surface (training only; not in the paper).

    For each center, the mean signed distance ``(c - p) · n`` to the tangent planes of its ``k``
    nearest input points ``p`` with outward unit normals ``n`` ``(B, K, 3)``; positive means
    outside. Zero normals (shapes without normals) contribute nothing. Keeps skeletal points
    behind the surface of thin and concave parts, where a convex combination can leave the shape.
    """
    idx = square_distance(centers, points).topk(k, dim=-1, largest=False).indices  # (B, N, k)
    p, n = gather(points, idx), gather(normals, idx)
    signed = ((centers[:, :, None] - p) * n).sum(-1).mean(-1)
    return signed.clamp_min(0).mean()


def pretrain_loss(points: Tensor, centers: Tensor) -> Tensor:
    """CD between the skeletal points and the input, spreading the points over the shape."""
    return chamfer(centers, points)


def masked_balanced_bce(logits: Tensor, target: Tensor, known: Tensor) -> Tensor:
    """L_link, the masked balanced cross-entropy of the GAE.

    Args:
        logits: ``(B, N, N)`` predicted link logits Â.
        target: ``(B, N, N)`` 0/1 initial adjacency A.
        known: ``(B, N, N)`` 0/1 mask M of known existing and known absent links.

    The balance weight ξ is, per graph, the number of known absent links over known existing ones.
    """
    target = target.float()
    known = known.float()
    pos = (known * target).sum((1, 2))
    neg = (known * (1 - target)).sum((1, 2))
    xi = (neg / pos.clamp_min(1))[:, None, None]
    loss = xi * target * F.softplus(-logits) + (1 - target) * F.softplus(logits)
    return (known * loss).mean()
