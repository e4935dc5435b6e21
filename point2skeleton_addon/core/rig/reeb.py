"""The Reeb graph of the geodesic distance ``f`` from a belt around the middle of the shape.

The connected parts of each band of ``f`` are cross-section rings; their centroids lie on the
limbs' axes, and the ring graph branches exactly where a limb leaves the body. The field lives
here with the graph because its belt is found on the rings of a first field. The tree
helpers (rooting, subtree sums, folding short branches) work on the kept ring tree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .surface import Graph, Surface, components, mirror_clusters

BAND = 2.0  # Reeb bands are this many cells wide
BELT = 1.25  # the belt: the surface within this many radii of the largest inscribed ball's centre


@dataclass
class Reeb:
    """Band components (nodes): centroid ``(R, 3)``, mean ``f``, ring radius, vertex count,
    parent ``(R,)`` (-1 for the root) toward the belt, and each cluster's node."""

    pos: np.ndarray
    f: np.ndarray
    radius: np.ndarray
    count: np.ndarray
    parent: np.ndarray
    node_of_cluster: np.ndarray


def geodesic_field(s: Surface) -> tuple[np.ndarray, float]:
    """``f`` per cluster: the distance along the surface from a belt around the thickest part.

    A first field, from the clusters equally far from both ends of the (approximately) longest
    geodesic, gives ring centroids; the one deepest inside (farthest from every vertex) is the
    centre of the largest inscribed ball, and the clusters within BELT of its radius, where
    that ball touches the surface, are the belt: a cross-section ring of the torso.
    """
    n = len(s.centers)
    g = Graph(n, s.edges, s.lengths)
    start = int(np.linalg.norm(s.centers - s.centers.mean(0), axis=1).argmax())
    d1 = g.distances(int(g.distances(start).argmax()))
    d2 = g.distances(int(d1.argmax()))
    gap = np.abs(d1 - d2)
    first = g.distances(np.flatnonzero(gap <= max(1.5 * s.cell, gap.min())))
    rings = reeb_graph(s, first, BAND * s.cell).pos
    rim = s.vertices[s.outline] if s.is_flat() else s.vertices  # a flat sheet is bounded by its outline
    sample = rim[:: max(1, len(rim) // 4000)]
    depth = np.concatenate(
        [np.linalg.norm(rings[i : i + 256, None] - sample[None], axis=-1).min(1) for i in range(0, len(rings), 256)]
    )
    center, radius = rings[depth.argmax()], float(depth.max())
    dist = np.linalg.norm(s.centers - center, axis=1)
    belt = np.flatnonzero(dist <= max(BELT * radius, dist.min() + s.cell))
    mirror = mirror_clusters(s)
    if mirror is not None:  # a mirror-symmetric shape gets a mirror-symmetric field
        belt = np.union1d(belt, mirror[belt][mirror[belt] >= 0])
    return g.distances(belt), radius


def reeb_graph(s: Surface, f: np.ndarray, width: float) -> Reeb:
    band = np.floor(f / width).astype(np.int64)
    same = band[s.edges[:, 0]] == band[s.edges[:, 1]]
    node = components(len(f), s.edges[same])
    r = node.max() + 1
    w = s.counts
    count = np.bincount(node, w, minlength=r)
    pos = np.stack([np.bincount(node, w * s.centers[:, k], minlength=r) for k in range(3)], axis=1) / count[:, None]
    nf = np.bincount(node, w * f, minlength=r) / count
    vnode = node[s.cluster]
    radius = np.bincount(vnode, np.linalg.norm(s.vertices - pos[vnode], axis=1), minlength=r) / count
    nband = np.zeros(r, dtype=np.int64)
    nband[node] = band
    # Each node's parent: the neighbouring node one band lower with the most links to it.
    a, b = node[s.edges[~same, 0]], node[s.edges[~same, 1]]
    lo, hi = np.where(nband[a] < nband[b], a, b), np.where(nband[a] < nband[b], b, a)
    keep = nband[hi] - nband[lo] == 1
    pairs, mult = np.unique(np.column_stack([hi[keep], lo[keep]]), axis=0, return_counts=True)
    parent = np.full(r, -1)
    order = np.lexsort((mult, pairs[:, 0]))  # for each child, its most linked parent last
    parent[pairs[order, 0]] = pairs[order, 1]
    root = int(np.argmax(np.where(nband == 0, count, -1)))
    orphan = (parent < 0) & (np.arange(r) != root)
    parent[orphan] = root  # a stray minimum of f (or a second belt piece) hangs from the root
    parent[root] = -1
    return Reeb(pos, nf, radius, count, parent, node)


def _subtree_max(parent: np.ndarray, value: np.ndarray, depth_order: np.ndarray) -> np.ndarray:
    """For a forest given by ``parent``: the maximum of ``value`` over each node's subtree
    (``depth_order``: nodes from the deepest up)."""
    out = value.copy()
    for i in depth_order:
        p = parent[i]
        if p >= 0 and out[i] > out[p]:
            out[p] = out[i]
    return out


def _depth(parent: np.ndarray) -> np.ndarray:
    depth = np.zeros(len(parent), dtype=np.int64)
    cur = parent.copy()
    while (cur >= 0).any():
        depth[cur >= 0] += 1
        cur = np.where(cur >= 0, parent[np.maximum(cur, 0)], -1)
    return depth


def kept_tree(reeb: Reeb, vertex_f: np.ndarray, vnode: np.ndarray, min_len: float):
    """The Reeb tree with short side branches folded in: (owner ``(R,)``: the kept node each
    node's vertices go to, kept children lists, each kept node's subtree tip value)."""
    r = len(reeb.parent)
    top = np.full(r, -np.inf)
    np.maximum.at(top, vnode, vertex_f)
    depth = _depth(reeb.parent)
    deepest_first = np.argsort(-depth, kind="stable")
    sub = _subtree_max(reeb.parent, top, deepest_first)
    children: list[list[int]] = [[] for _ in range(r)]
    for i in np.argsort(depth, kind="stable").tolist():
        if reeb.parent[i] >= 0:
            children[reeb.parent[i]].append(i)
    owner = np.arange(r)
    kept = [[] for _ in range(r)]
    for i in np.argsort(depth, kind="stable").tolist():
        if owner[i] != i:
            continue
        ch = children[i]
        if not ch:
            continue
        main = max(ch, key=lambda c: sub[c])
        for c in ch:
            if c == main or sub[c] - reeb.f[i] >= min_len:
                kept[i].append(c)
            else:
                owner[c] = i
        # descendants of a folded child follow it (visited later, in depth order)
    for i in np.argsort(depth, kind="stable").tolist():
        p = reeb.parent[i]
        if p >= 0 and owner[p] != p:
            owner[i] = owner[p]
    return owner, kept, sub


def undirected(kept: list[list[int]]) -> dict[int, list[int]]:
    adj: dict[int, list[int]] = {}
    for i, ch in enumerate(kept):
        for c in ch:
            adj.setdefault(i, []).append(c)
            adj.setdefault(c, []).append(i)
    return adj


def rooted(adj: dict[int, list[int]], root: int) -> dict[int, list[int]]:
    """Children lists of the tree ``adj`` rooted at ``root``, breadth first."""
    out: dict[int, list[int]] = {root: []}
    queue = [root]
    seen = {root}
    while queue:
        nxt = []
        for u in queue:
            for v in adj.get(u, []):
                if v not in seen:
                    seen.add(v)
                    out.setdefault(u, []).append(v)
                    out.setdefault(v, [])
                    nxt.append(v)
        queue = nxt
    return out


def subtree_sums(children: dict[int, list[int]], root: int, value: np.ndarray) -> dict[int, float]:
    order = []
    stack = [root]
    while stack:
        u = stack.pop()
        order.append(u)
        stack.extend(children[u])
    total = {u: float(value[u]) for u in order}
    for u in reversed(order):
        for c in children[u]:
            total[u] += total[c]
    return total


def leaves_under(children: dict[int, list[int]], start: int) -> list[int]:
    out, stack = [], [start]
    while stack:
        u = stack.pop()
        if children[u]:
            stack.extend(children[u])
        else:
            out.append(u)
    return out
