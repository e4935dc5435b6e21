"""Procedural test shapes in Blender (bpy): capsule figures and tubes. Used by the rig render
and the Blender tests."""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Vector

STICK_FIGURE = [
    ((0, 0, 1), (0, 0, 1.9), 0.16),
    ((0, 0, 2.1), (0, 0, 2.4), 0.18),
    ((0, 0, 1.85), (1, 0, 1.85), 0.07),
    ((0, 0, 1.85), (-1, 0, 1.85), 0.07),
    ((0, 0, 1), (0.35, 0, 0), 0.09),
    ((0, 0, 1), (-0.35, 0, 0), 0.09),
]
QUADRUPED = [
    ((-0.9, 0, 1), (0.9, 0, 1), 0.22),
    ((0.8, 0.15, 1), (0.8, 0.2, 0), 0.07),
    ((0.8, -0.15, 1), (0.8, -0.2, 0), 0.07),
    ((-0.8, 0.15, 1), (-0.8, 0.2, 0), 0.07),
    ((-0.8, -0.15, 1), (-0.8, -0.2, 0), 0.07),
    ((0.9, 0, 1.1), (1.4, 0, 1.7), 0.1),
    ((-0.9, 0, 1.05), (-1.9, 0, 1.35), 0.05),
]


def select(*objects) -> None:
    for obj in bpy.context.scene.objects:
        obj.select_set(False)
    for obj in objects:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = objects[0] if objects else None


def _capsule_parts(a, b, r) -> list[bpy.types.Object]:
    a, b = Vector(a), Vector(b)
    d = b - a
    bpy.ops.mesh.primitive_cylinder_add(vertices=24, radius=r, depth=d.length, location=(a + b) / 2)
    parts = [bpy.context.active_object]
    parts[0].rotation_euler = d.to_track_quat("Z", "Y").to_euler()
    for p in (a, b):
        bpy.ops.mesh.primitive_uv_sphere_add(radius=r, location=p, segments=24, ring_count=12)
        parts.append(bpy.context.active_object)
    return parts


def capsules(name: str, segments) -> bpy.types.Object:
    """One mesh object joined from capsules ``(start, end, radius)``, transforms applied."""
    parts = [p for seg in segments for p in _capsule_parts(*seg)]
    select(*parts)
    bpy.ops.object.join()
    obj = bpy.context.active_object
    obj.name = name
    bpy.ops.object.transform_apply(location=False, rotation=True, scale=True)
    return obj


def tube(name: str, path: np.ndarray, radius: float, sides: int = 16) -> bpy.types.Object:
    """An open tube mesh of quads along a polyline ``(P, 3)``."""
    t = np.gradient(path, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    n = np.cross(t, [0, 1, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    b = np.cross(t, n)
    a = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    verts = path[:, None] + radius * (np.cos(a)[None, :, None] * n[:, None] + np.sin(a)[None, :, None] * b[:, None])
    idx = np.arange(len(path) * sides).reshape(len(path), sides)
    quads = np.stack([idx[:-1], np.roll(idx[:-1], -1, 1), np.roll(idx[1:], -1, 1), idx[1:]], -1).reshape(-1, 4)
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts.reshape(-1, 3).tolist(), [], quads.tolist())
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj
