"""One skeleton across poses: a mesh sequence's skeletal mesh with consistent spheres (sphere ``k``
is the same part of the body in every pose), and a rig that follows the sequence.

The names load on first use: ``SequenceOptions`` (for the Blender properties and the command
line) needs neither the engine nor networkx.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy import lazy_exports

if TYPE_CHECKING:
    from .build import skeletonize_sequence
    from .options import SequenceOptions
    from .result import SequenceRig, SkeletalSequence

__all__ = ["SequenceOptions", "SequenceRig", "SkeletalSequence", "skeletonize_sequence"]
__getattr__ = lazy_exports(
    __name__,
    {
        "SequenceOptions": "options",
        "SequenceRig": "result",
        "SkeletalSequence": "result",
        "skeletonize_sequence": "build",
    },
)
