"""Refitting carried spheres to each pose's surface, where the poses share their vertex order.

A sphere of the reference skeleton lies at signed distances ``d = |x - c| - r`` from the
vertices around it; its cell is where it is the nearest of the spheres by that distance. In
another pose the sphere is refitted (centre and radius, Gauss-Newton from its carried place) so
that its nearest vertices (``FIT_CELLS`` cells' worth) keep their reference distances, the nearest weighing
most (Gaussian, ``FIT_SPREAD`` radii wide): a limb that bends, swells or slides under its skin
keeps more of the same vertices in the same sphere than a rigid carry of the centre with the
reference radius (the dancer: 0.84 of them against 0.77; the wolf, whose limbs hardly bend
between joints, 0.93 against 0.94: docs/quality.md, "Skeletons across poses"). A sphere is
then moved onto the pose's medial axis only where the fit left it outside the surface.
"""

from __future__ import annotations

import numpy as np

from ..geometry.measure import ZERO_LENGTH
from .carry import anchors

FIT_CELLS = 5.5  # each sphere keeps the reference distances of this many cells' worth of its nearest vertices
FIT_ANCHORS = (32, 1024)  # at least and at most so many vertices
FIT_SPREAD = 1.0  # radii: the anchors' Gaussian weight width beyond the nearest
FIT_STEPS = 8  # Gauss-Newton steps
MIN_RADIUS_SHARE = 0.05  # a fitted radius is at least this share of the reference radius


def fit_spheres(
    poses: np.ndarray, reference: int, centers: np.ndarray, radii: np.ndarray, start: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Centers ``(P, N, 3)`` and radii ``(P, N)`` of the reference skeleton's spheres
    (``centers`` ``(N, 3)``, ``radii`` ``(N,)``) refitted in every pose of ``poses``
    ``(P, V, 3)`` (one vertex order) from their carried centers ``start`` ``(P, N, 3)``, so that
    their anchor vertices keep their reference distances ``|x - c| - r`` (least squares,
    batched over the spheres). The reference pose keeps its spheres."""
    c0 = np.asarray(centers, np.float64)
    r0 = np.asarray(radii, np.float64)
    count = int(np.clip(FIT_CELLS * poses.shape[1] / max(len(c0), 1), *FIT_ANCHORS))
    near, w = anchors(poses[reference], c0, r0, count, FIT_SPREAD)
    d0 = np.linalg.norm(poses[reference][near] - c0[:, None], axis=-1) - r0[:, None]  # (N, K)
    out_c = np.array(start, np.float64, copy=True)
    out_r = np.broadcast_to(r0, out_c.shape[:2]).copy()
    damping = ZERO_LENGTH * np.eye(4)
    for p in range(len(poses)):  # a few poses; the spheres and their anchors are vectorized
        if p == reference:
            out_c[p], out_r[p] = c0, r0
            continue
        c, r, x = out_c[p].copy(), r0.copy(), poses[p][near]  # x: (N, K, 3)
        for _ in range(FIT_STEPS):
            d = x - c[:, None]
            length = np.maximum(np.linalg.norm(d, axis=-1), ZERO_LENGTH)
            jac = np.concatenate([-d / length[..., None], -np.ones(length.shape + (1,))], -1)  # (N, K, 4)
            res = length - r[:, None] - d0
            a = np.einsum("nk,nki,nkj->nij", w, jac, jac) + damping
            b = -np.einsum("nk,nki,nk->ni", w, jac, res)
            step = np.linalg.solve(a, b[..., None])[..., 0]
            c, r = c + step[:, :3], np.maximum(r + step[:, 3], MIN_RADIUS_SHARE * r0)
        out_c[p], out_r[p] = c, r
    return out_c, out_r
