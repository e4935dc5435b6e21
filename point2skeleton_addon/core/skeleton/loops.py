"""The loops of a skeletal mesh that no triangles fill: its first Betti number over GF(2) and a
short loop for each.

A skeletal mesh is a complex of spheres (vertices), links (curve edges and the triangles' sides)
and triangles. Its independent loops number ``E - V + C`` (links, vertices, connected pieces);
the triangles fill ``rank(boundary)`` of them, the rank over GF(2) of the triangles' boundaries
(each a set of three links). The rest, ``b1 = (E - V + C) - rank``, are the unfilled loops: holes
in the sheets and rings of curves. A skeletal mesh has the topology of its shape when ``b1`` is
the shape's genus (0 for a character, 1 for a mug).

The rank is taken on the spanning tree's coordinates: with a minimum spanning tree of the links
by length, every loop is the sum of the fundamental loops of the links it holds outside the tree,
so a triangle's boundary is a row over those ``E - V + C`` links only, bit-packed into uint64
words and reduced by Gaussian elimination (each row one integer of that many bits, reduced by
the rows kept before it). A row's pivot is its longest link outside the tree; the links that are no row's pivot
each close one unfilled loop, made of that link and the tree's path between its ends, every link
of which is shorter than it: a short loop for each independent hole.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .skeletal_mesh import face_edges

WORD = 64  # bits in a packed row's word


def all_links(edges: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The distinct links ``(L, 2)`` int64, sorted pairs in lexicographic order: the curve
    ``edges`` ``(E, 2)`` and the sides of the ``faces`` ``(F, 3)``."""
    e = np.concatenate([np.sort(np.asarray(edges, np.int64).reshape(-1, 2), axis=1), face_edges(faces.reshape(-1, 3))])
    if not len(e):
        return e.reshape(0, 2)
    m = int(e.max()) + 1
    key = np.unique(e[:, 0] * m + e[:, 1])  # one integer per pair, in the pairs' lexicographic order
    return np.column_stack([key // m, key % m])


def unique_triangles(triangles: np.ndarray, n: int) -> np.ndarray:
    """The distinct rows ``(T', 3)`` int64 of ``triangles`` ``(T, 3)`` over spheres ``0..n-1``
    in lexicographic order, as ``np.unique(triangles, axis=0)`` gives them, through one integer
    per row."""
    t = np.asarray(triangles, np.int64).reshape(-1, 3)
    key = np.unique((t[:, 0] * n + t[:, 1]) * n + t[:, 2])
    return np.column_stack([key // (n * n), key // n % n, key % n])


def pack_bits(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """The GF(2) matrix of ``shape`` ``(R, K)`` with a one at each ``(rows[i], cols[i])``, a pair
    given twice cancelling, as ``(R, ceil(K / 64))`` uint64 words (column ``k``: bit ``k % 64``
    of word ``k // 64``)."""
    out = np.zeros((shape[0], max(1, -(-shape[1] // WORD))), np.uint64)
    r, c = np.asarray(rows, np.int64).ravel(), np.asarray(cols, np.int64).ravel()
    np.bitwise_xor.at(out, (r, c // WORD), np.left_shift(np.uint64(1), (c % WORD).astype(np.uint64)))
    return out


def _reduce_into(row: int, lead: dict[int, int]) -> bool:
    """Reduce ``row`` (a Python integer, bit ``k``: column ``k``) by the kept rows ``lead``
    (pivot column -> the kept row whose highest column it is) and keep it where something is
    left: the one step of every elimination over GF(2) here. Whether it was kept."""
    while row:
        top = row.bit_length() - 1
        if top not in lead:
            lead[top] = row
            return True
        row ^= lead[top]
    return False


def gf2_pivots(packed: np.ndarray, columns: int | None = None) -> np.ndarray:
    """The pivot columns ``(rank,)`` int64 of a GF(2) matrix of bit-packed rows ``(R, W)``
    uint64 (``pack_bits``) with ``columns`` columns (default all the words' bits): the highest
    column of each row of an echelon form (the set of the highest columns of the row space's
    vectors, whichever the elimination); their count is the rank. Each row, as one Python
    integer (bit ``k``: column ``k``), is reduced by the rows kept before it, highest column
    first, and kept where something is left, its highest column a pivot: a loop over the rows
    and their reductions, each one XOR of a few hundred bits."""
    return _pivots(_packed_rows(packed, columns))


def _packed_rows(packed: np.ndarray, columns: int | None) -> list[int]:
    """The rows ``(R, W)`` uint64 of ``pack_bits`` as Python integers (bit ``k``: column ``k``),
    cut to ``columns`` columns (default all the words' bits)."""
    m = np.ascontiguousarray(packed, dtype="<u8").reshape(len(packed), -1)
    mask = (1 << (m.shape[1] * WORD if columns is None else columns)) - 1
    return [int.from_bytes(words.tobytes(), "little") & mask for words in m]


def side_rows(columns: np.ndarray) -> list[int]:
    """The GF(2) rows of triangles' boundaries, each a Python integer (bit ``k``: column ``k``),
    from the columns ``(F, 3)`` int of each triangle's three sides (-1: a side with no column,
    no bit; a column given twice cancels): the rows of ``pack_bits`` for three ones a row, made
    without the packing."""
    c = np.asarray(columns, np.int64).reshape(-1, 3)
    if not len(c):
        return []
    bit = [1 << k for k in range(int(c.max()) + 1)] + [0]  # bit[-1]: a side with no column
    return [bit[a] ^ bit[b] ^ bit[d] for a, b, d in c.tolist()]  # a loop over the triangles


def _pivots(rows: list[int]) -> np.ndarray:
    """The pivot columns ``(rank,)`` int64 of the GF(2) rows ``rows`` (Python integers), each
    reduced by the rows kept before it (``gf2_pivots``)."""
    lead: dict[int, int] = {}  # pivot column -> the kept row whose highest column it is
    for row in rows:  # a loop over the rows of the elimination
        _reduce_into(row, lead)
    return np.array(sorted(lead), np.int64)


def gf2_kernel(packed: np.ndarray, columns: int | None = None) -> tuple[int, list[int]]:
    """The rank over GF(2) of bit-packed rows ``(R, W)`` uint64 (``pack_bits``) with ``columns``
    columns, and a basis of the rows' dependencies: each a Python integer whose bit ``i`` says
    row ``i`` is in a set of rows summing to zero (``R - rank`` of them). With it the rank of any
    subset of the rows follows without a new elimination (``rank_without``). The elimination of
    ``gf2_pivots``, each row carrying the set of rows it is the sum of."""
    return kernel_of(_packed_rows(packed, columns))


def kernel_of(rows: list[int]) -> tuple[int, list[int]]:
    """``gf2_kernel`` of the GF(2) rows ``rows`` (Python integers, bit ``k``: column ``k``;
    ``side_rows``)."""
    lead: dict[int, tuple[int, int]] = {}  # pivot column -> the kept row and the rows it sums
    kernel: list[int] = []
    for i, start in enumerate(rows):  # a loop over the rows of the elimination
        row, rows_in = start, 1 << i
        while row:
            top = row.bit_length() - 1
            if top not in lead:
                lead[top] = (row, rows_in)
                break
            kept, sums = lead[top]
            row, rows_in = row ^ kept, rows_in ^ sums
        if not row:
            kernel.append(rows_in)
    return len(lead), kernel


def rank_without(rank: int, kernel: list[int], removed: np.ndarray) -> int:
    """The rank over GF(2) of a matrix's rows less the distinct rows ``removed`` ``(S,)``, from
    its ``rank`` and dependencies ``kernel`` (``gf2_kernel``): ``rank - S + rank(K_S)``, ``K_S``
    the dependencies restricted to the removed rows (those that vanish keep holding among the
    rows left)."""
    if not kernel:
        return rank - len(removed)
    mask = 0
    for i in removed.tolist():  # a loop over the removed rows (a few)
        mask |= 1 << i
    lead: dict[int, int] = {}
    for dep in kernel:  # a loop over the dependencies (a few)
        _reduce_into(dep & mask, lead)
    return rank - len(removed) + len(lead)


def gf2_rank(packed: np.ndarray) -> int:
    """The rank over GF(2) of a matrix of bit-packed rows ``(R, W)`` uint64 (``gf2_pivots``)."""
    return len(gf2_pivots(packed))


@dataclass
class Loops:
    """The loops of a skeletal mesh of ``count`` spheres: ``links`` ``(L, 2)`` (``all_links``),
    ``pieces`` (connected, isolated spheres included), ``independent`` (``E - V + C``), ``b1``
    (those no triangles fill) and, for each unfilled one, its closing link ``closing`` ``(b1,)``
    (an index into ``links``) and its spheres in loop order ``cycles`` ``(b1, K)``, padded with
    -1 (the closing link joins the last sphere to the first)."""

    count: int
    links: np.ndarray
    pieces: int
    independent: int
    b1: int
    closing: np.ndarray
    cycles: np.ndarray

    def cycle(self, i: int) -> np.ndarray:
        """The spheres ``(k,)`` of unfilled loop ``i``, in order."""
        c = self.cycles[i]
        return c[c >= 0]


def spanning_tree(count: int, links: np.ndarray, weight: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A minimum spanning forest of ``count`` spheres linked by ``links`` ``(L, 2)`` with
    ``weight`` ``(L,)`` (a length): which links are in it ``(L,)`` bool, each sphere's parent
    ``(count,)`` (-1 at a piece's root) and its depth ``(count,)`` (0 at a root)."""
    from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree

    n = count
    if not len(links):
        return np.zeros(0, dtype=bool), np.full(n, -1, np.int64), np.zeros(n, np.int64)
    w = np.asarray(weight, np.float64)
    w = w - w.min() + 1.0  # positive (a zero weight would be no edge), the same order
    graph = _graph(n, links, w)
    tree = minimum_spanning_tree(graph)
    rows = np.repeat(np.arange(n), np.diff(tree.indptr))
    pairs = np.sort(np.column_stack([rows, tree.indices]).astype(np.int64), axis=1)
    in_tree = np.isin(links @ np.array([n, 1]), pairs @ np.array([n, 1]))
    # one breadth-first walk from a node joined to every piece's root (its first sphere; the
    # tree's pieces are the links')
    label = connected_components(graph, directed=False)[1]
    roots = np.unique(label, return_index=True)[1]
    both = np.concatenate([pairs, np.column_stack([np.full(len(roots), n), roots])])
    walk = _graph(n + 1, both, np.ones(len(both)))
    pred = breadth_first_order(walk, n, directed=False)[1]
    parent = np.asarray(pred[:n], np.int64)
    parent[(parent == n) | (parent < 0)] = -1
    # depths by pointer jumping: ``depth[v]`` spheres from ``v`` up to ``up[v]``, each step
    # doubling the reach (a loop over log2 of the tree's height, vectorized over the spheres)
    up = np.where(parent < 0, np.arange(n), parent)
    depth = (parent >= 0).astype(np.int64)
    while True:
        nxt = up[up]
        if np.array_equal(nxt, up):
            break
        depth = depth + depth[up]
        up = nxt
    return in_tree, parent, depth


def _lifts(parent: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """``(B, n)``: row ``b`` the ``2**b``-th ancestor of each sphere in the tree of ``parent``
    ``(n,)`` (a root its own), ``2**B`` above the tree's height (``depth`` ``(n,)``)."""
    n = len(parent)
    table = [np.where(parent < 0, np.arange(n), parent)]
    for _ in range(int(depth.max(initial=0)).bit_length()):  # a loop over log2 of the height
        table.append(table[-1][table[-1]])
    return np.array(table)


def _climb(lifts: np.ndarray, node: np.ndarray, up: np.ndarray) -> np.ndarray:
    """The ancestors ``up`` steps above ``node`` (arrays of one shape; ``lifts``: ``_lifts``),
    one jump per bit of ``up``."""
    out = node
    for b in range(len(lifts)):  # a loop over the bits (log2 of the height)
        out = np.where((up >> b) & 1 == 1, lifts[b][out], out)
    return out


def unfilled_loops(
    centers: np.ndarray, edges: np.ndarray, faces: np.ndarray, weight: np.ndarray | None = None
) -> Loops:
    """The first Betti number over GF(2) of a skeletal mesh with sphere ``centers`` ``(N, 3)``,
    curve ``edges`` ``(E, 2)`` and ``faces`` ``(F, 3)``, and a short loop for each unfilled one
    (module docstring). ``weight`` ``(L,)``: the links' order for the spanning tree and the
    pivots, by default their lengths."""
    c = np.asarray(centers, np.float64).reshape(-1, 3)
    n = len(c)
    f = np.sort(np.asarray(faces, np.int64).reshape(-1, 3), axis=1)
    links = all_links(np.asarray(edges, np.int64), f)
    w = np.linalg.norm(c[links[:, 0]] - c[links[:, 1]], axis=1) if weight is None else np.asarray(weight, float)
    in_tree, parent, depth = spanning_tree(n, links, w)
    pieces = int((parent < 0).sum())
    free = np.flatnonzero(~in_tree)
    free = free[np.lexsort((free, w[free]))]  # column k: the k-th shortest link outside the tree
    column = np.full(len(links), -1, np.int64)
    column[free] = np.arange(len(free))
    sides = np.searchsorted(links @ np.array([n, 1]), face_edges(f) @ np.array([n, 1]))  # (3F,), per face
    pivots = _pivots(side_rows(column[sides].reshape(-1, 3)))  # the tree's links have no column
    open_cols = np.setdiff1d(np.arange(len(free)), pivots)
    closing = free[open_cols]
    cycles = _tree_cycles(links[closing], parent, depth)
    return Loops(n, links, pieces, len(free), len(closing), closing, cycles)


def _tree_cycles(closing: np.ndarray, parent: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """The loops ``(K, M)`` (padded with -1) that links ``closing`` ``(K, 2)`` close with the
    tree's path between their ends: from the first end up to their lowest common ancestor and
    down to the second end."""
    if not len(closing):
        return np.empty((0, 0), np.int64)
    lifts = _lifts(parent, depth)
    u, v = closing[:, 0], closing[:, 1]
    low = np.minimum(depth[u], depth[v])
    x, y = _climb(lifts, u, depth[u] - low), _climb(lifts, v, depth[v] - low)  # to one depth
    for b in range(len(lifts) - 1, -1, -1):  # the lowest common ancestor, one bit at a time
        nx, ny = lifts[b][x], lifts[b][y]
        apart = nx != ny
        x, y = np.where(apart, nx, x), np.where(apart, ny, y)
    lca = np.where(x == y, x, lifts[0][x])
    dl = depth[lca]
    length = depth[u] + depth[v] - 2 * dl + 1
    at = np.arange(int(length.max()))[None]
    rise = (depth[u] - dl)[:, None]  # positions 0..rise: up from the first end to the common one
    from_u = _climb(lifts, u[:, None] + 0 * at, np.minimum(at, rise))
    from_v = _climb(lifts, v[:, None] + 0 * at, np.maximum(length[:, None] - 1 - at, 0))
    return np.where(at <= rise, from_u, np.where(at < length[:, None], from_v, -1))


def betti_counts(count: int, edges: np.ndarray, faces: np.ndarray) -> tuple[int, int]:
    """The first Betti number over GF(2) and the connected pieces (isolated spheres included) of
    a skeletal mesh of ``count`` spheres, curve ``edges`` ``(E, 2)`` and ``faces`` ``(F, 3)``,
    without its loops: the rank of the faces' boundaries over all the links. For judging many
    changes of one mesh (``unfilled_loops`` gives the same numbers and a loop for each)."""
    n = count
    f = np.sort(np.asarray(faces, np.int64).reshape(-1, 3), axis=1)
    links = all_links(np.asarray(edges, np.int64), f)
    pieces = count_pieces(n, links)
    rank = 0
    if len(f):
        col = np.searchsorted(links @ np.array([n, 1]), face_edges(f) @ np.array([n, 1]))
        rank = len(_pivots(side_rows(col.reshape(-1, 3))))
    return len(links) - n + pieces - rank, pieces


def betti1(centers: np.ndarray, edges: np.ndarray, faces: np.ndarray) -> int:
    """The unfilled loops of a skeletal mesh, its first Betti number over GF(2) (``unfilled_loops``)."""
    return unfilled_loops(centers, edges, faces).b1


def count_pieces(n: int, links: np.ndarray) -> int:
    """The connected pieces of ``n`` spheres linked by ``links`` ``(L, 2)``, isolated ones included."""
    from scipy.sparse.csgraph import connected_components

    return int(connected_components(_graph(n, links, np.ones(len(links))), directed=False)[0])


def _graph(n: int, links: np.ndarray, weight: np.ndarray):
    """The ``(n, n)`` sparse matrix (CSR, its columns sorted in each row) of distinct ``links``
    ``(L, 2)`` with ``weight`` ``(L,)``, each link once (from its first sphere): a graph for
    ``scipy.sparse.csgraph`` (undirected there), without a conversion from coordinates."""
    from scipy.sparse import csr_matrix

    links = np.asarray(links, np.int64).reshape(-1, 2)
    order = np.argsort(links[:, 0] * n + links[:, 1], kind="stable")  # by row, then column
    indptr = np.searchsorted(links[order, 0], np.arange(n + 1))
    return csr_matrix((np.asarray(weight, np.float64)[order], links[order, 1], indptr), shape=(n, n))


class Closing:
    """The first Betti number ``b1`` of a skeletal mesh of ``n`` spheres, curve links ``e``
    ``(E, 2)`` and faces ``f`` ``(F, 3)`` (``betti_counts``), and that of the mesh with a few
    triangles added (``b1_with``) from its eliminated boundaries: the added triangles' rows
    reduced by the kept ones, their new links counted, the pieces they join found."""

    def __init__(self, n: int, e: np.ndarray, f: np.ndarray) -> None:
        from scipy.sparse.csgraph import connected_components

        self.n = n
        self.links = all_links(e, f)
        self.key = self.links @ np.array([n, 1])
        count, self.label = connected_components(_graph(n, self.links, np.ones(len(self.links))), directed=False)
        self.pieces = int(count)  # and each sphere's piece (``label`` ``(n,)``), for the pieces a fill joins
        self.lead: dict[int, int] = {}
        col = np.searchsorted(self.key, face_edges(f) @ np.array([n, 1]))
        for row in side_rows(col.reshape(-1, 3)):  # a loop over the rows of the elimination
            _reduce_into(row, self.lead)
        self.b1 = len(self.links) - n + self.pieces - len(self.lead)

    def b1_with(self, tri: np.ndarray) -> int:
        """``b1`` of the mesh with the triangles ``tri`` ``(T, 3)`` added (those already faces change nothing)."""
        n = self.n
        sides = face_edges(unique_triangles(np.sort(tri, axis=1), n)) @ np.array([n, 1])
        new = np.setdiff1d(sides, self.key)
        ids = np.where(
            np.isin(sides, self.key), np.searchsorted(self.key, sides), len(self.key) + np.searchsorted(new, sides)
        )
        lead = dict(self.lead)
        for a, b, d in ids.reshape(-1, 3).tolist():  # a loop over the added triangles (a few)
            _reduce_into((1 << a) ^ (1 << b) ^ (1 << d), lead)
        pieces = self.pieces
        if len(new):  # the pieces the new links join: a graph over the pieces they touch
            from scipy.sparse.csgraph import connected_components

            touched, at = np.unique(self.label[np.concatenate([new // n, new % n])], return_inverse=True)
            pair = at.reshape(2, -1).T
            joined = connected_components(_graph(len(touched), pair, np.ones(len(pair))), directed=False)[0]
            pieces -= len(touched) - int(joined)
        return len(self.key) + len(new) - n + pieces - len(lead)
