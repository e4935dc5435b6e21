"""One skeleton across poses: a mesh sequence's skeletal mesh with consistent spheres (sphere ``k``
is the same part of the body in every pose), and a rig that follows the sequence."""

from .build import skeletonize_sequence
from .options import SequenceOptions
from .result import SequenceRig, SkeletalSequence

__all__ = ["SequenceOptions", "SequenceRig", "SkeletalSequence", "skeletonize_sequence"]
