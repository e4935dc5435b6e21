"""The open boundary of a cloud: the points at the rim of a hole or of a cut.

Inside a sampled surface a point's nearest neighbours, seen in its tangent plane, surround it;
at the rim of a hole they all lie on one side. A point is on the boundary where the widest angle
between the directions to its ``NEIGHBOURS`` nearest, projected into its tangent plane, exceeds
``OPEN_ANGLE``. The edge of a part about a spacing thin (a wing, a table top sampled on both
sides) reads so too: the boundary is evidence that a gap reaches a point, not proof of one
(``complete`` asks for it where a mirror image lands in a gap).
"""

from __future__ import annotations

import numpy as np

from ..geometry.neighbours import Neighbours
from ..surface.occlusion import image_axes

NEIGHBOURS = 16  # nearest points (the point itself left out) whose directions are read
OPEN_ANGLE = 0.6 * np.pi  # radians: a wider empty sector around a point makes it a boundary point


def open_sectors(
    points: np.ndarray, normals: np.ndarray, neighbours: Neighbours | None = None, at: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The widest empty sector about each point of ``points`` ``(P, 3)`` (unit ``normals``
    ``(P, 3)``) among its ``NEIGHBOURS`` nearest, projected into its tangent plane: its angle
    ``(A,)`` in radians and the unit direction ``(A, 3)`` of its middle, in the tangent plane (the
    way out of the surface at a boundary point), for the point indices ``at`` ``(A,)`` (all the
    points without it; only the points asked about are searched). ``neighbours``: the points'
    search, if made (its tree is used)."""
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

    p = np.asarray(points, np.float64).reshape(-1, 3)
    n = np.asarray(normals, np.float64).reshape(-1, 3)
    at = np.arange(len(p)) if at is None else np.asarray(at, np.int64).reshape(-1)
    k = min(NEIGHBOURS + 1, len(p))
    if k < 3 or not len(at):
        return np.zeros(len(at)), np.zeros((len(at), 3))
    tree = neighbours.tree if neighbours is not None and len(neighbours.points) == len(p) else cKDTree(p)
    _, j = tree.query(p[at], k=k)
    u = p[np.asarray(j).reshape(len(at), k)[:, 1:]] - p[at, None]  # (A, k - 1, 3)
    t1, t2 = image_axes(n[at])  # two axes of each tangent plane
    angle = np.sort(np.arctan2((u * t2[:, None]).sum(-1), (u * t1[:, None]).sum(-1)), axis=1)
    ends = np.concatenate([angle, angle[:, :1] + 2 * np.pi], axis=1)
    sectors = np.diff(ends, axis=1)
    widest = sectors.argmax(1)
    rows = np.arange(len(at))
    middle = ends[rows, widest] + sectors[rows, widest] / 2
    return sectors[rows, widest], np.cos(middle)[:, None] * t1 + np.sin(middle)[:, None] * t2


def boundary_points(
    points: np.ndarray, normals: np.ndarray, neighbours: Neighbours | None = None, at: np.ndarray | None = None
) -> np.ndarray:
    """``(P,)`` bool: the points ``(P, 3)`` (unit ``normals`` ``(P, 3)``) whose neighbours, projected
    into their tangent plane, leave an empty sector wider than ``OPEN_ANGLE`` (``open_sectors``);
    with ``at`` (indices ``(A,)``), ``(A,)`` bool for those points alone (a point's answer is the
    same either way). ``neighbours``: the points' search, if made (its tree is used)."""
    return open_sectors(points, normals, neighbours, at)[0] > OPEN_ANGLE
