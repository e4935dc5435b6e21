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

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .curves import prune_spurs, straighten
from .geometry import (
    ZERO_LENGTH,
    ZERO_WEIGHT,
    bbox_diagonal,
    nearest_distances,
    point_areas,
    unitize,
    winding_field,
)
from .meshing import MIN_RADIUS, NormalizedSkeleton
from .neighbours import Neighbours
from .occlusion import SEEN, Occlusion
from .power_links import power_links
from .skeletal_mesh import face_edges
from .timing import timed

if TYPE_CHECKING:
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue] (scipy loads it lazily)

RAY_SAMPLES = 16  # geometric depth steps from MIN_DEPTH to the bounding-box diagonal
BISECTIONS = 5  # then the exit is the middle of its interval: within 0.9 % of its depth, as the end after 6
MIN_DEPTH = 1e-3  # fraction of the bounding-box diagonal
FEET = 4  # a center moves to the distance-weighted mean of its nearest surface points' medial points
CORNER = 0.3  # a sphere covers the surface up to this many radii outside it (a cube's corner is 0.73 radii out:
# it gets spheres of its own, which the Hausdorff distance of the envelope to the surface rewards)
SEED_REACH = 3.0  # a new sphere's seed may rank by up to this many of its ball's radii of gap
MARGIN = 0.01  # fraction of the diagonal: a ball is stopped only by points this deep inside it
NOISE_MARGIN = 3.0  # noise standard deviations: the margin in a noisy scan, where that is more (denoise.py)
NOISE_GAP = 3.0  # noise standard deviations: the gap covering's reach in a noisy scan, where that is more
NOISE_RADIUS = 0.5  # noise standard deviations added to a radius (the projected points keep about half the scatter:
# the test shapes' mean r / d at 0.5 and 1 % noise is 1.03 and 1.00; in a first trial 1.0 gave 1.03-1.33, 0 0.81-0.97)
MAX_ENTRY = 0.05  # a ray that first enters the shape deeper than this (fraction of diag) is not used
FOOT_SOFTENING = 1e-3  # fraction of the diagonal added to a foot's distance in its inverse-distance weight
SEED_STEP = 1e-3  # fraction of the diagonal: a new sphere's search starts this far inside its surface point
ROUND_SHARE = 0.5  # cover_gaps spends at most this share of its remaining spheres per round (7 rounds for 50)
UNBOUNDED = 1e30  # stands for an infinite shrinking-ball radius in the seed ranking
_DEPTHS = np.geomspace(MIN_DEPTH, 1.0, RAY_SAMPLES)  # the ray samples, in diagonals
_LAST_ENTRY = int(np.flatnonzero(_DEPTHS <= MAX_ENTRY).max(initial=-1))  # a later entry is too deep
# the samples inside_chord marches through: every other one, the last that may enter, and the last
_MARCH = np.unique(np.r_[np.arange(0, RAY_SAMPLES, 2), max(_LAST_ENTRY, 0), RAY_SAMPLES - 1])
CLOSED_REACH = 2.0  # point spacings outside the surface where closedness is probed
LINK_SLACK = 0.75  # spacings along the sheet: a thin link's probe this near a sample is on it (sampling resolution)
THIN_LINK = 0.75  # spacings: a link of a smaller interpolated radius lies where the winding number is unreliable
CHORD_BLOCK = 128  # ray samples per winding-number call, at the least (small calls cost more each)
BALL_CHUNK = 64  # origins per block of the O(F P) shrinking-ball search (its (chunk, P) arrays stay in cache)
BALL_NEAREST = 16  # nearest points tried first in the shrinking-ball search (exact where they bound the ball)
BALL_STEPS = 30  # shrinking steps of the tree search before an origin is checked against all the points
CLOSED_OUTSIDE = 0.08  # |winding number| there below which the surface is closed (open sheets: 0.1-0.5)
CLOSED_BLOCK = 256  # probes per winding-number call in OrientedCloud.closed
SURE_WINDING = 0.9  # winding number from which a point deep inside may be seen through a hole (OrientedCloud.inside)
SURE_SEEN = 4  # of the 2 x 32 ray directions, at most this many may leave such a point
SURE_DEPTH = 0.5  # spacings from the nearest sample: a point nearer is held to every view (a thin part's outside)
CLOSED_HIDDEN = 0.5  # share of the network's centers hidden from every view (occlusion) that makes a bare cloud closed
OPPOSITE_NEIGHBOURS = 16  # nearest samples searched for a thin part's opposite wall
OPPOSITE_FACING = -0.5  # normals' cosine below which a sample faces the other way (the opposite wall)
OPPOSITE_REACH = 1.5  # spacings: the opposite wall's sample is at most this far from the inward ray
BEHIND_NEAREST = 8  # nearest samples a point must be behind (OrientedCloud.behind), as tools/evaluate.py scores it
OPPOSITE_MIN = 0.05  # spacings: a sample less deep is on the point's own sheet (a zero-thickness one, or a wrong sign)


