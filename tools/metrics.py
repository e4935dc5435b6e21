"""Yardsticks for a skeletal mesh: the Point2Skeleton authors' reconstruction protocol, the
defects a user sees (pieces, isolated spheres, crossing triangles, spheres that poke out, radii
against the inscribed ball) and normal orientation agreement.

Every function takes plain arrays (or anything with ``centers``, ``radii``, ``edges`` and
``faces`` like ``SkeletalMesh``) and is bpy-free; distances are in the input's units.

The authors' protocol (their answers on the clinplayer/Point2Skeleton tracker, threads 16, 17 and
28; their ``DistFunc.py`` and
``MeshUtil.rand_sample_points_on_skeleton_mesh``): densely sample spheres on the skeletal mesh
(centers and radii interpolated over its triangles and curve edges), then

- point-to-sphere: for each input point, ``| |p - c| - r |`` for the sample sphere with the
  nearest center ``c``;
- sphere-to-point: for each sample sphere, ``| |c - p| - r |`` for the input point ``p`` nearest
  its center;

CD-Recon is the sum of the two means (``1/M P2S + 1/N S2P``), HD-Recon the larger of the two
maxima. The authors' sampler leaves isolated spheres out (they lie on no triangle or edge); here
every skeleton vertex is added to the samples, so a loose sphere counts like any other part.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

RECON_SAMPLES = 10000  # dense sample spheres, as the authors' test script draws
POKE_TOLERANCE = 0.02  # a sphere pokes out when it passes the surface by this much (x diagonal)


class Skeleton(Protocol):
    centers: np.ndarray
    radii: np.ndarray
    edges: np.ndarray
    faces: np.ndarray


# --------------------------------------------------------------------------- sampling


def sample_skeletal_mesh(skel: Skeleton, count: int = RECON_SAMPLES, seed: int = 0) -> np.ndarray:
    """Dense sample spheres ``(count + N, 4)`` (x, y, z, r) of a skeletal mesh with N vertices.

    As the authors share ``count`` out: triangles get a share in proportion to their total area
    and curve edges in proportion to ``sum(length^2 / 2)``; a triangle is picked by area (an
    edge by ``length^2``) and a point drawn uniformly on it, center and radius interpolated
    linearly. Every vertex is appended, so isolated spheres are part of the sample.
    """
    c = np.asarray(skel.centers, np.float64).reshape(-1, 3)
    r = np.asarray(skel.radii, np.float64).reshape(-1)
    edges = np.asarray(skel.edges, np.int64).reshape(-1, 2)
    faces = np.asarray(skel.faces, np.int64).reshape(-1, 3)
    xyzr = np.hstack([c, r[:, None]])
    rng = np.random.default_rng(seed)
    areas = 0.5 * np.linalg.norm(np.cross(c[faces[:, 1]] - c[faces[:, 0]], c[faces[:, 2]] - c[faces[:, 0]]), axis=1)
    sq = 0.5 * ((c[edges[:, 1]] - c[edges[:, 0]]) ** 2).sum(1)
    total = areas.sum() + sq.sum()
    out = [xyzr]
    if total > 0:
        n_f = int(np.rint(count * areas.sum() / total))
        n_e = count - n_f
        if n_f:
            pick = rng.choice(len(faces), n_f, p=areas / areas.sum())
            u, v = rng.random((2, n_f))
            flip = u + v > 1
            u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
            a, b, cc = (xyzr[faces[pick, k]] for k in range(3))
            out.append(a + u[:, None] * (b - a) + v[:, None] * (cc - a))
        if n_e:
            pick = rng.choice(len(edges), n_e, p=sq / sq.sum())
            t = rng.random(n_e)[:, None]
            out.append((1 - t) * xyzr[edges[pick, 0]] + t * xyzr[edges[pick, 1]])
    return np.vstack(out)


# --------------------------------------------------------------------------- reconstruction


def sphere_recon(points: np.ndarray, spheres: np.ndarray) -> tuple[float, float]:
    """CD and HD of the authors' protocol between points ``(M, 3)`` and sample spheres ``(K, 4)``:
    ``(mean P2S + mean S2P, max(max P2S, max S2P))``."""
    p = np.asarray(points, np.float64).reshape(-1, 3)
    s = np.asarray(spheres, np.float64).reshape(-1, 4)
    d, i = cKDTree(s[:, :3]).query(p)
    p2s = np.abs(d - s[i, 3])
    d, _ = cKDTree(p).query(s[:, :3])
    s2p = np.abs(d - s[:, 3])
    return float(p2s.mean() + s2p.mean()), float(max(p2s.max(), s2p.max()))


def authors_recon(
    points: np.ndarray, skel: Skeleton, samples: int = RECON_SAMPLES, seed: int = 0
) -> tuple[float, float]:
    """CD-Recon and HD-Recon by the Point2Skeleton authors' protocol (module docstring): input
    points ``(M, 3)`` against ``samples`` dense spheres of ``skel`` plus all its vertices."""
    return sphere_recon(points, sample_skeletal_mesh(skel, samples, seed))


def chamfer_sum_hausdorff(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """The authors' point-set CD (sum of the two mean nearest distances) and HD (larger maximum)
    between ``(A, 3)`` and ``(B, 3)``; used for CD-MAT / HD-MAT."""
    ab, _ = cKDTree(b).query(a)
    ba, _ = cKDTree(a).query(b)
    return float(ab.mean() + ba.mean()), float(max(ab.max(), ba.max()))


# --------------------------------------------------------------------------- structure


def links(skel: Skeleton) -> np.ndarray:
    """Unique undirected links ``(L, 2)`` (i < j): curve edges and the edges of triangles."""
    e = np.asarray(skel.edges, np.int64).reshape(-1, 2)
    f = np.asarray(skel.faces, np.int64).reshape(-1, 3)
    all_ = np.vstack([e, f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    return np.unique(np.sort(all_, axis=1), axis=0)


def pieces(skel: Skeleton) -> tuple[int, int]:
    """``(connected pieces, isolated spheres)`` of the skeletal mesh's graph (curve edges and
    triangle edges); an isolated sphere (no link) is a piece of its own."""
    n = len(np.asarray(skel.centers).reshape(-1, 3))
    if n == 0:
        return 0, 0
    lk = links(skel)
    graph = coo_matrix((np.ones(len(lk)), (lk[:, 0], lk[:, 1])), shape=(n, n))
    count, _ = connected_components(graph, directed=False)
    linked = np.zeros(n, bool)
    linked[lk.ravel()] = True
    return int(count), int((~linked).sum())


def scatter(points: np.ndarray, share: float, diagonal: float, seed: int = 0) -> np.ndarray:
    """``points`` ``(M, 3)`` scattered as a scan's: Gaussian noise of ``share`` times ``diagonal``
    (the shape's bounding-box diagonal), seeded; ``points`` themselves where ``share`` is 0."""
    if not share:
        return points
    return points + np.random.default_rng(seed).normal(scale=share * diagonal, size=np.shape(points))


def floaters(points: np.ndarray, count: int, seed: int = 0) -> np.ndarray:
    """``points`` ``(M, 3)`` and ``count`` floaters, as a scan's stray returns: uniform in the box
    three times the points' bounding box about its center, seeded (some land near the surface,
    where no test can tell them from it); ``points`` themselves where ``count`` is 0."""
    if not count:
        return points
    lo, hi = points.min(0), points.max(0)
    u = np.random.default_rng(seed).uniform(-1.5, 1.5, size=(count, 3))
    return np.vstack([points, (lo + hi) / 2 + u * (hi - lo)])


def flip_faces(mesh: trimesh.Trimesh, share: float, seed: int = 0) -> trimesh.Trimesh:
    """``mesh`` with a random ``share`` of its faces wound the other way (their normals inwards,
    as an export can leave them), seeded; ``mesh`` itself where ``share`` is 0."""
    if not share:
        return mesh
    faces = np.array(mesh.faces)
    flipped = np.random.default_rng(seed).random(len(faces)) < share
    faces[flipped] = faces[flipped][:, ::-1]
    return trimesh.Trimesh(mesh.vertices, faces, process=False)


SCAN_EDGE = 0.02  # share of the diagonal: a scanned mesh's longest edge (bumpy() subdivides to it)


def bumpy(mesh: trimesh.Trimesh, share: float, diagonal: float, seed: int = 0) -> trimesh.Trimesh:
    """``mesh`` as a scan's mesh: subdivided to edges of at most ``SCAN_EDGE`` times ``diagonal``,
    each vertex moved along its normal by Gaussian noise of ``share`` times ``diagonal``, seeded
    (the facets then tilt by about the noise over their size); ``mesh`` itself where ``share``
    is 0."""
    if not share:
        return mesh
    fine = mesh.subdivide_to_size(SCAN_EDGE * diagonal)
    shift = np.random.default_rng(seed).normal(scale=share * diagonal, size=(len(fine.vertices), 1))
    return trimesh.Trimesh(fine.vertices + fine.vertex_normals * shift, fine.faces)


def free_ends(skel: Skeleton) -> int:
    """Spheres with exactly one link (curve edge or triangle side): the ends of the curves. A
    capsule has 2, a character about one per limb, ear and tail; hairs along a spine add more."""
    n = len(np.asarray(skel.centers).reshape(-1, 3))
    return int((np.bincount(links(skel).ravel(), minlength=n) == 1).sum())


def curve_share(skel: Skeleton) -> float:
    """Share of the links that are curve edges (1.0: all curves, 0.0: all sheet; 0.0 with no links)."""
    e = np.unique(np.sort(np.asarray(skel.edges, np.int64).reshape(-1, 2), axis=1), axis=0)
    total = len(links(skel))
    return float(len(e) / total) if total else 0.0


def sheet_holes(skel: Skeleton) -> int:
    """Holes in the sheets: the loops of triangle sides that no triangles fill, the first Betti
    number of the complex of the faces alone (their corners, sides and triangles), ``b1 = (E - V
    + C) - rank(boundary of the faces)``. A triangulated disc has none, a disc with a hole
    bounded by triangles one; a sheet's outer rim is never counted, nor are loops of curve edges
    (a table's frame). A true hole of the shape's medial sheet (a mug's cylinder, an opening in
    a chair's back) counts too, so compare the same shapes before and after."""
    f = np.asarray(skel.faces, np.int64).reshape(-1, 3)
    sides = np.unique(np.sort(np.vstack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1), axis=0)
    return _loops(len(np.asarray(skel.centers).reshape(-1, 3)), sides, f)[0]


def loops(skel: Skeleton) -> tuple[int, int]:
    """``(open, all)``: the independent loops of the links (curve edges and triangle sides),
    ``E - V + C``, and of those the ones that no triangles fill, the first Betti number of the
    whole skeletal mesh, ``b1 = (E - V + C) - rank(boundary of the faces)``. Besides
    ``sheet_holes`` the open ones count a hole whose border is partly a curve edge (a sliver
    between two close spheres of a sheet), a sheet left as a net of curves, and the true loops
    of the shape (a mug's handle, a table's frame)."""
    return _loops(len(np.asarray(skel.centers).reshape(-1, 3)), links(skel), np.asarray(skel.faces, np.int64))


def _loops(n: int, lk: np.ndarray, faces: np.ndarray) -> tuple[int, int]:
    """``(open, all)`` loops (``loops``) of the graph of ``n`` nodes and unique sorted links ``lk``
    ``(L, 2)``, the ``faces`` ``(F, 3)`` filling some (their sides among the links)."""
    f = np.sort(faces.reshape(-1, 3), axis=1)
    if n == 0 or len(lk) == 0:
        return 0, 0
    graph = coo_matrix((np.ones(len(lk)), (lk[:, 0], lk[:, 1])), shape=(n, n))
    cycles = int(len(lk) - n + connected_components(graph, directed=False)[0])
    rank = 0
    if len(f):
        sides = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [0, 2]]])
        row = np.searchsorted(lk[:, 0] * n + lk[:, 1], sides[:, 0] * n + sides[:, 1])
        boundary = np.zeros((len(lk), len(f)))
        boundary[row, np.tile(np.arange(len(f)), 3)] = np.repeat([1.0, 1.0, -1.0], len(f))
        rank = int(np.linalg.matrix_rank(boundary))
    return cycles - rank, cycles


