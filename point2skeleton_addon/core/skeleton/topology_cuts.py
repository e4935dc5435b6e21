"""The unfilled loops that no fill closes and no curve link breaks, cut at one of their sides
(the topology stage's cuts): a crumpled sheet inside a thick part, where every fan folds onto
the sheet, is broken the way a ring of curves is."""

from __future__ import annotations

import numpy as np

from .loops import Loops, all_links, count_pieces, gf2_kernel, pack_bits, rank_without, unfilled_loops
from .skeletal_mesh import face_edges
from .topology_discs import ShapeTests, loop_links

CUT_TRIES = 64  # sides of a loop tried as its cut (``cut_sides``), the least area first


def cut_sides(tests: ShapeTests, e: np.ndarray, f: np.ndarray, loops: Loops) -> tuple[np.ndarray, bool, Loops | None]:
    """The unfilled loops that no fill closes and no curve link breaks, cut at one of their
    sides: the faces ``(F', 3)``, whether any was cut and the loops of the mesh left (None
    where no face is left). ``loops``: those of the mesh given (``unfilled_loops``).

    A loop of triangles' sides with no clear fill (every fan folds onto the sheet: a crumpled
    sheet inside a thick part) is broken the way a ring of curves is: one of its sides goes, and
    with it the triangles that hold it (their sides that no other triangle holds go too; a fin
    on the sheet's rim goes with its two free sides). Taken only where that lowers ``b1``
    without splitting a piece or leaving a sphere alone, never on a tunnel's loop
    (``ShapeTests.tunnels``), trying at most ``CUT_TRIES`` of a loop's sides, those whose triangles
    have the least area (the slabs lost) first; where no loop has such a cut, the sums of the
    shortest tunnel loop and the others (``differences``: the holes behind them) are tried.
    The loops are found again after each cut (a loop over the cuts and a loop's sides tried: a
    few; each judged with numpy). ``e`` ``(E, 2)``: the curve links, ``f`` ``(F, 3)``: the
    faces over the spheres of ``tests``."""
    c = tests.c
    changed = False
    while len(f):
        loops = unfilled_loops(c, e, f) if changed else loops
        if loops.b1 == 0:
            break
        tunnel, _ = tests.tunnels(loops)
        cut = cut_one(c, e, f, [loops.cycle(int(i)) for i in np.flatnonzero(~tunnel)], loops.b1, loops.pieces)
        if cut is None and tunnel.sum() > 1:  # the holes behind the tunnels' loops, only then
            extra = differences(c, loops, tunnel)
            if extra.b1:
                inner = np.flatnonzero(~tests.tunnels(extra)[0])
                cut = cut_one(c, e, f, [extra.cycle(int(k)) for k in inner], loops.b1, loops.pieces)
        if cut is None:
            break
        f, changed = cut, True
    return f, changed, loops if len(f) else None


def cut_one(
    c: np.ndarray, e: np.ndarray, f: np.ndarray, cycles: list[np.ndarray], b1: int, pieces: int
) -> np.ndarray | None:
    """The faces ``(F', 3)`` with the first cut of ``cut_sides`` found on the loops ``cycles``
    (each ``(k,)`` spheres in order) that lowers ``b1`` and keeps the ``pieces``, or None.

    A cut's ``b1`` is ``L' - V + C' - rank'`` (``betti_counts``), each from the mesh's own: the
    links left ``L'`` (those that only the cut's triangles held go, curve links stay), the rank
    of the triangles left (``rank_without``: one elimination for all the cuts) and, only for a
    cut that would lower ``b1`` were it to split nothing (``C' >= C``), the pieces ``C'``."""
    n = len(c)
    links = all_links(e, f)
    key = links @ np.array([n, 1])
    side_at = np.searchsorted(key, face_edges(f) @ np.array([n, 1]))  # (3F,), three per face
    sides = key[side_at]
    held = np.bincount(side_at, minlength=len(links))  # the faces' sides on each link
    curve = np.isin(key, e @ np.array([n, 1]))
    packed = pack_bits(np.repeat(np.arange(len(f)), 3), side_at, (len(f), len(links)))
    rank, kernel = gf2_kernel(packed, len(links))
    now = count_pieces(n, links)
    area = np.linalg.norm(np.cross(c[f[:, 1]] - c[f[:, 0]], c[f[:, 2]] - c[f[:, 0]]), axis=1) / 2
    for cyc in cycles:  # a loop over the loops left (a few)
        ring = np.sort(np.column_stack([cyc, np.roll(cyc, -1)]), axis=1) @ np.array([n, 1])
        holds = (sides[None, :] == ring[:, None]).reshape(len(ring), -1, 3).any(2)  # (k, F)
        cost = np.where(holds.any(1), holds @ area, np.inf)
        for j in np.argsort(cost, kind="stable")[:CUT_TRIES]:  # the loop's sides, the least area first
            if not np.isfinite(cost[j]):
                break
            gone = np.flatnonzero(holds[j])
            at, count = np.unique(side_at.reshape(-1, 3)[gone], return_counts=True)
            lost = at[(count == held[at]) & ~curve[at]]  # links no face left holds
            rest = len(links) - len(lost) - n - rank_without(rank, kernel, gone)
            if rest + now >= b1:  # no lower even with no piece split
                continue
            parts = count_pieces(n, np.delete(links, lost, axis=0))
            if rest + parts < b1 and parts == pieces:
                return np.delete(f, gone, axis=0)
    return None


def differences(c: np.ndarray, loops: Loops, tunnel: np.ndarray) -> Loops:
    """The loops ``(D, K)`` (padded with -1, in a ``Loops`` of ``loops``' links) of the sums over
    GF(2) of the shortest tunnel loop of ``loops`` (``tunnel`` ``(b1,)``) and each other tunnel
    loop that shares a link with it: a hole's class is often represented by a loop through the
    handle as well (handle + hole), which the tunnel test keeps; its sum with the handle's own
    loop is the hole, a candidate to cut."""
    pick = np.flatnonzero(tunnel)
    loop, link = loop_links(loops)
    member = np.zeros((loops.b1, len(loops.links)), dtype=bool)
    member[loop, link] = True
    handle = pick[np.argmin(member[pick].sum(1))]
    others = pick[(pick != handle) & (member[pick] & member[handle]).any(1)]  # sharing none: both of them
    cycles = []
    for a in others:  # a loop over the other tunnels (a few)
        both = member[a] ^ member[handle]
        at, local = np.unique(loops.links[both], return_inverse=True)  # its own spheres only
        sub = unfilled_loops(c[at], local.reshape(-1, 2), np.empty((0, 3), np.int64))
        cycles.extend(at[sub.cycle(k)] for k in range(sub.b1))
    width = max((len(x) for x in cycles), default=0)
    out = np.full((len(cycles), width), -1, np.int64)
    for k, x in enumerate(cycles):  # a loop over the sums' loops (a few)
        out[k, : len(x)] = x
    return Loops(loops.count, loops.links, loops.pieces, loops.independent, len(cycles), np.zeros(0, np.int64), out)
