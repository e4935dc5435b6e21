"""Skin weights along the chains: a vertex follows the bones of its own branch at its arc
position along it (from ``f``), blended linearly at joints and with the parent bone at a limb's
root; ``implausible_weights`` tells other weights (Blender's bone heat) that cross limbs."""

from __future__ import annotations

import numpy as np

from .chains import Chain
from .layout import Bones, Rig
from .reeb import Reeb

BLEND = 0.25  # joint blends span this fraction of the shorter adjacent bone on each side


def surface_weights(
    reeb: Reeb, chains: list[Chain], bones: Bones, node_s: list, vown: np.ndarray, vf: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Each vertex's weights ``(V, B)`` (rows sum to 1) from its arc position along its own
    chain, and its chain ``(V,)``. ``node_s``: ``place_bones``' arc positions of each chain's
    nodes and joints; ``vown`` ``(V,)``: each vertex's kept node; ``vf`` ``(V,)``: its ``f``."""
    n_nodes = len(reeb.f)
    chain_of = np.full(n_nodes, -1)
    s_of = np.zeros(n_nodes)
    slope = np.ones(n_nodes)
    for ci, c in enumerate(chains):
        s_nodes = node_s[ci][0]
        for k, n in enumerate(c.nodes):
            if chain_of[n] < 0:
                chain_of[n] = ci
                s_of[n] = s_nodes[k]
                nb = c.nodes[k + 1] if k + 1 < len(c.nodes) else (c.nodes[k - 1] if k > 0 else n)
                df = reeb.f[nb] - reeb.f[n]
                slope[n] = (1.0 if df >= 0 else -1.0) * (1.0 if k + 1 < len(c.nodes) else -1.0)
    for ci, c in enumerate(chains):
        for n in c.extra:
            if chain_of[n] < 0:
                chain_of[n], s_of[n], slope[n] = ci, 0.0, 0.0
    # Nodes off every chain (a fold that was not on any path) take their nearest chain node.
    missing = np.flatnonzero(chain_of < 0)
    if len(missing):
        on = np.flatnonzero(chain_of >= 0)
        near = on[np.linalg.norm(reeb.pos[missing][:, None] - reeb.pos[on][None], axis=-1).argmin(1)]
        chain_of[missing], s_of[missing], slope[missing] = chain_of[near], s_of[near], 0.0
    vchain = chain_of[vown]
    s = s_of[vown] + slope[vown] * (vf - reeb.f[vown])
    w = np.zeros((len(vown), len(bones)))
    for ci in range(len(chains)):
        sel = np.flatnonzero(vchain == ci)
        ids = np.flatnonzero(bones.chains == ci)
        cuts = node_s[ci][1]
        length = np.diff(cuts)
        sv = np.clip(s[sel], 0, cuts[-1])
        b = np.clip(np.searchsorted(cuts, sv, side="right") - 1, 0, len(ids) - 1)
        w[sel, ids[b]] = 1.0
        # Blend across each joint, over a quarter of the shorter bone on each side.
        for j in range(1, len(cuts) - 1):
            h = BLEND * min(length[j - 1], length[j])
            t = np.clip((sv - (cuts[j] - h)) / max(2 * h, 1e-12), 0, 1)
            near = (sv > cuts[j] - h) & (sv < cuts[j] + h)
            r = sel[near]
            w[r] = 0.0
            w[r, ids[j - 1]] = 1 - t[near]
            w[r, ids[j]] = t[near]
        pb = int(bones.parents[ids[0]])
        if pb >= 0:  # a limb's root blends with the bone it hangs from
            h = BLEND * length[0]
            near = sv < h
            t = 0.5 + 0.5 * sv[near] / max(h, 1e-12)
            r = sel[near]
            w[r] *= t[:, None]
            w[r, pb] += 1 - t
    w /= np.maximum(w.sum(1, keepdims=True), 1e-12)
    return w, vchain


def implausible_weights(rig: Rig, weights: np.ndarray, share: float = 0.25) -> np.ndarray:
    """``(V,)`` bool: vertices with no weight, or with more than ``share`` of their weight in
    ``weights`` ``(V, B)`` on bones of other limbs than their own (``Rig.allowed``). Blender's
    bone heat sometimes gives part of a body to a limb's bones (a belly that follows a raised
    arm, ears that follow a leg); this tells such a result from a sound one."""
    w = np.asarray(weights, dtype=np.float64)
    total = w.sum(1)
    off = (w * ~rig.allowed()).sum(1)
    return (total <= 0) | (off > share * np.maximum(total, 1e-12))
