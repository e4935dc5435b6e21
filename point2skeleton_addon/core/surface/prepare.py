"""Input preparation: validation, normalization and subsampling to the model's K points."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace

import numpy as np

from ..errors import InputError
from ..geometry.measure import ZERO_EXTENT, bounds, nonfinite_rows, unitize
from ..geometry.neighbours import SPACING_RANK
from ..geometry.point_ops import farthest_first_order

MIN_POINTS = 4
# Above this many points a seeded random subset is taken before farthest point sampling,
# which keeps FPS cost independent of M (FPS of K from 8K points is as even as from M).
PRESAMPLE_FACTOR = 8
# Strays (``stray_points``): a point with fewer than STRAY_NEIGHBOURS others within STRAY_RADIUS
# point spacings (the median distance to the 8th nearest) is a scan's floater, if at most
# STRAY_SHARE of the points are such (more: the cloud is uneven, not noisy, and all are kept).
STRAY_RADIUS = 5.0
STRAY_NEIGHBOURS = 2
STRAY_SHARE = 0.02
STRAY_POOL = 4000  # points searched, at most (a stride of a larger input); those far outside them are strays too
SPACING_SAMPLE = 1000  # points (a stride of the pool) whose distance to their 8th nearest gives the spacing


@dataclass
class PreparedInput:
    """K points ``(K, 3)`` float32 in the normalized frame (bounding box centered, longest side
    [-1, 1]); the first ``ordered`` are a farthest-point sample in sampling order. ``normals``:
    their outward unit normals ``(K, 3)`` float32, when the input had them.
    ``world = points * scale + offset``, in float64 (``offset`` ``(3,)`` float64): a scan in
    georeferenced coordinates (hundreds of kilometres from its origin) keeps its millimetres."""

    points: np.ndarray
    offset: np.ndarray
    scale: float
    ordered: int
    normals: np.ndarray | None = None

    def distinct(self) -> PreparedInput:
        """The points without their repeats, the first of each in order (itself if none repeats);
        with normals, a point repeats only with its normal (the two faces of a sheet thinner than
        the data's rounding share positions). A cloud of fewer than K distinct points is padded
        with repeats for the network, and a mesh's vertices repeat at its seams; the surface's
        spacing, areas and neighbours must not count them (a human figure's 800 samples, padded
        to 2000, fell into 4 pieces, and 200 of them put half their centers outside)."""
        rows = self.points if self.normals is None else np.hstack([self.points, self.normals])
        keep = first_rows(rows)
        if len(keep) == len(self.points):
            return self
        normals = None if self.normals is None else self.normals[keep]
        return replace(self, points=self.points[keep], ordered=min(self.ordered, len(keep)), normals=normals)

    def to_world(self, xyz: np.ndarray) -> np.ndarray:
        """``(N, 3)`` float64 world coordinates of normalized ones ``(N, 3)``."""
        return np.asarray(xyz, np.float64) * self.scale + self.offset


def first_rows(rows: np.ndarray) -> np.ndarray:
    """Ascending indices ``(U,)`` int64 of the first occurrence of each distinct row of ``rows``
    ``(M, C)`` (rows compare by value, as ``np.unique(rows, axis=0)`` compares them: -0.0 equals
    0.0). By one stable lexicographic sort of the columns, three times faster than ``np.unique``
    with an axis, which sorts the rows as structured records (2000 points: 1.2 -> 0.4 ms)."""
    if not len(rows):
        return np.zeros(0, np.int64)
    order = np.lexsort(rows.T[::-1])  # stable: each run of equal rows starts at its first occurrence
    ranked = rows[order]
    start = np.ones(len(rows), dtype=bool)
    start[1:] = (ranked[1:] != ranked[:-1]).any(1)
    return np.sort(order[start])


def require_finite(a: np.ndarray, what: str) -> None:
    """Raise ``InputError`` naming how many rows of ``a`` ``(M, 3)`` (``what``: "points",
    "vertices") have NaN or inf coordinates."""
    bad = int(nonfinite_rows(a).sum())
    if bad:
        raise InputError(f"{bad} of {len(a)} {what} have NaN or inf coordinates")


def validate_points(points: np.ndarray, *, drop_nonfinite: bool = True) -> np.ndarray:
    """Check an ``(M, 3)`` array and return its finite rows as float64.

    Raises:
        InputError: wrong shape, fewer than 4 finite points, non-finite rows when
            ``drop_nonfinite`` is False, or all points identical.
    """
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise InputError(f"points are not numeric: {e}") from e
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"expected an (M, 3) array of points, got shape {arr.shape}")
    if len(arr) == 0:
        raise InputError("the input has no points")
    lo, hi = bounds(arr)
    finite = bool(np.isfinite(lo).all() and np.isfinite(hi).all())  # a NaN or inf row reaches the bounds
    nonfinite = np.zeros(len(arr), dtype=bool) if finite else nonfinite_rows(arr)
    if nonfinite.any():
        if not drop_nonfinite:
            require_finite(arr, "points")
        bad = int(nonfinite.sum())
        if bad == len(arr):
            raise InputError(f"all {len(arr)} points have NaN or inf coordinates")
        warnings.warn(f"dropped {bad} of {len(arr)} points with NaN or inf coordinates", stacklevel=3)
        arr = arr[~nonfinite]
        lo, hi = bounds(arr)
    if len(arr) < MIN_POINTS:
        raise InputError(f"need at least {MIN_POINTS} points, got {len(arr)}")
    if (hi - lo).max() <= ZERO_EXTENT * max(1.0, np.abs(lo).max(), np.abs(hi).max()):
        raise InputError("all points are identical: the input has zero size")
    return arr


def check_vertices(vertices: np.ndarray, has_faces: bool = False) -> np.ndarray:
    """Vertices ``(M, 3)`` (any shape that reshapes to it) as float64, refusing NaN or inf
    coordinates (``InputError``) rather than dropping them; without faces (points to use as
    they are) also checked by ``validate_points``. Cheap: the Blender layer runs it before the
    engine (and torch) loads."""
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    require_finite(v, "vertices")
    if has_faces:
        if not len(v):
            raise InputError("the input has no points")
        return v
    return validate_points(v, drop_nonfinite=False)


def stray_points(points: np.ndarray) -> np.ndarray:
    """``(M,)`` bool: the strays of a cloud ``(M, 3)``, a scan's floaters far from its surface.

    A stray has fewer than ``STRAY_NEIGHBOURS`` other points within ``STRAY_RADIUS`` point
    spacings (the median distance to the 8th nearest): a lone point or a pair. A thin wire's
    samples keep a neighbour on each side, and a small separate part has its own neighbours,
    so both stay. None is a stray when more than ``STRAY_SHARE`` of the points would be (an
    uneven cloud, such as a mesh's vertices where large faces meet small ones). Above
    ``STRAY_POOL`` points a stride of them is searched, and a point farther than the radius
    outside the box of the pool's other points is a stray too (a floater the stride missed).
    About 4 ms for 2000 points, 8 ms for a mesh's 8000 samples, 11 ms for 100k points.
    """
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue] (scipy loads lazily)

    m = len(points)
    step = -(-m // STRAY_POOL)
    pool = points[::step]
    stray = np.zeros(m, dtype=bool)
    if len(pool) <= max(SPACING_RANK, STRAY_NEIGHBOURS):
        return stray
    tree = cKDTree(pool)
    sample = pool[:: max(1, len(pool) // SPACING_SAMPLE)]
    radius = STRAY_RADIUS * float(np.median(np.asarray(tree.query(sample, k=SPACING_RANK + 1)[0])[:, -1]))
    lone = np.asarray(tree.query(pool, k=STRAY_NEIGHBOURS + 1)[0])[:, -1] > radius
    if radius <= 0 or lone.all():  # most points repeated (no spacing to measure by), or nothing but strays
        return stray
    stray[::step] = lone
    lo, hi = bounds(pool[~lone])
    for k in range(points.shape[1]):  # a column at a time: 50 ms for 5 million points, against 270 at once
        stray |= points[:, k] < lo[k] - radius
        stray |= points[:, k] > hi[k] + radius
    if stray.sum() > STRAY_SHARE * m:
        stray[:] = False
    return stray


def prepare_points(
    points: np.ndarray,
    k: int,
    ordered: int,
    *,
    seed: int = 0,
    drop_nonfinite: bool = True,
    normals: np.ndarray | None = None,
    ignore_strays: bool = False,
) -> PreparedInput:
    """Validate, normalize and subsample ``(M, 3)`` points to exactly ``k``.

    M > k: farthest point sampling (after a seeded random subset of ``PRESAMPLE_FACTOR * k``
    when M is larger still). M < k: the points plus a seeded resample with replacement. The
    first ``ordered`` points of the result are farthest-point ordered. ``normals`` ``(M, 3)``,
    if given, follow their points; they come back unit length, or zero where unknown.
    ``ignore_strays``: leave out the ``stray_points`` (with a warning that counts them): one
    floater 3 diagonals away shrinks the rest to a speck of the normalized frame.
    """
    if normals is not None:
        points, normals = _with_normals(points, normals)
    arr = validate_points(points, drop_nonfinite=drop_nonfinite)
    if ignore_strays:
        stray = stray_points(arr)
        if stray.any():
            warnings.warn(
                f"ignored {int(stray.sum())} of {len(arr)} points as strays: fewer than {STRAY_NEIGHBOURS} other "
                f"points within {STRAY_RADIUS:g} point spacings (a scan's floaters); "
                "turn Ignore Strays off to keep them",
                stacklevel=2,
            )
            kept = np.flatnonzero(~stray)  # taken by index: a boolean mask's copy is 3 times slower
            arr = arr[kept]
            normals = None if normals is None else normals[kept]
    rng = np.random.default_rng(seed)
    lo, hi = bounds(arr)
    offset = (lo + hi) / 2
    scale = float((hi - lo).max() / 2)
    sel = np.arange(len(arr))
    if len(sel) > PRESAMPLE_FACTOR * k:
        sel = rng.choice(len(sel), PRESAMPLE_FACTOR * k, replace=False)
    elif len(sel) < k:
        sel = np.concatenate([sel, rng.integers(len(sel), size=k - len(sel))])
    sel = sel[rng.permutation(len(sel))]
    x = ((arr[sel] - offset) / scale).astype(np.float32)  # only the drawn points (a scan's millions are not)
    first = k if len(sel) > k else ordered
    # Once FPS has covered every distinct position it repeats index 0; the remaining points are
    # then duplicates, so trimming the tail keeps every distinct point.
    order = farthest_first_order(x, first)[:k]
    sel = sel[order]
    unit = None if normals is None else unitize(normals[sel]).astype(np.float32)
    return PreparedInput(
        points=np.ascontiguousarray(x[order]),
        offset=offset,
        scale=scale,
        ordered=ordered,
        normals=unit,
    )


def _with_normals(points, normals) -> tuple[np.ndarray, np.ndarray]:
    """Points and normals as float64, shapes checked, with the normals of non-finite points
    dropped (as ``validate_points`` drops those points). A NaN or inf normal becomes zero:
    unknown, so the point is still used but never as a surface point to refine from."""
    try:
        pts = np.asarray(points, dtype=np.float64)
        nrm = np.asarray(normals, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise InputError(f"points or normals are not numeric: {e}") from e
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"expected an (M, 3) array of points, got shape {pts.shape}")
    if nrm.shape != pts.shape:
        raise InputError(f"expected normals of shape {pts.shape} to match the points, got {nrm.shape}")
    nrm = np.where(nonfinite_rows(nrm)[:, None], 0.0, nrm)
    return pts, nrm[~nonfinite_rows(pts)]


def canonical_faces(faces: np.ndarray) -> np.ndarray:
    """Triangles ``(F, 3)`` int64, each rotated to start at its smallest index (winding kept),
    sorted by rows."""
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    f = np.take_along_axis(f, (f.argmin(1)[:, None] + np.arange(3)) % 3, axis=1)
    if len(f) and 0 <= f.min() and f.max() < 1 << 21:  # the three indices as one key: 4 times faster than lexsort
        return f[np.argsort((f[:, 0] << 42) | (f[:, 1] << 21) | f[:, 2], kind="stable")]
    return f[np.lexsort(f.T[::-1])]


def sample_surface(
    vertices: np.ndarray, faces: np.ndarray, count: int, *, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Area-weighted random samples ``(count, 3)`` on a triangle mesh's surface (trimesh), and
    the unit normals ``(count, 3)`` of the faces they lie on (outward for a mesh wound
    counter-clockwise seen from outside, as Blender and most formats do).

    The samples do not depend on the order of the faces or on which corner each face lists
    first (Blender, for one, triangulates n-gons in a different order from run to run): faces
    are put in a canonical order before sampling. Faces wound against most of their connected
    patch are turned first (``face_orientation.orient_faces``, with a warning that counts them),
    so that the normals agree. Where closed parts overlap, the samples inside another part are
    left out (``inner_surfaces``): the surface is that of their union, so fewer than ``count``
    may come back.
    """
    import trimesh

    from .face_orientation import orient_faces, seam_joins
    from .inner_surfaces import face_parts, inner_samples, part_kinds

    v = np.asarray(vertices, dtype=np.float64)
    require_finite(v, "vertices")
    f = canonical_faces(faces)
    seams = seam_joins(v, f)  # the faces' winding and parts are read across the mesh's UV seams
    joined = seams[f]
    at, turned = orient_faces(v, joined)
    if turned:
        warnings.warn(
            f"{turned} of {len(f)} faces are wound against their neighbours (their normals point inwards); "
            "they were turned to match for the skeleton (the mesh is not changed)",
            stacklevel=2,
        )
        turn = (at != joined).any(1)
        f[turn] = f[turn][:, ::-1]
        f = canonical_faces(f)  # in the order the same mesh wound consistently has
        joined = seams[f]  # the same joins: turning faces leaves the open edges as they are
    mesh = trimesh.Trimesh(v, f, process=False)
    if mesh.area <= 0:
        raise InputError("the mesh's faces have zero area")
    sample = trimesh.sample.sample_surface(mesh, count, seed=seed)
    points, face = np.asarray(sample[0]), np.asarray(sample[1])
    normals = np.asarray(mesh.face_normals)[face]
    part = face_parts(v, joined)
    if part.max(initial=0) > 0:  # closed parts may overlap: their surfaces inside each other are inside the solid
        outer = ~inner_samples(points, normals, part[face], part_kinds(v, joined, part), float(mesh.area))
        points, normals = points[outer], normals[outer]
    return points, normals
