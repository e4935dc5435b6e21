"""Skeletal mesh generation from the initial graph and the GAE's links (paper §3.2).

All steps are vectorized numpy over node pairs and triples. Indices refer to the N skeletal
points; adjacency matrices are ``(N, N)`` bool, symmetric, with an empty diagonal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.measure import (
    MIN_RADIUS,
    ZERO_SQUARED,
    nearest_points,
    point_segment_distance,
    point_triangle_distance,
    sphere_radii,
)
from .skeletal_mesh import SkeletalMesh, face_edges


@dataclass(frozen=True)
class MeshingOptions:
    """``link_threshold``: GAE link probability taken as "connected". ``min_support``: input
    points that must project onto a polygonal loop to fill it. ``support_depth``: how far from
    the loop's plane, in multiples of its largest radius, a point may lie to count."""

    link_threshold: float = 0.5
    min_support: int = 3
    support_depth: float = 1.5


def edges_of(adj: np.ndarray) -> np.ndarray:
    """``(E, 2)`` int64 edges ``i < j`` of an adjacency matrix."""
    return np.argwhere(np.triu(adj, 1))


def triangles(adj: np.ndarray) -> np.ndarray:
    """All 3-cliques ``(F, 3)`` int64, each sorted ``i < j < k``."""
    e = edges_of(adj)
    common = adj[e[:, 0]] & adj[e[:, 1]]
    common &= np.arange(len(adj))[None] > e[:, 1:2]
    row, k = np.nonzero(common)
    return np.column_stack([e[row], k])


def chordless_quads(adj: np.ndarray) -> np.ndarray:
    """Polygonal loops of four nodes ``(Q, 4)`` in cycle order, with neither diagonal linked.

    Each loop is listed once: its smallest node first, the opposite node third.
    """
    n = len(adj)
    a = adj.astype(np.int32)
    two_paths = a @ a
    i, k = np.nonzero(np.triu((two_paths >= 2) & ~adj, 1))
    if len(i) == 0:
        return np.empty((0, 4), dtype=np.int64)
    common = adj[i] & adj[k] & (np.arange(n)[None] > i[:, None])  # (P, N)
    pairs = common[:, :, None] & common[:, None, :] & np.triu(~adj, 1)[None]  # (P, N, N)
    p, j, m = np.nonzero(pairs)
    return np.column_stack([i[p], j, k[p], m])


def loop_support(
    quads: np.ndarray, centers: np.ndarray, radii: np.ndarray, points: np.ndarray, depth: float
) -> np.ndarray:
    """Number of input points ``(Q,)`` that project onto each quad (split along 0-2) within
    ``depth`` times the quad's largest radius from its plane."""
    if len(quads) == 0:
        return np.zeros(0, dtype=np.int64)
    tris = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    a, b, c = (centers[tris[:, m]] for m in range(3))
    n = np.cross(b - a, c - a)
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), ZERO_SQUARED)
    h = ((points[:, None] - a[None]) * n[None]).sum(-1)  # (K, 2Q)
    q = points[:, None] - h[..., None] * n[None]
    inside = np.ones(h.shape, dtype=bool)
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= (np.cross(v - u, q - u[None]) * n[None]).sum(-1) >= 0
    reach = depth * radii[tris].max(1)
    hit = inside & (np.abs(h) <= reach[None])
    q_count = len(quads)
    return (hit[:, :q_count] | hit[:, q_count:]).sum(0)


@dataclass
class MeshTopology:
    """``faces`` ``(F, 3)`` and the curve ``edges`` ``(E, 2)`` that belong to no face."""

    faces: np.ndarray
    edges: np.ndarray


def build_mesh(
    adj: np.ndarray,
    link_prob: np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
    points: np.ndarray,
    options: MeshingOptions = MeshingOptions(),
) -> MeshTopology:
    """Triangle extraction, hole filling and boundary refinement.

    Args:
        adj: ``(N, N)`` bool initial graph (known existing links).
        link_prob: ``(N, N)`` float GAE link probabilities.
        centers: ``(N, 3)`` skeletal points; radii ``(N,)``; points ``(K, 3)`` input points.
    """
    adj = adj.copy()
    np.fill_diagonal(adj, False)
    linked = (link_prob > options.link_threshold) & ~np.eye(len(adj), dtype=bool)
    faces = [triangles(adj)]

    # Hole filling: chordless 4-loops the GAE closes, or that input points cover.
    quads = chordless_quads(adj)
    if len(quads):
        p02 = link_prob[quads[:, 0], quads[:, 2]]
        p13 = link_prob[quads[:, 1], quads[:, 3]]
        support = loop_support(quads, centers, radii, points, options.support_depth)
        fill = (np.maximum(p02, p13) > options.link_threshold) | (support >= options.min_support)
        q = quads[fill]
        use02 = (p02 >= p13)[fill]
        split = np.where(use02[:, None], q, np.roll(q, -1, axis=1))  # diagonal 0-2 of the split
        faces += [split[:, [0, 1, 2]], split[:, [0, 2, 3]]]
        adj[split[:, 0], split[:, 2]] = adj[split[:, 2], split[:, 0]] = True

    # Boundary refinement: link boundary nodes the GAE connects when that closes a triangle
    # on a boundary edge.
    f = np.sort(np.concatenate(faces), axis=1)
    if len(f):
        fe, count = np.unique(face_edges(f), axis=0, return_counts=True)
        boundary = fe[count == 1]
        on_boundary = np.zeros(len(adj), dtype=bool)
        on_boundary[boundary.ravel()] = True
        # Candidate triangles (b0, b1, k): boundary edge b0-b1 plus node k linked by the GAE to
        # one end and already adjacent to the other.
        k_new = linked[boundary[:, 0]] & ~adj[boundary[:, 0]] & adj[boundary[:, 1]] & on_boundary[None]
        k_new2 = linked[boundary[:, 1]] & ~adj[boundary[:, 1]] & adj[boundary[:, 0]] & on_boundary[None]
        r1, k1 = np.nonzero(k_new)
        r2, k2 = np.nonzero(k_new2)
        new = np.concatenate(
            [
                np.column_stack([boundary[r1], k1]),
                np.column_stack([boundary[r2, ::-1], k2]),
            ]
        )
        if len(new):
            faces.append(new)
            adj[new[:, 0], new[:, 2]] = adj[new[:, 2], new[:, 0]] = True

    f = np.unique(np.sort(np.concatenate(faces), axis=1), axis=0) if faces else np.empty((0, 3), int)
    all_edges = edges_of(adj)
    in_face = np.zeros_like(adj)
    if len(f):
        fe = face_edges(f)
        in_face[fe[:, 0], fe[:, 1]] = True
    curve = all_edges[~in_face[all_edges[:, 0], all_edges[:, 1]]]
    return MeshTopology(faces=f.astype(np.int64).reshape(-1, 3), edges=curve.astype(np.int64).reshape(-1, 2))


