"""Segment Parts: the active mesh's parts (``core.parts.segment``) as face sets, an int face
attribute, vertex groups and optionally materials; a point cloud's as an int point attribute and
a colour. Everything is computed before anything is written, and running it again replaces the
previous parts."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import bpy
import numpy as np

from ..core.errors import InputError
from ..core.surface.prepare import check_vertices  # numpy only: no engine, trimesh or torch
from . import properties
from .geometry import mesh_triangles
from .jobs import Job, JobOperator, Progress, ProgressCallback, Report, within
from .operators import PACKAGE, refuse
from .run import LOADING, engine_loaded, unusable_reason, wait_for_preload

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


@dataclass
class Segmented:
    """The parts of one object as its data takes them: per polygon (None for a cloud) and per
    vertex or point, each part's kind and colour."""

    faces: np.ndarray | None
    vertices: np.ndarray
    kinds: tuple[str, ...]
    colors: np.ndarray

    @property
    def count(self) -> int:
        return len(self.kinds)


def compute_parts(
    vertices: np.ndarray,
    tris: np.ndarray,
    poly: np.ndarray,
    polygons: int,
    options: Any,
    skeleton_options: Any,
    model_file: str | None,
    progress: ProgressCallback | None = None,
) -> Segmented:
    """The parts of an object's geometry (``_geometry``; ``polygons``: its polygon count): its
    skeleton (``engine.skeletonize``), then ``core.parts.segment``. No bpy: it may run off the
    main thread. Raises ``InputError`` (or another user error)."""
    report = progress or within(None, 0, 1)
    if not engine_loaded():
        report(LOADING, 0.0)
    wait_for_preload()
    import trimesh

    from ..core import skeletonize
    from ..core.parts import part_colors, segment

    if len(tris):
        data: Any = trimesh.Trimesh(vertices, tris, process=False)
    elif len(vertices):
        data = vertices
    else:
        raise InputError("it has no vertices or points to segment")
    skel = skeletonize(data, None, skeleton_options, model_file=model_file, progress=within(report, 0.0, 0.7))
    report("finding the parts", 0.7)
    parts = segment(data, skel, options, skeleton_options, model_file=model_file)
    if len(tris):
        assert parts.face_labels is not None and parts.vertex_labels is not None
        faces = _polygon_labels(parts.face_labels, np.asarray(data.area_faces), poly, polygons)
        verts = parts.vertex_labels
    else:
        assert parts.point_labels is not None
        faces, verts = None, parts.point_labels
    report("writing the parts", 1.0)
    return Segmented(faces, verts, tuple(parts.kinds), part_colors(parts.count).astype(np.float32) / 255.0)


def write_parts(obj: bpy.types.Object, parts: Segmented, materials: bool) -> None:
    """Write computed parts into ``obj`` (whose geometry they were computed from), replacing
    an earlier Segment Parts."""
    data: Any = obj.data
    faces, verts, colors = parts.faces, parts.vertices, parts.colors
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


def _sizes(obj: bpy.types.Object) -> tuple[int, int]:
    """The vertex (or point) and polygon counts the parts index."""
    data = obj.data
    if isinstance(data, bpy.types.PointCloud):
        return len(data.points), 0
    if isinstance(data, bpy.types.Mesh):
        return len(data.vertices), len(data.polygons)
    return 0, 0


def parts_job(
    obj: bpy.types.Object,
    options: Any,
    skeleton_options: Any,
    materials: bool,
    model_file: str | None,
    report: Report,
) -> Job[Segmented]:
    """Segment Parts of ``obj`` as a ``Job``: its geometry is read and checked now (``InputError``
    for no points or NaN or inf coordinates, before the engine loads), the parts are computed
    in the worker and written into the object (found again by name) on the main thread."""
    vertices, tris, poly = _geometry(obj)
    name, sizes = obj.name, _sizes(obj)
    polygons = sizes[1]
    if not len(vertices):
        raise InputError(f"'{name}' has no vertices or points to segment")
    try:  # bad geometry is refused now, before the engine loads
        check_vertices(vertices, len(tris) > 0)
    except InputError as e:
        raise InputError(f"'{name}': {e}") from e

    def compute(progress: Progress) -> Segmented:
        try:
            return compute_parts(vertices, tris, poly, polygons, options, skeleton_options, model_file, progress)
        except InputError as e:
            raise InputError(f"'{name}': {e}") from e

    def write(context: bpy.types.Context, parts: Segmented) -> set[str]:
        target = bpy.data.objects.get(name)
        if target is None or _sizes(target) != sizes:
            report({"ERROR"}, f"'{name}' changed while its parts were computed: run Segment Parts again")
            return {"CANCELLED"}
        write_parts(target, parts, materials)
        kinds = parts.kinds
        summary = ", ".join(f"{kinds.count(k)} {k}" for k in ("curve", "sheet", "blob") if k in kinds)
        report({"INFO"}, f"'{name}': {parts.count} parts ({summary})")
        return {"FINISHED"}

    return Job("Segmenting parts", compute, write)


class P2S_OT_segment_parts(JobOperator, bpy.types.Operator):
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

    def job(self, context: bpy.types.Context) -> Job[Any]:
        obj = context.active_object
        reason = "Make a mesh or point cloud the active object" if obj is None else unusable_reason(obj)
        if obj is None or reason is not None:
            raise InputError(reason or "Make a mesh or point cloud the active object")
        try:
            options = properties.parts_options(self)
            skeleton_options = properties.core_options(properties.scene_settings(context))
        except InputError as e:
            raise InputError(f"'{obj.name}': {e}") from e
        model_file = properties.model_file(context, PACKAGE["name"])
        return parts_job(obj, options, skeleton_options, bool(self.materials), model_file, self.report)


def menu_func(self: bpy.types.Menu, context: bpy.types.Context) -> None:
    """The Object menu's Segment Parts entry."""
    if self.layout is not None:
        self.layout.operator(P2S_OT_segment_parts.bl_idname, icon="FACE_MAPS")
