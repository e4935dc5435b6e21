"""The topology of the shape: the skeletal mesh's unfilled loops made to match the shape's tunnels.

A genus-0 character's skeletal mesh should have no loop that no triangles fill (first Betti
number ``b1`` 0, ``loops``); a mug's has one, its handle. The links of the power diagram leave
spurious ones: rings of three to ten spheres crowded in a thick body or a limb (two chains
running side by side where one curve belongs), holes in a sheet, and links between parts that
touch without joining (legs side by side). Each unfilled loop (``loops.unfilled_loops``: a short
loop per independent one, its links shorter than its closing link) is judged by what lies inside
it, the disc that spans it: a fan of triangles from its spheres' centroid, sampled at
``DISC_POINTS`` points per triangle (``topology_discs``).

- **A tunnel** of the shape: the disc passes outside the surface (at least ``TUNNEL`` of its
  samples, or ``TUNNEL_SAMPLES`` of them, lie outside the spheres and the surface and more than
  ``CLEAR`` spacings from the samples, as the hole of a handle does). The loop stays, unless one
  of its curve links squeezes through a neck much thinner than its spheres (the radius inscribed
  at its ``PROBES`` under ``PINCH_CUT`` of the radius interpolated between its ends): two legs or
  feet that touch, whose link the inside test of the links lets pass where they are closer than
  the sample spacing. That link is cut, where the surface is known only if its cut leaves no
  surface point worse reached than the worst one before the stage (``topology_reach``). (A probe
  judged outside is no evidence: in a part thinner than the spacing the inside test fails, and
  cutting there loses the part's reconstruction.)
- **A ring inside one part**: at least ``COVERED`` of the disc lies inside the spheres (maximal
  inscribed balls, so inside the shape), as a ring of crowded spheres' does, or the strip between
  two chains along one tube. The weakest of the loop's curve links goes. Where the surface is
  known (``surface``), the links whose cut leaves the surface best reached come first
  (``topology_reach``: the worst error ``| |p - c| - r |`` left at the surface points whose
  nearest interpolated sphere the cut takes, in steps of ``REACH_STEP`` spacings): in a thick
  body the spheres interpolated along a link may be the only ones that reach its surface, and
  a point whose nearest sphere is cut falls to a small sphere of another part. Among those,
  the most pinched where one is pinched under ``PINCH_WEAK`` (legs side by side, linked where
  they touch), else the one whose interpolated spheres the other spheres hold deepest (its
  removal changes the envelope least) less ``FREE_END_COST`` for each of its spheres it would
  leave with one link (a ring broken beside a junction leaves one dangling strand, not two).
  Each link is priced alone, but a round's links are cut together, and side by side (crowded
  rings in a thick body) they may take every sphere that reached a patch of the surface: so the
  cheapest are cut first, only as many as leave no surface point worse reached than the worst
  before the stage (``_affordable``), and a ring that would cost more stays.
- **A hole in a sheet**: the disc is inside the shape but not inside the spheres (a plate's
  triangles missing over a region thick in two directions), or the loop is a ring of triangles'
  sides only (no curve link to break). It is filled: by the fan from its corner of shortest
  diagonals or, where that crosses the mesh, from one of the ``APEXES`` spheres nearest its
  centroid (a cone's tip behind the hole); a way is taken only where no new triangle crosses a
  triangle of the mesh or folds onto one or onto a fill taken for another hole of the round
  by less than ``FILL_FOLD`` degrees (a doubled sheet; ``RING_FOLD`` for a ring of triangles'
  sides inside the spheres, whose fold the spheres hide, and which no link can break). A hole
  that no way fills is broken as a ring where it has a curve link (or waits for the next round
  where only another hole's fill was in its way).

- **A hole along its own rim** (``topology_fill.fill_rims``, after each round): the short loop of a hole's
  class is often the sheet's outer rim (a cone's base circle for a hole at its tip), whose fill
  would double the sheet. The loops of the sheets' free sides (the rims, the holes' included)
  are tried as well, shortest first, each filled the same way where its disc stays inside the
  shape and its fill closes an unfilled loop.

- **A ring of sides that nothing fills** (``topology_cuts.cut_sides``, when a round changes nothing else):
  a crumpled sheet inside a thick part, where every fan folds onto the sheet, is broken like a
  ring of curves: one of its sides goes with the triangles that hold it (those whose cut adds
  the least error where it takes the surface's nearest interpolated spheres first, the mean
  error's rise: CD-like; else the least area), where that lowers ``b1`` without splitting a
  piece, never on a tunnel's loop, and, where the surface is known, never where it leaves a
  surface point worse reached than the worst one before the stage (the loop stays: a sheet
  that alone reaches a part's surface is kept whole). A hole whose
  only loop runs through a handle too (handle + hole: a tunnel) is found as that loop's sum with
  the handle's own (``topology_cuts.differences``) and cut the same way. Each such cut merges
  two holes of a sheet into one and loses the surface its triangles reached; the cuts stay only
  where the stage ends with at most ``READABLE`` loops beyond the tunnels found when the first
  was made (the skeleton made readable). Where more are left (a sparse sample of a thin wall,
  a mug's body, read as a sheet with many holes) the cuts would only widen its windows, and
  the mesh goes back to what it was before them.

- **A band around a hole** (``topology_cuts.cut_sides``, where no side's cut lowers ``b1``): a
  hole in a sheet that is a band of triangles several wide (the rim of a cone-shaped sheet
  whose spheres stop short of its axis, a mug's under its top), every fan across it folded onto
  the band, is cut across by a strip of triangles from its rim to another rim or a junction of
  sheets, the strip whose slabs the other spheres hold most (its removal changes the envelope
  least), where the skeleton left still reaches the surface there and the tunnels stay, and
  only where a few loops are left. Only where the normals are known (``cut_bands``): with
  estimated ones the inside test may take a thick handle's loop for a hole's.

A cut or broken link lies on an unfilled loop, so it is no bridge: the pieces stay connected
(should several cuts together split a piece, the shortest cut that rejoins it is put back). The
loops are judged again after each round of changes (``ROUNDS``), since a loop is any
representative of its class and the classes change as others are filled or broken.
"""

