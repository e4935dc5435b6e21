"""The unfilled loops that no fill closes and no curve link breaks, cut at one of their sides
(the topology stage's cuts): a crumpled sheet inside a thick part, where every fan folds onto
the sheet, is broken the way a ring of curves is."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from .loops import Loops, all_links, count_pieces, kernel_of, rank_without, side_rows, unfilled_loops
from .skeletal_mesh import face_edges
from .topology_discs import ShapeTests, loop_links
from .topology_reach import Reach, face_keys

CUT_TRIES = 64  # sides of a loop tried as its cut (``cut_sides``), the least area first
STRIP_TRIES = 16  # strips across a hole's band tried, the cheapest first
STRIP_LOOPS = 4  # bands are cut where at most this many loops are left (the skeleton nearly readable)
STRIP_GAP = 0.5  # a strip is taken where the skeleton left reaches within this many radii of its slabs' surface
STRIP_FLOOR = 0.05  # a strip's face costs its area times this plus the share of its slab no other sphere holds
# barycentric points of a face where its slab is read: its centroid and halfway from it to each corner
COVER_AT = np.array([[1, 1, 1], [4, 1, 1], [1, 4, 1], [1, 1, 4]]) / np.array([[3.0], [6.0], [6.0], [6.0]])
GAP_AT = np.array([[i, j, 6 - i - j] for i in range(7) for j in range(7 - i)]) / 6.0  # a face's interpolated spheres
_ALONG_LINK = np.array([0.25, 0.5, 0.75])  # and a curve link's


def cut_sides(tests: ShapeTests, e: np.ndarray, f: np.ndarray, loops: Loops) -> tuple[np.ndarray, bool, Loops | None]:
    """The unfilled loops that no fill closes and no curve link breaks, cut: the faces
    ``(F', 3)``, whether any was cut and the loops of the mesh left (None where no face is left).
    ``loops``: those of the mesh given (``unfilled_loops``); ``e`` ``(E, 2)``: the curve links,
    ``f`` ``(F, 3)``: the faces over the spheres of ``tests``.

    A loop of triangles' sides with no clear fill (every fan folds onto the sheet: a crumpled
    sheet inside a thick part) is broken the way a ring of curves is: one of its sides goes, and
    with it the triangles that hold it (their sides that no other triangle holds go too; a fin
    on the sheet's rim goes with its two free sides). Taken only where that lowers ``b1``
    without splitting a piece or leaving a sphere alone, never on a tunnel's loop
    (``ShapeTests.tunnels``), trying at most ``CUT_TRIES`` of a loop's sides, those whose cut
    adds the least error where it takes the nearest interpolated sphere first
    (``ShapeTests.reach``, where the surface is known: never one that leaves a point worse
    reached than the worst before the stage), else those whose triangles have the least area
    (the slabs lost); where no loop has such a cut, the sums of the
    shortest tunnel loop and the others (``differences``: the holes behind them) are tried, then
    the bands around the holes: a strip of triangles across the band from a hole's rim (a loop
    of the sheets' free sides that is no tunnel, the shortest first) to another rim or to a
    junction of three sheets, the cheapest first (``STRIP_TRIES`` of them per rim), makes the
    band a strip, its hole open to the outside. A strip is cut only where ``tests.bands`` (the
    normals known), where at most ``STRIP_LOOPS`` loops are left (the skeleton nearly readable:
    where more are, a sparse sample's sheets are missing widely and strips would lose surface
    without making it readable), where the skeleton left still reaches the surface its slabs
    reached (``_Cutter.gap`` at most ``STRIP_GAP``) and where the tunnels stay (``_strip``). The
    loops are found again after each cut (a loop over the cuts, the loops and rims, and a
    loop's sides and strips tried: a few; each judged with numpy)."""
    c = tests.c
    changed = False
    while len(f):
        loops = unfilled_loops(c, e, f) if changed else loops
        if loops.b1 == 0:
            break
        tunnel, _ = tests.tunnels(loops)
        cutter = _Cutter(c, tests.r, e, f, loops.b1, loops.pieces)
        cutter.reach, cutter.spacing = tests.reach, tests.spacing
        if tests.reach is not None:
            cutter.alive = tests.reach.alive(e, f)
            cutter.allow = tests.reach.start
        cut = cutter.side_cut([loops.cycle(int(i)) for i in np.flatnonzero(~tunnel)])
        if cut is None and tunnel.sum() > 1:  # the holes behind the tunnels' loops, only then
            extra = differences(c, loops, tunnel)
            if extra.b1:
                inner = np.flatnonzero(~tests.tunnels(extra)[0])
                cut = cutter.side_cut([extra.cycle(int(k)) for k in inner])
        if cut is None and tests.bands and loops.b1 <= STRIP_LOOPS:
            cut = _strip(tests, e, cutter, loops, tunnel)
        if cut is None:
            break
        f, changed = cut, True
    return f, changed, loops if len(f) else None


def _strip(tests: ShapeTests, e: np.ndarray, cutter: _Cutter, loops: Loops, tunnel: np.ndarray) -> np.ndarray | None:
    """The faces ``(F', 3)`` of ``cutter``'s mesh (curve links ``e`` ``(E, 2)``, its ``loops``
    and which are tunnels, ``tunnel`` ``(b1,)``) less the first strip across a hole's band
    (``_Cutter.strips``: from the rims that are no tunnel, the shortest first) that keeps the
    tunnels, or None.

    A strip across a handle's ribbon (a thick handle's sheet) lowers ``b1`` too, by its tunnel.
    A tunnel's loop whose links the strip leaves is still a loop that no triangle fills, so a
    strip is taken where no tunnel loop loses a link, where the shortest one (the handle's own)
    loses none and every other that does is the handle's plus holes (``_sums``: its sum with the
    handle's is no tunnel), or else where the loops left have as many tunnels (the tunnels'
    loops found again around the strip)."""
    rims = cutter.rims()
    if not rims.b1:
        return None
    member = _members(loops)
    handle = int(np.flatnonzero(tunnel)[np.argmin(member[tunnel].sum(1))]) if tunnel.any() else -1
    excused: np.ndarray | None = None  # the tunnel loops that are the handle's plus holes, once asked
    open_ = np.flatnonzero(~tests.tunnels(rims)[0])
    open_ = open_[np.argsort((rims.cycles[open_] >= 0).sum(1), kind="stable")]
    for i in open_:  # a loop over the holes' rims (a few)
        for cut, lost, gone in cutter.strips(rims.cycle(int(i))):  # and the strips found (a few)
            if cutter.gap(gone, e) > STRIP_GAP:  # the skeleton left would no longer reach the surface there
                continue
            if cutter.reach is not None and cutter.priced(gone) > cutter.allow:  # a point worse reached than any was
                continue
            broken = tunnel & member[:, lost].any(1)
            if broken.any() and excused is None:
                excused = np.zeros(loops.b1, dtype=bool)
                for t, sums in _sums(tests.c, loops, tunnel, member, handle):  # a loop over the tunnels (a few)
                    excused[t] = len(sums) > 0 and not tests.tunnels(_padded(loops, sums))[0].any()
            if not broken.any() or (excused is not None and not broken[handle] and excused[broken].all()):
                return cut
            if tests.tunnels(unfilled_loops(tests.c, e, cut))[0].sum() >= tunnel.sum():  # rerouted
                return cut
    return None


def _members(loops: Loops) -> np.ndarray:
    """``(b1, L)`` bool: the links (of ``loops.links``) of each loop."""
    loop, link = loop_links(loops)
    member = np.zeros((loops.b1, len(loops.links)), dtype=bool)
    member[loop, link] = True
    return member


def _sums(
    c: np.ndarray, loops: Loops, tunnel: np.ndarray, member: np.ndarray, handle: int
) -> list[tuple[int, list[np.ndarray]]]:
    """For each tunnel loop of ``loops`` (``tunnel`` ``(b1,)``; ``member``: ``_members``) but the
    ``handle`` that shares a link with it, the loops (each ``(k,)`` spheres) of its sum over
    GF(2) with the handle's: a hole's class is often represented by a loop through the handle
    as well (handle + hole), which the tunnel test keeps; the sum is the hole."""
    pick = np.flatnonzero(tunnel)
    others = pick[(pick != handle) & (member[pick] & member[handle]).any(1)]  # sharing none: both of them
    out = []
    for a in others:  # a loop over the other tunnels (a few)
        both = member[a] ^ member[handle]
        at, local = np.unique(loops.links[both], return_inverse=True)  # its own spheres only
        sub = unfilled_loops(c[at], local.reshape(-1, 2), np.empty((0, 3), np.int64))
        out.append((int(a), [at[sub.cycle(k)] for k in range(sub.b1)]))
    return out


def _padded(loops: Loops, cycles: list[np.ndarray]) -> Loops:
    """The loops ``cycles`` (each ``(k,)`` spheres in order) as a ``Loops`` of ``loops``' links,
    padded with -1."""
    width = max((len(x) for x in cycles), default=0)
    out = np.full((len(cycles), width), -1, np.int64)
    for k, x in enumerate(cycles):  # a loop over the loops (a few)
        out[k, : len(x)] = x
    return Loops(loops.count, loops.links, loops.pieces, loops.independent, len(cycles), np.zeros(0, np.int64), out)


class _Cutter:
    """The cuts of ``cut_sides`` on one mesh of spheres ``c`` ``(N, 3)`` (radii ``r``), curve links ``e``
    ``(E, 2)`` and faces ``f`` ``(F, 3)`` with ``b1`` unfilled loops in ``pieces`` pieces: one
    elimination of its faces' boundaries serves every cut judged.

    A cut's ``b1`` is ``L' - V + C' - rank'`` (``betti_counts``), each from the mesh's own: the
    links left ``L'`` (those that only the cut's triangles held go, curve links stay), the rank
    of the triangles left (``rank_without``) and, only for a cut that would lower ``b1`` were it
    to split nothing (``C' >= C``), the pieces ``C'``."""

    def __init__(self, c: np.ndarray, r: np.ndarray, e: np.ndarray, f: np.ndarray, b1: int, pieces: int) -> None:
        n = len(c)
        self.c, self.r, self.f, self.b1, self.pieces = c, r, f, b1, pieces
        self.links = all_links(e, f)
        self.key = self.links @ np.array([n, 1])
        self.side_at = np.searchsorted(self.key, face_edges(f) @ np.array([n, 1]))  # (3F,), three per face
        self.held = np.bincount(self.side_at, minlength=len(self.links))  # the faces' sides on each link
        self.curve = np.isin(self.key, e @ np.array([n, 1]))
        self.rank, self.kernel = kernel_of(side_rows(self.side_at.reshape(-1, 3)))
        self.area = np.linalg.norm(np.cross(c[f[:, 1]] - c[f[:, 0]], c[f[:, 2]] - c[f[:, 0]]), axis=1) / 2
        self.cost: np.ndarray | None = None  # each face's cost in a strip (``strips``), once asked
        self.reach: Reach | None = None  # the surface's reach, where the surface is known (``cut_sides``)
        self.spacing = 0.0
        self.alive = np.zeros((0, 0), dtype=bool)
        self.allow = 0.0

    def lowers(self, gone: np.ndarray) -> np.ndarray | None:
        """The links ``(X,)`` (indices into ``links``) that removing the distinct faces ``gone``
        ``(G,)`` loses, where that lowers ``b1`` and keeps the pieces; else None."""
        n = len(self.c)
        at, count = np.unique(self.side_at.reshape(-1, 3)[gone], return_counts=True)
        lost = at[(count == self.held[at]) & ~self.curve[at]]  # links no face left holds
        rest = len(self.links) - len(lost) - n - rank_without(self.rank, self.kernel, gone)
        if rest + self.pieces >= self.b1:  # no lower even with no piece split
            return None
        parts = count_pieces(n, np.delete(self.links, lost, axis=0))
        return lost if rest + parts < self.b1 and parts == self.pieces else None

    def side_cut(self, cycles: list[np.ndarray]) -> np.ndarray | None:
        """The faces ``(F', 3)`` with the first cut found on the loops ``cycles`` (each ``(k,)``
        spheres in order) at one side (the triangles that hold it) that lowers ``b1`` and keeps
        the pieces, or None. The sides of every loop are tried together, where the surface is
        known those whose cut adds the least error at the surface points whose nearest
        interpolated sphere it takes first (``Reach.losses``: their errors' rise summed, the
        mean error's, CD-like; a cut that leaves a point worse reached than any was is not
        taken), else those whose triangles have the least area (the slabs lost), ``CUT_TRIES``
        per loop at most."""
        n = len(self.c)
        if not cycles:
            return None
        sides = self.key[self.side_at]
        k = np.array([len(x) for x in cycles])
        cyc = np.concatenate(cycles)
        ring = np.sort(np.column_stack([cyc, np.roll(cyc, -1)]), axis=1)
        last = np.cumsum(k) - 1
        ring[last] = np.sort(np.column_stack([cyc[last], cyc[last - k + 1]]), axis=1)  # each loop's closing side
        ring = ring @ np.array([n, 1])
        owner = np.repeat(np.arange(len(cycles)), k)
        holds = (sides[None, :] == ring[:, None]).reshape(len(ring), -1, 3).any(2)  # (sum k, F)
        area = np.where(holds.any(1), holds @ self.area, np.inf)
        price = np.zeros(len(ring))
        if self.reach is not None and holds.any():
            row, col = np.nonzero(holds)
            width = np.bincount(row, minlength=len(holds))
            slot = np.arange(len(row)) - np.repeat(np.cumsum(width) - width, width)
            cuts = np.full((len(holds), int(width.max())), -2, np.int64)
            cuts[row, slot] = face_keys(self.f[col], n)
            worst, price = self.reach.losses(self.alive, cuts)  # price: the error the cut adds, summed (CD-like)
            area = np.where(worst <= self.allow, area, np.inf)  # no cut leaves a point worse reached than any was
        rank = np.empty(len(ring), np.int64)  # each side's place among its loop's, the least area first
        by_loop = np.lexsort((area, owner))
        rank[by_loop] = np.arange(len(ring)) - np.repeat(np.cumsum(k) - k, k)
        order = np.lexsort((area, price))
        for j in order[np.isfinite(area[order]) & (rank[order] < CUT_TRIES)]:  # the sides tried (a few)
            gone = np.flatnonzero(holds[j])
            if self.lowers(gone) is not None:
                return np.delete(self.f, gone, axis=0)
        return None

    def priced(self, gone: np.ndarray) -> float:
        """The worst error that cutting the faces ``gone`` ``(G,)`` (indices into ``f``) leaves at
        the surface points whose nearest interpolated sphere they hold (``Reach.cost``; 0 where
        the surface is not known)."""
        if self.reach is None or not len(gone):
            return 0.0
        return float(self.reach.cost(self.alive, face_keys(self.f[gone], len(self.c))[None, :])[0])

    def rims(self) -> Loops:
        """The loops of the sheets' free sides (sides of one face: their rims, a hole's included)."""
        free = self.links[self.held == 1]
        return unfilled_loops(self.c, free, np.empty((0, 3), np.int64))

    def gap(self, gone: np.ndarray, e: np.ndarray) -> float:
        """How far the skeleton left without the faces ``gone`` ``(G,)`` (and with the curve
        links ``e`` ``(E, 2)``) falls short of the surface that their slabs reached, in units of
        the radius interpolated there, at the most: at ``COVER_AT`` points of each face, the
        points a radius away along its normal on both sides (where its slab touches the
        surface), and their distance outside every sphere and every interpolated sphere of the
        faces and curve links left (``GAP_AT`` of a face, ``_ALONG_LINK`` of a link)."""
        from scipy.spatial.distance import cdist

        c, r, f = self.c, self.r, self.f
        at = np.einsum("sk,fkd->fsd", COVER_AT, c[f[gone]]).reshape(-1, 3)
        want = (COVER_AT @ r[f[gone]].T).T.reshape(-1)
        normal = np.cross(c[f[gone, 1]] - c[f[gone, 0]], c[f[gone, 2]] - c[f[gone, 0]])
        normal = np.repeat(normal / np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12), len(COVER_AT), 0)
        touch = np.vstack([at + want[:, None] * normal, at - want[:, None] * normal])
        left = np.delete(f, gone, axis=0)
        t = _ALONG_LINK[:, None]
        ball_c = np.vstack(
            [
                c,
                np.einsum("sk,fkd->fsd", GAP_AT, c[left]).reshape(-1, 3),
                (c[e[:, None, 0]] * (1 - t) + c[e[:, None, 1]] * t).reshape(-1, 3),
            ]
        )
        ball_r = np.concatenate(
            [
                r,
                (GAP_AT @ r[left].T).T.reshape(-1),
                (r[e[:, None, 0]] * (1 - t[:, 0]) + r[e[:, None, 1]] * t[:, 0]).ravel(),
            ]
        )
        short = np.maximum((cdist(touch, ball_c) - ball_r[None]).min(1), 0.0)
        return float((short / np.maximum(np.concatenate([want, want]), 1e-12)).max(initial=0.0))

    def uncovered(self) -> np.ndarray:
        """``(F,)``: the share of each face's slab that no other sphere holds, 0 to 1: at
        ``COVER_AT`` points of the face, how far from 1 the depth inside the sphere that holds
        it deepest (not a corner of the face) falls, in units of the radius interpolated there.
        A face of a crumpled sheet inside a thick part is held by its neighbours' spheres (its
        removal changes the envelope little); a plate's is not."""
        from scipy.spatial.distance import cdist

        f, c, r = self.f, self.c, self.r
        at = np.einsum("sk,fkd->fsd", COVER_AT, c[f]).reshape(-1, 3)  # (F * S, 3)
        want = (COVER_AT @ r[f].T).T.reshape(-1)
        depth = r[None] - cdist(at, c)
        rows = np.arange(len(at))[:, None]
        depth[rows, np.repeat(f, len(COVER_AT), axis=0)] = -np.inf  # its own corners hold nothing
        held = depth.max(1) / np.maximum(want, 1e-12)
        return np.clip(1.0 - held, 0.0, 1.0).reshape(len(f), -1).mean(1)

    def strips(self, rim: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """The faces ``(F', 3)`` less each strip across the band around the rim ``rim`` ``(k,)``
        (spheres in order) that lowers ``b1`` and keeps the pieces, the cheapest first, the
        links it loses (``lowers``) and its faces ``(G,)`` (indices into ``f``)."""
        """

        A strip is a shortest path of triangles, each sharing a side held by two with the next,
        from one holding a free side of the rim to one holding another free side or a side held
        by three or more (a junction): ``dijkstra`` from all the rim's triangles at once, each
        triangle costing its area times ``STRIP_FLOOR`` plus its uncovered share
        (``uncovered``: the slabs lost), the ``STRIP_TRIES`` cheapest ends tried."""
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra

        n, nf = len(self.c), len(self.f)
        cost = self.area * (STRIP_FLOOR + self.uncovered()) if self.cost is None else self.cost
        self.cost = cost
        owner = np.repeat(np.arange(nf), 3)
        order = np.argsort(self.side_at, kind="stable")
        two = order[self.held[self.side_at[order]] == 2]  # the sides held by two, pairwise
        a, b = owner[two[0::2]], owner[two[1::2]]
        w = (cost[a] + cost[b]) / 2 + 1e-12  # a zero weight would be no edge
        graph = coo_matrix((np.concatenate([w, w]), (np.concatenate([a, b]), np.concatenate([b, a]))), shape=(nf, nf))
        ring = np.sort(np.column_stack([rim, np.roll(rim, -1)]), axis=1) @ np.array([n, 1])
        on_rim = np.isin(self.key, ring)
        free = self.held == 1
        start = np.flatnonzero((free & on_rim)[self.side_at].reshape(-1, 3).any(1))
        if not len(start):
            return
        dist, pred, source = dijkstra(graph.tocsr(), indices=start, min_only=True, return_predecessors=True)
        end = ((free & ~on_rim) | (self.held >= 3))[self.side_at].reshape(-1, 3).any(1) & np.isfinite(dist)
        ends = np.flatnonzero(end)
        total = dist[ends] + (cost[source[ends]] + cost[ends]) / 2
        for t in ends[np.argsort(total, kind="stable")][:STRIP_TRIES]:  # the strips, the cheapest first
            path = [int(t)]
            while path[-1] != source[t]:  # a loop along the strip (a few triangles)
                path.append(int(pred[path[-1]]))
            gone = np.array(path, np.int64)
            lost = self.lowers(gone)
            if lost is not None:
                yield np.delete(self.f, gone, axis=0), lost, gone


def differences(c: np.ndarray, loops: Loops, tunnel: np.ndarray) -> Loops:
    """The loops ``(D, K)`` (padded with -1, in a ``Loops`` of ``loops``' links) of the sums over
    GF(2) of the shortest tunnel loop of ``loops`` (``tunnel`` ``(b1,)``) and each other tunnel
    loop that shares a link with it (``_sums``): the holes behind the loops through the handle
    too, candidates to cut."""
    member = _members(loops)
    pick = np.flatnonzero(tunnel)
    handle = int(pick[np.argmin(member[pick].sum(1))])
    return _padded(loops, [x for _, sums in _sums(c, loops, tunnel, member, handle) for x in sums])