@dataclass(frozen=True)
class RefineOptions:
    """How the refinement adds spheres: where the surface is farther than ``cover_gap`` (a
    fraction of the bounding-box diagonal) from every sphere, at most ``cover_max_new`` times the
    network's sphere count (at least one)."""

    cover_gap: float = 0.02
    cover_max_new: float = 0.5


@dataclass
class MedialRefinement:
    """Refined centers ``(N, 3)``, the radius ``(N,)`` of each moved center's inscribed ball
    (the points' units; NaN where unchanged) and which centers moved ``(N,)`` bool."""

    centers: np.ndarray
    radius: np.ndarray
    moved: np.ndarray


def shrinking_ball_radius(
    origins: np.ndarray,
    normals: np.ndarray,
    points: np.ndarray,
    margin: float = 0.0,
    tree: cKDTree | None = None,
    nearest: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Radius ``(Q,)`` of the largest ball tangent at each origin ``(Q, 3)`` on the inner side
    of its outward unit normal ``(Q, 3)`` that holds none of ``points`` ``(P, 3)`` deeper than
    ``margin`` (inf if nothing bounds it).

    With a margin ``d``, point ``q`` stops the ball once
    ``t > (|q - p|^2 - d^2) / (2 ((p - q) . n - d))``: the facets of a mesh and small noise
    then no longer stop the ball at every vertex (the instability of the exact medial axis),
    while a wall farther than ``d`` does.

    ``tree``: a KD-tree of ``points`` (``Neighbours.tree``), for the search of Ma et al. 2012:
    the balls ``B(p - t n, t - d)`` grow nested with ``t``, so ``t`` starts at the least radius
    that the ``BALL_NEAREST`` nearest points give (exact where the farthest of them is at least
    ``2 t - d`` away: a point that stops the ball lies inside it) and shrinks to the radius that
    the point nearest to the ball's center gives, until that point is not inside. Origins not
    settled so (a ball larger than the points' extent, or unbounded) are checked against all
    the points, as without a tree. ``nearest``: the distances and indices ``(Q, k)`` of each
    origin's nearest points, nearest first, if known (``Neighbours``), instead of those
    ``BALL_NEAREST``.
    """
    o = np.asarray(origins, np.float64).reshape(-1, 3)
    n = np.asarray(normals, np.float64).reshape(-1, 3)
    q = np.asarray(points, np.float64).reshape(-1, 3)
    if not len(q):
        return np.full(len(o), np.inf)
    out = np.full(len(o), np.nan)
    if tree is not None and len(o) and len(q) > BALL_NEAREST:
        dist, idx = nearest if nearest is not None else tree.query(o, k=BALL_NEAREST)
        t = _tangent_radius(o[:, None], n[:, None], q[idx], margin).min(1)
        exact = dist[:, -1] >= 2 * t - margin  # False for an unbounded ball
        out[exact] = t[exact]
        extent = bbox_diagonal(q)
        bounded = t <= extent  # t is the radius that a point gives (else start from the extent)
        t = np.minimum(t, extent)
        todo = np.flatnonzero(~exact)
        for _ in range(BALL_STEPS):
            if not len(todo):
                break
            _, j = tree.query(o[todo] - t[todo, None] * n[todo])  # the point nearest to the ball's center
            shrunk = _tangent_radius(o[todo], n[todo], q[np.asarray(j).reshape(-1)], margin)
            smaller = shrunk < t[todo]
            t[todo[smaller]], bounded[todo[smaller]] = shrunk[smaller], True
            settled = todo[~smaller & bounded[todo]]
            out[settled] = t[settled]
            todo = todo[smaller]
    rest = np.flatnonzero(np.isnan(out))
    qt, qq = np.ascontiguousarray(q.T), (q * q).sum(1)[None]
    for s in range(0, len(rest), BALL_CHUNK):
        rows = rest[s : s + BALL_CHUNK]
        oc, nc = o[rows], n[rows]
        if len(rows) == 1:  # BLAS takes another path for one row; with two, an origin's radius is that of any batch
            oc, nc = np.repeat(oc, 2, axis=0), np.repeat(nc, 2, axis=0)
        along = (oc * nc).sum(1, keepdims=True) - nc @ qt - margin  # (p - q) . n - d, > 0 deeper than the margin
        sq = (oc * oc).sum(1, keepdims=True) + qq - 2 * oc @ qt - margin**2
        t = np.where((along > ZERO_LENGTH) & (sq > ZERO_LENGTH), sq / np.maximum(along, ZERO_LENGTH) / 2, np.inf)
        out[rows] = t.min(1)[: len(rows)]
    return out


def _tangent_radius(p: np.ndarray, n: np.ndarray, q: np.ndarray, margin: float) -> np.ndarray:
    """Radius ``(...)`` at which point ``q`` ``(..., 3)`` stops the ball tangent at ``p``
    ``(..., 3)`` inside its normal ``n`` (``shrinking_ball_radius``); inf where it never does."""
    u = q - p
    along = -(u * n).sum(-1) - margin  # (p - q) . n - d
    sq = (u * u).sum(-1) - margin**2
    return np.where((along > ZERO_LENGTH) & (sq > ZERO_LENGTH), sq / np.maximum(along, ZERO_LENGTH) / 2, np.inf)


def inside_chord(origins: np.ndarray, directions: np.ndarray, inside, diag: float) -> np.ndarray:
    """Depth ``(Q,)`` at which each ray ``origins + t directions`` leaves the shape again after
    entering it within ``MAX_ENTRY * diag``; NaN for a ray that does not enter.

    ``inside(x)`` maps ``(X, 3)`` points to ``(X,)`` bool. Depths are sampled geometrically from
    ``MIN_DEPTH * diag`` to ``diag``, every other one (``_MARCH``) until the ray leaves, then the
    one skipped before the first sample outside, then the exit is bisected. The samples are
    taken depth by depth (a few depths per call when few rays are left), each only for the rays
    still undecided (not yet left, or still able to enter), and only the rays that count are
    bisected.
    """
    q = len(origins)
    t = diag * _DEPTHS
    entry = np.full(q, -1)
    exit_idx = np.full(q, RAY_SAMPLES - 1)  # the last sample, for a ray that never leaves
    todo = np.arange(q if _LAST_ENTRY >= 0 else 0)
    m = 0
    while len(todo) and m < len(_MARCH):
        # a block of depths for the undecided rays, at least CHORD_BLOCK samples per call
        block = _MARCH[m : m + max(1, CHORD_BLOCK // len(todo))]
        x = origins[todo][:, None] + t[block][None, :, None] * directions[todo][:, None]
        ins_block = inside(x.reshape(-1, 3)).reshape(len(todo), len(block))
        for col, j in enumerate(block):
            ins = ins_block[:, col]
            out = todo[~ins & (entry[todo] >= 0)]
            exit_idx[out] = j
            entry[todo[ins & (entry[todo] < 0) & (j <= _LAST_ENTRY)]] = j
            done = np.zeros(q, dtype=bool)
            done[out] = True
            if j >= _LAST_ENTRY:
                done[entry < 0] = True
            keep = ~done[todo]
            todo, ins_block = todo[keep], ins_block[keep]
            m += 1
    ok = np.flatnonzero(entry >= 0)
    left = ok[(exit_idx[ok] - 1 > entry[ok]) & ~np.isin(exit_idx[ok] - 1, _MARCH)]
    if len(left):  # the sample before the first one outside, where the march skipped it
        earlier = ~inside(origins[left] + t[exit_idx[left] - 1][:, None] * directions[left])
        exit_idx[left[earlier]] -= 1
    lo, hi = t[exit_idx[ok] - 1], t[exit_idx[ok]]
    for _ in range(BISECTIONS):
        if not len(ok):
            break
        mid = (lo + hi) / 2
        still = inside(origins[ok] + mid[:, None] * directions[ok])
        lo, hi = np.where(still, mid, lo), np.where(still, hi, mid)
    depth = np.full(q, np.nan)
    depth[ok] = (lo + hi) / 2
    return depth


@dataclass
class OrientedCloud:
    """Surface samples ``(P, 3)`` with outward unit normals ``(P, 3)`` (zero where unknown) and
    the area ``(P,)`` each stands for; ``known`` ``(P,)`` marks the points with a normal,
    ``diag`` is the bounding-box diagonal and ``inside`` the winding-number test;
    ``neighbours`` is the points' nearest-neighbour search, when made. ``occlusion``: the
    points' depth buffers (``occlusion.Occlusion``), made for a bare cloud, whose estimated
    normals the inside and closedness tests then do not rest on alone. ``noise``: the standard
    deviation of a scan's scatter off its surface (``denoise.point_noise``; 0 for a clean
    cloud), which the balls' margin, the radii and the gap covering allow for. The medial depth below
    each known point (``medial_depth``) is kept once found: the cloud is not to be changed."""

    points: np.ndarray
    normals: np.ndarray
    areas: np.ndarray
    known: np.ndarray = field(init=False)
    diag: float = field(init=False)
    neighbours: Neighbours | None = None
    occlusion: Occlusion | None = None
    noise: float = 0.0
    _ball: np.ndarray = field(init=False, repr=False)
    _depth: np.ndarray = field(init=False, repr=False)
    _opposite: np.ndarray | None = field(init=False, repr=False, default=None)
    _spacing: float = field(init=False, repr=False)

    @classmethod
    def from_arrays(
        cls,
        points: np.ndarray,
        normals: np.ndarray,
        neighbours: Neighbours | None = None,
        *,
        estimated: bool = False,
        noise: float = 0.0,
    ) -> OrientedCloud:
        """Normalize the normals; flip them all if they point inwards (negative enclosed volume
        by the divergence theorem on the points' areas). ``neighbours``: the points' search
        (``Neighbours.of(points)``), if already made. ``estimated``: the normals were estimated
        (a bare cloud): the cloud gets its depth buffers (``occlusion``). ``noise``: as the field."""
        p = np.asarray(points, np.float64)
        n = unitize(np.asarray(normals, np.float64))
        near = neighbours if neighbours is not None else Neighbours.of(p)
        areas = point_areas(p, neighbours=near)
        if (areas * ((p - p.mean(0)) * n).sum(1)).sum() < 0:  # 3 x the enclosed volume
            n = -n
        cloud = cls(p, n, areas, neighbours=near, noise=noise)
        if estimated and len(p) >= 4:
            cloud.occlusion = Occlusion.of(p, cloud.spacing)
        return cloud

    def __post_init__(self) -> None:
        self.known = np.abs(self.normals).sum(1) > 0
        self.diag = bbox_diagonal(self.points)
        self._winding = winding_field(self.points, self.normals, areas=self.areas)
        self._ball = np.full(int(self.known.sum()), np.nan)  # NaN: not computed yet (a radius is never NaN)
        self._depth = np.full(int(self.known.sum()), -1.0)  # negative: not computed yet (NaN: no depth)
        self._spacing = float(np.median(np.sqrt(8 * self.areas / np.pi))) if len(self.areas) else float("nan")

    @property
    def spacing(self) -> float:
        """Median distance from a point to its 8th nearest (``point_areas`` is pi r8^2 / 8)."""
        return self._spacing

    def inside(self, x: np.ndarray) -> np.ndarray:
        """``(X,)`` bool: points ``(X, 3)`` inside the surface: winding number > 0.5 and, with
        ``occlusion``, hidden from every view (``Occlusion.hidden``), or, where the winding
        number is within ``SURE_WINDING`` to ``2 - SURE_WINDING`` (a closed surface's inside,
        oriented consistently) and the point lies more than ``SURE_DEPTH`` spacings from the
        samples, seen along at most ``SURE_SEEN`` of the ray directions: a scan open where it
        was not seen (the base a statue stood on) shows its inside through the hole along a few
        directions, and with every view counted its spheres fell onto the surface (a bare
        ellipsoid missing its bottom 5 %: median radius 0.32 -> 0.03). A wrongly signed thin
        part's outside lies within a spacing of it, and a cup's cavity is seen along more
        directions or, where its inner wall was signed inwards, has a winding number far above
        1 (1.6): both stay outside."""
        w = self._winding(x)
        inside = w > 0.5
        if self.occlusion is not None and inside.any():
            q = np.asarray(x, np.float64).reshape(-1, 3)
            at = np.flatnonzero(inside)
            seen = self.occlusion.seen(q[at])
            inside[at] = seen <= SEEN  # hidden (Occlusion.hidden)
            # seen along a few rays: inside where the winding number is sure and the point deep
            few = at[(seen > SEEN) & (seen <= SURE_SEEN)]
            few = few[(w[few] >= SURE_WINDING) & (w[few] <= 2 - SURE_WINDING)]
            if len(few):
                inside[few] = self.distance(q[few]) > SURE_DEPTH * self.spacing
        return inside

    def distance(self, x: np.ndarray) -> np.ndarray:
        """Distance ``(X,)`` from points ``(X, 3)`` to the nearest of the cloud's points."""
        if self.neighbours is None:
            return nearest_distances(x, self.points)
        return np.asarray(self.neighbours.tree.query(np.asarray(x, np.float64).reshape(-1, 3))[0]).reshape(-1)

    def radius(self, x: np.ndarray) -> np.ndarray:
        """The inscribed radius ``(X,)`` of spheres at ``(X, 3)``: the distance to the nearest
        sample plus ``NOISE_RADIUS`` times the ``noise`` (of scattered samples the nearest lies
        inside the surface), at least ``MIN_RADIUS``."""
        return np.maximum(self.distance(x) + NOISE_RADIUS * self.noise, MIN_RADIUS)

    def behind(self, x: np.ndarray, k: int = BEHIND_NEAREST) -> np.ndarray:
        """``(X,)`` bool: points ``(X, 3)`` behind (against the normal) the tangent planes of
        each of their ``k`` nearest known points: inside the surface as seen from nearby, where
        the winding number of a sparse sample is close to 0.5 (within a spacing of the surface)."""
        q = np.asarray(x, np.float64).reshape(-1, 3)
        ps, ns = self.points[self.known], self.normals[self.known]
        k = min(k, len(ps))
        if not k:
            return np.zeros(len(q), dtype=bool)
        if self.neighbours is not None and self.known.all():
            _, j = self.neighbours.tree.query(q, k=k)
        else:
            from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

            _, j = cKDTree(ps).query(q, k=k)
        j = np.asarray(j).reshape(len(q), k)
        return (((q[:, None] - ps[j]) * ns[j]).sum(-1) < 0).all(1)

    def ball_radius(self, foot: np.ndarray) -> np.ndarray:
        """Shrinking-ball radius ``(F,)`` (``shrinking_ball_radius`` with ``MARGIN``, or
        ``NOISE_MARGIN`` times the ``noise`` where that is more, against all the points) at the
        known points ``foot`` ``(F,)`` (indices into the known points)."""
        foot = np.asarray(foot, np.int64)
        missing = np.unique(foot[np.isnan(self._ball[foot])])
        if len(missing):
            ps, ns = self.points[self.known][missing], self.normals[self.known][missing]
            tree, nearest = None, None
            if self.neighbours is not None:
                tree, at = self.neighbours.tree, np.flatnonzero(self.known)[missing]
                nearest = (self.neighbours.distance[at], self.neighbours.index[at])
            margin = max(MARGIN * self.diag, NOISE_MARGIN * self.noise)
            self._ball[missing] = shrinking_ball_radius(ps, ns, self.points, margin, tree, nearest)
        return self._ball[foot]

    def opposite_offset(self) -> np.ndarray:
        """``(K,)`` for each known point: how deep along its inward normal the nearest sample of
        the opposite wall lies (a sample among its ``OPPOSITE_NEIGHBOURS`` nearest facing the other
        way, ``OPPOSITE_FACING``, at least ``OPPOSITE_MIN`` spacings behind it and within
        ``OPPOSITE_REACH`` spacings of the inward ray); inf where there is none (a part thicker
        than a few spacings). Found once. ``medial_depth`` reads it for given normals only: in a
        part about a spacing thick a bare cloud's estimated normals tilt, so the opposite
        sample's depth comes out too shallow (a bare plate 1.0 spacing thick: its skeleton's
        CD-MAT 0.0267 -> 0.0323 with it)."""
        if self._opposite is not None:
            return self._opposite
        p, n = self.points[self.known], self.normals[self.known]
        k = min(OPPOSITE_NEIGHBOURS, len(p))
        if self.neighbours is not None and self.known.all():
            j, _ = self.neighbours.first(k)
        else:
            from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

            j = np.asarray(cKDTree(p).query(p, k=k)[1]).reshape(len(p), k)
        u = p[j] - p[:, None]  # (K, k, 3)
        deep = -(u * n[:, None]).sum(-1)  # > 0: behind the point
        across = np.sqrt(np.maximum((u * u).sum(-1) - deep * deep, 0))
        facing = (n[j] * n[:, None]).sum(-1) < OPPOSITE_FACING
        wall = facing & (deep > OPPOSITE_MIN * self.spacing) & (across < OPPOSITE_REACH * self.spacing)
        opposite = np.where(wall, deep, np.inf).min(1)
        self._opposite = opposite
        return opposite

    def medial_depth(self, foot: np.ndarray) -> np.ndarray:
        """Depth ``(F,)`` of the medial point below the known points ``foot`` ``(F,)``, along
        their inward normals: the shrinking ball's radius where the ball stands (its center and
        the point 1.9 radii deep are inside), else at most half the inward chord (the ball
        slipped between the samples of a thin part, or nothing bounds it), and, with given
        normals, at most half the offset of the opposite wall (``opposite_offset``); NaN where
        there is none."""
        foot = np.asarray(foot, np.int64)
        missing = np.unique(foot[self._depth[foot] < 0])
        if len(missing):
            ps, ns = self.points[self.known][missing], self.normals[self.known][missing]
            ball = self.ball_radius(missing)
            finite = np.isfinite(ball)
            confirmed = np.zeros(len(ball), dtype=bool)
            for deep in (1.9, 1.0):  # the deeper probe first: a ball that slipped through fails it more often
                at = np.flatnonzero(finite & (confirmed | (deep == 1.9)))
                if len(at):
                    confirmed[at] = self.inside(ps[at] - deep * (ball[at, None] * ns[at]))
            depth = ball.copy()
            if (~confirmed).any():
                depth[~confirmed] = np.minimum(
                    ball[~confirmed], inside_chord(ps[~confirmed], -ns[~confirmed], self.inside, self.diag) / 2
                )
            if self.occlusion is None:  # given normals (see opposite_offset)
                half = self.opposite_offset()[missing] / 2
                depth = np.where(np.isfinite(half), np.fmin(depth, half), depth)  # fmin: half where depth is NaN
            self._depth[missing] = depth
        return self._depth[foot]

    def closed(self, centers: np.ndarray | None = None) -> bool:
        """Whether the points sample a closed surface: just outside them (``CLOSED_REACH`` point
        spacings along their normals) the winding number of a closed surface is 0, that of an
        open sheet (a plane, a shell) about -1/2. Closed when the median there is below
        ``CLOSED_OUTSIDE`` in magnitude: probed a block at a time, until more than half of
        them are on one side. With ``occlusion`` and the network's ``centers`` ``(N, 3)``, also
        closed when at least ``CLOSED_HIDDEN`` of them are hidden from every view: the winding
        number of estimated normals is noisy where many are wrong, while the spheres of an open
        sheet lie beside it, in sight."""
        if self.known.sum() < 4:
            return False
        if self.occlusion is not None and centers is not None and len(centers):
            if self.occlusion.hidden(np.asarray(centers, np.float64)).mean() >= CLOSED_HIDDEN:
                return True
        probe = self.points[self.known] + CLOSED_REACH * self.spacing * self.normals[self.known]
        m, below, above, values = len(probe), 0, 0, []
        for start in range(0, m, CLOSED_BLOCK):
            w = np.abs(self._winding(probe[start : start + CLOSED_BLOCK]))
            values.append(w)
            below, above = below + int((w < CLOSED_OUTSIDE).sum()), above + int((w >= CLOSED_OUTSIDE).sum())
            if below > m // 2:  # both middle values below: so is the median
                return True
            if above >= m - (m - 1) // 2:  # both at or above
                return False
        return bool(np.median(np.concatenate(values)) < CLOSED_OUTSIDE)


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
    plate 0.3 spacings thick), which dropped 40 % of the triangles of the validation shapes'
    sheets, though a triangle of centers inside a flat slab is inside it; in a wall about a
    spacing thick (a bare cup's) the probes lie up to 0.86 spacings from the nearest sample,
    and a slack of ``LINK_SLACK`` alone left 12 holes in the cup's sheet. In a thicker part the
    winding number is right. A dropped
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
    covered = {tuple(x) for x in sides.reshape(-1, 3, 2)[keep].reshape(-1, 2).tolist()}
    freed = sides.reshape(-1, 3, 2)[~keep][edge_in[~keep]].reshape(-1, 2)
    curve = np.concatenate([e[segment_in[3 * len(f) :]], freed])
    curve = np.unique(np.sort(curve, axis=1), axis=0) if len(curve) else curve.reshape(0, 2)
    curve = curve[[tuple(x) not in covered for x in curve.tolist()]] if len(curve) else curve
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
    spheres still allowed, in that order, with each seed's ball foreseen as its shrinking ball,
    refines them all at once, and the next round starts from the spheres they actually made (so
    the last spheres go where the first ones, as made, left the largest gaps).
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
        seeds = _seeds(p, n, outside, covered, cloud, gap, max(1, int(ROUND_SHARE * (max_new - added))))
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
    chosen = []
    while len(chosen) < most and away.any():
        j = int(np.where(away, np.minimum(pos, cap), -np.inf).argmax())
        chosen.append(j)
        d = np.linalg.norm(at - (at[j] - foreseen[j] * normal[j]), axis=1) - foreseen[j]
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
        timings: if given, milliseconds are added to its "refine" stage.

    Steps, for a closed surface: each center moves onto the inscribed ball at its nearest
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
        closed = cloud.closed(centers)
        if closed:
            c = medial_refine(centers, cloud).centers
            inside = cloud.inside(c)
            c = c[inside] if inside.any() else c
            most = max(1, int(options.cover_max_new * len(centers)))
            gap = max(options.cover_gap * cloud.diag, NOISE_GAP * cloud.noise)
            add_c, _ = cover_gaps(c, cloud.radius(c), cloud, gap, most)
            c = np.vstack([c, add_c])
        else:
            c = cloud.points[: len(centers)]  # the prepared points are in farthest-point order: evenly spread
        r = cloud.radius(c)
        keep_links = (lambda e, f: inside_links(c, e, f, cloud, r)) if closed else None
        mesh = power_links(c, r, cloud.points, cloud.normals if closed else None, keep_links, cloud.neighbours)
        c, r, edges, faces = c[mesh.keep], r[mesh.keep], mesh.edges, mesh.faces
        if closed:
            kept, edges, faces = prune_spurs(c, r, edges, faces)
            c = straighten(c[kept], edges, faces, lambda x: cloud.inside(x) & cloud.behind(x), cloud.radius)
            r = cloud.radius(c)
    return NormalizedSkeleton(centers=c, radii=r, edges=edges, faces=faces)
