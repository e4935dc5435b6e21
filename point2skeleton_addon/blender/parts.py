"""Segment Parts: the active mesh's parts (``core.parts.segment``) as face sets, an int face
attribute, vertex groups and optionally materials; a point cloud's as an int point attribute and
a colour. Everything is computed before anything is written, and running it again replaces the
previous parts."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import bpy
import numpy as np

from ..core.errors import USER_ERRORS, InputError
from . import properties
from .geometry import mesh_triangles
from .operators import PACKAGE, refuse
from .run import unusable_reason

PART = "p2s_part"  # the int attribute (face of a mesh, point of a cloud), and the prefix of groups and materials
COLOR = "p2s_part_color"  # a cloud's colour attribute
FACE_SETS = ".sculpt_face_set"  # Sculpt mode's face sets (1, 2, ...)


def _geometry(obj: bpy.types.Object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World-space vertices ``(V, 3)``, loop triangles ``(T, 3)`` and each triangle's polygon ``(T,)``
    of the object's own data (what its attributes and groups index)."""
    m = np.array(obj.matrix_world, np.float64)
    data = obj.data
    if isinstance(data, bpy.types.PointCloud):
        co = np.empty(len(data.points) * 3, np.float32)
        data.points.foreach_get("co", co)
        empty = np.empty((0, 3), np.int64)
        return co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3], empty, np.empty(0, np.int64)
    if not isinstance(data, bpy.types.Mesh):
        raise InputError(f"'{obj.name}' is a {obj.type.lower()} object; select a mesh or point cloud")
    co = np.empty(len(data.vertices) * 3, np.float64)
    data.vertices.foreach_get("co", co)
    tris = mesh_triangles(data)
    poly = np.empty(len(data.loop_triangles), np.int64)
    data.loop_triangles.foreach_get("polygon_index", poly)
    return co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3], tris, poly


def _polygon_labels(tri_labels: np.ndarray, area: np.ndarray, poly: np.ndarray, polygons: int) -> np.ndarray:
    """``(P,)``: each polygon takes the label of its largest triangle."""
    order = np.lexsort((area, poly))
    out = np.zeros(polygons, np.int64)
    out[poly[order]] = tri_labels[order]  # the last (largest) triangle of each polygon wins
    return out


def _int_attribute(data: Any, name: str, domain: str, values: np.ndarray) -> None:
    """Store ``values`` as an INT attribute of ``domain``, replacing one of that name."""
    old = data.attributes.get(name)
    if old is not None:
        data.attributes.remove(old)
    attr: Any = data.attributes.new(name, "INT", domain)
    attr.data.foreach_set("value", values.astype(np.int32))


def _clear_previous(obj: bpy.types.Object) -> None:
    """Remove the vertex groups and material slots of an earlier Segment Parts."""
    for g in [g for g in obj.vertex_groups if g.name.startswith(PART)]:
        obj.vertex_groups.remove(g)
    mats = obj.data.materials if isinstance(obj.data, bpy.types.Mesh) else None
    if mats is not None:
        for i in reversed(range(len(mats))):
            mat = mats[i]
            if mat is not None and mat.name.startswith(PART):
                mats.pop(index=i)


