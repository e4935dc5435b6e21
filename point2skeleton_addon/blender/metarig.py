"""Rigify Metarig: Rigify's basic human metarig with its bones moved onto a biped rig's joints.

The rig's bones keep their roles (``p2s_role``: ``spine.001``, ``arm.L.002``...); the metarig's
spine follows the rig's spine from the hips to the head at the metarig's own proportions, its
arms and legs take the rig's joints, and its shoulders, toes and heels are placed from them.
Rigify's *Generate Rig* then makes the full control rig.
"""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Vector

from ..core.errors import InputError
from .context import preferences_of, scene_of, view_layer_of
from .rigging import rigged_armature

# The basic human metarig's spine joints (spine's head .. spine.006's tail) as fractions of its
# length from the hips: its own proportions (hips, belly, chest, neck, head).
SPINE_FRACTIONS = (0.0, 0.155, 0.289, 0.474, 0.67, 0.732, 0.794, 1.0)
BEND = (0.35, 0.65)  # a limb joint this far along from the shoulder to the wrist (hip to ankle) is its elbow (knee)
ANKLE = 0.06  # the ankle: the last leg joint higher than this fraction of the hip's height above the sole
TOE = 0.65  # the toe starts this far along from the ankle to the foot's tip


def _chain(armature: bpy.types.Object, role: str) -> np.ndarray:
    """``(J, 3)``: the joints (the first head, then each tail) of the chain with generic name
    ``role`` (``"spine"``, ``"arm.L"``) in the armature's space; ``InputError`` when it has none."""
    data = armature.data
    assert isinstance(data, bpy.types.Armature)
    bones = sorted(
        (b for b in data.bones if str(b.get("p2s_role", "")).split(".0")[0] == role),
        key=lambda b: str(b.get("p2s_role")),
    )
    if not bones:
        raise InputError(
            f"'{armature.name}' has no {role} chain: a Rigify human metarig needs a biped's spine, arms and legs"
        )
    return np.array([bones[0].head_local, *[b.tail_local for b in bones]], dtype=np.float64)


def _along(points: np.ndarray, fractions: tuple[float, ...]) -> np.ndarray:
    """``(len(fractions), 3)``: the points at those fractions of the arc length of polyline ``points``."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    t = np.asarray(fractions) * arc[-1]
    return np.stack([np.interp(t, arc, points[:, k]) for k in range(3)], axis=1)


def _v(point: np.ndarray) -> Vector:
    """A mathutils vector of a point ``(3,)``."""
    return Vector(np.asarray(point, dtype=np.float64).tolist())


def _bend(points: np.ndarray) -> np.ndarray:
    """The elbow or knee of polyline ``points`` (shoulder .. wrist, hip .. ankle): its inner
    joint nearest half way along it when one lies between BEND of it, else the half-way point."""
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    frac = arc / (arc[-1] or 1.0)
    inner = [k for k in range(1, len(points) - 1) if BEND[0] <= frac[k] <= BEND[1]]
    if inner:
        return points[min(inner, key=lambda k: abs(frac[k] - 0.5))]
    return _along(points, (0.5,))[0]


def _axis(armature: bpy.types.Object, which: str) -> np.ndarray:
    """The character's ``which`` (``"up"`` or ``"facing"``) in the armature's space, from
    ``p2s_orientation`` (``"up +Z, facing -Y"``; those where absent)."""
    text = str(armature.get("p2s_orientation", "up +Z, facing -Y"))
    found = {part.split()[0]: part.split()[-1] for part in text.split(", ") if len(part.split()) == 2}
    name = found.get(which, "+Z" if which == "up" else "-Y")
    out = np.zeros(3)
    out["XYZ".index(name[1]) if len(name) == 2 and name[1] in "XYZ" else (2 if which == "up" else 1)] = (
        -1.0 if name.startswith("-") else 1.0
    )
    return out


def rigify_metarig(context: bpy.types.Context, armature: bpy.types.Object) -> bpy.types.Object:
    """``<armature>_metarig``: Rigify's basic human metarig on the joints of ``armature`` (a
    rig made by Armature from Skeleton), in the same place; a previous one is replaced.
    ``InputError`` (nothing made) when the Rigify add-on is not enabled or the rig has no
    biped's spine, arms and legs."""
    if "rigify" not in {a.module.split(".")[-1] for a in preferences_of(context).addons}:
        raise InputError("enable the Rigify add-on (Edit > Preferences > Add-ons) to make a Rigify metarig")
    spine = _chain(armature, "spine")
    limbs = {role: _chain(armature, role) for role in ("arm.L", "arm.R", "leg.L", "leg.R")}
    forward, up = _axis(armature, "facing"), _axis(armature, "up")
    name = f"{armature.name}_metarig"
    old = bpy.data.objects.get(name)
    if old is not None and old.type == "ARMATURE":
        bpy.data.objects.remove(old, do_unlink=True)
    if context.object is not None and context.object.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    bpy.ops.object.armature_basic_human_metarig_add()  # pyright: ignore[reportAttributeAccessIssue] (Rigify's)
    meta = view_layer_of(context).objects.active
    assert meta is not None and isinstance(meta.data, bpy.types.Armature)
    meta.name = meta.data.name = name
    meta.matrix_world = armature.matrix_world.copy()
    if meta.name not in scene_of(context).objects:
        scene_of(context).collection.objects.link(meta)
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        _place(meta.data.edit_bones, spine, limbs, forward, up)
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    return meta


