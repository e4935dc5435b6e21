"""Objects and arrays the Blender tests share (bpy and numpy only: this environment has no trimesh)."""

from __future__ import annotations

import os

import bpy
import numpy as np

MODULE = "bl_ext.user_default.point2skeleton"
USER_RESOURCES = os.environ["BLENDER_USER_RESOURCES"]  # set by conftest.pytest_configure


def reset_file() -> None:
    """An empty file (no objects, meshes, collections, node groups, armatures, ...), the extension
    still enabled, its preferences back to the bundled model."""
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.context.preferences.addons[MODULE].preferences.model_file = ""


def mesh_object(name: str, vertices, faces=(), location=(0, 0, 0)) -> bpy.types.Object:
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(np.asarray(vertices, dtype=float).tolist(), [], [list(f) for f in faces])
    obj = bpy.data.objects.new(name, mesh)
    obj.location = location
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.update()
    return obj


def capsule_points(n=3000, radius=0.25, length=1.6, seed=0) -> np.ndarray:
    """Area-weighted samples of a capsule along x (numpy only: no trimesh in this environment)."""
    rng = np.random.default_rng(seed)
    side, caps = 2 * np.pi * radius * length, 4 * np.pi * radius**2
    n_side = int(n * side / (side + caps))
    a = rng.uniform(0, 2 * np.pi, n_side)
    cyl = np.column_stack([rng.uniform(-length / 2, length / 2, n_side), radius * np.cos(a), radius * np.sin(a)])
    d = rng.normal(size=(n - n_side, 3))
    d = radius * d / np.linalg.norm(d, axis=1, keepdims=True)
    d[:, 0] += np.sign(d[:, 0]) * length / 2
    return np.vstack([cyl, d])


def skeleton_arrays(obj):
    mesh = obj.data
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", co)
    radius = np.empty(len(mesh.vertices), dtype=np.float32)
    mesh.attributes["radius"].data.foreach_get("value", radius)
    return co.reshape(-1, 3) @ np.array(obj.matrix_world)[:3, :3].T + np.array(obj.matrix_world)[:3, 3], radius
