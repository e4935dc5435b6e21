"""Skeletonize Blender objects: collect geometry, call the core, build the results.

The operators and the batch script both go through ``skeletonize_objects``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field

import bpy

from .geometry import SUPPORTED_TYPES, world_geometry
from .objects import add_sphere_preview, envelope_object, remove_objects, skeleton_object


@dataclass
class Settings:
    """What the user chose in the panel or operator; see ``core.jobs.skeletonize_geometry``."""

    skeletal_points: int = 100
    seed: int = 0
    vertices_only: bool = False
    refine: bool = True
    envelope: bool = False
    envelope_mode: str = "watertight"
    envelope_resolution: int = 3
    sphere_preview: bool = False
    weights: str = ""


@dataclass
class Outcome:
    """Objects made per source name, and one message per source that failed."""

    created: dict[str, list[bpy.types.Object]] = field(default_factory=dict)
    failed: dict[str, str] = field(default_factory=dict)


def unusable_reason(obj: bpy.types.Object) -> str | None:
    """Why an object cannot be skeletonized (a type check; geometry is checked by the core)."""
    if obj.type not in SUPPORTED_TYPES:
        return f"'{obj.name}' is a {obj.type.lower()} object; select a mesh or point cloud"
    return None


def skeletonize_objects(
    context: bpy.types.Context,
    objects: Iterable[bpy.types.Object],
    settings: Settings,
    progress: Callable[[int, int, str], None] | None = None,
) -> Outcome:
    """Skeletonize each object; a bad object is recorded in ``failed`` and skipped.

    Nothing is created for a failed object. Raises only for problems that stop every object
    (a missing or corrupt model file, or torch failing to import), after removing anything made.
    """
    from ..core.prepare import InputError, check_vertices  # numpy only: no engine, trimesh or torch yet

    objects = list(objects)
    depsgraph = context.evaluated_depsgraph_get()
    outcome = Outcome()
    geometry = {}
    for obj in objects:  # every object is checked before the engine loads, so bad input is reported at once
        reason = unusable_reason(obj)
        if reason:
            outcome.failed[obj.name] = reason
            continue
        vertices, tris = world_geometry(obj, depsgraph)
        try:
            check_vertices(vertices, len(tris) > 0 and not settings.vertices_only)
        except InputError as e:
            outcome.failed[obj.name] = f"'{obj.name}': {e}"
            continue
        geometry[obj.name] = vertices, tris
    if not geometry:
        return outcome

    try:
        from ..core import jobs, model_info
        from ..core.weights import WeightsError
    except ImportError as e:
        raise RuntimeError(f"cannot import the skeletonization engine (trimesh or manifold3d): {e}") from e
    weights = settings.weights or None
    try:
        info = model_info(weights)
    except WeightsError as e:
        raise RuntimeError(str(e)) from e
    props = {f"p2s_{k}": v for k, v in asdict(settings).items() if k != "weights"}
    props["p2s_model"] = info["name"]
    for i, obj in enumerate(objects):
        if progress:
            progress(i, len(objects), obj.name)
        if obj.name not in geometry:
            continue
        try:
            vertices, tris = geometry[obj.name]
            result = jobs.skeletonize_geometry(
                vertices, tris, vertices_only=settings.vertices_only, refine=settings.refine,
                skeletal_points=settings.skeletal_points, seed=settings.seed,
                envelope_mode=settings.envelope_mode if settings.envelope else None,
                envelope_resolution=settings.envelope_resolution, weights=weights)
        except (InputError, ValueError) as e:
            outcome.failed[obj.name] = f"'{obj.name}': {e}"
            continue
        except WeightsError as e:
            remove_objects([o for objs in outcome.created.values() for o in objs])
            raise RuntimeError(str(e)) from e
        made: list[bpy.types.Object] = []
        try:
            skel_obj = skeleton_object(obj.name, result.skeleton, context.scene, {**props, "p2s_source": obj.name})
            made.append(skel_obj)
            if settings.sphere_preview:
                add_sphere_preview(skel_obj)
            if result.envelope is not None:
                made.append(envelope_object(obj.name, result.envelope, context.scene, {"p2s_source": obj.name}))
        except Exception:
            remove_objects(made)
            raise
        outcome.created[obj.name] = made
    if progress:
        progress(len(objects), len(objects), "")
    return outcome



def skeleton_from_object(obj: bpy.types.Object):
    """Read a ``*_skeleton`` mesh object back into a ``SkeletalMesh`` (world space)."""
    import numpy as np

    from ..core.skeletal_mesh import SkeletalMesh
    from .geometry import get_point_float, world_vertices
    from .objects import RADIUS

    mesh = obj.data
    radii = get_point_float(mesh, RADIUS)
    if radii is None:
        raise ValueError(f"'{obj.name}' has no float point attribute '{RADIUS}'")
    m = np.array(obj.matrix_world)
    centers = world_vertices(obj)
    scale = float(np.cbrt(abs(np.linalg.det(m[:3, :3])))) or 1.0
    edges = np.empty(len(mesh.edges) * 2, dtype=np.int64)
    mesh.edges.foreach_get("vertices", edges)
    mesh.calc_loop_triangles()
    tris = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int64)
    mesh.loop_triangles.foreach_get("vertices", tris)
    tris = tris.reshape(-1, 3)
    n = len(mesh.vertices)
    key = lambda e: e.min(1) * n + e.max(1)  # noqa: E731
    edges = edges.reshape(-1, 2)
    curve = edges[~np.isin(key(edges), key(tris[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)))]
    return SkeletalMesh(centers, radii * scale, curve, tris)


def export_mesh_object(obj: bpy.types.Object, path) -> None:
    """Write a mesh object's world-space triangles as PLY (via trimesh)."""
    import trimesh

    from .geometry import world_geometry

    vertices, tris = world_geometry(obj, bpy.context.evaluated_depsgraph_get())
    trimesh.Trimesh(vertices, tris, process=False).export(path)
