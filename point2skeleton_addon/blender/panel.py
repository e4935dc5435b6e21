"""The View3D ▸ Sidebar ▸ Skeleton panel."""

from __future__ import annotations

import bpy

from ..core.options import settings, surface_points_hint
from . import properties
from .jobs import draw_progress
from .operators import PACKAGE, P2S_OT_armature, P2S_OT_skeletonize, P2S_OT_skin_modifier
from .sequence import P2S_OT_skeletonize_poses

_MODEL_LINE: dict[str, str] = {}


def _model_line(context: bpy.types.Context) -> str:
    path = properties.model_file(context, PACKAGE["name"]) or ""
    if path not in _MODEL_LINE:
        try:
            from ..core import model_info

            info = model_info(path or None)
            _MODEL_LINE[path] = f"{info['name']}, trained on {info['data'].split(';')[0]}"
        except Exception as e:  # shown, not raised: the panel must draw
            _MODEL_LINE[path] = f"Model unavailable: {e}"
    return _MODEL_LINE[path]


def _dense_hint(context: bpy.types.Context, surface_points: int) -> str | None:
    """The panel's line for an active point cloud (a point-cloud object or a mesh without
    faces) dense enough to be refined at more Surface Points (``surface_points_hint``)."""
    obj = context.active_object
    data = getattr(obj, "data", None)
    if isinstance(data, bpy.types.PointCloud):
        count = len(data.points)
    elif isinstance(data, bpy.types.Mesh) and not len(data.polygons):
        count = len(data.vertices)
    else:
        return None
    if surface_points_hint(count, surface_points) is None:  # the CLI's line, too long for the panel
        return None
    return f"{count} points: raise Surface Points for finer detail"


class P2S_PT_skeleton(bpy.types.Panel):
    bl_label = "Point2Skeleton"
    bl_idname = "P2S_PT_skeleton"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Skeleton"

    def draw(self, context: bpy.types.Context) -> None:
        layout = self.layout
        if layout is None:  # set whenever Blender draws the panel
            return
        draw_progress(layout)  # the running Skeletonize, Segment Parts, Skeletonize Poses or Armature
        s = properties.scene_settings(context)
        col = layout.column()
        for f, _ in settings("skeleton"):
            col.prop(s, f.name)
        for name in properties.BLENDER_SETTINGS:
            col.prop(s, name)
        col.prop(s, "envelope")
        sub = col.column()
        sub.enabled = s.envelope
        for f, _ in settings("envelope"):
            if f.name != "envelope":
                sub.prop(s, f.name)
        row = layout.row()
        row.scale_y = 1.4
        op = row.operator(P2S_OT_skeletonize.bl_idname, icon="OUTLINER_OB_ARMATURE")
        for key in P2S_OT_skeletonize.__annotations__:
            setattr(op, key, getattr(s, key))
        layout.operator(P2S_OT_skeletonize_poses.bl_idname, icon="ARMATURE_DATA")
        col = layout.column(align=True)
        col.label(text="Rig")
        col.operator(P2S_OT_armature.bl_idname, icon="ARMATURE_DATA")
        col.operator(P2S_OT_skin_modifier.bl_idname, icon="MOD_SKIN")
        col.operator("point2skeleton.apply_names", icon="SORTALPHA")
        col.operator("point2skeleton.rigify_metarig", icon="OUTLINER_OB_ARMATURE")
        col = layout.column(align=True)
        col.label(text="Parts")
        col.operator("point2skeleton.segment_parts", icon="FACE_MAPS")
        if not P2S_OT_skeletonize.poll(context):
            layout.label(text="Select a mesh or point cloud object", icon="INFO")
        hint = _dense_hint(context, s.surface_points)
        if hint is not None:
            layout.label(text=hint, icon="INFO")
        layout.label(text=_model_line(context), icon="FILE_3D")
