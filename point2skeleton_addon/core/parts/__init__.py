"""Parts: the structural decomposition of a shape by its skeletal mesh (``segment``), its
settings (``SegmentOptions``) and result (``Parts``).

The names load on first use: ``SegmentOptions`` (for the Blender properties and the command
line) needs neither the engine nor scipy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy import lazy_exports

if TYPE_CHECKING:
    from .labels import Parts, part_colors, segment, write_colored
    from .options import SegmentOptions

__all__ = ["Parts", "SegmentOptions", "part_colors", "segment", "write_colored"]
__getattr__ = lazy_exports(
    __name__,
    {
        "Parts": "labels",
        "SegmentOptions": "options",
        "part_colors": "labels",
        "segment": "labels",
        "write_colored": "labels",
    },
)