from __future__ import annotations

import numpy as np

from .loops import Loops, all_links, unfilled_loops, unique_triangles
from .skeletal_mesh import face_edges
from .topology_cuts import cut_sides
from .topology_discs import TUNNEL, TUNNEL_SAMPLES, PointFunction, ShapeTests, discs, loop_links
from .topology_fill import FILL_FOLD, RING_FOLD, fill_rims, fills, folded_on_earlier, known_clear
from .topology_reach import REACH_STEP, Reach, link_keys

COVERED = 0.8  # share of the disc inside the spheres for the loop to be a ring inside one part
PINCH_CUT = 0.38  # a tunnel's link whose inscribed radius falls under this share of its spheres' is cut
PINCH_WEAK = 0.5  # a ring's link pinched under this goes first (else the one the other spheres hold)
FREE_END_COST = 1.0  # a ring's link scores this much worse per sphere its removal leaves with one link
PROBES = np.array([0.25, 0.5, 0.75])  # where along a link its inscribed radius is read
REACH_RANK = 100.0  # a ring's link scores this much worse per step of reach its cut loses (over any other score)
ROUNDS = 4  # judge, change, and judge the new loops again, at most this many times
READABLE = 2  # the sides' cuts stay where they leave at most this many loops beyond the tunnels


def _pinch(c: np.ndarray, r: np.ndarray, links: np.ndarray, radius: PointFunction) -> np.ndarray:
    """``(L,)``: the least ratio, at ``PROBES`` along each link ``(L, 2)``, of the inscribed
    radius there (``radius``) to the radius interpolated between its spheres ``c``, ``r``."""
    if not len(links):
        return np.zeros(0)
    t = PROBES[None, :, None]
    at = c[links[:, :1]] * (1 - t) + c[links[:, 1:]] * t
    want = r[links[:, :1]] * (1 - PROBES) + r[links[:, 1:]] * PROBES
    have = radius(at.reshape(-1, 3)).reshape(-1, len(PROBES))
    return (have / np.maximum(want, 1e-12)).min(1)