def open_loops(skel: Skeleton) -> int:
    """Loops of links that no triangles fill (``loops``)."""
    return loops(skel)[0]


def unfilled_share(skel: Skeleton) -> float:
    """Share of the independent loops of the links that no triangles fill (``loops``): 0 for a
    sheet without holes, 1 for a sheet left as a net of curves; 0 without loops."""
    open_, total = loops(skel)
    return float(open_ / total) if total else 0.0


def folded_pairs(centers: np.ndarray, faces: np.ndarray, max_degrees: float = 60.0) -> int:
    """Pairs of triangles that share a side and lie folded onto each other: the angle between
    them about that side (180 degrees: flat, continuing the sheet) below ``max_degrees``, so one
    covers part of the other (a doubled sheet, which the crossing test does not see)."""
    c = np.asarray(centers, np.float64).reshape(-1, 3)
    f = np.sort(np.asarray(faces, np.int64).reshape(-1, 3), axis=1)
    if len(f) < 2:
        return 0
    sides = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [0, 2]]])
    third = np.concatenate([f[:, 2], f[:, 0], f[:, 1]])
    order = np.lexsort((sides[:, 1], sides[:, 0]))
    sides, third = sides[order], third[order]
    i, j = np.nonzero(np.triu((sides[:, None] == sides[None]).all(-1), 1))
    a, b = sides[i, 0], sides[i, 1]
    axis = c[b] - c[a]
    axis /= np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-30)

    def across(x):
        v = c[x] - c[a]
        v -= (v * axis).sum(1, keepdims=True) * axis
        return v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-30)

    return int(((across(third[i]) * across(third[j])).sum(1) > np.cos(np.radians(max_degrees))).sum())


