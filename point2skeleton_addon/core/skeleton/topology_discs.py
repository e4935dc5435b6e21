"""The discs of a skeletal mesh's unfilled loops, and what they say of the shape.

Each unfilled loop (``loops.unfilled_loops``) is judged by the disc that spans it: a fan of
triangles from its spheres' centroid, sampled at ``DISC_POINTS`` points per triangle. Its samples
clearly outside the shape (outside the spheres and the surface by more than ``CLEAR`` spacings)
make it a tunnel of the shape (at least ``TUNNEL`` of them, or ``TUNNEL_SAMPLES``); those inside
the spheres say how much of it lies inside one part. ``ShapeTests`` holds the shape's tests and
the spheres that every stage of ``topology`` asks them about, and remembers each loop's counts.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .loops import Loops
from .topology_reach import Reach, sorted_lookup

TUNNEL = 0.03  # share of a loop's disc samples clearly outside the shape for the loop to be a tunnel
TUNNEL_SAMPLES = 3  # or this many of them
CLEAR = 0.3  # spacings (the 8th neighbour's distance): an outside sample this far from the samples is clearly outside
_TOWARDS = np.array([0.15, 0.35, 0.55, 0.75])  # a disc sample's weight on the centroid
_ALONG = np.array([0.3, 0.7])  # and where between the fan triangle's two corners
DISC_POINTS = np.column_stack(  # barycentric (centroid, first corner, second corner) samples of each fan triangle
    [np.repeat(_TOWARDS, 2), np.outer(1 - _TOWARDS, 1 - _ALONG).ravel(), np.outer(1 - _TOWARDS, _ALONG).ravel()]
)

PointFunction = Callable[[np.ndarray], np.ndarray]  # (X, 3) points -> (X,) values


def discs(c: np.ndarray, loops: Loops) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Samples of each unfilled loop's disc (the fan from its spheres' centroid) over sphere
    centers ``c`` ``(N, 3)``: the points ``(S, 3)``, each one's loop ``(S,)``, and the centroids
    ``(b1, 3)``."""
    cyc = loops.cycles
    valid = cyc >= 0
    k = valid.sum(1)
    centroid = (np.where(valid[..., None], c[np.maximum(cyc, 0)], 0.0)).sum(1) / k[:, None]
    loop, j = np.nonzero(valid)
    a = c[cyc[loop, j]]
    b = c[cyc[loop, (j + 1) % k[loop]]]
    w = DISC_POINTS
    pts = w[None, :, :1] * centroid[loop][:, None] + w[None, :, 1:2] * a[:, None] + w[None, :, 2:] * b[:, None]
    return pts.reshape(-1, 3), np.repeat(loop, len(w)), centroid


def loop_links(loops: Loops) -> tuple[np.ndarray, np.ndarray]:
    """Each loop's links as indices into ``loops.links``: the loop of each ``(T,)`` and the link ``(T,)``."""
    cyc = loops.cycles
    valid = cyc >= 0
    k = valid.sum(1)
    loop, j = np.nonzero(valid)
    a, b = cyc[loop, j], cyc[loop, (j + 1) % k[loop]]
    n = loops.count
    key = np.minimum(a, b) * n + np.maximum(a, b)
    return loop, np.searchsorted(loops.links @ np.array([n, 1]), key)


