"""Completing a partial cloud before the medial refinement: surface samples where the input has none.

A scan misses what its sensor did not see (a side, an occluded patch, a dark region). The medial
refinement reads only the observed points, so its spheres stay under them and the envelope wraps
the hole as an open bowl. Most made and living things are mirror symmetric, so where one side
was missed its mirror image was often seen: ``complete`` reflects the observed points in their
mirror planes (``symmetry.mirror_planes``) and keeps the reflections that land in a gap reached
by the cloud's open boundary; the refinement then reads a closed surface.

- **In a gap**: a reflected point farther than ``GAP`` point spacings (and ``GAP_DIAG`` of the
  diagonal) from every observed point, within that of their bounding box, and seen past the
  points along ``SEEN_FILL`` ray directions or more (``occlusion``: a reflection inside the
  shape is hidden from every view).
- **Reached by the boundary**: the reflections in gaps are linked into patches (within ``LINK``
  spacings of each other); a patch is kept where it has ``MIN_PATCH`` points or more and, of
  its points that touch the cloud (within ``CONTACT`` spacings of the gap's reach), at least
  ``RIM_SHARE`` touch it at a boundary point (``boundary.boundary_points``: the rim of a hole or
  a cut). A missing patch is bordered by the rim it was cut along; the mirror image of an
  asymmetric part (a lamp's arm, a chair's back reflected to its front) floats in free space or
  meets the cloud where its surface goes on. The edge of a thin part reads as a rim too, so a
  patch seen along more than ``SEEN_PATCH`` of the ray directions on average (in free space
  beside a wing, not in a gap that the rest of the shape hides from some side) is not kept.
- **A side cut away**: a patch beyond a plane that bounds the cloud, large and met at open rims
  (``cut.cut_patches``), is kept from any plane scoring ``cut.CUT_SCORE`` or more, and whatever
  the best plane shows: a side cut across the shape's mirror plane leaves the best plane
  nothing to see, and the lesser planes fewer points whose image was seen. A lesser plane that
  can add only a cut patch is first read on ``PROBE_POINTS`` of the points (``_probe_cut``):
  searched in full only where their reflections land in gaps and, beyond the cloud, meet it at
  boundary points (an asymmetric part's image meets it where its surface goes on).
- **The planes**: every plane of ``mirror_planes`` (scoring at least its ``MIN_SCORE``), best
  first. A true symmetry of a full cloud reflects its points onto its points: where the best
  plane's patches hold fewer than ``FULL_SHARE`` of the points the cloud is full, and the lesser
  planes (a rectangular table's diagonals, a chair's front and back) add only cut patches. Otherwise
  each plane adds its patches (a mug's holes on its handle's plane and across it; a side cut
  away, which the best plane, along the cut, hardly sees), read against the points and the
  patches of the planes before it: a patch's points that touch a gap filled before count neither
  for nor against it (an approximate symmetry's image of a part that lands by a hole already
  filled touches the surface beyond it, and is not kept), and the cloud is *partial* where they
  hold ``PARTIAL_SHARE`` of the points or more.
- The reflections kept are thinned to about the observed density (``THIN``). The completed cloud
  holds the observed points followed by them; a bare cloud's normals are estimated again on it
  (``orient``), since an open bowl's inner side was seen, and voted outwards, through its gap.
- **Across the rims** (Fill Missing, a bare cloud): a hole that no mirror image shows is bridged
  from its rim to the rim across it, along the surface (``bridges.rim_bridges``), where the
  bridges lie in a gap that no reflection filled. Given normals are sharp at a crease, which
  reads as a rim, so a cloud with its own normals is completed from its mirror planes alone.
  The default settings' warning reads the mirror planes only.

The network's own spheres, sampled on their union, were tried as a further source and brought
spurious samples on full clouds: their radii, read from the observed points, stop at the far
wall, and where they poke out of a thin part they are in sight. Scaled to the balls inscribed in
the observed points and read after the mirror planes, the part of their union's surface that
falls in a gap lies within 1.5 % of the diagonal of the missing surface for 0-17 % of its
samples (ShapeNet validation holes), so they are not used. The winding number's 0.5 level
set, tried as a third, closes a hole with a cap across its rim, which lies near the true surface
only where the hole is small against the part; the holes of a scan that miss a part's end (a
wing tip, a leg) it closes at the cut.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING

import numpy as np

from ..geometry.measure import unitize
from ..geometry.neighbours import Neighbours
from ..surface.cloud import OrientedCloud
from ..surface.occlusion import Occlusion
from ..surface.orient import orient_normals
from .boundary import boundary_points
from .bridges import rim_bridges
from .cut import CUT_SCORE, CUT_SHARE, bounding_planes, continued, cut_patches, may_cut
from .symmetry import MIN_SCORE, mirror_planes, reflect

if TYPE_CHECKING:
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue] (scipy loads it lazily)

GAP = 1.0  # point spacings: a candidate farther than this from every observed point is in a gap
GAP_DIAG = 0.02  # and farther than this share of the diagonal (a dense surface's spacing is finer than any hole)
SEEN_FILL = 1  # of the occlusion's ray directions, at least this many must leave a candidate
LINK = 1.5  # point spacings: reflections in a gap this near each other are one patch
MIN_PATCH = 5  # reflections: a smaller patch is not kept
CONTACT = 1.5  # point spacings beyond the gap's reach: a patch's reflection this near the cloud touches it
RIM_SHARE = 0.5  # of a patch's reflections that touch the cloud, the share that must touch a boundary point
# (ShapeNet validation patches: in a hole 0.6-1.0 mostly, an asymmetric part's image 0.0-0.3 mostly)
SEEN_PATCH = 0.75  # share of the ray directions: a patch seen along more on average lies in free space
# beside a thin part (a wing's image in front of it: 0.8-0.9), not on a missing patch (0.4-0.7), which the shape hides
THIN = 0.6  # point spacings: the candidates are thinned to one per cell of this side (about the observed density)
FULL_SHARE = 0.005  # the best plane's patches, as a share of the observed points, below which a cloud is full
PROBE_POINTS = 256  # a lesser plane's reflections first read on this many points, evenly spread in the cloud's order
PROBE = 0.5  # of cut.CUT_SHARE: a lesser plane whose probe finds fewer in gaps has no cut patch
PROBE_RIM = 0.4  # of the observed points the probe's reflections beyond the cloud touch, the boundary points'
# share below which a lesser plane has no cut patch (cut.CUT_RIM, with a margin for the probe's few: ShapeNet
# validation, bare: 0.64-0.94 where a lesser plane showed a cut patch, 0.0-0.5 mostly where not)
PARTIAL_SHARE = 0.035  # all the planes' patches thinned, as a share of the observed points, from which a cloud
# is partial (ShapeNet validation: with holes 0.04-0.14 where completed; full, an asymmetric part's image: 0.02-0.08)


class PartialInputWarning(UserWarning):
    """The input was open or partial: the skeleton's volume was (or can be) completed where the surface is missing."""


