# SPDX-License-Identifier: GPL-3.0-or-later
"""Point2Skeleton Blender extension entry point.

The Blender layer is imported in ``register``, so importing this file (pytest does, as the
repository's root package) needs neither bpy nor a valid package name.
"""


def register():
    from .point2skeleton_addon import blender

    blender.register(__package__)


def unregister():
    from .point2skeleton_addon import blender

    blender.unregister()
