"""Blender tests: build the extension zip for this Python (3.11: Blender 4.2-5.0, 3.13: 5.1+),
install it into a temporary user-resources folder with the bpy module, and enable it. Run them
in an environment without torch (``.venv-blender*``) so that the extension's bundled wheels
(or, where the zip has no torch, its numpy inference) are what gets used."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))  # procedural shapes
USER_RESOURCES = tempfile.mkdtemp(prefix="p2s-blender-user-")
os.environ["BLENDER_USER_RESOURCES"] = USER_RESOURCES  # before bpy starts: never the real config

import bpy  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from procedural import select  # noqa: E402, F401  (re-exported for the tests)

MODULE = "bl_ext.user_default.point2skeleton"
PYTHON = f"{sys.version_info.major}.{sys.version_info.minor}"


@pytest.fixture(scope="session")
def extension_zip(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dist")
    subprocess.run([sys.executable, str(ROOT / "tools" / "build_extension.py"), "--output-dir", str(out),
                    "--python", PYTHON], check=True, stdout=subprocess.DEVNULL)
    return next(out.glob("*.zip"))


@pytest.fixture(scope="session")
def bundles_torch(extension_zip) -> bool:
    """Whether the zip brings torch (else it runs the numpy inference path)."""
    import zipfile

    return any(n.startswith("wheels/torch-") for n in zipfile.ZipFile(extension_zip).namelist())


@pytest.fixture(scope="session")
def extension(extension_zip):
    result = bpy.ops.extensions.package_install_files(filepath=str(extension_zip), repo="user_default",
                                                      enable_on_install=True)
    assert result == {"FINISHED"}
    return importlib.import_module(MODULE)


@pytest.fixture
def scene(extension):
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    for mesh in list(bpy.data.meshes):
        bpy.data.meshes.remove(mesh)
    prefs = bpy.context.preferences.addons[MODULE].preferences
    prefs.weights = ""
    return bpy.context.scene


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