@dataclass(frozen=True)
class Completion:
    """A partial cloud completed: ``cloud`` is the observed points followed by the ``added``
    samples ``(A, 3)`` with their outward normals; ``planes``: the mirror planes they came from
    (each a unit normal ``(3,)`` and an offset), best first; ``share``: the added samples over
    the observed points."""

    cloud: OrientedCloud
    added: np.ndarray
    planes: list[tuple[np.ndarray, float]]
    share: float


def thin(points: np.ndarray, cell: float) -> np.ndarray:
    """Indices ``(T,)`` of one point ``(P, 3)`` per cubic cell of side ``cell`` (the first of each),
    in their order."""
    if not len(points):
        return np.empty(0, np.int64)
    key = np.floor(points / cell).astype(np.int64)
    _, first = np.unique(key, axis=0, return_index=True)
    return np.sort(first)


def _in_gaps(
    cloud: OrientedCloud,
    x: np.ndarray,
    n: np.ndarray,
    occlusion: Occlusion,
    tree: cKDTree,
    box: bool = True,
    least: float = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The candidates ``(C, 3)`` (normals ``(C, 3)``) in the cloud's gaps and the share ``(C,)`` of
    the ray directions each is seen along: farther than ``GAP`` spacings (and ``GAP_DIAG``
    diagonals) from every point of ``tree`` (the observed points and the samples added so far),
    within that of the cloud's bounding box (with ``box``; a side cut away lies beyond it), and
    seen past its points along ``SEEN_FILL`` ray directions or more (``occlusion``: the cloud's,
    or made for it). None where fewer than ``least`` are far from every point (the rays not cast)."""
    reach = max(GAP * cloud.spacing, GAP_DIAG * cloud.diag)
    lo, hi = cloud.points.min(0) - reach, cloud.points.max(0) + reach
    far = ((x >= lo) & (x <= hi)).all(1) if box else np.isfinite(x).all(1)
    far[far] = ~np.isfinite(np.asarray(tree.query(x[far], distance_upper_bound=reach)[0]))
    x, n = x[far], n[far]
    if len(x) < least:
        return x[:0], n[:0], np.zeros(0)
    seen = occlusion.seen(x) if len(x) else np.zeros(0, np.int64)
    ok = seen >= SEEN_FILL
    return x[ok], n[ok], seen[ok] / (2 * len(occlusion.views))


def _probe_cut(
    x: np.ndarray,
    tree: cKDTree,
    observed: int,
    reach: float,
    contact: float,
    planes: Callable[[], tuple[np.ndarray, np.ndarray]],
    rim: _Rim,
) -> bool:
    """Whether a lesser plane's reflections of the probe points, ``x`` ``(X, 3)``, may show a cut
    patch: ``PROBE`` of ``cut.CUT_SHARE`` of them or more farther than ``reach`` from every point
    of ``tree`` (the first ``observed`` of them the observed points), and of the observed points
    that those beyond the bounding plane most of them lie beyond (``planes()``:
    ``cut.bounding_planes``) touch (within ``contact``), ``PROBE_RIM`` or more boundary points
    (``rim``): a cut patch meets the cloud at the open rims of a cut, the image of an asymmetric
    part where its surface goes on."""
    if not len(x):
        return False
    far = ~np.isfinite(np.asarray(tree.query(x, distance_upper_bound=reach)[0]))
    if far.mean() < PROBE * CUT_SHARE:
        return False
    u, top = planes()
    beyond = (x[far] @ u.T) > top  # (F, D)
    dist, j = tree.query(x[far][beyond[:, int(np.argmax(beyond.sum(0)))]], distance_upper_bound=contact)
    met = np.unique(np.asarray(j)[np.isfinite(np.asarray(dist)) & (np.asarray(j) < observed)])
    return bool(len(met)) and float(rim[met].mean()) >= PROBE_RIM


class _Rim:
    """Which observed points ``(R, 3)`` (normals ``(R, 3)``) are boundary points, found only for
    the points asked about, each once (``boundary.boundary_points``)."""

    def __init__(self, points: np.ndarray, normals: np.ndarray, near: Neighbours):
        self.points, self.normals, self.near = points, normals, near
        self.known = np.zeros(len(points), dtype=bool)
        self.rim = np.zeros(len(points), dtype=bool)

    def __len__(self) -> int:
        return len(self.points)

    def __getitem__(self, at: np.ndarray) -> np.ndarray:
        """``(A,)`` bool for the point indices ``at`` ``(A,)``."""
        new = np.unique(at[~self.known[at]])
        if len(new):
            self.rim[new] = boundary_points(self.points, self.normals, self.near, new)
            self.known[new] = True
        return self.rim[at]


def _links(cloud: OrientedCloud, x: np.ndarray, tree: cKDTree, observed: int) -> tuple[np.ndarray, np.ndarray]:
    """For the candidates ``x`` ``(C, 3)`` in gaps: the pairs ``(L, 2)`` within ``LINK`` spacings
    of each other (the links of their patches) and the index ``(C,)`` of the observed point each
    touches (within ``CONTACT`` spacings of the gap's reach: one of the first ``observed`` points
    of ``tree``, the others added by earlier planes), -1 where it touches none."""
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

    pairs = cKDTree(x).query_pairs(LINK * cloud.spacing, output_type="ndarray")
    contact = max(GAP * cloud.spacing, GAP_DIAG * cloud.diag) + CONTACT * cloud.spacing
    dist, j = tree.query(x, distance_upper_bound=contact)
    j = np.asarray(j)
    at = np.isfinite(np.asarray(dist)) & (j < observed)  # an added sample is neither a rim nor evidence against one
    return pairs, np.where(at, j, -1)


def _patches(pairs: np.ndarray, among: np.ndarray) -> tuple[int, np.ndarray]:
    """The patches of the candidates ``among`` (``(C,)`` bool) linked by ``pairs`` ``(L, 2)``
    with both ends among them: their count and each one's label ``(A,)``."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    at = np.flatnonzero(among)
    index = np.full(len(among), -1, np.int32)
    index[at] = np.arange(len(at), dtype=np.int32)
    pairs = index[pairs[among[pairs].all(1)]].reshape(-1, 2)
    starts = np.concatenate([[0], np.cumsum(np.bincount(pairs[:, 0], minlength=len(at)))]).astype(np.int32)
    ends = pairs[np.argsort(pairs[:, 0], kind="stable"), 1]  # each row's links, in rows of the first end
    links = csr_matrix((np.ones(len(pairs)), ends, starts), shape=(len(at), len(at)))
    count, patch = connected_components(links, directed=False)
    return int(count), np.asarray(patch)


def _rim_patches(seen: np.ndarray, rim: _Rim, count: int, patch: np.ndarray, touching: np.ndarray) -> np.ndarray:
    """``(C,)`` bool: the candidates in gaps whose patch (of ``count``; each one's ``patch``
    ``(C,)``) is kept: ``MIN_PATCH`` of them or more, ``RIM_SHARE`` of those touching an observed
    point (``touching`` ``(C,)``: its index, -1 for none) touching it at a ``rim`` point, and seen
    along at most ``SEEN_PATCH`` of the ray directions on average (``seen`` ``(C,)``)."""
    at = touching >= 0
    on_rim = np.zeros(len(patch), dtype=bool)
    on_rim[at] = rim[touching[at]]
    at_rim = np.bincount(patch, on_rim, count)
    touched = np.bincount(patch, at, count)
    size = np.bincount(patch, None, count)
    keep = (size >= MIN_PATCH) & (at_rim >= RIM_SHARE * np.maximum(touched, 1))
    keep &= np.bincount(patch, seen, count) <= SEEN_PATCH * size
    return keep[patch]


def _mirrored(
    cloud: OrientedCloud, p: np.ndarray, n: np.ndarray, near: Neighbours, occlusion: Occlusion
) -> tuple[np.ndarray, np.ndarray, list[tuple[np.ndarray, float]]]:
    """The reflections ``(A, 3)`` (unit normals ``(A, 3)``) of the observed points ``p`` ``(P, 3)``
    (normals ``n``, searched by ``near``) that fill the cloud's gaps, thinned to its density, and
    the planes they came from; none for a full cloud (the module's docstring)."""
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

    none = np.empty((0, 3)), np.empty((0, 3)), []
    planes = mirror_planes(p, n, cloud.spacing, near, min(MIN_SCORE, CUT_SCORE))
    tree, rim = near.tree, _Rim(p, n, near)
    xs, ns, used = [p], [n], []
    reach = max(GAP * cloud.spacing, GAP_DIAG * cloud.diag)
    full = False
    cuts: list[tuple[np.ndarray, float, float]] = []
    lo, hi = p.min(0) - reach, p.max(0) + reach
    few = np.linspace(0, len(p) - 1, min(PROBE_POINTS, len(p))).astype(np.int64)
    bounding = cache(lambda: bounding_planes(p, reach))  # read where a cut patch may be
    contact = reach + CONTACT * cloud.spacing
    for i, (d, o, score) in enumerate(planes):
        holes = i == 0 or not (full or score < MIN_SCORE)  # whether a hole's patch may be kept
        least = 0 if holes else CUT_SHARE * len(p)
        if not holes:  # only a cut patch could be kept: a subsample's reflections first
            if not _probe_cut(reflect(p[few], n[few], (d, o))[0], tree, len(p), reach, contact, bounding, rim):
                continue  # they show no cut patch: not searched in full
        x, m, seen = _in_gaps(cloud, *reflect(p, n, (d, o)), occlusion, tree, box=False, least=least)
        inbox = ((x >= lo) & (x <= hi)).all(1)  # a hole's patch lies in the cloud's box, a side cut's need not
        cutting = may_cut(x, bounding, len(p))
        if not holes and not cutting:
            continue  # only a cut patch could be kept, and too few reflections in gaps lie beyond the cloud for one
        keep = np.zeros(len(x), dtype=bool)
        pairs, touching = _links(cloud, x, tree, len(p)) if len(x) >= MIN_PATCH else (None, None)
        if holes and pairs is not None and touching is not None and inbox.sum() >= MIN_PATCH:
            count, patch = _patches(pairs, inbox)
            keep[inbox] = _rim_patches(seen[inbox], rim, count, patch, touching[inbox])
        if i == 0 and (score < MIN_SCORE or keep.sum() < FULL_SHARE * len(p)):
            full = True  # the best plane explains the cloud but for a side cut away, which it may not see
        keep &= not full and score >= MIN_SCORE
        if pairs is not None and touching is not None and cutting:
            _, patch = _patches(pairs, np.ones(len(x), dtype=bool))
            cut, found = cut_patches(p, x, patch, reach, touching, rim.__getitem__, n, bounding())
            keep |= cut
            cuts += found
        if keep.any():  # the next plane reads the gaps left: a patch filled here is no rim to it
            xs.append(x[keep])
            ns.append(m[keep])
            used.append((d, o))
            tree = cKDTree(np.vstack(xs))
    if cuts:  # the walls cut across go on where no mirror image shows them
        cx, cn = continued(p, n, cuts, tree, cloud.spacing, reach, near)
        xs.append(cx)
        ns.append(cn)
    if not used:
        return none
    x, m = np.vstack(xs[1:]), np.vstack(ns[1:])
    first = thin(x, THIN * cloud.spacing)
    if len(first) < PARTIAL_SHARE * len(p):
        return none
    return x[first], unitize(m[first]), used


def gap_reflections(
    cloud: OrientedCloud, across_rims: bool = False
) -> tuple[np.ndarray, np.ndarray, list[tuple[np.ndarray, float]], int]:
    """The samples ``(A, 3)`` (unit normals ``(A, 3)``) that fill the cloud's gaps, thinned to its
    density: the reflections in its mirror planes (``_mirrored``) and, with ``across_rims``, the
    bridges across its holes where no reflection landed (``bridges.rim_bridges``, kept where
    they are in a gap, as the reflections are); the planes used and how many of the samples
    are the bridges'. None for a full cloud (the module's docstring)."""
    none = np.empty((0, 3)), np.empty((0, 3)), [], 0
    known = cloud.known
    p, n = cloud.points[known], cloud.normals[known]
    if len(p) < 16:
        return none
    near = cloud.neighbours if known.all() and cloud.neighbours is not None else Neighbours.of(p)
    occlusion = cloud.occlusion or Occlusion.of(cloud.points, cloud.spacing)
    x, m, used = _mirrored(cloud, p, n, near, occlusion)
    if not across_rims or cloud.occlusion is None:  # given normals are sharp at a crease, which reads as a rim
        return x, m, used, 0
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

    reach = max(GAP * cloud.spacing, GAP_DIAG * cloud.diag)
    tree = cKDTree(np.vstack([p, x])) if len(x) else near.tree
    if len(x):  # where a reflection landed, the reflection stays: it hides what lies under it
        occlusion = Occlusion.of(np.vstack([p, x]), cloud.spacing)
    bx, bm = rim_bridges(p, n, near, cloud.spacing, reach, occlusion, tree)
    bx, bm, _ = _in_gaps(cloud, bx, bm, occlusion, tree)
    first = thin(bx, THIN * cloud.spacing)
    if len(first) < MIN_PATCH:
        return x, m, used, 0
    return np.vstack([x, bx[first]]), unitize(np.vstack([m, bm[first]])), used, len(first)


def complete(cloud: OrientedCloud, apply: bool = True) -> Completion | None:
    """The cloud completed where its surface is missing, or None when nothing is (a full cloud).

    ``cloud``: the observed points, oriented. Warns ``PartialInputWarning`` when the cloud is
    partial, saying how much is missing and, with ``apply``, that it was completed; without
    ``apply`` (the default settings: a warning only) nothing is completed and None is returned.
    """
    sx, sn, planes, bridged = gap_reflections(cloud, across_rims=apply)
    if not len(sx):
        return None
    share = len(sx) / int(cloud.known.sum())
    missing = (
        f"the input is open or partial: about {share:.0%} more surface was missing than was given "
        "(holes or an unseen side)"
    )
    if not apply:
        warnings.warn(
            f"{missing}; the skeleton follows the surface given and stays open there (Fill Missing completes "
            "the gaps from the shape's mirror image)",
            PartialInputWarning,
            stacklevel=3,
        )
        return None
    points = np.vstack([cloud.points, sx])
    normals = np.vstack([cloud.normals, sn])
    near = Neighbours.of(points)
    estimated = cloud.occlusion is not None
    if estimated:  # signed again on the closed surface: an open bowl's inside faces were seen through the gap
        normals = orient_normals(points, near).normals
    done = OrientedCloud.from_arrays(points, normals, near, estimated=estimated, noise=cloud.noise)
    sources = [f"from the shape's mirror image ({len(planes)} plane{'s' if len(planes) > 1 else ''})"] if planes else []
    sources += ["from the holes' rims"] if bridged else []
    warnings.warn(
        f"{missing}; the skeleton's volume was completed across the gaps {' and '.join(sources)}",
        PartialInputWarning,
        stacklevel=3,
    )
    return Completion(done, sx, planes, share)
