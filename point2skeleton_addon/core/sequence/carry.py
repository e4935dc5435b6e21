"""Carrying a skeleton to other poses of a mesh that keep its vertex order.

Each sphere is anchored to the vertices nearest to it by ``|x - c| - r`` (its cell and the
ring around it): in every pose the anchors' weighted rigid fit (``measure.weighted_kabsch``,
the nearest anchors weighing most) carries the sphere. At a joint the anchors span two parts
that move apart and no rigid motion fits them; there the sphere takes the blend of the
motions of itself and its linked neighbours, each weighted by how well it fits (the inverse
squared residual), so it stays between the parts instead of following one.
"""

from __future__ import annotations

import numpy as np

from ..geometry.measure import ZERO_LENGTH
from .measure import weighted_kabsch

ANCHOR_SPREAD = 0.5  # a sphere's anchors weigh exp(-(d / (ANCHOR_SPREAD r))^2) by their distance d beyond the nearest
FIT_FLOOR = 0.02  # radii: a residual under this counts as this much in the blend (no weight is infinite)


def anchors(
    vertices: np.ndarray, centers: np.ndarray, radii: np.ndarray, count: int, spread: float = ANCHOR_SPREAD
) -> tuple[np.ndarray, np.ndarray]:
    """Each sphere's ``count`` anchor vertices ``(N, K)`` int64 (nearest by ``|x - c| - r`` among
    ``vertices`` ``(V, 3)``) and their weights ``(N, K)``: Gaussian in the distance beyond the
    nearest anchor, ``spread`` radii wide."""
    from scipy.spatial.distance import cdist

    k = int(min(count, len(vertices)))
    d = (
        cdist(np.asarray(centers, np.float64), np.asarray(vertices, np.float64))
        - np.asarray(radii, np.float64)[:, None]
    )
    near = np.argpartition(d, k - 1, axis=1)[:, :k]
    dn = np.take_along_axis(d, near, 1)
    scale = spread * np.maximum(np.asarray(radii, np.float64), ZERO_LENGTH)[:, None]
    w = np.exp(-(((dn - dn.min(1, keepdims=True)) / scale) ** 2))
    return near.astype(np.int64), w


def carry(
    poses: np.ndarray,
    reference: int,
    centers: np.ndarray,
    radii: np.ndarray,
    links: np.ndarray,
    count: int,
) -> np.ndarray:
    """Centers ``(P, N, 3)`` of the reference skeleton's spheres (``centers`` ``(N, 3)``,
    ``radii`` ``(N,)``, linked by ``links`` ``(L, 2)``) in every pose of ``poses`` ``(P, V, 3)``
    (one vertex order), each carried by the weighted rigid fit of its ``count`` anchors, blended
    with its neighbours' fits by their inverse squared residuals."""
    c = np.asarray(centers, np.float64)
    r = np.asarray(radii, np.float64)
    near, w = anchors(poses[reference], c, r, count)
    src = poses[reference][near]  # (N, K, 3)
    dst = poses[:, near]  # (P, N, K, 3)
    rot, trans, res = weighted_kabsch(np.broadcast_to(src, dst.shape), dst, np.broadcast_to(w, dst.shape[:-1]))
    out = blend_motions(rot, trans, res, c, r, links)
    out[reference] = c
    return out


def blend_motions(
    rot: np.ndarray, trans: np.ndarray, residual: np.ndarray, centers: np.ndarray, radii: np.ndarray, links: np.ndarray
) -> np.ndarray:
    """Each sphere's center ``(N, 3)`` moved by its own motion and its linked neighbours'
    (rotations ``(P, N, 3, 3)``, translations ``(P, N, 3)``, fit residuals ``(P, N)``), blended by
    the inverse squared residuals (at least ``FIT_FLOOR`` radii): ``(P, N, 3)``."""
    c, r = np.asarray(centers, np.float64), np.asarray(radii, np.float64)
    e = np.asarray(links, np.int64).reshape(-1, 2)
    own = np.arange(len(c))
    whose = np.concatenate([own, e[:, 0], e[:, 1]])  # the motion
    at = np.concatenate([own, e[:, 1], e[:, 0]])  # the sphere it carries
    moved = np.einsum("pmij,mj->pmi", rot[:, whose], c[at]) + trans[:, whose]  # (P, M, 3)
    fit = 1.0 / np.maximum(residual[:, whose], FIT_FLOOR * r[whose][None]) ** 2  # (P, M)
    poses = len(rot)
    flat = (np.arange(poses)[:, None] * len(c) + at[None]).ravel()  # (pose, sphere) of each motion
    out = np.zeros((poses * len(c), 3))
    total = np.bincount(flat, fit.ravel(), minlength=poses * len(c))
    for axis in range(3):
        out[:, axis] = np.bincount(flat, (fit * moved[..., axis]).ravel(), minlength=poses * len(c))
    return (out / total[:, None]).reshape(poses, len(c), 3)
