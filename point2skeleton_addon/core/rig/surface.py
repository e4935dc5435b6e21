"""The surface the rig reads: the union of overlapping closed parts, long edges split, and a
clustered copy of the mesh (grid cells of the diagonal / ``CELLS``) with its graph of surface
distances (networkx's Dijkstra). Geometry is vectorized numpy."""

from __future__ import annotations

from dataclasses import dataclass, field

import networkx as nx
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..skeleton.skeletal_mesh import face_edges

CELLS = 120  # the surface is clustered into cells of diagonal / CELLS
FLAT = 0.01  # a surface thinner than this fraction of its diagonal is a flat sheet (a drawn silhouette)


def components(n: int, edges: np.ndarray) -> np.ndarray:
    """Connected-component labels ``(n,)`` int (0..K-1, numbered by each component's smallest
    node) of the undirected graph over ``n`` nodes given by ``edges`` ``(E, 2)`` int."""
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    graph = coo_matrix((np.ones(len(e), dtype=np.int8), (e[:, 0], e[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1].astype(np.int64)


def clusters(vertices: np.ndarray, edges: np.ndarray, cell: float) -> np.ndarray:
    """Each vertex's cluster ``(V,)``: the vertices of one grid cell connected inside it."""
    key = cell_keys(vertices, cell)
    same = key[edges[:, 0]] == key[edges[:, 1]]
    return components(len(vertices), edges[same])


def cell_keys(points: np.ndarray, cell: float) -> np.ndarray:
    """An int64 key per point for the grid cell (of size ``cell``, origin at 0) it falls in."""
    k = np.floor(points / cell).astype(np.int64) + (1 << 20)
    return (k[:, 0] << 42) | (k[:, 1] << 21) | k[:, 2]


class Graph:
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


def join_parts(pos: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Edges linking the connected parts of a graph over points ``pos``: each part, from the
    smallest, to its nearest point elsewhere, so that every point is reachable."""
    label = components(len(pos), edges)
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
class Surface:
    """The clustered surface: each vertex's cluster, cluster centroids ``(C, 3)`` and vertex
    counts, cluster edges ``(E, 2)`` with lengths, the cell size, and the vertices on open
    edges ``(O,)`` (a flat shape's outline, an open mesh's rims)."""

    vertices: np.ndarray
    cluster: np.ndarray
    centers: np.ndarray
    counts: np.ndarray
    edges: np.ndarray
    lengths: np.ndarray
    cell: float
    outline: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    def is_flat(self) -> bool:
        """Whether the surface is a flat sheet (thinner than FLAT of its diagonal) with an outline."""
        extent = np.ptp(self.vertices, axis=0)
        return bool(extent.min() <= FLAT * np.linalg.norm(extent)) and len(self.outline) >= 3


def clustered_surface(vertices: np.ndarray, faces: np.ndarray) -> Surface:
    diag = float(np.linalg.norm(vertices.max(0) - vertices.min(0)))
    cell = diag / CELLS
    all_edges = np.sort(face_edges(faces), axis=1)
    edges, uses = np.unique(all_edges, axis=0, return_counts=True)
    cluster = clusters(vertices, edges, cell)
    counts = np.bincount(cluster).astype(np.float64)
    centers = np.stack([np.bincount(cluster, vertices[:, k]) for k in range(3)], axis=1) / counts[:, None]
    ce = np.sort(cluster[edges], axis=1)
    ce = np.unique(ce[ce[:, 0] != ce[:, 1]], axis=0)
    ce = np.vstack([ce, join_parts(centers, ce)])
    lengths = np.linalg.norm(centers[ce[:, 0]] - centers[ce[:, 1]], axis=1)
    outline = np.unique(edges[uses == 1])
    return Surface(vertices, cluster, centers, counts, ce, np.maximum(lengths, 1e-12), cell, outline)


def mirror_clusters(s: Surface) -> np.ndarray | None:
    """Each cluster's mirror image (a cluster in the grid cell of its centroid with x negated,
    -1 where none), or None when fewer than 90 % have one: the shape is not symmetric about x = 0."""
    keys = cell_keys(s.centers, s.cell)
    order = np.argsort(keys)
    mk = cell_keys(s.centers * [-1.0, 1.0, 1.0], s.cell)
    i = np.searchsorted(keys[order], mk).clip(0, len(keys) - 1)
    found = keys[order][i] == mk
    if found.mean() < 0.9:
        return None
    return np.where(found, order[i], -1)


def cluster_gradient(s: Surface, f: np.ndarray) -> np.ndarray:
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


def union_of_parts(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The boolean union (manifold3d) of a mesh made of several closed parts, as vertices and
    triangles; None for one part, or when a part is not closed."""
    label = components(len(v), np.unique(face_edges(f), axis=0))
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


def nearest_targets(points: np.ndarray, targets: np.ndarray, cell: float) -> np.ndarray:
    """For each point ``(P, 3)`` a target ``(T, 3)`` index within about a grid cell of the
    nearest (a target in the same cell, the cell doubled until one is found)."""
    out = np.full(len(points), -1)
    size = cell
    while (out < 0).any() and size < 1e6 * cell:
        todo = np.flatnonzero(out < 0)
        keys = cell_keys(targets, size)
        order = np.argsort(keys)
        k = cell_keys(points[todo], size)
        i = np.searchsorted(keys[order], k).clip(0, len(keys) - 1)
        hit = keys[order][i] == k
        out[todo[hit]] = order[i[hit]]
        size *= 2
    return np.maximum(out, 0)


def subdivide(v: np.ndarray, f: np.ndarray, diag: float) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    out = trimesh.remesh.subdivide_to_size(v, f, diag / CELLS, max_iter=12)
    return np.asarray(out[0], dtype=np.float64), np.asarray(out[1], dtype=np.int64)
