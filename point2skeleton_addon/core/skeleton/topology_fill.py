"""The holes of a skeletal mesh's sheets filled with triangles (the topology stage's fills).

A hole is filled by the fan from its corner of shortest diagonals or, where that crosses the
mesh, from one of the ``APEXES`` spheres nearest its centroid (a cone's tip behind the hole). A
way is taken only where no new triangle crosses a triangle of the mesh, folds onto one by less
than ``FILL_FOLD`` degrees (a doubled sheet; ``RING_FOLD`` for a ring of triangles' sides inside
the spheres, whose fold the spheres hide) or bulges out of the shape (``FILL_BULGE``).
``fill_rims`` fills the holes along their own rims, where the short loop of a hole's class is the
sheet's outer rim instead.
"""

from __future__ import annotations

import numpy as np

from .cleanup import crossing_pairs, fan, folded_pairs
from .loops import Closing, Loops, unfilled_loops, unique_triangles
from .skeletal_mesh import face_edges
from .topology_discs import PointFunction, ShapeTests, discs

FILL_FOLD = 60.0  # degrees: a fill folded onto a triangle about a shared side by less doubles the sheet
RING_FOLD = 10.0  # degrees: the same for a ring of triangles' sides inside the spheres
FILL_BULGE = 1.25  # a fill's interpolated radius may exceed the inscribed one by this factor
APEXES = 3  # spheres off a loop tried as its fan's apex


def _nearest(dist: np.ndarray, count: int) -> np.ndarray:
    """``(W, min(count, N))``: per row of ``dist`` ``(W, N)``, the columns of its ``count`` least
    values, least first and of equal values the lowest column first (the first columns of a
    stable argsort), from a partition: only the values up to the ``count``-th least are sorted."""
    w, m = dist.shape
    count = min(count, m)
    if not count or not w:
        return np.zeros((w, count), np.int64)
    kth = np.partition(dist, count - 1, axis=1)[:, count - 1 : count]
    rows, cols = np.nonzero(dist <= kth)  # the count least and any equal to the count-th
    order = np.lexsort((cols, dist[rows, cols], rows))
    rows, cols = rows[order], cols[order]
    rank = np.arange(len(rows)) - np.searchsorted(rows, np.arange(w))[rows]
    keep = rank < count
    out = np.zeros((w, count), np.int64)
    out[rows[keep], rank[keep]] = cols[keep]
    return out


def fills(c: np.ndarray, loops: Loops, which: np.ndarray, centroid: np.ndarray) -> list[list[np.ndarray]]:
    """The ways to fill each of loops ``which``, the preferred first: the fan ``(k - 2, 3)`` from
    the loop's corner of shortest diagonals, then the fans ``(k, 3)`` from the ``APEXES`` spheres
    off the loop nearest its ``centroid`` (a hole in a curved sheet, a cone's tip, is filled from
    the sphere behind it rather than across it)."""
    which = np.asarray(which, np.int64).reshape(-1)
    if not len(which):
        return []
    cyc = loops.cycles[which]  # (W, K), padded with -1
    k = (cyc >= 0).sum(1)
    dist = np.linalg.norm(c[None] - centroid[which][:, None], axis=2)  # (W, N)
    row, at = np.nonzero(cyc >= 0)
    dist[row, cyc[row, at]] = np.inf  # a loop's own spheres are no apex
    near = _nearest(dist, APEXES)
    reach = np.minimum(APEXES, len(c) - k)  # the spheres off each loop, at most APEXES
    corner = [np.empty((0, 3), np.int64)] * len(which)
    for size in np.unique(k).tolist():  # a loop over the loops' lengths (a few)
        rows = np.flatnonzero(k == size)
        tri = fan(c, cyc[rows, :size]).reshape(len(rows), -1, 3)
        for j, t in zip(rows.tolist(), tri, strict=True):
            corner[j] = t
    out = []
    for j in range(len(which)):  # a loop over the loops being filled (a few per round)
        ring = np.column_stack([cyc[j, : k[j]], np.roll(cyc[j, : k[j]], -1)])
        apexes = (np.column_stack([np.full(k[j], v), ring]) for v in near[j, : reach[j]].tolist())
        out.append([corner[j], *apexes])
    return out


