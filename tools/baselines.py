"""Trivial skeletons that a learned one has to beat (the floor of the evaluation):

- ``trivial``: 100 farthest points of the cloud, each moved to the mean of its 32 nearest
  input points, with the radius equal to its distance to the nearest input point; no links.

``python -m tools.evaluate --baseline trivial`` scores it like the engine.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from point2skeleton_addon.core.skeleton.skeletal_mesh import SkeletalMesh


def farthest_points(points: np.ndarray, n: int) -> np.ndarray:
    """Indices ``(n,)`` of farthest-point samples of ``(M, 3)`` points, starting at point 0
    (one pass per sample, vectorized over the points)."""
    p = np.asarray(points, np.float64)
    n = min(n, len(p))
    order = np.zeros(n, np.int64)
    dist = np.linalg.norm(p - p[0], axis=1)
    for i in range(1, n):
        order[i] = int(dist.argmax())
        dist = np.minimum(dist, np.linalg.norm(p - p[order[i]], axis=1))
    return order


def trivial_skeleton(points: np.ndarray, spheres: int = 100, k: int = 32) -> SkeletalMesh:
    """The ``trivial`` baseline (module docstring) of a cloud ``(M, 3)``."""
    p = np.asarray(points, np.float64)
    tree = cKDTree(p)
    _, nb = tree.query(p[farthest_points(p, spheres)], min(k, len(p)))
    centers = p[nb].mean(1)
    radii, _ = tree.query(centers)
    return SkeletalMesh(centers=centers, radii=np.maximum(radii, 1e-6))


BASELINES = {"trivial": trivial_skeleton}
