"""bpy-free engine: input preparation, the networks (``net/``), mesh generation, the medial
refinement, the envelope, the rig layout, I/O and the CLI.

``skeletonize`` and ``model_info`` are imported on first use, so that the light modules
(``core.options``, ``core.errors``) can be imported without torch (the Blender properties do, at
registration). ``envelope`` is imported here: the name is also its module's.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .envelope import envelope
from .errors import InputError, WeightsError
from .options import SkeletonizeOptions
from .skeletal_mesh import SkeletalMesh

if TYPE_CHECKING:
    from .engine import model_info, skeletonize

__all__ = ["InputError", "SkeletalMesh", "SkeletonizeOptions", "WeightsError", "envelope", "model_info", "skeletonize"]


def __getattr__(name: str) -> Any:
    if name in ("model_info", "skeletonize"):
        from . import engine

        return getattr(engine, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