def _segment_hits_triangle(p0, p1, a, b, c, tol: float = 1e-7) -> np.ndarray:
    """``(P,)`` True where segment ``p0``-``p1`` crosses triangle ``a, b, c`` (all ``(P, 3)``)
    at a point strictly inside both (Moller-Trumbore; parallel segments never hit)."""
    d, e1, e2 = p1 - p0, b - a, c - a
    h = np.cross(d, e2)
    det = (e1 * h).sum(-1)
    scale = np.linalg.norm(d, axis=-1) * np.linalg.norm(e1, axis=-1) * np.linalg.norm(e2, axis=-1)
    ok = np.abs(det) > 1e-9 * np.maximum(scale, 1e-300)
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = p0 - a
    u = (s * h).sum(-1) * inv
    q = np.cross(s, e1)
    v = (d * q).sum(-1) * inv
    t = (e2 * q).sum(-1) * inv
    return ok & (u > tol) & (v > tol) & (u + v < 1 - tol) & (t > tol) & (t < 1 - tol)


def _coplanar_overlap(ta: np.ndarray, tb: np.ndarray, normal: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    """``(P,)`` True where coplanar triangles ``(P, 3, 3)`` overlap in area: two edges cross
    strictly, or a vertex of one lies strictly inside the other."""
    axis = np.abs(normal).argmax(-1)
    keep = np.array([[1, 2], [0, 2], [0, 1]])[axis]  # drop the dominant axis
    a2 = np.take_along_axis(ta, keep[:, None, :], 2)
    b2 = np.take_along_axis(tb, keep[:, None, :], 2)

    def orient(p, q, r):
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])

    span = np.abs(np.concatenate([a2, b2], 1)).max((1, 2))[:, None] + 1e-300
    eps = tol * span**2
    hit = np.zeros(len(ta), bool)
    for i in range(3):
        p, q = a2[:, i], a2[:, (i + 1) % 3]
        for j in range(3):
            r, s = b2[:, j], b2[:, (j + 1) % 3]
            o1, o2 = orient(p, q, r)[:, None], orient(p, q, s)[:, None]
            o3, o4 = orient(r, s, p)[:, None], orient(r, s, q)[:, None]
            hit |= ((o1 * o2 < -(eps**2)) & (o3 * o4 < -(eps**2)))[:, 0]

    def strictly_inside(pt, tri):  # pt (P, 2), tri (P, 3, 2)
        o = np.stack([orient(tri[:, k], tri[:, (k + 1) % 3], pt) for k in range(3)], 1)
        return (o > eps).all(1) | (o < -eps).all(1)

    for k in range(3):
        hit |= strictly_inside(a2[:, k], b2) | strictly_inside(b2[:, k], a2)
    return hit


def crossing_triangles(centers: np.ndarray, faces: np.ndarray, chunk: int = 200_000) -> np.ndarray:
    """Pairs ``(K, 2)`` of skeleton triangles that cross: they meet at a point inside both that
    is not a shared vertex. Pairs sharing an edge are adjacent and not tested; pairs sharing one
    vertex are tested away from it. Non-coplanar pairs cross when an edge of one passes through
    the other (strictly); coplanar pairs when they overlap in area.

    centers ``(N, 3)``, faces ``(F, 3)``; vectorized over the pairs whose bounding boxes meet.
    """
    v = np.asarray(centers, np.float64).reshape(-1, 3)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    if len(f) < 2:
        return np.empty((0, 2), np.int64)
    tri = v[f]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(normal, axis=1)
    size = np.ptp(v, axis=0).max() + 1e-300
    good = area2 > 1e-12 * size**2
    lo, hi = tri.min(1), tri.max(1)
    pad = 1e-9 * size
    ii, jj = np.triu_indices(len(f), 1)
    found = []
    for s in range(0, len(ii), chunk):
        i, j = ii[s : s + chunk], jj[s : s + chunk]
        keep = good[i] & good[j] & (lo[i] <= hi[j] + pad).all(1) & (lo[j] <= hi[i] + pad).all(1)
        shared = (f[i][:, :, None] == f[j][:, None, :]).sum((1, 2))
        keep &= shared < 2
        i, j = i[keep], j[keep]
        if not len(i):
            continue
        ta, tb = tri[i], tri[j]
        hit = np.zeros(len(i), bool)
        for k in range(3):
            hit |= _segment_hits_triangle(ta[:, k], ta[:, (k + 1) % 3], tb[:, 0], tb[:, 1], tb[:, 2])
            hit |= _segment_hits_triangle(tb[:, k], tb[:, (k + 1) % 3], ta[:, 0], ta[:, 1], ta[:, 2])
        na = normal[i] / area2[i, None]
        nb = normal[j] / area2[j, None]
        off = np.abs(((tb - ta[:, :1]) * na[:, None]).sum(-1)).max(1)
        coplanar = (np.linalg.norm(np.cross(na, nb), axis=1) < 1e-6) & (off < 1e-7 * size)
        if coplanar.any():
            hit[coplanar] |= _coplanar_overlap(ta[coplanar], tb[coplanar], na[coplanar])
        found.append(np.stack([i[hit], j[hit]], 1))
    return np.vstack(found) if found else np.empty((0, 2), np.int64)


