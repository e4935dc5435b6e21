"""The rig layout: bones along the limbs of the skinned surface, and their skin weights.

The names load on first use: ``RigOptions`` (for the Blender properties and the command line)
needs neither numpy nor networkx.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy import lazy_exports

if TYPE_CHECKING:
    from .build import build_rig
    from .handoff import component_roots
    from .layout import Bones, Rig
    from .options import RigOptions
    from .weights import implausible_weights

_EXPORTS = {
    "Bones": "layout",
    "Rig": "layout",
    "RigOptions": "options",
    "build_rig": "build",
    "component_roots": "handoff",
    "implausible_weights": "weights",
}

__all__ = ["Bones", "Rig", "RigOptions", "build_rig", "component_roots", "implausible_weights"]


__getattr__ = lazy_exports(__name__, _EXPORTS)
