"""Part boundaries on the surface: the parts grown from their sure points up to the concave
creases and necks between them, and (on a cloud of surface points) parts whose shared boundary
crosses no crease merged (the end cap of a thick cylinder, a body's shoulders), since a part
boundary lies where the surface folds inwards (the minima rule), not across a flat or convex
stretch of it."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.sparse import coo_matrix

from ..skeleton.skeletal_mesh import SkeletalMesh
from .surface import CREASE_FLOOR, ISLAND, MAX_COST
from .tubes import ALIGN, SAME_RADIUS, THICKER, median_radius

SURE = 1.0  # a point is sure of its part when every other part costs at least this much there
OPEN = 0.9  # two parts whose boundary keeps this share of its links' weight (no crease across it) are one
FLAT = 0.8  # a link keeping this share of its weight crosses no crease
MIN_SPAN = 1e-12  # the least length of a link (two points at one place)
REACH = MAX_COST  # a part's cost where its spheres reach nowhere near a point (the clipped cost)


def typical(skel: SkeletalMesh, sphere_label: np.ndarray, sphere: np.ndarray, parts: int) -> np.ndarray:
    """``(M,)`` bool: whether each surface point's sphere (``sphere`` ``(M,)``, of part
    ``sphere_label`` ``(N,)`` in 0..parts-1) is no thinner than the median over its part's points
    of their spheres' radii, over ``THICKER``: not a limb's sphere that the body's part took
    where the limb joins it (the median is the points', not the spheres': a part is as thick as
    the surface it carries, whatever spheres a junction gave it)."""
    own = np.asarray(skel.radii, np.float64)[sphere]
    part = sphere_label[sphere]
    return own * THICKER >= median_radius(own, part, parts)[part]


def grown_labels(
    cost: np.ndarray, fit: np.ndarray, sites: np.ndarray, crease: Any, weight: np.ndarray, *, keep_stray: bool = False
) -> np.ndarray:
    """Labels ``(M,)`` int64 grown over the surface from each part's sure points, so that part
    boundaries settle on concave creases and necks rather than where the power cells meet.

    A point is sure of its part (``cost`` ``(M, P)``'s least) when its sphere is ``fit`` ``(M,)``
    bool (``typical``) and every other part costs at least ``SURE`` there (or half the part's best
    margin, in a part with no such point), in a patch of such points carrying at least ``ISLAND``
    times the ``weight`` ``(M,)`` of the part's largest (patches bounded by creases: a plate's
    spheres that reach down a leg past the crease are not the plate's; a wing's two halves either
    side of a fuselage are both the wing's): the far end of a limb, the core of a body. Every
    other point takes the part of the sure point nearest it along the links of ``crease`` (``(M, M)``,
    symmetric, in ``CREASE_FLOOR``..1: 1 on a flat or convex surface, near 0 across a concave
    crease), a link's length being the distance between its ``sites`` ``(M, 3)`` over its crease
    factor: a part grows up to a crease, where the other part reaches from its side.

    With ``keep_stray`` (a mesh's final labels), a point whose sphere is not ``fit`` and onto
    which a part whose spheres reach nowhere near it (its cost ``REACH``) grew keeps its own part
    and grows it as a sure point does: a leg whose thin spheres are one part with a thick body
    stays the body's, where the nearest sure points along a smooth surface (a chest running into
    the front of the leg) are a head's. Without it (``merge_open``, which merges a bare cloud's
    body pieces by where they grow) such a point, often a piece about to merge, takes the part
    grown onto it.
    """
    m, p = cost.shape
    own = cost.argmin(1)
    if p == 1 or crease.nnz == 0:
        return own.astype(np.int64)
    margin = np.partition(cost, 1, axis=1)[:, 1]
    has_fit = np.bincount(own[fit], minlength=p) > 0
    fit = fit | ~has_fit[own]
    best = np.zeros(p)
    np.maximum.at(best, own[fit], np.minimum(margin[fit], MAX_COST))
    sure = fit & (margin >= np.minimum(SURE, 0.5 * best[own]))
    g = crease.tocoo()
    sure &= _main_patches(sure, own, g, weight, p)
    length = np.linalg.norm(sites[g.row] - sites[g.col], axis=1) / np.maximum(g.data, CREASE_FLOOR)
    links = coo_matrix((np.maximum(length, MIN_SPAN), (g.row, g.col)), shape=(m, m)).tocsr()
    grown = _grown_from(links, sure, own)
    if not keep_stray:
        return grown
    # a thin run of spheres in a thick part (a leg that is one part with the body) has no sure point, and the part
    # grown onto it may be one whose spheres reach nowhere near it (a head's, down the front of the leg)
    stray = ~fit & (grown != own) & (cost[np.arange(m), grown] >= REACH)
    if stray.any():
        grown = _grown_from(links, sure | stray, own)
    return grown


def _grown_from(links: Any, sources: np.ndarray, own: np.ndarray) -> np.ndarray:
    """``(M,)`` int64: the part ``own`` ``(M,)`` of the point of ``sources`` ``(M,)`` bool nearest
    each point along ``links`` (``(M, M)`` lengths); its own part where none is connected."""
    from scipy.sparse.csgraph import dijkstra

    found = dijkstra(links, directed=False, indices=np.flatnonzero(sources), return_predecessors=True, min_only=True)
    source = np.asarray(found[2], np.int64)
    return np.where(source >= 0, own[np.maximum(source, 0)], own).astype(np.int64)


def _main_patches(sure: np.ndarray, own: np.ndarray, links: Any, weight: np.ndarray, parts: int) -> np.ndarray:
    """``(M,)`` bool: the sure points in a patch of their part's (sure points of one part joined
    by links across no crease: ``links``, a coo matrix of crease factors, at least ``FLAT``)
    carrying at least ``ISLAND`` times the ``weight`` of that part's largest patch."""
    from scipy.sparse.csgraph import connected_components

    m = len(sure)
    keep = sure[links.row] & sure[links.col] & (own[links.row] == own[links.col]) & (links.data >= FLAT)
    joined = coo_matrix((np.ones(int(keep.sum())), (links.row[keep], links.col[keep])), shape=(m, m))
    k, patch = connected_components(joined, directed=False)
    carried = np.bincount(patch, weights=np.where(sure, weight, 0.0), minlength=k)
    part_of = np.zeros(k, np.int64)
    part_of[patch] = own
    largest = np.zeros(parts)
    np.maximum.at(largest, part_of, carried)
    return sure & (carried >= ISLAND * largest[part_of])[patch]