# --------------------------------------------------------------------------- the surface


def cloud_surface_distance(query: np.ndarray, points: np.ndarray, normals: np.ndarray, k: int = 8) -> np.ndarray:
    """Unsigned distance ``(Q,)`` from ``query`` ``(Q, 3)`` to the surface of an oriented cloud.

    Each sample stands for a disc in its tangent plane (radius: the distance to its third
    nearest neighbour, so the discs cover the surface); the distance is the smallest to the
    discs of the ``k`` samples nearest the query. Closer to the true surface than the distance
    to the nearest sample, which overestimates by up to the sample spacing.
    """
    p = np.asarray(points, np.float64).reshape(-1, 3)
    n = np.asarray(normals, np.float64).reshape(-1, 3)
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    tree = cKDTree(p)
    disc = tree.query(p, min(4, len(p)))[0][:, -1]
    _, idx = tree.query(np.asarray(query, np.float64).reshape(-1, 3), min(k, len(p)))
    idx = idx.reshape(len(idx), -1)
    rel = np.asarray(query, np.float64).reshape(-1, 1, 3) - p[idx]
    h = (rel * n[idx]).sum(-1)
    tangential = np.sqrt(np.maximum((rel * rel).sum(-1) - h * h, 0.0))
    return np.sqrt(h * h + np.maximum(tangential - disc[idx], 0.0) ** 2).min(1)


