"""The envelope's own radii, fitted to the input's surface (``envelope_radii``).

The skeleton's spheres are maximal inscribed balls: where a part's section is not round (a thigh,
a torso, a hand) the round cones between them keep only the section's inscribed disc, and the
envelope loses up to half of such a part. The envelope is a product of its own, so each sphere
gets an *envelope radius*. Each surface point is read as a distance ``d`` from the skeleton: from
the center of the interpolated sphere that touches the point's nearest place on the envelope. For
a section at distances ``d(θ)`` around an axis and a circle of radius ``R``, growing ``R`` gains
area inside the section in the directions where ``d > R`` and adds area outside it where
``d < R``; with the outside counted a little heavier than the inside, the best ``R`` is a quantile
of ``d`` over the directions just under the median (``QUANTILE``). Each sphere takes that quantile
of its points' ratios ``d / r`` (each point weighted by its interpolation weight of the sphere
over ``d``: area-uniform samples stand for an angle ``1 / d`` around an axis), clipped to
``[MIN_GROWTH, MAX_GROWTH]``: a sphere that reaches past the surface shrinks a little, and none
grows into a blob.
"""

from __future__ import annotations

import numpy as np

from ..skeleton.skeletal_mesh import SkeletalMesh
from .primitives import primitive_spheres, safe_radii

MAX_GROWTH = 1.4  # an envelope radius is at most this many times its sphere's radius
MIN_GROWTH = 0.95  # and at least this many: a sphere that reaches past the surface shrinks a little
QUANTILE = 0.45  # of the distance over the directions around the skeleton, a little under the median
NEAREST_SPHERES = 8  # candidate spheres per surface point, by center distance

__all__ = ["MAX_GROWTH", "MIN_GROWTH", "QUANTILE", "envelope_radii"]


def _cone_feet(q: np.ndarray, c1: np.ndarray, c2: np.ndarray, r1: np.ndarray, r2: np.ndarray):
    """Signed distance ``(K,)`` from points ``(K, 3)`` to the round cones of sphere pairs
    (``(K, 3)``, ``(K,)``) and the interpolation parameter ``t`` ``(K,)`` in [0, 1] of the
    sphere ``(1 - t) s1 + t s2`` whose surface holds the nearest point."""
    d = c2 - c1
    length = np.linalg.norm(d, axis=-1)
    axis = d / np.maximum(length, 1e-20)[:, None]
    w = q - c1
    to1 = np.linalg.norm(w, axis=-1) - r1
    to2 = np.linalg.norm(q - c2, axis=-1) - r2
    x = (w * axis).sum(-1)
    y = np.sqrt(np.maximum((w * w).sum(-1) - x * x, 0.0))
    s = (r1 - r2) / np.maximum(length, 1e-20)
    k = np.sqrt(np.maximum(1 - s * s, 0.0))
    u = x * k - y * s
    t = np.clip(u / np.maximum(length * k, 1e-20), 0.0, 1.0)
    dist = np.where(u < 0, to1, np.where(u > length * k, to2, x * s + y * k - r1))
    nested = np.abs(r1 - r2) >= length  # one sphere holds the other: its own surface is the hull's
    t = np.where(nested, (r2 > r1).astype(np.float64), t)
    dist = np.where(nested, np.where(r2 > r1, to2, to1), dist)
    return dist, t


def _plane_feet(q: np.ndarray, c: np.ndarray, r: np.ndarray):
    """Signed distance ``(K,)`` from points ``(K, 3)`` to the two tangent planes of sphere triples
    (``(K, 3, 3)``, ``(K, 3)``) where the foot lies in the tangent triangle (``inf`` elsewhere),
    and the foot's barycentric weights ``(K, 3)``: those of the interpolated sphere touching it."""
    from .distance import tangent_planes

    normals, tangent, ok = tangent_planes(c, r)
    best = np.full(len(q), np.inf)
    weights = np.zeros((len(q), 3))
    for side in (0, 1):
        n, t = normals[:, side], tangent[:, side]
        val = (q * n).sum(-1) - ((n * c[:, 0]).sum(-1) + r[:, 0])
        f = q - val[:, None] * n - t[:, 0]
        e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
        d11, d12, d22 = (e1 * e1).sum(-1), (e1 * e2).sum(-1), (e2 * e2).sum(-1)
        det = np.maximum(d11 * d22 - d12 * d12, 1e-30)
        f1, f2 = (f * e1).sum(-1), (f * e2).sum(-1)
        b = np.stack([np.zeros_like(f1), (d22 * f1 - d12 * f2) / det, (d11 * f2 - d12 * f1) / det], 1)
        b[:, 0] = 1 - b[:, 1] - b[:, 2]
        valid = ok & (b >= 0).all(1) & (val + (b * r).sum(1) >= 0) & (val < best)
        best = np.where(valid, val, best)
        weights[valid] = b[valid]
    return best, weights


