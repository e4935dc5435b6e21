"""Shapes and helpers shared by the tests and the tools (importable as ``tests.support`` from the
repository root: pytest's ``pythonpath``, or ``python -m tools.<name>``).

- ``shapes``: analytic meshes and surface samples (numpy, trimesh);
- ``characters``: procedural characters with their ground truth (numpy, trimesh, scikit-image);
- ``procedural``: capsule figures and tubes as Blender objects (bpy);
- ``blender``: objects and arrays of the Blender tests (bpy, numpy; no trimesh).

This module imports nothing heavy, so the Blender environments (no trimesh) can import it.
"""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # the repository
