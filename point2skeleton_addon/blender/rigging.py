"""Armatures from skeletal meshes, skinning, and the Skin-modifier handoff (Blender side).

The bones and the surface weights are computed by ``core.rig``; this module only turns them
into Blender data.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any

import bpy
import numpy as np

from ..core.errors import InputError
from .context import scene_of, view_layer_of
from .geometry import get_point_float, mesh_data, mesh_triangles, world_vertices
from .objects import RADIUS, armature_object, remove_objects, skeleton_from_object

if TYPE_CHECKING:
    from ..core.rig import Rig, RigOptions

IMPLAUSIBLE = 0.01  # bone heat is kept when at most this fraction of vertices is unweighted or off-limb
WEIGHT_LEVELS = 64  # surface weights are written in this many steps, one vertex-group call each


def vertex_group_weights(obj: bpy.types.Object, names: list[str]) -> np.ndarray:
    """The ``(M, B)`` weights of the mesh's vertices in the vertex groups named ``names`` (0
    where a vertex is not in a group, or a group is missing).

    Read in one evaluation of a geometry-nodes modifier that stores every group as a point
    attribute, then one ``foreach_get`` per group: Blender has no array access to vertex
    groups, and the loop over each vertex's groups costs about four times as much (50k
    vertices, 4 groups each). The loop stays for an object outside the view layer, or a group
    named like one of the mesh's attributes."""
    mesh = mesh_data(obj)
    present = [n for n in names if n in obj.vertex_groups]
    w = np.zeros((len(mesh.vertices), len(names)))
    if not present:
        return w
    if any(n in mesh.attributes for n in present) or obj.name not in view_layer_of(bpy.context).objects:
        return _looped_weights(obj, names)
    tree: Any = bpy.data.node_groups.new("p2s_read_weights", "GeometryNodeTree")  # stubs: untyped nodes
    modifier: Any = obj.modifiers.new("p2s_read_weights", "NODES")
    shown = [(m, m.show_viewport) for m in obj.modifiers if m != modifier]
    try:
        tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
        tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
        geometry = tree.nodes.new("NodeGroupInput").outputs[0]
        for k, name in enumerate(present):
            read: Any = tree.nodes.new("GeometryNodeInputNamedAttribute")
            read.data_type = "FLOAT"
            read.inputs["Name"].default_value = name
            store: Any = tree.nodes.new("GeometryNodeStoreNamedAttribute")
            store.data_type, store.domain = "FLOAT", "POINT"
            store.inputs["Name"].default_value = f"p2s_weight_{k}"
            tree.links.new(geometry, store.inputs["Geometry"])
            tree.links.new(read.outputs["Attribute"], store.inputs["Value"])
            geometry = store.outputs["Geometry"]
        tree.links.new(geometry, tree.nodes.new("NodeGroupOutput").inputs[0])
        modifier.node_group = tree
        for m, _ in shown:  # the groups of the mesh as it is, not as other modifiers deform it
            m.show_viewport = False
        evaluated = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        result = evaluated.to_mesh()
        try:
            if len(result.vertices) != len(w):
                return _looped_weights(obj, names)
            buf = np.empty(len(w), dtype=np.float32)
            for k, name in enumerate(present):
                attribute: Any = result.attributes[f"p2s_weight_{k}"]
                attribute.data.foreach_get("value", buf)
                w[:, names.index(name)] = buf
        finally:
            evaluated.to_mesh_clear()
    finally:
        obj.modifiers.remove(modifier)
        bpy.data.node_groups.remove(tree)
        for m, state in shown:
            m.show_viewport = state
    return w


def _looped_weights(obj: bpy.types.Object, names: list[str]) -> np.ndarray:
    """``vertex_group_weights`` read vertex by vertex."""
    column = {g.index: names.index(g.name) for g in obj.vertex_groups if g.name in names}
    vertices = mesh_data(obj).vertices
    w = np.zeros((len(vertices), len(names)))
    for v in vertices:
        for g in v.groups:
            if g.group in column:
                w[v.index, column[g.group]] = g.weight
    return w


