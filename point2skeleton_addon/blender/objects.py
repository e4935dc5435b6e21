"""Blender objects for skeletal meshes and envelopes (both ways: made from and read back into
core types), their collection, and the sphere-preview node group."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import bpy
import numpy as np

from ..core.errors import InputError, InternalError
from ..core.skeleton.skeletal_mesh import SkeletalMesh, face_edges
from .context import view_layer_of
from .geometry import get_point_float, mesh_data, new_mesh, set_point_float, world_geometry, world_vertices

if TYPE_CHECKING:
    import trimesh

COLLECTION = "Skeletons"
RADIUS = "radius"
ENVELOPE_RADIUS = "envelope_radius"  # the envelope's radii, fitted to the surface (SkeletalMesh.envelope_radii)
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


def skeleton_object(name: str, skel: SkeletalMesh, scene: bpy.types.Scene, props: dict[str, Any]) -> bpy.types.Object:
    """A mesh object ``<name>_skeleton``: vertices at the centers, curve edges and faces, the
    float POINT attribute ``radius`` (and ``envelope_radius`` where the skeletal mesh has envelope
    radii), and ``props`` as custom properties. World placement is identity: the centers are
    already in world space."""
    mesh = new_mesh(f"{name}_skeleton", skel.centers, skel.edges, skel.faces)
    set_point_float(mesh, RADIUS, skel.radii)
    if skel.envelope_radii is not None:
        set_point_float(mesh, ENVELOPE_RADIUS, skel.envelope_radii)
    obj = bpy.data.objects.new(f"{name}_skeleton", mesh)
    for key, value in props.items():
        obj[key] = value
    collection(COLLECTION, scene).objects.link(obj)
    return obj


def skeleton_from_object(obj: bpy.types.Object) -> SkeletalMesh:
    """Read a ``*_skeleton`` mesh object back into a ``SkeletalMesh`` (world space): the
    inverse of ``skeleton_object``, with the envelope radii where it has them. Raises
    ``InputError`` for an object that is not a mesh or has no ``radius`` attribute."""
    mesh = mesh_data(obj)
    radii = get_point_float(mesh, RADIUS)
    fitted = get_point_float(mesh, ENVELOPE_RADIUS)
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
    return SkeletalMesh(world_vertices(obj), radii * scale, curve, tris, None if fitted is None else fitted * scale)


def envelope_object(name: str, env: trimesh.Trimesh, scene: bpy.types.Scene, props: dict[str, Any]) -> bpy.types.Object:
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
    interface = group.interface
    if interface is None:  # every node tree has one; the stubs say it may not
        raise InternalError(f"node group '{group.name}' has no interface")
    interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    return group, group.nodes.new("NodeGroupInput"), group.nodes.new("NodeGroupOutput")


def _set_input(node: bpy.types.Node, name: str, value: float | str) -> None:
    """Set the default value of a node's input socket."""
    # The stubs type inputs[name] as the base NodeSocket, which has no default_value (each data
    # socket type, known only at run time, has its own).
    node.inputs[name].default_value = value  # pyright: ignore[reportAttributeAccessIssue]


def _preview_group() -> bpy.types.NodeTree:
    group = bpy.data.node_groups.get(PREVIEW_GROUP)
    if group is not None:
        return group
    group, inp, out = geometry_node_group(PREVIEW_GROUP)
    nodes, links = group.nodes, group.links
    sphere = nodes.new("GeometryNodeMeshUVSphere")
    _set_input(sphere, "Segments", 24)
    _set_input(sphere, "Rings", 12)
    _set_input(sphere, "Radius", 1.0)
    radius = nodes.new("GeometryNodeInputNamedAttribute")
    cast("bpy.types.GeometryNodeInputNamedAttribute", radius).data_type = "FLOAT"
    _set_input(radius, "Name", RADIUS)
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


def add_sphere_preview(obj: bpy.types.Object) -> bpy.types.NodesModifier:
    """A Geometry Nodes modifier that shows a sphere of the ``radius`` attribute at each vertex."""
    mod = obj.modifiers.get(PREVIEW_MODIFIER) or obj.modifiers.new(PREVIEW_MODIFIER, "NODES")
    if not isinstance(mod, bpy.types.NodesModifier):
        raise InputError(f"'{obj.name}' has a '{PREVIEW_MODIFIER}' modifier that is not a Geometry Nodes one")
    mod.node_group = _preview_group()
    return mod


def remove_objects(objects: Iterable[bpy.types.Object]) -> None:
    """Delete objects and what only they used: their meshes or armatures, and the actions that
    animated them or their shape keys (cleanup after a failed run, or of a replaced result)."""
    for obj in list(objects):
        data = obj.data
        actions = [obj.animation_data.action] if obj.animation_data and obj.animation_data.action else []
        keys = data.shape_keys if isinstance(data, bpy.types.Mesh) else None
        if keys is not None and keys.animation_data and keys.animation_data.action:
            actions.append(keys.animation_data.action)
        bpy.data.objects.remove(obj, do_unlink=True)
        if isinstance(data, bpy.types.Mesh) and data.users == 0:
            bpy.data.meshes.remove(data)
        elif isinstance(data, bpy.types.Armature) and data.users == 0:
            bpy.data.armatures.remove(data)
        for action in actions:
            if action.users == 0:
                bpy.data.actions.remove(action)


def armature_object(
    name: str,
    collection: bpy.types.Collection,
    heads: np.ndarray,
    tails: np.ndarray,
    names: list[str],
    parents: np.ndarray,
    ups: np.ndarray | None = None,
    deform: np.ndarray | None = None,
    connect: bool = True,
) -> tuple[bpy.types.Object, list[str]]:
    """An armature object in ``collection`` with bones from ``heads``/``tails`` ``(B, 3)`` (world
    units), ``names`` and ``parents`` ``(B,)`` (-1: a root), rolled towards ``ups`` ``(B, 3)`` and
    deforming as ``deform`` ``(B,)`` says (all, without it); a bone whose head is its parent's tail
    is connected when ``connect``. Built in edit mode, the active object restored. Returns the
    object and the bones' names as Blender made them (a name taken twice gets ``.001``)."""
    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    collection.objects.link(obj)
    view_layer = view_layer_of(bpy.context)
    previous = view_layer.objects.active
    view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        edit = [arm.edit_bones.new(n) for n in names]
        for i, eb in enumerate(edit):
            eb.head, eb.tail = heads[i].tolist(), tails[i].tolist()
            if ups is not None:
                eb.align_roll(ups[i].tolist())
            eb.use_deform = True if deform is None else bool(deform[i])
        for i, p in enumerate(np.asarray(parents).tolist()):
            if p >= 0:
                edit[i].parent = edit[p]
                edit[i].use_connect = connect and bool(np.allclose(tails[p], heads[i]))
        made = [eb.name for eb in edit]
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
        view_layer.objects.active = previous
    return obj, made
