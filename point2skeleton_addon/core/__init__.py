"""bpy-free engine: the input surface (``surface/``), the networks (``network/``), the skeleton
(``skeleton/``: medial refinement, links, meshing), the envelope (``envelope/``), the rig
(``rig/``), shared geometry (``geometry/``), I/O and the CLI.

The names below are imported on first use, so that the light modules (``core.options``,
``core.errors``, ``core.surface.prepare``: the input checks) load without the engine, trimesh or torch
(the Blender properties import them at registration, the operators check input with them
before the engine loads).
"""

from __future__ import annotations

import importlib
import os
import sys
import types
from typing import TYPE_CHECKING

from .lazy import lazy_exports

# OpenMP threads that wait for work sleep instead of spinning, so that a second process (a batch
# beside Blender, two batch jobs) does not make every call several times slower. Read by OpenMP
# when torch first loads it; a value the user set is kept.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

if TYPE_CHECKING:
    from .completion.fill import fill_missing
    from .engine import skeletonize
    from .envelope import envelope
    from .errors import InputError, WeightsError
    from .network.inference import model_info
    from .options import SkeletonizeOptions
    from .skeleton.skeletal_mesh import SkeletalMesh

_EXPORTS = {
    "InputError": "errors",
    "SkeletalMesh": "skeleton.skeletal_mesh",
    "SkeletonizeOptions": "options",
    "WeightsError": "errors",
    "envelope": "envelope",
    "fill_missing": "completion.fill",
    "model_info": "network.inference",
    "skeletonize": "engine",
}

__all__ = [
    "InputError",
    "SkeletalMesh",
    "SkeletonizeOptions",
    "WeightsError",
    "envelope",
    "fill_missing",
    "model_info",
    "skeletonize",
]


__getattr__ = lazy_exports(__name__, _EXPORTS)


class _Package(types.ModuleType):
    """``core.envelope`` is the function, as ``from .envelope import envelope`` made it: the
    import system binds the ``envelope`` submodule on its package when it is first imported,
    and this setter ignores that."""

    @property
    def envelope(self):
        return importlib.import_module(".envelope", __name__).envelope

    @envelope.setter
    def envelope(self, _module) -> None:
        pass


sys.modules[__name__].__class__ = _Package
