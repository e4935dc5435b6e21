"""Medial refinement: move skeletal spheres onto the medial axis of an oriented surface sample.

The skeletal point network places each center as a convex combination of input points, which
puts some of them outside the shape (in the concave space between a chair's legs, in a mug's
cavity) and others off the medial axis (shifted towards one side of a tube). When the input has
outward normals (every mesh does), each center is moved onto the medial points of the input
points nearest to it. The medial point of surface point ``p`` is the center of the maximal
inscribed ball that touches the surface at ``p``:

- the ball tangent at ``p`` with inward normal ``-n`` has center ``p - t n``; input point ``q``
  falls inside it once ``t > |q - p|^2 / (2 (p - q) . n)``, so the shrinking-ball radius
  (Ma et al. 2012) is the smallest such ``t`` over all ``q``, in closed form (with a small
  margin, so that a mesh's facets do not stop the ball at every vertex);
- on a sparse sample a thin part's opposite side can slip between samples, so ``t`` is also
  capped at half the chord that the inward ray cuts through the shape, with inside decided by
  the winding number of the oriented points (Barill et al. 2018).

A center takes the inverse-distance-weighted mean of the medial points (and radii) of its
``FEET`` nearest input points, or, if that mean is not inside, the medial point of the nearest
one. A move that does not land inside the surface and the bounding box is not made.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import point_areas, winding_number

RAY_SAMPLES = 24  # geometric depth steps from MIN_DEPTH to the bounding-box diagonal
BISECTIONS = 8
MIN_DEPTH = 1e-3  # fraction of the bounding-box diagonal
FEET = 4  # a center moves to the distance-weighted mean of its nearest surface points' medial points
MARGIN = 0.01  # fraction of the diagonal: a ball is stopped only by points this deep inside it
MAX_ENTRY = 0.05  # a ray that first enters the shape deeper than this (fraction of diag) is not used


@dataclass
class MedialRefinement:
    """Refined centers ``(N, 3)``, the radius ``(N,)`` of each moved center's inscribed ball
    (the points' units; NaN where unchanged) and which centers moved ``(N,)`` bool."""

    centers: np.ndarray
    depth: np.ndarray
    moved: np.ndarray


def shrinking_ball_radius(origins: np.ndarray, normals: np.ndarray, points: np.ndarray,
                          margin: float = 0.0) -> np.ndarray:
    """Radius ``(Q,)`` of the largest ball tangent at each origin ``(Q, 3)`` on the inner side
    of its outward unit normal ``(Q, 3)`` that holds none of ``points`` ``(P, 3)`` deeper than
    ``margin`` (inf if nothing bounds it).

    With a margin ``d``, point ``q`` stops the ball once
    ``t > (|q - p|^2 - d^2) / (2 ((p - q) . n - d))``: the facets of a mesh and small noise
    then no longer stop the ball at every vertex (the instability of the exact medial axis),
    while a wall farther than ``d`` does.
    """
    diff = origins[:, None] - points[None]  # (Q, P, 3): p - q
    along = (diff * normals[:, None]).sum(-1) - margin  # > 0 for q deeper than the margin behind the tangent plane
    sq = (diff * diff).sum(-1) - margin**2
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where((along > 1e-12) & (sq > 1e-18), sq / (2 * along), np.inf)
    return t.min(1)


def inside_chord(origins: np.ndarray, directions: np.ndarray, inside, diag: float) -> np.ndarray:
    """Depth ``(Q,)`` at which each ray ``origins + t directions`` leaves the shape again after
    entering it within ``MAX_ENTRY * diag``; NaN for a ray that does not enter.

    ``inside(x)`` maps ``(X, 3)`` points to ``(X,)`` bool. Depths are sampled geometrically from
    ``MIN_DEPTH * diag`` to ``diag``, then the exit is bisected.
    """
    q = len(origins)
    t = diag * np.geomspace(MIN_DEPTH, 1.0, RAY_SAMPLES)
    x = origins[:, None] + t[None, :, None] * directions[:, None]
    ins = inside(x.reshape(-1, 3)).reshape(q, RAY_SAMPLES)
    entered = ins.any(1)
    entry = ins.argmax(1)
    after = np.arange(RAY_SAMPLES)[None] > entry[:, None]
    out = ~ins & after
    has_exit = out.any(1)
    exit_idx = np.where(has_exit, out.argmax(1), RAY_SAMPLES - 1)
    lo = t[np.maximum(exit_idx - 1, 0)]
    hi = np.where(has_exit, t[exit_idx], t[-1])
    for _ in range(BISECTIONS):
        mid = (lo + hi) / 2
        still = inside(origins + mid[:, None] * directions)
        lo, hi = np.where(still, mid, lo), np.where(still, hi, mid)
    ok = entered & (t[entry] <= MAX_ENTRY * diag)
    return np.where(ok, hi, np.nan)


def medial_refine(centers: np.ndarray, points: np.ndarray, normals: np.ndarray) -> MedialRefinement:
    """Move centers ``(N, 3)`` onto the maximal inscribed balls of an oriented point sample.

    Args:
        centers: skeletal sphere centers ``(N, 3)``.
        points: surface samples ``(P, 3)``, same frame and units.
        normals: outward unit normals ``(P, 3)`` of ``points``; zero where unknown. A cloud
            whose normals point inwards (negative enclosed volume, by the divergence theorem
            on the points' areas) is flipped first.

    A center moves only where the new position is inside the surface (winding number > 0.5)
    and inside the points' bounding box.
    """
    c = np.asarray(centers, np.float64)
    p = np.asarray(points, np.float64)
    n = np.asarray(normals, np.float64)
    known = np.linalg.norm(n, axis=1) > 1e-12
    out = MedialRefinement(centers=c.copy(), depth=np.full(len(c), np.nan), moved=np.zeros(len(c), dtype=bool))
    if known.sum() < 4:
        return out
    n = np.where(known[:, None], n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12), 0.0)
    lo, hi = p.min(0), p.max(0)
    diag = float(np.linalg.norm(hi - lo))
    areas = point_areas(p)
    if (areas * ((p - p.mean(0)) * n).sum(1)).sum() < 0:  # 3 x the enclosed volume: < 0 if inward
        n = -n

    def inside(x: np.ndarray) -> np.ndarray:
        return winding_number(x, p, n, areas=areas) > 0.5

    ps, ns = p[known], n[known]
    k = min(FEET, len(ps))
    d2 = np.maximum((c * c).sum(-1)[:, None] + (ps * ps).sum(-1)[None] - 2 * c @ ps.T, 0)
    feet = np.argsort(d2, axis=1)[:, :k]  # (N, k), nearest first
    origin, normal = ps[feet].reshape(-1, 3), ns[feet].reshape(-1, 3)
    ball = shrinking_ball_radius(origin, normal, p, MARGIN * diag)
    depth = np.minimum(ball, inside_chord(origin, -normal, inside, diag) / 2).reshape(-1, k)
    medial = (origin - np.nan_to_num(depth).reshape(-1, 1) * normal).reshape(-1, k, 3)
    weight = np.where(np.isfinite(depth), 1 / (np.sqrt(np.take_along_axis(d2, feet, 1)) + 1e-3 * diag), 0.0)
    total = weight.sum(1)
    blended = (weight[..., None] * medial).sum(1) / np.maximum(total, 1e-30)[:, None]
    blended_depth = (weight * np.nan_to_num(depth)).sum(1) / np.maximum(total, 1e-30)
    nearest_foot = (medial[:, 0], depth[:, 0], np.isfinite(depth[:, 0]))
    for cand, cand_depth, valid in ((blended, blended_depth, total > 0), nearest_foot):
        todo = valid & ~out.moved
        todo[todo] &= ((cand[todo] >= lo) & (cand[todo] <= hi)).all(1)
        if not todo.any():
            continue
        ok = np.zeros(len(c), dtype=bool)
        ok[todo] = inside(cand[todo])
        out.centers[ok] = cand[ok]
        out.depth[ok] = cand_depth[ok]
        out.moved |= ok
    return out
