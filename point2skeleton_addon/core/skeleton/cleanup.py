"""The clean-up of the power links (``power_links``): the triangles that are no sheet, cross or
lie folded go, small holes of a sheet are filled, shortcut links go, and the pieces of one part
of the input are joined.

- a triangle lower than its spheres (a smallest altitude under ``RIBBON`` times their mean
  radius: three spheres along a tube's axis) is not a sheet, so a tube is a curve and a plate,
  whose triangles are wide and whose spheres are thin, stays a sheet;
- of two triangles that cross or lie folded onto each other, the one with less support goes;
- a loop of a sheet's rim of at most ``HOLE_SIDES`` links is filled;
- a link goes where a shorter path joins its ends or it closes a loop inside one sphere;
- the pieces of one connected part of the samples are joined by their shortest links.

Everything is vectorized over pairs, triangles and loops.
"""

from __future__ import annotations

import numpy as np

from ..geometry.measure import cross3, norm3
from ..surface.samples import component_labels
from .skeletal_mesh import face_edges

RIBBON = 0.5  # a triangle whose smallest altitude is below this many mean radii is not a sheet
FOLD_DEGREES = 60.0  # two triangles sharing a side at a smaller angle about it lie folded onto each other
HOLE_SIDES = 4  # a loop of a sheet's rim with at most this many links is a hole to fill
PLANE_CLEAR = 1e-6  # of the largest coordinate: a corner nearer a triangle's plane may touch it (crossing_pairs)
SLIVER = 0.1  # a triangle lower than this many times a side, over that side, is a sliver there (never folded)


