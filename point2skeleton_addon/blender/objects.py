"""Blender objects for skeletal meshes and envelopes, and the sphere-preview node group."""

from __future__ import annotations

import bpy
import numpy as np

from .geometry import collection, new_mesh, set_point_float

COLLECTION = "Skeletons"
RADIUS = "radius"
PREVIEW_GROUP = "Point2Skeleton Sphere Preview"
PREVIEW_MODIFIER = "Sphere Preview"


def skeleton_object(name: str, skel, scene: bpy.types.Scene, props: dict) -> bpy.types.Object:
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


def envelope_object(name: str, env, scene: bpy.types.Scene, props: dict) -> bpy.types.Object:
    """A mesh object ``<name>_envelope`` from a trimesh surface."""
    mesh = new_mesh(f"{name}_envelope", np.asarray(env.vertices), faces=np.asarray(env.faces))
    for poly in mesh.polygons:
        poly.use_smooth = True
    obj = bpy.data.objects.new(f"{name}_envelope", mesh)
    for key, value in props.items():
        obj[key] = value
    collection(COLLECTION, scene).objects.link(obj)
    return obj


def geometry_node_group(name: str):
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


def remove_objects(objects) -> None:
    """Delete objects and their now-unused meshes (cleanup after a failed run)."""
    for obj in objects:
        data = obj.data
        bpy.data.objects.remove(obj, do_unlink=True)
        if isinstance(data, bpy.types.Mesh) and data.users == 0:
            bpy.data.meshes.remove(data)
