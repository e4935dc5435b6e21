"""The envelope: the interpolated sphere, cone and slab surface of a skeletal mesh."""

from .build import envelope, envelope_distance

__all__ = ["envelope", "envelope_distance"]
