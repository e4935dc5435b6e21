"""``SegmentOptions``: the settings of Segment Parts, declared like ``SkeletonizeOptions``
(``core.options``); the command line's flags and the Blender operator's properties are generated
from these fields. Light to import (no numpy)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ..options import Options, setting


@dataclass(frozen=True)
class SegmentOptions(Options):
    """What the user chooses for Segment Parts: how fine the parts are and how much their
    boundaries are smoothed over the surface."""

    GROUPS: ClassVar[tuple[str, ...]] = ("parts",)

    granularity: float = setting(
        0.5,
        "Granularity",
        "Fewer (0) or more (1) parts: a piece of the skeleton carrying less of the surface than 12 % (at 0) down to "
        "0.6 % (at 1), or reaching out of the sphere where it joins a neighbour by less than 2 (at 0) down to 0.5 "
        "(at 1) of that sphere's radius, is merged into its neighbour",
        min=0.0,
        max=1.0,
        group="parts",
    )
    smoothing: int = setting(
        10,
        "Smoothing",
        "Rounds of majority vote over the surface's neighbours once the parts are grown up to the surface's "
        "creases and necks (0: each point takes its nearest sphere's part by power distance, nothing is grown)",
        min=0,
        max=100,
        group="parts",
    )
    crease_angle: float = setting(
        40.0,
        "Crease Angle",
        "A sheet of the skeleton is also cut where neighbouring triangles bend by more than this many degrees "
        "(a chair's seat and back); 180: sheets are cut only at junctions",
        min=10.0,
        max=180.0,
        group="parts",
    )

    def min_share(self) -> float:
        """The smallest share of the surface a part may carry: 12 % at granularity 0, 0.6 % at 1."""
        return 0.12 * 0.05**self.granularity

    def min_protrusion(self) -> float:
        """How many joint radii a piece must reach out of the sphere where it joins a neighbour to
        stand alone: 2 at granularity 0, 1 at 0.5, 0.5 at 1."""
        return 2.0 * 0.25**self.granularity
