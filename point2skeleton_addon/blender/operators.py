"""Operators: Skeletonize. They collect context, call ``run.skeletonize_objects`` and report."""

from __future__ import annotations

import bpy

from . import properties
from .run import Settings, skeletonize_objects, unusable_reason

PACKAGE = {"name": __package__}  # set to the extension's package by register()


def usable_selection(context: bpy.types.Context) -> list[bpy.types.Object]:
    return [o for o in context.selected_objects if unusable_reason(o) is None]


class P2S_OT_skeletonize(bpy.types.Operator):
    """Predict the skeletal mesh (spheres joined into curves and sheets) of the selected objects"""

    bl_idname = "point2skeleton.skeletonize"
    bl_label = "Skeletonize"
    bl_options = {"REGISTER", "UNDO"}
    __annotations__ = dict(properties.SETTINGS_ANNOTATIONS)

    @classmethod
    def poll(cls, context):
        if not context.selected_objects:
            cls.poll_message_set("Select a mesh or point cloud object")
            return False
        if not usable_selection(context):
            cls.poll_message_set("The selection has no mesh or point cloud object")
            return False
        return True

    def invoke(self, context, event):
        settings = context.scene.point2skeleton
        for key in properties.SETTINGS_ANNOTATIONS:
            if not self.properties.is_property_set(key):
                setattr(self, key, getattr(settings, key))
        return self.execute(context)

    def execute(self, context):
        objects = list(context.selected_objects)
        if not objects:
            self.report({"ERROR"}, "Nothing selected: select a mesh or point cloud object")
            return {"CANCELLED"}
        prefs = properties.preferences(context, PACKAGE["name"])
        settings = Settings(**{k: getattr(self, k) for k in properties.SETTINGS_ANNOTATIONS},
                            weights=bpy.path.abspath(prefs.weights) if prefs and prefs.weights else "")
        wm = context.window_manager
        wm.progress_begin(0, len(objects))

        def progress(i, n, name):
            wm.progress_update(i)
            if context.workspace is not None:
                context.workspace.status_text_set(f"Skeletonizing {name} ({i + 1}/{n})" if name else None)

        try:
            outcome = skeletonize_objects(context, objects, settings, progress)
        except RuntimeError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        finally:
            wm.progress_end()
            if context.workspace is not None:
                context.workspace.status_text_set(None)
        for message in outcome.failed.values():
            self.report({"WARNING"} if outcome.created else {"ERROR"}, message)
        if not outcome.created:
            return {"CANCELLED"}
        for obj in context.selected_objects:
            obj.select_set(False)
        made = [o for objs in outcome.created.values() for o in objs]
        for obj in made:
            obj.select_set(True)
        context.view_layer.objects.active = made[0]
        self.report({"INFO"}, f"Skeletonized {len(outcome.created)} of {len(objects)} objects")
        return {"FINISHED"}


def menu_func(self, context):
    self.layout.operator(P2S_OT_skeletonize.bl_idname, icon="OUTLINER_OB_ARMATURE")
