"""Rig a procedural stick figure in one click and render it posed (bpy, Workbench, headless).

    python tools/render_rig.py --output docs/rig.png

Left: the figure at rest with its skeletal mesh; right: posed through the generated armature
(bones drawn as sticks).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector
from procedural import STICK_FIGURE, capsules, select
from render import _skeleton_look

from point2skeleton_addon import blender
from point2skeleton_addon.blender.geometry import new_mesh

ROOT = Path(__file__).resolve().parents[1]

SHIFT = 3.0  # the posed figure's x offset from the rest one


def _bone_sticks(armature: bpy.types.Object, name: str) -> bpy.types.Object:
    """Posed bones as a mesh of segments (armatures do not render)."""
    heads = np.array([armature.matrix_world @ b.head for b in armature.pose.bones])
    tails = np.array([armature.matrix_world @ b.tail for b in armature.pose.bones])
    verts = np.vstack([heads, tails])
    edges = np.column_stack([np.arange(len(heads)), np.arange(len(heads)) + len(heads)])
    obj = bpy.data.objects.new(name, new_mesh(name, verts, edges))
    bpy.context.scene.collection.objects.link(obj)
    _skeleton_look(obj, 0.02)
    return obj


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--output", type=Path, default=ROOT / "docs" / "rig.png")
    args = p.parse_args(argv)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    blender.register("point2skeleton_addon")
    scene = bpy.context.scene

    rest = capsules("rest", STICK_FIGURE)
    figure = capsules("figure", STICK_FIGURE)
    figure.location.x = SHIFT
    bpy.context.view_layer.update()
    select(figure)
    assert bpy.ops.point2skeleton.armature() == {"FINISHED"}
    arm = bpy.data.objects["figure_rig"]
    bpy.data.objects["figure_skeleton"].hide_render = True  # only the bones are drawn
    # Pose: raise the arm whose chain reaches its hand (about the world y axis, which faces the
    # camera), rotating the chain's first bone.
    hands = [Vector((SHIFT + x, 0, 1.85)) for x in (1.0, -1.0)]  # world space
    end = min(arm.data.bones, key=lambda b: min((arm.matrix_world @ b.tail_local - h).length for h in hands))
    upper = arm.pose.bones[end.name.split(".")[0] + ".000"]
    side = 1.0 if (arm.matrix_world @ end.tail_local).x > SHIFT else -1.0
    axis = (arm.matrix_world.to_3x3() @ upper.bone.matrix_local.to_3x3()).inverted() @ Vector((0, 1, 0))
    upper.rotation_mode = "AXIS_ANGLE"
    upper.rotation_axis_angle = (-0.9 * side, *axis)
    bpy.context.view_layer.update()
    sticks = _bone_sticks(arm, "bones")
    arm.data.pose_position = "REST"
    bpy.context.view_layer.update()
    rest_sticks = _bone_sticks(arm, "bones_rest")
    arm.data.pose_position = "POSE"
    rest_sticks.location.x = -3.0
    for obj, color in (
        (rest, (0.75, 0.75, 0.72, 0.35)),
        (figure, (0.75, 0.75, 0.72, 0.35)),
        (sticks, (0.9, 0.45, 0.15, 1)),
        (rest_sticks, (0.9, 0.45, 0.15, 1)),
    ):
        obj.color = color
    bpy.context.view_layer.update()

    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 6.0
    cam.location = (1.5, -10, 1.3)
    cam.rotation_euler = (np.pi / 2, 0, 0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.engine = "BLENDER_WORKBENCH"
    shading = scene.display.shading
    shading.light, shading.color_type = "STUDIO", "OBJECT"
    shading.show_xray, shading.xray_alpha = True, 0.6
    scene.render.resolution_x, scene.render.resolution_y = 1200, 700
    args.output.parent.mkdir(parents=True, exist_ok=True)
    scene.render.filepath = str(args.output.resolve())
    bpy.ops.render.render(write_still=True)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
