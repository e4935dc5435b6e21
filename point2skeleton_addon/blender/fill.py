"""Fill Missing in Blender: the completed surface where a scan had none, as two objects.

``<source>_fill`` is the mesh patch (``core.completion.fill.Fill``: the watertight envelope's
faces far from the input), ``<source>_fill_points`` the points sampled on it as a vertex-only
mesh with their outward normals in the float vector POINT attribute ``fill_normal``, so that the
user can join them with the scan. Nothing is made for a fill that is empty (a full cloud).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import bpy
import numpy as np

from .geometry import new_mesh
from .objects import COLLECTION, collection

if TYPE_CHECKING:
    from ..core.completion.fill import Fill

NORMAL = "fill_normal"
KINDS = ("_fill", "_fill_points")  # the names' suffixes after the source's name


def fill_objects(name: str, fill: Fill, scene: bpy.types.Scene, props: dict[str, Any]) -> list[bpy.types.Object]:
    """The objects ``<name>_fill`` (the patch) and ``<name>_fill_points`` (its points) of a fill,
    in the Skeletons collection with ``props`` as custom properties; none for an empty fill.
    World placement is identity: the fill is in world space."""
    if fill.empty:
        return []
    patch = new_mesh(f"{name}_fill", fill.vertices, faces=fill.faces)
    points = new_mesh(f"{name}_fill_points", fill.points)
    attr = points.attributes.new(NORMAL, "FLOAT_VECTOR", "POINT")
    if not isinstance(attr, bpy.types.FloatVectorAttribute):
        raise TypeError(f"a new FLOAT_VECTOR attribute is a {type(attr).__name__}")
    attr.data.foreach_set("vector", np.asarray(fill.normals, np.float32).ravel())
    made = []
    for mesh in (patch, points):
        obj = bpy.data.objects.new(mesh.name, mesh)
        for key, value in props.items():
            obj[key] = value
        collection(COLLECTION, scene).objects.link(obj)
        made.append(obj)
    return made
