"""Medial refinement: move skeletal spheres onto the medial axis of an oriented surface sample.

The skeletal point network places each center as a convex combination of input points, which
puts some of them outside the shape (in the concave space between a chair's legs, in a mug's
cavity) and others off the medial axis (shifted towards one side of a tube). When the input has
outward normals (every mesh does), each center is moved onto the medial points of the input
points nearest to it. The medial point of surface point ``p`` is the center of the maximal
inscribed ball that touches the surface at ``p``:

- the ball tangent at ``p`` with inward normal ``-n`` has center ``p - t n``; input point ``q``
  falls inside it once ``t > |q - p|^2 / (2 (p - q) . n)``, so the shrinking-ball radius
  (Ma et al. 2012) is the smallest such ``t`` over all ``q``, in closed form (with a small
  margin, so that a mesh's facets do not stop the ball at every vertex);
- on a sparse sample a thin part's opposite side can slip between samples, so ``t`` is also
  capped at half the chord that the inward ray cuts through the shape, with inside decided by
  the winding number of the oriented points (Barill et al. 2018), and at half the offset of the
  nearest sample of the opposite wall (``OrientedCloud.opposite_offset``): in a part thinner
  than ``MARGIN`` the ball is not stopped by that wall, and the winding number there is noise.

A center takes the inverse-distance-weighted mean of the medial points (and radii) of its
``FEET`` nearest input points, or, if that mean is not inside, the medial point of the nearest
one. A move that does not land inside the surface and the bounding box is not made.

Then ``inside_links`` drops the faces and edges that cross empty space, and ``cover_gaps`` /
``link_new_spheres`` add inscribed balls where no sphere reaches the surface (a thin part the
network left empty) and link them in; once linked, spurs are pruned and the spheres inside curve chains are
straightened (``curves``). ``OrientedCloud`` holds the oriented points and their
winding-number inside test for all of these; for a bare cloud, whose normals were estimated,
the test also asks the point to be hidden from every view of the points' depth buffers
(``occlusion``), which wrong signs do not fool, or, deep inside a consistently oriented part, from
all but a few (a scan's hole where it stood: ``OrientedCloud.inside``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from math import ceil

import numpy as np

from ..completion.complete import complete
from ..completion.spans import span_gaps
from ..geometry.measure import (
    ZERO_LENGTH,
    ZERO_WEIGHT,
)
from ..options import SkeletonizeOptions
from ..surface.cloud import OrientedCloud
from ..timing import timed
from .curves import prune_spurs, straighten
from .meshing import NormalizedSkeleton
from .power_links import power_links
from .skeletal_mesh import face_edges
from .topology import match_genus

FEET = 4  # a center moves to the distance-weighted mean of its nearest surface points' medial points
CORNER = 0.3  # a sphere covers the surface up to this many radii outside it (a cube's corner is 0.73 radii out:
# it gets spheres of its own, which the Hausdorff distance of the envelope to the surface rewards)
SEED_REACH = 3.0  # a new sphere's seed may rank by up to this many of its ball's radii of gap
NOISE_GAP = 3.0  # noise standard deviations: the gap covering's reach in a noisy scan, where that is more
FOOT_SOFTENING = 1e-3  # fraction of the diagonal added to a foot's distance in its inverse-distance weight
SEED_STEP = 1e-3  # fraction of the diagonal: a new sphere's search starts this far inside its surface point
ROUND_SHARE = 0.5  # cover_gaps spends at most this share of its remaining spheres per round, rounded up (6 for 50)
UNBOUNDED = 1e30  # stands for an infinite shrinking-ball radius in the seed ranking
LINK_SLACK = 0.75  # spacings along the sheet: a thin link's probe this near a sample is on it (sampling resolution)
THIN_LINK = 0.75  # spacings: a link of a smaller interpolated radius lies where the winding number is unreliable


@dataclass(frozen=True)
class RefineOptions:
    """How the refinement adds spheres: where the surface is farther than ``cover_gap`` (a
    fraction of the bounding-box diagonal) from every sphere, at most ``cover_max_new`` times the
    network's sphere count (at least one). ``complete``: a partial scan's gaps are closed from
    its mirror image first (``completion.complete``; Fill Missing asks for it)."""

    cover_gap: float = 0.02
    cover_max_new: float = 0.5
    complete: bool = False

    def for_surface(self, surface: int, k: int, options: SkeletonizeOptions | None = None) -> RefineOptions:
        """These options for a surface of ``surface`` points read beside the network's ``k``: a
        denser surface resolves finer parts, which take more of the added spheres, so the cap on
        them grows with the spacing's ratio, sqrt(surface / k) (docs/quality.md, "Dense scans");
        the user's ``options`` with Fill Missing also complete a partial scan's gaps."""
        out = replace(self, complete=True) if options is not None and options.fill_missing else self
        if surface <= k:
            return out
        return replace(out, cover_max_new=out.cover_max_new * float(np.sqrt(surface / k)))


@dataclass
class MedialRefinement:
    """Refined centers ``(N, 3)``, the radius ``(N,)`` of each moved center's inscribed ball
    (the points' units; NaN where unchanged) and which centers moved ``(N,)`` bool."""

    centers: np.ndarray
    radius: np.ndarray
    moved: np.ndarray


def medial_refine(centers: np.ndarray, cloud: OrientedCloud) -> MedialRefinement:
    """Move centers ``(N, 3)`` onto the maximal inscribed balls of an oriented point sample.

    A center moves only where the new position is inside the surface (winding number > 0.5)
    and inside the points' bounding box.
    """
    c = np.asarray(centers, np.float64)
    p, n, known = cloud.points, cloud.normals, cloud.known
    out = MedialRefinement(centers=c.copy(), radius=np.full(len(c), np.nan), moved=np.zeros(len(c), dtype=bool))
    if known.sum() < 4:
        return out
    lo, hi, diag = p.min(0), p.max(0), cloud.diag
    inside = cloud.inside
    ps, ns = p[known], n[known]
    k = min(FEET, len(ps))
    if cloud.neighbours is not None and known.all() and 1 < k < len(ps):  # the shared tree holds the known points
        foot_dist, feet = cloud.neighbours.tree.query(c, k=k)  # (N, k), nearest first
        feet = np.asarray(feet, np.int64).reshape(-1, k)
        foot_dist = np.asarray(foot_dist).reshape(-1, k)
    else:
        d2 = np.maximum((c * c).sum(-1)[:, None] + (ps * ps).sum(-1)[None] - 2 * c @ ps.T, 0)
        near = np.argpartition(d2, k - 1, axis=1)[:, :k] if k < len(ps) else np.tile(np.arange(len(ps)), (len(c), 1))
        feet = np.take_along_axis(near, np.argsort(np.take_along_axis(d2, near, 1), axis=1), 1)  # nearest first
        foot_dist = np.sqrt(np.take_along_axis(d2, feet, 1))
    origin, normal = ps[feet].reshape(-1, 3), ns[feet].reshape(-1, 3)
    depth = cloud.medial_depth(feet.ravel()).reshape(-1, k)
    medial = (origin - np.nan_to_num(depth).reshape(-1, 1) * normal).reshape(-1, k, 3)
    weight = np.where(np.isfinite(depth), 1 / (foot_dist + FOOT_SOFTENING * diag), 0.0)
    total = weight.sum(1)
    blended = (weight[..., None] * medial).sum(1) / np.maximum(total, ZERO_WEIGHT)[:, None]
    blended_depth = (weight * np.nan_to_num(depth)).sum(1) / np.maximum(total, ZERO_WEIGHT)
    nearest_foot = (medial[:, 0], depth[:, 0], np.isfinite(depth[:, 0]))
    for cand, cand_depth, valid in ((blended, blended_depth, total > 0), nearest_foot):
        todo = valid & ~out.moved
        todo[todo] &= ((cand[todo] >= lo) & (cand[todo] <= hi)).all(1)
        if not todo.any():
            continue
        ok = np.zeros(len(c), dtype=bool)
        ok[todo] = inside(cand[todo])
        out.centers[ok] = cand[ok]
        out.radius[ok] = cand_depth[ok]
        out.moved |= ok
    return out


def inside_links(
    centers: np.ndarray, edges: np.ndarray, faces: np.ndarray, cloud: OrientedCloud, radii: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The curve edges ``(E', 2)`` and faces ``(F', 3)`` of a skeletal mesh that stay inside the
    surface.

    Once the centers are inside, a link that crosses empty space (a face spanning the gap
    between a chair's legs) is the network's guess, not the shape. A segment is inside when its
    points at 1/4, 1/2 and 3/4 are; a face when its centroid and its three edges are. A point
    is inside where the winding number says so or, with the spheres' ``radii`` ``(N,)``, where
    the radius ``r`` interpolated there is under ``THIN_LINK`` spacings and the point is within
    ``hypot(r, LINK_SLACK)`` spacings of a surface sample (the mid-surface of a slab ``r``
    thick on each side, with the nearest sample up to ``LINK_SLACK`` away along it): between
    the two faces of a part thinner than the spacing the winding number of the sparse samples
    falls below 0.5 at the gaps between them (0.53-0.70 spacings from the nearest sample on a
    plate 0.3 spacings thick), though a triangle of centers inside a flat slab is inside it; in
    a wall about a spacing thick (a bare cup's) the probes lie up to 0.86 spacings from the
    nearest sample, beyond ``LINK_SLACK`` alone, so the reach grows with ``r``. In a thicker
    part the winding number is right. A dropped
    face's edge that is inside and in no kept face becomes a curve edge; a curve edge is kept if
    it is inside.
    """
    c = np.asarray(centers, np.float64)
    e = np.asarray(edges, np.int64).reshape(-1, 2)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    sides = face_edges(f)  # (3F, 2)
    segments = np.concatenate([sides, e])
    # each segment tested once, in the direction of its first appearance (a side of two faces)
    first = np.unique(segments @ np.array([len(c), 1]), return_index=True, return_inverse=True)
    distinct, copy = segments[first[1]], first[2].reshape(-1)
    t = np.array([0.25, 0.5, 0.75])[None, :, None]

    def at_probes(x: np.ndarray) -> np.ndarray:  # per-sphere values (N, d) at the centroids, then the segments' probes
        lerp = x[distinct[:, :1]] * (1 - t) + x[distinct[:, 1:]] * t
        return np.concatenate([x[f].mean(1), lerp.reshape(-1, x.shape[1])])

    probes = at_probes(c)
    ok = cloud.inside(probes) if len(probes) else np.zeros(0, dtype=bool)
    if radii is not None and len(probes) and not ok.all():
        thin = at_probes(np.asarray(radii, np.float64)[:, None])[:, 0]
        near = ~ok & (thin < THIN_LINK * cloud.spacing)
        ok[near] = cloud.distance(probes[near]) <= np.hypot(thin[near], LINK_SLACK * cloud.spacing)
    segment_in = ok[len(f) :].reshape(-1, 3).all(1)[copy]
    edge_in = segment_in[: 3 * len(f)].reshape(-1, 3)
    keep = ok[: len(f)] & edge_in.all(1)
    key = np.array([len(c), 1])  # a sorted pair as one integer
    covered = sides.reshape(-1, 3, 2)[keep].reshape(-1, 2) @ key
    freed = sides.reshape(-1, 3, 2)[~keep][edge_in[~keep]].reshape(-1, 2)
    curve = np.concatenate([e[segment_in[3 * len(f) :]], freed])
    curve = np.unique(np.sort(curve, axis=1), axis=0) if len(curve) else curve.reshape(0, 2)
    curve = curve[~np.isin(curve @ key, covered)] if len(curve) else curve
    return curve.reshape(-1, 2).astype(np.int64), f[keep]


def cover_gaps(
    centers: np.ndarray, radii: np.ndarray, cloud: OrientedCloud, gap: float, max_new: int
) -> tuple[np.ndarray, np.ndarray]:
    """Spheres on the medial axis for the parts of the surface that no sphere reaches.

    The network sometimes leaves a thin part (a chair leg) without any sphere. A surface point
    is covered by a sphere when it is within ``gap`` of it or within ``CORNER`` times its
    radius (a box's corners stay 0.41-0.73 radii outside the spheres on its axis, so they get
    small spheres of their own, as the medial axis reaches into them).
    Greedily, an uncovered point gets the inscribed ball that ``medial_refine`` finds for a
    center just inside it, until every point is covered or ``max_new`` spheres were added.
    The point that goes first is the one farthest outside the spheres, with that distance
    capped at ``SEED_REACH`` times its shrinking-ball radius: the far end of a missing leg
    comes before a point near the spheres, and a point in the middle of a face before one
    near an edge or a corner, whose inscribed balls are small and cover little.
    The greedy runs in rounds (``_seeds``): each round picks up to ``ROUND_SHARE`` of the
    spheres still allowed (rounded up: the last few are not added one a round), in that order,
    with each seed's ball foreseen as its shrinking ball, refines them all at once, and the next
    round starts from the spheres they actually made (so the last spheres go where the first
    ones, as made, left the largest gaps).
    Returns the new centers ``(A, 3)`` and radii ``(A,)``.
    """
    known = cloud.known
    p, n = cloud.points[known], cloud.normals[known]
    if len(p) < 4 or max_new < 1:
        return np.empty((0, 3)), np.empty(0)
    step = SEED_STEP * cloud.diag
    outside, covered = _coverage(p, np.asarray(centers, np.float64), np.asarray(radii, np.float64), gap)
    new_c, new_r = [np.empty((0, 3))], [np.empty(0)]
    added = 0
    while added < max_new and not covered.all():
        seeds = _seeds(p, n, outside, covered, cloud, gap, max(1, ceil(ROUND_SHARE * (max_new - added))))
        ball = medial_refine(p[seeds] - step * n[seeds], cloud)
        covered[seeds[~ball.moved]] = True  # no inscribed ball found here: do not try these points again
        bc, br = ball.centers[ball.moved], ball.radius[ball.moved]
        new_c.append(bc)
        new_r.append(br)
        added += len(bc)
        out_b, cov_b = _coverage(p, bc, br, gap)
        outside, covered = np.minimum(outside, out_b), covered | cov_b
    return np.concatenate(new_c), np.concatenate(new_r)


def _coverage(p: np.ndarray, c: np.ndarray, r: np.ndarray, gap: float) -> tuple[np.ndarray, np.ndarray]:
    """How far each point ``(P, 3)`` is outside the spheres ``c`` ``(S, 3)``, ``r`` ``(S,)``
    (inf without spheres) and whether one covers it (``cover_gaps``): ``(P,)`` float, ``(P,)`` bool."""
    c, r = c.reshape(-1, 3), r.reshape(-1)
    if not len(c):
        return np.full(len(p), np.inf), np.zeros(len(p), dtype=bool)
    from scipy.spatial.distance import cdist

    d = cdist(p, c) - r[None]
    return d.min(1), (d <= np.maximum(gap, CORNER * r)[None]).any(1)


def _seeds(
    p: np.ndarray,
    n: np.ndarray,
    outside: np.ndarray,
    covered: np.ndarray,
    cloud: OrientedCloud,
    gap: float,
    most: int,
) -> np.ndarray:
    """One round of ``cover_gaps``' seeds: indices ``(S,)`` (``1 <= S <= most``) into the known
    points ``p`` ``(P, 3)`` (normals ``n``), in the greedy's order (``outside`` ``(P,)``, capped at
    ``SEED_REACH`` shrinking-ball radii), each seed's ball foreseen as the shrinking ball at its
    point (or, unbounded, as the point alone) and what it covers taken out of the later choices."""
    open_ = np.flatnonzero(~covered)
    size = np.minimum(cloud.ball_radius(open_), UNBOUNDED) + ZERO_LENGTH  # the cloud caches it per point
    foreseen = np.where(size < UNBOUNDED, size, 0.0)
    pos, away = outside[open_].copy(), ~covered[open_]
    cap = SEED_REACH * size
    at, normal = p[open_], n[open_]
    rows = np.ascontiguousarray(at.T)  # (3, P): each seed's distances a coordinate row at a time (as np.linalg.norm)
    chosen = []
    while len(chosen) < most and away.any():
        j = int(np.where(away, np.minimum(pos, cap), -np.inf).argmax())
        chosen.append(j)
        d = rows - (at[j] - foreseen[j] * normal[j])[:, None]
        d *= d
        d = np.sqrt(d[0] + d[1] + d[2]) - foreseen[j]
        np.minimum(pos, d, out=pos)
        away &= d > max(gap, CORNER * foreseen[j])
        away[j] = False
    return open_[np.array(chosen, np.int64)]


def refine(
    centers: np.ndarray,
    cloud: OrientedCloud,
    options: RefineOptions = RefineOptions(),
    timings: dict | None = None,
) -> NormalizedSkeleton:
    """The medial refinement, in one call: the network's sphere centers in, a skeleton out.

    Args:
        centers: the network's ``(N, 3)`` centers, normalized frame.
        cloud: the oriented input points.
        timings: if given, milliseconds are added to its "refine" stage and to its steps' ("refine:
            partial input", "medial axis", "gap spheres", "links", "curves", "topology").

    With ``options.complete`` (Fill Missing), a partial scan (holes, missing rows) is completed
    first where its mirror image shows the missing surface (``completion.complete``, with a
    warning), and the rest reads the completed cloud. Steps, for a closed surface: each center
    moves onto the inscribed ball at its nearest
    surface points (``medial_refine``) and a center that is still outside is dropped; spheres
    are added where the surface is uncovered (``cover_gaps``); every radius is the distance to
    the nearest surface sample (the maximal ball inside the surface at that center, so no
    sphere pokes out); then the links are the dual of the spheres' power diagram restricted to
    the surface (``power_links.power_links``), without the links that leave it
    (``inside_links``); last, the spurs that end inside the sphere they leave are pruned
    (``curves.prune_spurs``) and the spheres inside curve chains are pulled out of their zigzag
    onto the medial axis (``curves.straighten``: only inside, also behind the nearest samples'
    tangent planes, ``OrientedCloud.behind``, and never to a smaller radius).
    Closed or not is ``OrientedCloud.closed`` (given the network's centers, for a bare cloud's
    occlusion test). An open or flat surface (a plane, a shell) is its own medial surface:
    its spheres are N evenly spread surface samples (the first of the farthest-point order),
    linked the same way.
    """
    with timed(timings, "refine"):
        with timed(timings, "refine: partial input"):
            completed = complete(cloud, apply=options.complete)  # a partial scan warned of; its gaps closed first
        cloud = completed.cloud if completed is not None else cloud
        with timed(timings, "refine: medial axis"):
            closed = cloud.closed(centers)
            if closed:
                moved = medial_refine(centers, cloud)
                c, inside = moved.centers, moved.moved.copy()  # a center moved only to a point inside
                inside[~moved.moved] = cloud.inside(c[~moved.moved])
                c = c[inside] if inside.any() else c
            else:
                c = cloud.points[: len(centers)]  # the prepared points are in farthest-point order: evenly spread
            r = cloud.radius(c)
        if closed:
            with timed(timings, "refine: gap spheres"):
                most = max(1, int(options.cover_max_new * len(centers)))
                gap = max(options.cover_gap * cloud.diag, NOISE_GAP * cloud.noise)
                add_c, _ = cover_gaps(c, r, cloud, gap, most)
                c, r = np.vstack([c, add_c]), np.concatenate([r, cloud.radius(add_c)])  # each radius is its point's
        with timed(timings, "refine: links"):
            keep_links = (lambda e, f: inside_links(c, e, f, cloud, r)) if closed else None
            mesh = power_links(c, r, cloud.points, cloud.normals if closed else None, keep_links, cloud.neighbours)
        c, r, edges, faces = c[mesh.keep], r[mesh.keep], mesh.edges, mesh.faces
        if closed:
            with timed(timings, "refine: curves"):
                kept, edges, faces = prune_spurs(c, r, edges, faces)
                c = straighten(c[kept], edges, faces, lambda x: cloud.inside(x) & cloud.behind(x), cloud.radius)
                r = cloud.radius(c)
            with timed(timings, "refine: topology"):
                known = cloud.occlusion is None  # given normals: a bare cloud's holes' bands stay uncut
                c, r, edges, faces = match_genus(
                    c, r, edges, faces, cloud.inside, cloud.radius, cloud.spacing, known, cloud.points
                )
            if options.complete:  # Fill Missing: a curve continued across the hole it stops at
                c, r, edges = span_gaps(c, r, edges, faces, cloud)
    return NormalizedSkeleton(centers=c, radii=r, edges=edges, faces=faces)