def segment_object(
    obj: bpy.types.Object, options: Any, skeleton_options: Any, materials: bool, model_file: str | None
) -> tuple[int, tuple[str, ...]]:
    """Segment ``obj`` (a mesh with faces, a vertex-only mesh or a point cloud) and write its parts.

    Returns the number of parts and their kinds. Raises ``InputError`` (or another user error)
    before anything is written.
    """
    import trimesh

    from ..core.parts import part_colors, segment

    vertices, tris, poly = _geometry(obj)
    data: Any = obj.data
    if len(tris):
        mesh = trimesh.Trimesh(vertices, tris, process=False)
        parts = segment(mesh, None, options, skeleton_options, model_file=model_file)
        assert parts.face_labels is not None and parts.vertex_labels is not None
        assert isinstance(data, bpy.types.Mesh)
        faces = _polygon_labels(parts.face_labels, np.asarray(mesh.area_faces), poly, len(data.polygons))
        verts = parts.vertex_labels
    else:
        if not len(vertices):
            raise InputError(f"'{obj.name}' has no vertices or points to segment")
        parts = segment(vertices, None, options, skeleton_options, model_file=model_file)
        assert parts.point_labels is not None
        faces, verts = None, parts.point_labels
    colors = part_colors(parts.count).astype(np.float32) / 255.0
    _clear_previous(obj)
    if faces is not None and isinstance(data, bpy.types.Mesh):
        _int_attribute(data, PART, "FACE", faces)
        _int_attribute(data, FACE_SETS, "FACE", faces + 1)
        for i, kind in enumerate(parts.kinds):
            group = obj.vertex_groups.new(name=f"{PART}_{i:02d}_{kind}")
            members = np.flatnonzero(verts == i)
            if len(members):
                group.add(members.tolist(), 1.0, "REPLACE")
        if materials:
            start = len(data.materials)
            for i in range(parts.count):
                name = f"{PART}_{i:02d}"
                mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
                mat.diffuse_color = tuple(colors[i].tolist())
                data.materials.append(mat)
            data.polygons.foreach_set("material_index", (faces + start).astype(np.int32))
    else:
        domain = "POINT"
        _int_attribute(data, PART, domain, verts)
        old = data.attributes.get(COLOR)
        if old is not None:
            data.attributes.remove(old)
        attr: Any = data.attributes.new(COLOR, "FLOAT_COLOR", domain)
        attr.data.foreach_set("color", colors[verts].ravel())
    if isinstance(data, bpy.types.Mesh):
        data.update()
    return parts.count, parts.kinds


class P2S_OT_segment_parts(bpy.types.Operator):
    """Split the active mesh or point cloud into parts by its skeletal mesh: face sets, vertex groups, attributes"""

    bl_idname = "point2skeleton.segment_parts"
    bl_label = "Segment Parts"
    bl_options = {"REGISTER", "UNDO"}

    # __annotations__: properties.parts_annotations(), set by register()
    if TYPE_CHECKING:  # the settings are generated, so the type checker cannot know their names

        def __getattr__(self, name: str) -> Any: ...

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        obj = context.active_object
        if obj is None:
            return refuse(cls, "Make a mesh or point cloud the active object")
        reason = unusable_reason(obj)
        if reason is not None:
            return refuse(cls, reason)
        if context.mode == "EDIT_MESH":
            return refuse(cls, "Leave Edit Mode first")
        return True

    def execute(self, context: bpy.types.Context) -> set[str]:
        obj = context.active_object
        reason = "Make a mesh or point cloud the active object" if obj is None else unusable_reason(obj)
        if obj is None or reason is not None:
            self.report({"ERROR"}, reason or "Make a mesh or point cloud the active object")
            return {"CANCELLED"}
        try:
            count, kinds = segment_object(
                obj,
                properties.parts_options(self),
                properties.core_options(properties.scene_settings(context)),
                self.materials,
                properties.model_file(context, PACKAGE["name"]),
            )
        except USER_ERRORS as e:
            self.report({"ERROR"}, f"'{obj.name}': {e}")
            return {"CANCELLED"}
        summary = ", ".join(f"{kinds.count(k)} {k}" for k in ("curve", "sheet", "blob") if k in kinds)
        self.report({"INFO"}, f"'{obj.name}': {count} parts ({summary})")
        return {"FINISHED"}


def menu_func(self: bpy.types.Menu, context: bpy.types.Context) -> None:
    """The Object menu's Segment Parts entry."""
    if self.layout is not None:
        self.layout.operator(P2S_OT_segment_parts.bl_idname, icon="FACE_MAPS")
