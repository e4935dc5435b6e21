"""A normal-free inside test: along how many directions a point can be seen past a point cloud.

A point inside a closed surface is hidden from every direction: along any ray leaving it some
surface sample lies in front of it. A point in a concavity (between a chair's legs, in a mug's
cavity) or beside an open sheet is seen along some directions. The test needs no normals, so it
holds where a bare cloud's estimated orientation fails (thin parts whose two sides got the same
sign, a cloud whose winding number is too noisy to say whether it is closed).

The points are splatted, discs of ``SPLAT`` median spacings, into orthographic depth buffers
seen from ``VIEWS`` directions spread over the sphere, each kept twice, dilated by the disc once
when built: the nearest and the farthest depth within a splat radius of each cell. A query is
then one lookup per buffer: seen along ``+d`` where nothing is nearer to that view's camera,
along ``-d`` where nothing is farther; 2 ``VIEWS`` ray directions in all, each a ray one splat
radius wide. Inside (``Occlusion.hidden``): seen along at most ``SEEN`` of them.

Limits: it cannot tell an enclosed cavity from the solid; a hole in the sample wider than a
splat lets a ray through (``cloud.OrientedCloud.inside`` lets a few such rays pass where the
winding number says the point is deep inside a closed surface: a scan open at its base); and
a point closer to the surface than about a splat radius times the sine of the angle to the
nearest view is hidden by its own sheet's tilted splats, so it does not separate the two sides
of a surface at less than a spacing from it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

VIEWS = 32  # view directions (a Fibonacci sphere); each gives two ray directions
SPLAT = 1.0  # disc radius of a point in the depth buffers, in median spacings
CELLS_PER_SPLAT = 2  # depth-buffer cells per splat radius
MAX_CELLS = 192  # depth-buffer side, at most
SEEN = 0  # a point seen along more of the 2 VIEWS directions than this is outside


def view_directions(n: int) -> np.ndarray:
    """``(n, 3)`` unit directions spread evenly over the sphere (a Fibonacci lattice)."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(1 - z * z)
    phi = np.pi * (1 + 5**0.5) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], 1)


