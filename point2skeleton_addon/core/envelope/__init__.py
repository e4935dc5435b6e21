"""The envelope: the interpolated sphere, cone and slab surface of a skeletal mesh.

The names below are imported on first use, so that the engine reads ``fit`` (the envelope's
radii, fitted as it skeletonizes) without the envelope's meshes and trimesh."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy import lazy_exports

if TYPE_CHECKING:
    from .build import envelope
    from .distance import envelope_distance

__all__ = ["envelope", "envelope_distance"]

__getattr__ = lazy_exports(__name__, {"envelope": "build", "envelope_distance": "distance"})
