"""Scan noise: how far a bare cloud's points scatter off their surface, and a projection that
takes most of it out.

A scan's or a photogrammetry export's points lie off the true surface by a fraction of their
spacing. The shrinking balls are then stopped by the scatter (a capsule's came out 0.8-0.9 of
its radius at a noise of 0.5-1 % of the diagonal), the gap covering fills the space between
the small balls and the surface with more small balls, and a tube's skeleton becomes a sheet of
triangles between them (the capsule of ``tools/evaluate_shapes.py --noise 0.005``: 202 faces,
11 % curve links; denoised 6, 79 %).

``point_noise`` fits a quadric ``z = a + b x + c y + d x^2 + e x y + f y^2`` to each point's
``NEIGHBOURS`` nearest on its own side (oriented normals within 60 degrees of its own, so that
the two faces of a thin part are not fitted as one) in their principal frame. The residual is
curvature-free: about zero on clean samples of a smooth surface, about the noise on a scan's.
It is read at the ``NOISE_QUANTILE`` of the residuals of every ``NOISE_STRIDE``-th point (sharp
edges leave residuals in some places): the 80 clean validation shapes give at most 0.039
spacings, the test shapes of ``tools/evaluate_shapes.py`` 0.002-0.007 clean and 0.11-0.17 at a
noise of 0.25 % of the bounding cube's diagonal, 0.20-0.29 at 0.5 %. Above ``NOISY`` spacings
a cloud counts as noisy and ``project`` moves each point onto its quadric, ``ROUNDS`` times; a
clean cloud is left exactly as it is. A cloud with given normals (a mesh's faces) is read the
same way against ``GIVEN_NOISY``, lower, since a scanned mesh's facets tilt with its noise:
``resurface`` projects it and gives it the projected points' own axes, signed by its normals.
"""

from __future__ import annotations

import numpy as np

from ..geometry.measure import dot3, gram, group_sum
from ..geometry.neighbours import SPACING_RANK, Neighbours
from .orient import NEIGHBOURS as AXIS_NEIGHBOURS
from .orient import axes

NEIGHBOURS = 16
SAME_SIDE = 0.5  # a neighbour whose normal is within 60 degrees of the point's is on its side
MIN_SIDE = 10  # neighbours on its side (itself included) that a point's quadric needs
NOISE_STRIDE = 4  # the noise is read on every 4th point (the engine's are in farthest-point order: spread evenly)
NOISE_QUANTILE = 0.1  # the points' quadric residual read at this quantile ...
NOISE_SCALE = 0.67  # ... over this is the noise (about 0.85 of its standard deviation at 0.25-0.5 %)
NOISY = 0.08  # noise in point spacings above which a cloud is denoised (clean: at most 0.039; 0.25 % noise: 0.11)
SCATTERED = 0.025  # noise in point spacings above which a bare cloud's signs are solved at the wider sheet width
# (orient.SCATTERED_SHEET): clean validation clouds 0.002 median, 0.011 at the 90th percentile; 0.1 % noise 0.024-0.11
GIVEN_NOISY = 0.03  # the same for a cloud with given normals, a scanned mesh's (clean meshes and ShapeNet with its
# normals: at most 0.012; vertices displaced by 0.1 % of the diagonal: 0.022-0.043, by 0.25 %: 0.052-0.10)
ROUNDS = 2  # projections onto the local quadrics


