"""Carrying a skeleton to poses that do not share their vertices: registered frame to frame.

From the reference pose outwards, each pose's spheres are registered onto the next pose's
surface samples: a rigid ICP of the whole sample set first, then per sphere a few rounds of
ICP of its anchor samples (its ``REGISTER_ANCHORS`` nearest by ``|x - c| - r``) onto their
nearest samples of the next pose, each sphere's motion blended with its linked neighbours' by
fit (``carry``); last, each sphere moves onto the next pose's medial axis
(``skeleton.medial.medial_refine``) and takes its inscribed radius there. Nearest points are
only a guess of the correspondence: poses far apart (a limb that swings more than its own
width between frames) can pull a sphere onto the wrong limb.
"""

from __future__ import annotations

import numpy as np

from ..skeleton.medial import medial_refine
from ..surface.cloud import OrientedCloud
from .carry import anchors, blend_motions
from .measure import weighted_kabsch

REGISTER_ANCHORS = 48  # samples per sphere in the frame-to-frame ICP
RIGID_ROUNDS = 10  # rigid ICP rounds of the whole sample set
SPHERE_ROUNDS = 6  # per-sphere ICP rounds


def register(
    clouds: list[OrientedCloud], reference: int, centers: np.ndarray, radii: np.ndarray, links: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Centers ``(P, N, 3)`` and radii ``(P, N)`` of the reference skeleton (``centers``
    ``(N, 3)``, ``radii`` ``(N,)``, ``links`` ``(L, 2)``) in every pose's oriented surface
    sample (``clouds``), registered frame to frame from the reference outwards."""
    p_count = len(clouds)
    out_c = np.zeros((p_count, len(centers), 3))
    out_r = np.zeros((p_count, len(centers)))
    out_c[reference], out_r[reference] = centers, radii
    for order in (range(reference + 1, p_count), range(reference - 1, -1, -1)):
        prev = reference
        for p in order:
            out_c[p], out_r[p] = _step(clouds[prev], clouds[p], out_c[prev], out_r[prev], links)
            prev = p
    return out_c, out_r


def _step(
    a: OrientedCloud, b: OrientedCloud, centers: np.ndarray, radii: np.ndarray, links: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The spheres of cloud ``a`` registered onto cloud ``b``: centers ``(N, 3)``, radii ``(N,)``."""
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

    tree = cKDTree(b.points)
    src = a.points
    rot, trans = np.eye(3), np.zeros(3)
    for _ in range(RIGID_ROUNDS):
        moved = src @ rot.T + trans
        target = b.points[tree.query(moved)[1]]
        rot, trans, _ = weighted_kabsch(src, target, np.ones(len(src)))
    near, w = anchors(src, centers, radii, REGISTER_ANCHORS)
    x0 = src[near]  # (N, K, 3)
    n_rot = np.broadcast_to(rot, (len(centers), 3, 3)).copy()
    n_trans = np.broadcast_to(trans, (len(centers), 3)).copy()
    res = np.zeros(len(centers))
    for _ in range(SPHERE_ROUNDS):
        moved = np.einsum("nij,nkj->nki", n_rot, x0) + n_trans[:, None]
        target = b.points[tree.query(moved.reshape(-1, 3))[1]].reshape(moved.shape)
        n_rot, n_trans, res = weighted_kabsch(x0, target, w)
    c = blend_motions(n_rot[None], n_trans[None], res[None], centers, radii, links)[0]
    ball = medial_refine(c, b)
    return ball.centers, b.radius(ball.centers)
