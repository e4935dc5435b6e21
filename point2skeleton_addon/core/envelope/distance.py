"""Closed-form signed distances to the envelope's primitives (round cones and the tangent
planes of slabs), and to the whole envelope: the ground truth its meshes are measured against."""

from __future__ import annotations

import numpy as np

from ..skeleton.skeletal_mesh import SkeletalMesh
from .primitives import primitive_spheres


def _round_cone_distance(q: np.ndarray, c1: np.ndarray, c2: np.ndarray, r1: np.ndarray, r2: np.ndarray) -> np.ndarray:
    """Signed distance from points ``(..., 3)`` to the hulls of sphere pairs (centers ``(..., 3)``,
    radii ``(...)``), all broadcast together: ``(...)``.

    In the plane of the axis, the tangent line touches sphere 1 at ``r1 (s, k)`` and sphere 2 at
    ``(L, 0) + r2 (s, k)`` with ``s = (r1 - r2) / L``; points whose projection falls between the
    two tangent points are measured to that line, the others to their nearer sphere.
    """
    d = c2 - c1
    length = np.linalg.norm(d, axis=-1)
    axis = d / np.maximum(length, 1e-20)[..., None]
    w = q - c1
    to1 = np.linalg.norm(w, axis=-1) - r1
    to2 = np.linalg.norm(q - c2, axis=-1) - r2
    x = (w * axis).sum(-1)
    y = np.sqrt(np.maximum((w * w).sum(-1) - x * x, 0.0))
    s = (r1 - r2) / np.maximum(length, 1e-20)
    k = np.sqrt(np.maximum(1 - s * s, 0.0))
    u = x * k - y * s
    side = x * s + y * k - r1
    cone = np.where(u < 0, to1, np.where(u > length * k, to2, side))
    return np.where(np.abs(r1 - r2) >= length, np.minimum(to1, to2), cone)


def tangent_planes(c: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The two planes tangent to sphere triples (centers ``(..., 3, 3)``, radii ``(..., 3)``): their
    unit normals ``(..., 2, 3)``, tangent points ``(..., 2, 3, 3)`` and whether they exist ``(...)``
    (no sphere holds the others' tangent cone and the centers are not collinear)."""
    u, v = c[..., 1, :] - c[..., 0, :], c[..., 2, :] - c[..., 0, :]
    m = np.cross(u, v)
    m_len = np.linalg.norm(m, axis=-1)
    uu, uv, vv = (u * u).sum(-1), (u * v).sum(-1), (v * v).sum(-1)
    ok = m_len > 1e-12
    det = np.where(ok, uu * vv - uv * uv, 1.0)
    d1, d2 = r[..., 0] - r[..., 1], r[..., 0] - r[..., 2]
    n_plane = ((vv * d1 - uv * d2) / det)[..., None] * u + ((uu * d2 - uv * d1) / det)[..., None] * v
    gamma2 = 1 - (n_plane * n_plane).sum(-1)
    ok &= gamma2 > 0
    lift = (np.sqrt(np.maximum(gamma2, 0)) / np.maximum(m_len, 1e-20))[..., None] * m
    normals = n_plane[..., None, :] + np.array([1.0, -1.0])[:, None] * lift[..., None, :]
    return normals, c[..., None, :, :] + r[..., None, :, None] * normals[..., :, None, :], ok


def planes_of(
    planes: tuple[np.ndarray, np.ndarray, np.ndarray], index: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``tangent_planes`` of the primitives ``index``."""
    normals, tangent, ok = planes
    return normals[index], tangent[index], ok[index]


def _slab_plane_distance(
    q: np.ndarray, c: np.ndarray, r: np.ndarray, planes: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """Signed distance from points ``(..., 3)`` to the two planes tangent to sphere triples
    (``(..., 3, 3)``, ``(..., 3)``, broadcast with the points), where the point's foot lies inside
    the triangle of tangent points; ``inf`` elsewhere: ``(...)``. ``planes``: their
    ``tangent_planes``, if known."""
    normals, tangent, ok = tangent_planes(c, r) if planes is None else planes
    out = np.full(np.broadcast_shapes(q.shape[:-1], ok.shape), np.inf)
    for side in (0, 1):
        n, t = normals[..., side, :], tangent[..., side, :, :]
        val = (q * n).sum(-1) - ((n * c[..., 0, :]).sum(-1) + r[..., 0])
        foot = q - val[..., None] * n
        # Barycentric coordinates of the foot in the tangent triangle.
        e1, e2 = t[..., 1, :] - t[..., 0, :], t[..., 2, :] - t[..., 0, :]
        f = foot - t[..., 0, :]
        d11, d12, d22 = (e1 * e1).sum(-1), (e1 * e2).sum(-1), (e2 * e2).sum(-1)
        det = np.maximum(d11 * d22 - d12 * d12, 1e-30)
        f1, f2 = (f * e1).sum(-1), (f * e2).sum(-1)
        b1 = (d22 * f1 - d12 * f2) / det
        b2 = (d11 * f2 - d12 * f1) / det
        b0 = 1 - b1 - b2
        r_w = b0 * r[..., 0] + b1 * r[..., 1] + b2 * r[..., 2]
        valid = ok & (b0 >= 0) & (b1 >= 0) & (b2 >= 0) & (val + r_w >= 0)
        out = np.where(valid, np.minimum(out, val), out)
    return out


def primitive_distance(
    q: np.ndarray, c: np.ndarray, r: np.ndarray, planes: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """Signed distance from points ``(..., 3)`` to the hulls of sphere triples (centers
    ``(..., 3, 3)``, radii ``(..., 3)``, broadcast with the points): ``(...)``. Its tangent planes
    and the round cones of its three sphere pairs (``planes``: its ``tangent_planes``, if known)."""
    best = _slab_plane_distance(q, c, r, planes)
    for a, b in ((0, 1), (1, 2), (2, 0)):
        best = np.minimum(best, _round_cone_distance(q, c[..., a, :], c[..., b, :], r[..., a], r[..., b]))
    return best


def envelope_distance(skel: SkeletalMesh, query: np.ndarray, fitted: bool = True) -> np.ndarray:
    """Signed distance ``(Q,)`` of points ``(Q, 3)`` to the true envelope, in closed form.

    Per primitive, ``min over interpolation weights w of |q - Σ w_i c_i| - Σ w_i r_i``: the
    three round cones of its sphere pairs and its two tangent planes; then the minimum over
    primitives. 0 on the envelope, negative inside. Radii are used as given: the skeletal mesh's
    ``envelope_radii`` where it has them and ``fitted`` (as ``build.envelope`` uses them), else
    its radii.
    """
    prims = primitive_spheres(skel)
    c = skel.centers.astype(np.float64)[prims]  # (P, 3, 3)
    radii = skel.radii if skel.envelope_radii is None or not fitted else skel.envelope_radii
    r = np.maximum(radii.astype(np.float64), 0)[prims]
    q = np.asarray(query, dtype=np.float64).reshape(-1, 3)
    return primitive_distance(q[:, None], c[None], r[None]).min(1)
