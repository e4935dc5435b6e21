"""Mirror symmetry of a cloud: the plane whose reflection lands the points back on the cloud.

Most made and living things are mirror symmetric (a chair, an aircraft, an animal), so where a
scan misses one side the reflection of the other shows what is missing. The plane's normal is
tried along the coordinate axes and the points' principal axes; its offset on a grid across the
points' extent along it, then finer about the best. A plane's score is the share of a subsample's
reflections that land within ``MATCH`` point spacings of the cloud: on a partial cloud the share
is that of the surface whose mirror image was seen too, so the bar, ``MIN_SCORE``, is below one.
"""

from __future__ import annotations

import numpy as np

from ..geometry.neighbours import Neighbours

MATCH = 1.5  # point spacings: a reflected point this near the cloud is matched
MIN_SCORE = 0.6  # share of the reflections matched from which a plane is a symmetry
SUBSAMPLE = 160  # points reflected to score a plane
OFFSETS = 13  # offsets tried across the extent, then as many again about the best
TRIVIAL = 0.25  # share of the points within MATCH spacings of the plane above which it is the plane of a sheet


def reflect(points: np.ndarray, normals: np.ndarray, plane: tuple[np.ndarray, float]) -> tuple[np.ndarray, np.ndarray]:
    """Points ``(P, 3)`` and normals ``(P, 3)`` reflected in ``plane`` (unit normal ``(3,)``, offset:
    the plane is ``x . normal = offset``)."""
    d, o = plane
    p = np.asarray(points, np.float64)
    n = np.asarray(normals, np.float64)
    return p - 2 * ((p @ d) - o)[:, None] * d[None], n - 2 * (n @ d)[:, None] * d[None]


def mirror_plane(
    points: np.ndarray, normals: np.ndarray, spacing: float, neighbours: Neighbours | None = None
) -> tuple[np.ndarray, float] | None:
    """The best mirror plane of a cloud ``(P, 3)`` (``normals`` ``(P, 3)`` score the match too: a
    reflected point must face as its match does) whose median spacing is ``spacing``, as (unit
    normal ``(3,)``, offset), or None where no plane scores ``MIN_SCORE``. A plane that holds a
    large share of the points (``TRIVIAL``: a flat part's own plane, which maps it onto itself) is
    not taken. ``neighbours``: the points' search, if made (its tree is used)."""
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

    p = np.asarray(points, np.float64)
    n = np.asarray(normals, np.float64)
    if len(p) < 16 or not spacing > 0:
        return None
    tree = neighbours.tree if neighbours is not None and len(neighbours.points) == len(p) else cKDTree(p)
    pick = np.linspace(0, len(p) - 1, min(SUBSAMPLE, len(p))).astype(np.int64)
    ps, ns = p[pick], n[pick]
    _, axes = np.linalg.eigh(np.cov((p - p.mean(0)).T))
    normals_tried = np.vstack([np.eye(3), axes.T])
    reach = MATCH * spacing

    def scores(d: np.ndarray, offsets: np.ndarray) -> np.ndarray:  # (O,) for planes of normal d at offsets (O,)
        along = (ps @ d)[None] - offsets[:, None]  # (O, S)
        x = (ps[None] - 2 * along[..., None] * d).reshape(-1, 3)
        m = ns - 2 * (ns @ d)[:, None] * d[None]
        dist, j = tree.query(x, distance_upper_bound=reach)
        hit = np.isfinite(dist)
        hit[hit] &= (np.tile(m, (len(offsets), 1))[hit] * n[np.asarray(j)[hit]]).sum(1) > 0
        share = hit.reshape(len(offsets), -1).mean(1)
        return np.where((np.abs(along) < reach).mean(1) > TRIVIAL, 0.0, share)

    best, best_plane = 0.0, None
    for d in normals_tried:
        along = p @ d
        lo, hi = float(along.min()), float(along.max())
        grid = np.linspace(lo, hi, OFFSETS)
        o = float(grid[int(np.argmax(scores(d, grid)))])
        step = (hi - lo) / (OFFSETS - 1)
        fine = np.linspace(o - step, o + step, OFFSETS)
        values = scores(d, fine)
        k = int(np.argmax(values))
        if values[k] > best:
            best, best_plane = float(values[k]), (d, float(fine[k]))
    return best_plane if best >= MIN_SCORE else None
