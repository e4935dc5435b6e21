"""How a skeleton sequence is measured against a mesh sequence: which sphere each surface point
belongs to, the exact winding number of a triangle mesh, pieces and the rigid fit of point sets.

A point's sphere is the one nearest by ``|x - c| - r`` (its cell, as the paper's §5 pairs a
surface point with a skeletal sphere); two poses of one skeleton agree on a vertex when its
sphere is the same in both. The winding number of the triangles (Jacobson et al. 2013) decides
inside for open meshes too, where a ray test does not.
"""

from __future__ import annotations

import numpy as np

from ..geometry.measure import ZERO_WEIGHT, winding_field

WINDING_BLOCK = 4  # query points per block of the (Q, F) solid-angle sum
ASSIGN_BLOCK = 4096  # surface points per block of the (X, N) sphere distances


def nearest_sphere(points: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Index ``(X,)`` int64 of the sphere (``centers`` ``(N, 3)``, ``radii`` ``(N,)``) nearest
    to each of ``points`` ``(X, 3)`` by ``|x - c| - r``: the cell each point belongs to."""
    from scipy.spatial.distance import cdist

    p = np.asarray(points, np.float64).reshape(-1, 3)
    c = np.asarray(centers, np.float64).reshape(-1, 3)
    r = np.asarray(radii, np.float64).reshape(-1)
    out = np.empty(len(p), np.int64)
    for s in range(0, len(p), ASSIGN_BLOCK):
        out[s : s + ASSIGN_BLOCK] = (cdist(p[s : s + ASSIGN_BLOCK], c) - r[None]).argmin(1)
    return out


def vertex_agreement(vertices: np.ndarray, centers: np.ndarray, radii: np.ndarray, reference: int) -> np.ndarray:
    """Per pose ``(P,)``: the share of vertices (``vertices`` ``(P, V, 3)``, the same vertex
    order in every pose) whose sphere (``centers`` ``(P, N, 3)``, ``radii`` ``(P, N)``) is the
    one they have in pose ``reference`` (1 there)."""
    cells = np.stack([nearest_sphere(v, c, r) for v, c, r in zip(vertices, centers, radii)])
    return (cells == cells[reference][None]).mean(1)


def mesh_winding(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray, exact: bool = False) -> np.ndarray:
    """The generalized winding number ``(Q,)`` of the triangles (``vertices`` ``(V, 3)``,
    ``faces`` ``(F, 3)``) at ``points`` ``(Q, 3)``: about 1 inside a closed outward-wound mesh,
    0 outside; an open mesh's holes lower it smoothly, so > 0.5 still reads as inside.

    ``exact``: the solid angles of the triangles seen from each point (Van Oosterom and
    Strackee) over 4 pi, O(Q F) transcendental work; else the triangles' dipole sum (Barill et
    al. 2018, each triangle as its area vector at its centroid, BLAS products), which is exact
    to within 1e-3 from a few triangle sizes away from the surface, where sphere centers are.
    """
    if not exact:
        v = np.asarray(vertices, np.float64)
        tri = v[np.asarray(faces, np.int64).reshape(-1, 3)]
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        area = 0.5 * np.linalg.norm(cross, axis=1)
        keep = area > 0
        return winding_field(tri[keep].mean(1), cross[keep] / (2 * area[keep, None]), areas=area[keep])(points)
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    corner = [v[f[:, k]].T.copy() for k in range(3)]  # 3 x (3, F): coordinates by axis, contiguous per axis
    q = np.asarray(points, np.float64).reshape(-1, 3)
    out = np.empty(len(q))
    for s in range(0, len(q), WINDING_BLOCK):
        x = q[s : s + WINDING_BLOCK]
        (ax, ay, az), (bx, by, bz), (cx, cy, cz) = ([c[k][None] - x[:, k, None] for k in range(3)] for c in corner)
        la, lb, lc = (
            np.sqrt(ax * ax + ay * ay + az * az),
            np.sqrt(bx * bx + by * by + bz * bz),
            np.sqrt(cx * cx + cy * cy + cz * cz),
        )
        det = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
        ab, bc, ca = ax * bx + ay * by + az * bz, bx * cx + by * cy + bz * cz, cx * ax + cy * ay + cz * az
        out[s : s + WINDING_BLOCK] = np.arctan2(det, la * lb * lc + ab * lc + bc * la + ca * lb).sum(1) / (2 * np.pi)
    return out


def pieces(count: int, edges: np.ndarray, faces: np.ndarray) -> int:
    """Connected pieces of a skeletal mesh of ``count`` spheres linked by curve ``edges``
    ``(E, 2)`` and sheet ``faces`` ``(F, 3)`` (an isolated sphere is a piece)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    f = np.asarray(faces, np.int64).reshape(-1, 3)
    links = np.concatenate([np.asarray(edges, np.int64).reshape(-1, 2), f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)])
    graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(count, count))
    return int(connected_components(graph, directed=False)[0]) if count else 0


def weighted_kabsch(
    source: np.ndarray, target: np.ndarray, weights: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rigid motions that best carry ``source`` onto ``target`` (both ``(..., K, 3)``) in the
    ``weights`` ``(..., K)`` least-squares sense (Kabsch, no reflection), batched over the
    leading axes: rotations ``(..., 3, 3)``, translations ``(..., 3)`` (``x -> R x + t``) and
    the weighted RMS residual ``(...)``. A set of zero weight gets the identity."""
    w = np.asarray(weights, np.float64)
    total = w.sum(-1)
    wn = w / np.maximum(total, ZERO_WEIGHT)[..., None]
    ms = (wn[..., None] * source).sum(-2)
    mt = (wn[..., None] * target).sum(-2)
    a, b = source - ms[..., None, :], target - mt[..., None, :]
    h = np.einsum("...k,...ki,...kj->...ij", wn, a, b)  # (..., 3, 3) cross-covariance
    u, _, vt = np.linalg.svd(h)
    flip = np.sign(np.linalg.det(np.swapaxes(vt, -1, -2) @ np.swapaxes(u, -1, -2)))
    vt = vt.copy()
    vt[..., 2, :] *= flip[..., None]
    rot = np.swapaxes(vt, -1, -2) @ np.swapaxes(u, -1, -2)
    rot = np.where((total > 0)[..., None, None], rot, np.eye(3))
    trans = mt - np.einsum("...ij,...j->...i", rot, ms)
    moved = np.einsum("...ij,...kj->...ki", rot, source) + trans[..., None, :]
    residual = np.sqrt((wn * ((moved - target) ** 2).sum(-1)).sum(-1))
    return rot, trans, residual
