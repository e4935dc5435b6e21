# SPDX-License-Identifier: GPL-3.0-or-later
"""Point2Skeleton Blender extension entry point."""

from .point2skeleton_addon import blender


def register():
    blender.register(__package__)


def unregister():
    blender.unregister()
