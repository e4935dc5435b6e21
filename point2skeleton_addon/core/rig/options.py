"""``RigOptions``: the settings of the rig, declared like ``SkeletonizeOptions`` (``core.options``).

The Armature operator's properties and the batch script's rig flags are generated from these
fields, and the values are checked on construction (``InputError`` naming the setting).
Light to import (no numpy, no networkx).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ..options import Options, setting


@dataclass(frozen=True)
class RigOptions(Options):
    """What the user chooses for the rig. Lengths are fractions of the mesh's bounding-box diagonal."""

    GROUPS: ClassVar[tuple[str, ...]] = ("rig",)

    max_bones: int = setting(
        64,
        "Max Bones",
        "At most this many bones in all: chains get fewer bones first",
        min=1,
        max=512,
        group="rig",
    )
    min_bone_length: float = setting(
        0.04,
        "Min Bone Length",
        "Shorter bones are merged (a fraction of the mesh's bounding-box diagonal)",
        min=0.0,
        max=1.0,
        group="rig",
    )
    limb_bones: int = setting(
        3,
        "Bones per Limb",
        "Bones along each limb chain (legs, arms, tails, ears), where their lengths allow",
        min=1,
        max=16,
        group="rig",
    )
    spine_bones: int = setting(
        5,
        "Spine Bones",
        "Bones along the spine, where their lengths allow (it also breaks where limbs leave it)",
        min=1,
        max=32,
        group="rig",
    )
    min_limb_length: float = setting(
        0.025,
        "Min Limb Length",
        "A branch shorter than this from where it leaves to its tip (fingers, a nose, bumps) is folded into the "
        "one it leaves (a fraction of the mesh's bounding-box diagonal)",
        min=0.0,
        max=1.0,
        group="rig",
    )
    root: str | tuple[float, float, float] = setting(
        "hips",
        "Root",
        "Where the root bone starts: hips, center or a point (the nearest spot on the spine or a chain)",
        choices=(
            ("hips", "Where the legs join the body (the hind legs of a quadruped facing -Y)"),
            ("center", "The middle of the body: the belt around its thickest part"),
        ),
        point=True,
        group="rig",
    )
