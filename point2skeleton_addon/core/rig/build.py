"""A character rig from its surface: bone chains and skin weights that follow geodesics.

``build_rig`` orchestrates: the surface (``surface``: overlapping parts united, long edges
split, clustered), the geodesic field from a belt around the middle and its Reeb graph of
cross-section rings (``reeb``; branches shorter than ``RigOptions.min_limb_length`` folded into
the branch they leave), the chains an animator expects (``chains``), the limbs that field misses
(``missed_limbs``), the bones along them
(``bones``) and the skin weights (``weights``).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

from ..errors import InputError
from ..skeleton.skeletal_mesh import face_edges
from .bones import place_bones
from .chains import find_chains
from .frame import Frame, character_frame
from .layout import Rig
from .missed_limbs import add_missed_limbs
from .names import bone_names
from .options import RigOptions
from .reeb import BAND, geodesic_field, kept_tree, reeb_graph, undirected
from .shoulders import find_shoulders
from .surface import CELLS, cluster_gradient, clustered_surface, nearest_targets, subdivide, union_of_parts
from .weights import region_edge_distance, smoothed, surface_weights, vertex_edge_distance


def build_rig(vertices: np.ndarray, faces: np.ndarray, options: RigOptions = RigOptions()) -> Rig:
    """The rig of a surface mesh (vertices ``(V, 3)``, triangles ``(F, 3)``, any orientation):
    bones and surface weights for every vertex, in the mesh's coordinates.

    The character's up and facing (``options.up``, ``options.forward``, found from the shape
    when ``"auto"``; ``core.rig.frame``) give the canonical frame (up +Z, facing -Y) the rig is
    built in, so that it is the same whichever way the mesh was imported; ``Rig.up`` and
    ``Rig.forward`` say them. Vertices in no triangle take the weights of the nearest one in one.

    Raises:
        InputError: the mesh is empty, flat to a point, has no triangles, NaN or infinite
            coordinates or triangles that index missing vertices; ``options.up`` and
            ``options.forward`` are not perpendicular; or its limbs need more bones than
            ``options.max_bones``.
    """
    v0 = np.asarray(vertices, dtype=np.float64)
    f0 = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if v0.ndim != 2 or v0.shape[1] != 3:
        raise InputError(f"the vertices must be an (N, 3) array, got shape {v0.shape}")
    if len(v0) < 3 or len(f0) == 0:
        raise InputError("the mesh has no triangles to rig")
    if f0.min() < 0 or f0.max() >= len(v0):
        raise InputError(f"the triangles index vertices the mesh does not have (it has {len(v0)})")
    if not np.isfinite(v0).all():
        raise InputError("the mesh has NaN or infinite coordinates")
    diag = float(np.linalg.norm(v0.max(0) - v0.min(0)))
    if diag <= 0:
        raise InputError("the mesh has zero size")
    used = np.unique(f0)
    if len(used) < len(v0):
        return _with_loose_vertices(v0, f0, used, options)
    frame = character_frame(v0, f0, options.up, options.forward)
    root = options.root
    if not isinstance(root, str):
        root = tuple(frame.canonical(np.asarray(root, dtype=np.float64)[None])[0].tolist())
    rig = _canonical_rig(frame.canonical(v0), f0, diag, options, root)
    return _mapped_back(rig, frame)


def _with_loose_vertices(v0: np.ndarray, f0: np.ndarray, used: np.ndarray, options: RigOptions) -> Rig:
    """The rig of the mesh's triangles alone (its vertices ``used`` by them), the vertices in
    no triangle weighted as the nearest one in one. Loose vertices (left by deleting faces)
    would otherwise be shells of their own: extremities and limbs where there are none."""
    local = np.full(len(v0), -1)
    local[used] = np.arange(len(used))
    rig = build_rig(v0[used], local[f0], options)
    loose = np.flatnonzero(local < 0)
    local[loose] = cKDTree(v0[used]).query(v0[loose])[1]
    rig.weights, rig.vertex_chain = rig.weights[local], rig.vertex_chain[local]
    return rig


def _mapped_back(rig: Rig, frame: Frame) -> Rig:
    """``rig`` (built in ``frame``'s canonical frame) in the mesh's coordinates."""
    b = rig.bones
    b.heads, b.tails = frame.points_back(b.heads), frame.points_back(b.tails)
    b.ups = frame.directions_back(b.ups)
    rig.extremities = frame.points_back(rig.extremities.reshape(-1, 3))
    rig.up, rig.forward = frame.up.copy(), frame.forward.copy()
    return rig


def _canonical_rig(
    v0: np.ndarray, f0: np.ndarray, diag: float, options: RigOptions, root: str | tuple[float, float, float]
) -> Rig:
    """The rig of a checked mesh already in the canonical frame (up +Z, facing -Y, its mirror
    plane x = 0); ``root``: ``options.root`` in that frame."""
    # Overlapping closed parts (a figure joined from separate capsules) are rigged as their
    # union, whose weights go to each vertex from the nearest union vertex.
    union = union_of_parts(v0, f0)
    if union is not None:
        rig = _canonical_rig(union[0], union[1], diag, options, root)
        near = nearest_targets(v0, union[0], diag / CELLS)
        rig.weights, rig.vertex_chain = rig.weights[near], rig.vertex_chain[near]
        return rig
    # Long edges (a low-poly box) are split so that surface paths and bands have vertices.
    v, f = v0, f0
    if np.linalg.norm(v[f[:, [1, 2, 0]]] - v[f], axis=2).max() > diag / CELLS:
        v, f = subdivide(v0, f0, diag)
    s = clustered_surface(v, f)
    f_c, _ = geodesic_field(s)
    # Per-vertex f: the cluster's, plus the offset along the direction f grows there.
    grad = cluster_gradient(s, f_c)
    vf = f_c[s.cluster] + ((v - s.centers[s.cluster]) * grad[s.cluster]).sum(1)
    reeb = reeb_graph(s, f_c, BAND * s.cell)
    vnode = reeb.node_of_cluster[s.cluster]
    owner, kept, _ = kept_tree(reeb, vf, vnode, options.min_limb_length * diag)
    vown = owner[vnode]
    adj = undirected(kept)
    belt = int(np.flatnonzero(reeb.parent < 0)[0])
    if not adj:  # one blob: a single chain through it
        adj = {belt: []}
    # Bulk (about the volume): each vertex counts with the ring radius of its node.
    mass = np.bincount(vown, reeb.radius[vown], minlength=len(reeb.f))
    cown = owner[reeb.node_of_cluster]
    chains = find_chains(reeb, adj, belt, v, vown, mass, diag, root, cown[s.edges])
    reeb, cown = add_missed_limbs(s, reeb, chains, cown, vf, diag, options.min_limb_length * diag)
    vown = cown[s.cluster]
    shoulders, reeb = find_shoulders(reeb, chains, v, vown)
    bones, node_s = place_bones(reeb, chains, diag, options, shoulders)

    claimed = {ci: sh.claimed for ci, sh in shoulders.items()}
    mesh_edges = np.unique(face_edges(f), axis=0) if claimed else None

    def edge(vchain: np.ndarray) -> np.ndarray:
        out = region_edge_distance(s.cluster, s.edges, s.lengths, chains, vchain)
        # An arm's region with skin taken from the spine's clusters: the clusters see no border
        # there (inf), so the nearer of that and its border vertex by vertex.
        if mesh_edges is not None:
            near = vertex_edge_distance(v, mesh_edges, chains, vchain)
            own = np.isin(vchain, list(claimed))
            out[own] = np.minimum(out[own], near[own])
        return out

    weights, vchain = surface_weights(reeb, chains, bones, node_s, vown, vf, edge, claimed, v)
    if v is not v0:
        weights, vchain = weights[: len(v0)], vchain[: len(v0)]
    counts = np.bincount(bones.chains, minlength=len(chains)).tolist()
    generic = [n for names in bone_names(chains, counts, "GENERIC") for n in names]
    namings = {
        naming: dict(zip(generic, (n for names in bone_names(chains, counts, naming) for n in names)))
        for naming in ("RIGIFY", "MIXAMO", "GENERIC")
    }
    parents = np.array([c.parent for c in chains])
    parent_bone = np.array([bones.parents[np.flatnonzero(bones.chains == i)[0]] for i in range(len(chains))])
    rig = Rig(
        bones,
        weights.astype(np.float32),
        vchain,
        [c.name for c in chains],
        [c.role for c in chains],
        parents,
        parent_bone,
        np.array([c.tip for c in chains]),
        roles=dict(zip(generic, bones.names)),
        namings=namings,
    )
    rig.weights = smoothed(weights, v0, f0, diag).astype(np.float32)
    return rig