def _write_weights(obj: bpy.types.Object, names: list[str], weights: np.ndarray) -> None:
    """Vertex groups from a dense ``(M, B)`` weight matrix, quantized to WEIGHT_LEVELS steps."""
    for g in list(obj.vertex_groups):
        if g.name in names:
            obj.vertex_groups.remove(g)
    q = np.round(weights * WEIGHT_LEVELS).astype(np.int64)
    best = weights.argmax(1)
    q[np.arange(len(q)), best] = np.maximum(q[np.arange(len(q)), best], 1)  # no vertex left out
    for b, name in enumerate(names):
        group = obj.vertex_groups.new(name=name)
        col = q[:, b]
        for level in np.unique(col[col > 0]).tolist():
            group.add(np.flatnonzero(col == level).tolist(), level / WEIGHT_LEVELS, "REPLACE")


def skin(
    context: bpy.types.Context, armature: bpy.types.Object, target: bpy.types.Object, rig: Rig, method: str = "AUTO"
) -> str:
    """Parent ``target`` to ``armature`` and weight it: Blender's automatic (bone heat) weights,
    falling back to the rig's surface weights when bone heat leaves a vertex unweighted or
    gives more than 1 % of the vertices to the bones of another limb
    (``core.rig.implausible_weights``). Returns the method used: "automatic" or "surface";
    ``armature["p2s_skinning_note"]`` says why bone heat was not kept, in numbers."""
    from ..core.rig import implausible_weights

    view_layer = view_layer_of(context)
    for obj in scene_of(context).objects:
        obj.select_set(False)
    target.select_set(True)
    armature.select_set(True)
    view_layer.objects.active = armature
    names = rig.bones.names
    used = "surface"
    if method == "AUTO":
        bpy.ops.object.parent_set(type="ARMATURE_AUTO")
        heat = vertex_group_weights(target, names)
        off = float(implausible_weights(rig, heat).mean())
        armature["p2s_heat_off_limb"] = off  # the share of vertices bone heat got wrong
        if off <= IMPLAUSIBLE:
            used = "automatic"
            armature["p2s_skinning_note"] = ""
        else:
            empty = int((heat.sum(1) <= 0).sum())
            why = f"left {empty} of {len(heat)} vertices unweighted" if empty else ""
            wrong = off - empty / max(len(heat), 1)
            if wrong > 0:
                share = f"put over a quarter of the weight of {100 * wrong:.1f} % of the vertices on another limb"
                why += (" and " if why else "") + share
            armature["p2s_skinning_note"] = f"bone heat {why}: the rig's surface weights are used instead"
    else:
        bpy.ops.object.parent_set(type="ARMATURE_NAME")
        armature["p2s_skinning_note"] = ""
    if used == "surface":
        _write_weights(target, names, rig.weights)
    return used


def remove_rig(target: bpy.types.Object | None, armature: bpy.types.Object) -> None:
    """Undo a previous rig: the target's Armature modifiers and vertex groups for its bones,
    its parenting (keeping its world placement), then the armature itself."""
    data = armature.data
    if not isinstance(data, bpy.types.Armature):
        raise InputError(f"'{armature.name}' is not an armature object")
    if target is not None:
        for mod in [m for m in target.modifiers if isinstance(m, bpy.types.ArmatureModifier) and m.object == armature]:
            target.modifiers.remove(mod)
        bones = {b.name for b in data.bones}
        for g in [g for g in target.vertex_groups if g.name in bones]:
            target.vertex_groups.remove(g)
        if target.parent == armature:
            world = target.matrix_world.copy()
            target.parent = None
            target.matrix_world = world
    bpy.data.objects.remove(armature, do_unlink=True)
    if data.users == 0:
        bpy.data.armatures.remove(data)