@dataclass
class ShapeTests:
    """The spheres of a skeletal mesh and the tests of its shape that judge its loops: centers
    ``c`` ``(N, 3)`` and radii ``r`` ``(N,)`` (normalized frame), ``inside`` (``(X, 3)`` points
    -> ``(X,)`` bool, inside the shape), ``radius`` (``(X, 3)`` -> ``(X,)`` the inscribed radius
    there) and the surface samples' ``spacing``. ``bands``: the tests tell a handle from a hole
    well enough for a hole's band to be cut across (``topology_cuts``): the surface's normals are
    known. A loop's disc counts depend on its spheres only: ``memo`` (its spheres' bytes -> its
    counts) keeps them for the loops found again after a change elsewhere. ``reach``: the
    surface points' nearest interpolated spheres, which price the cuts, where the surface is
    known (``topology_reach.Reach``). ``clear`` (the faces' bytes -> a fill's triangles' bytes
    and fold -> whether it is clear, ``topology_fill.clear_fills``) and ``rims`` (the faces'
    bytes -> the rims, the candidates among them and their fills, ``topology_fill.fill_rims``) keep what
    depends on the faces alone, for the rounds that leave the faces as they were."""

    c: np.ndarray
    r: np.ndarray
    inside: PointFunction
    radius: PointFunction
    spacing: float
    bands: bool = True
    memo: dict[bytes, tuple[int, float, float]] = field(default_factory=dict)
    reach: Reach | None = None
    clear: dict[bytes, dict[tuple[bytes, float], bool]] = field(default_factory=dict)
    rims: dict[bytes, tuple[Loops | None, np.ndarray, list[list[np.ndarray]] | None]] = field(default_factory=dict)
    per_link: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)

    def remembered(self, name: str, keys: np.ndarray, compute: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        """``(K,)`` float: the value ``name`` of each of the distinct links ``keys`` ``(K,)``
        int64 (``topology_reach.link_keys``), those not asked before found by ``compute`` (the
        indices ``(M,)`` into ``keys`` -> their values ``(M,)``) and kept: a link's value depends
        on its spheres alone, and each round asks again of the links of the loops it left."""
        keys = np.asarray(keys, np.int64).reshape(-1)
        known, values = self.per_link.get(name, (np.zeros(0, np.int64), np.zeros(0)))
        at, hit = sorted_lookup(known, keys)
        out = np.zeros(len(keys))
        out[hit] = values[at[hit]]
        miss = np.flatnonzero(~hit)
        if len(miss):
            out[miss] = compute(miss)
            both, first = np.unique(np.concatenate([known, keys[miss]]), return_index=True)
            self.per_link[name] = (both, np.concatenate([values, out[miss]])[first])
        return out

    def counts(self, loops: Loops) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per loop of ``loops`` ``(b1,)``: its disc's samples, those clearly outside the shape
        (outside the spheres and the surface by more than ``CLEAR`` spacings) and those inside
        the spheres."""
        from scipy.spatial.distance import cdist

        c, r = self.c, self.r
        keys = [loops.cycle(i).tobytes() for i in range(loops.b1)]  # a loop over the loops (a few)
        todo = [i for i, k in enumerate(keys) if k not in self.memo]
        if todo:
            sub = loops.cycles[todo]
            pts, owner, _ = discs(c, Loops(loops.count, loops.links, loops.pieces, 0, len(todo), loops.closing, sub))
            covered = (cdist(pts, c) < r[None]).any(1)
            out = np.zeros(len(pts), dtype=bool)
            open_ = np.flatnonzero(~covered)
            if len(open_):
                gone = ~self.inside(pts[open_])
                far = self.radius(pts[open_[gone]]) > CLEAR * self.spacing
                out[open_[np.flatnonzero(gone)[far]]] = True
            total = np.bincount(owner, minlength=len(todo))
            outside = np.bincount(owner, weights=out, minlength=len(todo))
            inner = np.bincount(owner, weights=covered, minlength=len(todo))
            values = zip(total.tolist(), outside.tolist(), inner.tolist(), strict=True)
            self.memo.update(zip([keys[i] for i in todo], values, strict=True))
        counts = np.array([self.memo[k] for k in keys], np.float64).reshape(-1, 3)
        return counts[:, 0].astype(np.int64), counts[:, 1], counts[:, 2]

    def tunnels(self, loops: Loops) -> tuple[np.ndarray, np.ndarray]:
        """Per loop of ``loops``: whether its disc passes outside the shape (a tunnel: ``TUNNEL``
        of its samples or ``TUNNEL_SAMPLES`` of them outside the spheres and the surface by more
        than ``CLEAR`` spacings) ``(b1,)`` bool, and the share of its samples inside the spheres
        ``(b1,)``."""
        total, outside, inner = self.counts(loops)
        share = inner / np.maximum(total, 1)
        return (outside >= TUNNEL * total) | (outside >= TUNNEL_SAMPLES), share
