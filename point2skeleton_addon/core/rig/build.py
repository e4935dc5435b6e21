"""A character rig from its surface: bone chains and skin weights that follow geodesics.

The skeleton of the rig is the Reeb graph of the geodesic distance ``f`` from a belt around the
middle of the shape (the vertices as far from both ends of the longest geodesic): the connected
parts of each band of ``f`` are cross-section rings, their centroids lie on the limbs' axes, and
the ring graph branches exactly where a limb leaves the body. Branches shorter than
``min_limb_length`` (fingers, a nose, bumps) are folded into the branch they leave.

Then, as an animator expects:

- the root is where the legs (the branches ending on the ground, the hind pair of a quadruped,
  which faces -Y) join the body; without legs, the belt;
- the spine runs from the root to the head through the heaviest unpaired branch at each
  junction; the other unpaired branches from the root are tails;
- every other branch is one chain from where it leaves the body to its extremity; branches whose
  extremities mirror each other (x -> -x) get ``.L`` / ``.R`` names and mirrored bones;
- a vertex's weights are those of the bones of its own branch at its arc position along it
  (from ``f``), blended linearly at joints, and with the parent bone at a limb's root.

Surface distances are shortest paths over a clustered copy of the mesh (networkx's Dijkstra);
geometry is vectorized numpy. ``component_roots`` serves the Skin-modifier handoff.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from ..skeleton.skeletal_mesh import SkeletalMesh, face_edges


@dataclass(frozen=True)
class RigOptions:
    """``max_bones``: at most this many bones in all (chains get fewer bones first).
    ``min_bone_length``: shorter bones are merged, as a fraction of the bounding-box diagonal.
    ``limb_bones`` / ``spine_bones``: bones per limb chain (legs, arms, tails, ears) / along the
    spine, where their lengths allow.
    ``min_limb_length``: a branch shorter than this fraction of the diagonal (from where it
    leaves to its tip) is folded into the one it leaves.
    ``root``: "hips" (where the legs join the body), "center" (the belt around the middle) or a
    point ``(3,)`` (the nearest spot on the spine or a chain)."""

    max_bones: int = 64
    min_bone_length: float = 0.04
    limb_bones: int = 3
    spine_bones: int = 5
    min_limb_length: float = 0.025
    root: str | tuple[float, float, float] = "hips"


@dataclass
class Bones:
    """Bones ``(B,)``: heads and tails ``(B, 3)``, the up vectors ``(B, 3)`` that fix their roll,
    radii at head and tail ``(B, 2)``, parent index ``(B,)`` (-1 for none), names, the chain
    index of each bone, and whether it deforms ``(B,)`` bool. Units are the mesh's."""

    heads: np.ndarray
    tails: np.ndarray
    ups: np.ndarray
    radii: np.ndarray
    parents: np.ndarray
    names: list[str]
    chains: np.ndarray
    deform: np.ndarray

    def __len__(self) -> int:
        return len(self.heads)


@dataclass
class Rig:
    """The bones, the skin weights ``(V, B)`` float32 of the mesh's vertices (rows sum to 1),
    each vertex's chain ``(V,)`` int, each chain's name (``"spine"``, ``"arm.L"``, ...), role
    (``"spine" "leg" "arm" "tail" "ear" "limb"``), parent chain ``(C,)`` (-1 for the spine) and
    the bone of the parent chain it hangs from ``(C,)`` (-1 for the spine)."""

    bones: Bones
    weights: np.ndarray
    vertex_chain: np.ndarray
    chain_names: list[str]
    chain_roles: list[str]
    chain_parents: np.ndarray
    chain_parent_bone: np.ndarray
    extremities: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def allowed(self) -> np.ndarray:
        """``(V, B)`` bool: the bones a vertex may follow: its chain's and, for a limb, the
        parent bone it hangs from."""
        b = self.bones
        ok = b.chains[None, :] == self.vertex_chain[:, None]
        pb = self.chain_parent_bone[self.vertex_chain]
        rows = np.flatnonzero(pb >= 0)
        ok[rows, pb[rows]] = True
        return ok


CELLS = 120  # the surface is clustered into cells of diagonal / CELLS
BAND = 2.0  # Reeb bands are this many cells wide
BELT = 1.25  # the belt: the surface within this many radii of the largest inscribed ball's centre
LEG_HEIGHT = 0.08  # a branch whose tip is this fraction of the height above the lowest point is a leg
MIRROR_TOLERANCE = 0.08  # tips this fraction of the diagonal from each other's mirror image pair up
EAR_SPINE = 0.7  # paired branches that leave the spine past this fraction of its length are ears
TIP_REACH = 0.15  # an extremity is sought over this fraction of the diagonal from a branch's end
TAIL_NECK = 0.5  # a tail starts where the rings get thinner than this share of the rump's
ROLE_ORDER = ("leg", "ear", "arm", "limb", "tail")  # a mirrored pair takes the first of its two roles
TAIL_SPINE = 0.3  # unpaired branches that leave it before this fraction are tails
BLEND = 0.25  # joint blends span this fraction of the shorter adjacent bone on each side


# --------------------------------------------------------------------------------------------
# graphs over the surface