def _place(
    edit: bpy.types.ArmatureEditBones, spine: np.ndarray, limbs: dict, forward: np.ndarray, up: np.ndarray
) -> None:
    """Move the metarig's edit bones onto the rig's joints (armature space)."""
    joints = _along(spine, SPINE_FRACTIONS)
    for k in range(7):
        bone = edit["spine" if k == 0 else f"spine.{k:03d}"]
        bone.head, bone.tail = _v(joints[k]), _v(joints[k + 1])
    for side in ("L", "R"):
        arm = limbs[f"arm.{side}"]
        arm = arm[1:] if len(arm) > 4 else arm  # a 4-bone arm starts with its shoulder
        shoulder_at, wrist = arm[0], arm[-2]
        points = (shoulder_at, _bend(arm[:-1]), wrist, arm[-1])
        for k, part in enumerate(("upper_arm", "forearm", "hand")):
            bone = edit[f"{part}.{side}"]
            bone.head, bone.tail = _v(points[k]), _v(points[k + 1])
        chest = joints[4]
        shoulder = edit[f"shoulder.{side}"]
        shoulder.head, shoulder.tail = _v(chest + 0.2 * (shoulder_at - chest)), _v(shoulder_at)
        leg = limbs[f"leg.{side}"]
        height = leg @ up
        ground = float(height.min())
        raised = np.flatnonzero(height - ground > ANKLE * (height[0] - ground))
        a = int(raised[-1]) if len(raised) else 0
        ankle = leg[a] if a > 0 else _along(leg, (0.9,))[0]
        rest = leg[a:] if a > 0 else np.vstack([ankle, leg[-1]])
        thigh_line = np.vstack([leg[: a + 1], ankle[None]]) if a > 0 else np.vstack([leg[0], ankle])
        toe_at = _along(rest, (TOE,))[0]
        points = (leg[0], _bend(thigh_line), ankle, toe_at, rest[-1])
        for k, part in enumerate(("thigh", "shin", "foot", "toe")):
            bone = edit[f"{part}.{side}"]
            bone.head, bone.tail = _v(points[k]), _v(points[k + 1])
        length = float(np.linalg.norm(rest[-1] - ankle)) or 1e-3
        left = np.cross(-forward, up)
        heel = ankle - 0.2 * length * forward
        heel = heel + (ground - float(heel @ up)) * up  # under the ankle, on the sole's level
        edit[f"heel.02.{side}"].head = _v(heel - 0.25 * length * left)
        edit[f"heel.02.{side}"].tail = _v(heel + 0.25 * length * left)
    for side in ("L", "R"):  # the pelvis and breast bones follow the hips and chest
        pelvis, breast = edit[f"pelvis.{side}"], edit[f"breast.{side}"]
        offset = pelvis.tail - pelvis.head
        pelvis.head = _v(joints[0])
        pelvis.tail = pelvis.head + offset
        offset = breast.tail - breast.head
        sign = 1.0 if side == "L" else -1.0
        breast.head = _v(joints[3]) + _v(sign * 0.5 * (limbs[f"arm.{side}"][0] - joints[3]))
        breast.tail = breast.head + offset


class P2S_OT_rigify_metarig(bpy.types.Operator):
    """Make Rigify's human metarig on the active rig's joints, for Rigify's Generate Rig"""

    bl_idname = "point2skeleton.rigify_metarig"
    bl_label = "Rigify Metarig"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return rigged_armature(context) is not None

    def execute(self, context: bpy.types.Context) -> set[str]:
        armature = rigged_armature(context)
        assert armature is not None
        try:
            meta = rigify_metarig(context, armature)
        except InputError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report(
            {"INFO"}, f"'{meta.name}': Rigify's human metarig on '{armature.name}' (Generate Rig makes its controls)"
        )
        return {"FINISHED"}
