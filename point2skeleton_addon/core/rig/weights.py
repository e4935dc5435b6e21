"""Skin weights along the chains: a vertex follows the bones of its own branch at its arc
position along it (from ``f``), blended linearly at joints and from the parent bone at a limb's
root (from none where the limb leaves it, so that no edge there tears when the limb turns), then
diffused along the surface (``smoothed``); ``implausible_weights`` tells other weights
(Blender's bone heat) that cross limbs."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.sparse import coo_matrix, diags, identity
from scipy.sparse.csgraph import dijkstra
from scipy.sparse.linalg import splu

from ..geometry.measure import point_segment_distance
from ..skeleton.skeletal_mesh import face_edges
from .chains import Chain
from .layout import Bones, Rig
from .reeb import Reeb

BLEND = 0.25  # joint blends span this fraction of the shorter adjacent bone on each side
SMOOTH = 0.02  # weights are diffused over the surface about this fraction of the diagonal
INFLUENCES = 4  # the smoothed weights keep at most this many bones per vertex
MIN_WEIGHT = 0.01  # and none lighter than this
ROOT_BLEND = 0.5  # a limb's weight grows from 0 where it leaves its parent over this fraction of its first bone
LEVER = 0.5  # or, where a limb's region meets the body farther off, over this share of its distance to the root


def surface_weights(
    reeb: Reeb,
    chains: list[Chain],
    bones: Bones,
    node_s: list,
    vown: np.ndarray,
    vf: np.ndarray,
    edge: Callable[[np.ndarray], np.ndarray] | None = None,
    claimed: dict[int, np.ndarray] | None = None,
    vertices: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Each vertex's weights ``(V, B)`` (rows sum to 1) from its arc position along its own
    chain, and its chain ``(V,)``. ``node_s``: ``place_bones``' arc positions of each chain's
    nodes and joints; ``vown`` ``(V,)``: each vertex's kept node; ``vf`` ``(V,)``: its ``f``;
    ``edge``: given the vertices' chains, each vertex's distance along the surface to where its
    chain's region meets a chain that does not hang from it (``region_edge_distance``): a
    limb's weight grows from there, not from its arc position, so that where a limb's region
    touches the body off its root (a flank), the skin on both sides follows the same bone.
    ``claimed``: vertex indices by chain that follow that chain whatever their node (an arm's
    skin above the armpit, ``shoulders``), at the arc position of their nearest point on its
    bones (``vertices`` ``(V, 3)``, needed with it)."""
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
        for n, like in c.extra.items():
            if chain_of[n] < 0:
                chain_of[n], s_of[n], slope[n] = ci, s_of[like], 0.0
    # Nodes off every chain (a fold that was not on any path) take their nearest chain node.
    missing = np.flatnonzero(chain_of < 0)
    if len(missing):
        on = np.flatnonzero(chain_of >= 0)
        near = on[np.linalg.norm(reeb.pos[missing][:, None] - reeb.pos[on][None], axis=-1).argmin(1)]
        chain_of[missing], s_of[missing], slope[missing] = chain_of[near], s_of[near], 0.0
    vchain = chain_of[vown]
    s = s_of[vown] + slope[vown] * (vf - reeb.f[vown])
    for ci, ids in (claimed or {}).items():
        if len(ids) and vertices is not None:
            vchain[ids], s[ids] = ci, _bone_arc(vertices[ids], bones, node_s[ci][1], ci)
    from_edge = edge(vchain) if edge is not None else None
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
        if pb >= 0:  # a limb's root blends from the bone it hangs from, with no step where it leaves it
            h = np.full(len(sel), ROOT_BLEND * length[0])
            if vertices is not None and chains[ci].parent == 0:  # a limb off the body: wider far from its root
                h = np.maximum(h, LEVER * np.linalg.norm(vertices[sel] - bones.heads[ids[0]], axis=1))
            ev = sv if from_edge is None else from_edge[sel]
            near = ev < h
            t = ev[near] / np.maximum(h[near], 1e-12)
            r = sel[near]
            w[r] *= t[:, None]
            w[r, pb] += 1 - t
    w /= np.maximum(w.sum(1, keepdims=True), 1e-12)
    return w, vchain


def _bone_arc(points: np.ndarray, bones: Bones, joints: np.ndarray, ci: int) -> np.ndarray:
    """``(K,)``: the arc positions along chain ``ci`` (its joints' arc positions ``joints``)
    of the nearest points of its bones to ``points`` ``(K, 3)``."""
    ids = np.flatnonzero(bones.chains == ci)
    d, t = point_segment_distance(points, bones.heads[ids], bones.tails[ids])
    k = d.argmin(1)
    return joints[k] + t[np.arange(len(points)), k] * (joints[k + 1] - joints[k])


def _below(chains: list[Chain]) -> np.ndarray:
    """``(C, C)`` bool: ``below[a, b]``, chain b is chain a or hangs from it."""
    below = np.zeros((len(chains), len(chains)), dtype=bool)
    for b in range(len(chains)):
        a = b
        while a >= 0:
            below[a, b] = True
            a = chains[a].parent
    return below


