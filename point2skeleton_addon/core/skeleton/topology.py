"""The topology of the shape: the skeletal mesh's unfilled loops made to match the shape's tunnels.

A genus-0 character's skeletal mesh should have no loop that no triangles fill (first Betti
number ``b1`` 0, ``loops``); a mug's has one, its handle. The links of the power diagram leave
spurious ones: rings of three to ten spheres crowded in a thick body or a limb (two chains
running side by side where one curve belongs), holes in a sheet, and links between parts that
touch without joining (legs side by side). Each unfilled loop (``loops.unfilled_loops``: a short
loop per independent one, its links shorter than its closing link) is judged by what lies inside
it, the disc that spans it: a fan of triangles from its spheres' centroid, sampled at
``DISC_POINTS`` points per triangle.

- **A tunnel** of the shape: the disc passes outside the surface (at least ``TUNNEL`` of its
  samples, or ``TUNNEL_SAMPLES`` of them, lie outside the spheres and the surface and more than
  ``CLEAR`` spacings from the samples, as the hole of a handle does). The loop stays, unless one
  of its curve links squeezes through a neck much thinner than its spheres (the radius inscribed
  at its ``PROBES`` under ``PINCH_CUT`` of the radius interpolated between its ends): two legs or
  feet that touch, whose link the inside test of the links lets pass where they are closer than
  the sample spacing. That link is cut. (A probe judged outside is no evidence: in a part thinner
  than the spacing the inside test fails, and cutting there loses the part's reconstruction.)
- **A ring inside one part**: at least ``COVERED`` of the disc lies inside the spheres (maximal
  inscribed balls, so inside the shape), as a ring of crowded spheres' does, or the strip between
  two chains along one tube. The weakest of the loop's curve links goes: the most pinched where
  one is pinched under ``PINCH_WEAK`` (legs side by side, linked where they touch), else the one
  whose interpolated spheres the other spheres hold deepest (its removal changes the envelope
  least) less ``FREE_END_COST`` for each of its spheres it would leave with one link (a ring
  broken beside a junction leaves one dangling strand, not two).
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

- **A hole along its own rim** (``_fill_rims``, after each round): the short loop of a hole's
  class is often the sheet's outer rim (a cone's base circle for a hole at its tip), whose fill
  would double the sheet. The loops of the sheets' free sides (the rims, the holes' included)
  are tried as well, shortest first, each filled the same way where its disc stays inside the
  shape and its fill closes an unfilled loop.

- **A ring of sides that nothing fills** (``_cut_sides``, when a round changes nothing else):
  a crumpled sheet inside a thick part, where every fan folds onto the sheet, is broken like a
  ring of curves: one of its sides goes with the triangles that hold it (the least area first),
  where that lowers ``b1`` without splitting a piece, never on a tunnel's loop. A hole whose
  only loop runs through a handle too (handle + hole: a tunnel) is found as that loop's sum with
  the handle's own (``_differences``) and cut the same way.

A cut or broken link lies on an unfilled loop, so it is no bridge: the pieces stay connected
(should several cuts together split a piece, the shortest cut that rejoins it is put back). The
loops are judged again after each round of changes (``ROUNDS``), since a loop is any
representative of its class and the classes change as others are filled or broken.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .cleanup import crossing_pairs, fan, folded_pairs
from .loops import Closing, Loops, all_links, count_pieces, gf2_kernel, pack_bits, rank_without, unfilled_loops
from .skeletal_mesh import face_edges

TUNNEL = 0.03  # share of a loop's disc samples clearly outside the shape for the loop to be a tunnel
CLEAR = 0.3  # spacings (the 8th neighbour's distance): an outside sample this far from the samples is clearly outside
COVERED = 0.8  # share of the disc inside the spheres for the loop to be a ring inside one part
PINCH_CUT = 0.38  # a tunnel's link whose inscribed radius falls under this share of its spheres' is cut
PINCH_WEAK = 0.5  # a ring's link pinched under this goes first (else the one the other spheres hold)
FREE_END_COST = 1.0  # a ring's link scores this much worse per sphere its removal leaves with one link
PROBES = np.array([0.25, 0.5, 0.75])  # where along a link its inscribed radius is read
_TOWARDS = np.array([0.15, 0.35, 0.55, 0.75])  # a disc sample's weight on the centroid
_ALONG = np.array([0.3, 0.7])  # and where between the fan triangle's two corners
DISC_POINTS = np.column_stack(  # barycentric (centroid, first corner, second corner) samples of each fan triangle
    [np.repeat(_TOWARDS, 2), np.outer(1 - _TOWARDS, 1 - _ALONG).ravel(), np.outer(1 - _TOWARDS, _ALONG).ravel()]
)
TUNNEL_SAMPLES = 3  # or this many of them
FILL_FOLD = 60.0  # degrees: a fill folded onto a triangle about a shared side by less doubles the sheet
RING_FOLD = 10.0  # degrees: the same for a ring of triangles' sides inside the spheres
FILL_BULGE = 1.25  # a fill's interpolated radius may exceed the inscribed one by this factor
APEXES = 3  # spheres off a loop tried as its fan's apex
ROUNDS = 4  # judge, change, and judge the new loops again, at most this many times
CUT_TRIES = 64  # sides of a loop tried as its cut (``_cut_sides``), the least area first

PointFunction = Callable[[np.ndarray], np.ndarray]  # (X, 3) points -> (X,) values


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


def _discs(c: np.ndarray, loops: Loops) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Samples of each unfilled loop's disc (the fan from its spheres' centroid): the points
    ``(S, 3)``, each one's loop ``(S,)``, and the centroids ``(b1, 3)``."""
    cyc = loops.cycles
    valid = cyc >= 0
    k = valid.sum(1)
    centroid = (np.where(valid[..., None], c[np.maximum(cyc, 0)], 0.0)).sum(1) / k[:, None]
    loop, j = np.nonzero(valid)
    a = c[cyc[loop, j]]
    b = c[cyc[loop, (j + 1) % k[loop]]]
    w = DISC_POINTS
    pts = w[None, :, :1] * centroid[loop][:, None] + w[None, :, 1:2] * a[:, None] + w[None, :, 2:] * b[:, None]
    return pts.reshape(-1, 3), np.repeat(loop, len(w)), centroid


