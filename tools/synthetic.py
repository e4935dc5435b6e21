"""Procedural training shapes: unions of capsules, boxes and torus arcs, sampled on their outer
surface. ShapeNet has few thick solid parts (limbs, bodies); these fill that gap.

Surface samples of each primitive are drawn by area, and samples inside any other primitive
(signed distance < 0) are dropped, so like a scan the cloud has no internal points.
"""

from __future__ import annotations

import numpy as np


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _capsule(rng):
    r, h = rng.uniform(0.05, 0.3), rng.uniform(0.3, 1.6)
    return ("capsule", (r, h))


def _box(rng):
    e = rng.uniform(0.03, 1.2, size=3)
    return ("box", tuple(e / 2))


def _torus(rng):
    return ("torus", (rng.uniform(0.3, 0.7), rng.uniform(0.04, 0.15), rng.uniform(0.5, 2.0) * np.pi))


def _area(kind, p):
    if kind == "capsule":
        r, h = p
        return 2 * np.pi * r * h + 4 * np.pi * r * r
    if kind == "box":
        a, b, c = p
        return 8 * (a * b + b * c + a * c)
    big, small, arc = p
    return arc * big * 2 * np.pi * small


def surface_samples(kind, p, n, rng) -> np.ndarray:
    """``n`` local-frame surface samples of a primitive (roughly uniform by area)."""
    if kind == "capsule":
        r, h = p
        u = rng.normal(size=(n, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        side = rng.random(n) < (2 * np.pi * r * h) / _area(kind, p)
        z = np.where(side, rng.uniform(-h / 2, h / 2, n), np.sign(u[:, 2]) * h / 2)
        xy = np.where(
            side[:, None], u[:, :2] / np.maximum(np.linalg.norm(u[:, :2], axis=1, keepdims=True), 1e-9), u[:, :2]
        )
        zz = np.where(side, z, z + r * u[:, 2])
        return np.column_stack([r * xy, zz])
    if kind == "box":
        half = np.array(p)
        areas = np.array([half[1] * half[2], half[0] * half[2], half[0] * half[1]])
        axis = rng.choice(3, size=n, p=areas / areas.sum())
        pts = rng.uniform(-1, 1, size=(n, 3)) * half
        pts[np.arange(n), axis] = np.sign(rng.random(n) - 0.5) * half[axis]
        return pts
    big, small, arc = p
    u, v = rng.uniform(0, arc, n), rng.uniform(0, 2 * np.pi, n)
    ring = big + small * np.cos(v)
    return np.column_stack([ring * np.cos(u), ring * np.sin(u), small * np.sin(v)])


def signed_distance(kind, p, x) -> np.ndarray:
    """Signed distance `(X,)` of local points `x` `(X, 3)` to a primitive (negative inside)."""
    if kind == "capsule":
        r, h = p
        z = np.clip(x[:, 2], -h / 2, h / 2)
        return np.linalg.norm(x - np.column_stack([np.zeros((len(x), 2)), z]), axis=1) - r
    if kind == "box":
        q = np.abs(x) - np.array(p)
        return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(1), 0)
    big, small, arc = p
    ang = np.clip(np.mod(np.arctan2(x[:, 1], x[:, 0]), 2 * np.pi), 0, arc)
    center = big * np.column_stack([np.cos(ang), np.sin(ang), np.zeros(len(x))])
    return np.linalg.norm(x - center, axis=1) - small


def surface_normals(kind, p, x, eps: float = 1e-4) -> np.ndarray:
    """Outward unit normals of a primitive at local points ``x`` (central differences of its SDF)."""
    g = np.column_stack([signed_distance(kind, p, x + e) - signed_distance(kind, p, x - e) for e in np.eye(3) * eps])
    return g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-12)


def random_shape(rng: np.random.Generator, n: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """One shape of 1-4 random primitives: ``(n, 3)`` surface samples and their ``(n, 3)`` outward normals."""
    makers = (_capsule, _box, _torus)
    parts = []
    anchor = np.zeros(3)
    for i in range(rng.integers(1, 5)):
        kind, p = makers[rng.choice(3, p=[0.5, 0.3, 0.2])](rng)
        rot = _rotation(rng)
        offset = anchor + (rng.normal(size=3) * 0.4 if i else 0)
        parts.append((kind, p, rot, offset))
        anchor = offset
    areas = np.array([_area(k, p) for k, p, _, _ in parts])
    counts = np.maximum(1, np.round(3 * n * areas / areas.sum())).astype(int)
    clouds, normals = [], []
    for i, ((kind, p, rot, off), m) in enumerate(zip(parts, counts)):
        local = surface_samples(kind, p, m, rng)
        pts = local @ rot.T + off
        keep = np.ones(len(pts), dtype=bool)
        for j, (k2, p2, r2, o2) in enumerate(parts):
            if j != i:
                keep &= signed_distance(k2, p2, (pts - o2) @ r2) >= 0
        clouds.append(pts[keep])
        normals.append(surface_normals(kind, p, local[keep]) @ rot.T)
    pts, nrm = np.concatenate(clouds), np.concatenate(normals)
    pick = rng.choice(len(pts), n, replace=len(pts) < n)
    return pts[pick].astype(np.float32), nrm[pick].astype(np.float32)
