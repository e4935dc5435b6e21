"""Panel settings (``Scene.point2skeleton``) and add-on preferences."""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty, IntProperty, StringProperty

ENVELOPE_ITEMS = [
    ("watertight", "Watertight", "One closed 2-manifold surface: the union of all spheres, cones and slabs"),
    ("primitives", "Primitives", "The closed spheres, cones and slabs, overlapping (fast)"),
]

# Shared by the scene settings and the operator, so Adjust Last Operation shows the same options.
SETTINGS_ANNOTATIONS = {
    "skeletal_points": IntProperty(name="Skeletal Points", default=100, min=4, max=100,
                                   description="Number of skeletal spheres the network predicts (up to 100); "
                                               "Refine Spheres adds up to a quarter more where the surface is "
                                               "uncovered"),
    "seed": IntProperty(name="Seed", default=0, min=0, description="Seed of the point subsampling"),
    "vertices_only": BoolProperty(name="Vertices Only", default=False,
                                  description="Use a mesh's vertices instead of sampling its surface"),
    "refine": BoolProperty(name="Refine Spheres", default=True,
                           description="Move each sphere onto the largest ball inside the surface at its nearest "
                                       "surface point, drop links that leave the surface and add spheres where the "
                                       "surface is uncovered (meshes: uses their face normals; point clouds without "
                                       "normals are not refined)"),
    "envelope": BoolProperty(name="Envelope", default=False,
                             description="Also build the interpolated sphere/cone/slab surface as an object"),
    "envelope_mode": EnumProperty(name="Mode", items=ENVELOPE_ITEMS, default="watertight"),
    "envelope_resolution": IntProperty(name="Resolution", default=3, min=0, max=4,
                                       description="Finest icosphere subdivision of an envelope primitive; "
                                                   "small spheres use coarser ones"),
    "sphere_preview": BoolProperty(name="Sphere Preview", default=False,
                                   description="Show the skeletal spheres with a Geometry Nodes modifier"),
}


class P2S_SceneSettings(bpy.types.PropertyGroup):
    __annotations__ = dict(SETTINGS_ANNOTATIONS)


class P2S_Preferences(bpy.types.AddonPreferences):
    bl_idname = __package__  # replaced by the extension's package in register()

    weights: StringProperty(name="Model File", subtype="FILE_PATH", default="",
                            description="A custom Point2Skeleton model file; empty for the bundled model")

    def draw(self, context):
        self.layout.prop(self, "weights")


def preferences(context: bpy.types.Context, package: str):
    addon = context.preferences.addons.get(package)
    return addon.preferences if addon is not None else None
