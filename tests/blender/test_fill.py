"""Fill Missing in Blender: a scan with holes, or with a side cut away, gets the completed surface
as a patch and as points, where it had none only; run again, they are replaced; a full cloud gets
none."""

from __future__ import annotations

import bpy
import numpy as np

from tests.support.blender import mesh_object
from tests.support.procedural import select

AXES = np.array([1.0, 0.6, 0.35])  # an ellipsoid's half axes
BUMP, BUMP_RADIUS = np.array([0.0, 0.5, 0.15]), 0.35  # a ball on its top: the x = 0 plane is its one symmetry
HOLES = ([0.6, -0.3, 0.25], [0.5, 0.3, -0.25])  # two ball holes on the +x side, off the mirror plane
HOLE_RADIUS = 0.28


def _ellipsoid(n: int, rng: np.random.Generator) -> np.ndarray:
    """Area-uniform samples ``(n', 3)`` of the ellipsoid (directions accepted by the area element)."""
    u = rng.normal(size=(4 * n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    a, b, c = AXES
    area = np.linalg.norm(u * np.array([b * c, a * c, a * b]), axis=1)
    u = u[rng.uniform(0, area.max(), len(u)) < area][:n]
    return u * AXES


def bumped_ellipsoid(n: int = 4000, seed: int = 1) -> np.ndarray:
    """``(n', 3)`` samples of the union of the ellipsoid and the ball on its top (numpy only)."""
    rng = np.random.default_rng(seed)
    ball = rng.normal(size=(n // 4, 3))
    ball = BUMP + BUMP_RADIUS * ball / np.linalg.norm(ball, axis=1, keepdims=True)
    e = _ellipsoid(n - len(ball), rng)
    return np.vstack([e[np.linalg.norm(e - BUMP, axis=1) > BUMP_RADIUS], ball[((ball / AXES) ** 2).sum(1) > 1]])


def _holes(p: np.ndarray) -> np.ndarray:
    keep = np.ones(len(p), dtype=bool)
    for at in HOLES:
        keep &= np.linalg.norm(p - p[np.argmin(np.linalg.norm(p - at, axis=1))], axis=1) > HOLE_RADIUS
    return keep


def _mesh(obj: bpy.types.Object) -> bpy.types.Mesh:
    assert isinstance(obj.data, bpy.types.Mesh)
    return obj.data


def _vertices(obj: bpy.types.Object) -> np.ndarray:
    mesh = _mesh(obj)
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)


def _nearest(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sqrt(((a[:, None] - b[None]) ** 2).sum(-1)).min(1)


def test_fill_missing_writes_the_holes_as_a_patch_and_points(scene):
    p = bumped_ellipsoid()
    keep = _holes(p)
    removed = p[~keep]
    select(mesh_object("scan", p[keep]))
    assert bpy.ops.point2skeleton.skeletonize(fill_missing=True, seed=0) == {"FINISHED"}
    patch, points = bpy.data.objects["scan_fill"], bpy.data.objects["scan_fill_points"]
    assert patch["p2s_source"] == points["p2s_source"] == "scan"
    assert len(_mesh(patch).polygons) >= 8 and len(_mesh(points).polygons) == 0
    fill = _vertices(points)
    assert len(fill) > 20
    assert _nearest(fill, removed).max() < 0.08  # in the holes (measured 0.069: the envelope lies a little inside)
    assert _nearest(_vertices(patch), removed).max() < 0.1
    kept_spacing = np.sort(np.sqrt(((p[keep][:500, None] - p[keep][None]) ** 2).sum(-1)), axis=1)[:, 8]
    assert _nearest(fill, p[keep]).min() > 0.9 * np.median(kept_spacing)  # only where the scan had none
    normals = np.empty(len(fill) * 3, dtype=np.float32)
    attr = _mesh(points).attributes["fill_normal"]
    assert isinstance(attr, bpy.types.FloatVectorAttribute)
    attr.data.foreach_get("vector", normals)
    normals = normals.reshape(-1, 3)
    assert ((normals * (fill - p.mean(0))).sum(1) > 0).mean() > 0.9  # outwards
    # run again: the fill is replaced, not stacked
    select(bpy.data.objects["scan"])
    assert bpy.ops.point2skeleton.skeletonize(fill_missing=True, seed=0) == {"FINISHED"}
    assert not [o.name for o in bpy.data.objects if o.name.startswith("scan_fill.")]
    assert len(_vertices(bpy.data.objects["scan_fill_points"])) == len(fill)


def test_a_full_cloud_gets_no_fill(scene):
    select(mesh_object("whole", bumped_ellipsoid()))
    assert bpy.ops.point2skeleton.skeletonize(fill_missing=True, seed=0) == {"FINISHED"}
    assert "whole_skeleton" in bpy.data.objects
    assert not [o.name for o in bpy.data.objects if o.name.startswith("whole_fill")]


def test_a_side_cut_away_is_filled_beyond_the_cut(scene):
    """A quarter of the scan cut away by the plane x = const, across its mirror plane: the fill
    points lie beyond the cut (all of them measured), on the side cut away (90 % within 0.12 of
    a removed point; measured 0.09) and cover most of it (measured 0.72 of the removed points
    within 0.08 of a fill point)."""
    p = bumped_ellipsoid()
    keep = p[:, 0] < np.quantile(p[:, 0], 0.75)
    removed = p[~keep]
    select(mesh_object("cut", p[keep]))
    assert bpy.ops.point2skeleton.skeletonize(fill_missing=True, seed=0) == {"FINISHED"}
    fill = _vertices(bpy.data.objects["cut_fill_points"])
    assert len(fill) > 100
    assert (fill[:, 0] > p[keep][:, 0].max()).mean() > 0.95
    assert np.quantile(_nearest(fill, removed), 0.9) < 0.12
    assert (_nearest(removed, fill) < 0.08).mean() > 0.5
