"""The envelope's own radii, fitted to the input's surface (``envelope_radii``).

The skeleton's spheres are maximal inscribed balls: where a part's section is not round (a thigh,
a torso, a hand) the round cones between them keep only the section's inscribed disc, and the
envelope loses up to half of such a part. The envelope is a product of its own, so each sphere
gets an *envelope radius*. Each surface point is read as a distance ``d`` from the skeleton: from
the center of the interpolated sphere that touches the point's nearest place on the envelope. For
a section at distances ``d(θ)`` around an axis and a circle of radius ``R``, growing ``R`` gains
area inside the section in the directions where ``d > R`` and adds area outside it where
``d < R``; with the outside counted a little heavier than the inside, the best ``R`` is a quantile
of ``d`` over the directions just under the median (``QUANTILE``). Each sphere takes that quantile
of its points' ratios ``d / r`` (each point weighted by its interpolation weight of the sphere
over ``d``: area-uniform samples stand for an angle ``1 / d`` around an axis), clipped to
``[MIN_GROWTH, MAX_GROWTH]``: a sphere that reaches past the surface shrinks a little, and none
grows into a blob.

A point is measured only to the primitives that hold its nearest sphere. What a foot on a
primitive needs (its tangent planes' normals and barycentric gradients, its cones' axes and
slopes) is tabled once per primitive and repeated over the primitive's candidate points, and the
work runs on one component a row at a time, so a call costs a few milliseconds at the engine's
2000 points.
"""

from __future__ import annotations

import numpy as np

from ..skeleton.skeletal_mesh import SkeletalMesh
from .primitives import primitive_spheres, safe_radii

MAX_GROWTH = 1.4  # an envelope radius is at most this many times its sphere's radius
MIN_GROWTH = 0.95  # and at least this many: a sphere that reaches past the surface shrinks a little
QUANTILE = 0.45  # of the distance over the directions around the skeleton, a little under the median
NEAREST_SPHERES = 8  # candidate spheres per surface point, by center distance

__all__ = ["MAX_GROWTH", "MIN_GROWTH", "QUANTILE", "envelope_radii"]


PAIRS = ((0, 1), (1, 2), (2, 0))  # a primitive's sphere pairs, each the axis of a round cone
# Rows of a primitive's table (``_primitive_table``), columns by primitive:
SPHERES = slice(0, 12)  # its spheres' centers (x, y, z of the first, second, third), then radii
PLANES = slice(12, 36)  # per side of its tangent planes, ``PLANE`` rows
PLANE = 12  # unit normal (3) and offset along it, then the foot's last two barycentric weights in
# the tangent triangle as affine functions of the point (gradient (3), offset; twice)
CONES = slice(36, 54)  # per sphere pair (``PAIRS``), ``CONE`` rows
CONE = 6  # unit axis (3), the slope's sine and cosine, the axial length of the cone's side L k
SIDES = slice(54, 57)  # per sphere pair, L k kept above 0
NESTED = slice(57, 60)  # per sphere pair, 1 where one sphere holds the other (2 where the second is the larger)
ROWS = 60


def _primitive_table(c: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What a point's foot on each primitive needs, for sphere triples (centers ``(P, 3, 3)``, radii
    ``(P, 3)``): a table ``(ROWS, P)`` (rows ``SPHERES``, ``PLANES``, ``CONES``, ``SIDES``, ``NESTED``) and whether its
    tangent planes exist ``(P,)`` (``distance.tangent_planes``)."""
    from .distance import tangent_planes

    table = np.empty((ROWS, len(c)))
    table[0:9] = c.reshape(-1, 9).T
    table[9:12] = r.T
    normals, tangent, ok = tangent_planes(c, r)  # (P, 2, 3), (P, 2, 3, 3): both sides at once
    e1, e2 = tangent[:, :, 1] - tangent[:, :, 0], tangent[:, :, 2] - tangent[:, :, 0]
    d11, d12, d22 = (e1 * e1).sum(-1), (e1 * e2).sum(-1), (e2 * e2).sum(-1)
    det = np.maximum(d11 * d22 - d12 * d12, 1e-30)
    offset = (normals * c[:, None, 0]).sum(-1) + r[:, None, 0]
    # The foot differs from the point along the normal only, which is orthogonal to the triangle's
    # edges e1, e2: its weights b1, b2 solve their Gram system against (q - t0)·e1 and (q - t0)·e2,
    # both affine in the point q.
    g1 = (d22[..., None] * e1 - d12[..., None] * e2) / det[..., None]
    g2 = (d11[..., None] * e2 - d12[..., None] * e1) / det[..., None]
    t0 = tangent[:, :, 0]
    planes = np.concatenate(
        [normals, offset[..., None], g1, -(g1 * t0).sum(-1, keepdims=True), g2, -(g2 * t0).sum(-1, keepdims=True)], -1
    )
    table[PLANES] = planes.transpose(1, 2, 0).reshape(2 * PLANE, -1)
    first, second = np.array(PAIRS).T
    c1, c2, r1, r2 = c[:, first], c[:, second], r[:, first], r[:, second]  # (P, 3 pairs, ...)
    d = c2 - c1
    length = np.linalg.norm(d, axis=-1)
    s = (r1 - r2) / np.maximum(length, 1e-20)
    k = np.sqrt(np.maximum(1 - s * s, 0.0))
    nested = np.where(np.abs(r1 - r2) >= length, np.where(r2 > r1, 2.0, 1.0), 0.0)
    lk = length * k
    cones = np.concatenate([d / np.maximum(length, 1e-20)[..., None], np.stack([s, k, lk], -1)], -1)
    table[CONES] = cones.transpose(1, 2, 0).reshape(3 * CONE, -1)
    table[SIDES], table[NESTED] = np.maximum(lk, 1e-20).T, nested.T
    return table, ok


def _plane_feet(
    q: list[np.ndarray], table: np.ndarray, counts: np.ndarray, r: list[np.ndarray], ok: np.ndarray
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Signed distances ``(K,)`` from points (components ``(K,)``) to each of the two tangent planes
    of their slabs where the foot lies in the tangent triangle (``inf`` elsewhere, and on the second
    side where the first is as near), and the foot's last two barycentric weights ``(K,)`` on each
    side. ``table``: the primitives' ``PLANES`` rows ``(2 PLANE, P)``, ``counts`` ``(P,)`` how many
    rows each has (they come by primitive); ``r`` the radii ``(K,)`` of the three spheres, ``ok``
    ``(K,)`` where the planes exist. The work stays in arrays of one value a row (small enough for
    the allocator to reuse, not map afresh)."""
    qx, qy, qz = q
    dist: list[np.ndarray] = []
    bary: list[np.ndarray] = []
    for side in (0, 1):
        nx, ny, nz, h, ax, ay, az, a0, bx, by, bz, b0 = (
            np.repeat(row, counts) for row in table[side * PLANE : (side + 1) * PLANE]
        )
        val = qx * nx + qy * ny + qz * nz - h
        b1, b2 = qx * ax + qy * ay + qz * az + a0, qx * bx + qy * by + qz * bz + b0
        b0 = 1 - b1 - b2
        valid = ok & (b0 >= 0) & (b1 >= 0) & (b2 >= 0) & (val + (b0 * r[0] + b1 * r[1] + b2 * r[2]) >= 0)
        if side:
            valid &= val < dist[0]
        dist.append(np.where(valid, val, np.inf))
        bary += [b1, b2]
    return dist, bary


