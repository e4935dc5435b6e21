"""Panel settings (``Scene.point2skeleton``), the operators' properties and add-on preferences.

The settings are generated from the options dataclasses (names, defaults, descriptions,
limits): ``core.options.SkeletonizeOptions`` for Skeletonize and the panel (the maximum number
of skeletal points is the model's), ``core.rig.RigOptions`` for Armature from Skeleton.
"""

from __future__ import annotations

from dataclasses import Field
from typing import TYPE_CHECKING, Any

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from ..core.options import MODEL, Options, Setting, SkeletonizeOptions, settings
from ..core.parts.options import SegmentOptions
from ..core.rig.options import RigOptions
from ..core.sequence.options import SequenceOptions
from .context import preferences_of, scene_of

# Settings of the Blender layer only (the core does not see them).
BLENDER_SETTINGS: dict[str, Any] = {
    "sphere_preview": BoolProperty(
        name="Sphere Preview", default=False, description="Show the skeletal spheres with a Geometry Nodes modifier"
    ),
    "keep_previous": BoolProperty(
        name="Keep Previous",
        default=False,
        description="Keep the source's earlier skeleton and envelope beside the new ones instead of replacing them",
    ),
}
# A ``Setting.point`` is given in Blender as a vertex of the skeletal mesh: this choice, with ROOT_VERTEX.
VERTEX = "vertex"
ROOT_VERTEX = "root_vertex"
RIG_BLENDER_SETTINGS: dict[str, Any] = {
    ROOT_VERTEX: IntProperty(
        name="Root Vertex", default=0, min=0, description="The skeletal vertex the root starts at, for Root: Vertex"
    ),
    "skinning": EnumProperty(
        name="Skinning",
        items=[
            ("AUTO", "Automatic", "Blender's bone heat weights, or surface weights where they fail"),
            ("SURFACE", "Surface", "Each vertex follows the bones of its own limb, by its distance along the surface"),
        ],
        default="AUTO",
    ),
}


def _property(f: Field[Any], s: Setting, model_points: int = 0) -> Any:
    """The Blender property of one options field (``model_points``: the ``MODEL`` limit)."""
    default: Any = f.default  # every field has one (never dataclasses.MISSING)
    # keyword arguments for any bpy.props function, so typed loosely
    common: dict[str, Any] = {"name": s.label, "description": s.doc}
    if isinstance(default, bool):
        return BoolProperty(default=default, **common)
    if s.choices:
        items = [(v, v.title(), d) for v, d in s.choices]
        if s.point:
            items.append((VERTEX, "Vertex", "The skeletal vertex given by Root Vertex"))
        return EnumProperty(items=items, default=default, **common)
    limits: dict[str, Any] = {
        k: (model_points if v == MODEL else v) for k, v in (("min", s.min), ("max", s.max)) if v is not None
    }
    if isinstance(default, float):
        return FloatProperty(default=default, **common, **limits)
    int_limits: dict[str, Any] = {k: int(v) for k, v in limits.items()}
    return IntProperty(default=model_points if default is None else default, **common, **int_limits)


def settings_annotations(model_points: int) -> dict[str, Any]:
    """Every Skeletonize setting as a Blender property, shared by the scene settings and the
    operator (so Adjust Last Operation shows the same options); ``model_points`` bounds the
    skeletal points."""
    return {f.name: _property(f, s, model_points) for f, s in settings()} | BLENDER_SETTINGS


def rig_annotations() -> dict[str, Any]:
    """Every ``RigOptions`` setting as a Blender property of the Armature operator, with its
    Blender-only settings (the root vertex, the skinning method)."""
    return {f.name: _property(f, s) for f, s in RigOptions.settings()} | RIG_BLENDER_SETTINGS


# Skeletonize Poses: the Blender-only settings (which frames of an animated source are its poses).
SEQUENCE_BLENDER_SETTINGS: dict[str, Any] = {
    "frame_step": IntProperty(
        name="Frame Step",
        default=1,
        min=1,
        description="For a mesh cache or animated shape keys: every this many frames of the scene's range is a pose",
    ),
}


def sequence_annotations() -> dict[str, Any]:
    """Every ``SequenceOptions`` setting as a Blender property of Skeletonize Poses (its Rig
    setting shown as "Armature"), with the Blender-only frame step."""
    props = {f.name: _property(f, s) for f, s in SequenceOptions.settings()}
    doc = next(s.doc for f, s in SequenceOptions.settings() if f.name == "rig")
    props["rig"] = BoolProperty(name="Armature", default=False, description=doc)
    return props | SEQUENCE_BLENDER_SETTINGS


