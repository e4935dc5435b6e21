"""Reading input geometry (.ply, .obj, .off, .xyz, .npy) and writing envelopes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from .prepare import InputError

INPUT_FORMATS = (".ply", ".obj", ".off", ".xyz", ".npy")
ENVELOPE_FORMATS = (".ply", ".obj", ".stl")


def read_geometry(path: str | Path) -> np.ndarray | trimesh.Trimesh:
    """A point cloud ``(M, 3)`` or a ``trimesh.Trimesh`` (when the file has faces).

    Raises:
        InputError: unknown suffix, missing, unreadable or empty file.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in INPUT_FORMATS:
        raise InputError(f"{path.name}: unsupported format '{suffix}' (use {', '.join(INPUT_FORMATS)})")
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: file is empty")
    try:
        if suffix == ".npy":
            data = np.load(path, allow_pickle=False)
        elif suffix == ".xyz":
            data = np.loadtxt(path, ndmin=2, comments="#")[:, :3]
        else:
            data = trimesh.load(path, file_type=suffix[1:], force=None, process=False)
            if isinstance(data, trimesh.Scene):
                data = data.to_geometry() if data.geometry else trimesh.PointCloud(np.empty((0, 3)))
    except Exception as e:  # every reader raises its own types for a damaged file
        raise InputError(f"{path}: cannot read file ({type(e).__name__}: {e})") from e
    if isinstance(data, trimesh.Trimesh):
        if len(data.vertices) == 0:
            raise InputError(f"{path}: file has no vertices")
        return data if len(data.faces) else np.asarray(data.vertices)
    if isinstance(data, trimesh.PointCloud):
        data = np.asarray(data.vertices)
    if not isinstance(data, np.ndarray) or data.size == 0:
        raise InputError(f"{path}: file holds no points")
    return data


def write_envelope(mesh: trimesh.Trimesh, path: str | Path) -> Path:
    """Write an envelope mesh as .ply, .obj or .stl (trimesh's exporters)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in ENVELOPE_FORMATS:
        raise ValueError(f"cannot write an envelope as '{suffix}': use one of {', '.join(ENVELOPE_FORMATS)}")
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh.export(path)
    return path
