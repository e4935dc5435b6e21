"""``RigOptions``: the settings of the rig, declared like ``SkeletonizeOptions`` (``core.options``).

The Armature operator's properties and the batch script's rig flags are generated from these
fields, and the values are checked on construction (``InputError`` naming the setting).
Light to import (no numpy, no networkx).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ..errors import InputError
from ..options import Options, setting

AXES = ("+X", "-X", "+Y", "-Y", "+Z", "-Z")  # the axes Up and Forward may name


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
    up: str = setting(
        "auto",
        "Up",
        "The character's up axis: found from the shape (where its feet touch a common plane), or given",
        choices=(("auto", "Found from the shape: the side where the feet touch a common plane is down"),)
        + tuple((a, f"The character's up is {a}") for a in AXES),
        group="rig",
    )
    forward: str = setting(
        "auto",
        "Forward",
        "The way the character faces: found from the shape (where the toes point, else where the head is), or given",
        choices=(("auto", "Found from the shape: where the toes point, else the heavier end of the body"),)
        + tuple((a, f"The character faces {a}") for a in AXES),
        group="rig",
    )
    naming: str = setting(
        "RIGIFY",
        "Naming",
        "The bones' names: Rigify's metarig names, Mixamo's, or generic chain names",
        choices=(
            ("RIGIFY", "Rigify's metarig names: spine, spine.001, upper_arm.L, forearm.L, hand.L, thigh.L, shin.L ..."),
            ("MIXAMO", "Mixamo's names: Hips, Spine, Neck, Head, LeftArm, LeftForeArm, LeftHand, LeftUpLeg ..."),
            ("GENERIC", "Chain names: spine, spine.001, arm.L, arm.L.001, leg.L, leg2.L, tail, ear.L ..."),
        ),
        group="rig",
    )
    mixamo_prefix: bool = setting(
        False,
        "Mixamo Prefix",
        "Mixamo names start with 'mixamorig:' (as Mixamo's own downloads do)",
        group="rig",
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.up != "auto" and self.forward != "auto" and self.up[1] == self.forward[1]:
            raise InputError(f"up {self.up} and forward {self.forward} must be perpendicular axes")
