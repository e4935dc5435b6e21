"""The envelope: the interpolated sphere, cone and slab surface of a skeletal mesh."""

from .build import envelope
from .distance import envelope_distance

__all__ = ["envelope", "envelope_distance"]
