"""Blender layer: operators, panel and settings. ``register(package)`` takes the extension's
package name, which keys the add-on preferences, and starts loading the engine and the model in
the background (``run.preload_wanted``)."""

from __future__ import annotations

import bpy

from . import metarig, operators, panel, parts, properties, rigging, run, sequence

CLASSES = (
    properties.P2S_SceneSettings,
    properties.P2S_Preferences,
    operators.P2S_OT_skeletonize,
    operators.P2S_OT_armature,
    operators.P2S_OT_skin_modifier,
    rigging.P2S_OT_apply_names,
    metarig.P2S_OT_rigify_metarig,
    parts.P2S_OT_segment_parts,
    sequence.P2S_OT_skeletonize_poses,
    panel.P2S_PT_skeleton,
)


def register(package: str) -> None:
    operators.PACKAGE["name"] = package
    properties.P2S_Preferences.bl_idname = package
    annotations = properties.settings_annotations(properties.bundled_model_points())
    properties.P2S_SceneSettings.__annotations__ = dict(annotations)
    operators.P2S_OT_skeletonize.__annotations__ = dict(annotations)
    operators.P2S_OT_armature.__annotations__ = properties.rig_annotations()
    parts.P2S_OT_segment_parts.__annotations__ = properties.parts_annotations()
    sequence.P2S_OT_skeletonize_poses.__annotations__ = properties.sequence_annotations()
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    # A registered property on Scene: an attribute the stubs do not (cannot) declare.
    bpy.types.Scene.point2skeleton = bpy.props.PointerProperty(  # pyright: ignore[reportAttributeAccessIssue]
        type=properties.P2S_SceneSettings
    )
    bpy.types.VIEW3D_MT_object.append(operators.menu_func)
    bpy.types.VIEW3D_MT_object.append(parts.menu_func)
    bpy.types.VIEW3D_MT_object.append(sequence.menu_func)
    prefs = properties.preferences(bpy.context, package)
    if run.preload_wanted(prefs is None or prefs.preload):  # a thread: registration does not wait for it
        run.start_preload(properties.model_file(bpy.context, package))


def unregister() -> None:
    bpy.types.VIEW3D_MT_object.remove(sequence.menu_func)
    bpy.types.VIEW3D_MT_object.remove(parts.menu_func)
    bpy.types.VIEW3D_MT_object.remove(operators.menu_func)
    del bpy.types.Scene.point2skeleton  # pyright: ignore[reportAttributeAccessIssue]
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