def openness(label: np.ndarray, weights: Any, crease: Any, parts: int) -> tuple[np.ndarray, np.ndarray]:
    """How open each boundary between two parts is.

    Args:
        label: ``(M,)`` int64 each surface point's part (0..parts-1).
        weights: ``(M, M)`` the links' weights (their length share, times their crease factor);
            ``crease``: the crease factors alone, the same pattern.

    Returns:
        ``(parts, parts)`` the share of the boundary's link weight that its creases keep (1: no
        crease across it) and ``(parts, parts)`` the boundary's length (its links' weight, creases
        undone); 0 where two parts do not touch.
    """
    w, c = weights.tocoo(), crease.tocoo()
    base = w.data / np.maximum(c.data, CREASE_FLOOR)
    across = label[w.row] != label[w.col]
    key = label[w.row[across]] * parts + label[w.col[across]]
    kept = np.bincount(key, weights=w.data[across], minlength=parts * parts).reshape(parts, parts)
    length = np.bincount(key, weights=base[across], minlength=parts * parts).reshape(parts, parts)
    return np.where(length > 0, kept / np.maximum(length, 1e-30), 0.0), length


def _one_tube(
    skel: SkeletalMesh, part: np.ndarray, sphere: np.ndarray, label: np.ndarray, curve: np.ndarray
) -> np.ndarray:
    """``(P, P)`` bool: pairs of curve parts that are one tube a gap in the skeleton broke: as
    thick (``SAME_RADIUS``, by their points' spheres' median radius) and along one axis (within
    ``ALIGN``; a part's axis is the principal axis of its spheres' centers, ``part`` ``(N,)``)."""
    q = len(curve)
    r = np.asarray(skel.radii, np.float64)
    thick = median_radius(r[sphere], label, q)
    c = np.asarray(skel.centers, np.float64)
    counts = np.bincount(part, minlength=q).astype(np.float64)
    mean = (
        np.stack([np.bincount(part, weights=c[:, k], minlength=q) for k in range(3)], 1)
        / np.maximum(counts, 1)[:, None]
    )
    d = c - mean[part]
    cov = np.zeros((q, 3, 3))
    np.add.at(cov, part, d[:, :, None] * d[:, None, :])
    axis = np.linalg.eigh(cov)[1][:, :, 2]
    alike = np.minimum(thick[:, None], thick[None]) >= SAME_RADIUS * np.maximum(thick[:, None], thick[None])
    aligned = np.abs(axis @ axis.T) >= ALIGN
    return alike & aligned & curve[:, None] & curve[None] & (counts >= 2)[:, None] & (counts >= 2)[None]


