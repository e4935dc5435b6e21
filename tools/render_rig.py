"""Rig a procedural biped and a quadruped in one click each and render them posed (bpy,
Workbench, headless).

    python -m tools.render_rig --output docs/rig.png
    python -m tools.render_rig --mesh ../shared/data/characters/beast.obj --output /tmp/beast.png


The characters are tests/support/characters.py's ``human`` and ``cow``; each is rigged by the extension's
"Armature from Skeleton" and posed through its bones (drawn as orange sticks): the human raises
its left arm, bends its right forearm and lifts its right leg sideways; the cow lifts a front
leg, lowers its head and raises its tail.

With ``--mesh``, each mesh file (a real character) is turned into its own frame (up +Z, facing
-Y, as ``core.rig.frame`` finds it), rigged by the same operator and drawn at rest from the front
and from its left side, its bones as sticks over the see-through mesh: ``<output>_<name>.png``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import bpy
import numpy as np
from mathutils import Matrix, Vector

from point2skeleton_addon import blender
from point2skeleton_addon.blender.geometry import new_mesh
from tests.support import characters
from tests.support.procedural import select
from tools.render import skeleton_look

ROOT = Path(__file__).resolve().parents[1]


def _bone_sticks(armature: bpy.types.Object, name: str, thickness: float = 0.012) -> bpy.types.Object:
    """Posed bones as a mesh of segments (armatures do not render), tubes ``thickness`` in radius."""
    heads = np.array([armature.matrix_world @ b.head for b in armature.pose.bones])
    tails = np.array([armature.matrix_world @ b.tail for b in armature.pose.bones])
    verts = np.vstack([heads, tails])
    edges = np.column_stack([np.arange(len(heads)), np.arange(len(heads)) + len(heads)])
    obj = bpy.data.objects.new(name, new_mesh(name, verts, edges))
    bpy.context.scene.collection.objects.link(obj)
    skeleton_look(obj, thickness)
    return obj


def _rotate(arm: bpy.types.Object, role: str, axis, angle: float) -> None:
    """Rotate the pose bone of ``role`` (its generic name: ``arm.L``, ``leg.R.001``; the rig's
    names are Rigify's) by ``angle`` about an ``axis`` of the character's own frame."""
    pb = arm.pose.bones[json.loads(arm["p2s_roles"])[role]]
    local = pb.bone.matrix_local.to_3x3().inverted() @ Vector(axis)
    pb.rotation_mode = "QUATERNION"
    pb.rotation_quaternion = Matrix.Rotation(angle, 4, local.normalized()).to_quaternion()


def _character(name: str) -> bpy.types.Object:
    mesh = characters.make(name, 30_000)
    obj = bpy.data.objects.new(name, new_mesh(name, mesh.vertices, faces=mesh.faces))
    bpy.context.scene.collection.objects.link(obj)
    for poly in obj.data.polygons:
        poly.use_smooth = True
    return obj


def _render(output: Path, scale: float, location, rotation, size=(1200, 620)) -> None:
    """Render the scene (Workbench, X-ray) to ``output`` through an orthographic camera."""
    scene = bpy.context.scene
    lens = bpy.data.cameras.new("camera")
    lens.type, lens.ortho_scale, lens.clip_end = "ORTHO", scale, 100.0 * scale
    cam = bpy.data.objects.new("camera", lens)
    cam.location, cam.rotation_euler = location, rotation
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.engine = "BLENDER_WORKBENCH"
    shading = scene.display.shading
    shading.light, shading.color_type = "STUDIO", "OBJECT"
    shading.show_xray, shading.xray_alpha = True, 0.6
    scene.render.resolution_x, scene.render.resolution_y = size
    output.parent.mkdir(parents=True, exist_ok=True)
    scene.render.filepath = str(output.resolve())
    bpy.ops.render.render(write_still=True)
    print(f"wrote {output}")


def render_meshes(paths: list[Path], output: Path) -> None:
    """Each mesh of ``paths`` turned into its own frame (as found, not moved or scaled: the rig
    is what a user gets), rigged at rest, drawn from the front and from its left side:
    ``<output stem>_<mesh stem>_front.png`` and ``..._side.png``."""
    import trimesh

    from point2skeleton_addon.core.rig.frame import character_frame

    bpy.ops.wm.read_factory_settings(use_empty=True)
    blender.register("point2skeleton_addon")
    for path in paths:
        for old in list(bpy.data.objects):
            bpy.data.objects.remove(old)
        m = trimesh.load_mesh(path, process=False)
        f = np.asarray(m.faces)
        v = character_frame(np.asarray(m.vertices, dtype=np.float64), f).canonical(m.vertices)
        obj = bpy.data.objects.new(path.stem, new_mesh(path.stem, v, faces=f))
        bpy.context.scene.collection.objects.link(obj)
        select(obj)
        assert bpy.ops.point2skeleton.armature() == {"FINISHED"}
        bpy.data.objects[f"{path.stem}_skeleton"].hide_render = True
        obj.color = (0.75, 0.75, 0.72, 0.35)
        lo, hi = v.min(0), v.max(0)
        mid, size = 0.5 * (lo + hi), float(np.ptp(v, 0).max())
        sticks = _bone_sticks(bpy.data.objects[f"{path.stem}_rig"], f"{path.stem}_bones", 0.006 * size)
        sticks.color = (0.9, 0.45, 0.15, 1)
        bpy.context.view_layer.update()
        scale = 1.15 * size
        stem = output.with_name(f"{output.stem}_{path.stem}")
        _render(
            stem.with_name(stem.name + "_front.png"),
            scale,
            (mid[0], lo[1] - 10 * size, mid[2]),
            (np.pi / 2, 0, 0),
            (800, 800),
        )
        side = (hi[0] + 10 * size, mid[1], mid[2])  # from +X, the character's left
        _render(stem.with_name(stem.name + "_side.png"), scale, side, (np.pi / 2, 0, np.pi / 2), (800, 800))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--output", type=Path, default=ROOT / "docs" / "rig.png")
    p.add_argument("--mesh", type=Path, nargs="*", default=[], help="real characters to draw at rest instead")
    args = p.parse_args(argv)
    if args.mesh:
        render_meshes(args.mesh, args.output)
        return
    bpy.ops.wm.read_factory_settings(use_empty=True)
    blender.register("point2skeleton_addon")

    # Rigged where they were modelled (symmetric about x = 0), then placed by moving the rigs.
    human, cow = _character("human"), _character("cow")
    for obj in (human, cow):
        select(obj)
        assert bpy.ops.point2skeleton.armature() == {"FINISHED"}
        bpy.data.objects[f"{obj.name}_skeleton"].hide_render = True
    h, c = bpy.data.objects["human_rig"], bpy.data.objects["cow_rig"]
    h.location.x, h.rotation_euler.z = -1.2, 0.35
    c.location.x, c.rotation_euler.z = 1.3, -1.2
    bpy.context.view_layer.update()
    _rotate(h, "arm.L.001", (0, 1, 0), -1.0)  # the upper arm (after the shoulder bone)
    _rotate(h, "arm.R.002", (0, 1, 0), -1.0)  # the forearm
    _rotate(h, "leg.R", (0, 1, 0), 0.45)
    _rotate(h, "leg.R.001", (1, 0, 0), -0.8)
    _rotate(c, "leg2.L", (1, 0, 0), 0.6)
    _rotate(c, "leg2.L.001", (1, 0, 0), -1.4)
    _rotate(c, "tail", (1, 0, 0), 0.6)
    last = max((r for r in json.loads(c["p2s_roles"]) if r.startswith("spine")), key=lambda n: n)
    _rotate(c, last, (1, 0, 0), 0.5)
    bpy.context.view_layer.update()
    for obj, arm in ((human, h), (cow, c)):
        obj.color = (0.75, 0.75, 0.72, 0.35)
        _bone_sticks(arm, f"{obj.name}_bones").color = (0.9, 0.45, 0.15, 1)
    bpy.context.view_layer.update()

    _render(args.output, 4.9, (0.3, -10, 0.9), (np.pi / 2, 0, 0))


if __name__ == "__main__":
    main()