def _nearest_spheres(q: np.ndarray, c: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For points ``(K, 3)`` on primitives of sphere triples (``(K, 3, 3)``, ``(K, 3)``): the
    signed distance ``(K,)`` to the primitive and the interpolation weights ``(K, 3)`` of the
    sphere whose surface holds the nearest point (its center ``Σ w c``, radius ``Σ w r``)."""
    best, weights = _plane_feet(q, c, r)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        d, t = _cone_feet(q, c[:, a], c[:, b], r[:, a], r[:, b])
        better = d < best
        best = np.where(better, d, best)
        w = np.zeros((len(q), 3))
        w[:, a], w[:, b] = 1 - t, t
        weights[better] = w[better]
    return best, weights


def envelope_radii(skel: SkeletalMesh, points: np.ndarray) -> np.ndarray:
    """The envelope's radius ``(N,)`` float32 of each skeletal sphere, fitted to surface samples.

    Args:
        skel: the skeletal mesh (its spheres maximal inscribed balls of the surface), any units.
        points: surface samples ``(M, 3)`` in the skeletal mesh's frame and units, about uniform
            over the area (a mesh's area-weighted samples, a scan's points).

    Each point is measured to the primitives (sphere, cone, slab) of the sphere whose surface is
    nearest to it among its ``NEAREST_SPHERES`` nearest centers; on the nearest primitive, the
    interpolated sphere touching the nearest point gives the ratio ``d / r`` of the point's
    distance from its center to its radius. Each sphere's radius is scaled by the weighted
    ``QUANTILE`` of the ratios of its points (weight: the point's interpolation weight of the
    sphere over ``d``), clipped to ``[MIN_GROWTH, MAX_GROWTH]`` (see the module docstring);
    spheres that no point reaches keep their radius. Zero or tiny radii are first raised as the envelope raises them
    (``primitives.safe_radii``).
    """
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

    radii, _ = safe_radii(skel)
    q = np.asarray(points, np.float64).reshape(-1, 3)
    q = q[np.isfinite(q).all(1)]
    n = skel.num_vertices
    if not len(q) or not n:
        return radii.astype(np.float32)
    centers = skel.centers.astype(np.float64)
    k = min(NEAREST_SPHERES, n)
    _, near = cKDTree(centers).query(q, k=k)
    near = near.reshape(len(q), k)
    gap = np.linalg.norm(q[:, None] - centers[near], axis=-1) - radii[near]
    sphere = near[np.arange(len(q)), gap.argmin(1)]
    # Candidate primitives: those holding each point's nearest sphere (CSR by sphere).
    prims = primitive_spheres(skel)
    holder = np.repeat(np.arange(len(prims)), 3)
    member = prims.ravel()
    distinct = np.ones(len(member), bool)
    distinct.reshape(-1, 3)[:, 1] = prims[:, 1] != prims[:, 0]
    distinct.reshape(-1, 3)[:, 2] = (prims[:, 2] != prims[:, 0]) & (prims[:, 2] != prims[:, 1])
    holder, member = holder[distinct], member[distinct]
    order = np.argsort(member, kind="stable")
    start = np.searchsorted(member[order], np.arange(n + 1))
    count = np.diff(start)[sphere]
    point = np.repeat(np.arange(len(q)), count)
    pos = np.arange(len(point)) - np.repeat(np.cumsum(count) - count, count) + np.repeat(start[sphere], count)
    cand = holder[order[pos]]
    c, r = centers[prims[cand]], radii[prims[cand]]
    dist, w = _nearest_spheres(q[point], c, r)
    # The nearest candidate per point.
    pick = np.lexsort((dist, point))
    first = np.ones(len(pick), bool)
    first[1:] = point[pick][1:] != point[pick][:-1]
    pick = pick[first]
    c, r, w, qp = c[pick], r[pick], w[pick], q[point[pick]]
    rho = np.linalg.norm(qp - np.einsum("kj,kjx->kx", w, c), axis=1)
    ratio = rho / np.maximum((w * r).sum(1), 1e-20)
    # Per sphere: the weighted quantile of its points' ratios.
    owner = prims[cand[pick]].ravel()
    value = np.repeat(ratio, 3)
    weight = (w / np.maximum(rho, 1e-20)[:, None]).ravel()
    keep = weight > 0
    owner, value, weight = owner[keep], value[keep], weight[keep]
    order = np.lexsort((value, owner))
    owner, value, cum = owner[order], value[order], np.cumsum(weight[order])
    start = np.searchsorted(owner, np.arange(n))
    end = np.searchsorted(owner, np.arange(n), side="right")
    before = np.where(start > 0, cum[np.maximum(start - 1, 0)], 0.0)
    total = np.where(end > start, cum[np.maximum(end - 1, 0)] - before, 0.0)
    at = np.searchsorted(cum, before + QUANTILE * total, side="left")
    at = np.clip(at, start, np.maximum(end - 1, start))
    growth = np.where(end > start, value[np.minimum(at, len(value) - 1)], 1.0)
    return (radii * np.clip(growth, MIN_GROWTH, MAX_GROWTH)).astype(np.float32)
