"""Blender objects for skeletal meshes and envelopes (both ways: made from and read back into
core types), their collection, and the sphere-preview node group."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import bpy
import numpy as np

from ..core.skeletal_mesh import SkeletalMesh, face_edges
from .geometry import get_point_float, new_mesh, set_point_float, world_geometry, world_vertices

if TYPE_CHECKING:
    import trimesh

COLLECTION = "Skeletons"
RADIUS = "radius"
PREVIEW_GROUP = "Point2Skeleton Sphere Preview"
PREVIEW_MODIFIER = "Sphere Preview"


def collection(name: str, scene: bpy.types.Scene) -> bpy.types.Collection:
    """The named collection, created and linked to the scene when missing."""
    coll = bpy.data.collections.get(name)
    if coll is None:
        coll = bpy.data.collections.new(name)
    if coll.name not in scene.collection.children and scene.collection.children.get(coll.name) is None:
        scene.collection.children.link(coll)
    return coll


def skeleton_object(name: str, skel: SkeletalMesh, scene: bpy.types.Scene, props: dict) -> bpy.types.Object:
    """A mesh object ``<name>_skeleton``: vertices at the centers, curve edges and faces, the
    float POINT attribute ``radius``, and ``props`` as custom properties. World placement is
    identity: the centers are already in world space."""
    mesh = new_mesh(f"{name}_skeleton", skel.centers, skel.edges, skel.faces)
    set_point_float(mesh, RADIUS, skel.radii)
    obj = bpy.data.objects.new(f"{name}_skeleton", mesh)
    for key, value in props.items():
        obj[key] = value
    collection(COLLECTION, scene).objects.link(obj)
    return obj


def skeleton_from_object(obj: bpy.types.Object) -> SkeletalMesh:
    """Read a ``*_skeleton`` mesh object back into a ``SkeletalMesh`` (world space): the
    inverse of ``skeleton_object``. Raises ``InputError`` without the ``radius`` attribute."""
    from ..core.errors import InputError

    mesh = obj.data
    radii = get_point_float(mesh, RADIUS)
    if radii is None:
        raise InputError(f"'{obj.name}' has no float point attribute '{RADIUS}'")
    m = np.array(obj.matrix_world)
    scale = float(np.cbrt(abs(np.linalg.det(m[:3, :3])))) or 1.0
    edges = np.empty(len(mesh.edges) * 2, dtype=np.int64)
    mesh.edges.foreach_get("vertices", edges)
    mesh.calc_loop_triangles()
    tris = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int64)
    mesh.loop_triangles.foreach_get("vertices", tris)
    tris = tris.reshape(-1, 3)
    n = len(mesh.vertices)
    edges = edges.reshape(-1, 2)
    key = np.sort(edges, axis=1) @ [n, 1]
    curve = edges[~np.isin(key, face_edges(tris) @ [n, 1])]
    return SkeletalMesh(world_vertices(obj), radii * scale, curve, tris)


def envelope_object(name: str, env: trimesh.Trimesh, scene: bpy.types.Scene, props: dict) -> bpy.types.Object:
    """A mesh object ``<name>_envelope`` from a trimesh surface."""
    mesh = new_mesh(f"{name}_envelope", np.asarray(env.vertices), faces=np.asarray(env.faces))
    for poly in mesh.polygons:
        poly.use_smooth = True
    obj = bpy.data.objects.new(f"{name}_envelope", mesh)
    for key, value in props.items():
        obj[key] = value
    collection(COLLECTION, scene).objects.link(obj)
    return obj


def export_mesh_object(obj: bpy.types.Object, path: str | Path) -> None:
    """Write a mesh object's world-space triangles (modifiers applied) as PLY, OBJ or STL (trimesh)."""
    import trimesh

    vertices, tris = world_geometry(obj, bpy.context.evaluated_depsgraph_get())
    trimesh.Trimesh(vertices, tris, process=False).export(path)


def geometry_node_group(name: str) -> tuple[bpy.types.NodeTree, bpy.types.Node, bpy.types.Node]:
    """A new Geometry Nodes group with one geometry input and output: (group, input, output)."""
    group = bpy.data.node_groups.new(name, "GeometryNodeTree")
    group.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    group.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    return group, group.nodes.new("NodeGroupInput"), group.nodes.new("NodeGroupOutput")


def _preview_group() -> bpy.types.NodeTree:
    group = bpy.data.node_groups.get(PREVIEW_GROUP)
    if group is not None:
        return group
    group, inp, out = geometry_node_group(PREVIEW_GROUP)
    nodes, links = group.nodes, group.links
    sphere = nodes.new("GeometryNodeMeshUVSphere")
    sphere.inputs["Segments"].default_value = 24
    sphere.inputs["Rings"].default_value = 12
    sphere.inputs["Radius"].default_value = 1.0
    radius = nodes.new("GeometryNodeInputNamedAttribute")
    radius.data_type = "FLOAT"
    radius.inputs["Name"].default_value = RADIUS
    instance = nodes.new("GeometryNodeInstanceOnPoints")
    join = nodes.new("GeometryNodeJoinGeometry")
    links.new(inp.outputs[0], instance.inputs["Points"])
    links.new(sphere.outputs["Mesh"], instance.inputs["Instance"])
    links.new(radius.outputs["Attribute"], instance.inputs["Scale"])
    links.new(inp.outputs[0], join.inputs[0])
    links.new(instance.outputs["Instances"], join.inputs[0])
    links.new(join.outputs[0], out.inputs[0])
    for i, node in enumerate((inp, sphere, radius, instance, join, out)):
        node.location = (200 * i, 0)
    return group


def add_sphere_preview(obj: bpy.types.Object) -> bpy.types.Modifier:
    """A Geometry Nodes modifier that shows a sphere of the ``radius`` attribute at each vertex."""
    mod = obj.modifiers.get(PREVIEW_MODIFIER) or obj.modifiers.new(PREVIEW_MODIFIER, "NODES")
    mod.node_group = _preview_group()
    return mod


def remove_objects(objects: Iterable[bpy.types.Object]) -> None:
    """Delete objects and their now-unused meshes (cleanup after a failed run)."""
    for obj in objects:
        data = obj.data
        bpy.data.objects.remove(obj, do_unlink=True)
        if isinstance(data, bpy.types.Mesh) and data.users == 0:
            bpy.data.meshes.remove(data)