def rig_from_skeleton(
    context: bpy.types.Context,
    skeleton: bpy.types.Object,
    source: bpy.types.Object | None,
    envelope: bpy.types.Object | None = None,
    options: RigOptions | None = None,
    method: str = "AUTO",
    rig: Rig | None = None,
) -> tuple[bpy.types.Object, bpy.types.Object, str]:
    """Build ``<source>_rig`` for the source mesh (or the envelope when the source is only
    points; an envelope is built from ``skeleton`` if there is none) and skin it; a previous
    ``<source>_rig`` is replaced.

    ``rig``: the rig already computed from that surface (the operator's worker), else built here.

    Returns ``(armature, skinned object, method)``. Raises ``InputError`` for an unusable mesh
    or skeleton (or more limbs than ``options.max_bones``); nothing is left behind on failure,
    and the previous rig stays when the new one cannot be computed.
    """
    from ..core.envelope.build import envelope as make_envelope
    from ..core.rig import RigOptions, build_rig
    from .objects import envelope_object

    base = source.name if source is not None else skeleton.name.removesuffix("_skeleton")
    made: list[bpy.types.Object] = []
    try:
        if source is not None and isinstance(source.data, bpy.types.Mesh) and len(source.data.polygons) > 0:
            target = source
        elif envelope is not None:
            target = envelope
        else:
            skel = skeleton_from_object(skeleton)
            if skel.num_vertices == 0:
                raise InputError("the skeletal mesh is empty")
            if len(skel.edges) == 0 and len(skel.faces) == 0:
                raise InputError("the skeletal mesh has no edges or faces to build an envelope along")
            target = envelope_object(base, make_envelope(skel), scene_of(context), {"p2s_source": base})
            made.append(target)
        if rig is None:
            rig = build_rig(world_vertices(target), mesh_triangles(mesh_data(target)), options or RigOptions())
        old = bpy.data.objects.get(f"{base}_rig")
        if old is not None and old.type == "ARMATURE":
            remove_rig(target, old)
        bones = rig.bones
        armature, _ = armature_object(
            f"{base}_rig",
            skeleton.users_collection[0],
            bones.heads,
            bones.tails,
            list(bones.names),
            bones.parents,
            ups=bones.ups,
            deform=bones.deform,
        )
        made.append(armature)
        armature["p2s_source"] = base
        armature["p2s_orientation"] = orientation(rig)
        used = skin(context, armature, target, rig, method)
        save_roles(armature, rig)
        armature["p2s_skinning"] = used
    except Exception:
        remove_objects(made)
        raise
    return armature, target, used


def save_roles(armature: bpy.types.Object, rig: Rig) -> None:
    """Save the role mapping with the armature: each bone's role (its generic name) on the bone
    (``p2s_role``), the mapping role -> name as applied (``p2s_roles``, JSON, editable) and each
    naming scheme's mapping (``p2s_namings``), so that Apply Names can rename the bones later."""
    data = armature.data
    assert isinstance(data, bpy.types.Armature)
    roles = {role: name for role, name in rig.roles.items() if name in data.bones}  # Blender drops 0-length bones
    for role, name in roles.items():
        data.bones[name]["p2s_role"] = role
    armature["p2s_roles"] = json.dumps(roles)  # each bone's role (its generic name) -> its name
    armature["p2s_namings"] = json.dumps(
        {k: {r: n for r, n in m.items() if r in roles} for k, m in rig.namings.items()}
    )


def saved_mapping(armature: bpy.types.Object, naming: str = "SAVED", prefix: bool = False) -> dict[str, str]:
    """The role -> name mapping to apply: the armature's saved ``p2s_roles`` as the user left it
    (``"SAVED"``), or a naming scheme's (``"RIGIFY"``, ``"MIXAMO"``, ``"GENERIC"``; ``prefix``
    puts ``mixamorig:`` before Mixamo's names). ``InputError`` when the armature has no saved
    roles, the mapping is not a JSON object of names, or two roles get the same name."""
    data = armature.data
    if not isinstance(data, bpy.types.Armature) or "p2s_roles" not in armature:
        raise InputError(f"'{armature.name}' has no saved roles: make it with Armature from Skeleton")
    key = "p2s_roles" if naming == "SAVED" else "p2s_namings"
    try:
        mapping = json.loads(str(armature.get(key, "{}")))
    except json.JSONDecodeError as e:
        raise InputError(f"'{armature.name}'s {key} is not valid JSON: {e}") from None
    if naming != "SAVED":
        if not isinstance(mapping, dict) or naming not in mapping:
            raise InputError(f"'{armature.name}' has no {naming} names saved")
        mapping = mapping[naming]
        if prefix and naming == "MIXAMO":
            mapping = {role: f"mixamorig:{name}" for role, name in mapping.items()}
    if not isinstance(mapping, dict) or not all(isinstance(v, str) and v.strip() for v in mapping.values()):
        raise InputError(f"'{armature.name}'s p2s_roles must map each role to a non-empty bone name")
    roles = {b.get("p2s_role") for b in data.bones}
    unknown = sorted(set(mapping) - roles)
    if unknown:
        raise InputError(f"'{armature.name}' has no bone with the role {', '.join(unknown)}")
    final = {b.get("p2s_role"): mapping.get(b.get("p2s_role"), b.name) for b in data.bones}
    names = list(final.values())
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise InputError(f"two bones would be named {', '.join(twice)}: each role needs its own name")
    return {str(role): name for role, name in final.items()}


