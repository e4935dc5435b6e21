"""Completing a partial cloud before the medial refinement: surface samples where the input has none.

A scan misses what its sensor did not see (a side, an occluded patch, a dark region). The medial
refinement reads only the observed points, so its spheres stay under them and the envelope wraps
the hole as an open bowl. Most made and living things are mirror symmetric, so where one side
was missed its mirror image was often seen: ``complete`` reflects the observed points in their
best mirror plane (``symmetry.mirror_planes``) and keeps the reflections that land in a gap; the
refinement then reads a closed surface.

- **The plane**: the best of ``mirror_planes`` (scoring at least its ``MIN_SCORE``). A true
  symmetry of a full cloud reflects its points onto its points, leaving nothing in a gap; the
  other planes that score well on a full cloud (a chair's front and back) are the ones that fill
  it wrongly, so they are not used, which also leaves out a shape of several symmetries (an
  ellipsoid) whose best plane the holes do not break.
- **In a gap**: a reflected point farther than ``GAP`` point spacings (and ``GAP_DIAG`` of the
  diagonal) from every observed point,
  within that of their bounding box, and seen past the points along ``SEEN_FILL`` ray directions
  or more (``occlusion``: a reflection inside the shape is hidden from every view). A plane whose
  gap reflections are seen along more than ``SEEN_MEDIAN`` of the rays (their median) puts them
  in free space beside the shape (an asymmetric part), not on a missing patch, which the shape
  itself hides from its inner side; it is not used.
- The reflections kept are thinned to about the observed density (``THIN``); the cloud is
  *partial* when they make more than ``PARTIAL_SHARE`` of its points. The completed cloud holds
  the observed points followed by them; a bare cloud's normals are estimated again on it
  (``orient``), since an open bowl's inner side was seen, and voted outwards, through its gap.

The network's own spheres, sampled on their union, were tried as a second source and brought
spurious samples on full clouds: their radii, read from the observed points, stop at the far
wall, and where they poke out of a thin part they are in sight.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..geometry.measure import unitize
from ..geometry.neighbours import Neighbours
from ..surface.cloud import OrientedCloud
from ..surface.occlusion import Occlusion
from ..surface.orient import orient_normals
from .symmetry import mirror_planes, reflect

GAP = 1.0  # point spacings: a candidate farther than this from every observed point is in a gap
GAP_DIAG = 0.02  # and farther than this share of the diagonal (a dense surface's spacing is finer than any hole)
SEEN_FILL = 1  # of the occlusion's ray directions, at least this many must leave a candidate
SEEN_MEDIAN = 0.6  # share of the ray directions: a plane whose gap reflections are seen along more (the median)
# puts them in free space beside the shape, not on a missing patch (hidden from the shape's inside; holes: 0.34-0.53)
THIN = 0.6  # point spacings: the candidates are thinned to one per cell of this side (about the observed density)
PARTIAL_SHARE = 0.02  # candidates kept, as a share of the observed points, from which a cloud is partial


class PartialInputWarning(UserWarning):
    """The input was open or partial: the skeleton's volume was completed where the surface is missing."""


@dataclass(frozen=True)
class Completion:
    """A partial cloud completed: ``cloud`` is the observed points followed by the ``added``
    samples ``(A, 3)`` with their outward normals; ``plane``: the mirror plane they came from
    (unit normal ``(3,)``, offset); ``share``: the added samples over the observed points."""

    cloud: OrientedCloud
    added: np.ndarray
    plane: tuple[np.ndarray, float]
    share: float


def thin(points: np.ndarray, cell: float) -> np.ndarray:
    """Indices ``(T,)`` of one point ``(P, 3)`` per cubic cell of side ``cell`` (the first of each),
    in their order."""
    if not len(points):
        return np.empty(0, np.int64)
    key = np.floor(points / cell).astype(np.int64)
    _, first = np.unique(key, axis=0, return_index=True)
    return np.sort(first)


def _in_gaps(
    cloud: OrientedCloud, x: np.ndarray, n: np.ndarray, occlusion: Occlusion
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The candidates ``(C, 3)`` (normals ``(C, 3)``) in the cloud's gaps, and along how many ray
    directions each is seen ``(C,)``: farther than ``GAP`` spacings (and ``GAP_DIAG`` diagonals)
    from every observed point,
    within that of its bounding box, and seen past its points along ``SEEN_FILL`` ray directions
    or more (``occlusion``: the cloud's, or made for it)."""
    reach = max(GAP * cloud.spacing, GAP_DIAG * cloud.diag)
    lo, hi = cloud.points.min(0) - reach, cloud.points.max(0) + reach
    far = ((x >= lo) & (x <= hi)).all(1)
    far[far] = cloud.distance(x[far]) > reach
    x, n = x[far], n[far]
    seen = occlusion.seen(x) if len(x) else np.zeros(0, np.int64)
    ok = seen >= SEEN_FILL
    return x[ok], n[ok], seen[ok]


def complete(cloud: OrientedCloud) -> Completion | None:
    """The cloud completed where its surface is missing, or None when nothing is (a full cloud).

    ``cloud``: the observed points, oriented. Warns ``PartialInputWarning`` when it completes,
    saying how much and from what.
    """
    p = cloud.points[cloud.known]
    if len(p) < 16:
        return None
    planes = mirror_planes(p, cloud.normals[cloud.known], cloud.spacing, cloud.neighbours)
    if not planes:
        return None
    plane = planes[0][:2]  # the best: a full cloud's true symmetry reflects its points onto its points
    occlusion = cloud.occlusion or Occlusion.of(cloud.points, cloud.spacing)
    sx, sn, seen = _in_gaps(cloud, *reflect(p, cloud.normals[cloud.known], plane), occlusion)
    if not len(seen) or np.median(seen) > SEEN_MEDIAN * 2 * len(occlusion.views):
        return None
    keep = thin(sx, THIN * cloud.spacing)
    if len(keep) < PARTIAL_SHARE * len(p):
        return None
    sx, sn = sx[keep], unitize(sn[keep])
    points = np.vstack([cloud.points, sx])
    normals = np.vstack([cloud.normals, sn])
    near = Neighbours.of(points)
    estimated = cloud.occlusion is not None
    if estimated:  # signed again on the closed surface: an open bowl's inside faces were seen through the gap
        normals = orient_normals(points, near).normals
    done = OrientedCloud.from_arrays(points, normals, near, estimated=estimated, noise=cloud.noise)
    share = len(sx) / len(p)
    warnings.warn(
        f"the input is open or partial: about {share:.0%} more surface was missing than was given (holes or an "
        "unseen side); the skeleton's volume was completed across the gaps from the shape's mirror image",
        PartialInputWarning,
        stacklevel=3,
    )
    return Completion(done, sx, plane, share)