def _components(n: int, edges: np.ndarray) -> np.ndarray:
    """Connected-component labels ``(n,)`` (0..K-1) of a graph given by ``edges`` ``(E, 2)``:
    minimum-label propagation with pointer jumping, vectorized over the edges."""
    label = np.arange(n)
    a, b = edges[:, 0], edges[:, 1]
    while True:
        low = np.minimum(label[a], label[b])
        new = label.copy()
        np.minimum.at(new, a, low)
        np.minimum.at(new, b, low)
        np.minimum.at(new, label, new)  # a root takes the smallest label of its members
        new = new[new]
        while not np.array_equal(new, new[new]):
            new = new[new]
        if np.array_equal(new, label):
            break
        label = new
    return np.unique(label, return_inverse=True)[1]


def _clusters(vertices: np.ndarray, edges: np.ndarray, cell: float) -> np.ndarray:
    """Each vertex's cluster ``(V,)``: the vertices of one grid cell connected inside it."""
    key = _cell_keys(vertices, cell)
    same = key[edges[:, 0]] == key[edges[:, 1]]
    return _components(len(vertices), edges[same])


def _cell_keys(points: np.ndarray, cell: float) -> np.ndarray:
    """An int64 key per point for the grid cell (of size ``cell``, origin at 0) it falls in."""
    k = np.floor(points / cell).astype(np.int64) + (1 << 20)
    return (k[:, 0] << 42) | (k[:, 1] << 21) | k[:, 2]


class _Graph:
    """A weighted graph over ``n`` nodes for repeated Dijkstra runs (networkx's)."""

    def __init__(self, n: int, edges: np.ndarray, weights: np.ndarray):
        self.n = n
        self.g = nx.Graph()
        self.g.add_nodes_from(range(n))
        self.g.add_weighted_edges_from(zip(edges[:, 0].tolist(), edges[:, 1].tolist(), weights.tolist()))

    def distances(self, sources) -> np.ndarray:
        """``(n,)`` shortest-path distances from the nearest of ``sources`` (inf: unreachable)."""
        dist = nx.multi_source_dijkstra_path_length(self.g, {int(x) for x in np.atleast_1d(sources)})
        out = np.full(self.n, np.inf)
        out[list(dist)] = list(dist.values())
        return out


