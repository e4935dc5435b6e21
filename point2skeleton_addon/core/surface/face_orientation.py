"""Consistent face winding: a mesh's faces turned to agree with their neighbours.

A face's normal is its winding (counter-clockwise seen from outside), and game, CAD and scan
exports often have some faces wound the other way: the surface's normals then point inwards
there, and the medial refinement, which reads inside and outside from them, fills the body with
triangles (a character with a tenth of its faces flipped at random: 195 triangles and 7 % curve
edges instead of 17 and 70 %). Two faces that share an edge agree when they traverse it in
opposite directions. ``orient_faces`` spreads one face's winding over each connected patch of
faces joined by manifold edges (a breadth-first tree, the flips composed along it by pointer
jumping) and keeps, per patch, the winding of the larger share of its area: the faces wound
against most of their patch are turned. A patch that is wound inwards as a whole (a hollow
shell's inner wall) stays as it is; a mesh inside out as a whole is turned by the refinement
(``cloud.OrientedCloud.from_arrays``).
"""

from __future__ import annotations

import numpy as np


def orient_faces(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, int]:
    """Faces ``(F, 3)`` int64 of a triangle mesh with vertices ``(V, 3)``, each patch's faces wound
    as most of its area is (module docstring), and how many were turned. ``faces`` itself when
    no two faces traverse an edge in the same direction (the winding is consistent: one sparse
    count of the sides, 25 ms for 330k faces). A triangle
    soup (more than 1.5 vertices per face: each face its own corners, as an STL file can be) is
    read with its corners welded where they are at the same position."""
    from scipy.sparse import coo_matrix, csr_matrix
    from scipy.sparse.csgraph import breadth_first_order, connected_components

    f = np.asarray(faces, np.int64).reshape(-1, 3)
    n, nv = len(f), max(len(vertices), int(f.max(initial=-1)) + 1)
    corner = welded_corners(vertices, f)
    if not len(f) or side_counts(corner, nv).data.max() <= 1:  # no side traversed twice the same way
        return f, 0
    directed, order, start, count = side_groups(corner, nv)
    pair = start[count == 2]  # manifold edges: two sides, at order[pair] and order[pair + 1]
    a, b = order[pair], order[pair + 1]
    same = directed[a, 0] == directed[b, 0]  # traversed the same way: the two faces disagree
    fa, fb = a // 3, b // 3
    once = np.unique(np.minimum(fa, fb) * n + np.maximum(fa, fb), return_index=True)[1]  # faces sharing two sides
    same, fa, fb = same[once], fa[once], fb[once]
    parts, label = connected_components(coo_matrix((np.ones(len(fa)), (fa, fb)), shape=(n, n)), directed=False)
    # one breadth-first tree over every patch: a virtual root joined to each patch's first face
    root = n
    first = np.unique(label, return_index=True)[1]
    rows = np.concatenate([fa, fb, np.full(parts, root)])
    cols = np.concatenate([fb, fa, first])
    flip = np.concatenate([same, same, np.zeros(parts, dtype=bool)]).astype(np.int8) + 1  # 1 agree, 2 disagree
    graph = csr_matrix((flip, (rows, cols)), shape=(n + 1, n + 1))
    graph.sum_duplicates()
    _, parent = breadth_first_order(graph, root, directed=True, return_predecessors=True)
    parent = np.where(parent < 0, root, parent)
    turned = np.zeros(n + 1, dtype=np.int8)
    turned[:n] = np.asarray(graph[parent[:n], np.arange(n)]).reshape(-1) == 2  # against the parent face
    up = parent.copy()
    while (up[:n] != root).any():  # pointer jumping: each face's flip relative to its patch's first face
        turned, up = turned ^ turned[up], up[up]
    turned = turned[:n].astype(bool)
    v = np.asarray(vertices, np.float64)
    area = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    against = np.bincount(label, weights=area * turned, minlength=parts)
    total = np.bincount(label, weights=area, minlength=parts)
    turn = turned ^ (against > total / 2)[label]  # keep each patch's majority winding
    out = f.copy()
    out[turn] = out[turn][:, ::-1]
    return out, int(turn.sum())


def weld(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each vertex's place ``(V,)`` int64 and the distinct places ``(U, 3)`` float64: vertices at
    exactly the same position share one (a mesh split at its UV seams, as glTF stores it, or a
    triangle soup). One sort of the rows' bytes, 4 times faster than ``np.unique(axis=0)``."""
    v = np.ascontiguousarray(np.asarray(vertices, np.float64).reshape(-1, 3) + 0.0)  # -0.0 is 0.0's place
    _, first, place = np.unique(v.view(np.dtype((np.void, 24))).ravel(), return_index=True, return_inverse=True)
    return place.reshape(-1), v[first]


def seam_joins(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Each vertex's representative ``(V,)`` int64: the corners on open edges (a side of one face)
    that share a position are joined, each to the first such vertex, and every other vertex is
    its own. ``seam_joins(vertices, faces)[faces]`` reads a mesh split at its UV seams, as glTF
    stores it, as the closed surface it is (a character's body split so was three open parts, and
    the eyes inside it kept their samples). Closed parts that touch at a vertex stay apart: their
    edges are not open. The open edges do not depend on the faces' order or winding, so neither
    do the joins."""
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    representative = np.arange(max(len(vertices), int(f.max(initial=-1)) + 1))
    if not len(f):
        return representative
    directed, order, start, count = side_groups(f, len(representative))
    rim = np.unique(directed[order[start[count == 1]]])
    if len(rim) < 2:
        return representative
    place, _ = weld(np.asarray(vertices, np.float64)[rim])
    first = np.full(int(place.max()) + 1, -1, np.int64)
    first[place[::-1]] = rim[::-1]  # the first rim vertex at each place (written last)
    representative[rim] = first[place]
    return representative


def welded_corners(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The corners ``(F, 3)`` int64 of a triangle mesh's faces, welded by position where it is a
    triangle soup (more than 1.5 vertices per face: each face its own corners, as an STL file can
    be); ``faces`` themselves otherwise (``prepare.sample_surface`` also joins a mesh's seams:
    ``seam_joins``)."""
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    if len(vertices) <= 1.5 * len(f):
        return f
    return weld(vertices)[0][f]


def side_counts(corner: np.ndarray, vertices: int):
    """``(V, V)`` scipy CSR int32: how many of the faces ``(F, 3)`` traverse each directed side
    ``from -> to`` (a mesh wound consistently has no count above 1)."""
    from scipy.sparse import csr_matrix

    a, b = corner.ravel(), corner[:, [1, 2, 0]].ravel()
    return csr_matrix((np.ones(len(a), np.int32), (a, b)), shape=(vertices, vertices))  # duplicates summed


def side_groups(corner: np.ndarray, vertices: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The sides ``(3F, 2)`` of faces ``(F, 3)`` over ``vertices`` (face i's at rows 3i..3i+2),
    grouped by undirected edge: the sides' order sorted by edge ``(3F,)``, and each group's first
    position in that order and its size ``(E,)`` (2 for a manifold edge)."""
    directed = corner[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    key = np.sort(directed, axis=1) @ np.array([vertices, 1])
    order = np.argsort(key, kind="stable")
    _, start, count = np.unique(key[order], return_index=True, return_counts=True)
    return directed, order, start, count