def clear_fills(
    c: np.ndarray, r: np.ndarray, f: np.ndarray, fills: list[np.ndarray], fold: np.ndarray, radius: PointFunction
) -> np.ndarray:
    """``(H,)`` bool: which of the fills ``(k_h, 3)`` of the faces ``f`` ``(F, 3)`` over spheres
    ``c``, ``r`` cross no face, fold onto none by less than their ``fold`` ``(H,)`` degrees
    (the fills are judged apart, not against each other), repeat no
    sphere in a triangle and stay inside the shape: at each new triangle's centroid the radius
    interpolated from its corners is at most ``FILL_BULGE`` times the inscribed one there
    (``radius``), so its slab does not poke out of the surface. A triangle that is a face
    already is no new one."""
    tri = np.sort(np.concatenate(fills), axis=1)
    which = np.repeat(np.arange(len(fills)), [len(t) for t in fills])
    n = len(c)
    new = ~np.isin(tri @ np.array([n * n, n, 1]), f @ np.array([n * n, n, 1]))  # a face already there is no fold
    tri, which = tri[new], which[new]
    # a fold shares a side: only the faces with a corner on a new triangle can fold onto one
    near = f[np.isin(f, tri).any(1)]
    crossed = crossing_pairs(c, np.concatenate([f, tri]), len(f), across=True).reshape(-1, 2)
    bad = np.zeros(len(fills), dtype=bool)
    bad[which[crossed.max(1) - len(f)]] = True  # against the faces only (not the other fills)
    for degrees in np.unique(fold):
        pair = folded_pairs(c, np.concatenate([near, tri]), float(degrees)).reshape(-1, 2)
        pair = np.sort(pair[pair.max(1, initial=0) >= len(near)], axis=1) - len(near)  # a new one in each
        h = which[pair[pair[:, 0] < 0, 1]]  # onto a face (the ways of one hole overlap each other)
        bad[h[fold[h] == degrees]] = True
    bad[which[(tri[:, 0] == tri[:, 1]) | (tri[:, 1] == tri[:, 2])]] = True
    if len(tri):
        bad[which[r[tri].mean(1) > FILL_BULGE * radius(c[tri].mean(1))]] = True
    return ~bad


def known_clear(tests: ShapeTests, f: np.ndarray, fills: list[np.ndarray], fold: np.ndarray) -> np.ndarray:
    """``clear_fills`` of the fills ``(k_h, 3)`` with their ``fold`` ``(H,)`` against the faces
    ``f`` ``(F, 3)`` over the spheres of ``tests``, each fill judged once per faces (``tests.clear``):
    a fill's judgement depends on the faces and on it alone, and the rounds that leave the faces
    as they were ask again of the same fills."""
    seen = tests.clear.setdefault(f.tobytes(), {})
    keys = [(np.asarray(t, np.int64).tobytes(), float(d)) for t, d in zip(fills, fold.tolist(), strict=True)]
    todo = [i for i, k in enumerate(keys) if k not in seen]  # a loop over the fills (a few dozen)
    if todo:
        ok = clear_fills(tests.c, tests.r, f, [fills[i] for i in todo], fold[todo], tests.radius)
        seen.update(zip([keys[i] for i in todo], ok.tolist(), strict=True))
    return np.array([seen[k] for k in keys], dtype=bool)