def apply_names(armature: bpy.types.Object, naming: str = "SAVED", prefix: bool = False) -> int:
    """Rename the armature's bones by role (``saved_mapping``), their vertex groups with them
    (Blender renames the groups of the meshes it deforms), and save the mapping as applied.
    Returns how many bones changed name. ``InputError`` (nothing renamed) for a bad mapping."""
    mapping = saved_mapping(armature, naming, prefix)
    data = armature.data
    assert isinstance(data, bpy.types.Armature)
    bones = [b for b in data.bones if b.get("p2s_role") in mapping and b.name != mapping[b.get("p2s_role")]]
    for k, b in enumerate(bones):  # through unique names first, so that no new name clashes
        b.name = f"p2s_renaming_{k}"
    for b in bones:
        b.name = mapping[b["p2s_role"]]
    armature["p2s_roles"] = json.dumps(mapping)
    return len(bones)


def rigged_armature(context: bpy.types.Context) -> bpy.types.Object | None:
    """The active object where it is an armature this extension rigged (its roles saved with it:
    ``save_roles``), else ``None``: what Apply Names and Rigify Metarig work on."""
    obj = context.active_object
    return obj if obj is not None and obj.type == "ARMATURE" and "p2s_roles" in obj else None


class P2S_OT_apply_names(bpy.types.Operator):
    """Rename the active rig's bones by role: the mapping saved with it (its p2s_roles, editable) or a scheme"""

    bl_idname = "point2skeleton.apply_names"
    bl_label = "Apply Names"
    bl_options = {"REGISTER", "UNDO"}

    naming: bpy.props.EnumProperty(  # pyright: ignore[reportInvalidTypeForm]
        name="Names",
        items=(
            ("SAVED", "Saved Mapping", "The armature's p2s_roles (role -> name, JSON), as edited"),
            ("RIGIFY", "Rigify", "Rigify's metarig names"),
            ("MIXAMO", "Mixamo", "Mixamo's names"),
            ("GENERIC", "Generic", "Chain names"),
        ),
        default="SAVED",
    )
    mixamo_prefix: bpy.props.BoolProperty(  # pyright: ignore[reportInvalidTypeForm]
        name="Mixamo Prefix", description="Mixamo names start with 'mixamorig:'", default=False
    )

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return rigged_armature(context) is not None

    def execute(self, context: bpy.types.Context) -> set[str]:
        armature = rigged_armature(context)
        assert armature is not None
        try:
            changed = apply_names(armature, str(self.naming), bool(self.mixamo_prefix))
        except InputError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, f"{changed} bones renamed")
        return {"FINISHED"}


def orientation(rig: Rig) -> str:
    """The character's up and facing as found (or given): ``"up +Z, facing -Y"``."""
    from ..core.rig.frame import axis_name

    return f"up {axis_name(rig.up)}, facing {axis_name(rig.forward)}"


def skin_modifier_handoff(skeleton: bpy.types.Object) -> bpy.types.Modifier:
    """Copy ``radius`` into the Skin modifier's vertex radii, mark one root per connected part
    (its largest sphere) and add a Skin modifier, ready for Blender's Create Armature.
    ``InputError`` (before anything changes) for a mesh without radii or edges."""
    from ..core.rig import component_roots

    mesh = mesh_data(skeleton)
    r = get_point_float(mesh, RADIUS)
    if r is None:
        raise InputError(f"'{skeleton.name}' has no '{RADIUS}' attribute: run Skeletonize first")
    if len(mesh.edges) == 0:
        raise InputError(f"'{skeleton.name}' has no edges for the Skin modifier to follow")
    skel = skeleton_from_object(skeleton)
    mod = skeleton.modifiers.get("Skin") or skeleton.modifiers.new("Skin", "SKIN")
    layer = mesh.skin_vertices[0].data
    layer.foreach_set("radius", np.repeat(r, 2))
    roots = np.zeros(len(mesh.vertices), dtype=bool)
    roots[component_roots(skel)] = True
    layer.foreach_set("use_root", roots)
    mesh.update()
    return mod
