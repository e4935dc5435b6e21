"""Training losses of paper §3.1 and §3.2 (used by ``train.py`` only: the extension ships
inference alone). Every loss is a batch mean (a scalar tensor).

Point sets are ``(B, K, 3)`` input points and ``(B, N, 3)`` skeletal points with radii
``(B, N)``, all in the normalized frame.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

from point2skeleton_addon.core.network.ops import gather, nearest_distance, square_distance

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


MEDIAL_MARGIN = 0.02  # in the normalized frame (longest side 2): 1 % of a unit-cube diagonal-ish
MEDIAL_MAX_RADIUS = 1.0


@torch.no_grad()
def medial_targets(
    points: Tensor, normals: Tensor, margin: float = MEDIAL_MARGIN, queries: int = 512
) -> tuple[Tensor, Tensor, Tensor]:
    """The medial ball of every oriented input point: the training target of ``medial_loss``.

    For point ``p`` with outward unit normal ``n`` the shrinking-ball radius (Ma et al. 2012) is
    ``t = min_q (|q - p|^2 - d^2) / (2 ((p - q) . n - d))`` over the other points ``q`` with a
    margin ``d`` (so neighbours on the same facet do not stop the ball), and the medial point is
    ``p - t n``. A ball counts only if it is bounded, at most ``MEDIAL_MAX_RADIUS``, and its
    center is inside the shape by the winding number of the oriented points (a ball that slipped
    between the samples of a thin part is not).

    Args:
        points: ``(B, K, 3)``; normals ``(B, K, 3)`` outward unit (zero: unknown). The balls are
            those of the first ``queries`` points (FPS-ordered input: an even subset).
    Returns:
        medial centers ``(B, Q, 3)``, radii ``(B, Q)`` and a ``(B, Q)`` bool validity mask.
    """
    p, n = points, normals
    o, on = p[:, :queries], n[:, :queries]
    along = (o * on).sum(-1, keepdim=True) - on @ p.transpose(1, 2) - margin  # (B, Q, K): (p - q) . n - d
    sq = square_distance(o, p) - margin**2
    t = (sq / along.clamp_min(1e-9) / 2).masked_fill_((along <= 1e-9) | (sq <= 1e-9), torch.inf)
    radius = t.amin(-1)
    known = on.abs().sum(-1) > 0
    bounded = torch.isfinite(radius) & (radius <= MEDIAL_MAX_RADIUS) & known
    radius = torch.where(bounded, radius, torch.zeros_like(radius))
    centers = o - radius[..., None] * on
    # Winding number of the oriented points at the medial points (Barill et al. 2018).
    kk = min(8, p.shape[1] - 1)
    r8 = square_distance(p, p).topk(kk + 1, dim=-1, largest=False).values[..., kk]
    area = torch.pi * r8 / 8 / (4 * torch.pi)  # a_i / (4 pi), r8 is already squared
    dot = (p * n).sum(-1)[:, None] - centers @ n.transpose(1, 2)  # (B, Q, K): (p_i - x) . n_i
    d2 = square_distance(centers, p).clamp_min(1e-12)
    w = (dot * area[:, None] / (d2 * d2.sqrt())).sum(-1)
    return centers, radius, bounded & (w > 0.5)


def medial_loss(centers: Tensor, radii: Tensor, targets: tuple[Tensor, Tensor, Tensor]) -> Tensor:
    """Distillation of the medial refinement: skeletal spheres on the medial balls of the input.

    Mean distance of each center ``(B, N, 3)`` to its nearest valid medial point, plus the mean
    distance of each valid medial point to its nearest center (coverage), plus the mean absolute
    difference of each radius ``(B, N)`` from the radius of the medial ball nearest its center.
    Shapes with no valid medial point contribute nothing.
    """
    m, mr, valid = targets
    far = torch.where(valid, 0.0, 1e6)[:, None, :]  # invalid targets are pushed out of reach
    d = square_distance(centers, m) + far  # (B, N, K)
    d_c, idx = d.min(-1)
    has = valid.any(-1).float()
    to_axis = (d_c.clamp_min(1e-12).sqrt().mean(-1) * has).sum() / has.sum().clamp_min(1)
    d_m = (square_distance(m, centers).min(-1).values.clamp_min(1e-12).sqrt() * valid).sum(-1)
    coverage = (d_m / valid.sum(-1).clamp_min(1)).sum() / has.sum().clamp_min(1)
    target_r = torch.gather(mr, 1, idx)
    radius = ((radii - target_r).abs().mean(-1) * has).sum() / has.sum().clamp_min(1)
    return to_axis + coverage + radius
