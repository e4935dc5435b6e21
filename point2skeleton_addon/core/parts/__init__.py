"""Parts: the structural decomposition of a shape by its skeletal mesh (``segment``), its
settings (``SegmentOptions``) and result (``Parts``)."""

from __future__ import annotations

from .options import SegmentOptions
from .segment import Parts, part_colors, segment, write_colored

__all__ = ["Parts", "SegmentOptions", "part_colors", "segment", "write_colored"]
