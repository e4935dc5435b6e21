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
from ..surface.occlusion import image_axes

MATCH = 1.0  # point spacings: a reflected point this near the cloud is matched
MIN_SCORE = (
    0.55  # share of the reflections matched from which a plane is a symmetry (a partial cloud: what was seen twice)
)
SUBSAMPLE = 128  # points reflected to score a plane
OFFSETS = 25  # offsets tried across the extent, then as many again about the best
SAME_NORMAL = 0.97  # cosine: a tried normal this near one tried before is the same
REFINE_STEPS = 2  # steps of the offset onto the mean of its matches
TRIVIAL = 0.13  # share of the points within MATCH spacings of the plane, facing across it, above which it is the
# plane of a sheet (ShapeNet validation: a wing's plane 0.17, the mirror planes of the partial clouds at most 0.10)
ACROSS = 0.7  # cosine: a point facing along the plane's normal within this faces across it (a sheet in the plane)
SELF = 0.5  # of MATCH: a point this near the plane, facing along it, lands within MATCH of itself: its match is no
# evidence of a symmetry (ShapeNet validation: a rifle's barrel's axial plane 0.63 -> 0.58, its true mirror plane 0.61)


def reflect(points: np.ndarray, normals: np.ndarray, plane: tuple[np.ndarray, float]) -> tuple[np.ndarray, np.ndarray]:
    """Points ``(P, 3)`` and normals ``(P, 3)`` reflected in ``plane`` (unit normal ``(3,)``, offset:
    the plane is ``x . normal = offset``)."""
    d, o = plane
    p = np.asarray(points, np.float64)
    n = np.asarray(normals, np.float64)
    return p - 2 * ((p @ d) - o)[:, None] * d[None], n - 2 * (n @ d)[:, None] * d[None]