def triangle_altitude(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Smallest altitude ``(F,)`` of triangles with corners ``(F, 3)`` each: twice the area over
    the longest side."""
    area2 = norm3(cross3(b - a, c - a))
    longest = np.max([norm3(b - a), norm3(c - b), norm3(a - c)], axis=0)
    return area2 / np.maximum(longest, 1e-30)


def crossing_pairs(vertices: np.ndarray, faces: np.ndarray, first: int = 0, across: bool = False) -> np.ndarray:
    """Pairs ``(X, 2)`` of triangles ``faces`` ``(F, 3)`` over ``vertices`` ``(V, 3)`` that cross:
    an edge of one passes through the other's interior (Moller-Trumbore). Triangles sharing an
    edge never cross; of two sharing one vertex only the edges away from it are tested.
    ``first``: only pairs with a triangle from this index on (the triangles before it are known
    not to cross each other); ``across``: only pairs of one triangle before ``first`` and one from
    it on (the later ones are not tested against each other). Rows ``(i, j)``, ``i < j``, in the
    order of the later triangle, then of the earlier (of ``i``, then ``j``, without ``first``).

    Only pairs whose bounding boxes overlap are tested, all their edges in one batch: the
    topology stage asks this of a few dozen fills against a sheet of a few hundred triangles,
    a dozen times per skeleton."""
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    if len(f) < 2:
        return np.empty((0, 2), np.int64)
    v = np.asarray(vertices, np.float64)
    tri = v[f]  # (F, 3, 3)
    # each box's corners as two element-wise extremes of the three (a reduction over an axis of three is slower)
    lo = np.minimum(np.minimum(tri[:, 0], tri[:, 1]), tri[:, 2])
    hi = np.maximum(np.maximum(tri[:, 0], tri[:, 1]), tri[:, 2])
    later = np.arange(first, len(f))
    if first:  # each later triangle with the ones before it (across) or with every earlier one
        width = first if across else len(f)
        overlap = _boxes_overlap(lo[first:], hi[first:], lo[:width], hi[:width])
        if not across:
            overlap &= np.arange(width)[None] < later[:, None]
        j, i = np.nonzero(overlap)
        j = later[j]
    else:
        overlap = _boxes_overlap(lo, hi, lo, hi)
        i, j = np.nonzero(np.triu(overlap, 1))
    on_i, on_j = _shared_corners(f[i], f[j])  # (P, 3): corners shared with the other triangle
    keep = on_i[:, 0].astype(np.int8) + on_i[:, 1] + on_i[:, 2] <= 1  # share a side (two corners): never cross
    i, j, on_i, on_j = i[keep], j[keep], on_i[keep], on_j[keep]
    # a pair where the corners of one not shared with the other lie clearly on one side of the
    # other's plane cannot cross (that one meets the plane at the shared corner at most)
    normal = cross3(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # (F, 3)
    level = np.einsum("fd,fd->f", normal, tri[:, 0])
    clear = PLANE_CLEAR * float(np.abs(v).max(initial=0.0)) * norm3(normal)  # (F,): a length times |normal|
    apart = _one_side(tri[i], on_i, normal[j], level[j], clear[j]) | _one_side(
        tri[j], on_j, normal[i], level[i], clear[i]
    )
    i, j, on_i, on_j = i[~apart], j[~apart], on_i[~apart], on_j[~apart]
    # every edge of either triangle not through a shared corner (which lies in the other's plane)
    side = np.array([[0, 1], [1, 2], [2, 0]])
    on = np.concatenate([on_i, on_j], 1)  # (P, 6): the corners of i, then those of j
    away = ~(on[:, np.r_[side[:, 0], side[:, 0] + 3]] | on[:, np.r_[side[:, 1], side[:, 1] + 3]])
    pair, edge = np.nonzero(away)  # (T,): the pair and which of its 6 edges
    mine, other = np.where(edge < 3, i[pair], j[pair]), np.where(edge < 3, j[pair], i[pair])
    corner = side[edge % 3]
    hits = _segment_hits_triangle(tri[mine, corner[:, 0]], tri[mine, corner[:, 1]], tri[other])
    hit = np.zeros(len(i), dtype=bool)
    hit[pair[hits]] = True
    return np.column_stack([i[hit], j[hit]])


def _one_side(
    corners: np.ndarray, shared: np.ndarray, normal: np.ndarray, level: np.ndarray, clear: np.ndarray
) -> np.ndarray:
    """``(P,)`` bool: the corners ``(P, 3, 3)`` of triangles, less those ``shared`` ``(P, 3)``
    with the other triangle of their pair, all lie more than ``clear`` ``(P,)`` (a length times
    ``|normal|``) on one side of the other's plane ``x . normal = level`` (``(P, 3)``, ``(P,)``)."""
    side = np.einsum("pkd,pd->pk", corners, normal) - level[:, None]  # (P, 3), times |normal|
    above = (side > clear[:, None]) | shared
    below = (side < -clear[:, None]) | shared
    return (above[:, 0] & above[:, 1] & above[:, 2]) | (below[:, 0] & below[:, 1] & below[:, 2])


def _shared_corners(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(P, 3)`` bool each: which corners of triangles ``a`` ``(P, 3)`` are corners of ``b``
    ``(P, 3)``, and which of ``b`` are of ``a``; column by column (a reduction over an axis of
    three costs more than the nine comparisons)."""
    eq = [[a[:, x] == b[:, y] for y in range(3)] for x in range(3)]  # eq[x][y]: corner x of a is corner y of b
    on_a = np.column_stack([eq[x][0] | eq[x][1] | eq[x][2] for x in range(3)])
    on_b = np.column_stack([eq[0][y] | eq[1][y] | eq[2][y] for y in range(3)])
    return on_a, on_b


def _boxes_overlap(lo_a: np.ndarray, hi_a: np.ndarray, lo_b: np.ndarray, hi_b: np.ndarray) -> np.ndarray:
    """``(A, B)`` bool: the boxes ``lo_a``, ``hi_a`` ``(A, 3)`` and ``lo_b``, ``hi_b`` ``(B, 3)`` overlap."""
    out = np.ones((len(lo_a), len(lo_b)), dtype=bool)
    for axis in range(3):
        out &= (lo_a[:, axis, None] <= hi_b[None, :, axis]) & (lo_b[None, :, axis] <= hi_a[:, axis, None])
    return out


def _segment_hits_triangle(p: np.ndarray, q: np.ndarray, tri: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    """``(S,)`` bool: segment ``p``-``q`` ``(S, 3)`` passes through the interior of ``tri`` ``(S, 3, 3)``.
    On coordinate rows ``(3, S)``: every product and sum below is a whole row at a time."""
    p, q, a = p.T, q.T, tri[:, 0].T
    d, e1, e2, s = q - p, tri[:, 1].T - a, tri[:, 2].T - a, p - a

    def cross(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.stack([x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]])

    def dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]

    h = cross(d, e2)
    det = dot(e1, h)
    ok = np.abs(det) > eps * np.sqrt(dot(d, d)) * np.sqrt(dot(e1, e1)) * np.sqrt(dot(e2, e2))
    inv = 1.0 / np.where(ok, det, 1.0)
    u = dot(s, h) * inv
    qv = cross(s, e1)
    w = dot(d, qv) * inv
    t = dot(e2, qv) * inv
    return ok & (u > eps) & (w > eps) & (u + w < 1 - eps) & (t > eps) & (t < 1 - eps)


def folded_pairs(vertices: np.ndarray, faces: np.ndarray, max_degrees: float = FOLD_DEGREES) -> np.ndarray:
    """Pairs ``(X, 2)`` of triangles ``faces`` ``(F, 3)`` over ``vertices`` ``(V, 3)`` that share
    a side and lie folded onto each other: their angle about that side (180 degrees where one
    continues the other's sheet) is below ``max_degrees``, so one covers part of the other,
    which ``crossing_pairs`` does not see (triangles sharing a side never cross)."""
    f = np.sort(np.asarray(faces, np.int64).reshape(-1, 3), axis=1)
    v = np.asarray(vertices, np.float64)
    sides = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [0, 2]]])
    third = np.concatenate([f[:, 2], f[:, 0], f[:, 1]])
    owner = np.tile(np.arange(len(f)), 3)
    key = sides[:, 0] * len(v) + sides[:, 1]
    order = np.argsort(key, kind="stable")
    key, sides, third, owner = key[order], sides[order], third[order], owner[order]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])  # the runs of one side (key is sorted)
    most = int(np.diff(np.r_[starts, len(key)]).max(initial=1))  # triangles on one side, at most
    same = [np.flatnonzero(key[gap:] == key[:-gap]) for gap in range(1, most)]  # each pair of them
    i = np.concatenate([np.zeros(0, np.int64), *same])
    j = i + np.concatenate([np.zeros(0, np.int64), *(np.full(len(k), gap) for gap, k in enumerate(same, 1))])
    # on coordinate rows (3, X): each product and sum a whole row at a time, in np.linalg.norm's order
    a, b = v[sides[i, 0]].T, v[sides[i, 1]].T
    side = b - a
    length = np.sqrt(side[0] * side[0] + side[1] * side[1] + side[2] * side[2])
    axis = side / np.maximum(length, 1e-30)

    def across(x: np.ndarray) -> np.ndarray:
        d = v[x].T - a
        return d - (d[0] * axis[0] + d[1] * axis[1] + d[2] * axis[2]) * axis

    ui, uj = across(third[i]), across(third[j])
    hi = np.sqrt(ui[0] * ui[0] + ui[1] * ui[1] + ui[2] * ui[2])
    hj = np.sqrt(uj[0] * uj[0] + uj[1] * uj[1] + uj[2] * uj[2])
    # a sliver (its third corner within SLIVER sides of the side's line) covers next to nothing
    tall = (hi > SLIVER * length) & (hj > SLIVER * length)
    cos = ui[0] * uj[0] + ui[1] * uj[1] + ui[2] * uj[2]
    folded = tall & (cos > np.cos(np.radians(max_degrees)) * hi * hj)
    return np.column_stack([owner[i][folded], owner[j][folded]])


def _conflicts(c: np.ndarray, faces: np.ndarray, first: int = 0) -> np.ndarray:
    """Pairs ``(X, 2)`` of triangles that cannot both stay: they cross or lie folded (``first``:
    only pairs with a triangle from this index on, as in ``crossing_pairs``)."""
    folded = folded_pairs(c, faces).reshape(-1, 2)
    folded = folded[folded.max(1, initial=0) >= first] if first else folded
    return np.concatenate([crossing_pairs(c, faces, first).reshape(-1, 2), folded])


def _winners(conflicts: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """``(F,)`` bool: the triangles kept where ``conflicts`` ``(X, 2)`` pairs cannot both stay,
    the stronger first (lower ``rank`` ``(F,)``): in rounds, a triangle without a stronger
    undecided rival stays and its rivals go (the greedy by strength, a round per step of a
    chain of rivals)."""
    alive = np.ones(len(rank), dtype=bool)
    kept = np.zeros(len(rank), dtype=bool)
    x = np.asarray(conflicts, np.int64).reshape(-1, 2)
    while True:
        x = x[alive[x[:, 0]] & alive[x[:, 1]] & ~kept[x[:, 0]] & ~kept[x[:, 1]]]
        if len(x) == 0:
            break
        weak = np.where(rank[x[:, 0]] < rank[x[:, 1]], x[:, 1], x[:, 0])
        beaten = np.zeros(len(rank), dtype=bool)
        beaten[weak] = True
        win = alive & ~kept & ~beaten
        kept |= win
        lose = np.concatenate([x[win[x[:, 0]], 1], x[win[x[:, 1]], 0]])
        alive[lose] = False
    return alive


def _support_rank(support: np.ndarray) -> np.ndarray:
    """``(F,)`` each triangle's rank by ``support`` ``(F,)``, 0 the strongest (ties: the earlier)."""
    rank = np.empty(len(support), np.int64)
    rank[np.lexsort((np.arange(len(support)), -np.asarray(support)))] = np.arange(len(support))
    return rank


def drop_ribbons_and_conflicts(c, r, faces, support):
    """Without the ribbons (triangles lower than ``RIBBON`` mean radii) and, of triangles that
    cross or lie folded onto each other, the weaker (less support; ties: the later)."""
    if len(faces) == 0:
        return faces, support
    alt = triangle_altitude(c[faces[:, 0]], c[faces[:, 1]], c[faces[:, 2]])
    sheet = alt >= RIBBON * r[faces].mean(1)
    faces, support = faces[sheet], support[sheet]
    keep = _winners(_conflicts(c, faces), _support_rank(support))
    return faces[keep], support[keep]


def fill_small_holes(c: np.ndarray, edges: np.ndarray, faces: np.ndarray, support: np.ndarray) -> np.ndarray:
    """The faces ``(F, 3)`` plus the triangles that close a sheet's small holes: a loop of 3 to
    ``HOLE_SIDES`` links without a chord, each a side of one triangle only (a sheet's rim) but
    one, which may be a curve link ``edges`` ``(E, 2)`` (two close spheres of the sheet),
    filled by the fan of triangles from the corner whose diagonals are shortest (so a sliver
    between two close spheres, which the ribbon test dropped, is closed too). A fill stays
    where it neither crosses nor folds onto a triangle (so a rim around a patch of triangles is
    not covered twice) or a stronger fill; a tube, whose links are all curves, gets none.
    ``support`` ``(F,)`` ranks the faces (a fill ranks below them all)."""
    f = np.sort(np.asarray(faces, np.int64).reshape(-1, 3), axis=1)
    n = len(c)
    if len(f) < 2:
        return f
    sides, count = np.unique(face_edges(f), axis=0, return_counts=True)
    rim = sides[count == 1]
    curve = minus(np.sort(np.asarray(edges, np.int64).reshape(-1, 2), axis=1), sides)
    on = np.unique(rim)  # the rim's spheres, numbered 0.. for the loop search
    local = np.full(n, -1, np.int64)
    local[on] = np.arange(len(on))
    curve = curve[(local[curve] >= 0).all(1)]
    is_rim = np.zeros((len(on), len(on)), dtype=bool)
    is_rim[local[rim[:, 0]], local[rim[:, 1]]] = is_rim[local[rim[:, 1]], local[rim[:, 0]]] = True
    adj = is_rim.copy()
    adj[local[curve[:, 0]], local[curve[:, 1]]] = adj[local[curve[:, 1]], local[curve[:, 0]]] = True
    fills = [np.empty((0, 3), np.int64)]
    for sides_ in range(3, HOLE_SIDES + 1):
        loops = chordless_loops(adj, sides_)
        loops = loops[is_rim[loops, np.roll(loops, -1, axis=1)].sum(1) >= sides_ - 1]
        fills.append(on[fan(c[on], loops)])
    fills = np.sort(np.concatenate(fills), axis=1)
    fills = np.unique(fills.reshape(-1, 3), axis=0)
    key = np.array([n * n, n, 1])
    fills = fills[~np.isin(fills @ key, f @ key)]
    area2 = norm3(cross3(c[fills[:, 1]] - c[fills[:, 0]], c[fills[:, 2]] - c[fills[:, 0]]))
    fills = fills[area2 > 1e-12]
    if len(fills) == 0:
        return f
    both = np.concatenate([f, fills])
    rank = np.concatenate([_support_rank(support), len(f) + np.arange(len(fills))])
    return both[_winners(_conflicts(c, both, len(f)), rank)]  # the faces, free of conflicts already, all stay


def chordless_loops(adj: np.ndarray, k: int) -> np.ndarray:
    """The loops of ``k`` nodes ``(L, k)`` of a graph ``adj`` ``(n, n)`` bool without a chord
    (a link between two nodes not next to each other on the loop), in loop order, each once:
    its smallest node first, its second node below its last. Found by walks from each node
    through larger nodes, a node linked to an earlier one of the walk ending it."""
    n = len(adj)
    if n == 0 or k < 3:
        return np.empty((0, max(k, 0)), np.int64)
    most = max(int(adj.sum(1).max()), 1)
    order = np.argsort(~adj, axis=1, kind="stable")[:, :most]
    nbr = np.where(np.take_along_axis(adj, order, axis=1), order, -1)  # (n, most), -1: none
    walks = np.arange(n, dtype=np.int64)[:, None]
    for step in range(1, k):
        nxt = nbr[walks[:, -1]].ravel()
        walks = np.repeat(walks, most, axis=0)
        ok = nxt > walks[:, 0]
        ok[ok] = ~(walks[ok] == nxt[ok, None]).any(1)
        if step >= 2:  # no chord to an earlier node (the first one closes the loop at the end)
            earlier = walks[:, 1 : step - 1] if step == k - 1 else walks[:, : step - 1]
            ok[ok] = ~adj[earlier[ok], nxt[ok, None]].any(1)
        walks = np.column_stack([walks[ok], nxt[ok]])
    closed = adj[walks[:, -1], walks[:, 0]] & (walks[:, 1] < walks[:, -1])
    if k == 3:
        return walks[closed]
    return walks[closed & ~adj[walks[:, :1], walks[:, 2:-1]].any(1)]  # no chord from the first node


def fan(c: np.ndarray, loops: np.ndarray) -> np.ndarray:
    """Triangles ``(L (k - 2), 3)`` filling loops ``(L, k)`` of points ``c`` ``(n, 3)``: for
    each, the fan from the corner whose diagonals are shortest in all."""
    count, k = loops.shape
    if count == 0:
        return np.empty((0, 3), np.int64)
    start = np.arange(k)[:, None]
    far = (start + np.arange(2, k - 1)[None]) % k  # (k, k - 3): the diagonals' far ends from each corner
    length = norm3(c[loops[:, :, None]] - c[loops[:, far]]).sum(-1)  # (L, k)
    best = np.argmin(length, axis=1) if k > 3 else np.zeros(count, np.int64)
    i = np.arange(1, k - 1)

    def corner(offset: np.ndarray) -> np.ndarray:
        return np.take_along_axis(loops, (best[:, None] + offset) % k, axis=1)

    apex = np.repeat(corner(np.zeros(1, np.int64)), k - 2, axis=1)
    return np.stack([apex, corner(i), corner(i + 1)], -1).reshape(-1, 3)


def drop_shortcuts(c: np.ndarray, r: np.ndarray, edges: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Curve links ``(E', 2)`` of spheres ``c`` ``(N, 3)``, ``r`` ``(N,)`` without shortcuts: a
    link goes when a path of two or three links, each shorter than it, joins its ends (the small
    loops that neighbouring spheres along a tube's axis make; a face's sides stay), or when it
    closes a loop inside one sphere (``_loops_in_a_sphere``). A link's shorter path always
    survives, so the pieces stay connected; a true loop (a torus, a handle) has no shorter path
    and leaves every sphere, and stays."""
    e = np.asarray(edges, np.int64).reshape(-1, 2)
    if len(e) < 3:
        return e
    n = len(c)
    d = norm3(c[:, None] - c[None])
    adj = np.zeros((n, n), dtype=bool)
    adj[e[:, 0], e[:, 1]] = adj[e[:, 1], e[:, 0]] = True
    length = d[e[:, 0], e[:, 1]][:, None]
    from_i = adj[e[:, 0]] & (d[e[:, 0]] < length)  # (E, N): links from one end shorter than link e
    from_j = adj[e[:, 1]] & (d[e[:, 1]] < length)
    two_hops = (from_i & from_j).any(1)
    # three hops i-a-b-j: each (link, a) continued along every link of a, then checked at b
    src = np.concatenate([e[:, 0], e[:, 1]])
    order = np.argsort(src, kind="stable")
    dst, start = np.concatenate([e[:, 1], e[:, 0]])[order], np.searchsorted(src[order], np.arange(n))
    link, a = np.nonzero(from_i)
    deg = np.bincount(src, minlength=n)[a]
    link, a = np.repeat(link, deg), np.repeat(a, deg)
    b = dst[start[a] + np.arange(len(a)) - np.repeat(np.cumsum(deg) - deg, deg)]
    ok = (d[a, b] < length[link, 0]) & from_j[link, b]
    three_hops = np.zeros(len(e), dtype=bool)
    three_hops[link[ok]] = True
    sides = face_edges(faces)
    protected = np.isin(e[:, 0] * n + e[:, 1], sides @ np.array([n, 1]))
    return e[protected | ~(two_hops | three_hops | _loops_in_a_sphere(r, d, e, sides))]


def _loops_in_a_sphere(r: np.ndarray, d: np.ndarray, edges: np.ndarray, sides: np.ndarray) -> np.ndarray:
    """``(E,)`` bool: the links ``edges`` ``(E, 2)`` (sorted pairs) of spheres of radii ``r``
    ``(N,)`` (center distances ``d`` ``(N, N)``) that close a loop lying inside one sphere: a
    path of links or faces' ``sides`` ``(S, 2)``, each shorter than the link, joins its ends
    through centers inside the larger end's sphere (ties in length: the later link is the
    longer). The loop then lies in that ball (it is
    convex), which is inside the shape: it encloses no hole of it. Such loops are the
    sampling's, where spheres sit closer together than the surface samples (their power cells,
    slices of a tube thinner than the sample spacing and tilted by centers slightly off the
    axis, meet in rings). Each such link is the longest of a loop, so no minimum spanning tree
    holds it: dropping them all keeps every piece connected. A true loop (a handle) leaves
    every sphere. Found as the connected parts of one graph of all the tested links' balls
    (node ``k N + v``: sphere ``v`` in link ``k``'s ball)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(r)
    length = d[edges[:, 0], edges[:, 1]]
    center = np.where(r[edges[:, 0]] >= r[edges[:, 1]], edges[:, 0], edges[:, 1])
    todo = np.flatnonzero(length < r[center])
    out = np.zeros(len(edges), dtype=bool)
    if not len(todo):
        return out
    key = np.unique(np.concatenate([edges, sides.reshape(-1, 2)]) @ np.array([n, 1]))
    links = np.column_stack(np.divmod(key, n))
    # shorter: lower in the order by length, ties by index (a strict order: one minimum spanning tree)
    rank = np.empty(len(links), np.int64)
    rank[np.lexsort((np.arange(len(links)), d[links[:, 0], links[:, 1]]))] = np.arange(len(links))
    own = rank[np.searchsorted(key, edges[todo, 0] * n + edges[todo, 1])]
    ball = d[center[todo]] < r[center[todo], None]  # (K, N): the spheres inside each tested link's ball
    k, j = np.nonzero((rank[None] < own[:, None]) & ball[:, links[:, 0]] & ball[:, links[:, 1]])
    size = len(todo) * n
    graph = coo_matrix((np.ones(len(k), np.int8), (k * n + links[j, 0], k * n + links[j, 1])), shape=(size, size))
    label = connected_components(graph, directed=False)[1]
    base = np.arange(len(todo)) * n
    out[todo] = label[base + edges[todo, 0]] == label[base + edges[todo, 1]]
    return out


def join_pieces(c, r, edges, faces, part_of_sample, label, used) -> np.ndarray:
    """Edges plus, within each connected part of the surface samples (``part_of_sample``
    ``(M,)``, ``part_labels``), the shortest link (gap between sphere surfaces) between the pieces
    of the skeleton, along a spanning tree."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import minimum_spanning_tree

    # Each used sphere belongs to the part most of its cell's samples are on.
    n = len(c)
    votes = np.zeros((n, part_of_sample.max() + 1), np.int64)
    np.add.at(votes, (label, part_of_sample), 1)
    part = votes.argmax(1)
    used_idx = np.flatnonzero(used)
    pieces = component_labels(n, np.concatenate([edges.reshape(-1, 2), face_edges(faces)]))[used_idx]
    if len(np.unique(pieces)) <= 1:
        return edges
    gap = norm3(c[used_idx][:, None] - c[used_idx][None]) - r[used_idx][:, None] - r[used_idx][None]
    gap[(pieces[:, None] == pieces[None]) | (part[used_idx][:, None] != part[used_idx][None])] = np.inf
    # The shortest link between every two pieces of one part, then a minimum spanning tree.
    flat = np.argsort(gap, axis=None)
    flat = flat[np.isfinite(gap.ravel()[flat])]
    a, b = np.unravel_index(flat, gap.shape)
    pa, pb = pieces[a], pieces[b]
    k = int(pieces.max()) + 1
    key = np.minimum(pa, pb) * k + np.maximum(pa, pb)
    keys, first = np.unique(key, return_index=True)
    joins = np.empty((0, 2), np.int64)
    if len(keys):  # (none where every piece is a part of its own)
        weight = gap.ravel()[flat[first]]
        # shifted positive (a gap is negative where spheres overlap; a zero weight would be no edge)
        graph = csr_matrix((weight - weight.min() + 1.0, (keys // k, keys % k)), shape=(k, k))
        tree = minimum_spanning_tree(graph).tocoo()
        pick = first[np.searchsorted(keys, tree.row.astype(np.int64) * k + tree.col)]
        joins = np.column_stack([used_idx[a[pick]], used_idx[b[pick]]])
    extra = np.sort(joins.astype(np.int64).reshape(-1, 2), axis=1)
    return np.unique(np.concatenate([edges.reshape(-1, 2), extra]), axis=0)


def minus(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rows of sorted pairs ``a`` not in ``b``."""
    if len(a) == 0 or len(b) == 0:
        return a.reshape(-1, 2)
    n = int(max(a.max(), b.max())) + 1
    return a[~np.isin(a[:, 0] * n + a[:, 1], b[:, 0] * n + b[:, 1])]