def mesh_surface_distance(query: np.ndarray, vertices: np.ndarray, faces: np.ndarray, chunk: int = 16) -> np.ndarray:
    """Exact unsigned distance ``(Q,)`` from ``query`` ``(Q, 3)`` to a triangle mesh."""
    from point2skeleton_addon.core.geometry.measure import point_triangle_distance

    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    q = np.asarray(query, np.float64).reshape(-1, 3)
    return (
        np.concatenate([point_triangle_distance(q[s : s + chunk], a, b, c).min(1) for s in range(0, len(q), chunk)])
        if len(q)
        else np.zeros(0)
    )


def mesh_winding_number(query: np.ndarray, vertices: np.ndarray, faces: np.ndarray, chunk: int = 64) -> np.ndarray:
    """Generalized winding number ``(Q,)`` of a triangle mesh at ``query`` ``(Q, 3)``: the sum of
    the triangles' signed solid angles over 4 pi (Van Oosterom-Strackee); 1 inside a closed
    outward mesh, 0 outside."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    q = np.asarray(query, np.float64).reshape(-1, 3)
    out = np.empty(len(q))
    for s in range(0, len(q), chunk):
        a, b, c = (v[f[:, k]][None] - q[s : s + chunk, None] for k in range(3))
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        num = (a * np.cross(b, c)).sum(-1)
        den = la * lb * lc + (a * b).sum(-1) * lc + (b * c).sum(-1) * la + (c * a).sum(-1) * lb
        out[s : s + chunk] = 2 * np.arctan2(num, den).sum(1) / (4 * np.pi)
    return out


def sphere_fit(
    centers: np.ndarray, radii: np.ndarray, surface_distance: np.ndarray, inside: np.ndarray, diag: float
) -> dict:
    """Radii against the surface, for spheres ``(N,)`` whose centers lie ``surface_distance``
    ``(N,)`` from the surface, ``inside`` ``(N,)`` bool; ``diag`` the shape's bbox diagonal.

    ``ratio``: median r / d (1.0: maximal inscribed ball; outside centers count too);
    ``poke``: share of spheres that leave the solid by more than 0.02 diag: r - d > 0.02 diag for
    a center inside, r + d > 0.02 diag for one outside; ``inside``: share of centers inside.
    """
    r = np.asarray(radii, np.float64).reshape(-1)
    d = np.asarray(surface_distance, np.float64).reshape(-1)
    ins = np.asarray(inside, bool).reshape(-1)
    if not len(r):
        return {"ratio": float("nan"), "poke": float("nan"), "inside": float("nan")}
    tol = POKE_TOLERANCE * diag
    poke = np.where(ins, r - d > tol, r + d > tol)
    return {
        "ratio": float(np.median(r / np.maximum(d, 1e-12))),
        "poke": float(poke.mean()),
        "inside": float(ins.mean()),
    }


# --------------------------------------------------------------------------- normals


def orientation_agreement(estimated: np.ndarray, reference: np.ndarray) -> float:
    """Share of points whose ``estimated`` normal ``(M, 3)`` points to the same side as the
    ``reference`` normal ``(M, 3)`` (positive dot product); points with a zero reference normal
    are left out."""
    e = np.asarray(estimated, np.float64).reshape(-1, 3)
    ref = np.asarray(reference, np.float64).reshape(-1, 3)
    known = np.linalg.norm(ref, axis=1) > 0
    if not known.any():
        return float("nan")
    return float(((e[known] * ref[known]).sum(1) > 0).mean())
