"""One call from raw geometry arrays to a skeletal mesh and, optionally, its envelope.

This is the function the Blender operators and the batch script call.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from .engine import skeletonize
from .envelope import envelope
from .prepare import check_vertices
from .skeletal_mesh import SkeletalMesh

ENVELOPE_MODES = ("watertight", "primitives")


@dataclass
class JobResult:
    skeleton: SkeletalMesh
    envelope: trimesh.Trimesh | None


def skeletonize_geometry(
    vertices: np.ndarray,
    faces: np.ndarray | None = None,
    *,
    vertices_only: bool = False,
    refine: bool = True,
    skeletal_points: int | None = None,
    seed: int = 0,
    envelope_mode: str | None = None,
    envelope_resolution: int = 3,
    weights: str | Path | None = None,
) -> JobResult:
    """Skeletonize world-space ``vertices`` ``(M, 3)``, with optional triangle ``faces`` ``(F, 3)``.

    A mesh with faces is surface-sampled unless ``vertices_only``, and with ``refine`` its
    spheres are moved onto the inscribed balls of the surface (``engine.skeletonize``). NaN or inf coordinates are
    refused (``InputError``) rather than dropped, so a broken object is reported, not guessed.
    ``envelope_mode`` is None, "watertight" or "primitives".
    """
    has_faces = faces is not None and len(faces) > 0
    v = check_vertices(vertices, has_faces and not vertices_only)
    if envelope_mode not in (None, *ENVELOPE_MODES):
        raise ValueError(f"envelope_mode must be one of {ENVELOPE_MODES} or None, got {envelope_mode!r}")
    data = trimesh.Trimesh(v, np.asarray(faces).reshape(-1, 3), process=False) if has_faces else v
    skel = skeletonize(data, skeletal_points=skeletal_points, seed=seed, weights=weights,
                       vertices_only=vertices_only, refine=refine, drop_nonfinite=False)
    env = None
    if envelope_mode is not None:
        env = envelope(skel, resolution=envelope_resolution, watertight=envelope_mode == "watertight")
    return JobResult(skel, env)
