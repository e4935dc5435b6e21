"""Completing a partial cloud before the medial refinement: surface samples where the input has none.

A scan misses what its sensor did not see (a side, an occluded patch, a dark region). The medial
refinement reads only the observed points, so its spheres stay under them and the envelope wraps
the hole as an open bowl. Most made and living things are mirror symmetric, so where one side
was missed its mirror image was often seen: ``complete`` reflects the observed points in their
best mirror plane (``symmetry.mirror_plane``) and keeps the reflections that land in a gap, and
the refinement then reads a closed surface.

- **Open or closed**: probes ``OPEN_DEPTH`` spacings under the points are seen from outside past
  the points (``occlusion.Occlusion``) where the surface has holes; a full cloud hides them
  (under ``OPEN_SHARE`` of them seen), and is left as it is.
- **In a gap**: a reflected point farther than ``GAP`` point spacings from every observed point,
  within that of their bounding box, and seen past the points along ``SEEN_FILL`` ray directions
  or more (a reflection inside the shape is hidden from every view).
- The reflections kept are thinned to about the observed density (``THIN``); the cloud is
  *partial* when they make more than ``PARTIAL_SHARE`` of its points. The completed cloud holds
  the observed points followed by them, with their reflected normals.

The network's own spheres, sampled the same way, were tried as a second source and made the
completion worse on the ShapeNet holes (docs/quality.md, "Partial scans"): their radii, read from
the observed points, stop at the hole's far wall.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..geometry.measure import unitize
from ..geometry.neighbours import Neighbours
from ..surface.cloud import OrientedCloud
from ..surface.occlusion import Occlusion
from .symmetry import mirror_plane, reflect

OPEN_DEPTH = 1.0  # point spacings: how deep under the points the openness probes lie
OPEN_PROBES = 400  # about this many points probed
OPEN_SHARE = 0.15  # share of the probes seen from outside from which a cloud may be open (full clouds: median 0.09)
GAP = 1.0  # point spacings: a candidate farther than this from every observed point is in a gap
SEEN_FILL = 1  # of the occlusion's ray directions, at least this many must leave a candidate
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


def _in_gaps(cloud: OrientedCloud, x: np.ndarray, n: np.ndarray, occlusion: Occlusion) -> tuple[np.ndarray, np.ndarray]:
    """The candidates ``(C, 3)`` (normals ``(C, 3)``) in the cloud's gaps: farther than ``GAP``
    spacings from every observed point, within that of its bounding box, and seen past its points
    along ``SEEN_FILL`` ray directions or more (``occlusion``: the cloud's, or made for it)."""
    reach = GAP * cloud.spacing
    lo, hi = cloud.points.min(0) - reach, cloud.points.max(0) + reach
    far = ((x >= lo) & (x <= hi)).all(1)
    far[far] = cloud.distance(x[far]) > reach
    x, n = x[far], n[far]
    if not len(x):
        return x, n
    seen = occlusion.seen(x) >= SEEN_FILL
    return x[seen], n[seen]


def complete(cloud: OrientedCloud) -> Completion | None:
    """The cloud completed where its surface is missing, or None when nothing is (a full cloud).

    ``cloud``: the observed points, oriented. Warns ``PartialInputWarning`` when it completes,
    saying how much and from what.
    """
    p = cloud.points[cloud.known]
    if len(p) < 16:
        return None
    occlusion = cloud.occlusion or Occlusion.of(cloud.points, cloud.spacing)
    probe = p - OPEN_DEPTH * cloud.spacing * cloud.normals[cloud.known]
    if (occlusion.seen(probe[:: max(1, len(p) // OPEN_PROBES)]) > 0).mean() < OPEN_SHARE:
        return None  # closed: the inside just under the points is hidden from every view
    plane = mirror_plane(p, cloud.normals[cloud.known], cloud.spacing, cloud.neighbours)
    if plane is None:
        return None
    sx, sn = _in_gaps(cloud, *reflect(p, cloud.normals[cloud.known], plane), occlusion)
    keep = thin(sx, THIN * cloud.spacing)
    if len(keep) < PARTIAL_SHARE * len(p):
        return None
    sx, sn = sx[keep], unitize(sn[keep])
    points = np.vstack([cloud.points, sx])
    normals = np.vstack([cloud.normals, sn])
    done = OrientedCloud.from_arrays(
        points, normals, Neighbours.of(points), estimated=cloud.occlusion is not None, noise=cloud.noise
    )
    share = len(sx) / len(p)
    warnings.warn(
        f"the input is open or partial: about {share:.0%} more surface was missing than was given (holes or an "
        "unseen side); the skeleton's volume was completed across the gaps from the shape's mirror image",
        PartialInputWarning,
        stacklevel=3,
    )
    return Completion(done, sx, plane, share)
