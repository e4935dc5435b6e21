"""Mirror symmetry of a cloud: the plane whose reflection lands the points back on the cloud.

Most made and living things are mirror symmetric (a chair, an aircraft, an animal), so where a
scan misses one side the reflection of the other shows what is missing. The plane's normal is
tried along the coordinate axes and the points' principal axes; its offset on a grid across the
points' extent along it, then finer about the best, then onto the mean of its matches. A
plane's score is the share of a subsample's
reflections that land within ``MATCH`` point spacings of the cloud: on a partial cloud the share
is that of the surface whose mirror image was seen too, so the bar, ``MIN_SCORE``, is below one.
"""

from __future__ import annotations

import numpy as np

from ..geometry.neighbours import Neighbours

MATCH = 1.0  # point spacings: a reflected point this near the cloud is matched
MIN_SCORE = (
    0.55  # share of the reflections matched from which a plane is a symmetry (a partial cloud: what was seen twice)
)
SUBSAMPLE = 128  # points reflected to score a plane
OFFSETS = 25  # offsets tried across the extent, then as many again about the best
SAME_NORMAL = 0.97  # cosine: a tried normal this near one tried before is the same
REFINE_STEPS = 2  # steps of the offset onto the mean of its matches
TRIVIAL = 0.25  # share of the points within MATCH spacings of the plane above which it is the plane of a sheet


def reflect(points: np.ndarray, normals: np.ndarray, plane: tuple[np.ndarray, float]) -> tuple[np.ndarray, np.ndarray]:
    """Points ``(P, 3)`` and normals ``(P, 3)`` reflected in ``plane`` (unit normal ``(3,)``, offset:
    the plane is ``x . normal = offset``)."""
    d, o = plane
    p = np.asarray(points, np.float64)
    n = np.asarray(normals, np.float64)
    return p - 2 * ((p @ d) - o)[:, None] * d[None], n - 2 * (n @ d)[:, None] * d[None]


def mirror_planes(
    points: np.ndarray, normals: np.ndarray, spacing: float, neighbours: Neighbours | None = None
) -> list[tuple[np.ndarray, float, float]]:
    """The mirror planes of a cloud ``(P, 3)`` whose median spacing is ``spacing``, best first,
    each as (unit normal ``(3,)``, offset, score): of each normal tried (the coordinate axes and the principal axes,
    those within ``SAME_NORMAL`` of one tried before left out), the best offset, refined onto
    the mean of its matches, where it scores ``MIN_SCORE`` or more. ``normals`` ``(P, 3)`` score
    the match too: a reflected point must face as its match does. A plane that holds a large
    share of the points (``TRIVIAL``: a flat part's own plane, which maps it onto itself) is not
    taken. ``neighbours``: the points' search, if made (its tree is used)."""
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

    p = np.asarray(points, np.float64)
    n = np.asarray(normals, np.float64)
    if len(p) < 16 or not spacing > 0:
        return []
    tree = neighbours.tree if neighbours is not None and len(neighbours.points) == len(p) else cKDTree(p)
    pick = np.linspace(0, len(p) - 1, min(SUBSAMPLE, len(p))).astype(np.int64)
    ps, ns = p[pick], n[pick]
    _, axes = np.linalg.eigh(np.cov((p - p.mean(0)).T))
    tried: list[np.ndarray] = []
    for d in np.vstack([np.eye(3), axes.T]):
        if all(abs(float(d @ e)) < SAME_NORMAL for e in tried):
            tried.append(d)
    reach = MATCH * spacing

    def matches(d: np.ndarray, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For planes of normal d at offsets (O,): the reflections (O, S, 3), whether each is
        matched (O, S) and its match's index (O, S)."""
        along = (ps @ d)[None] - offsets[:, None]  # (O, S)
        x = ps[None] - 2 * along[..., None] * d
        m = ns - 2 * (ns @ d)[:, None] * d[None]
        dist, j = tree.query(x.reshape(-1, 3), distance_upper_bound=reach)
        j = np.minimum(np.asarray(j), len(p) - 1).reshape(len(offsets), -1)
        hit = np.isfinite(dist).reshape(len(offsets), -1) & ((m[None] * n[j]).sum(-1) > 0)
        hit &= ((np.abs(along) < reach).mean(1) <= TRIVIAL)[:, None]
        return x, hit, j

    planes = []
    for d in tried:
        along = p @ d
        lo, hi = float(along.min()), float(along.max())
        grid = np.linspace(lo, hi, OFFSETS)
        o = float(grid[int(np.argmax(matches(d, grid)[1].mean(1)))])
        step = (hi - lo) / (OFFSETS - 1)
        fine = np.linspace(o - step, o + step, OFFSETS)
        o = float(fine[int(np.argmax(matches(d, fine)[1].mean(1)))])
        for _ in range(REFINE_STEPS):  # onto the mean of the matches: the reflection of x is q where o moves by
            x, hit, j = matches(d, np.array([o]))  # half their offset along d
            if not hit.any():
                break
            o += float(((p[j[0][hit[0]]] - x[0][hit[0]]) @ d).mean()) / 2
        score = float(matches(d, np.array([o]))[1].mean())
        if score >= MIN_SCORE:
            planes.append((score, d, o))
    return [(d, o, score) for score, d, o in sorted(planes, key=lambda x: -x[0])]
