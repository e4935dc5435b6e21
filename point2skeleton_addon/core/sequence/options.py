"""``SequenceOptions``: the settings of one skeleton across poses, declared like
``SkeletonizeOptions`` (``core.options``). The reference pose's own skeleton reads
``SkeletonizeOptions``; the rig's bones read ``core.rig.RigOptions``. Light to import."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ..options import Options, setting


@dataclass(frozen=True)
class SequenceOptions(Options):
    """What the user chooses for a skeleton across poses (a mesh sequence)."""

    GROUPS: ClassVar[tuple[str, ...]] = ("sequence",)

    reference: int = setting(
        -1,
        "Reference Pose",
        "The pose (0 for the first) whose skeleton is carried to the others; -1: the most open one (its surface "
        "spread farthest from its middle, so that limbs held together are apart)",
        min=-1,
        group="sequence",
    )
    correspondence: str = setting(
        "auto",
        "Correspondence",
        "How a sphere is found in the other poses",
        choices=(
            ("auto", "By the vertices where every pose has the same vertex count, else by registration"),
            ("vertices", "By the vertices: every pose must have the same vertices in the same order"),
            ("registration", "Registered frame to frame onto each pose's surface (poses of any vertices)"),
        ),
        group="sequence",
    )
    rig: bool = setting(
        False,
        "Rig",
        "Also fit a rig: bones with one rigid transform per pose and skin weights (at most 4 bones a vertex) "
        "that reproduce every pose (needs the same vertices in every pose)",
        group="sequence",
    )
    rig_iterations: int = setting(
        12,
        "Rig Iterations",
        "Rounds of the rig's fit (bone transforms, then skin weights)",
        min=1,
        max=100,
        group="sequence",
    )
