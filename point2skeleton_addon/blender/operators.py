"""Operators: Skeletonize, Armature from Skeleton, Skin Modifier from Radii. They collect
context, call one plain function (``run.skeletonize_objects``, ``rigging.rig_from_skeleton``,
``rigging.skin_modifier_handoff``) and report; bad input is reported and CANCELLED."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import bpy

from ..core.errors import USER_ERRORS, InputError
from . import properties
from .context import view_layer_of, window_manager_of, workspace_of
from .geometry import mesh_data
from .run import Outcome, skeletonize_objects, unusable_reason

PACKAGE = {"name": __package__ or __name__}  # set to the extension's package by register()


def refuse(cls: type[bpy.types.Operator], reason: str) -> bool:
    """``poll``'s False, with the reason Blender shows on the greyed-out button."""
    cls.poll_message_set(reason)
    return False


def usable_selection(context: bpy.types.Context) -> list[bpy.types.Object]:
    return [o for o in context.selected_objects if unusable_reason(o) is None]


class P2S_OT_skeletonize(bpy.types.Operator):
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

    def invoke(self, context: bpy.types.Context, event: bpy.types.Event) -> set[str]:
        settings = properties.scene_settings(context)
        for key in self.__annotations__:
            if not self.properties.is_property_set(key):
                setattr(self, key, getattr(settings, key))
        return self.execute(context)

    def execute(self, context: bpy.types.Context) -> set[str]:
        objects = list(context.selected_objects)
        if not objects:
            self.report({"ERROR"}, "Nothing selected: select a mesh or point cloud object")
            return {"CANCELLED"}
        try:
            outcome = skeletonize_with_progress(context, objects, self)
        except USER_ERRORS as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        for message in outcome.failed.values():
            self.report({"WARNING"} if outcome.created else {"ERROR"}, message)
        for message in outcome.warned.values():
            self.report({"WARNING"}, message)
        if not outcome.created:
            return {"CANCELLED"}
        for obj in context.selected_objects:
            obj.select_set(False)
        made = [o for objs in outcome.created.values() for o in objs]
        for obj in made:
            obj.select_set(True)
        view_layer_of(context).objects.active = made[0]
        self.report({"INFO"}, f"Skeletonized {len(outcome.created)} of {len(objects)} objects")
        return {"FINISHED"}


def skeletonize_with_progress(
    context: bpy.types.Context,
    objects: list[bpy.types.Object],
    settings: P2S_OT_skeletonize | properties.P2S_SceneSettings,
) -> Outcome:
    """``run.skeletonize_objects`` with the settings of an operator or of the scene (``settings``),
    the preferences' model file, a progress bar and a status line."""
    options = properties.core_options(settings)
    wm = window_manager_of(context)
    workspace = workspace_of(context)
    wm.progress_begin(0, len(objects))

    def progress(i: int, n: int, name: str) -> None:
        wm.progress_update(i)
        if workspace is not None:
            workspace.status_text_set(f"Skeletonizing {name} ({i + 1}/{n})" if name else None)

    try:
        return skeletonize_objects(
            context,
            objects,
            options,
            sphere_preview=settings.sphere_preview,
            keep_previous=settings.keep_previous,
            model_file=properties.model_file(context, PACKAGE["name"]),
            progress=progress,
        )
    finally:
        wm.progress_end()
        if workspace is not None:
            workspace.status_text_set(None)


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


class P2S_OT_armature(bpy.types.Operator):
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

    def execute(self, context: bpy.types.Context) -> set[str]:
        from .rigging import rig_from_skeleton

        try:  # the settings are checked before anything is made
            options = properties.rig_options(self)
        except InputError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        skeleton, source = _skeleton_and_source(context)
        made: list[bpy.types.Object] = []
        if skeleton is None:
            if source is None:
                self.report({"ERROR"}, "Make a skeletal mesh (or a mesh or point cloud) the active object")
                return {"CANCELLED"}
            skeleton = next(
                (o for o in bpy.data.objects if o.get("p2s_source") == source.name and o.name.endswith("_skeleton")),
                None,
            )
            if skeleton is None:
                try:  # the panel's settings, not the Skeletonize operator's remembered last-used values
                    outcome = skeletonize_with_progress(context, [source], properties.scene_settings(context))
                except USER_ERRORS as e:
                    self.report({"ERROR"}, str(e))
                    return {"CANCELLED"}
                if source.name not in outcome.created:
                    self.report({"ERROR"}, outcome.failed.get(source.name, f"'{source.name}' was not skeletonized"))
                    return {"CANCELLED"}
                made = outcome.created[source.name]
                skeleton = made[0]
        envelope = bpy.data.objects.get(f"{source.name}_envelope") if source is not None else None
        name = skeleton.name  # the skeleton may be removed below
        try:
            if self.root == properties.VERTEX:
                verts = mesh_data(skeleton).vertices
                if self.root_vertex >= len(verts):
                    raise InputError(f"Root Vertex {self.root_vertex}: '{name}' has {len(verts)} vertices")
                x, y, z = skeleton.matrix_world @ verts[self.root_vertex].co
                options = properties.rig_options(self, root=(x, y, z))
            armature, target, used = rig_from_skeleton(context, skeleton, source, envelope, options, self.skinning)
        except (InputError, RuntimeError) as e:
            _remove_made(made)
            self.report({"ERROR"}, f"'{name}': {e}")
            return {"CANCELLED"}
        bones = armature.data.bones if isinstance(armature.data, bpy.types.Armature) else ()
        orientation = armature.get("p2s_orientation")
        found = f" ({orientation})" if orientation else ""
        self.report({"INFO"}, f"{len(bones)} bones{found}; '{target.name}' skinned with {used} weights")
        return {"FINISHED"}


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
