"""What a cut of the skeletal mesh costs the surface's reach (the topology stage's prices).

The envelope of a skeletal mesh is the union of its spheres and of the spheres interpolated
over its curve links and triangles; a surface point is reached by the interpolated sphere whose
center is nearest, with an error ``| |p - c| - r |`` (the authors' point-to-sphere measure). A
cut link or triangle takes its interpolated spheres with it, and the points that it reached
fall to the nearest sphere left, which in a thick body may be a small sphere of another part.
``Reach`` samples the interpolated spheres once (``ALONG`` of each curve link, ``ACROSS`` of
each triangle, and the spheres themselves, which no cut removes), finds each surface point's
``NEAREST`` samples, and prices a set of candidate cuts at once: the error each cut leaves at
the points it takes the nearest sample of, at the worst.
"""

from __future__ import annotations

import numpy as np

REACH_STEP = 0.25  # spacings: cuts whose worst errors differ by less are priced alike
NEAREST = 24  # samples found per surface point; beyond them a point falls to its nearest sphere
ALONG = np.arange(1, 6) / 6.0  # where along a curve link its interpolated spheres are sampled
_GRID = np.array([[i, j, 4 - i - j] for i in range(5) for j in range(5 - i)], np.float64) / 4.0
ACROSS = _GRID[(_GRID < 1.0).all(1)]  # barycentric samples of a triangle, its corners left out


def link_keys(links: np.ndarray, n: int) -> np.ndarray:
    """``(L,)`` int64: one key per link ``(L, 2)`` (sorted pairs) over ``n`` spheres."""
    links = np.asarray(links, np.int64).reshape(-1, 2)
    return links[:, 0] * n + links[:, 1]


def face_keys(faces: np.ndarray, n: int) -> np.ndarray:
    """``(F,)`` int64: one key per triangle ``(F, 3)`` (sorted rows) over ``n`` spheres, past
    every link's key."""
    faces = np.asarray(faces, np.int64).reshape(-1, 3)
    return n * n + (faces[:, 0] * n + faces[:, 1]) * n + faces[:, 2]


