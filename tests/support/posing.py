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