def _covered_by_others(c: np.ndarray, r: np.ndarray, links: np.ndarray, which: np.ndarray) -> np.ndarray:
    """``(L,)``: for links ``which`` of ``links`` ``(L, 2)``, how deep inside another sphere (not
    an end of the link) its ``PROBES`` lie at the least, in units of the radius interpolated
    there (0 elsewhere, negative where a probe is outside every other sphere): a link whose
    interpolated spheres the others hold is one whose removal leaves the envelope as it was."""
    from scipy.spatial.distance import cdist

    out = np.zeros(len(links))
    if not len(which):
        return out
    t = PROBES[None, :, None]
    ends = links[which]
    at = (c[ends[:, :1]] * (1 - t) + c[ends[:, 1:]] * t).reshape(-1, 3)
    want = (r[ends[:, :1]] * (1 - PROBES) + r[ends[:, 1:]] * PROBES).reshape(-1)
    depth = r[None] - cdist(at, c)  # (3W, N)
    own = np.repeat(ends, len(PROBES), axis=0)
    depth[np.arange(len(at)), own[:, 0]] = -np.inf
    depth[np.arange(len(at)), own[:, 1]] = -np.inf
    out[which] = (depth.max(1) / np.maximum(want, 1e-12)).reshape(-1, len(PROBES)).min(1)
    return out


def _weakest(loop: np.ndarray, link: np.ndarray, score: np.ndarray, count: int) -> np.ndarray:
    """``(count,)``: per loop, the link of least ``score`` among its candidates ``loop``, ``link``
    ``(T,)`` (-1 for a loop without one)."""
    out = np.full(count, -1, np.int64)
    if not len(loop):
        return out
    order = np.lexsort((score, loop))
    first = np.unique(loop[order], return_index=True)[1]
    out[loop[order][first]] = link[order][first]
    return out


