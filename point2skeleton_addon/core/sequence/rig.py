"""A rig that follows a mesh sequence: bones, one rigid transform per bone and pose, and sparse
skin weights whose linear blend skinning reproduces every pose.

The bones and the first weights are those of ``core.rig.build_rig`` on the reference pose; then,
as in smooth skinning decomposition (Le and Deng 2012; Dem Bones), the fit alternates: each
bone's transform in every pose by weighted Kabsch onto what the other bones leave unexplained
(bone by bone, all poses and vertices at once), then every vertex's weights by least squares
over its ``CANDIDATES`` best-fitting bones, non-negative and summing to one (projected gradient
on the simplex, batched over the vertices), the ``MAX_INFLUENCES`` largest kept and refitted.
"""

from __future__ import annotations

import numpy as np

from ..geometry.measure import ZERO_WEIGHT, bbox_diagonal
from ..rig import RigOptions, build_rig
from .measure import weighted_kabsch
from .result import SequenceRig

MAX_INFLUENCES = 4  # bones per vertex (what game engines and Blender's usual limit take)
CANDIDATES = 6  # bones a vertex's weights are chosen among: those that carry it best on their own
WEIGHT_STEPS = 60  # accelerated projected-gradient steps of the weights' least squares


def fit_rig(
    poses: np.ndarray,
    reference: int,
    faces: np.ndarray,
    options: RigOptions = RigOptions(),
    iterations: int = 12,
) -> SequenceRig:
    """The rig of ``poses`` ``(P, V, 3)`` (one vertex order; triangles ``faces`` ``(F, 3)``) at
    rest in pose ``reference``: ``SequenceRig`` with transforms ``(P, B, 4, 4)``, weights
    ``(V, B)`` and the posed rig's mean vertex error per pose (fraction of the diagonal).

    Raises:
        InputError: the reference mesh cannot be rigged (``build_rig``).
    """
    u = np.asarray(poses, np.float64)
    rest = u[reference]
    start = build_rig(rest, faces, options)
    w = start.weights.astype(np.float64)
    rot, trans, _ = weighted_kabsch(rest, u[:, None], np.broadcast_to(w.T, (len(u), *w.T.shape)))  # (P, B, ...)
    for _ in range(iterations):
        rot, trans = _transforms(rest, u, w, rot, trans)
        w = _weights(rest, u, rot, trans)
    rot, trans = _transforms(rest, u, w, rot, trans)
    t = np.tile(np.eye(4), (*rot.shape[:2], 1, 1))
    t[..., :3, :3], t[..., :3, 3] = rot, trans
    bones = start.bones
    rig = SequenceRig(
        heads=np.asarray(bones.heads, np.float64),
        tails=np.asarray(bones.tails, np.float64),
        parents=np.asarray(bones.parents, np.int64),
        names=list(bones.names),
        transforms=t,
        weights=w.astype(np.float32),
        errors=np.zeros(len(u)),
    )
    diag = bbox_diagonal(rest)
    rig.errors = np.array([np.linalg.norm(rig.posed(rest, p) - u[p], axis=1).mean() / diag for p in range(len(u))])
    return rig


def _moved(rest: np.ndarray, rot: np.ndarray, trans: np.ndarray) -> np.ndarray:
    """Every vertex ``(V, 3)`` moved by every bone in every pose: ``(P, V, B, 3)``."""
    return np.einsum("pbij,vj->pvbi", rot, rest) + trans[:, None]


