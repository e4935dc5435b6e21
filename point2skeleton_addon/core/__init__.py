"""bpy-free engine: model, losses, graph priors, mesh generation, envelope, I/O and CLI.

The names below are imported on first use, so that ``core.prepare`` (the input checks) loads
without the engine, trimesh or torch.
"""

from __future__ import annotations

import importlib
import sys
import types

_EXPORTS = {
    "InputError": "prepare",
    "SkeletalMesh": "skeletal_mesh",
    "WeightsError": "weights",
    "envelope": "envelope",
    "model_info": "engine",
    "skeletonize": "engine",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)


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