def quadric_fits(
    points: np.ndarray, near: Neighbours, normals: np.ndarray | None, rows: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per point of ``points`` ``(P, 3)`` with their search ``near`` and unit ``normals``
    ``(P, 3)``: the offset ``(P,)`` along the smallest principal axis ``(P, 3)`` of the quadric
    fitted to its ``NEIGHBOURS`` nearest on its side (the point itself at 0), the fit's residual
    standard deviation ``(P,)`` in the points' units, and whether it had ``MIN_SIDE`` neighbours
    there ``(P,)`` (where not, offset 0). ``normals`` None: every neighbour is on its side.
    ``rows``: only these points ``(R,)``, and ``(R, ...)`` out."""
    p = np.asarray(points, np.float64)
    at = np.arange(len(p)) if rows is None else np.asarray(rows, np.int64)
    idx = near.first(NEIGHBOURS)[0][at]
    if normals is None:  # every neighbour
        w = np.ones(idx.shape)
    else:
        n = np.asarray(normals, np.float64)
        w = (dot3(n[idx], n[at][:, None]) > SAME_SIDE).astype(np.float64)  # (P, k)
    count = w.sum(1)
    rel = p[idx] - p[at][:, None]
    mean = group_sum(w[..., None] * rel)[:, None] / np.maximum(count, 1)[:, None, None]
    spread = (rel - mean) * np.sqrt(w)[..., None]
    _, vec = np.linalg.eigh(gram(spread))  # ascending
    axis, t1, t2 = vec[:, :, 0], vec[:, :, 2], vec[:, :, 1]
    x, y, z = dot3(rel, t1[:, None]), dot3(rel, t2[:, None]), dot3(rel, axis[:, None])
    basis = np.stack([np.ones_like(x), x, y, x * x, x * y, y * y], -1)  # (P, k, 6)
    weighted = basis * w[..., None]
    normal = gram(weighted, basis) + 1e-12 * np.eye(6)
    coef = np.linalg.solve(normal, gram(weighted, z[..., None]))[..., 0]
    residual = (z - np.einsum("pki,pi->pk", basis, coef)) * np.sqrt(w)
    enough = count >= MIN_SIDE
    sd = np.sqrt((residual**2).sum(1) / np.maximum(count - 6, 1))
    return np.where(enough, coef[:, 0], 0.0), sd, axis, enough


def point_noise(points: np.ndarray, near: Neighbours, normals: np.ndarray) -> tuple[float, float]:
    """The estimated standard deviation of the points' scatter off their surface (0 where too
    few points have a quadric) and the median point spacing (distance to the
    ``neighbours.SPACING_RANK``-th nearest, as the orientation reads it), both in the points' units;
    ``normals`` ``(P, 3)`` oriented."""
    _, distance = near.first(SPACING_RANK + 1)
    spacing = float(np.median(distance[:, min(SPACING_RANK, distance.shape[1] - 1)]))
    if len(distance) < NEIGHBOURS:
        return 0.0, spacing
    _, residual, _, enough = quadric_fits(points, near, normals, np.arange(0, len(distance), NOISE_STRIDE))
    if enough.sum() < NEIGHBOURS / NOISE_STRIDE:
        return 0.0, spacing
    return float(np.quantile(residual[enough], NOISE_QUANTILE)) / NOISE_SCALE, spacing


def project(
    points: np.ndarray, near: Neighbours, normals: np.ndarray, rounds: int = ROUNDS
) -> tuple[np.ndarray, Neighbours]:
    """``points`` ``(P, 3)`` moved onto the quadrics fitted to their neighbours on their side
    (``quadric_fits`` with the oriented ``normals`` ``(P, 3)``) ``rounds`` times, float64, and the
    search of the moved points. The own side's fit keeps a thin part's two faces apart: on the
    80 validation clouds scattered by 0.5 % it gave CD authors 0.0281 and HD authors 0.1161,
    against 0.0312 and 0.1280 with all the neighbours (which take a little more scatter out of a
    tube: the test shapes' mean CD-MAT at 1 %, 0.0515 against 0.0459)."""
    p = np.asarray(points, np.float64)
    for _ in range(rounds):
        offset, _, axis, _ = quadric_fits(p, near, normals)
        p = p + offset[:, None] * axis
        near = Neighbours.of(p)
    return p, near


def resurface(points: np.ndarray, near: Neighbours, normals: np.ndarray) -> tuple[np.ndarray, Neighbours, np.ndarray]:
    """A noisy cloud whose outward ``normals`` ``(P, 3)`` were given (a scanned mesh's face
    normals, a scanner's): its points ``(P, 3)`` projected (``project``), their search, and new
    unit normals ``(P, 3)`` float64, the projected points' local axes (``orient.axes``) each
    facing as the given normals of its ``orient.NEIGHBOURS`` nearest on its side (within 90
    degrees of its own: a thin part's far face faces the other way) do on the whole. A bumpy
    facet tilts by about the noise over its size, so a scanned mesh's face normals are much
    worse than its points (the capsule of ``tests/core/test_denoise.py``, its vertices moved by
    0.25 % of the diagonal: facets a median 65 degrees off the surface, these normals 3); the
    signs are still right, and those are what the estimate of a bare cloud gets wrong."""
    p, near = project(points, near, normals)
    axis = axes(p, near)
    n = np.asarray(normals, np.float64)
    around = n[near.first(AXIS_NEIGHBOURS)[0]]  # (P, k, 3), the point itself first
    own_side = dot3(around, n[:, None])[..., None] > 0  # not the far face of a thin part
    facing = group_sum(around * own_side)
    return p, near, axis * np.where(dot3(axis, facing) < 0, -1.0, 1.0)[:, None]
