"""Operators: Skeletonize, Armature from Skeleton, Skin Modifier from Radii. They collect
context, call one plain function (``run.skeletonize_objects``, ``rigging.rig_from_skeleton``,
``rigging.skin_modifier_handoff``) and report; bad input is reported and CANCELLED."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import bpy

from ..core.errors import InputError
from . import properties
from .context import view_layer_of
from .jobs import Job, JobOperator, Report
from .run import Computed, Outcome, build_objects, collect_objects, compute_objects, unusable_reason

PACKAGE = {"name": __package__ or __name__}  # set to the extension's package by register()


def refuse(cls: type[bpy.types.Operator], reason: str) -> bool:
    """``poll``'s False, with the reason Blender shows on the greyed-out button."""
    cls.poll_message_set(reason)
    return False


def usable_selection(context: bpy.types.Context) -> list[bpy.types.Object]:
    return [o for o in context.selected_objects if unusable_reason(o) is None]


class P2S_OT_skeletonize(JobOperator, bpy.types.Operator):
    """Predict the skeletal mesh (spheres joined into curves and sheets) of the selected objects"""

    bl_idname = "point2skeleton.skeletonize"
    bl_label = "Skeletonize"
    bl_options = {"REGISTER", "UNDO"}
    # __annotations__: properties.settings_annotations(...), set by register()

    if TYPE_CHECKING:  # the settings are generated, so the type checker cannot know their names

        def __getattr__(self, name: str) -> Any: ...

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        if not context.selected_objects:
            return refuse(cls, "Select a mesh or point cloud object")
        if not usable_selection(context):
            return refuse(cls, "The selection has no mesh or point cloud object")
        return True

    def prepare(self, context: bpy.types.Context) -> None:
        settings = properties.scene_settings(context)
        for key in self.__annotations__:
            if not self.properties.is_property_set(key):
                setattr(self, key, getattr(settings, key))

    def job(self, context: bpy.types.Context) -> Job[Any]:
        objects = list(context.selected_objects)
        if not objects:
            raise InputError("Nothing selected: select a mesh or point cloud object")
        return skeletonize_job(context, objects, self, self.report)


def skeletonize_job(
    context: bpy.types.Context,
    objects: list[bpy.types.Object],
    settings: P2S_OT_skeletonize | properties.P2S_SceneSettings,
    report: Report,
) -> Job[Computed]:
    """Skeletonize ``objects`` as a ``Job`` with the settings of an operator or of the scene
    (``settings``) and the preferences' model file; its write selects what it made and reports.

    Raises:
        InputError: bad settings, or no object with usable geometry (every reason given).
    """
    options = properties.core_options(settings)
    collected = collect_objects(context, objects, options)
    if not collected.geometry:
        raise InputError("; ".join(collected.failed.values()))
    model_file = properties.model_file(context, PACKAGE["name"])
    sphere_preview, keep_previous = bool(settings.sphere_preview), bool(settings.keep_previous)

    def write(context: bpy.types.Context, computed: Computed) -> set[str]:
        outcome = build_objects(
            context, collected, computed, options, sphere_preview=sphere_preview, keep_previous=keep_previous
        )
        return report_outcome(context, outcome, len(objects), report)

    return Job("Skeletonizing", lambda progress: compute_objects(collected, options, model_file, progress), write)


def report_outcome(context: bpy.types.Context, outcome: Outcome, count: int, report: Report) -> set[str]:
    """Report a Skeletonize run, select what it made (the first one active) and return the
    operator's result: CANCELLED when nothing was made."""
    for message in outcome.failed.values():
        report({"WARNING"} if outcome.created else {"ERROR"}, message)
    for message in outcome.warned.values():
        report({"WARNING"}, message)
    if not outcome.created:
        return {"CANCELLED"}
    for obj in context.selected_objects:
        obj.select_set(False)
    made = [o for objs in outcome.created.values() for o in objs]
    for obj in made:
        obj.select_set(True)
    view_layer_of(context).objects.active = made[0]
    report({"INFO"}, f"Skeletonized {len(outcome.created)} of {count} objects")
    return {"FINISHED"}


def menu_func(self: bpy.types.Menu, context: bpy.types.Context) -> None:
    """The Object menu's Skeletonize entry."""
    if self.layout is not None:
        self.layout.operator(P2S_OT_skeletonize.bl_idname, icon="OUTLINER_OB_ARMATURE")


def _skeleton_and_source(context: bpy.types.Context) -> tuple[bpy.types.Object | None, bpy.types.Object | None]:
    """The active ``*_skeleton`` object and its source, or (None, source) for a plain source."""
    obj = context.active_object
    if obj is None:
        return None, None
    if isinstance(obj.data, bpy.types.Mesh) and "p2s_source" in obj and obj.data.attributes.get("radius") is not None:
        return obj, bpy.data.objects.get(obj["p2s_source"])
    return None, obj if unusable_reason(obj) is None else None


class P2S_OT_armature(JobOperator, bpy.types.Operator):
    """Build an armature from the active skeletal mesh (or skeletonize the active object first) and skin the source"""

    bl_idname = "point2skeleton.armature"
    bl_label = "Armature from Skeleton"
    bl_options = {"REGISTER", "UNDO"}
    # __annotations__: properties.rig_annotations(), set by register()

    if TYPE_CHECKING:  # the settings are generated, so the type checker cannot know their names

        def __getattr__(self, name: str) -> Any: ...

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        skeleton, source = _skeleton_and_source(context)
        if skeleton is None and source is None:
            return refuse(cls, "Make a skeletal mesh (or a mesh or point cloud) the active object")
        return True

    def job(self, context: bpy.types.Context) -> Job[Any]:
        from .armature import armature_job

        options = properties.rig_options(self)  # the settings are checked before anything is made
        skeleton, source = _skeleton_and_source(context)
        if skeleton is None and source is None:
            raise InputError("Make a skeletal mesh (or a mesh or point cloud) the active object")
        if skeleton is None and source is not None:
            skeleton = next(
                (o for o in bpy.data.objects if o.get("p2s_source") == source.name and o.name.endswith("_skeleton")),
                None,
            )
        root_vertex = int(self.root_vertex) if self.root == properties.VERTEX else None
        return armature_job(context, skeleton, source, options, root_vertex, str(self.skinning), self.report)


def _remove_made(made: list[bpy.types.Object]) -> None:
    """Remove the objects Skeletonize made for a rig that failed, and a collection made for them only."""
    from .objects import remove_objects

    collections = {c for o in made for c in o.users_collection}
    remove_objects(made)
    for c in collections:
        if not c.objects and not c.children and c.name in bpy.data.collections:
            bpy.data.collections.remove(c)


class P2S_OT_skin_modifier(bpy.types.Operator):
    """Copy the skeletal radii into a Skin modifier, so Blender's Skin modifier and Create Armature work on it"""

    bl_idname = "point2skeleton.skin_modifier"
    bl_label = "Skin Modifier from Radii"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        from .rigging import skin_modifier_handoff

        skeleton = context.active_object
        if skeleton is None:
            self.report({"ERROR"}, "Make a skeletal mesh the active object")
            return {"CANCELLED"}
        try:
            skin_modifier_handoff(skeleton)
        except InputError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return {"FINISHED"}

    @classmethod
    def poll(cls, context: bpy.types.Context) -> bool:
        return _skeleton_and_source(context)[0] is not None or refuse(cls, "Make a skeletal mesh the active object")