def _reconnect(n: int, kept: np.ndarray, removed: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The removed links ``(R, 2)`` to put back so that the kept links ``(K, 2)`` and they join
    as many pieces as all of them did: the shortest ones of a spanning forest of the pieces."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components, minimum_spanning_tree

    if not len(removed):
        return removed
    label = connected_components(coo_matrix((np.ones(len(kept)), (kept[:, 0], kept[:, 1])), shape=(n, n)))[1]
    a, b = label[removed[:, 0]], label[removed[:, 1]]
    across = np.flatnonzero(a != b)
    if not len(across):
        return removed[:0]
    m = int(label.max()) + 1
    length = np.linalg.norm(c[removed[across, 0]] - c[removed[across, 1]], axis=1)
    # one entry per pair of pieces (the shortest link), index + 1 as the weight's tie-break key
    order = across[np.argsort(length, kind="stable")]
    key = np.minimum(a[order], b[order]) * m + np.maximum(a[order], b[order])
    _, first = np.unique(key, return_index=True)
    pick = order[first]
    w = np.linalg.norm(c[removed[pick, 0]] - c[removed[pick, 1]], axis=1) + 1.0
    tree = minimum_spanning_tree(coo_matrix((w, (a[pick], b[pick])), shape=(m, m)).tocsr()).tocoo()
    chosen = np.isin(
        np.minimum(a[pick], b[pick]) * m + np.maximum(a[pick], b[pick]),
        np.minimum(tree.row, tree.col).astype(np.int64) * m + np.maximum(tree.row, tree.col),
    )
    return removed[pick[chosen]]


def match_genus(
    centers: np.ndarray,
    radii: np.ndarray,
    edges: np.ndarray,
    faces: np.ndarray,
    inside: PointFunction,
    radius: PointFunction,
    spacing: float,
    cut_bands: bool = True,
    surface: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The skeletal mesh with its spurious unfilled loops broken, filled or cut (module docstring).

    Args:
        centers: ``(N, 3)`` sphere centers, ``radii`` ``(N,)``, curve ``edges`` ``(E, 2)`` and
            ``faces`` ``(F, 3)`` int, normalized frame.
        inside: ``(X, 3)`` points -> ``(X,)`` bool, inside the shape (``OrientedCloud.inside``).
        radius: ``(X, 3)`` points -> ``(X,)`` the inscribed radius there (``OrientedCloud.radius``:
            the distance to the nearest surface sample).
        spacing: the surface samples' spacing (``OrientedCloud.spacing``).
        cut_bands: whether a hole's band may be cut across where nothing else closes it: the
            surface's normals are known (a mesh, oriented points). With estimated normals the
            inside test is unsure near thin parts, so the disc test may take a thick handle's
            loop for a hole's, and its band's cut would lose the handle.
        surface: ``(P, 3)`` the surface samples (``OrientedCloud.points``), if the cuts are to
            be chosen by the reach they keep (``topology_reach``); None: by cover and area only.

    Returns:
        ``centers`` ``(N, 3)`` and ``radii`` ``(N,)`` as given, the curve ``edges`` ``(E', 2)``
        (never a face's side) and ``faces`` ``(F', 3)``, the filled holes' triangles added.
    """
    c = np.asarray(centers, np.float64).reshape(-1, 3)
    r = np.asarray(radii, np.float64).reshape(-1)
    e = np.sort(np.asarray(edges, np.int64).reshape(-1, 2), axis=1)
    f = np.sort(np.asarray(faces, np.int64).reshape(-1, 3), axis=1)
    changed = False
    loops = None
    tests = ShapeTests(c, r, inside, radius, spacing, cut_bands)  # it keeps the loops' disc counts
    if surface is not None:
        tests.reach = Reach(c, r, e, f, surface)
    uncut = None  # the curve links, faces and ``changed`` before the first cut of the sheets' sides
    tunnels = 0  # the tunnels found when it was made
    for _ in range(ROUNDS):
        loops = unfilled_loops(c, e, f) if loops is None else loops
        if loops.b1 == 0:
            break
        e, f, acted = _round(tests, e, f, loops)
        f, rims = fill_rims(tests, e, f)
        after = None  # the loops of the mesh the round leaves, where known
        if not (acted or rims):  # no fill and no link left to break: the rings of sides are cut
            before = f
            f, acted, after = cut_sides(tests, e, f, loops)
            if acted and uncut is None:
                uncut, tunnels = (e, before, changed), int(tests.tunnels(loops)[0].sum())
        changed |= acted | rims
        if not (acted or rims):
            break
        loops = after
    if uncut is not None:  # the sides' cuts stay only where they leave the skeleton readable
        left = loops if loops is not None else unfilled_loops(c, e, f)
        if left.b1 > tunnels + READABLE:
            e, f, changed = uncut
    if not changed:
        return c, r, np.asarray(edges, np.int64).reshape(-1, 2), np.asarray(faces, np.int64).reshape(-1, 3)
    n = len(c)
    sides = face_edges(f)
    e = e[~np.isin(e @ np.array([n, 1]), sides @ np.array([n, 1]))]
    return c, r, e, f


def _round(tests: ShapeTests, e: np.ndarray, f: np.ndarray, loops: Loops) -> tuple[np.ndarray, np.ndarray, bool]:
    """One round of ``match_genus``: every unfilled loop of ``loops`` (of the curve links ``e``
    ``(E, 2)`` and faces ``f`` ``(F, 3)`` over the spheres of ``tests``) judged and broken, cut
    or filled. Returns the curve edges, the faces and whether anything changed."""
    c, r, radius = tests.c, tests.r, tests.radius
    n = len(c)
    centroid = discs(c, loops)[2]
    b1 = loops.b1
    total, outside, inner = tests.counts(loops)
    tunnel = (outside >= TUNNEL * total) | (outside >= TUNNEL_SAMPLES)
    ring = ~tunnel & (inner >= COVERED * total)
    sheet = ~tunnel & ~ring

    loop, link = loop_links(loops)
    links = loops.links
    m = n  # the base of the links' keys
    key = links @ np.array([m, 1])
    is_curve = ~np.isin(key, face_edges(f) @ np.array([m, 1]))
    pinch = tests.remembered("pinch", key, lambda at: _pinch(c, r, links[at], radius))
    curve = is_curve[link]
    has_curve = np.bincount(loop[curve], minlength=b1) > 0
    # a tunnel's most pinched link, where under PINCH_CUT (parts that touch), is cut
    cut_ok = curve & tunnel[loop] & (pinch[link] < PINCH_CUT)
    breakable = curve & ~tunnel[loop]
    price = np.zeros(len(links))
    alive = None  # the surface's reach before the round's cuts, where priced
    if tests.reach is not None and (breakable | cut_ok).any():  # what each cut leaves of the surface's reach
        cand = np.unique(link[breakable | cut_ok])
        alive = tests.reach.alive(e, f)
        price[cand] = tests.reach.cost(alive, link_keys(links[cand], n)[:, None])
        cut_ok &= price[link] <= tests.reach.start  # no pinch is cut that leaves a point worse reached than any was
    cuts = _weakest(loop[cut_ok], link[cut_ok], pinch[link[cut_ok]], b1)
    # a ring's weakest link: the most pinched under PINCH_WEAK, else the one the other spheres
    # cover most, less FREE_END_COST per sphere its removal leaves with one link (a free end)
    spare = np.zeros(len(links))
    which = np.unique(link)
    spare[which] = tests.remembered(
        "spare", key[which], lambda at: _covered_by_others(c, r, links[which[at]], np.arange(len(at)))
    )
    ends = (np.bincount(links.ravel(), minlength=n)[links] == 2).sum(1)
    held = -spare + FREE_END_COST * ends
    score = np.where(pinch[link] < PINCH_WEAK, pinch[link] - 2.0 - 2 * FREE_END_COST, held[link])
    if tests.reach is not None and breakable.any():  # the cut that leaves the surface best reached first
        score = score + np.floor(price[link] / (REACH_STEP * tests.spacing)) * REACH_RANK
    breaks = _weakest(loop[breakable], link[breakable], score[breakable], b1)

    # sheets (and rings of triangles' sides only) are filled where no new triangle conflicts with
    # the mesh; a rejected fill is broken as a ring
    fill = np.flatnonzero(sheet | (ring & ~has_curve))
    ways = fills(c, loops, fill, centroid)
    # every way of every hole judged against the mesh at once; each hole takes its first clear
    # way, and of two taken ways that fold onto each other the later hole's waits for a round
    hole = np.repeat(np.arange(len(fill)), [len(w) for w in ways])
    option = np.concatenate([np.arange(len(w)) for w in ways]) if ways else np.zeros(0, np.int64)
    accepted = np.zeros(b1, dtype=bool)
    if len(hole):
        fold_of = np.where(sheet[fill], FILL_FOLD, RING_FOLD)  # a sheet's hole, or a ring of sides
        flat = [ways[j][o] for j, o in zip(hole, option, strict=True)]
        ok = known_clear(tests, f, flat, fold_of[hole])
        first = np.full(len(fill), len(option), np.int64)
        np.minimum.at(first, hole[ok], option[ok])
        took = np.flatnonzero(first < len(option))
        chosen = [ways[j][first[j]] for j in took]
        took = took[~folded_on_earlier(c, f, chosen, fold_of[took])] if len(took) else took
        accepted[fill[took]] = True
        if len(took):
            new = np.concatenate([ways[j][first[j]] for j in took])
            f = unique_triangles(np.concatenate([f, np.sort(new, axis=1)]), n)
    broken = np.where(tunnel, cuts, breaks)
    broken[accepted] = -1
    drop = _affordable(tests, e, f, links, np.unique(broken[broken >= 0]), price, alive)
    if len(drop):
        gone = links[drop]
        all_e = all_links(e, f)
        kept = all_e[~np.isin(all_e @ np.array([m, 1]), key[drop])]
        back = _reconnect(n, kept, gone, c)
        if len(back):
            gone = gone[~np.isin(gone @ np.array([m, 1]), back @ np.array([m, 1]))]
        e = e[~np.isin(e @ np.array([m, 1]), gone @ np.array([m, 1]))]
    return e, f, bool(len(drop) or accepted.any())


def _affordable(
    tests: ShapeTests,
    e: np.ndarray,
    f: np.ndarray,
    links: np.ndarray,
    drop: np.ndarray,
    price: np.ndarray,
    alive: np.ndarray | None,
) -> np.ndarray:
    """The links ``drop`` (indices into ``links`` ``(L, 2)``) that a round cuts together, the
    cheapest first (``price`` ``(L,)``: what each alone leaves of the surface's reach), as many as
    leave no surface point worse reached than any was (the stage's start, or the round's own
    worst where that is worse): each is priced alone, and cuts side by side (a ring of crowded
    spheres in a thick body) may together take every sphere that reached a patch of surface.
    ``alive``: ``Reach.alive`` of the curve links ``e`` and faces ``f`` before the cuts (fills
    add no sample), as priced. All of them where the surface is not known (``tests.reach`` None)."""
    reach = tests.reach
    if reach is None or alive is None or not len(drop):
        return drop
    n = len(tests.c)
    drop = drop[np.argsort(price[drop], kind="stable")]
    key = link_keys(e, n)
    allow = max(reach.start, float(reach.now(alive).max(initial=0.0)))

    def worst(k: int) -> float:
        left = e[~np.isin(key, link_keys(links[drop[:k]], n))]
        return float(reach.now(reach.alive(left, f)).max(initial=0.0))

    if worst(len(drop)) <= allow:
        return np.sort(drop)
    lo, hi = 0, len(drop) - 1  # the longest prefix within ``allow``: the worst error grows with it
    while lo < hi:  # a bisection (a few steps)
        mid = (lo + hi + 1) // 2
        lo, hi = (mid, hi) if worst(mid) <= allow else (lo, mid - 1)
    return np.sort(drop[:lo])
