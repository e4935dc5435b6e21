"""Oriented normals for a bare point cloud (a scan, a Blender point-cloud object, vertices only).

The medial refinement needs outward normals. A cloud without them gets, per point, the
unoriented normal of its local plane (PCA of its ``NEIGHBOURS`` nearest points) and a sign from
three votes, each in [-1, 1]:

- **visibility**: of ``RAYS`` rays leaving the point in a cone around ``+u`` and as many around
  ``-u``, how many more escape on one side than on the other. A ray is blocked by any other point
  within ``RAY_WIDTH`` local spacings of it, ahead of the point and off its tangent plane; the
  inward side of a closed surface is blocked by the opposite wall, the outward side is open
  (a scan's points were all seen from outside);
- **curvature**: the point's offset from its neighbours' centroid along ``u``. The centroid lies
  behind a convex surface and on the mid-plane of a thin plate sampled on both sides, so the
  offset points outwards in both cases;
- **spheres**: the direction from the skeletal sphere whose surface is nearest to the point
  (the network's spheres), a weak prior where the other two are silent.

The sign is that of the weighted sum; its magnitude is returned as a confidence. Measured on the
validation split (README, "Orientation"); a surface modelled with zero thickness (a one-polygon
table top scanned from both sides) has no outside and no consistent orientation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .numpy_ops import square_distance

NEIGHBOURS = 16
SPACING_RANK = 8  # the local spacing is the distance to the 8th nearest point
RAYS = 7  # per side: the axis and 6 around it
CONE = 0.7  # radians between the axis and the other rays
RAY_WIDTH = 1.5  # local spacings
RAY_START = 0.3  # ray widths: nearer than this along the ray or off the tangent plane does not block
CURVATURE_SCALE = 0.2  # local spacings of offset that count as a full vote
VOTES = (1.0, 1.0, 0.2)  # visibility, curvature, spheres


@dataclass
class Orientation:
    """Outward unit normals ``(P, 3)`` float32 and each sign's confidence ``(P,)`` in [0, 2.2]
    (the magnitude of the weighted vote; below ~0.3 the votes disagree)."""

    normals: np.ndarray
    confidence: np.ndarray


def _cone(axis: np.ndarray) -> np.ndarray:
    """``(P, RAYS, 3)`` unit directions: each axis ``(P, 3)`` and ``RAYS - 1`` tilted by ``CONE``."""
    helper = np.where(np.abs(axis[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0.0, 1, 0]]))
    t1 = np.cross(axis, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(axis, t1)
    phi = np.arange(RAYS - 1) * (2 * np.pi / (RAYS - 1))
    tilted = np.cos(CONE) * axis[:, None] + np.sin(CONE) * (
        np.cos(phi)[None, :, None] * t1[:, None] + np.sin(phi)[None, :, None] * t2[:, None]
    )
    return np.concatenate([axis[:, None], tilted], axis=1).astype(axis.dtype)


def _escaping(
    points: np.ndarray, rays: np.ndarray, sq: np.ndarray, off_plane: np.ndarray, width: np.ndarray
) -> np.ndarray:
    """``(P,)`` number of rays ``(P, R, 3)`` from each point that no other point blocks."""
    start = (RAY_START * width)[:, None]
    reach = (width * width)[:, None]
    may_block = np.abs(off_plane) > start  # points on the tangent plane (the point's own sheet) never block
    count = np.zeros(len(points), dtype=np.int64)
    for k in range(rays.shape[1]):
        v = rays[:, k]
        along = v @ points.T - (points * v).sum(1)[:, None]  # (P, Q): (q - p) . v_p
        blocked = ((sq - along * along < reach) & (along > start) & may_block).any(1)
        count += ~blocked
    return count


def orient_normals(
    points: np.ndarray, centers: np.ndarray | None = None, radii: np.ndarray | None = None
) -> Orientation:
    """Outward normals for a cloud ``(P, 3)`` (any units), with the skeletal spheres
    ``(N, 3)``, ``(N,)`` as a weak prior when given.

    O(P^2) time and memory: meant for the engine's K = 2000 prepared points.
    """
    p = np.asarray(points, np.float32)
    sq = square_distance(p, p)
    k = min(NEIGHBOURS, len(p))
    near = np.argpartition(sq, k - 1, axis=1)[:, :k]
    near_sq = np.take_along_axis(sq, near, 1)
    nb = p[near]  # (P, k, 3)
    centroid = nb.mean(1)
    spread = nb - centroid[:, None]
    axis = np.linalg.eigh(np.einsum("pki,pkj->pij", spread, spread))[1][:, :, 0].astype(np.float32)  # (P, 3) unit
    rank = min(SPACING_RANK, k - 1)
    spacing = np.sqrt(np.maximum(np.partition(near_sq, rank, axis=1)[:, rank], 1e-24))

    width = RAY_WIDTH * spacing
    off_plane = axis @ p.T - (p * axis).sum(1)[:, None]  # (P, Q): (q - p) . u_p
    rays = _cone(axis)
    visibility = (_escaping(p, rays, sq, off_plane, width) - _escaping(p, -rays, sq, off_plane, width)) / RAYS
    curvature = np.clip(((p - centroid) * axis).sum(1) / (CURVATURE_SCALE * spacing), -1, 1)
    vote = VOTES[0] * visibility + VOTES[1] * curvature
    if centers is not None and len(centers):
        c = np.asarray(centers, np.float32)
        r = np.zeros(len(c), np.float32) if radii is None else np.asarray(radii, np.float32)
        nearest = (np.sqrt(square_distance(p, c)) - r[None]).argmin(1)
        vote = vote + VOTES[2] * np.sign(((p - c[nearest]) * axis).sum(1))
    sign = np.where(vote < 0, -1.0, 1.0).astype(np.float32)
    return Orientation(normals=axis * sign[:, None], confidence=np.abs(vote).astype(np.float32))
