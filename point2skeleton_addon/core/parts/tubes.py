"""Tubes that run on through a cut: two curve parts whose ends face each other on one line, with
about the same radius, are one tube that a junction or a gap interrupted (a fuselage through its
wings, a torso past the arms' joint, a leg whose skeleton broke at the knee). They become one part,
with the spheres on the line between their ends (inside the tube) given to it."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..skeleton.skeletal_mesh import SkeletalMesh

ALIGN = np.cos(np.radians(30.0))  # both ends point along the line between them within this angle
SAME_RADIUS = 0.7  # the thinner tube's radius is at least this share of the thicker's
GAP = 8.0  # the ends are at most this many tube radii apart
THICKER = 1.5  # no sphere on the line between them is thicker than this many tube radii (a torso between arms)
SAMPLES = 8  # points along that line that must each lie near a sphere (no gap in the shape)
REACH = 2.0  # ... within this many of its radii of its center
STEM = 3.0  # an end's direction is taken from its part's spheres within this many radii of it


def _ends(skel: SkeletalMesh, label: np.ndarray, curve: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The free ends of the curve parts (``curve`` ``(P,)`` bool), their directions and radii.

    An end is a vertex of a curve part with at most one skeletal neighbour in its own part, no
    thicker than ``THICKER`` times its part's median radius (the tube's radius, returned ``(K,)``).
    Its direction ``(K, 3)`` is unit, from the mean of its part's centers within ``STEM`` tube radii
    to it.
    """
    n = skel.num_vertices
    pairs = skel.all_edges()
    inside = label[pairs[:, 0]] == label[pairs[:, 1]]
    degree = np.bincount(pairs[inside].ravel(), minlength=n)
    end = np.flatnonzero(curve[label] & (degree <= 1))
    if not len(end):
        return end, np.empty((0, 3)), np.empty(0)
    c, r = np.asarray(skel.centers, np.float64), np.asarray(skel.radii, np.float64)
    # each part's own thickness: its spheres' median radius (an end deep inside a thicker body is not the tube's)
    order = np.lexsort((r, label))
    first = np.searchsorted(label[order], np.arange(len(curve)))
    count = np.bincount(label, minlength=len(curve))
    thick = r[order[np.minimum(first + count // 2, len(r) - 1)]]
    tube = thick[label[end]]
    near = np.linalg.norm(c[None] - c[end][:, None], axis=2) <= STEM * tube[:, None]  # (K, N)
    near &= label[None] == label[end][:, None]
    stem = (near[:, :, None] * c[None]).sum(1) / np.maximum(near.sum(1), 1)[:, None]
    d = c[end] - stem
    length = np.linalg.norm(d, axis=1)
    ok = (length > 0.25 * tube) & (r[end] <= THICKER * tube)  # a part of one sphere has no direction
    return end[ok], d[ok] / length[ok][:, None], tube[ok]


def join_tubes(skel: SkeletalMesh, label: np.ndarray, curve: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertex labels ``(N,)`` with tubes interrupted by a cut joined (the lower label kept).

    Args:
        skel: the skeletal mesh; ``label`` ``(N,)`` int64 its vertices' parts (0..P-1).
        curve: ``(P,)`` bool, which parts are curves.

    Returns:
        New labels (parts may be left unused: renumber them), the same array when no ends match,
        and ``(P,)`` int64 each old part's new label.
    """
    p = len(curve)
    same = np.arange(p)
    end, direction, thick = _ends(skel, label, curve)
    if len(end) < 2:
        return label, same
    c, r = np.asarray(skel.centers, np.float64), np.asarray(skel.radii, np.float64)
    a, b = np.triu_indices(len(end), 1)
    a, b = a[label[end[a]] != label[end[b]]], b[label[end[a]] != label[end[b]]]
    gap = c[end[b]] - c[end[a]]
    dist = np.linalg.norm(gap, axis=1)
    ra, rb = thick[a], thick[b]
    unit = gap / np.maximum(dist, 1e-12)[:, None]
    toward = np.where(
        dist > 0.5 * np.minimum(ra, rb),
        np.minimum((direction[a] * unit).sum(1), -(direction[b] * unit).sum(1)),
        -(direction[a] * direction[b]).sum(1),  # ends on one sphere: the two directions are opposed
    )
    facing = (toward >= ALIGN) & (np.minimum(ra, rb) >= SAME_RADIUS * np.maximum(ra, rb))
    facing &= dist <= GAP * np.maximum(ra, rb)
    if not facing.any():
        return label, same
    a, b = a[facing], b[facing]
    seg0, seg1 = c[end[a]], c[end[b]]
    tube = 0.5 * (thick[a] + thick[b])
    axis = seg1 - seg0
    along = ((c[None] - seg0[:, None]) * axis[:, None]).sum(2)  # (J, N)
    t = np.clip(along / np.maximum((axis * axis).sum(1), 1e-24)[:, None], 0, 1)
    off = np.linalg.norm(c[None] - (seg0[:, None] + t[:, :, None] * axis[:, None]), axis=2)  # (J, N)
    # the line runs inside the shape (each sample near a sphere: within REACH radii of its center;
    # a skeleton broken in a tube leaves a gap of a few radii) and through nothing thicker than the
    # tube (the largest sphere holding a sample: a torso between two arms is thicker)
    u = np.linspace(0.0, 1.0, SAMPLES)
    probe = seg0[:, None] + u[None, :, None] * axis[:, None]  # (J, S, 3)
    gap_to = np.linalg.norm(probe[:, :, None] - c[None, None], axis=3)  # (J, S, N)
    covered = (gap_to <= REACH * r[None, None]).any(2).all(1)
    held = np.where(gap_to <= r[None, None], r[None, None], 0.0).max(2)  # (J, S)
    slim = (held <= THICKER * tube[:, None]).all(1)
    keep = covered & slim
    if not keep.any():
        return label, same
    a, b, off, tube = a[keep], b[keep], off[keep], tube[keep]
    label = label.copy()
    # the spheres on the line between two facing ends, as thick as the tube, are inside it
    within = (off <= 0.5 * tube[:, None]) & (r[None] >= SAME_RADIUS * tube[:, None])
    part_a, part_b = label[end[a]], label[end[b]]
    j, v = np.nonzero(within)
    label[v] = part_a[j]
    # the joined parts, transitively (a torso past two junctions): the least label of each group
    g: Any = coo_matrix((np.ones(len(a)), (part_a, part_b)), shape=(p, p))
    group = connected_components(g, directed=False)[1]
    least = np.full(group.max() + 1, p)
    np.minimum.at(least, group, np.arange(p))
    merged = least[group]
    return merged[label], merged


def median_radius(radii: np.ndarray, label: np.ndarray, parts: int) -> np.ndarray:
    """``(parts,)`` each part's median sphere radius (``label`` ``(N,)`` in 0..parts-1; 0 for an unused part)."""
    order = np.lexsort((radii, label))
    first = np.searchsorted(label[order], np.arange(parts))
    count = np.bincount(label, minlength=parts)
    return np.where(count > 0, radii[order[np.minimum(first + count // 2, len(radii) - 1)]], 0.0)
