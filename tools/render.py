"""Render a source point cloud, its skeletal mesh and its envelope side by side (bpy, headless).

    python -m tools.render --points tools/samples/chair.ply --skeleton out/chair_skeleton.ply \
        --envelope out/chair_envelope.ply --output out/chair.png [--engine CYCLES]

Workbench (default) or Cycles on the CPU; EEVEE is too slow without a GPU.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import bpy
import numpy as np
import trimesh
from mathutils import Vector

from point2skeleton_addon.blender.geometry import new_mesh
from point2skeleton_addon.blender.objects import add_sphere_preview, geometry_node_group, skeleton_object
from point2skeleton_addon.core.skeleton.skeletal_mesh import SkeletalMesh
from point2skeleton_addon.core.surface.io import read_geometry


def _use_nodes(block: bpy.types.Material | bpy.types.World) -> None:
    """Give a new material or world its shader nodes: Blender 4.x needs ``use_nodes``; 5.0 always
    has them and deprecates the switch (a warning on each use)."""
    if bpy.app.version < (5, 0, 0):
        block.use_nodes = True


def material(name: str, rgba) -> bpy.types.Material:
    """A material of colour ``rgba`` (RGBA in 0-1) for Workbench (its diffuse colour) and Cycles
    (its Principled BSDF)."""
    mat = bpy.data.materials.new(name)
    mat.diffuse_color = rgba
    _use_nodes(mat)
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    if bsdf is not None:
        bsdf.inputs["Base Color"].default_value = rgba
        bsdf.inputs["Roughness"].default_value = 0.5
    return mat


def _points_object(points: np.ndarray, radius: float) -> bpy.types.Object:
    """The cloud as small spheres (a Geometry Nodes instance per point)."""
    obj = bpy.data.objects.new("points", new_mesh("points", points))
    bpy.context.scene.collection.objects.link(obj)
    group, inp, out = geometry_node_group("points as spheres")
    n = group.nodes
    sphere = n.new("GeometryNodeMeshIcoSphere")
    sphere.inputs["Radius"].default_value = radius
    sphere.inputs["Subdivisions"].default_value = 1
    inst = n.new("GeometryNodeInstanceOnPoints")
    group.links.new(inp.outputs[0], inst.inputs["Points"])
    group.links.new(sphere.outputs["Mesh"], inst.inputs["Instance"])
    group.links.new(inst.outputs["Instances"], out.inputs[0])
    obj.modifiers.new("spheres", "NODES").node_group = group
    return obj


def skeleton_look(obj: bpy.types.Object, tube: float) -> None:
    """Curve edges as tubes, faces as they are (a Geometry Nodes modifier before the spheres)."""
    group, inp, out = geometry_node_group("skeleton look")
    n = group.nodes
    to_curve = n.new("GeometryNodeMeshToCurve")
    circle = n.new("GeometryNodeCurvePrimitiveCircle")
    circle.inputs["Radius"].default_value = tube
    to_mesh = n.new("GeometryNodeCurveToMesh")
    join = n.new("GeometryNodeJoinGeometry")
    group.links.new(inp.outputs[0], to_curve.inputs["Mesh"])
    group.links.new(to_curve.outputs["Curve"], to_mesh.inputs["Curve"])
    group.links.new(circle.outputs["Curve"], to_mesh.inputs["Profile Curve"])
    group.links.new(inp.outputs[0], join.inputs[0])
    group.links.new(to_mesh.outputs["Mesh"], join.inputs[0])
    group.links.new(join.outputs[0], out.inputs[0])
    mod = obj.modifiers.new("look", "NODES")
    mod.node_group = group


def render(
    points: Path,
    skeleton: Path,
    envelope: Path | None,
    output: Path,
    engine: str,
    size: tuple[int, int],
    sphere_alpha: bool = False,
) -> Path:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    source = read_geometry(points)[0] if points.suffix != ".npy" else np.load(points)
    if isinstance(source, trimesh.Trimesh):  # a mesh is shown by 2000 samples of its surface
        source = trimesh.sample.sample_surface(source, 2000, seed=0)[0]
    pts = np.asarray(source, dtype=float)[:, :3]
    skel = SkeletalMesh.load(skeleton)
    lo, hi = pts.min(0), pts.max(0)
    width = float((hi - lo)[0]) * 1.35
    diag = float(np.linalg.norm(hi - lo))
    center = (lo + hi) / 2

    cloud = _points_object(pts - center, 0.006 * diag)
    cloud.location = (-width, 0, 0)
    cloud.color = (0.25, 0.45, 0.85, 1)
    cloud.data.materials.append(material("cloud", cloud.color))

    shifted = SkeletalMesh(skel.centers - center, skel.radii, skel.edges, skel.faces)
    sk = skeleton_object("result", shifted, scene, {})
    skeleton_look(sk, 0.004 * diag)
    add_sphere_preview(sk)
    sk.modifiers["Sphere Preview"].show_render = sphere_alpha
    sk.modifiers["Sphere Preview"].show_viewport = sphere_alpha
    sk.color = (0.9, 0.45, 0.15, 1)
    sk.data.materials.append(material("skeleton", sk.color))

    if envelope is not None:
        env = trimesh.load(envelope, process=False)
        eobj = bpy.data.objects.new(
            "envelope", new_mesh("envelope", np.asarray(env.vertices) - center, faces=np.asarray(env.faces))
        )
        scene.collection.objects.link(eobj)
        eobj.location = (width, 0, 0)
        eobj.color = (0.75, 0.75, 0.72, 1)
        eobj.data.materials.append(material("envelope", eobj.color))
        for poly in eobj.data.polygons:
            poly.use_smooth = True

    cam_data = bpy.data.cameras.new("camera")
    cam_data.type = "ORTHO"
    cam_data.ortho_scale = max(3 * width * 1.05, 1.25 * diag * size[0] / size[1])
    cam_data.clip_start, cam_data.clip_end = 0.01 * diag, 10 * diag  # a character in centimetres is far from 100 units
    cam = bpy.data.objects.new("camera", cam_data)
    scene.collection.objects.link(cam)
    direction = Vector((0.35, -1.0, 0.45)).normalized()
    cam.location = direction * diag * 4
    cam.rotation_euler = (-direction).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.data.energy = 3.0
    sun.rotation_euler = (0.6, 0.2, 0.8)
    scene.collection.objects.link(sun)
    world = bpy.data.worlds.new("world")
    world.color = (0.9, 0.9, 0.9)
    scene.world = world
    _use_nodes(world)
    bg = world.node_tree.nodes.get("Background")
    if bg is not None:
        bg.inputs["Color"].default_value = (0.95, 0.95, 0.95, 1)
        bg.inputs["Strength"].default_value = 0.8

    if engine == "CYCLES":
        scene.render.engine = "CYCLES"
        scene.cycles.device = "CPU"
        scene.cycles.samples = 32
    else:
        scene.render.engine = "BLENDER_WORKBENCH"
        shading = scene.display.shading
        shading.light = "STUDIO"
        shading.color_type = "OBJECT"
        shading.show_cavity = True
        shading.show_shadows = True
    scene.render.film_transparent = False
    return write_still(scene, size, output)


def write_still(scene: bpy.types.Scene, size: tuple[int, int], output: Path) -> Path:
    """Render ``scene`` at ``size`` pixels (width, height) into the image file ``output``."""
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    output.parent.mkdir(parents=True, exist_ok=True)
    scene.render.filepath = str(output.resolve())
    bpy.ops.render.render(write_still=True)
    return output


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--points", type=Path, required=True)
    p.add_argument("--skeleton", type=Path, required=True)
    p.add_argument("--envelope", type=Path)
    p.add_argument("--output", type=Path, required=True)
    p.add_argument("--engine", choices=["WORKBENCH", "CYCLES"], default="WORKBENCH")
    p.add_argument("--size", type=int, nargs=2, default=(1500, 560))
    args = p.parse_args(argv)
    print(f"wrote {render(args.points, args.skeleton, args.envelope, args.output, args.engine, tuple(args.size))}")


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else None)