def region_edge_distance(
    cluster: np.ndarray, edges: np.ndarray, lengths: np.ndarray, chains: list[Chain], vchain: np.ndarray
) -> np.ndarray:
    """``(V,)``: each vertex's distance along the clustered surface (``cluster`` ``(V,)``, the
    clusters' ``edges`` ``(E, 2)`` and ``lengths``) to the nearest cluster of its own chain
    (``vchain`` ``(V,)``) that touches a cluster of a chain that does not hang from it; inf
    where its region touches none (the spine's)."""
    n = int(cluster.max()) + 1
    cchain = np.full(n, -1)
    cchain[cluster] = vchain  # a cluster's vertices share their node, so their chain
    below = _below(chains)
    ca, cb = cchain[edges[:, 0]], cchain[edges[:, 1]]
    crossing = (ca != cb) & (ca >= 0) & (cb >= 0)
    edge_a = crossing & ~below[ca, cb]
    edge_b = crossing & ~below[cb, ca]
    sources = np.unique(np.concatenate([edges[edge_a, 0], edges[edge_b, 1]]))
    inside = (ca == cb) & (ca >= 0)
    out = np.full(n, np.inf)
    if len(sources):
        g = coo_matrix((lengths[inside], (edges[inside, 0], edges[inside, 1])), shape=(n, n)).tocsr()
        out = dijkstra(g, directed=False, indices=sources, min_only=True)
    return out[cluster]


def vertex_edge_distance(
    vertices: np.ndarray, edges: np.ndarray, chains: list[Chain], vchain: np.ndarray
) -> np.ndarray:
    """``(V,)``: as ``region_edge_distance``, but along the mesh's own ``edges`` ``(E, 2)``
    between ``vertices`` ``(V, 3)``: each vertex's distance to the nearest vertex of its own
    chain (``vchain`` ``(V,)``) with a neighbour of a chain that does not hang from it; inf
    where there is none. For regions that do not follow the clusters (an arm's skin above the
    armpit, taken from the spine's clusters vertex by vertex), whose border with the body the
    clusters do not see."""
    below = _below(chains)
    ca, cb = vchain[edges[:, 0]], vchain[edges[:, 1]]
    crossing = (ca != cb) & (ca >= 0) & (cb >= 0)
    sources = np.unique(np.concatenate([edges[crossing & ~below[ca, cb], 0], edges[crossing & ~below[cb, ca], 1]]))
    inside = ca == cb
    n = len(vertices)
    if not len(sources):
        return np.full(n, np.inf)
    e = edges[inside]
    length = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
    g = coo_matrix((np.maximum(length, 1e-12), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    return dijkstra(g, directed=False, indices=sources, min_only=True)


def smoothed(weights: np.ndarray, vertices: np.ndarray, faces: np.ndarray, diag: float) -> np.ndarray:
    """``weights`` ``(V, B)`` diffused along the surface over about SMOOTH of the diagonal
    ``diag`` (rows still summing to 1), so that no edge straddles a step between two chains'
    weights: a step tears the edge when one side turns (a vertex of the back beside one of a
    leg, where their regions meet off the leg's root). One implicit heat step, ``(I + t L) w =
    w0`` with the edges' Laplacian weighted by 1 / length^2, so that the spread is a distance
    whatever the mesh's density (its tiny edges near a claw as much as its long ones); then at
    most INFLUENCES bones per vertex, none under MIN_WEIGHT, each weight faded to 0 where it is
    cut (continuous over the surface: no edge straddles a step however short it is)."""
    e = np.unique(face_edges(faces), axis=0)
    n = len(vertices)
    if len(e) == 0:
        return weights
    length = np.maximum(np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1), 1e-4 * diag)
    k = 1.0 / length**2
    a = coo_matrix((np.r_[k, k], (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(n, n)).tocsr()
    lap = diags(np.asarray(a.sum(1)).ravel()) - a
    t = 0.25 * (SMOOTH * diag) ** 2
    solve = splu((identity(n, format="csc") + t * lap).tocsc())
    w = solve.solve(np.asarray(weights, dtype=np.float64))
    w = np.clip(w, 0.0, None)
    w /= np.maximum(w.sum(1, keepdims=True), 1e-12)
    # At most INFLUENCES bones per vertex, none under MIN_WEIGHT (the vertex's own best kept):
    # every weight less the larger of MIN_WEIGHT and the next bone's past INFLUENCES, so that a
    # weight fades to 0 where it is cut instead of stepping there. A step of even MIN_WEIGHT
    # tears the short edges of a dense mesh (a 1 % step of an arm's turn across a 2 mm edge).
    cut = np.full(len(w), MIN_WEIGHT)
    if w.shape[1] > INFLUENCES:
        cut = np.maximum(cut, np.partition(w, -INFLUENCES - 1, axis=1)[:, -INFLUENCES - 1])
    cut = np.minimum(cut, 0.5 * w.max(1))
    w = np.clip(w - cut[:, None], 0.0, None)
    return w / np.maximum(w.sum(1, keepdims=True), 1e-12)


def implausible_weights(rig: Rig, weights: np.ndarray, share: float = 0.25) -> np.ndarray:
    """``(V,)`` bool: vertices with no weight, or with more than ``share`` of their weight in
    ``weights`` ``(V, B)`` on bones of other limbs than their own (``Rig.allowed``). Blender's
    bone heat sometimes gives part of a body to a limb's bones (a belly that follows a raised
    arm, ears that follow a leg); this tells such a result from a sound one."""
    w = np.asarray(weights, dtype=np.float64)
    total = w.sum(1)
    off = (w * ~rig.allowed()).sum(1)
    return (total <= 0) | (off > share * np.maximum(total, 1e-12))
