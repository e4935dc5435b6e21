"""Bones from a skeletal mesh (paper §3, "Structure awareness"), and radius-aware skin weights.

Curve parts become bone chains between junctions and end points; each sheet (faces connected
by edges) contributes its medial curve, a polyline along its principal axis, unless it is a
ribbon around a curve (its triangles lower than their spheres), which counts as curve. From
that graph, ``limb_tree`` keeps one shortest path per limb. Graph algorithms are networkx's
(bundled with torch); geometry is vectorized numpy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import networkx as nx
import numpy as np

from .geometry import point_segment_distance
from .skeletal_mesh import SkeletalMesh, face_edges


@dataclass(frozen=True)
class RigOptions:
    """``max_bones``: at most this many bones (short bones are merged, and connector bones
    dropped when the merged chains alone still exceed it).
    ``min_bone_length``: shorter bones are merged, as a fraction of the bounding-box diagonal.
    ``min_branch_length``: an end branch is kept only where it sticks out of the rest of the
    tree by more than this many radii (of the tree's sphere nearest to its end).
    ``junction_merge``: two junctions joined by a chain shorter than this many times the sum of
    their radii become one (a noisy skeleton often splits one junction, e.g. a shoulder, in two).
    ``root``: "center" (the most central junction), "radius" (the largest-radius junction) or a
    skeletal vertex index."""

    max_bones: int = 64
    min_bone_length: float = 0.04
    min_branch_length: float = 2.5
    junction_merge: float = 2.0
    root: str | int = "center"


@dataclass
class Bones:
    """Bones ``(B,)``: heads and tails ``(B, 3)``, the up vectors ``(B, 3)`` that fix their roll,
    radii at head and tail ``(B, 2)``, parent index ``(B,)`` (-1 for none), names, the chain
    index of each bone, and whether it deforms ``(B,)`` bool (a chain's connector inside its
    junction's sphere does not). Units are the skeletal mesh's."""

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


COLLAPSED_HEIGHT = 1.0  # a sheet whose triangles are mostly lower than this many radii is a curve
LONG_LINK = 2.0  # links longer than this many times their two radii are left out (parts are rejoined)


def _sheets(skel: SkeletalMesh) -> list[np.ndarray]:
    """The face indices of each sheet: faces connected through shared edges."""
    g = nx.Graph()
    f = skel.faces
    g.add_nodes_from(range(len(f)))
    e = face_edges(f)
    key = e[:, 0] * skel.num_vertices + e[:, 1]
    order = np.argsort(key, kind="stable")
    same = key[order][1:] == key[order][:-1]
    face_of = order // 3
    g.add_edges_from(zip(face_of[:-1][same].tolist(), face_of[1:][same].tolist()))
    return [np.array(sorted(c)) for c in nx.connected_components(g)]


def _is_collapsed(skel: SkeletalMesh, faces: np.ndarray) -> bool:
    """Whether a sheet is a ribbon around a curve rather than a surface: its triangles' heights
    (twice the area over the longest edge) are mostly smaller than their spheres' radii, as when
    the spheres of a tube sit on its axis."""
    c = skel.centers.astype(np.float64)[faces]  # (F, 3, 3)
    area2 = np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)
    longest = np.linalg.norm(c - c[:, [1, 2, 0]], axis=2).max(1)
    height = area2 / np.maximum(longest, 1e-12)
    return bool(np.median(height / np.maximum(skel.radii[faces].mean(1), 1e-12)) < COLLAPSED_HEIGHT)


def _medial_polyline(points: np.ndarray, radii: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Polyline nodes ``(S, 3)`` and radii ``(S,)`` along the principal axis of a sheet."""
    mean = points.mean(0)
    _, _, vt = np.linalg.svd(points - mean, full_matrices=False)
    t = (points - mean) @ vt[0]
    count = int(np.clip(np.ceil((t.max() - t.min()) / step), 1, 16)) + 1
    edges = np.linspace(t.min(), t.max(), count)
    nodes = mean + edges[:, None] * vt[0]
    # Each node sits at the mean cross-section position and radius of the vertices near it.
    w = np.exp(-(((t[None] - edges[:, None]) / max(step, 1e-12)) ** 2))  # (S, V)
    w /= w.sum(1, keepdims=True)
    cross = points - t[:, None] * vt[0]
    nodes = nodes - mean + w @ cross
    return nodes, w @ radii


def skeleton_graph(skel: SkeletalMesh, options: RigOptions = RigOptions()) -> tuple[nx.Graph, np.ndarray, np.ndarray]:
    """A connected graph over curve vertices and sheet medial curves: (graph, positions
    ``(P, 3)``, radii ``(P,)``), edges weighted by length.

    Nodes ``0..N-1`` are skeletal vertices, then the medial nodes of the surface-like sheets
    (whose own vertices stay unused). Ribbon-like sheets (``_is_collapsed``) count as curves: their
    triangle edges join the graph. Disconnected parts are joined by their shortest links.
    """
    c = skel.centers.astype(np.float64)
    r = skel.radii.astype(np.float64)
    diag = float(np.linalg.norm(c.max(0) - c.min(0))) or 1.0
    pos, rad = [c], [r]
    g = nx.Graph()
    in_sheet = np.zeros(len(c), dtype=bool)
    redirect = np.arange(len(c))
    curve_edges = [skel.edges]
    if len(skel.faces):
        offset = len(c)
        for sheet in _sheets(skel):
            faces = skel.faces[sheet]
            verts = np.unique(faces)
            if _is_collapsed(skel, faces):
                curve_edges.append(face_edges(faces))
                continue
            step = max(options.min_bone_length * diag, 2 * r[verts].mean())
            nodes, nr = _medial_polyline(c[verts], r[verts], step)
            ids = np.arange(offset, offset + len(nodes))
            g.add_nodes_from(ids.tolist())
            g.add_edges_from(zip(ids[:-1].tolist(), ids[1:].tolist()))
            d = np.linalg.norm(c[verts][:, None] - nodes[None], axis=-1)
            redirect[verts] = ids[d.argmin(1)]
            in_sheet[verts] = True
            pos.append(nodes)
            rad.append(nr)
            offset += len(nodes)
    pos, rad = np.concatenate(pos), np.concatenate(rad)
    used = np.unique(np.concatenate([np.flatnonzero(~in_sheet), np.arange(len(c), len(pos))]))
    g.add_nodes_from(np.flatnonzero(~in_sheet).tolist())
    e = redirect[np.concatenate(curve_edges).astype(np.int64).reshape(-1, 2)]
    e = e[e[:, 0] != e[:, 1]]
    # A link between spheres far apart for their size cuts across the shape: not followed.
    near = np.linalg.norm(pos[e[:, 0]] - pos[e[:, 1]], axis=1) <= LONG_LINK * (rad[e[:, 0]] + rad[e[:, 1]])
    g.add_edges_from(e[near].tolist())
    # Join the connected parts by their closest node pairs (a spanning tree over the parts).
    parts = [np.array(sorted(p)) for p in nx.connected_components(g)]
    if len(parts) > 1:
        label = np.full(len(pos), -1)
        for i, p in enumerate(parts):
            label[p] = i
        nodes = used[label[used] >= 0]
        d = np.linalg.norm(pos[nodes][:, None] - pos[nodes][None], axis=-1)
        d[label[nodes][:, None] == label[nodes][None]] = np.inf
        la = lb = label[nodes]
        comp = np.full((len(parts), len(parts)), np.inf)
        np.minimum.at(comp, (la[:, None].repeat(len(nodes), 1), la[None].repeat(len(nodes), 0)), d)
        meta = nx.from_numpy_array(np.where(np.isfinite(comp), comp, 0))
        for pa, pb in nx.minimum_spanning_edges(meta, data=False):
            block = np.where((la[:, None] == pa) & (lb[None] == pb), d, np.inf)
            i, j = np.unravel_index(block.argmin(), block.shape)
            g.add_edge(int(nodes[i]), int(nodes[j]))
    for u, v in g.edges:
        g.edges[u, v]["weight"] = float(np.linalg.norm(pos[u] - pos[v]))
    return g, pos, rad


def _walk(tree: nx.Graph, start: int, first: int) -> list[int]:
    """The path from ``start`` through its neighbour ``first`` on to the next node whose degree
    is not 2 (a junction or an end)."""
    path = [start, first]
    while tree.degree(path[-1]) == 2:
        a, b = tree.neighbors(path[-1])
        path.append(b if a == path[-2] else a)
    return path


def _path_length(tree: nx.Graph, path: list[int]) -> float:
    return sum(tree.edges[a, b]["weight"] for a, b in zip(path[:-1], path[1:]))


def _chains(tree: nx.Graph, root: int) -> list[list[int]]:
    """Paths between key nodes (root, junctions, ends), each ordered away from the root, in
    breadth-first order so that a chain's parent chain comes before it."""
    chains = []
    for start, nxt in nx.bfs_edges(tree, root):
        if start != root and tree.degree(start) == 2:
            continue
        chains.append(_walk(tree, start, nxt))
    return chains


def _pick_root(tree: nx.Graph, rad: np.ndarray, root: str | int) -> int:
    if isinstance(root, int | np.integer):
        if root not in tree:
            raise ValueError(f"root vertex {root} is not on the curve skeleton")
        return int(root)
    # Without junctions the skeleton is one path: root it at an end so that it is one chain.
    junctions = [n for n in tree if tree.degree(n) >= 3] or [n for n in tree if tree.degree(n) <= 1]
    if root == "radius":
        return max(junctions, key=lambda n: rad[n])
    if root != "center":
        raise ValueError(f"root must be 'center', 'radius' or a vertex index, got {root!r}")
    lengths = dict(nx.all_pairs_dijkstra_path_length(tree))
    ecc = cast(dict, nx.eccentricity(tree, sp=lengths))  # pyright: ignore[reportArgumentType]
    return min(junctions, key=lambda n: (ecc[n], -rad[n]))


def limb_tree(g: nx.Graph, pos: np.ndarray, rad: np.ndarray, options: RigOptions = RigOptions()) -> nx.Graph:
    """A tree of one path per limb: the graph's longest shortest path, then, greedily, the path
    from the tree to the node that sticks out of it most, while that node is farther from the
    tree (straight-line, to its nearest segment) than ``min_branch_length`` radii interpolated
    there.

    A limb joins where its shortest path meets the tree, so junctions fall where branches part;
    the side strands of a ribbon and small bumps stay within about a radius of the tree and are
    left out.
    """
    lengths = dict(nx.all_pairs_dijkstra_path_length(g))
    u, v = max(((a, b) for a in sorted(lengths) for b in lengths[a]), key=lambda ab: lengths[ab[0]][ab[1]])
    tree = nx.Graph()
    nodes = np.array(sorted(g))
    path = cast(list, nx.dijkstra_path(g, u, v))
    while True:
        tree.add_weighted_edges_from((a, b, g.edges[a, b]["weight"]) for a, b in zip(path[:-1], path[1:]))
        if not tree.number_of_edges():
            return tree
        a, b = np.array(list(tree.edges)).T
        d, t = point_segment_distance(pos[nodes], pos[a], pos[b])  # (P, E)
        rows, nearest = np.arange(len(nodes)), d.argmin(1)
        protrusion, t = d[rows, nearest], t[rows, nearest]
        radius = (1 - t) * rad[a[nearest]] + t * rad[b[nearest]]
        best = int((protrusion / np.maximum(options.min_branch_length * radius, 1e-12)).argmax())
        if protrusion[best] <= options.min_branch_length * radius[best]:
            return tree
        _, path = nx.multi_source_dijkstra(g, set(tree), target=int(nodes[best]))


def _short_junction_chain(tree: nx.Graph, rad: np.ndarray, options: RigOptions) -> list[int] | None:
    """The first chain between two junctions shorter than ``junction_merge`` times the sum of
    their radii, or None."""
    for a in [n for n in tree if tree.degree(n) >= 3]:
        for first in tree.neighbors(a):
            path = _walk(tree, a, first)
            b = path[-1]
            if b != a and tree.degree(b) >= 3 and _path_length(tree, path) < options.junction_merge * (rad[a] + rad[b]):
                return path
    return None


def _merge_junctions(tree: nx.Graph, pos: np.ndarray, rad: np.ndarray, options: RigOptions) -> nx.Graph:
    """Contract each chain between two junctions that is shorter than ``junction_merge`` times
    the sum of their radii into the junction of larger radius."""
    tree = tree.copy()
    while (path := _short_junction_chain(tree, rad, options)) is not None:
        a, b = path[0], path[-1]
        keep, drop = (a, b) if rad[a] >= rad[b] else (b, a)
        moved = [m for m in tree.neighbors(drop) if m not in path]
        tree.add_weighted_edges_from((keep, m, float(np.linalg.norm(pos[keep] - pos[m]))) for m in moved)
        tree.remove_nodes_from([n for n in path if n != keep])
    return tree


def _split_chain(points: np.ndarray, min_len: float) -> list[tuple[int, int]]:
    """Bone (start, end) index pairs along a chain polyline, merging segments shorter than min_len."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cum = np.concatenate([[0], np.cumsum(seg)])
    total = cum[-1]
    count = int(np.clip(total // max(min_len, 1e-12), 1, len(points) - 1))
    targets = np.linspace(0, total, count + 1)[1:-1]
    cuts = np.unique(np.concatenate([[0], np.searchsorted(cum, targets), [len(points) - 1]]))
    return list(zip(cuts[:-1].tolist(), cuts[1:].tolist()))


def _up_vectors(heads: np.ndarray, tails: np.ndarray) -> np.ndarray:
    """Unit vectors orthogonal to each bone from world Z (world Y for near-vertical bones)."""
    d = tails - heads
    d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    ref = np.where(np.abs(d[:, 2:3]) > 0.9, [[0.0, 1.0, 0.0]], [[0.0, 0.0, 1.0]])
    up = ref - (ref * d).sum(1, keepdims=True) * d
    return up / np.maximum(np.linalg.norm(up, axis=1, keepdims=True), 1e-12)


def build_bones(skel: SkeletalMesh, options: RigOptions = RigOptions()) -> Bones:
    """Bone chains for a skeletal mesh.

    Raises:
        ValueError: the skeleton is empty or has no edges or faces to follow.
    """
    if skel.num_vertices == 0:
        raise ValueError("the skeletal mesh is empty")
    if len(skel.edges) == 0 and len(skel.faces) == 0:
        raise ValueError("the skeletal mesh has no edges or faces to build bones along")
    graph, pos, rad = skeleton_graph(skel, options)
    tree = _merge_junctions(limb_tree(graph, pos, rad, options), pos, rad, options)
    root = _pick_root(tree, rad, options.root)
    chains = _chains(tree, root)
    diag = float(np.linalg.norm(pos.max(0) - pos.min(0))) or 1.0
    if len(chains) > options.max_bones:
        raise ValueError(f"the skeleton has {len(chains)} branches, more than max_bones={options.max_bones}")
    connectors = [_connector(tree, pos, rad, ch) for ch in chains]
    for use_connectors in (True, False):
        starts = [k if use_connectors else 0 for k in connectors]
        budget = options.max_bones - sum(k > 0 for k in starts)
        min_len = options.min_bone_length * diag
        while True:
            pieces = [[(k + a, k + b) for a, b in _split_chain(pos[ch[k:]], min_len)] for ch, k in zip(chains, starts)]
            if sum(map(len, pieces)) <= budget or all(len(p) == 1 for p in pieces):
                break
            min_len *= 1.25
        if sum(map(len, pieces)) <= budget:
            break
    heads, tails, radii, parents, names, chain_ids, deform = [], [], [], [], [], [], []
    last_bone_at: dict[int, int] = {}
    for ci, (chain, cuts, k) in enumerate(zip(chains, pieces, starts)):
        parent = last_bone_at.get(chain[0], -1)
        for bi, (a, b) in enumerate(([(0, k)] if k else []) + cuts):
            heads.append(pos[chain[a]])
            tails.append(pos[chain[b]])
            radii.append((rad[chain[a]], rad[chain[b]]))
            parents.append(parent)
            names.append(f"branch_{ci:02d}.{bi:03d}")
            chain_ids.append(ci)
            deform.append(not (k and bi == 0))
            parent = len(heads) - 1
        last_bone_at[chain[-1]] = parent
    heads, tails = np.array(heads), np.array(tails)
    return Bones(
        heads,
        tails,
        _up_vectors(heads, tails),
        np.array(radii),
        np.array(parents),
        names,
        np.array(chain_ids),
        np.array(deform),
    )


def _connector(tree: nx.Graph, pos: np.ndarray, rad: np.ndarray, chain: list[int]) -> int:
    """For a chain that starts at a junction and has nodes inside the junction's sphere: the
    index of its first node outside, where its deforming bones begin (else 0). The part inside
    becomes a non-deforming connector bone, so that the limb's first bone does not pull the body's
    surface around the junction along with the limb."""
    if tree.degree(chain[0]) < 3 or len(chain) < 3:
        return 0
    out = np.flatnonzero(np.linalg.norm(pos[chain] - pos[chain[0]], axis=1) >= rad[chain[0]])
    k = int(out[0]) if len(out) else 0
    return k if 1 < k < len(chain) - 1 else 0


def _radius_scores(vertices: np.ndarray, bones: Bones) -> np.ndarray:
    """``(M, B)``: each vertex's distance to each bone segment over the radius interpolated there."""
    d, t = point_segment_distance(np.asarray(vertices, dtype=np.float64), bones.heads, bones.tails)
    r = (1 - t) * bones.radii[None, :, 0] + t * bones.radii[None, :, 1]
    return d / np.maximum(r, 1e-9)


def radius_weights(vertices: np.ndarray, bones: Bones, max_influences: int = 4, sharpness: float = 4.0) -> np.ndarray:
    """Skin weights ``(M, B)`` from the distance to each bone segment over the radius interpolated
    there: ``w ∝ (d / r)^-sharpness``, the ``max_influences`` largest kept, rows summing to 1.
    Every vertex gets at least its best deforming bone; non-deforming bones get none."""
    score = _radius_scores(vertices, bones)
    w = np.where(bones.deform[None], np.maximum(score, 1e-6) ** -sharpness, 0.0)
    if bones.heads.shape[0] > max_influences:
        weakest = np.argpartition(w, -max_influences, axis=1)[:, :-max_influences]
        np.put_along_axis(w, weakest, 0.0, axis=1)
    return w / w.sum(1, keepdims=True)


def implausible_weights(
    vertices: np.ndarray, bones: Bones, weights: np.ndarray, factor: float = 3.0, share: float = 0.25
) -> np.ndarray:
    """``(M,)`` bool: vertices with no weight, or with more than ``share`` of their weight in
    ``weights`` ``(M, B)`` on bones more than ``factor`` times as far (distance over radius) as
    their nearest deforming bone. Blender's bone heat sometimes gives part of a body to a limb's
    bones (a belly that follows a raised arm); this tells such a result from a sound one."""
    score = np.where(bones.deform[None], _radius_scores(vertices, bones), np.inf)
    w = np.asarray(weights, dtype=np.float64)
    total = w.sum(1)
    far = score > factor * np.maximum(score.min(1, keepdims=True), 1e-9)
    return (total <= 0) | ((w * far).sum(1) > share * np.maximum(total, 1e-12))


def component_roots(skel: SkeletalMesh) -> np.ndarray:
    """One vertex per connected part of the skeletal mesh: its largest sphere ``(P,)`` int64."""
    g = nx.Graph()
    g.add_nodes_from(range(skel.num_vertices))
    g.add_edges_from(skel.all_edges().tolist())
    return np.array([max(c, key=lambda n: skel.radii[n]) for c in nx.connected_components(g)], dtype=np.int64)