def distance_to_mesh(points: np.ndarray, centers: np.ndarray, edges: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Distance ``(P,)`` from points ``(P, 3)`` to the skeletal mesh: its vertices, edges and faces."""
    d = np.sqrt(((points[:, None] - centers[None]) ** 2).sum(-1)).min(1)
    if len(edges):
        d = np.minimum(d, point_segment_distance(points, centers[edges[:, 0]], centers[edges[:, 1]])[0].min(1))
    if len(faces):
        d = np.minimum(d, point_triangle_distance(points, *(centers[faces[:, m]] for m in range(3))).min(1))
    return d


def reestimate_radii(
    combination: np.ndarray, context_xyz: np.ndarray, centers: np.ndarray, edges: np.ndarray, faces: np.ndarray
) -> np.ndarray:
    """Radii ``R = Wᵀ D`` ``(N,)`` with D the distances of the K' context points ``(K', 3)`` to
    the final mesh; ``combination`` is W ``(K', N)``."""
    return sphere_radii(combination, distance_to_mesh(context_xyz, centers, edges, faces))


@dataclass
class NormalizedSkeleton:
    """A skeleton in the normalized frame, float64: ``centers`` ``(N, 3)``, ``radii`` ``(N,)``,
    curve ``edges`` ``(E, 2)`` and ``faces`` ``(F, 3)``."""

    centers: np.ndarray
    radii: np.ndarray
    edges: np.ndarray
    faces: np.ndarray

    def in_frame(self, offset: np.ndarray, scale: float) -> SkeletalMesh:
        """The ``SkeletalMesh`` in the frame where a normalized point ``x`` is ``x * scale + offset``
        (the input's: ``PreparedInput.offset``, ``PreparedInput.scale``), radii float32."""
        return SkeletalMesh(
            centers=np.asarray(self.centers, np.float64) * scale + offset,
            radii=(self.radii * scale).astype(np.float32),
            edges=self.edges,
            faces=self.faces,
        )


@dataclass
class NetworkLinks:
    """What the networks say about the links between N spheres, to mesh them wherever they are.

    ``existing`` ``(N, N)`` bool: the initial graph; ``link_prob`` ``(N, N)``: the GAE's link
    probabilities; ``points`` ``(K, 3)``: the input points; ``combination`` W ``(K', N)`` and
    ``context_xyz`` ``(K', 3)``: the convex combination, for the radii ``R = Wᵀ D``.
    """

    existing: np.ndarray
    link_prob: np.ndarray
    points: np.ndarray
    combination: np.ndarray
    context_xyz: np.ndarray
    options: MeshingOptions = MeshingOptions()

    def mesh(self, centers: np.ndarray, radii: np.ndarray) -> MeshTopology:
        """The skeletal mesh's faces and curve edges at spheres ``centers`` ``(N, 3)``, ``radii`` ``(N,)``."""
        return build_mesh(self.existing, self.link_prob, centers, radii, self.points, self.options)

    def radii(self, centers: np.ndarray, edges: np.ndarray, faces: np.ndarray) -> np.ndarray:
        """Radii ``(N,)`` re-estimated from the final mesh (``reestimate_radii``, the paper's
        ``Wᵀ D``), each at most the distance from its center to the nearest input point, at least
        ``MIN_RADIUS``.

        The bound keeps every sphere empty of input points: a sphere inside the shape is then at
        most its maximal inscribed ball, as the refinement's are. ``Wᵀ D`` alone averages the
        distances of context points far along a thick part from crowded centers (the distilled
        model's spheres on the axis of a tube of radius 0.25 had radius 0.37); on 80 validation
        shapes 39 % of the spheres poked out of the surface by more than 2 % of the diagonal, 17 %
        with the bound (``docs/quality.md``).
        """
        paper = reestimate_radii(self.combination, self.context_xyz, centers, edges, faces)
        return np.maximum(np.minimum(paper, nearest_points(centers, self.points)[0]), MIN_RADIUS)

    def skeleton(self, centers: np.ndarray, radii: np.ndarray) -> NormalizedSkeleton:
        """The network's skeleton, unrefined: its links meshed, radii re-estimated (``radii``)."""
        topo = self.mesh(centers, radii)
        return NormalizedSkeleton(centers, self.radii(centers, topo.edges, topo.faces), topo.edges, topo.faces)
