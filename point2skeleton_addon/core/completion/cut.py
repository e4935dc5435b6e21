"""A side cut away: a patch of mirror images beyond a plane that bounds the cloud.

A scan that misses one side of a shape (its far side, a part outside the field of view) leaves
the cloud bounded by the plane of the cut, with the cut parts' walls ending at it in open rims.
Where the shape's mirror image shows that side, the reflections of the observed points land
beyond that plane, in one large patch that meets the cloud at the plane, along the open rims
of the walls cut: a *cut patch*. A hole inside the shape is surrounded by the cloud, so no plane
bounds it, and the side cut away is seen from most directions, so a cut patch is kept whatever
the ray test and the best plane say of it.

Where a mirror image shows only part of the side cut away (the cut crosses the mirror plane,
so both halves of what lies across it are missing), the walls that leave the cut's rim go on
straight, as they left it (``continued``), as far as the cut patch reaches beyond the plane,
within the extent of the cloud and its mirror image.

A patch is a cut patch where it holds ``CUT_SHARE`` of the observed points or more, for one of
``DIRECTIONS`` directions spread over the sphere ``BEYOND`` of its reflections or more lie beyond
the cloud's farthest point along it (less the gap's reach), and of the observed points that
those reflections touch (``CUT_MET`` or more), ``CUT_RIM`` or more are boundary points, their
normals not all alike (``CUT_ALIKE``: the edge of an open sheet with its normals to one side is
no cut through a closed surface); the reflections beyond the plane are kept, inside the cloud's
bounding box or outside it, where they reach no farther beyond it than ``CUT_DEPTH`` of the
cloud's diagonal (the image in a plane off the shape's middle, a guitar's neck reflected past
its body, reaches farther). The mirror image of an asymmetric part of a full cloud (a chair's
back reflected in front of its seat, as large as a third of the cloud) lands beyond the cloud
too, but it meets the cloud where its surface goes on, not at open rims.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from ..geometry.neighbours import Neighbours
from .boundary import OPEN_ANGLE, open_sectors

if TYPE_CHECKING:
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue] (scipy loads it lazily)

CUT_SHARE = 0.07  # of the observed points: a smaller patch is no side cut away
BEYOND = 0.9  # share of a patch's reflections beyond the bounding plane
CUT_RIM = 0.55  # of the observed points that a cut patch touches, the share that must be boundary points
# (ShapeNet validation, bare: 0.58-1.0 at a side cut away, 0.0-0.5 at an asymmetric part's image)
CUT_MET = 5  # observed points that a cut patch touches, at least
CUT_ALIKE = 0.95  # length of the mean of the met rim points' unit normals above which they face one way: the
# edge of an open sheet seen from one side, not a wall cut around (ShapeNet validation cut patches: 0.21-0.92)
CUT_DEPTH = 0.3  # of the cloud's diagonal: a cut patch reaches no farther beyond its plane (ShapeNet validation,
# bare: 0.03-0.25 at a side cut away or an unseen side, 0.37-0.41 at the image in a plane off the shape's middle)
CUT_SCORE = 0.45  # a mirror plane scoring this (below symmetry.MIN_SCORE) shows a side cut away: a side
# cut across the plane leaves fewer points whose mirror image was seen
DIRECTIONS = 256
ALONG = 0.8  # cosine: a rim's way out within this of the cut's normal is continued across the cut
STEP = 0.6  # point spacings between the samples continuing a wall  # directions tried for the plane of the cut


def sphere_directions(count: int) -> np.ndarray:
    """``(count, 3)`` unit directions spread evenly over the sphere (a Fibonacci lattice)."""
    k = np.arange(count) + 0.5
    z = 1 - 2 * k / count
    phi = np.pi * (1 + 5**0.5) * k
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def bounding_planes(points: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """The ``DIRECTIONS`` unit directions ``(D, 3)`` (``sphere_directions``) and, along each, the
    plane bounding the cloud ``points`` ``(P, 3)`` less ``reach`` ``(D,)``: a reflection beyond it
    lies beyond the cloud (the planes that ``cut_patches`` reads)."""
    u = sphere_directions(DIRECTIONS)
    return u, (np.asarray(points, np.float64) @ u.T).max(0) - reach


def may_cut(x: np.ndarray, planes: Callable[[], tuple[np.ndarray, np.ndarray]], observed: int) -> bool:
    """Whether the candidates ``x`` ``(C, 3)`` could hold a cut patch of a cloud of ``observed``
    points bounded by ``planes()`` (``bounding_planes``, asked only where there are enough
    candidates): a cut patch holds ``CUT_SHARE`` of them or more, ``BEYOND`` of its candidates
    beyond one plane, so at least that many of ``x`` lie beyond it. Cheaper than linking them
    into patches, and exact as a condition for it."""
    if len(x) < CUT_SHARE * observed:
        return False
    u, top = planes()
    return int(((x @ u.T) > top).sum(0).max()) >= BEYOND * CUT_SHARE * observed


def cut_patches(
    points: np.ndarray,
    x: np.ndarray,
    patch: np.ndarray,
    reach: float,
    touching: np.ndarray,
    rim: Callable[[np.ndarray], np.ndarray],
    normals: np.ndarray,
    planes: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, list[tuple[np.ndarray, float, float]]]:
    """``(C,)`` bool: the candidates ``x`` ``(C, 3)`` (reflections in the gaps of the cloud
    ``points`` ``(P, 3)``, labelled by their patch ``patch`` ``(C,)``) that lie in a cut patch,
    beyond its plane (the module's docstring). ``reach``: the gaps' (a reflection in a gap is
    at least that far from every point); ``touching`` ``(C,)``: the index of the observed point
    each candidate touches, -1 where none; ``rim``: whether observed points (indices ``(A,)``)
    are boundary points, ``(A,)`` bool; ``normals`` ``(P, 3)``: the points' unit normals;
    ``planes``: ``bounding_planes(points, reach)``, if made. Also
    the cuts found, each as the unit normal ``(3,)`` of its plane (pointing away from the cloud),
    the plane's offset along it and the depth of its patch beyond the plane."""
    keep = np.zeros(len(x), dtype=bool)
    cuts: list[tuple[np.ndarray, float, float]] = []
    if not len(x):
        return keep, cuts
    size = np.bincount(patch)
    big = np.flatnonzero(size >= max(CUT_SHARE * len(points), 1))
    if not len(big):
        return keep, cuts
    u, top = bounding_planes(points, reach) if planes is None else planes  # (D,): the bounding plane along each
    diag = float(np.linalg.norm(np.ptp(points, axis=0)))
    for k in big:  # a few large patches
        at = np.flatnonzero(patch == k)
        beyond = (x[at] @ u.T) > top  # (A, D)
        best = int(np.argmax(beyond.sum(0)))
        if beyond[:, best].mean() < BEYOND:
            continue
        at = at[beyond[:, best]]
        met = np.unique(touching[at][touching[at] >= 0])
        plane = top[best] + reach
        depth = float((x[at] @ u[best]).max() - plane)
        if len(met) < CUT_MET or rim(met).mean() < CUT_RIM or depth > CUT_DEPTH * diag:
            continue
        if np.linalg.norm(normals[met].mean(0)) <= CUT_ALIKE:  # a one-sided open sheet's edge faces one way
            keep[at] = True
            cuts.append((u[best], float(plane), depth))
    return keep, cuts


def continued(
    points: np.ndarray,
    normals: np.ndarray,
    cuts: list[tuple[np.ndarray, float, float]],
    tree: cKDTree,
    spacing: float,
    reach: float,
    near: Neighbours,
) -> tuple[np.ndarray, np.ndarray]:
    """Samples ``(S, 3)`` and their normals ``(S, 3)`` continuing the walls of the observed
    ``points`` ``(P, 3)`` (unit ``normals``, searched by ``near``) across each of ``cuts``
    (``cut_patches``): from each boundary point within ``reach`` of the cut's plane whose way
    out of the surface (``boundary.open_sectors``) leaves it within ``ALONG`` of the plane's
    normal, straight along that way every ``STEP`` spacings, as deep as the cut's patch goes
    and within the bounding box of ``tree`` (the points and the samples added so far), up to
    the first sample within ``reach`` of a point of ``tree``: the wall goes on as it left the
    cut until it meets the surface that the mirror image shows. The normals are the rim points'.
    """
    xs, ns = [np.empty((0, 3))], [np.empty((0, 3))]
    lo, hi = tree.mins, tree.maxes
    for u, plane, depth in cuts:
        at = np.flatnonzero(points @ u > plane - 2 * reach)
        if not len(at) or depth <= 0:
            continue
        angle, out = open_sectors(points, normals, near, at)
        go = (angle > OPEN_ANGLE) & (out @ u > ALONG)
        at, out = at[go], out[go]
        if not len(at):
            continue
        steps = np.arange(1, int(np.ceil(depth / (STEP * spacing * ALONG))) + 1) * STEP * spacing  # (K,)
        x = points[at, None] + steps[None, :, None] * out[:, None]  # (A, K, 3)
        inside = (x @ u) <= plane + depth  # the depth the mirror image shows, within the extent it gives
        inside &= ((x >= lo) & (x <= hi)).all(-1)
        dist = np.asarray(tree.query(x.reshape(-1, 3), distance_upper_bound=reach)[0]).reshape(x.shape[:2])
        met = np.maximum.accumulate(np.isfinite(dist) & (steps[None] > reach), axis=1)  # past its own start
        ok = inside & ~met & (steps[None] > reach)
        xs.append(x[ok])
        ns.append(np.broadcast_to(normals[at, None], x.shape)[ok])
    return np.vstack(xs), np.vstack(ns)