def merge_open(
    cost: np.ndarray,
    sites: np.ndarray,
    graph: tuple[Any, Any],
    skel: SkeletalMesh,
    sphere_label: np.ndarray,
    sphere: np.ndarray,
    weight: np.ndarray,
    curve: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Surface labels grown from the parts' sure points (``grown_labels``), with parts whose
    shared boundary crosses no crease merged, one pair at a time and grown again.

    The pair merged first is the one with the longest open boundary (``openness`` at least
    ``OPEN``): the cap of a thick cylinder and the cylinder's side, before the cap and a leg that
    the cap's spheres reached down (once the cap is the body's, the leg grows up to its crease).

    Args:
        cost: ``(M, P)`` float32 each part's cost at each surface point (``power_cells``).
        sites: ``(M, 3)`` the surface points; ``graph``: their links' weights and crease
            factors (``cloud_graph``).
        skel: the skeletal mesh (N spheres), ``sphere_label`` ``(N,)`` their parts (0..P-1),
            ``sphere`` ``(M,)`` each point's sphere (its power cell's). ``weight``: ``(M,)`` each
            point's area (1 for a cloud's points). ``curve``: ``(P,)`` bool, the curve parts: a
            limb, whose skeleton has one clear dimension, keeps its own part wherever the growth
            put its boundary; only the pieces of a body (its sheets and blobs) are merged away.

    Returns:
        ``(M,)`` int64 labels (0..Q-1), ``(P,)`` int64 each part's merged part (the survivors in
        their order) and the merged ``(M, Q)`` cost (a merged part's is the least of its parts').
    """
    weights, crease = graph
    cost = cost.copy()
    p = cost.shape[1]
    into = np.arange(p)
    alive = np.ones(p, bool)
    while True:
        live = np.flatnonzero(alive)
        rank = np.full(p, -1, np.int64)
        rank[live] = np.arange(len(live))
        sub = cost[:, live]
        part = rank[into[sphere_label]]
        label = grown_labels(sub, typical(skel, part, sphere, len(live)), sites, crease, weight)
        if len(live) == 1:
            break
        share, length = openness(label, weights, crease, len(live))  # symmetric: so are the links
        lower = np.arange(len(live))[:, None] < np.arange(len(live))[None]  # the lower number (more surface) stays
        tube = _one_tube(skel, part, sphere, label, curve[live])
        length = np.where((share >= OPEN) & lower & (~curve[live][None] | tube), length, 0.0)
        if not length.any():
            break
        i, j = np.unravel_index(np.argmax(length), length.shape)
        a, b = live[i], live[j]
        cost[:, a] = np.minimum(cost[:, a], cost[:, b])
        alive[b] = False
        into[into == b] = a
    _, merged = np.unique(into, return_inverse=True)
    return label, merged.astype(np.int64), cost[:, np.flatnonzero(alive)]