def sorted_lookup(known: np.ndarray, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where each of ``keys`` ``(K,)`` int64 lies in the sorted distinct ``known`` ``(M,)``:
    its index ``(K,)`` (clipped into range) and whether it is there ``(K,)`` bool, by bisection
    (cheaper than ``np.isin`` for the few keys a round asks of many)."""
    at = np.minimum(np.searchsorted(known, keys), max(len(known) - 1, 0))
    hit = known[at] == keys if len(known) else np.zeros(len(keys), dtype=bool)
    return at, hit


class Reach:
    """The surface points' nearest interpolated spheres of a skeletal mesh: spheres ``c``
    ``(N, 3)``, ``r`` ``(N,)``, curve links ``e`` ``(E, 2)`` and triangles ``f`` ``(F, 3)``
    (sorted rows), surface ``points`` ``(P, 3)``, one frame. The samples are taken once; a cut
    is priced against the links and triangles still there (``alive``), so the same ``Reach``
    serves every round of cuts on the mesh."""

    def __init__(self, c: np.ndarray, r: np.ndarray, e: np.ndarray, f: np.ndarray, points: np.ndarray) -> None:
        self.n = len(c)
        self._mesh = (c, r, np.asarray(e, np.int64).reshape(-1, 2), np.asarray(f, np.int64).reshape(-1, 3))
        self._points = np.asarray(points, np.float64).reshape(-1, 3)
        self._found: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._owners = np.zeros(0, np.int64)  # the samples' distinct owners' keys, and each found one's index
        self._which = np.zeros((0, 0), np.int64)

    @property
    def found(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per surface point, its ``NEAREST`` samples' errors ``(P, K)`` and owners ``(P, K)``
        (the link's or triangle's key, -1 for a sphere), nearest first, and the error at its
        nearest sphere ``(P,)`` (which stays): found on first use, as many meshes need no cut."""
        if self._found is None:
            from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

            c, r, e, f = self._mesh
            n = self.n
            t = ALONG[None, :, None]
            link_c = (c[e[:, None, 0]] * (1 - t) + c[e[:, None, 1]] * t).reshape(-1, 3)
            link_r = (r[e[:, None, 0]] * (1 - ALONG) + r[e[:, None, 1]] * ALONG).reshape(-1)
            face_c = np.einsum("sk,fkd->fsd", ACROSS, c[f]).reshape(-1, 3)
            face_r = (ACROSS @ r[f].T).T.reshape(-1)
            centers = np.vstack([c, link_c, face_c])
            radii = np.concatenate([r, link_r, face_r])
            owner = np.concatenate(
                [
                    np.full(n, -1, np.int64),
                    np.repeat(link_keys(e, n), len(ALONG)),
                    np.repeat(face_keys(f, n), len(ACROSS)),
                ]
            )
            p = self._points
            k = min(NEAREST, len(centers))
            dist, at = cKDTree(centers).query(p, k=k)
            dist, at = dist.reshape(len(p), k), at.reshape(len(p), k)
            d, s = cKDTree(c).query(p)
            self._owners, which = np.unique(owner, return_inverse=True)  # each sample's owner, by index
            self._which = which.reshape(-1)[at]
            self._found = (np.abs(dist - radii[at]), owner[at], np.abs(d - r[s]).reshape(-1))
        return self._found

    @property
    def start(self) -> float:
        """The worst error of the mesh as given (every sample alive): no cut need leave a point
        worse reached than this."""
        return float(self.found[0][:, 0].max(initial=0.0))

    def _first(self, alive: np.ndarray) -> np.ndarray:
        """``(P,)``: the position among each point's found samples of its nearest one alive
        (``NEAREST`` where none is)."""
        k = alive.shape[1]
        return np.where(alive.any(1), alive.argmax(1), k)

    def _error_at(self, pick: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """The error of the samples at positions ``pick`` of ``rows`` (all points by default),
        that of the nearest sphere where the position is past the samples found."""
        error, _, fallback = self.found
        err = error if rows is None else error[rows]
        far = fallback if rows is None else fallback[rows]
        k = err.shape[1]
        return np.where(pick < k, err[np.arange(len(err)), np.minimum(pick, k - 1)], far)

    def alive(self, e: np.ndarray, f: np.ndarray) -> np.ndarray:
        """``(P, K)`` bool: which found samples belong to the spheres, the curve links ``e``
        ``(E, 2)`` or the triangles ``f`` ``(F, 3)`` (sorted) still there."""
        keys = np.concatenate([link_keys(e, self.n), face_keys(f, self.n)])
        self.found  # noqa: B018  (the samples, found on first use)
        at, hit = sorted_lookup(self._owners, keys)  # the owners are sorted (``np.unique``)
        there = self._owners < 0
        there[at[hit]] = True
        return there[self._which]

    def now(self, alive: np.ndarray) -> np.ndarray:
        """``(P,)``: each surface point's error to its nearest interpolated sphere alive."""
        return self._error_at(self._first(alive))

    def cost(self, alive: np.ndarray, cuts: np.ndarray) -> np.ndarray:
        """``(J,)``: per candidate cut ``cuts`` ``(J, W)`` (the keys of the links and triangles
        it removes, padded with -2), the worst error it leaves at the surface points whose
        nearest sample alive (``alive``: ``alive``) it removes; 0 where it removes none."""
        return self.losses(alive, cuts)[0]

    def losses(self, alive: np.ndarray, cuts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per candidate cut ``cuts`` ``(J, W)`` (as ``cost``): the worst error it leaves at the
        surface points whose nearest sample alive it removes ``(J,)`` (``cost``: HD-like) and
        the sum over those points of the error it adds ``(J,)`` (their errors after less before,
        in the frame's units: times the points' count, the rise of the mean error, CD-like);
        both 0 where it removes none."""
        cuts = np.asarray(cuts, np.int64).reshape(len(cuts), -1)
        out = np.zeros(len(cuts))
        rise = np.zeros(len(cuts))
        owner = self.found[1]
        if not len(cuts) or not owner.size:
            return out, rise
        first = self._first(alive)
        k = owner.shape[1]
        nearest = np.where(first < k, owner[np.arange(len(first)), np.minimum(first, k - 1)], -1)
        keys = cuts.ravel()
        valid = keys >= 0
        cand = np.repeat(np.arange(len(cuts)), cuts.shape[1])[valid]
        keys = keys[valid]
        order = np.argsort(keys, kind="stable")
        keys, cand = keys[order], cand[order]
        lo = np.searchsorted(keys, nearest, "left")
        hi = np.searchsorted(keys, nearest, "right")
        count = np.where(nearest >= 0, hi - lo, 0)
        point = np.repeat(np.arange(len(first)), count)  # (pairs,): a point and a cut that takes its nearest
        if not len(point):
            return out, rise
        start = np.repeat(lo, count) + (np.arange(len(point)) - np.repeat(np.cumsum(count) - count, count))
        j = cand[start]
        removed = (owner[point][:, :, None] == cuts[j][:, None, :]).any(2)  # (pairs, K)
        left = alive[point] & ~removed
        err = self._error_at(self._first(left), point)
        np.maximum.at(out, j, err)
        np.add.at(rise, j, err - self._error_at(first[point], point))
        return out, rise