def _loop_links(loops: Loops) -> tuple[np.ndarray, np.ndarray]:
    """Each loop's links as indices into ``loops.links``: the loop of each ``(T,)`` and the link ``(T,)``."""
    cyc = loops.cycles
    valid = cyc >= 0
    k = valid.sum(1)
    loop, j = np.nonzero(valid)
    a, b = cyc[loop, j], cyc[loop, (j + 1) % k[loop]]
    n = loops.count
    key = np.minimum(a, b) * n + np.maximum(a, b)
    return loop, np.searchsorted(loops.links @ np.array([n, 1]), key)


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


def _fills(c: np.ndarray, loops: Loops, which: np.ndarray, centroid: np.ndarray) -> list[list[np.ndarray]]:
    """The ways to fill each of loops ``which``, the preferred first: the fan ``(k - 2, 3)`` from
    the loop's corner of shortest diagonals, then the fans ``(k, 3)`` from the ``APEXES`` spheres
    off the loop nearest its ``centroid`` (a hole in a curved sheet, a cone's tip, is filled from
    the sphere behind it rather than across it)."""
    out = []
    for i in which:  # a loop over the loops being filled (a few per round)
        cyc = loops.cycle(int(i))
        ring = np.column_stack([cyc, np.roll(cyc, -1)])
        off = np.setdiff1d(np.arange(len(c)), cyc)
        near = off[np.argsort(np.linalg.norm(c[off] - centroid[i], axis=1))[:APEXES]]
        out.append([fan(c, cyc[None]), *(np.column_stack([np.full(len(cyc), v), ring]) for v in near)])
    return out


