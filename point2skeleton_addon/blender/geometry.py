"""Moving arrays between Blender data and numpy: reading evaluated objects, writing meshes."""

from __future__ import annotations

import bpy
import numpy as np
from numpy.typing import ArrayLike

from ..core.errors import InputError

SUPPORTED_TYPES = {"MESH", "POINTCLOUD"}


def mesh_data(obj: bpy.types.Object) -> bpy.types.Mesh:
    """A mesh object's own mesh; ``InputError`` for any other object."""
    if not isinstance(obj.data, bpy.types.Mesh):
        raise InputError(f"'{obj.name}' is a {obj.type.lower()} object, not a mesh")
    return obj.data


def world_geometry(obj: bpy.types.Object, depsgraph: bpy.types.Depsgraph) -> tuple[np.ndarray, np.ndarray]:
    """World-space vertices ``(M, 3)`` and triangles ``(F, 3)`` of the evaluated object
    (modifiers applied); a point cloud or a vertex-only mesh has no triangles."""
    evaluated = obj.evaluated_get(depsgraph)
    matrix = np.array(evaluated.matrix_world, dtype=np.float64)
    if isinstance(evaluated.data, bpy.types.PointCloud):
        pos = evaluated.data.attributes.get("position")
        is_vector = isinstance(pos, bpy.types.FloatVectorAttribute)
        co = np.empty(len(pos.data) * 3 if is_vector else 0, dtype=np.float32)
        if is_vector:
            pos.data.foreach_get("vector", co)
        tris = np.empty((0, 3), dtype=np.int64)
    else:
        mesh = evaluated.to_mesh()
        try:
            co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
            mesh.vertices.foreach_get("co", co)
            tris = mesh_triangles(mesh)
        finally:
            evaluated.to_mesh_clear()
    return _to_world(co.reshape(-1, 3).astype(np.float64), matrix), tris


def mesh_triangles(mesh: bpy.types.Mesh) -> np.ndarray:
    """``(F, 3)`` int64 vertex indices of a mesh's triangles (its faces triangulated)."""
    mesh.calc_loop_triangles()
    tris = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int64)
    mesh.loop_triangles.foreach_get("vertices", tris)
    return tris.reshape(-1, 3)


def world_vertices(obj: bpy.types.Object) -> np.ndarray:
    """World-space coordinates ``(V, 3)`` of a mesh object's own (unevaluated) vertices, the
    ones vertex groups and attributes index."""
    vertices = mesh_data(obj).vertices
    co = np.empty(len(vertices) * 3, dtype=np.float64)
    vertices.foreach_get("co", co)
    return _to_world(co.reshape(-1, 3), np.array(obj.matrix_world, dtype=np.float64))


def _to_world(co: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """``(M, 3)`` float64 points ``co`` transformed by the 4x4 ``matrix``. A row with a NaN or
    infinite coordinate stays NaN, for the core to refuse by name: only finite rows go through
    the product, which would otherwise warn of the invalid values it propagates."""
    out = np.full(co.shape, np.nan)
    finite = np.isfinite(co).all(axis=1)
    out[finite] = co[finite] @ matrix[:3, :3].T + matrix[:3, 3]
    return out


def new_mesh(name: str, vertices: ArrayLike, edges: ArrayLike = (), faces: ArrayLike = ()) -> bpy.types.Mesh:
    """A mesh datablock from arrays (vertices ``(V, 3)``, edges ``(E, 2)``, faces ``(F, 3)``)."""
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(
        np.asarray(vertices).tolist(),
        np.asarray(edges, dtype=int).reshape(-1, 2).tolist(),
        np.asarray(faces, dtype=int).reshape(-1, 3).tolist(),
    )
    mesh.validate(clean_customdata=False)
    mesh.update()
    return mesh


def set_point_float(mesh: bpy.types.Mesh, name: str, values: np.ndarray) -> None:
    """Store ``values`` ``(V,)`` as a float POINT attribute (replacing one of another type)."""
    attr = mesh.attributes.get(name)
    if attr is not None and not (isinstance(attr, bpy.types.FloatAttribute) and attr.domain == "POINT"):
        mesh.attributes.remove(attr)
        attr = None
    attr = attr or mesh.attributes.new(name, "FLOAT", "POINT")
    if not isinstance(attr, bpy.types.FloatAttribute):
        raise TypeError(f"a new FLOAT attribute is a {type(attr).__name__}")
    attr.data.foreach_set("value", np.asarray(values, dtype=np.float32))


def get_point_float(mesh: bpy.types.Mesh, name: str) -> np.ndarray | None:
    """The float POINT attribute ``name`` as ``(V,) float32``, or None when there is none."""
    attr = mesh.attributes.get(name)
    if not isinstance(attr, bpy.types.FloatAttribute) or attr.domain != "POINT":
        return None
    out = np.empty(len(mesh.vertices), dtype=np.float32)
    attr.data.foreach_get("value", out)
    return out
