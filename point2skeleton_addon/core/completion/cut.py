"""A side cut away: a patch of mirror images beyond a plane that bounds the cloud.

A scan that misses one side of a shape (its far side, a part outside the field of view) leaves
the cloud bounded by the plane of the cut, with the cut parts' walls ending at it in open rims.
Where the shape's mirror image shows that side, the reflections of the observed points land
beyond that plane, in one large patch that meets the cloud at the plane: a *cut patch*. A hole
inside the shape is surrounded by the cloud, so no plane bounds it; a cut patch needs no rim
evidence of its own, and a side seen from every direction is what a cut leaves.

A patch is a cut patch where it holds ``CUT_SHARE`` of the observed points or more and, for one
of ``DIRECTIONS`` directions spread over the sphere, ``BEYOND`` of its reflections or more lie
beyond the cloud's farthest point along it (less the gap's reach); the reflections beyond the
plane are kept. The mirror image of an asymmetric part of a full cloud (a chair's back reflected
in front of its seat) also lands beyond the cloud, but it is smaller than a side cut away
(ShapeNet validation, bare: at most 5 % of the points on full clouds; 7-28 % on side cuts).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

CUT_SHARE = 0.07  # of the observed points: a smaller patch is no side cut away
BEYOND = 0.9  # share of a patch's reflections beyond the bounding plane
CUT_RIM = 0.5  # of the observed points that a cut patch touches, the share that must be boundary points
# (ShapeNet validation, bare: 0.6-1.0 at a side cut away, 0.0-0.25 at an asymmetric part's image on a full cloud)
CUT_SCORE = 0.45  # a mirror plane scoring this (below symmetry.MIN_SCORE) shows a side cut away: a side
# cut across the plane leaves fewer points whose mirror image was seen
DIRECTIONS = 256  # directions tried for the plane of the cut


def sphere_directions(count: int) -> np.ndarray:
    """``(count, 3)`` unit directions spread evenly over the sphere (a Fibonacci lattice)."""
    k = np.arange(count) + 0.5
    z = 1 - 2 * k / count
    phi = np.pi * (1 + 5**0.5) * k
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def cut_patches(
    points: np.ndarray,
    x: np.ndarray,
    patch: np.ndarray,
    reach: float,
    touching: np.ndarray,
    rim: Callable[[np.ndarray], np.ndarray],
) -> np.ndarray:
    """``(C,)`` bool: the candidates ``x`` ``(C, 3)`` (reflections in the gaps of the cloud
    ``points`` ``(P, 3)``, labelled by their patch ``patch`` ``(C,)``) that lie in a cut patch,
    beyond its plane (the module's docstring). ``reach``: the gaps' (a reflection in a gap is
    at least that far from every point); ``touching`` ``(C,)``: the index of the observed point
    each candidate touches, -1 where none; ``rim``: whether observed points (indices ``(A,)``)
    are boundary points, ``(A,)`` bool."""
    keep = np.zeros(len(x), dtype=bool)
    if not len(x):
        return keep
    size = np.bincount(patch)
    big = np.flatnonzero(size >= max(CUT_SHARE * len(points), 1))
    if not len(big):
        return keep
    u = sphere_directions(DIRECTIONS)
    top = (points @ u.T).max(0) - reach  # (D,): the bounding plane along each direction
    for k in big:  # a few large patches
        at = np.flatnonzero(patch == k)
        beyond = (x[at] @ u.T) > top  # (A, D)
        best = int(np.argmax(beyond.sum(0)))
        if beyond[:, best].mean() < BEYOND:
            continue
        at = at[beyond[:, best]]
        met = np.unique(touching[at][touching[at] >= 0])
        if len(met) and rim(met).mean() >= CUT_RIM:
            keep[at] = True
    return keep