def sequence_options(owner: Any, reference: int | None = None) -> SequenceOptions:
    """The ``SequenceOptions`` of Skeletonize Poses; ``reference``, when given, replaces an
    automatic (-1) Reference Pose. ``InputError`` for a bad value."""
    values = _values(SequenceOptions, owner)
    if values["reference"] < 0 and reference is not None:
        values["reference"] = reference
    return SequenceOptions(**values)


PARTS_BLENDER_SETTINGS: dict[str, Any] = {
    "materials": BoolProperty(
        name="Materials", default=False, description="Also give each part a material of its own colour"
    ),
}


def parts_annotations() -> dict[str, Any]:
    """Every ``SegmentOptions`` setting as a Blender property of Segment Parts, with its
    Blender-only settings (one material per part)."""
    return {f.name: _property(f, s) for f, s in SegmentOptions.settings()} | PARTS_BLENDER_SETTINGS


def parts_options(owner: Any) -> SegmentOptions:
    """The ``SegmentOptions`` of the Segment Parts operator (``InputError`` for a bad value)."""
    return SegmentOptions(**_values(SegmentOptions, owner))


def _values(options: type[Options], owner: Any) -> dict[str, Any]:
    return {f.name: getattr(owner, f.name) for f, _ in options.settings()}


def core_options(owner: Any) -> SkeletonizeOptions:
    """The ``SkeletonizeOptions`` of an operator or the scene settings (``InputError`` for a bad value)."""
    return SkeletonizeOptions(**_values(SkeletonizeOptions, owner))


def rig_options(owner: Any, root: tuple[float, float, float] | None = None) -> RigOptions:
    """The ``RigOptions`` of the Armature operator; ``root``: the point for Root: Vertex (the
    options are checked with the hips until it is known). ``InputError`` for a bad value."""
    values = _values(RigOptions, owner)
    if values["root"] == VERTEX:
        values["root"] = root if root is not None else "hips"
    return RigOptions(**values)


# Only when the model cannot be read at registration (torch missing, a corrupt file): the operator
# then reports why it cannot run.
UNREADABLE_MODEL_POINTS = 100


def bundled_model_points() -> int:
    """The bundled model's number of skeletal points: the Skeletal Points default and maximum."""
    try:
        from ..core import model_info

        return int(model_info()["skeletal_points"])
    except Exception:  # torch failing to import raises more than ImportError; the operator reports it
        return UNREADABLE_MODEL_POINTS


class P2S_SceneSettings(bpy.types.PropertyGroup):
    """Filled by ``register`` (``settings_annotations``)."""

    if TYPE_CHECKING:  # the settings are generated, so the type checker cannot know their names

        def __getattr__(self, name: str) -> Any: ...


def scene_settings(context: bpy.types.Context) -> P2S_SceneSettings:
    """The scene's settings (``Scene.point2skeleton``)."""
    # A property register() adds to Scene: not in the stubs.
    return scene_of(context).point2skeleton  # pyright: ignore[reportAttributeAccessIssue]


class P2S_Preferences(bpy.types.AddonPreferences):
    bl_idname = __package__ or __name__  # replaced by the extension's package in register()

    # Blender reads a bpy.props call as the annotation; a type checker sees an invalid type expression.
    model_file: StringProperty(  # pyright: ignore[reportInvalidTypeForm]
        name="Model File",
        subtype="FILE_PATH",
        default="",
        description="A custom Point2Skeleton model file; empty for the bundled model",
    )

    preload: BoolProperty(
        name="Load at Startup",
        default=True,  # type: ignore[valid-type]
        description=(
            "Load the engine and the model in the background when Blender "
            "starts, so that the first Skeletonize is quick; off: they load at the first Skeletonize"
        ),
    )

    def draw(self, context: bpy.types.Context) -> None:
        self.layout.prop(self, "model_file")
        self.layout.prop(self, "preload")


def preferences(context: bpy.types.Context, package: str) -> P2S_Preferences | None:
    """The extension's preferences, or None where it is not enabled as ``package``."""
    addon = preferences_of(context).addons.get(package)
    prefs = addon.preferences if addon is not None else None
    return prefs if isinstance(prefs, P2S_Preferences) else None


def model_file(context: bpy.types.Context, package: str) -> str | None:
    """The custom model file set in the preferences (absolute), or None for the bundled one."""
    prefs = preferences(context, package)
    return bpy.path.abspath(prefs.model_file) if prefs is not None and prefs.model_file else None
