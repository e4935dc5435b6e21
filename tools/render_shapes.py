"""Skeletal meshes of organic and CAD test shapes, overlaid on their surface in X-ray (bpy, headless).

Each shape (a character of ``tests/support/characters.py`` or a thin-part shape of
``tools/evaluate_shapes.py``) is skeletonized as a mesh (top row) and as a bare cloud of 2000
surface samples (bottom row); its surface is drawn see-through and the skeleton inside it
(curves as tubes, sheets as faces, orange). With ``--noise`` both are a scan's: the mesh bumpy
(drawn so), the samples scattered (``metrics.bumpy``, ``metrics.scatter``). With ``--floaters N``
both rows are the bare samples with N floaters (``metrics.floaters``), kept (Ignore Strays off,
top) and ignored (bottom).

    python -m tools.render_shapes --output docs/shapes.png [--shapes cow human bird cat]
    python -m tools.render_shapes --output docs/thin_parts.png --shapes airplane table bracket
    python -m tools.render_shapes --output docs/noisy.png --noise 0.005 --shapes cow human cat   # scans
    python -m tools.render_shapes --output docs/floaters.png --floaters 20 --shapes cow human table
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector

from point2skeleton_addon.blender.geometry import new_mesh
from point2skeleton_addon.blender.objects import skeleton_object
from point2skeleton_addon.core import SkeletalMesh, SkeletonizeOptions, skeletonize
from point2skeleton_addon.core.surface.prepare import sample_surface
from tests.support import characters
from tools import evaluate_shapes, metrics, render


def _place(vertices: np.ndarray, skel: SkeletalMesh, faces: np.ndarray, offset, scene) -> None:
    surf = bpy.data.objects.new("surface", new_mesh("surface", vertices + offset, faces=faces))
    scene.collection.objects.link(surf)
    surf.color = (0.55, 0.6, 0.7, 1)
    surf.data.materials.append(render.material("surface", surf.color))
    moved = SkeletalMesh(skel.centers + np.asarray(offset, np.float32), skel.radii, skel.edges, skel.faces)
    sk = skeleton_object("skeleton", moved, scene, {})
    render.skeleton_look(sk, 0.005)
    sk.color = (0.95, 0.35, 0.05, 1)
    sk.data.materials.append(render.material("skeleton", sk.color))


def render_shapes(names: list[str], output: Path, size: tuple[int, int], noise: float = 0.0, floaters: int = 0) -> Path:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    x = 0.0
    for name in names:
        if name in evaluate_shapes.THIN_PARTS:
            mesh = evaluate_shapes.parts_union(*evaluate_shapes.THIN_PARTS[name])
        else:
            mesh = characters.make(name, 20000)
        turn = np.radians(55.0)  # a three-quarter view: the front and the left side
        rz = np.array([[np.cos(turn), -np.sin(turn), 0], [np.sin(turn), np.cos(turn), 0], [0, 0, 1]])
        v = (np.asarray(mesh.vertices) - mesh.bounds.mean(0)) @ rz.T
        v /= float(np.ptp(v, axis=0).max())  # every shape 1 unit across its longest side
        f = np.asarray(mesh.faces)
        pts, _ = sample_surface(v, f, 2000, seed=0)
        diagonal = float(np.linalg.norm(np.ptp(v, axis=0)))
        pts = metrics.scatter(pts, noise, diagonal)  # with --noise, a scan's points and mesh (drawn as they are)
        scan = metrics.bumpy(type(mesh)(v, f, process=False), noise, diagonal)
        width = float(np.ptp(v[:, 0]))
        clean = type(mesh)(v, f, process=False)
        rows = [(scan, scan, True), (pts, clean, True)]
        if floaters:  # the same floating cloud, its floaters kept (top) and ignored (bottom)
            rows = [(metrics.floaters(pts, floaters), clean, ignore) for ignore in (False, True)]
        for row, (data, surface, ignore) in enumerate(rows):
            offset = (x + width / 2, 0, -1.2 * row)
            skel = skeletonize(data, options=SkeletonizeOptions(ignore_strays=ignore))
            _place(np.asarray(surface.vertices), skel, np.asarray(surface.faces), offset, scene)
        x += width + 0.25
    coords = np.concatenate([np.array([o.matrix_world @ Vector(c) for c in o.bound_box]) for o in scene.objects])
    lo, hi = coords.min(0), coords.max(0)
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 1.08 * max(hi[0] - lo[0], (hi[2] - lo[2]) * size[0] / size[1])
    scene.collection.objects.link(cam)
    center = Vector(((lo + hi) / 2).tolist())
    direction = Vector((0.25, -1.0, 0.2)).normalized()
    cam.location = center + direction * 20
    cam.rotation_euler = (-direction).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    scene.render.engine = "BLENDER_WORKBENCH"
    shading = scene.display.shading
    shading.light = "STUDIO"
    shading.color_type = "OBJECT"
    shading.show_xray = True
    shading.xray_alpha = 0.35
    return render.write_still(scene, size, output)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--output", type=Path, default=Path("docs/shapes.png"))
    p.add_argument(
        "--shapes",
        nargs="+",
        default=["cow", "human", "bird", "cat"],
        choices=[*characters.NAMES, *evaluate_shapes.THIN_PARTS],
    )
    p.add_argument("--size", type=int, nargs=2, default=(1600, 700))
    p.add_argument(
        "--noise",
        type=float,
        default=0.0,
        help="the input as a scan's (share of the diagonal): the samples scattered, the mesh bumpy (metrics.bumpy)",
    )
    p.add_argument("--floaters", type=int, default=0, help="both rows bare, with this many floaters: kept, ignored")
    args = p.parse_args(argv)
    print(f"wrote {render_shapes(args.shapes, args.output, tuple(args.size), args.noise, args.floaters)}")


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else None)
