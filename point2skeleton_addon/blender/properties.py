"""Panel settings (``Scene.point2skeleton``) and add-on preferences.

The settings are generated from ``core.options.SkeletonizeOptions`` (names, defaults,
descriptions, limits); the maximum number of skeletal points is the model's.
"""

from __future__ import annotations

from typing import Any

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from ..core.options import MODEL, SkeletonizeOptions, settings

# Settings of the Blender layer only (the core does not see them).
BLENDER_SETTINGS: dict[str, Any] = {
    "sphere_preview": BoolProperty(
        name="Sphere Preview", default=False, description="Show the skeletal spheres with a Geometry Nodes modifier"
    ),
}


def _property(f: Any, s: Any, model_points: int) -> Any:
    """The Blender property of one ``SkeletonizeOptions`` field."""
    common = {"name": s.label, "description": s.doc}
    if isinstance(f.default, bool):
        return BoolProperty(default=f.default, **common)
    if s.choices:
        return EnumProperty(items=[(v, v.title(), d) for v, d in s.choices], default=f.default, **common)
    limits = {k: (model_points if v == MODEL else v) for k, v in (("min", s.min), ("max", s.max)) if v is not None}
    if isinstance(f.default, float):
        return FloatProperty(default=f.default, **common, **limits)
    return IntProperty(
        default=model_points if f.default is None else f.default, **common, **{k: int(v) for k, v in limits.items()}
    )


def settings_annotations(model_points: int) -> dict[str, Any]:
    """Every setting as a Blender property, shared by the scene settings and the operator (so
    Adjust Last Operation shows the same options); ``model_points`` bounds the skeletal points."""
    return {f.name: _property(f, s, model_points) for f, s in settings()} | BLENDER_SETTINGS


def core_options(owner: Any) -> SkeletonizeOptions:
    """The ``SkeletonizeOptions`` of an operator or the scene settings."""
    return SkeletonizeOptions(**{f.name: getattr(owner, f.name) for f, _ in settings()})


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


class P2S_Preferences(bpy.types.AddonPreferences):
    bl_idname = __package__  # replaced by the extension's package in register()

    model_file: StringProperty(
        name="Model File",
        subtype="FILE_PATH",
        default="",  # type: ignore[valid-type]
        description="A custom Point2Skeleton model file; empty for the bundled model",
    )

    def draw(self, context: bpy.types.Context) -> None:
        self.layout.prop(self, "model_file")


def preferences(context: bpy.types.Context, package: str) -> P2S_Preferences | None:
    addon = context.preferences.addons.get(package)
    return addon.preferences if addon is not None else None


def model_file(context: bpy.types.Context, package: str) -> str | None:
    """The custom model file set in the preferences (absolute), or None for the bundled one."""
    prefs = preferences(context, package)
    return bpy.path.abspath(prefs.model_file) if prefs is not None and prefs.model_file else None
