"""Where an arm leaves the torso: the shoulder joint on the torso's side, the shoulder bone's
start near the spine, and the skin above the armpit that moves with the arm.

The rings of the distance from the belt part from the torso only below the armpit, so an arm's
first ring sits half way down its upper arm and the band around the shoulder is the spine's:
the spine would run through that band's centroid (pulled toward one shoulder) and the upper
arm would follow the chest. Here the torso's side is measured below the armpit (how far the
spine's own skin reaches toward the arm); the spine's skin beyond it, above the armpit, is the
arm's; the shoulder joint is the centre of the arm's section at that side; and the spine's rings
are re-centred on the skin they keep.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.measure import point_segment_distance
from .chains import Chain
from .reeb import Reeb

SIDE_BAND = (5.0, 1.5)  # the torso's side is measured from this many arm radii below the first ring to this many
SIDE_SLICE = 0.5  # in slices of the height this many arm radii thick
ABOVE = 1.0  # the arm takes the spine's skin past the side from this many arm radii below its first ring up
MARGIN = 0.25  # and down to LOWER arm radii below its first ring, where it lies this many arm radii past the side
LOWER = 2.0
OVER = 2.0  # and up to this many arm radii above the shoulder joint
CLAVICLE = 0.15  # the shoulder bone starts this share of the way from the spine to the shoulder joint
INSIDE = 0.5  # the shoulder joint lies at least this many arm radii nearer the mirror plane than the first ring
MIN_CLAIM = 8  # an arm takes the spine's skin only where at least this many vertices lie past the side


@dataclass
class Shoulder:
    """An arm's shoulder: the shoulder bone's head near the spine ``start`` ``(3,)``, the
    shoulder ``joint`` ``(3,)``, and the vertex indices ``claimed`` ``(K,)`` that leave the
    spine for the arm. Units are the mesh's."""

    start: np.ndarray
    joint: np.ndarray
    claimed: np.ndarray


def node_chains(reeb: Reeb, chains: list[Chain]) -> np.ndarray:
    """``(R,)``: the chain each Reeb node's vertices follow: its own chain's (the first chain
    that lists it), else the chain it is an extra node of, else its nearest node's."""
    out = np.full(len(reeb.f), -1)
    for ci in range(len(chains) - 1, -1, -1):
        out[list(chains[ci].extra)] = ci
    for ci in range(len(chains) - 1, -1, -1):
        out[chains[ci].nodes] = ci
    missing = np.flatnonzero(out < 0)
    on = np.flatnonzero(out >= 0)
    if len(missing) and len(on):
        near = on[np.linalg.norm(reeb.pos[missing][:, None] - reeb.pos[on][None], axis=-1).argmin(1)]
        out[missing] = out[near]
    return out


def _on_line(point: np.ndarray, line: np.ndarray) -> np.ndarray:
    """``(3,)``: the point of polyline ``line`` ``(P, 3)`` nearest ``point`` ``(3,)``."""
    d, t = point_segment_distance(point[None], line[:-1], line[1:])
    k = int(d[0].argmin())
    return line[k] + t[0, k] * (line[k + 1] - line[k])