def _transforms(
    rest: np.ndarray, u: np.ndarray, w: np.ndarray, rot: np.ndarray, trans: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Each bone's transforms ``(P, B, 3, 3)``, ``(P, B, 3)`` refitted in turn (weighted Kabsch
    of ``w[:, b] v`` onto the poses ``u`` less the other bones' share), all poses at once."""
    rot, trans = rot.copy(), trans.copy()
    blend = np.einsum("vb,pvbi->pvi", w, _moved(rest, rot, trans))  # (P, V, 3)
    for b in np.flatnonzero(w.sum(0) > 0):  # the bones (tens), not the vertices
        on = np.flatnonzero(w[:, b] > 0)
        wb, src = w[on, b], rest[on]
        own = np.einsum("pij,vj->pvi", rot[:, b], src) + trans[:, b, None]  # (P, n, 3)
        left = u[:, on] - blend[:, on] + wb[None, :, None] * own
        r, t, _ = weighted_kabsch(src, left / wb[None, :, None], np.broadcast_to(wb**2, (len(u), len(on))))
        new = np.einsum("pij,vj->pvi", r, src) + t[:, None]
        blend[:, on] += wb[None, :, None] * (new - own)
        rot[:, b], trans[:, b] = r, t
    return rot, trans


def _weights(rest: np.ndarray, u: np.ndarray, rot: np.ndarray, trans: np.ndarray) -> np.ndarray:
    """Skin weights ``(V, B)``: per vertex, the non-negative weights summing to 1 over its
    ``CANDIDATES`` best bones that best reproduce it in every pose, then the
    ``MAX_INFLUENCES`` largest refitted alone."""
    moved = _moved(rest, rot, trans)  # (P, V, B, 3)
    bones = moved.shape[2]
    alone = ((moved - u[:, :, None]) ** 2).sum((0, 3))  # (V, B): each bone's error carrying the vertex alone
    cand = np.argsort(alone, axis=1)[:, : min(CANDIDATES, bones)]  # (V, C)
    a = np.take_along_axis(moved, cand[None, :, :, None], axis=2)  # (P, V, C, 3)
    gram = np.einsum("pvci,pvdi->vcd", a, a)
    rhs = np.einsum("pvci,pvi->vc", a, u)
    keep = np.ones(cand.shape, bool)
    x = _simplex_least_squares(gram, rhs, keep)
    if cand.shape[1] > MAX_INFLUENCES:
        top = np.argsort(-x, axis=1)[:, :MAX_INFLUENCES]
        keep = np.zeros(cand.shape, bool)
        np.put_along_axis(keep, top, True, axis=1)
        x = _simplex_least_squares(gram, rhs, keep)
    w = np.zeros((len(rest), bones))
    np.put_along_axis(w, cand, x, axis=1)
    return w / np.maximum(w.sum(1, keepdims=True), ZERO_WEIGHT)


def _simplex_least_squares(gram: np.ndarray, rhs: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    """``argmin x' G x - 2 h' x`` over the simplex (``x >= 0``, ``sum x = 1``, zero where not
    ``allowed``), per row: ``gram`` ``(V, C, C)``, ``rhs`` ``(V, C)``, ``allowed`` ``(V, C)`` bool;
    accelerated projected gradient from the uniform weights, step 1 / trace(G)."""
    x = np.where(allowed, 1.0, 0.0)
    x /= np.maximum(x.sum(1, keepdims=True), ZERO_WEIGHT)
    step = 1.0 / np.maximum(np.trace(gram, axis1=1, axis2=2), ZERO_WEIGHT)[:, None]
    y, t = x.copy(), 1.0
    for _ in range(WEIGHT_STEPS):  # iterations of a batched solve, not a loop over vertices
        grad = np.einsum("vcd,vd->vc", gram, y) - rhs
        new = _project(y - step * grad, allowed)
        t_next = 0.5 * (1 + np.sqrt(1 + 4 * t * t))
        y = new + ((t - 1) / t_next) * (new - x)
        x, t = new, t_next
    return x


def _project(v: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    """Euclidean projection of each row of ``v`` ``(V, C)`` onto the simplex over its
    ``allowed`` entries (the others zero), by the sorted-threshold rule."""
    big = np.where(allowed, v, -1e30)
    s = -np.sort(-big, axis=1)
    run = np.cumsum(np.where(s > -1e29, s, 0.0), axis=1) - 1
    k = np.arange(1, v.shape[1] + 1)
    ok = (s - run / k > 0) & (s > -1e29)
    rho = ok.shape[1] - 1 - np.argmax(ok[:, ::-1], axis=1)
    theta = np.take_along_axis(run, rho[:, None], 1) / (rho[:, None] + 1)
    return np.where(allowed, np.maximum(v - theta, 0.0), 0.0)