def _join_parts(pos: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Edges linking the connected parts of a graph over points ``pos``: each part, from the
    smallest, to its nearest point elsewhere, so that every point is reachable."""
    label = _components(len(pos), edges)
    extra = []
    while label.max() > 0:
        sizes = np.bincount(label)
        small = int(sizes.argmin())
        mine, other = np.flatnonzero(label == small), np.flatnonzero(label != small)
        d = np.linalg.norm(pos[mine][:, None] - pos[other][None], axis=-1)
        i, j = np.unravel_index(d.argmin(), d.shape)
        extra.append((mine[i], other[j]))
        label[mine] = label[other[j]]
        label = np.unique(label, return_inverse=True)[1]
    return np.array(extra, dtype=np.int64).reshape(-1, 2)


@dataclass
class _Surface:
    """The clustered surface: each vertex's cluster, cluster centroids ``(C, 3)`` and vertex
    counts, cluster edges ``(E, 2)`` with lengths, and the cell size."""

    vertices: np.ndarray
    cluster: np.ndarray
    centers: np.ndarray
    counts: np.ndarray
    edges: np.ndarray
    lengths: np.ndarray
    cell: float


def _surface(vertices: np.ndarray, faces: np.ndarray) -> _Surface:
    diag = float(np.linalg.norm(vertices.max(0) - vertices.min(0)))
    cell = diag / CELLS
    edges = np.unique(face_edges(faces), axis=0)
    cluster = _clusters(vertices, edges, cell)
    counts = np.bincount(cluster).astype(np.float64)
    centers = np.stack([np.bincount(cluster, vertices[:, k]) for k in range(3)], axis=1) / counts[:, None]
    ce = np.sort(cluster[edges], axis=1)
    ce = np.unique(ce[ce[:, 0] != ce[:, 1]], axis=0)
    ce = np.vstack([ce, _join_parts(centers, ce)])
    lengths = np.linalg.norm(centers[ce[:, 0]] - centers[ce[:, 1]], axis=1)
    return _Surface(vertices, cluster, centers, counts, ce, np.maximum(lengths, 1e-12), cell)


# --------------------------------------------------------------------------------------------
# the Reeb graph of the geodesic distance from the belt


@dataclass
class _Reeb:
    """Band components (nodes): centroid ``(R, 3)``, mean ``f``, ring radius, vertex count,
    parent ``(R,)`` (-1 for the root) toward the belt, and each cluster's node."""

    pos: np.ndarray
    f: np.ndarray
    radius: np.ndarray
    count: np.ndarray
    parent: np.ndarray
    node_of_cluster: np.ndarray


def _geodesic_field(s: _Surface) -> tuple[np.ndarray, float]:
    """``f`` per cluster: the distance along the surface from a belt around the thickest part.

    A first field, from the clusters equally far from both ends of the (approximately) longest
    geodesic, gives ring centroids; the one deepest inside (farthest from every vertex) is the
    centre of the largest inscribed ball, and the clusters within BELT of its radius, where
    that ball touches the surface, are the belt: a cross-section ring of the torso.
    """
    n = len(s.centers)
    g = _Graph(n, s.edges, s.lengths)
    start = int(np.linalg.norm(s.centers - s.centers.mean(0), axis=1).argmax())
    d1 = g.distances(int(g.distances(start).argmax()))
    d2 = g.distances(int(d1.argmax()))
    gap = np.abs(d1 - d2)
    first = g.distances(np.flatnonzero(gap <= max(1.5 * s.cell, gap.min())))
    rings = _reeb(s, first, BAND * s.cell).pos
    sample = s.vertices[:: max(1, len(s.vertices) // 4000)]
    depth = np.concatenate(
        [np.linalg.norm(rings[i : i + 256, None] - sample[None], axis=-1).min(1) for i in range(0, len(rings), 256)]
    )
    center, radius = rings[depth.argmax()], float(depth.max())
    dist = np.linalg.norm(s.centers - center, axis=1)
    belt = np.flatnonzero(dist <= max(BELT * radius, dist.min() + s.cell))
    mirror = _mirror_clusters(s)
    if mirror is not None:  # a mirror-symmetric shape gets a mirror-symmetric field
        belt = np.union1d(belt, mirror[belt][mirror[belt] >= 0])
    return g.distances(belt), radius


def _mirror_clusters(s: _Surface) -> np.ndarray | None:
    """Each cluster's mirror image (a cluster in the grid cell of its centroid with x negated,
    -1 where none), or None when fewer than 90 % have one: the shape is not symmetric about x = 0."""
    keys = _cell_keys(s.centers, s.cell)
    order = np.argsort(keys)
    mk = _cell_keys(s.centers * [-1.0, 1.0, 1.0], s.cell)
    i = np.searchsorted(keys[order], mk).clip(0, len(keys) - 1)
    found = keys[order][i] == mk
    if found.mean() < 0.9:
        return None
    return np.where(found, order[i], -1)


def _reeb(s: _Surface, f: np.ndarray, width: float) -> _Reeb:
    band = np.floor(f / width).astype(np.int64)
    same = band[s.edges[:, 0]] == band[s.edges[:, 1]]
    node = _components(len(f), s.edges[same])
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
    return _Reeb(pos, nf, radius, count, parent, node)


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


# --------------------------------------------------------------------------------------------
# chains


@dataclass
class _Chain:
    nodes: list[int]  # Reeb nodes, from where the chain leaves its parent to its tip
    tip: np.ndarray  # (3,) the extremity (a vertex), or the last node's centroid
    parent: int = -1  # parent chain
    attach: int = -1  # the Reeb node of the parent chain it leaves from
    role: str = "limb"
    name: str = ""
    mirror: int = -1
    extra: list[int] = field(default_factory=list)  # nodes weighted to the chain's first bone


def _kept_tree(reeb: _Reeb, vertex_f: np.ndarray, vnode: np.ndarray, min_len: float):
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


def _undirected(kept: list[list[int]]) -> dict[int, list[int]]:
    adj: dict[int, list[int]] = {}
    for i, ch in enumerate(kept):
        for c in ch:
            adj.setdefault(i, []).append(c)
            adj.setdefault(c, []).append(i)
    return adj


def _rooted(adj: dict[int, list[int]], root: int) -> dict[int, list[int]]:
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


def _subtree_sums(children: dict[int, list[int]], root: int, value: np.ndarray) -> dict[int, float]:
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


def _leaves(children: dict[int, list[int]], start: int) -> list[int]:
    out, stack = [], [start]
    while stack:
        u = stack.pop()
        if children[u]:
            stack.extend(children[u])
        else:
            out.append(u)
    return out


# --------------------------------------------------------------------------------------------
# the rig


def _segment_costs(points: np.ndarray) -> np.ndarray:
    """``(P, P)``: for each index pair a < b, the squared distances of the points between them to
    the segment from ``points[a]`` to ``points[b]``, summed (inf for b <= a)."""
    n = len(points)
    cost = np.full((n, n), np.inf)
    for a in range(n - 1):
        ab = points[a + 1 :] - points[a]  # (n-a-1, 3): segments a->b
        rel = points[a + 1 :] - points[a]  # the points after a
        l2 = np.maximum((ab * ab).sum(1), 1e-20)
        t = np.clip((rel[None] * ab[:, None]).sum(-1) / l2[:, None], 0, 1)  # (b, point)
        d2 = ((rel[None] - t[..., None] * ab[:, None]) ** 2).sum(-1)
        inside = np.arange(len(ab))[None, :] < np.arange(len(ab))[:, None]  # points strictly before b
        cost[a, a + 1 :] = (d2 * inside).sum(1)
    return cost


def _joints(points: np.ndarray, count: int, min_len: float) -> list[int]:
    """Indices into polyline ``points`` ``(P, 3)`` of the joints of ``count`` bones (ends
    included) that follow it most closely: the fewest squared deviations, bones no shorter than
    ``min_len`` where the length allows, near-equal lengths where it is straight."""
    n = len(points)
    count = int(max(1, min(count, n - 1)))
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = max(cum[-1], 1e-12)
    count = int(max(1, min(count, total // max(min_len, 1e-12)))) if min_len > 0 else count
    span = cum[None, :] - cum[:, None]  # (a, b) arc length
    cost = _segment_costs(points) + 1e-3 * (span - total / count) ** 2
    cost = np.where(span >= min(min_len, total / count) - 1e-12, cost, np.inf)
    best = np.full((count + 1, n), np.inf)
    back = np.zeros((count + 1, n), dtype=np.int64)
    best[0, 0] = 0.0
    for k in range(1, count + 1):
        tot = best[k - 1][:, None] + cost  # (a, b)
        back[k] = tot.argmin(0)
        best[k] = tot.min(0)
    if not np.isfinite(best[count, n - 1]):
        return _joints(points, count - 1, min_len) if count > 1 else [0, n - 1]
    cuts = [n - 1]
    for k in range(count, 0, -1):
        cuts.append(int(back[k, cuts[-1]]))
    return cuts[::-1]


def _chain_joints(points: np.ndarray, count: int, fixed: list[int], min_len: float) -> list[int]:
    """Joints for a chain that must also break at the ``fixed`` indices (where limbs leave it):
    its pieces between them share ``count`` bones by length (at least one each)."""
    keep = []
    for k in sorted(fixed):  # fixed joints closer than min_len to the last kept one are dropped
        if (
            0 < k < len(points) - 1
            and (not keep or np.linalg.norm(points[k] - points[keep[-1]]) >= min_len)
            and np.linalg.norm(points[k] - points[0]) >= 0.5 * min_len
        ):
            keep.append(k)
    ends = [0, *keep, len(points) - 1]
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    lengths = np.diff(cum[ends])
    share = np.maximum(1, np.round(count * lengths / max(lengths.sum(), 1e-12))).astype(int)
    cuts = [0]
    for (a, b), m in zip(zip(ends[:-1], ends[1:]), share):
        cuts += [a + j for j in _joints(points[a : b + 1], int(m), min_len)[1:]]
    return cuts


def _up_vectors(heads: np.ndarray, tails: np.ndarray) -> np.ndarray:
    """Unit vectors orthogonal to each bone from world Z, or world -Y (forward) for bones
    steeper than 45 degrees: Blender's roll 0 for an upright bone, the same rule on both sides."""
    d = tails - heads
    d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    ref = np.where(np.abs(d[:, 2:3]) > np.sqrt(0.5), [[0.0, -1.0, 0.0]], [[0.0, 0.0, 1.0]])
    up = ref - (ref * d).sum(1, keepdims=True) * d
    return up / np.maximum(np.linalg.norm(up, axis=1, keepdims=True), 1e-12)


def _mirror_pairs(tips: np.ndarray, diag: float, width: float) -> dict[int, int]:
    """Chains whose tips mirror each other (x -> -x), greedily closest first: {i: j} both ways."""
    n = len(tips)
    if n < 2:
        return {}
    d = np.linalg.norm(tips[:, None] - (tips * [-1, 1, 1])[None], axis=-1)
    side = tips[:, 0]
    ok = (side[:, None] * side[None] < 0) & (np.abs(side)[:, None] > 0.05 * width)
    d = np.where(ok & (d < MIRROR_TOLERANCE * diag), d, np.inf)
    pairs: dict[int, int] = {}
    for k in np.argsort(d, axis=None).tolist():
        i, j = divmod(k, n)
        if not np.isfinite(d[i, j]):
            break
        if i not in pairs and j not in pairs:
            pairs[i], pairs[j] = j, i
    return pairs


def build_rig(vertices: np.ndarray, faces: np.ndarray, options: RigOptions = RigOptions()) -> Rig:
    """The rig of a surface mesh (vertices ``(V, 3)``, triangles ``(F, 3)``; +Z up, facing -Y
    for quadrupeds' hind legs): bones and surface weights for every vertex.

    Raises:
        ValueError: the mesh is empty, flat to a point, or has no triangles.
    """
    v0 = np.asarray(vertices, dtype=np.float64)
    f0 = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(v0) < 3 or len(f0) == 0:
        raise ValueError("the mesh has no triangles to rig")
    if not np.isfinite(v0).all():
        raise ValueError("the mesh has NaN or infinite coordinates")
    diag = float(np.linalg.norm(v0.max(0) - v0.min(0)))
    if diag <= 0:
        raise ValueError("the mesh has zero size")
    # Overlapping closed parts (a figure joined from separate capsules) are rigged as their
    # union, whose weights go to each vertex from the nearest union vertex.
    union = _union(v0, f0)
    if union is not None:
        rig = build_rig(union[0], union[1], options)
        near = _nearest(v0, union[0], diag / CELLS)
        rig.weights, rig.vertex_chain = rig.weights[near], rig.vertex_chain[near]
        return rig
    # Long edges (a low-poly box) are split so that surface paths and bands have vertices.
    v, f = v0, f0
    if np.linalg.norm(v[f[:, [1, 2, 0]]] - v[f], axis=2).max() > diag / CELLS:
        v, f = _subdivide(v0, f0, diag)
    s = _surface(v, f)
    f_c, _ = _geodesic_field(s)
    # Per-vertex f: the cluster's, plus the offset along the direction f grows there.
    grad = _cluster_gradient(s, f_c)
    vf = f_c[s.cluster] + ((v - s.centers[s.cluster]) * grad[s.cluster]).sum(1)
    reeb = _reeb(s, f_c, BAND * s.cell)
    vnode = reeb.node_of_cluster[s.cluster]
    owner, kept, _ = _kept_tree(reeb, vf, vnode, options.min_limb_length * diag)
    vown = owner[vnode]
    adj = _undirected(kept)
    belt = int(np.flatnonzero(reeb.parent < 0)[0])
    if not adj:  # one blob: a single chain through it
        adj = {belt: []}
    # Bulk (about the volume): each vertex counts with the ring radius of its node.
    mass = np.bincount(vown, reeb.radius[vown], minlength=len(reeb.f))
    chains = _chains(reeb, adj, belt, v, vf, vown, mass, diag, options)
    bones, node_s = _bones(reeb, chains, diag, options)
    weights, vchain = _weights(reeb, chains, bones, node_s, vown, vf)
    if v is not v0:
        weights, vchain = weights[: len(v0)], vchain[: len(v0)]
    parents = np.array([c.parent for c in chains])
    parent_bone = np.array([bones.parents[np.flatnonzero(bones.chains == i)[0]] for i in range(len(chains))])
    return Rig(
        bones,
        weights.astype(np.float32),
        vchain,
        [c.name for c in chains],
        [c.role for c in chains],
        parents,
        parent_bone,
        np.array([c.tip for c in chains]),
    )


def _union(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The boolean union (manifold3d) of a mesh made of several closed parts, as vertices and
    triangles; None for one part, or when a part is not closed."""
    label = _components(len(v), np.unique(face_edges(f), axis=0))
    if label.max() == 0:
        return None
    import manifold3d

    parts = []
    for k in range(label.max() + 1):
        faces = f[label[f[:, 0]] == k]
        used, local = np.unique(faces, return_inverse=True)
        m = manifold3d.Manifold(
            manifold3d.Mesh(
                vert_properties=v[used].astype(np.float32), tri_verts=local.reshape(-1, 3).astype(np.uint32)
            )
        )
        if m.status() != manifold3d.Error.NoError or m.is_empty():
            return None
        parts.append(m)
    out = manifold3d.Manifold.batch_boolean(parts, manifold3d.OpType.Add).to_mesh()
    return np.asarray(out.vert_properties, dtype=np.float64)[:, :3], np.asarray(out.tri_verts, dtype=np.int64)


def _nearest(points: np.ndarray, targets: np.ndarray, cell: float) -> np.ndarray:
    """For each point ``(P, 3)`` a target ``(T, 3)`` index within about a grid cell of the
    nearest (a target in the same cell, the cell doubled until one is found)."""
    out = np.full(len(points), -1)
    size = cell
    while (out < 0).any() and size < 1e6 * cell:
        todo = np.flatnonzero(out < 0)
        keys = _cell_keys(targets, size)
        order = np.argsort(keys)
        k = _cell_keys(points[todo], size)
        i = np.searchsorted(keys[order], k).clip(0, len(keys) - 1)
        hit = keys[order][i] == k
        out[todo[hit]] = order[i[hit]]
        size *= 2
    return np.maximum(out, 0)


def _subdivide(v: np.ndarray, f: np.ndarray, diag: float) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    out = trimesh.remesh.subdivide_to_size(v, f, diag / CELLS, max_iter=12)
    return np.asarray(out[0], dtype=np.float64), np.asarray(out[1], dtype=np.int64)


def _cluster_gradient(s: _Surface, f: np.ndarray) -> np.ndarray:
    """``(C, 3)`` unit direction in which ``f`` grows at each cluster: toward its neighbours
    weighted by their rise in ``f``."""
    a, b = s.edges[:, 0], s.edges[:, 1]
    d = s.centers[b] - s.centers[a]
    df = np.nan_to_num(f[b] - f[a], posinf=0.0, neginf=0.0)
    g = np.zeros_like(s.centers)
    contrib = d * (df / s.lengths**2)[:, None]
    np.add.at(g, a, contrib)
    np.add.at(g, b, contrib)
    n = np.linalg.norm(g, axis=1, keepdims=True)
    return np.where(n > 1e-12, g / np.maximum(n, 1e-12), 0.0)


def _chains(
    reeb: _Reeb,
    adj,
    belt: int,
    v: np.ndarray,
    vf: np.ndarray,
    vown: np.ndarray,
    mass: np.ndarray,
    diag: float,
    options: RigOptions,
) -> list[_Chain]:
    """Chains of the kept Reeb tree, rooted at the hips, with roles and names."""
    nodes = sorted(adj)
    leaves = [n for n in nodes if len(adj[n]) <= 1 and n != belt] or [belt]
    if len(adj[belt]) == 1 and belt not in leaves and len(nodes) > 1:
        leaves.append(belt)  # the belt at an end of a single tube
    # Each leaf's extremity: of the vertices of its last stretch (TIP_REACH of the diagonal, up
    # to a junction), the farthest from where that stretch starts: a toe rather than a sole.
    tips = {}
    for leaf in leaves:
        stretch, ref = [leaf], leaf
        while True:
            up = next((m for m in adj.get(stretch[-1], []) if m not in stretch), None)
            if up is None:
                break
            ref = up
            if len(adj.get(up, [])) > 2 or up == belt or abs(reeb.f[leaf] - reeb.f[up]) > TIP_REACH * diag:
                break
            stretch.append(up)
        own = np.flatnonzero(np.isin(vown, stretch))
        if len(own) == 0:
            tips[leaf] = reeb.pos[leaf]
            continue
        tips[leaf] = v[own[np.linalg.norm(v[own] - reeb.pos[ref], axis=1).argmax()]]
    tip_arr = np.array([tips[leaf] for leaf in leaves])
    width = float(np.ptp(v[:, 0])) or 1.0
    zmin, height = float(v[:, 2].min()), float(np.ptp(v[:, 2])) or 1.0
    pairs = _mirror_pairs(tip_arr, diag, width)
    legs = [i for i, t in enumerate(tip_arr) if t[2] - zmin < LEG_HEIGHT * height]
    # The root: where the hind pair of legs joins the body.
    root = belt
    path_to_belt = {leaf: _path(reeb, adj, leaf, belt) for leaf in leaves}
    if isinstance(options.root, str) and options.root not in ("hips", "center"):
        raise ValueError(f"root must be 'hips', 'center' or a point, got {options.root!r}")
    if not isinstance(options.root, str):
        point = np.asarray(options.root, dtype=np.float64)
        root = min(nodes, key=lambda n: float(np.linalg.norm(reeb.pos[n] - point)))
    elif options.root == "hips":
        leg_pairs = sorted(
            {tuple(sorted((i, pairs[i]))) for i in legs if pairs.get(i) in legs},
            key=lambda ij: -(tip_arr[ij[0], 1] + tip_arr[ij[1], 1]),
        )
        if leg_pairs:
            i, j = leg_pairs[0]
            root = _meeting(path_to_belt[leaves[i]], path_to_belt[leaves[j]])
        elif legs:
            i = min(legs, key=lambda k: tip_arr[k, 2])
            root = _junction_on(path_to_belt[leaves[i]], adj)
    children = _rooted(adj, root)
    total = _subtree_sums(children, root, mass)
    leaf_index = {leaf: i for i, leaf in enumerate(leaves)}

    def is_paired(start: int) -> bool:
        return all(leaf_index.get(lf, -1) in pairs for lf in _leaves(children, start)) and start != root

    def follow(start: int, spine: bool) -> list[int]:
        """The spine: on through the bulkiest unpaired branch, ending where only mirrored pairs
        go on (a head with two ears); a limb: on through its longest branch, to a tip."""
        path = [start]
        while children[path[-1]]:
            ch = children[path[-1]]
            if spine:
                free = [c for c in ch if not is_paired(c)]
                if not free:
                    break
                path.append(max(free, key=lambda c: total[c]))
            else:
                if sum(is_paired(c) for c in ch) >= 2 and path[-1] != start:
                    break  # a stem that parts into a mirrored pair (two wings) ends there
                path.append(max(ch, key=lambda c: _height(reeb, children, c)))
        return path

    chains: list[_Chain] = []
    leg_leaves = {leaves[i] for i in legs}
    # The spine: from the root to the head, the unpaired end (a tip, or a node where only
    # mirrored pairs go on, as a head with two ears) whose path from the root is bulkiest
    # (length times ring radius: a head through the chest beats a thin tail).
    heads = [
        n
        for n in children
        if n != root
        and n not in leg_leaves
        and (
            (not children[n] and not is_paired(n)) or (len(children[n]) >= 2 and all(is_paired(c) for c in children[n]))
        )
    ]
    parent_of = {c: u for u, cs in children.items() for c in cs}

    def bulk(n: int) -> float:
        out = 0.0
        while n in parent_of:
            p = parent_of[n]
            out += float(np.linalg.norm(reeb.pos[n] - reeb.pos[p]) * 0.5 * (reeb.radius[n] + reeb.radius[p]))
            n = p
        return out

    spine_path = [root]
    if heads:
        n = max(heads, key=bulk)
        while n != root:
            spine_path.insert(1, n)
            n = parent_of[n]
    spine_arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(reeb.pos[spine_path], axis=0), axis=1))])
    spine_frac = {n: spine_arc[k] / max(spine_arc[-1], 1e-12) for k, n in enumerate(spine_path)}
    todo = [(spine_path, -1, -1, "spine")]

    def spawn(c: int, ci: int, n: int, role: str) -> None:
        """Queue the chain that leaves chain ``ci`` at node ``n`` through child ``c``."""
        sub = follow(c, False)
        if sub[-1] in leg_leaves:
            kind = "leg"
        elif role == "spine" and spine_frac[n] <= TAIL_SPINE and not is_paired(c):
            kind = "tail"
        elif is_paired(c):
            kind = "ear" if role == "spine" and spine_frac[n] >= EAR_SPINE else "arm"
        else:
            kind = "limb"
        if kind == "tail":  # the rump before a thin tail belongs to the spine's root
            thin = np.flatnonzero(reeb.radius[sub] < TAIL_NECK * reeb.radius[sub[0]])
            cut = int(thin[0]) if len(thin) and thin[0] < len(sub) - 1 else 0
            for j, t in enumerate(sub[:cut]):
                chains[ci].extra.append(t)
                for c2 in children[t]:
                    if c2 != sub[j + 1]:
                        spawn(c2, ci, n, role)
            sub = sub[cut:]
        todo.append((sub, ci, n, kind))

    on_chain: dict[int, int] = {}
    while todo:
        path, parent, attach, role = todo.pop(0)
        last = path[-1]
        tip = tips.get(last, reeb.pos[last]) if last != root else reeb.pos[last]
        chains.append(_Chain(path, np.asarray(tip, dtype=np.float64), parent, attach, role))
        ci = len(chains) - 1
        for n in path:
            on_chain.setdefault(n, ci)
        for k, n in enumerate(path):
            for c in children[n]:
                if k + 1 < len(path) and c == path[k + 1]:
                    continue
                spawn(c, ci, n, role)
    # Names: mirrored pairs share a base name with .L (+X) / .R; others are numbered by role.
    tip_of = np.array([c.tip for c in chains])
    chain_pairs = _mirror_pairs(tip_of, diag, width)
    # The two chains of a pair hang from the same place: the one nearer the root.
    for i, j in chain_pairs.items():
        if chains[i].parent != chains[j].parent and _ancestor(chains, chains[i].parent, chains[j].parent):
            chains[j].parent, chains[j].attach = chains[i].parent, chains[i].attach
    counters: dict[str, int] = {}
    for i, c in enumerate(chains):
        if c.name:
            continue
        j = chain_pairs.get(i, -1)
        if c.role == "spine":
            c.name = "spine"
            continue
        if j >= 0 and chains[j].role != "spine" and not chains[j].name:
            c.role = chains[j].role = min((c.role, chains[j].role), key=ROLE_ORDER.index)
            n = counters.get(c.role, 0)
            counters[c.role] = n + 1
            base = c.role if n == 0 else f"{c.role}{n + 1}"
            left, right = (i, j) if c.tip[0] > 0 else (j, i)
            chains[left].name, chains[right].name = f"{base}.L", f"{base}.R"
            chains[left].mirror, chains[right].mirror = right, left
        else:
            n = counters.get(c.role + "_", 0)
            counters[c.role + "_"] = n + 1
            c.name = c.role if n == 0 else f"{c.role}{n + 1}"
    return chains


def _ancestor(chains: list[_Chain], a: int, b: int) -> bool:
    """Whether chain ``a`` is ``b`` or one of its ancestors."""
    while b >= 0:
        if a == b:
            return True
        b = chains[b].parent
    return False


def _height(reeb: _Reeb, children, start: int) -> float:
    best, stack = reeb.f[start], [start]
    while stack:
        u = stack.pop()
        best = max(best, reeb.f[u])
        stack.extend(children[u])
    return abs(best - reeb.f[start])


def _path(reeb: _Reeb, adj, a: int, b: int) -> list[int]:
    """The tree path from ``a`` to ``b``."""
    prev = {a: -1}
    queue = [a]
    while queue and b not in prev:
        nxt = []
        for u in queue:
            for w in adj.get(u, []):
                if w not in prev:
                    prev[w] = u
                    nxt.append(w)
        queue = nxt
    out = [b]
    while prev.get(out[-1], -1) >= 0:
        out.append(prev[out[-1]])
    return out[::-1]


def _meeting(pa: list[int], pb: list[int]) -> int:
    """The first node that two paths to the same end share."""
    shared = set(pb)
    return next(n for n in pa if n in shared)


def _junction_on(path: list[int], adj) -> int:
    return next((n for n in path[1:] if len(adj.get(n, [])) >= 3), path[-1])


def _polyline(reeb: _Reeb, chain: _Chain) -> np.ndarray:
    pts = reeb.pos[chain.nodes]
    if len(pts) >= 3:  # light smoothing of the ring centroids, ends kept
        pts = pts.copy()
        pts[1:-1] = 0.25 * reeb.pos[chain.nodes[:-2]] + 0.5 * pts[1:-1] + 0.25 * reeb.pos[chain.nodes[2:]]
    if np.linalg.norm(chain.tip - pts[-1]) > 1e-9:
        pts = np.vstack([pts, chain.tip[None]])
    # Four points per segment, so that joints can fall between ring centroids.
    t = np.linspace(0, len(pts) - 1, 4 * (len(pts) - 1) + 1)
    k = np.minimum(t.astype(int), len(pts) - 2)
    return pts[k] + (t - k)[:, None] * (pts[k + 1] - pts[k]) if len(pts) > 1 else pts


def _arc(line: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))])


def _project(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Arc positions ``(P,)`` along polyline ``line`` of the closest points to ``points``."""
    from ..geometry.measure import point_segment_distance

    if len(line) < 2:
        return np.zeros(len(points))
    d, t = point_segment_distance(points, line[:-1], line[1:])
    k = d.argmin(1)
    cum = _arc(line)
    return cum[k] + t[np.arange(len(points)), k] * (cum[k + 1] - cum[k])


def _bones(reeb: _Reeb, chains: list[_Chain], diag: float, options: RigOptions):
    """Bones along each chain, and for each chain the arc positions of its Reeb nodes and of
    its joints ``{chain: ((N,), (J,))}``."""
    min_len = options.min_bone_length * diag
    lines = [_polyline(reeb, c) for c in chains]
    for ci, c in enumerate(chains):  # a mirrored pair follows the longer of its two lines
        m = c.mirror
        if m > ci and _arc(lines[m])[-1] > _arc(lines[ci])[-1]:
            lines[ci] = lines[m] * [-1.0, 1.0, 1.0]
        elif m > ci:
            lines[m] = lines[ci] * [-1.0, 1.0, 1.0]
    node_s = [_project(reeb.pos[c.nodes], line) for c, line in zip(chains, lines)]
    fixed = []
    for ci, line in enumerate(lines):
        at = [_project(reeb.pos[[o.attach]], line)[0] for o in chains if o.parent == ci]
        cum = _arc(line)
        fixed.append(sorted({int(np.abs(cum - a).argmin()) for a in at}))
    wanted = [options.spine_bones if c.role == "spine" else options.limb_bones for c in chains]
    while True:
        cuts = []
        for ci, c in enumerate(chains):
            if 0 <= c.mirror < ci:
                cuts.append(cuts[c.mirror])
            else:
                cuts.append(_chain_joints(lines[ci], wanted[ci], fixed[ci], min_len))
        total = sum(len(k) - 1 for k in cuts)
        if total <= options.max_bones or all(w <= 1 for w in wanted):
            break
        wanted = [max(1, w - 1) for w in wanted]
    if total > options.max_bones:
        raise ValueError(f"the shape has {len(chains)} limbs, more than max_bones={options.max_bones}")
    heads, tails, radii, parents, names, chain_ids = [], [], [], [], [], []
    joint_s, first_bone = [], {}
    for ci, (c, line, k) in enumerate(zip(chains, lines, cuts)):
        pts = line[k]
        js = _arc(line)[k]
        joint_s.append(js)
        first_bone[ci] = len(heads)
        parent = -1
        if c.parent >= 0:
            s_at = _project(reeb.pos[[c.attach]], lines[c.parent])[0]
            pj = joint_s[c.parent]
            parent = first_bone[c.parent] + int(np.clip(np.searchsorted(pj, s_at, side="right") - 1, 0, len(pj) - 2))
        r_nodes = reeb.radius[c.nodes]
        r_joint = np.interp(js, node_s[ci], r_nodes) if len(r_nodes) > 1 else np.full(len(js), r_nodes[0])
        for b in range(len(k) - 1):
            heads.append(pts[b])
            tails.append(pts[b + 1])
            radii.append((r_joint[b], r_joint[b + 1]))
            parents.append(parent)
            names.append(_bone_name(c.name, b))
            chain_ids.append(ci)
            parent = len(heads) - 1
    heads, tails = np.array(heads), np.array(tails)
    bones = Bones(
        heads,
        tails,
        _up_vectors(heads, tails),
        np.array(radii),
        np.array(parents),
        names,
        np.array(chain_ids),
        np.ones(len(heads), dtype=bool),
    )
    return bones, list(zip(node_s, joint_s))


def _bone_name(chain: str, i: int) -> str:
    """``spine``, ``spine.001``; ``leg.L``, ``leg.L.001`` (Blender's mirror-friendly names)."""
    return chain if i == 0 else f"{chain}.{i:03d}"


def _weights(reeb: _Reeb, chains: list[_Chain], bones: Bones, node_s, vown: np.ndarray, vf: np.ndarray):
    """Each vertex's weights from its arc position along its own chain."""
    n_nodes = len(reeb.f)
    chain_of = np.full(n_nodes, -1)
    s_of = np.zeros(n_nodes)
    slope = np.ones(n_nodes)
    for ci, c in enumerate(chains):
        s_nodes = node_s[ci][0]
        for k, n in enumerate(c.nodes):
            if chain_of[n] < 0:
                chain_of[n] = ci
                s_of[n] = s_nodes[k]
                nb = c.nodes[k + 1] if k + 1 < len(c.nodes) else (c.nodes[k - 1] if k > 0 else n)
                df = reeb.f[nb] - reeb.f[n]
                slope[n] = (1.0 if df >= 0 else -1.0) * (1.0 if k + 1 < len(c.nodes) else -1.0)
    for ci, c in enumerate(chains):
        for n in c.extra:
            if chain_of[n] < 0:
                chain_of[n], s_of[n], slope[n] = ci, 0.0, 0.0
    # Nodes off every chain (a fold that was not on any path) take their nearest chain node.
    missing = np.flatnonzero(chain_of < 0)
    if len(missing):
        on = np.flatnonzero(chain_of >= 0)
        near = on[np.linalg.norm(reeb.pos[missing][:, None] - reeb.pos[on][None], axis=-1).argmin(1)]
        chain_of[missing], s_of[missing], slope[missing] = chain_of[near], s_of[near], 0.0
    vchain = chain_of[vown]
    s = s_of[vown] + slope[vown] * (vf - reeb.f[vown])
    w = np.zeros((len(vown), len(bones)))
    for ci in range(len(chains)):
        sel = np.flatnonzero(vchain == ci)
        ids = np.flatnonzero(bones.chains == ci)
        cuts = node_s[ci][1]
        length = np.diff(cuts)
        sv = np.clip(s[sel], 0, cuts[-1])
        b = np.clip(np.searchsorted(cuts, sv, side="right") - 1, 0, len(ids) - 1)
        w[sel, ids[b]] = 1.0
        # Blend across each joint, over a quarter of the shorter bone on each side.
        for j in range(1, len(cuts) - 1):
            h = BLEND * min(length[j - 1], length[j])
            t = np.clip((sv - (cuts[j] - h)) / max(2 * h, 1e-12), 0, 1)
            near = (sv > cuts[j] - h) & (sv < cuts[j] + h)
            r = sel[near]
            w[r] = 0.0
            w[r, ids[j - 1]] = 1 - t[near]
            w[r, ids[j]] = t[near]
        pb = int(bones.parents[ids[0]])
        if pb >= 0:  # a limb's root blends with the bone it hangs from
            h = BLEND * length[0]
            near = sv < h
            t = 0.5 + 0.5 * sv[near] / max(h, 1e-12)
            r = sel[near]
            w[r] *= t[:, None]
            w[r, pb] += 1 - t
    w /= np.maximum(w.sum(1, keepdims=True), 1e-12)
    return w, vchain


def implausible_weights(rig: Rig, weights: np.ndarray, share: float = 0.25) -> np.ndarray:
    """``(V,)`` bool: vertices with no weight, or with more than ``share`` of their weight in
    ``weights`` ``(V, B)`` on bones of other limbs than their own (``Rig.allowed``). Blender's
    bone heat sometimes gives part of a body to a limb's bones (a belly that follows a raised
    arm, ears that follow a leg); this tells such a result from a sound one."""
    w = np.asarray(weights, dtype=np.float64)
    total = w.sum(1)
    off = (w * ~rig.allowed()).sum(1)
    return (total <= 0) | (off > share * np.maximum(total, 1e-12))


def component_roots(skel: SkeletalMesh) -> np.ndarray:
    """One vertex per connected part of the skeletal mesh: its largest sphere ``(P,)`` int64."""
    g = nx.Graph()
    g.add_nodes_from(range(skel.num_vertices))
    g.add_edges_from(skel.all_edges().tolist())
    return np.array([max(c, key=lambda n: skel.radii[n]) for c in nx.connected_components(g)], dtype=np.int64)