def _cone_feet(
    w: list[np.ndarray],
    ww: np.ndarray,
    to1: np.ndarray,
    to2: np.ndarray,
    r1: np.ndarray,
    table: np.ndarray,
    counts: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance ``(K,)`` from points to round cones (the primitives' ``CONE`` rows ``(6, P)``
    of one pair, ``counts`` ``(P,)`` rows each, by primitive) and the foot's axial position ``u``
    ``(K,)``, from each point's offset ``w`` (components ``(K,)``) from the first
    center, its square ``ww``, its distances ``to1``, ``to2`` from the two spheres and the first
    radius ``r1`` ``(K,)``. ``t = u / (L k)`` clipped to [0, 1] is the parameter of the sphere
    ``(1 - t) s1 + t s2`` whose surface holds the nearest point. In the plane of the axis, the
    tangent line touches sphere 1 at ``r1 (s, k)``, sphere 2 at ``(L, 0) + r2 (s, k)``. Where one
    sphere holds the other, the caller takes that sphere's distance instead."""
    ax, ay, az, s, k, lk = (np.repeat(row, counts) for row in table)
    x = w[0] * ax + w[1] * ay + w[2] * az
    y = np.sqrt(np.maximum(ww - x * x, 0.0))
    u = x * k - y * s
    dist = np.where(u < 0, to1, np.where(u > lk, to2, x * s + y * k - r1))
    return dist, u


def _nearest_feet(
    q: np.ndarray,
    point: np.ndarray,
    cand: np.ndarray,
    table: np.ndarray,
    ok: np.ndarray,
    faces: int,
    starts: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The nearest candidate primitive of each point and where on it the point's foot lies.

    Args:
        q: points ``(M, 3)``; ``point``, ``cand``: the candidate pairs ``(K,)`` (point index, sorted,
            every point at least once; primitive index); ``starts``: each point's first position ``(M,)``.
        table, ok: the primitives' ``_primitive_table``; ``faces``: how many primitives come first
            that are faces (the others have no tangent planes).

    Returns:
        The picked candidate ``(M,)`` (a position in ``cand``): the one of least signed distance
        to its hull (the first of equals), and the interpolation weights ``(M, 3)`` over its three
        spheres of the sphere whose surface holds the point's nearest place on it (zeros where no
        distance is finite). Each hull's distance is the least of its two tangent planes' (where
        the foot lies in the tangent triangle) and its three round cones' (``PAIRS``), in that order.
    """
    # The candidates by primitive: each primitive's columns of the table repeat over its rows.
    order = np.argsort(cand.astype(np.int16) if table.shape[1] < 2**15 else cand, kind="stable")
    counts = np.bincount(cand, minlength=table.shape[1])
    by_prim = point.take(order)
    qp = [np.ascontiguousarray(x).take(by_prim) for x in q.T]
    c = [np.repeat(row, counts) for row in table[SPHERES]]
    r = c[9:12]
    dv = [[qp[x] - c[3 * i + x] for x in range(3)] for i in range(3)]  # offsets from the three centers
    ww = [d[0] * d[0] + d[1] * d[1] + d[2] * d[2] for d in dv]  # their squares
    gap = [np.sqrt(ww[i]) - r[i] for i in range(3)]
    on_face = int(counts[:faces].sum())  # the faces' rows come first
    on_faces = np.where(np.arange(len(counts)) < faces, counts, 0)
    head = slice(0, on_face)
    planes, bary = _plane_feet(
        [x[head] for x in qp], table[PLANES], on_faces, [x[head] for x in r], np.repeat(ok, on_faces)
    )
    cones, axial = [], []
    for i, (a, b) in enumerate(PAIRS):
        d, u = _cone_feet(dv[a], ww[a], gap[a], gap[b], r[a], table[CONES][i * CONE : (i + 1) * CONE], counts)
        cones.append(d)
        axial.append(u)
    nests = table[NESTED]
    held = np.flatnonzero(np.repeat(nests.any(0), counts))  # rows of primitives with a sphere in another
    if len(held):
        nest = nests[:, cand.take(order.take(held))]
        for i, (a, b) in enumerate(PAIRS):
            inner = np.where(nest[i] == 2, gap[b][held], gap[a][held])
            cones[i][held] = np.where(nest[i] == 0, cones[i][held], inner)
    nearest = np.minimum(np.minimum(cones[0], cones[1]), cones[2])
    nearest[head] = np.minimum(nearest[head], np.minimum(planes[0], planes[1]))
    if np.isnan(nearest).any():
        for d in planes + cones:
            d[np.isnan(d)] = np.inf
        nearest = np.minimum(np.minimum(cones[0], cones[1]), cones[2])
        nearest[head] = np.minimum(nearest[head], np.minimum(planes[0], planes[1]))
    by_point = np.empty(len(point))
    by_point[order] = nearest
    pmin = np.minimum.reduceat(by_point, starts)
    hits = np.flatnonzero(by_point == pmin[point])
    pick = hits[np.searchsorted(point[hits], np.arange(len(q)))]
    row = np.empty(len(point), np.int64)
    row[order] = np.arange(len(point))
    row = row[pick]  # the picked candidates' rows by primitive
    face_row = np.minimum(row, max(on_face - 1, 0))
    planar = [
        np.where(row < on_face, d.take(face_row), np.inf) if on_face else np.full(len(row), np.inf) for d in planes
    ]
    code = np.stack(planar + [d.take(row) for d in cones]).argmin(0)
    weights = np.zeros((len(q), 3))
    for side in (0, 1):
        on = np.flatnonzero(code == side)
        if len(on):
            b1, b2 = bary[2 * side].take(row[on]), bary[2 * side + 1].take(row[on])
            weights[on, 0], weights[on, 1], weights[on, 2] = 1 - b1 - b2, b1, b2
    for i, (a, b) in enumerate(PAIRS):
        on = np.flatnonzero(code == 2 + i)
        if len(on):
            prim = cand.take(pick[on])
            nest = table[NESTED][i].take(prim)
            t = np.clip(axial[i][row[on]] / table[SIDES][i].take(prim), 0.0, 1.0)
            t = np.where(nest == 0, t, (nest == 2).astype(np.float64))
            weights[on, a], weights[on, b] = 1 - t, t
    weights[~np.isfinite(pmin)] = 0.0
    return pick, weights


def envelope_radii(skel: SkeletalMesh, points: np.ndarray) -> np.ndarray:
    """The envelope's radius ``(N,)`` float32 of each skeletal sphere, fitted to surface samples.

    Args:
        skel: the skeletal mesh (its spheres maximal inscribed balls of the surface), any units.
        points: surface samples ``(M, 3)`` in the skeletal mesh's frame and units, about uniform
            over the area (a mesh's area-weighted samples, a scan's points).

    Each point is measured to the primitives (sphere, cone, slab) of the sphere whose surface is
    nearest to it among its ``NEAREST_SPHERES`` nearest centers; on the nearest primitive, the
    interpolated sphere touching the nearest point gives the ratio ``d / r`` of the point's
    distance from its center to its radius. Each sphere's radius is scaled by the weighted
    ``QUANTILE`` of the ratios of its points (weight: the point's interpolation weight of the
    sphere over ``d``), clipped to ``[MIN_GROWTH, MAX_GROWTH]`` (see the module docstring);
    spheres that no point reaches keep their radius. Zero or tiny radii are first raised as the
    envelope raises them (``primitives.safe_radii``).

    Points that are not finite are left out; without points or spheres the radii come back as
    raised. Raises nothing for such input. Cost: about ``M`` times the number of primitives around
    a sphere (a few milliseconds for the engine's 2000 points and ~130 spheres).
    """
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

    radii, _ = safe_radii(skel)
    q = np.asarray(points, np.float64).reshape(-1, 3)
    if not np.isfinite(q).all():
        q = q[np.isfinite(q).all(1)]
    n = skel.num_vertices
    if not len(q) or not n:
        return radii.astype(np.float32)
    centers = skel.centers.astype(np.float64)
    k = min(NEAREST_SPHERES, n)
    _, near = cKDTree(centers).query(q, k=k)
    near = np.ascontiguousarray(np.reshape(near, (len(q), k)).T)  # (k, M), nearest first
    qt, ct = np.ascontiguousarray(q.T), np.ascontiguousarray(centers.T)
    dx, dy, dz = (qt[i] - ct[i].take(near) for i in range(3))
    gap = np.sqrt(dx * dx + dy * dy + dz * dz) - radii.take(near)
    sphere = near[gap.argmin(0), np.arange(len(q))]
    # Candidate primitives: those holding each point's nearest sphere (CSR by sphere).
    prims = primitive_spheres(skel)
    holder = np.repeat(np.arange(len(prims)), 3)
    member = prims.ravel()
    distinct = np.ones(len(member), bool)
    distinct.reshape(-1, 3)[:, 1] = prims[:, 1] != prims[:, 0]
    distinct.reshape(-1, 3)[:, 2] = (prims[:, 2] != prims[:, 0]) & (prims[:, 2] != prims[:, 1])
    holder, member = holder[distinct], member[distinct]
    order = np.argsort(member, kind="stable")
    start = np.searchsorted(member[order], np.arange(n + 1))
    count = np.diff(start)[sphere]
    point = np.repeat(np.arange(len(q)), count)
    pos = np.arange(len(point)) - np.repeat(np.cumsum(count) - count, count) + np.repeat(start[sphere], count)
    cand = holder[order[pos]]
    table, ok = _primitive_table(centers[prims], radii[prims])
    pick, w = _nearest_feet(q, point, cand, table, ok, len(skel.faces), np.cumsum(count) - count)
    trip = prims.take(cand.take(pick), axis=0)  # (M, 3) the picked primitives' spheres
    w0, w1, w2 = np.ascontiguousarray(w.T)
    t0, t1, t2 = trip.T
    foot = [w0 * ct[i].take(t0) + w1 * ct[i].take(t1) + w2 * ct[i].take(t2) for i in range(3)]
    dx, dy, dz = (qt[i] - foot[i] for i in range(3))
    rho = np.sqrt(dx * dx + dy * dy + dz * dz)
    ratio = rho / np.maximum(w0 * radii.take(t0) + w1 * radii.take(t1) + w2 * radii.take(t2), 1e-20)
    # Per sphere: the weighted quantile of its points' ratios.
    owner = trip.ravel()
    value = np.repeat(ratio, 3)
    weight = (w / np.maximum(rho, 1e-20)[:, None]).ravel()
    keep = weight > 0
    owner, value, weight = owner[keep], value[keep], weight[keep]
    order = np.argsort(value)  # by sphere, then value: equal pairs come from coincident points only
    order = order[np.argsort(owner.astype(np.int16 if n < 2**15 else np.int64).take(order), kind="stable")]
    owner, value, cum = owner[order], value[order], np.cumsum(weight[order])
    start = np.searchsorted(owner, np.arange(n))
    end = np.searchsorted(owner, np.arange(n), side="right")
    before = np.where(start > 0, cum[np.maximum(start - 1, 0)], 0.0)
    total = np.where(end > start, cum[np.maximum(end - 1, 0)] - before, 0.0)
    at = np.searchsorted(cum, before + QUANTILE * total, side="left")
    at = np.clip(at, start, np.maximum(end - 1, start))
    growth = np.where(end > start, value[np.minimum(at, len(value) - 1)], 1.0)
    return (radii * np.clip(growth, MIN_GROWTH, MAX_GROWTH)).astype(np.float32)
