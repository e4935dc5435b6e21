"""The oriented cloud: surface samples with outward normals, the inside test and medial depths.

``OrientedCloud`` is what the skeleton is read from. Its inside test is the winding number of
the oriented points (Barill et al. 2018); for a bare cloud, whose normals were estimated, a
point must also be hidden from every view of the points' depth buffers (``occlusion``), which
wrong signs do not fool, or, deep inside a consistently oriented part, from all but a few (a
scan's hole where it stood). The medial depth below a sample ``p`` with normal ``n`` is the
radius of the maximal inscribed ball tangent there, the shrinking-ball radius (Ma et al. 2012):
the ball tangent at ``p`` with inward normal ``-n`` has center ``p - t n``, and sample ``q``
falls inside it once ``t > |q - p|^2 / (2 (p - q) . n)``, so the radius is the smallest such
``t`` over all ``q`` (with a small margin, so that a mesh's facets do not stop the ball at every
vertex), capped at half the chord that the inward ray cuts through the shape and at half the
offset of the opposite wall's nearest sample (a part thinner than the margin).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..geometry.measure import (
    MIN_RADIUS,
    ZERO_LENGTH,
    bbox_diagonal,
    dot3,
    nearest_distances,
    point_areas,
    unitize,
    winding_field,
)
from ..geometry.neighbours import Neighbours
from .occlusion import SEEN, Occlusion

if TYPE_CHECKING:
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue] (scipy loads it lazily)

RAY_SAMPLES = 16  # geometric depth steps from MIN_DEPTH to the bounding-box diagonal
BISECTIONS = 5  # then the exit is the middle of its interval: within 0.9 % of its depth, as the end after 6
MIN_DEPTH = 1e-3  # fraction of the bounding-box diagonal
MARGIN = 0.01  # fraction of the diagonal: a ball is stopped only by points this deep inside it
NOISE_MARGIN = 3.0  # noise standard deviations: the margin in a noisy scan, where that is more (denoise.py)
NOISE_RADIUS = 0.5  # noise standard deviations added to a radius (the projected points keep about half the scatter:
# the test shapes' mean r / d at 0.5 and 1 % noise is 1.03 and 1.00)
MAX_ENTRY = 0.05  # a ray that first enters the shape deeper than this (fraction of diag) is not used
_DEPTHS = np.geomspace(MIN_DEPTH, 1.0, RAY_SAMPLES)  # the ray samples, in diagonals
_LAST_ENTRY = int(np.flatnonzero(_DEPTHS <= MAX_ENTRY).max(initial=-1))  # a later entry is too deep
# the samples inside_chord marches through: every other one, the last that may enter, and the last
_MARCH = np.unique(np.r_[np.arange(0, RAY_SAMPLES, 2), max(_LAST_ENTRY, 0), RAY_SAMPLES - 1])
CLOSED_REACH = 2.0  # point spacings outside the surface where closedness is probed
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
    qt, qq = np.ascontiguousarray(q.T), dot3(q, q)[None]
    for s in range(0, len(rest), BALL_CHUNK):
        rows = rest[s : s + BALL_CHUNK]
        oc, nc = o[rows], n[rows]
        if len(rows) == 1:  # BLAS takes another path for one row; with two, an origin's radius is that of any batch
            oc, nc = np.repeat(oc, 2, axis=0), np.repeat(nc, 2, axis=0)
        along = dot3(oc, nc)[:, None] - nc @ qt - margin  # (p - q) . n - d, > 0 deeper than the margin
        sq = dot3(oc, oc)[:, None] + qq - 2 * oc @ qt - margin**2
        t = np.where((along > ZERO_LENGTH) & (sq > ZERO_LENGTH), sq / np.maximum(along, ZERO_LENGTH) / 2, np.inf)
        out[rows] = t.min(1)[: len(rows)]
    return out


def _tangent_radius(p: np.ndarray, n: np.ndarray, q: np.ndarray, margin: float) -> np.ndarray:
    """Radius ``(...)`` at which point ``q`` ``(..., 3)`` stops the ball tangent at ``p``
    ``(..., 3)`` inside its normal ``n`` (``shrinking_ball_radius``); inf where it never does."""
    u = q - p
    along = -dot3(u, n) - margin  # (p - q) . n - d
    sq = dot3(u, u) - margin**2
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
        if (areas * dot3(p - p.mean(0), n)).sum() < 0:  # 3 x the enclosed volume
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
        1 (1.6): both stay outside.

        With ``occlusion`` the views are looked up first (a few dozen lookups a point) and the
        winding number (a sum over all the samples) is taken only at the points seen along at
        most ``SURE_SEEN`` directions: the others are outside whatever it is (a disc's samples
        or a ray's beyond the surface)."""
        if self.occlusion is None:
            return self._winding(x) > 0.5
        q = np.asarray(x, np.float64).reshape(-1, 3)
        inside = np.zeros(len(q), dtype=bool)
        seen = self.occlusion.seen(q)
        at = np.flatnonzero(seen <= SURE_SEEN)
        if not len(at):
            return inside
        w = self._winding(q[at])
        seen = seen[at]
        inside[at] = (w > 0.5) & (seen <= SEEN)  # hidden (Occlusion.hidden)
        # seen along a few rays: inside where the winding number is sure and the point deep
        few = at[(w > 0.5) & (seen > SEEN) & (w >= SURE_WINDING) & (w <= 2 - SURE_WINDING)]
        if len(few):
            inside[few] = self.distance(q[few]) > SURE_DEPTH * self.spacing
        return inside

    def winding(self, x: np.ndarray) -> np.ndarray:
        """The generalized winding number ``(X,)`` of the oriented points at ``(X, 3)`` (about 1
        inside a closed surface, 0 outside, between where the surface has holes)."""
        return self._winding(x)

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
        return (dot3(q[:, None] - ps[j], ns[j]) < 0).all(1)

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
        deep = -dot3(u, n[:, None])  # > 0: behind the point
        across = np.sqrt(np.maximum(dot3(u, u) - deep * deep, 0))
        facing = dot3(n[j], n[:, None]) < OPPOSITE_FACING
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
