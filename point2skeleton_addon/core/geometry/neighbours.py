"""One nearest-neighbour search per call, shared by the stages that need a cloud's neighbours.

The engine's K = 2000 prepared points are searched once (scipy's ``cKDTree``) and the result is
passed down: the parts of the input (``surface.samples.sample_graph``), the points' areas for the
winding number (``geometry.point_areas``) and the power diagram's sample graph all read it,
instead of each building its own ``(K, K)`` distance matrix.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue] (scipy loads it lazily)

NEIGHBOURS = 16  # each point and its 15 nearest: what orient and the opposite-wall search read (sample_graph and
# point_areas read the first 9)
SPACING_RANK = 8  # a point's spacing is the distance to its 8th nearest (orient, denoise, the strays of prepare)


@dataclass(frozen=True)
class Neighbours:
    """The ``k`` nearest points of each point of a cloud ``(P, 3)`` float64, the point itself
    included (column 0 unless duplicated): indices ``index`` ``(P, k)`` int64 and distances
    ``distance`` ``(P, k)`` float64, nearest first; ``tree`` searches the cloud. ``memo``: what
    the stages derive from the search alone, found once (``surface.samples.distance_parts``)."""

    points: np.ndarray
    index: np.ndarray
    distance: np.ndarray
    tree: cKDTree
    memo: dict = field(default_factory=dict, compare=False, repr=False)

    @classmethod
    def of(cls, points: np.ndarray, k: int = NEIGHBOURS) -> Neighbours:
        """Search ``points`` ``(P, 3)`` for each point's ``min(k, P)`` nearest."""
        # scipy loads on the first search, not with the input checks (surface.prepare imports geometry)
        from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

        p = np.ascontiguousarray(points, np.float64).reshape(-1, 3)
        tree = cKDTree(p)
        k = min(k, len(p))
        distance, index = tree.query(p, k=k)
        return cls(p, np.asarray(index, np.int64).reshape(len(p), k), np.asarray(distance).reshape(len(p), k), tree)

    def first(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Indices and distances ``(P, k')`` of each point's ``k' = min(k, P)`` nearest
        (itself included), searching the same tree again if more were asked for than were found."""
        if k > self.index.shape[1] and self.index.shape[1] < len(self.points):
            k = min(k, len(self.points))
            distance, index = self.tree.query(self.points, k=k)
            return np.asarray(index, np.int64).reshape(-1, k), np.asarray(distance).reshape(-1, k)
        return self.index[:, :k], self.distance[:, :k]