def find_shoulders(
    reeb: Reeb, chains: list[Chain], v: np.ndarray, vown: np.ndarray
) -> tuple[dict[int, Shoulder], Reeb]:
    """The shoulder of each arm (a chain of role ``"arm"`` that leaves the spine, chain 0) of
    vertices ``v`` ``(V, 3)`` in the canonical frame (up +Z, the mirror plane x = 0), whose
    kept Reeb nodes are ``vown`` ``(V,)``: ``{chain: Shoulder}``, mirrored between twins; and
    the Reeb graph with the spine's rings re-centred on the vertices they keep."""
    if not chains or chains[0].role != "spine" or len(chains[0].nodes) < 2:
        return {}, reeb
    vchain = node_chains(reeb, chains)[vown]
    spine_v = np.flatnonzero(vchain == 0)
    out: dict[int, Shoulder] = {}
    for ci, c in enumerate(chains):
        if c.role != "arm" or c.parent != 0:
            continue
        found = _shoulder(reeb, c, v, spine_v)
        if found is not None:
            out[ci] = found
    for ci, sh in list(out.items()):  # twins: one joint mirrored, each side's own skin
        m = chains[ci].mirror
        if chains[ci].twin and m > ci and m in out:
            joint = 0.5 * (sh.joint + out[m].joint * [-1.0, 1.0, 1.0])
            sh.joint, out[m].joint = joint, joint * [-1.0, 1.0, 1.0]
    if not out:
        return out, reeb
    claimed = np.concatenate([sh.claimed for sh in out.values()])
    pos = reeb.pos.copy()
    keep = np.ones(len(v), dtype=bool)
    keep[claimed] = False
    nodes = np.asarray(chains[0].nodes)
    kept = keep & np.isin(vown, nodes)
    count = np.bincount(vown[kept], minlength=len(pos)).astype(np.float64)
    sums = np.stack([np.bincount(vown[kept], v[kept, k], minlength=len(pos)) for k in range(3)], axis=1)
    lost = nodes[(np.bincount(vown[~keep], minlength=len(pos))[nodes] > 0) & (count[nodes] > 0)]
    pos[lost] = sums[lost] / count[lost, None]
    reeb = Reeb(pos, reeb.f, reeb.radius, reeb.count, reeb.parent, reeb.node_of_cluster)
    line = pos[nodes]
    for sh in out.values():
        at = _on_line(sh.joint, line)
        sh.start = at + CLAVICLE * (sh.joint - at)
    for ci, sh in out.items():
        m = chains[ci].mirror
        if chains[ci].twin and m > ci and m in out:
            start = 0.5 * (sh.start + out[m].start * [-1.0, 1.0, 1.0])
            sh.start, out[m].start = start, start * [-1.0, 1.0, 1.0]
    return out, reeb


def _shoulder(reeb: Reeb, chain: Chain, v: np.ndarray, spine_v: np.ndarray) -> Shoulder | None:
    """The shoulder of the arm ``chain`` (``None`` where the arm does not leave to one side or
    the spine's skin does not reach past the torso's side toward it): heights are along up
    (+Z) from the arm's first ring, reaches out along its side of the mirror plane (x = 0)."""
    first = reeb.pos[chain.nodes[0]]
    radius = float(np.median(reeb.radius[chain.nodes[:4]]))
    if abs(first[0]) <= radius or radius <= 0:
        return None
    height, reach = v[spine_v, 2] - first[2], np.sign(first[0]) * v[spine_v, 0]
    below = (height > -SIDE_BAND[0] * radius) & (height < -SIDE_BAND[1] * radius) & (reach > 0)
    if below.sum() < MIN_CLAIM:
        return None
    # The torso's side: the median over slices of the height of how far each reaches (a slice
    # through the armpit, where the arm's skin below its first ring is the spine's, is an outlier).
    slices = np.floor((height[below] + SIDE_BAND[0] * radius) / (SIDE_SLICE * radius)).astype(np.int64)
    widest = np.full(int(slices.max()) + 1, -np.inf)
    np.maximum.at(widest, slices, reach[below])
    side = float(np.median(widest[np.isfinite(widest)]))
    past = (reach > side) & (height > -ABOVE * radius)
    section = past & (reach < side + radius)
    # Below that, the arm's skin the spine holds beside the armpit (past the side by a margin).
    past |= (reach > side + MARGIN * radius) & (height > -LOWER * radius)
    if section.sum() < MIN_CLAIM:
        return None
    joint = v[spine_v[section]].mean(0)
    if abs(joint[0]) > abs(first[0]) - INSIDE * radius:
        return None  # not an arm leaving the side (a bump rising from the shoulder)
    past &= height < joint[2] - first[2] + OVER * radius
    return Shoulder(joint.copy(), joint, spine_v[past])