def _pairs(p: np.ndarray, ps: np.ndarray, normals: np.ndarray, reach: float) -> tuple[np.ndarray, ...]:
    """For each tried normal ``d`` of ``normals`` ``(D, 3)``, the pairs of a subsample point of
    ``ps`` ``(S, 3)`` and a point of ``p`` ``(P, 3)`` within ``reach`` of the line through it along
    ``d``: the reflection of ``s`` in a plane of normal ``d`` moves along that line as the offset
    does, so its match at any offset is one of them. Found for all the normals at once on a
    grid of cells ``reach`` wide in each plane's coordinates. Returns the pairs' normal, subsample
    point and point indices ``(C,)`` and their squared distance across ``d`` ``(C,)``."""
    t1, t2 = image_axes(normals)
    planes = len(normals)
    ux, uy = (p @ t1.T).T.ravel(), (p @ t2.T).T.ravel()  # (D * P,): each plane's coordinates, plane by plane
    sx, sy = (ps @ t1.T).T.ravel(), (ps @ t2.T).T.ravel()  # (D * S,)
    plane_p, plane_s = np.repeat(np.arange(planes), len(p)), np.repeat(np.arange(planes), len(ps))
    lx, ly = ux.reshape(planes, -1).min(1), uy.reshape(planes, -1).min(1)
    cx = np.floor((ux - lx[plane_p]) / reach).astype(np.int64) + 1  # one empty cell's margin on each side
    cy = np.floor((uy - ly[plane_p]) / reach).astype(np.int64) + 1
    side = int(max(cx.max(), cy.max())) + 2
    key = (plane_p * side + cx) * side + cy  # (D * P,)
    order = np.argsort(key, kind="stable")
    key = key[order]
    ax = np.clip(np.floor((sx - lx[plane_s]) / reach).astype(np.int64) + 1, 0, side - 1)
    ay = np.clip(np.floor((sy - ly[plane_s]) / reach).astype(np.int64) + 1, 0, side - 1)
    step = np.array([-1, 0, 1])
    around = ((plane_s * side + ax)[:, None, None] + step[:, None]) * side + (ay[:, None, None] + step[None, :])
    around = around.ravel()  # (D * S * 9,): the 3 x 3 cells about each subsample point
    first = np.searchsorted(key, around, "left")
    many = np.searchsorted(key, around, "right") - first
    query = np.repeat(np.arange(len(many)) // 9, many)  # (pairs,) into the (D * S) subsample points
    slot = order[np.repeat(first - np.cumsum(many) + many, many) + np.arange(len(query))]  # into the (D * P) points
    across = (ux[slot] - sx[query]) ** 2 + (uy[slot] - sy[query]) ** 2
    near = across < reach**2
    query, slot = query[near], slot[near]
    return query // len(ps), query % len(ps), slot % len(p), across[near]


def _scores(
    pairs: tuple[np.ndarray, ...], middle: np.ndarray, facing: np.ndarray, offsets: np.ndarray, size: int, reach: float
) -> np.ndarray:
    """``(D, O)``: for each tried normal, the number of the ``size`` subsample points whose
    reflection at each of its ``offsets`` ``(D, O)`` (evenly spaced, increasing) has its nearest
    point within ``reach`` facing as it does. ``pairs`` (``_pairs``), with the offset
    ``middle`` ``(C,)`` at which each pair's two points are level and whether they face alike,
    ``facing`` ``(C,)``; a pair is read only at the offsets that bring the two within ``reach``."""
    planes, count = offsets.shape
    half = reach / 2  # the reflection moves twice as fast as the offset
    d = pairs[0]
    first = offsets[:, 0]
    live = np.flatnonzero((middle > first[d] - half) & (middle < offsets[:, -1][d] + half))  # in the range
    d, s, middle, across, alike = d[live], pairs[1][live], middle[live], pairs[3][live], facing[live]
    step = offsets[:, 1] - first if count > 1 else np.ones(planes)
    flat = step <= 0  # a normal along which the shape has no extent: its offsets are one, all in reach
    step = np.where(flat, 1.0, step)
    start, step, flat = first[d], step[d], flat[d]
    lo = np.clip(np.ceil((middle - half - start) / step), 0, count).astype(np.int64)
    hi = np.clip(np.floor((middle + half - start) / step), -1, count - 1).astype(np.int64)
    lo[flat], hi[flat] = 0, count - 1
    many = np.maximum(hi - lo + 1, 0)
    if len(many) and many.max() <= 1:  # offsets farther apart than reach: one offset a pair at most
        pair, k = np.flatnonzero(many), lo[many > 0]
    else:
        pair = np.repeat(np.arange(len(many)), many)
        k = lo[pair] + np.arange(len(pair)) - np.repeat(np.cumsum(many) - many, many)
    d = d[pair]
    dist = across[pair] + 4 * (middle[pair] - offsets[d, k]) ** 2  # squared
    cell = (d * size + s[pair]) * count + k
    alike = alike[pair]
    seen, other = np.full(planes * size * count, np.inf), np.full(planes * size * count, np.inf)
    np.minimum.at(seen, cell[alike], dist[alike])
    np.minimum.at(other, cell[~alike], dist[~alike])
    return ((seen < reach**2) & (seen <= other)).reshape(planes, size, count).sum(1)


def mirror_planes(
    points: np.ndarray,
    normals: np.ndarray,
    spacing: float,
    neighbours: Neighbours | None = None,
    min_score: float = MIN_SCORE,
) -> list[tuple[np.ndarray, float, float]]:
    """The mirror planes of a cloud ``(P, 3)`` whose median spacing is ``spacing``, best first,
    each as (unit normal ``(3,)``, offset, score): of each normal tried (the coordinate axes and the principal axes,
    those within ``SAME_NORMAL`` of one tried before left out), the best offset, refined onto
    the mean of its matches, where it scores ``min_score`` (``MIN_SCORE``) or more. ``normals`` ``(P, 3)`` score
    the match too: a reflected point must face as its match does. A plane that holds a large
    share of the points facing across it (``TRIVIAL``, ``ACROSS``: a flat part's own plane, which
    maps it onto itself) is not taken; a part straddling the plane (a fuselage) faces along it,
    and its points within ``SELF`` matches of the plane, which land on themselves, are not scored.
    ``neighbours``: the points' search, if made (its tree is used)."""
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
    normals = np.array(tried)  # (D, 3)
    reach = MATCH * spacing
    size, rows = len(ps), np.arange(len(normals))
    along_s = ps @ normals.T  # (S, D)
    cos_s, cos_p = ns @ normals.T, n @ normals.T  # (S, D), (P, D): the normals against each plane's
    mirrored = ns[None] - 2 * cos_s.T[..., None] * normals[:, None]  # (D, S, 3)

    # the points facing across each normal, by their offset along it, in one sorted array (each normal's apart)
    along = p @ normals.T  # (P, D)
    shift = float(np.ptp(along)) + 4 * reach + 1
    row, at = np.nonzero((np.abs(cos_p) > ACROSS).T)  # (A,): each facing point's normal and point
    flat = np.sort(along[at, row] + row * shift)

    def trivial(offsets: np.ndarray) -> np.ndarray:
        """(D, O): the planes holding more than TRIVIAL of the points within reach, facing across
        them (a sheet in the plane; a part that straddles it, a fuselage, faces along it)."""
        base = offsets + rows[:, None] * shift
        count = np.searchsorted(flat, base + reach, "left") - np.searchsorted(flat, base - reach, "right")
        return count > TRIVIAL * len(p)

    def best(offsets: np.ndarray) -> np.ndarray:
        """(D,): each normal's offset of the most matches among offsets (D, O), the first if tied."""
        hits = np.where(trivial(offsets), 0, _scores(pairs, middle, facing, offsets, size, reach))
        return offsets[rows, np.argmax(hits, 1)]

    def matches(offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For each normal's plane at offsets (D,): the reflections (D, S, 3), whether each is
        matched (D, S) and its match's index (D, S): one search for all the planes."""
        along = along_s.T - offsets[:, None]  # (D, S)
        x = ps[None] - 2 * along[..., None] * normals[:, None]
        dist, j = tree.query(x.reshape(-1, 3), distance_upper_bound=reach)
        j = np.minimum(np.asarray(j), len(p) - 1).reshape(len(normals), -1)
        hit = np.isfinite(dist).reshape(len(normals), -1) & ((mirrored * n[j]).sum(-1) > 0)
        hit &= ~trivial(offsets[:, None])
        return x, hit, j

    pairs = _pairs(p, ps, normals, reach)
    middle = (along_s[pairs[1], pairs[0]] + along[pairs[2], pairs[0]]) / 2  # the offset that levels the pair
    # a reflected normal against its match's: ns . n - 2 (ns . d)(n . d)
    facing = (ns @ n.T)[pairs[1], pairs[2]] > 2 * cos_s[pairs[1], pairs[0]] * cos_p[pairs[2], pairs[0]]
    lo, hi = along.min(0), along.max(0)
    o = best(np.linspace(lo, hi, OFFSETS, axis=1))
    step = (hi - lo) / (OFFSETS - 1)
    o = best(np.linspace(o - step, o + step, OFFSETS, axis=1))
    for _ in range(REFINE_STEPS):  # onto the mean of the matches: the reflection of x is q where o moves by
        x, hit, j = matches(o)  # half their offset along d (a plane without a match stays)
        move = (((p[j] - x) * normals[:, None]).sum(-1) * hit).sum(1) / np.maximum(hit.sum(1), 1)
        o = o + np.where(hit.any(1), move / 2, 0.0)
    # a point that straddles the plane, facing along it, lands on itself: the score reads the others
    # (a long part's axial plane, a rifle's barrel cut lengthwise, maps the part onto itself, not the shape)
    own = (np.abs(along_s.T - o[:, None]) < SELF * reach) & (np.abs(cos_s).T <= ACROSS)  # (D, S)
    score = (matches(o)[1] & ~own).sum(1) / np.maximum((~own).sum(1), 1)
    planes = [(float(score[i]), normals[i], float(o[i])) for i in range(len(normals)) if score[i] >= min_score]
    return [(d, o, score) for score, d, o in sorted(planes, key=lambda x: -x[0])]
