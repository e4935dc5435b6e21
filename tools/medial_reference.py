"""Reference medial axes for CD-MAT / HD-MAT (the paper's medial-axis metrics), as dense point
samples ``(K, 3)``:

- analytic: a capsule's segment, a torus's circle, a tube's center curve and a box's medial
  surface (all its planar pieces: the mid-rectangle between the two closest faces and the
  45-degree pieces that run from it to the box's edges; a thin plate's is nearly all
  mid-rectangle);
- for any closed mesh (smooth unions, organic shapes): the inner Voronoi poles of dense surface
  samples (Amenta, Choi and Kolluri's power crust), filtered by the angle their Delaunay ball
  subtends (the theta-filter of the "theta-medial axis", Foskey, Lin and Manocha 2003) so that
  the spikes that surface noise and sampling grow near the surface are left out, as the paper
  removes spikes from its reference MATs.

``metrics.chamfer_sum_hausdorff(skeleton_samples, reference)`` is then CD-MAT / HD-MAT.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import Delaunay

POLE_SAMPLES = 20000  # surface samples for the Voronoi poles
POLE_ANGLE = np.radians(90)  # keep poles whose ball sees two of its samples this far apart


def segment(a, b, count: int = 10000) -> np.ndarray:
    """Evenly spaced points ``(count, 3)`` on the segment ``a``-``b`` (a capsule's medial axis)."""
    t = np.linspace(0.0, 1.0, count)[:, None]
    return (1 - t) * np.asarray(a, float) + t * np.asarray(b, float)


def polyline(points, count: int = 10000) -> np.ndarray:
    """Points ``(count, 3)`` evenly spaced by arc length along a polyline ``(P, 3)`` (the
    medial axis of a tube of constant radius around it, while the radius is below its bends')."""
    p = np.asarray(points, float)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    s = np.linspace(0.0, cum[-1], count)
    return np.stack([np.interp(s, cum, p[:, k]) for k in range(3)], 1)


def circle(major: float, count: int = 10000) -> np.ndarray:
    """Points ``(count, 3)`` on the circle of radius ``major`` in the xy plane (a torus's axis)."""
    u = np.linspace(0.0, 2 * np.pi, count, endpoint=False)
    return np.stack([major * np.cos(u), major * np.sin(u), np.zeros_like(u)], 1)


def box_medial_surface(extents, count: int = 10000, seed: int = 0) -> np.ndarray:
    """Uniform samples ``(count, 3)`` of the medial surface of an axis-aligned box centered at
    the origin with side lengths ``extents`` (3,).

    The medial surface is where the nearest face is not unique: on a mid-plane ``x_k = 0``
    where the faces ``+-k`` are nearer than all others, and on the 45-degree planes
    ``h_i - |x_i| = h_j - |x_j|`` (h the half extents) where the faces of ``i`` and ``j`` are.
    Each piece is sampled in a parametrization of uniform density and the samples that break
    the nearest-face condition are rejected.
    """
    h = np.asarray(extents, float) / 2
    rng = np.random.default_rng(seed)
    pieces, areas = [], []
    for k in range(3):  # mid-planes
        i, j = [a for a in range(3) if a != k]
        pieces.append(("mid", k, i, j))
        areas.append(4 * h[i] * h[j])
    for i in range(3):  # 45-degree planes between the faces of i and j, four sign pairs each
        for j in range(i + 1, 3):
            m = 3 - i - j
            for si in (-1, 1):
                for sj in (-1, 1):
                    pieces.append(("diag", i, j, m, si, sj))
                    areas.append(np.sqrt(2) * min(h[i], h[j]) * 2 * h[m])
    areas = np.asarray(areas)
    draw = 8 * count  # rejection leaves a fraction; draw generously, then subsample
    n_each = np.maximum(1, np.round(draw * areas / areas.sum())).astype(int)
    out = []
    for piece, n in zip(pieces, n_each):
        x = np.zeros((n, 3))
        if piece[0] == "mid":
            _, k, i, j = piece
            x[:, i] = rng.uniform(-h[i], h[i], n)
            x[:, j] = rng.uniform(-h[j], h[j], n)
        else:
            _, i, j, m, si, sj = piece
            t = rng.uniform(0, min(h[i], h[j]), n)
            x[:, i] = si * (h[i] - t)
            x[:, j] = sj * (h[j] - t)
            x[:, m] = rng.uniform(-h[m], h[m], n)
        d = np.concatenate([h - x, h + x], 1)  # distances to the six faces
        near = d.min(1, keepdims=True)
        tied = (np.abs(d - near) <= 1e-9 * h.max()).sum(1) >= 2
        out.append(x[tied])
    x = np.vstack(out)
    return x[rng.permutation(len(x))[:count]]


def voronoi_poles(
    mesh: trimesh.Trimesh,
    samples: int = POLE_SAMPLES,
    angle: float = POLE_ANGLE,
    seed: int = 0,
    count: int | None = 10000,
) -> np.ndarray:
    """Inner Voronoi poles ``(K, 3)`` of ``samples`` area-uniform surface samples of a closed,
    outward-wound ``mesh``, filtered by ``angle`` (radians); at most ``count`` (a random subset).

    The Voronoi vertices are the circumcenters of the Delaunay tetrahedra. A sample's inner pole
    is the farthest circumcenter of its tetrahedra that lies on the inner side of its face
    normal. A pole is kept when the largest angle between the directions from it to two
    vertices of its tetrahedron is at least ``angle`` (near 180 degrees on the medial axis of a
    smooth part, small for the spikes near the surface), and its center is inside (winding
    number of the oriented samples > 0.5).
    """
    rng = np.random.default_rng(seed)
    pts, face = trimesh.sample.sample_surface(mesh, samples, seed=seed)
    pts = np.asarray(pts, float)
    # a tiny jitter keeps Delaunay away from the co-spherical degeneracies of regular meshes
    pts = pts + rng.normal(scale=1e-7 * mesh.scale, size=pts.shape)
    nrm = np.asarray(mesh.face_normals)[face]
    tet = Delaunay(pts).simplices
    a = pts[tet]  # (T, 4, 3)
    # circumcenter: solve 2 (p_k - p_0) . c = |p_k|^2 - |p_0|^2 for k = 1..3
    m = 2 * (a[:, 1:] - a[:, :1])
    rhs = (a[:, 1:] ** 2).sum(-1) - (a[:, :1] ** 2).sum(-1)
    ok = np.abs(np.linalg.det(m)) > 1e-18 * mesh.scale**3
    center = np.full((len(tet), 3), np.nan)
    center[ok] = np.linalg.solve(m[ok], rhs[ok][..., None])[..., 0]
    # the angle filter: the widest pair of directions from the center to the tet's vertices
    dirs = a - center[:, None]
    dirs /= np.maximum(np.linalg.norm(dirs, axis=-1, keepdims=True), 1e-300)
    cos = np.einsum("tid,tjd->tij", dirs, dirs).reshape(len(tet), 16).min(1)
    wide = ok & (cos <= np.cos(angle))
    # inner pole per sample: farthest inner-side circumcenter among its tetrahedra
    s = tet.ravel()
    t = np.repeat(np.arange(len(tet)), 4)
    rel = center[t] - pts[s]
    dist = np.linalg.norm(rel, axis=1)
    inner = ok[t] & ((rel * nrm[s]).sum(1) < 0)
    s, t, dist = s[inner], t[inner], dist[inner]
    order = np.lexsort((-dist, s))
    first = order[np.r_[True, s[order][1:] != s[order][:-1]]]
    poles = t[first]
    poles = np.unique(poles[wide[poles]])
    out = center[poles]
    # near sharp edges a ball on the inner side of one sample's normal can still be centered
    # outside: keep the centers inside (winding number of the oriented samples)
    from point2skeleton_addon.core.geometry.measure import winding_number

    areas = np.full(len(pts), mesh.area / len(pts))
    out = out[winding_number(out, pts, nrm, areas=areas) > 0.5]
    if count is not None and len(out) > count:
        out = out[rng.permutation(len(out))[:count]]
    return out
