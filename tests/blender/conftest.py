"""Blender tests: build the extension zip for this Python (3.11: Blender 4.2-5.0, 3.13: 5.1+),
install it into a temporary user-resources folder with the bpy module, and enable it. Run them
in an environment without torch (``.venv-blender*``) so that the extension's bundled wheels
(or, where the zip has no torch, its numpy inference) are what gets used."""

from __future__ import annotations

import importlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MODULE = "bl_ext.user_default.point2skeleton"
PYTHON = f"{sys.version_info.major}.{sys.version_info.minor}"


def pytest_configure(config) -> None:
    """Before any test module imports bpy: a temporary user folder, never the real configuration."""
    os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp(prefix="p2s-blender-user-")
    importlib.import_module("bpy")  # then addon_utils, bmesh and mathutils import in any test module


def pytest_unconfigure(config) -> None:
    """Remove the user folder: the installed extension takes up to 1 GB (torch unpacked)."""
    shutil.rmtree(os.environ["BLENDER_USER_RESOURCES"], ignore_errors=True)


@pytest.fixture(scope="session")
def extension_zip(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dist")
    subprocess.run(
        [sys.executable, str(ROOT / "tools" / "build_extension.py"), "--output-dir", str(out), "--python", PYTHON],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    return next(out.glob("*.zip"))


@pytest.fixture(scope="session")
def bundles_torch(extension_zip) -> bool:
    """Whether the zip brings torch (else it runs the numpy inference path)."""
    import zipfile

    return any(n.startswith("wheels/torch-") for n in zipfile.ZipFile(extension_zip).namelist())


@pytest.fixture(scope="session")
def extension(extension_zip):
    import bpy

    result = bpy.ops.extensions.package_install_files(
        filepath=str(extension_zip), repo="user_default", enable_on_install=True
    )
    assert result == {"FINISHED"}
    return importlib.import_module(MODULE)


@pytest.fixture
def scene(extension):
    """An empty file: every object, mesh, collection, node group and armature of the test before
    is gone (the extension and its preferences stay)."""
    import bpy

    from tests.support.blender import reset_file

    reset_file()
    return bpy.context.scene