def folded_on_earlier(c: np.ndarray, f: np.ndarray, fills: list[np.ndarray], fold: np.ndarray) -> np.ndarray:
    """``(H,)`` bool: which of the fills ``(k_h, 3)``, each clear of the faces ``f`` ``(F, 3)``,
    fold by less than its ``fold`` ``(H,)`` degrees onto a new triangle of an earlier fill (two
    holes that share a side, filled across each other)."""
    tri = np.sort(np.concatenate(fills), axis=1)
    which = np.repeat(np.arange(len(fills)), [len(t) for t in fills])
    n = len(c)
    new = ~np.isin(tri @ np.array([n * n, n, 1]), f @ np.array([n * n, n, 1]))
    tri, which = tri[new], which[new]
    out = np.zeros(len(fills), dtype=bool)
    for degrees in np.unique(fold):
        pair = folded_pairs(c, tri, float(degrees)).reshape(-1, 2)
        a, b = which[pair[:, 0]], which[pair[:, 1]]
        later = np.maximum(a, b)[a != b]
        out[later[fold[later] == degrees]] = True
    return out


def fill_rims(tests: ShapeTests, e: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, bool]:
    """The holes of the sheets filled along their own rims: the faces ``(F', 3)`` and whether any
    was filled.

    The short loop that ``unfilled_loops`` gives for a hole is any loop of its class, often the
    sheet's outer rim rather than the hole's (a cone's base circle for a hole at its tip), and a
    fan across the outer rim doubles the sheet. Here the loops of the sheets' free sides (sides of
    one face: the rims, a hole's included) are the candidates, shortest first: each whose disc
    stays inside the shape (no tunnel) is filled by its first way (``fills``) that crosses no
    face, folds onto none by less than ``FILL_FOLD`` degrees and does not bulge out, where the
    fill closes an unfilled loop (``b1`` falls: an outer rim's fill would close a pocket
    instead). The candidates' fills are judged against the faces at once, again after each fill
    taken, and each ``b1`` read off one elimination (``Closing``). ``e`` ``(E, 2)``: the curve
    links, ``f`` ``(F, 3)``: the faces over the spheres of ``tests``."""
    c = tests.c
    if not len(f):
        return f, False
    n = len(c)
    known = tests.rims.get(f.tobytes())  # the faces' rims and candidates, where judged before
    if known is None:
        sides, count = np.unique(face_edges(f) @ np.array([n, 1]), return_counts=True)  # in the pairs' order
        free = np.column_stack([sides // n, sides % n])[count == 1]
        rims = unfilled_loops(c, free, np.empty((0, 3), np.int64)) if len(free) >= 3 else None
        order = np.zeros(0, np.int64)
        if rims is not None and rims.b1:
            tunnel, _ = tests.tunnels(rims)
            order = np.argsort((rims.cycles >= 0).sum(1), kind="stable")
            order = order[~tunnel[order]]
        known = tests.rims[f.tobytes()] = (rims, order, None)
    rims, order, ways = known
    if rims is None or not len(order):
        return f, False
    state = Closing(len(c), e, f)
    if state.b1 == 0:  # no unfilled loop for a rim's fill to close
        return f, False
    if ways is None:
        ways = fills(c, rims, order, discs(c, rims)[2])
        tests.rims[f.tobytes()] = (rims, order, ways)
    changed = False
    ok: list[np.ndarray] = []
    for at in range(len(order)):  # a loop over the candidate rims (a few)
        if state.b1 == 0:
            break
        if not ok:  # the rims left judged at once against the faces, again after each fill
            flat = [w for rim in ways[at:] for w in rim]
            clear = known_clear(tests, f, flat, np.full(len(flat), FILL_FOLD))
            ok = np.split(clear, np.cumsum([len(rim) for rim in ways[at:]])[:-1])[::-1]
        clear = ok.pop()
        for w in np.flatnonzero(clear):  # the first clear way that closes a loop
            if state.b1_with(ways[at][w]) < state.b1:
                tried = unique_triangles(np.concatenate([f, np.sort(ways[at][w], axis=1)]), n)
                f, state, changed, ok = tried, Closing(len(c), e, tried), True, []
                break
    return f, changed
