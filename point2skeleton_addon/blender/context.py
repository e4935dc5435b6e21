"""Typed access to ``bpy.types.Context``'s data.

The bpy stubs (fake-bpy-module-5-0 20260730) declare ``Context.property``, an attribute that
shadows the builtin ``property`` inside the class, so every ``@property`` member after it
(``scene``, ``view_layer``, ``window_manager``, ``workspace``, ``preferences``) reads as a
method; and they type those members Optional, which they are only outside a window. These
functions are the one place that says what they are, and what it means when one is missing.
"""

from __future__ import annotations

from typing import cast

import bpy

from ..core.errors import InputError


def _missing(what: str) -> InputError:
    return InputError(f"no {what} in this context (Blender without a window or a file)")


def scene_of(context: bpy.types.Context) -> bpy.types.Scene:
    """The context's scene."""
    scene = cast("bpy.types.Scene | None", context.scene)  # stubs: see the module docstring
    if scene is None:
        raise _missing("scene")
    return scene


def view_layer_of(context: bpy.types.Context) -> bpy.types.ViewLayer:
    """The context's view layer (which object is active, which are selected)."""
    view_layer = cast("bpy.types.ViewLayer | None", context.view_layer)  # stubs: see the module docstring
    if view_layer is None:
        raise _missing("view layer")
    return view_layer


def window_manager_of(context: bpy.types.Context) -> bpy.types.WindowManager:
    """The context's window manager (progress bar)."""
    wm = cast("bpy.types.WindowManager | None", context.window_manager)  # stubs: see the module docstring
    if wm is None:
        raise _missing("window manager")
    return wm


def window_of(context: bpy.types.Context) -> bpy.types.Window | None:
    """The context's window (a modal operator's timer); None in background mode."""
    return cast("bpy.types.Window | None", context.window)  # stubs: see the module docstring


def workspace_of(context: bpy.types.Context) -> bpy.types.WorkSpace | None:
    """The context's workspace (status line); None in background mode."""
    return cast("bpy.types.WorkSpace | None", context.workspace)  # stubs: see the module docstring


def preferences_of(context: bpy.types.Context) -> bpy.types.Preferences:
    """Blender's preferences (the add-ons' preferences hang off them)."""
    prefs = cast("bpy.types.Preferences | None", context.preferences)  # stubs: see the module docstring
    if prefs is None:
        raise _missing("preferences")
    return prefs
