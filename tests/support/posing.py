"""A rig's limb posed for checking its weights: the test suite's and ``tools.eval_rig``'s."""

from __future__ import annotations

import numpy as np

from point2skeleton_addon.core.rig.layout import Rig


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """``(3, 3)``: the rotation by ``angle`` radians about unit ``axis`` (Rodrigues)."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def pose_limb(
    rig: Rig, vertices: np.ndarray, chain: int, weights: np.ndarray | None = None, angle: float = np.pi / 4
) -> tuple[set[int], np.ndarray, np.ndarray] | None:
    """Chain ``chain``'s first bone turned ``angle`` radians about its roll's up vector crossed
    with it, the mesh ``vertices`` ``(V, 3)`` deformed by linear blend skinning with ``weights``
    ``(V, B)`` (default the rig's). Returns the chain and those hanging from it (a set of chain
    indices), the vertices turned rigidly ``(V, 3)`` and the posed ones ``(V, 3)``; ``None`` where
    the bone's up vector lies along it."""
    b = rig.bones
    sub = {chain}
    while more := {k for k, p in enumerate(rig.chain_parents) if p in sub} - sub:
        sub |= more
    first = int(np.flatnonzero(b.chains == chain)[0])
    head = b.heads[first]
    axis = np.cross(b.tails[first] - head, b.ups[first])
    if np.linalg.norm(axis) < 1e-12:
        return None
    rot = _rotation(axis / np.linalg.norm(axis), angle)
    w = rig.weights if weights is None else weights
    turned = (vertices - head) @ rot.T + head
    posed = vertices + w[:, np.isin(b.chains, sorted(sub))].sum(1, keepdims=True) * (turned - vertices)
    return sub, turned, posed


def posed_limbs(rig: Rig, v: np.ndarray, f: np.ndarray) -> list[tuple[str, float, float]]:
    """Each limb chain's first bone turned 45 degrees, the mesh ``v`` ``(V, 3)`` with faces ``f``
    ``(F, 3)`` deformed by linear blend skinning with the rig's weights: per limb its name, the
    share of the vertices outside it (its chain and those hanging from it) that move more than
    0.5 % of the diagonal, and its longest edge over its rest length."""
    d = float(np.linalg.norm(np.ptp(v, 0)))
    e = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1), axis=0)
    rest = np.maximum(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1), 1e-12)
    out = []
    for c in range(1, len(rig.chain_names)):
        if (limb := pose_limb(rig, v, c)) is None:
            continue
        sub, _, posed = limb
        outside = ~np.isin(rig.vertex_chain, sorted(sub))
        leak = float((np.linalg.norm(posed - v, axis=1)[outside] > 0.005 * d).mean())
        stretch = float((np.linalg.norm(posed[e[:, 0]] - posed[e[:, 1]], axis=1) / rest).max())
        out.append((rig.chain_names[c], leak, stretch))
    return out