def _clear_fills(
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


def _folded_on_earlier(c: np.ndarray, f: np.ndarray, fills: list[np.ndarray], fold: np.ndarray) -> np.ndarray:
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


def match_genus(
    centers: np.ndarray,
    radii: np.ndarray,
    edges: np.ndarray,
    faces: np.ndarray,
    inside: PointFunction,
    radius: PointFunction,
    spacing: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The skeletal mesh with its spurious unfilled loops broken or filled (module docstring).

    Args:
        centers: ``(N, 3)`` sphere centers, ``radii`` ``(N,)``, curve ``edges`` ``(E, 2)`` and
            ``faces`` ``(F, 3)`` int, normalized frame.
        inside: ``(X, 3)`` points -> ``(X,)`` bool, inside the shape (``OrientedCloud.inside``).
        radius: ``(X, 3)`` points -> ``(X,)`` the inscribed radius there (``OrientedCloud.radius``:
            the distance to the nearest surface sample).
        spacing: the surface samples' spacing (``OrientedCloud.spacing``).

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
    memo: dict[bytes, tuple[int, float, float]] = {}  # the loops' disc counts (``_disc_counts``)
    for _ in range(ROUNDS):
        loops = unfilled_loops(c, e, f) if loops is None else loops
        if loops.b1 == 0:
            break
        e, f, acted = _round(c, r, e, f, loops, inside, radius, spacing, memo)
        f, rims = _fill_rims(c, r, e, f, inside, radius, spacing, memo)
        after = None  # the loops of the mesh the round leaves, where known
        if not (acted or rims):  # no fill and no link left to break: the rings of sides are cut
            f, acted, after = _cut_sides(c, r, e, f, loops, inside, radius, spacing, memo)
        changed |= acted | rims
        if not (acted or rims):
            break
        loops = after
    if not changed:
        return c, r, np.asarray(edges, np.int64).reshape(-1, 2), np.asarray(faces, np.int64).reshape(-1, 3)
    n = len(c)
    sides = face_edges(f)
    e = e[~np.isin(e @ np.array([n, 1]), sides @ np.array([n, 1]))]
    return c, r, e, f


def _round(
    c: np.ndarray,
    r: np.ndarray,
    e: np.ndarray,
    f: np.ndarray,
    loops: Loops,
    inside: PointFunction,
    radius: PointFunction,
    spacing: float,
    memo: dict[bytes, tuple[int, float, float]],
) -> tuple[np.ndarray, np.ndarray, bool]:
    """One round of ``match_genus``: every unfilled loop of ``loops`` judged and broken, cut or
    filled (``memo``: ``_disc_counts``). Returns the curve edges, the faces and whether anything changed."""
    n = len(c)
    centroid = _discs(c, loops)[2]
    b1 = loops.b1
    total, outside, inner = _disc_counts(c, r, loops, inside, radius, spacing, memo)
    tunnel = (outside >= TUNNEL * total) | (outside >= TUNNEL_SAMPLES)
    ring = ~tunnel & (inner >= COVERED * total)
    sheet = ~tunnel & ~ring

    loop, link = _loop_links(loops)
    links = loops.links
    m = n  # the base of the links' keys
    key = links @ np.array([m, 1])
    is_curve = ~np.isin(key, face_edges(f) @ np.array([m, 1]))
    pinch = _pinch(c, r, links, radius)
    curve = is_curve[link]
    has_curve = np.bincount(loop[curve], minlength=b1) > 0
    # a tunnel's most pinched link, where under PINCH_CUT (parts that touch), is cut
    cut_ok = curve & tunnel[loop] & (pinch[link] < PINCH_CUT)
    cuts = _weakest(loop[cut_ok], link[cut_ok], pinch[link[cut_ok]], b1)
    # a ring's weakest link: the most pinched under PINCH_WEAK, else the one the other spheres
    # cover most, less FREE_END_COST per sphere its removal leaves with one link (a free end)
    spare = _covered_by_others(c, r, links, np.unique(link))
    ends = (np.bincount(links.ravel(), minlength=n)[links] == 2).sum(1)
    held = -spare + FREE_END_COST * ends
    score = np.where(pinch[link] < PINCH_WEAK, pinch[link] - 2.0 - 2 * FREE_END_COST, held[link])
    breakable = curve & ~tunnel[loop]
    breaks = _weakest(loop[breakable], link[breakable], score[breakable], b1)

    # sheets (and rings of triangles' sides only) are filled where no new triangle conflicts with
    # the mesh; a rejected fill is broken as a ring
    fill = np.flatnonzero(sheet | (ring & ~has_curve))
    ways = _fills(c, loops, fill, centroid)
    # every way of every hole judged against the mesh at once; each hole takes its first clear
    # way, and of two taken ways that fold onto each other the later hole's waits for a round
    hole = np.repeat(np.arange(len(fill)), [len(w) for w in ways])
    option = np.concatenate([np.arange(len(w)) for w in ways]) if ways else np.zeros(0, np.int64)
    accepted = np.zeros(b1, dtype=bool)
    if len(hole):
        fold_of = np.where(sheet[fill], FILL_FOLD, RING_FOLD)  # a sheet's hole, or a ring of sides
        ok = _clear_fills(c, r, f, [ways[j][o] for j, o in zip(hole, option, strict=True)], fold_of[hole], radius)
        first = np.full(len(fill), len(option), np.int64)
        np.minimum.at(first, hole[ok], option[ok])
        took = np.flatnonzero(first < len(option))
        chosen = [ways[j][first[j]] for j in took]
        took = took[~_folded_on_earlier(c, f, chosen, fold_of[took])] if len(took) else took
        accepted[fill[took]] = True
        if len(took):
            new = np.concatenate([ways[j][first[j]] for j in took])
            f = np.unique(np.concatenate([f, np.sort(new, axis=1)]), axis=0)
    broken = np.where(tunnel, cuts, breaks)
    broken[accepted] = -1
    drop = np.unique(broken[broken >= 0])
    if len(drop):
        gone = links[drop]
        all_e = all_links(e, f)
        kept = all_e[~np.isin(all_e @ np.array([m, 1]), key[drop])]
        back = _reconnect(n, kept, gone, c)
        if len(back):
            gone = gone[~np.isin(gone @ np.array([m, 1]), back @ np.array([m, 1]))]
        e = e[~np.isin(e @ np.array([m, 1]), gone @ np.array([m, 1]))]
    return e, f, bool(len(drop) or accepted.any())


def _disc_counts(
    c: np.ndarray,
    r: np.ndarray,
    loops: Loops,
    inside: PointFunction,
    radius: PointFunction,
    spacing: float,
    memo: dict[bytes, tuple[int, float, float]],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per loop of ``loops`` ``(b1,)``: its disc's samples, those clearly outside the shape
    (outside the spheres and the surface by more than ``CLEAR`` spacings) and those inside the
    spheres. A loop's counts depend on its spheres only: ``memo`` (its spheres' bytes -> its
    counts) keeps them for the loops found again after a change elsewhere."""
    from scipy.spatial.distance import cdist

    keys = [loops.cycle(i).tobytes() for i in range(loops.b1)]  # a loop over the loops (a few)
    todo = [i for i, k in enumerate(keys) if k not in memo]
    if todo:
        sub = loops.cycles[todo]
        pts, owner, _ = _discs(c, Loops(loops.count, loops.links, loops.pieces, 0, len(todo), loops.closing, sub))
        covered = (cdist(pts, c) < r[None]).any(1)
        out = np.zeros(len(pts), dtype=bool)
        open_ = np.flatnonzero(~covered)
        if len(open_):
            gone = ~inside(pts[open_])
            far = radius(pts[open_[gone]]) > CLEAR * spacing
            out[open_[np.flatnonzero(gone)[far]]] = True
        total = np.bincount(owner, minlength=len(todo))
        outside = np.bincount(owner, weights=out, minlength=len(todo))
        inner = np.bincount(owner, weights=covered, minlength=len(todo))
        memo.update(zip([keys[i] for i in todo], zip(total.tolist(), outside.tolist(), inner.tolist(), strict=True)))
    counts = np.array([memo[k] for k in keys], np.float64).reshape(-1, 3)
    return counts[:, 0].astype(np.int64), counts[:, 1], counts[:, 2]


def _disc_tunnels(
    c: np.ndarray,
    r: np.ndarray,
    loops: Loops,
    inside: PointFunction,
    radius: PointFunction,
    spacing: float,
    memo: dict[bytes, tuple[int, float, float]],
) -> tuple[np.ndarray, np.ndarray]:
    """Per loop of ``loops``: whether its disc passes outside the shape (a tunnel: ``TUNNEL`` of
    its samples or ``TUNNEL_SAMPLES`` of them outside the spheres and the surface by more than
    ``CLEAR`` spacings) ``(b1,)`` bool, and the share of its samples inside the spheres ``(b1,)``
    (``_disc_counts``, its ``memo``)."""
    total, outside, inner = _disc_counts(c, r, loops, inside, radius, spacing, memo)
    share = inner / np.maximum(total, 1)
    return (outside >= TUNNEL * total) | (outside >= TUNNEL_SAMPLES), share


def _fill_rims(
    c: np.ndarray,
    r: np.ndarray,
    e: np.ndarray,
    f: np.ndarray,
    inside: PointFunction,
    radius: PointFunction,
    spacing: float,
    memo: dict[bytes, tuple[int, float, float]],
) -> tuple[np.ndarray, bool]:
    """The holes of the sheets filled along their own rims: the faces ``(F', 3)`` and whether any
    was filled.

    The short loop that ``unfilled_loops`` gives for a hole is any loop of its class, often the
    sheet's outer rim rather than the hole's (a cone's base circle for a hole at its tip), and a
    fan across the outer rim doubles the sheet. Here the loops of the sheets' free sides (sides of
    one face: the rims, a hole's included) are the candidates, shortest first: each whose disc
    stays inside the shape (no tunnel) is filled by its first way (``_fills``) that crosses no
    face, folds onto none by less than ``FILL_FOLD`` degrees and does not bulge out, where the
    fill closes an unfilled loop (``b1`` falls: an outer rim's fill would close a pocket
    instead). The candidates' fills are judged against the faces at once, again after each fill
    taken, and each ``b1`` read off one elimination (``Closing``; ``memo``: ``_disc_counts``)."""
    if not len(f):
        return f, False
    sides, count = np.unique(face_edges(f), axis=0, return_counts=True)
    free = sides[count == 1]
    if len(free) < 3:
        return f, False
    state = Closing(len(c), e, f)
    if state.b1 == 0:  # no unfilled loop for a rim's fill to close
        return f, False
    rims = unfilled_loops(c, free, np.empty((0, 3), np.int64))
    if rims.b1 == 0:
        return f, False
    tunnel, _ = _disc_tunnels(c, r, rims, inside, radius, spacing, memo)
    order = np.argsort((rims.cycles >= 0).sum(1), kind="stable")
    order = order[~tunnel[order]]
    if not len(order):
        return f, False
    centroid = _discs(c, rims)[2]
    ways = _fills(c, rims, order, centroid)
    changed = False
    ok: list[np.ndarray] = []
    for at in range(len(order)):  # a loop over the candidate rims (a few)
        if state.b1 == 0:
            break
        if not ok:  # the rims left judged at once against the faces, again after each fill
            flat = [w for rim in ways[at:] for w in rim]
            clear = _clear_fills(c, r, f, flat, np.full(len(flat), FILL_FOLD), radius)
            ok = np.split(clear, np.cumsum([len(rim) for rim in ways[at:]])[:-1])[::-1]
        clear = ok.pop()
        for w in np.flatnonzero(clear):  # the first clear way that closes a loop
            if state.b1_with(ways[at][w]) < state.b1:
                tried = np.unique(np.concatenate([f, np.sort(ways[at][w], axis=1)]), axis=0)
                f, state, changed, ok = tried, Closing(len(c), e, tried), True, []
                break
    return f, changed


def _cut_sides(
    c: np.ndarray,
    r: np.ndarray,
    e: np.ndarray,
    f: np.ndarray,
    loops: Loops,
    inside: PointFunction,
    radius: PointFunction,
    spacing: float,
    memo: dict[bytes, tuple[int, float, float]],
) -> tuple[np.ndarray, bool, Loops | None]:
    """The unfilled loops that no fill closes and no curve link breaks, cut at one of their
    sides: the faces ``(F', 3)``, whether any was cut and the loops of the mesh left (None
    where no face is left). ``loops``: those of the mesh given (``unfilled_loops``).

    A loop of triangles' sides with no clear fill (every fan folds onto the sheet: a crumpled
    sheet inside a thick part) is broken the way a ring of curves is: one of its sides goes, and
    with it the triangles that hold it (their sides that no other triangle holds go too; a fin
    on the sheet's rim goes with its two free sides). Taken only where that lowers ``b1``
    without splitting a piece or leaving a sphere alone, never on a tunnel's loop
    (``_disc_tunnels``), trying at most ``CUT_TRIES`` of a loop's sides, those whose triangles
    have the least area (the slabs lost) first; where no loop has such a cut, the sums of the
    shortest tunnel loop and the others (``_differences``: the holes behind them) are tried.
    The loops are found again after each cut (a loop over the cuts and a loop's sides tried: a
    few; each judged with numpy; ``memo``: ``_disc_counts``)."""
    changed = False
    while len(f):
        loops = unfilled_loops(c, e, f) if changed else loops
        if loops.b1 == 0:
            break
        tunnel, _ = _disc_tunnels(c, r, loops, inside, radius, spacing, memo)
        cut = _cut_one(c, e, f, [loops.cycle(int(i)) for i in np.flatnonzero(~tunnel)], loops.b1, loops.pieces)
        if cut is None and tunnel.sum() > 1:  # the holes behind the tunnels' loops, only then
            extra = _differences(c, loops, tunnel)
            if extra.b1:
                inner = np.flatnonzero(~_disc_tunnels(c, r, extra, inside, radius, spacing, memo)[0])
                cut = _cut_one(c, e, f, [extra.cycle(int(k)) for k in inner], loops.b1, loops.pieces)
        if cut is None:
            break
        f, changed = cut, True
    return f, changed, loops if len(f) else None


def _cut_one(
    c: np.ndarray, e: np.ndarray, f: np.ndarray, cycles: list[np.ndarray], b1: int, pieces: int
) -> np.ndarray | None:
    """The faces ``(F', 3)`` with the first cut of ``_cut_sides`` found on the loops ``cycles``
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


def _differences(c: np.ndarray, loops: Loops, tunnel: np.ndarray) -> Loops:
    """The loops ``(D, K)`` (padded with -1, in a ``Loops`` of ``loops``' links) of the sums over
    GF(2) of the shortest tunnel loop of ``loops`` (``tunnel`` ``(b1,)``) and each other tunnel
    loop that shares a link with it: a hole's class is often represented by a loop through the
    handle as well (handle + hole), which the tunnel test keeps; its sum with the handle's own
    loop is the hole, a candidate to cut."""
    pick = np.flatnonzero(tunnel)
    loop, link = _loop_links(loops)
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