def image_axes(views: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two unit axes ``(V, 3)`` each of the image planes of orthographic views ``(V, 3)``
    (perpendicular to the view and to each other)."""
    helper = np.where(np.abs(views[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0.0, 1, 0]]))
    t1 = np.cross(views, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(views, t1)


def cell_size(points: np.ndarray, radius: float, max_cells: int) -> float:
    """Side of a depth-buffer cell for points ``(P, 3)`` splatted as discs of ``radius``:
    ``CELLS_PER_SPLAT`` cells per radius, or coarser so that any view of the bounding box fits
    in ``max_cells`` cells across."""
    extent = float(np.ptp(points, axis=0).max()) * 1.75  # the widest projection of the bounding box
    return max(radius / CELLS_PER_SPLAT, extent / max_cells, 1e-12)


def _dilate(buffer: np.ndarray, reach: int, nearest: bool) -> np.ndarray:
    """The min (``nearest``) or max of ``buffer`` ``(V, S, S)`` over the disc of radius
    ``reach + 0.5`` cells around each cell, row by row: the extremes over ``+-w`` cells along the
    second image axis for each half-width ``w`` the disc's rows take (each from the one before
    it: two shifted copies), then the disc's rows along the first axis (one shifted copy each),
    in place of one shifted copy per disc cell (21 for reach 2: 8 copies instead of 20). The
    same extremes (a min or max does not depend on the order it is taken in)."""
    pick = np.minimum if nearest else np.maximum
    v, s, _ = buffer.shape
    fill = np.inf if nearest else -np.inf
    half = [int(np.floor(np.sqrt((reach + 0.5) ** 2 - dx * dx))) for dx in range(reach + 1)]  # per |dx|
    rows = np.full((v, s + 2 * reach, s + 2 * reach), fill, buffer.dtype)  # padded by reach on each side
    rows[:, reach : reach + s, reach : reach + s] = buffer
    level = [rows]  # level[w]: the extreme over +-w cells along the second axis, padded as rows
    for w in range(1, max(half) + 1):
        out = level[-1].copy()
        pick(out[:, :, w:], rows[:, :, :-w], out=out[:, :, w:])
        pick(out[:, :, :-w], rows[:, :, w:], out=out[:, :, :-w])
        level.append(out)
    result = level[half[0]][:, reach : reach + s, reach : reach + s].copy()
    for dx in range(1, reach + 1):
        row = level[half[dx]]
        pick(result, row[:, reach + dx : reach + dx + s, reach : reach + s], out=result)
        pick(result, row[:, reach - dx : reach - dx + s, reach : reach + s], out=result)
    return result


@dataclass(frozen=True)
class Occlusion:
    """Depth buffers of a point cloud seen from ``views`` ``(V, 3)`` (the camera of view ``v``
    looks from ``+inf * views[v]``). ``frame`` ``(3, 3V)`` and ``shift`` ``(3V,)`` map a point
    ``x`` to ``x @ frame + shift``: its two image coordinates in cells, counted from a border
    cell, and its depth ``-x . views[v]`` in every view (V columns each); ``side`` is the
    buffers' side, border included. ``near`` and ``far`` ``(V * side * side,)`` float32 hold the
    nearest and the farthest depth within a splat radius of each cell (+inf / -inf where there
    is none, as on the border, where every point off the image lands)."""

    views: np.ndarray
    frame: np.ndarray
    shift: np.ndarray
    side: int
    near: np.ndarray
    far: np.ndarray
    _base: np.ndarray = field(init=False, repr=False)  # (V,) each view's first cell

    def __post_init__(self) -> None:
        object.__setattr__(self, "_base", np.arange(len(self.views)) * (self.side * self.side))

    @classmethod
    def of(cls, points: np.ndarray, spacing: float, views: int = VIEWS) -> Occlusion:
        """The buffers of points ``(P, 3)`` whose median spacing (distance to the 8th nearest
        point) is ``spacing``."""
        p = np.asarray(points, np.float64).reshape(-1, 3)
        d = view_directions(views)
        t1, t2 = image_axes(d)
        radius = SPLAT * spacing
        cell = cell_size(p, radius, MAX_CELLS)
        reach = max(1, round(radius / cell))
        frame = np.concatenate([t1 / cell, t2 / cell, -d]).T  # (3, 3V): cells, cells, depth
        image = p @ frame
        # the points' cells start at 1 + reach: a border cell, then a margin of reach cells for the splats
        shift = np.concatenate([1 + reach - image[:, : 2 * views].min(0), np.zeros(views)])
        image += shift
        cells = np.maximum(image[:, : 2 * views].astype(np.int64), 1 + reach)  # rounding may put the first below
        ix, iy = cells[:, :views], cells[:, views:]
        side = int(max(ix.max(), iy.max())) + 2 + reach
        flat = ((np.arange(views) * side + ix) * side + iy).ravel()
        depth = image[:, 2 * views :].astype(np.float32).ravel()
        near = np.full(views * side * side, np.inf, np.float32)
        far = np.full(views * side * side, -np.inf, np.float32)
        np.minimum.at(near, flat, depth)
        np.maximum.at(far, flat, depth)
        shape = (views, side, side)
        near = _dilate(near.reshape(shape), reach, nearest=True).ravel()
        far = _dilate(far.reshape(shape), reach, nearest=False).ravel()
        return cls(d, frame, shift, side, near, far)

    def seen(self, x: np.ndarray) -> np.ndarray:
        """``(X,)`` int: of the ``2 V`` ray directions, how many leave each point ``(X, 3)``
        without passing within a splat radius of a sample (0: hidden from everywhere)."""
        q = np.asarray(x, np.float64).reshape(-1, 3)
        v, side = len(self.views), self.side
        image = self.frame.T @ q.T  # (3V, X): looked up a view at a time, each row within one view's buffer
        image += self.shift[:, None]
        cells = image[: 2 * v]
        np.maximum(cells, 0, out=cells)  # off the image: the border (np.clip costs more per call)
        np.minimum(cells, side - 1, out=cells)
        index = cells.astype(np.int64)
        flat = index[:v] * side
        flat += index[v:]
        flat += self._base[:, None]
        depth = image[2 * v :]
        return 2 * v - (self.near[flat] < depth).sum(0) - (self.far[flat] > depth).sum(0)

    def hidden(self, x: np.ndarray) -> np.ndarray:
        """``(X,)`` bool: points ``(X, 3)`` seen along at most ``SEEN`` directions."""
        return self.seen(x) <= SEEN
