# SPDX-License-Identifier: GPL-3.0-or-later
"""Point2Skeleton Blender extension entry point.

The Blender layer is imported in ``register``, so importing this file (pytest does, as the
repository's root package) needs neither bpy nor a valid package name.
"""


def register() -> None:
    from .point2skeleton_addon import blender

    blender.register(__name__)  # this package's name, e.g. "bl_ext.user_default.point2skeleton"


def unregister() -> None:
    from .point2skeleton_addon import blender

    blender.unregister()
