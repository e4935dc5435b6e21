"""Armature from Skeleton as a ``Job``: what it needs is read on the main thread, the skeleton (when
the source has none yet), the envelope (when there is no surface to skin) and the rig's bones and
weights are computed in the worker, and ``rigging.rig_from_skeleton`` writes the armature and
skins the target with that rig on the main thread."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import bpy
import numpy as np

from ..core.errors import InputError
from . import properties
from .context import scene_of
from .geometry import mesh_data, mesh_triangles, world_vertices
from .jobs import Job, Progress, ProgressCallback, Report, within
from .objects import envelope_object, skeleton_from_object
from .run import Collected, Computed, build_objects, collect_objects, compute_objects

if TYPE_CHECKING:
    import trimesh

    from ..core.rig import Rig, RigOptions
    from ..core.skeleton.skeletal_mesh import SkeletalMesh


@dataclass
class RigComputed:
    """The worker's result: the source's skeletonization (None when it had a skeleton), the
    envelope made to skin (None when a surface was there) and the rig."""

    skeletonized: Computed | None
    envelope: trimesh.Trimesh | None
    rig: Rig


def _float32(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """A surface's vertices as a Blender mesh stores them (float32) and its triangles."""
    return np.asarray(mesh.vertices, np.float32).astype(np.float64), np.asarray(mesh.faces, np.int64)


def _check_for_envelope(skel: SkeletalMesh) -> None:
    """``InputError`` for a skeletal mesh an envelope cannot be built along."""
    if skel.num_vertices == 0:
        raise InputError("the skeletal mesh is empty")
    if len(skel.edges) == 0 and len(skel.faces) == 0:
        raise InputError("the skeletal mesh has no edges or faces to build an envelope along")


def _envelope_of(skel: SkeletalMesh, progress: ProgressCallback) -> trimesh.Trimesh:
    """The envelope of a skeletal mesh to skin; ``InputError`` for one it cannot be built along."""
    from ..core.envelope.build import envelope as make_envelope

    _check_for_envelope(skel)
    progress("building the envelope", 0.0)
    return make_envelope(skel)


def armature_job(
    context: bpy.types.Context,
    skeleton: bpy.types.Object | None,
    source: bpy.types.Object | None,
    options: RigOptions,
    root_vertex: int | None,
    skinning: str,
    report: Report,
) -> Job[RigComputed]:
    """Rig ``source`` (or the envelope) from ``skeleton``; with no skeleton, the source is
    skeletonized first with the panel's settings. ``root_vertex``: the skeletal vertex the root
    starts at (None: ``options.root`` as it is).

    Raises:
        InputError: no skeleton and no usable source, a source with bad geometry, a skeleton
            without spheres or links to build an envelope along, a root vertex out of range.
    """
    if skeleton is None and source is None:
        raise InputError("Make a skeletal mesh (or a mesh or point cloud) the active object")
    settings = properties.scene_settings(context)
    collected: Collected | None = None
    skel_options = properties.core_options(settings)
    skel: SkeletalMesh | None = None
    if skeleton is None:
        assert source is not None
        collected = collect_objects(context, [source], skel_options)
        if source.name not in collected.geometry:
            raise InputError(collected.failed.get(source.name, f"'{source.name}' was not skeletonized"))
    else:
        skel = skeleton_from_object(skeleton)
        if root_vertex is not None and root_vertex >= skel.num_vertices:
            raise InputError(f"'{skeleton.name}': Root Vertex {root_vertex}: it has {skel.num_vertices} vertices")
    base = source.name if source is not None else skeleton.name.removesuffix("_skeleton") if skeleton else ""
    envelope_obj = bpy.data.objects.get(f"{base}_envelope") if source is not None and collected is None else None
    surface: tuple[np.ndarray, np.ndarray] | None = None
    if source is not None and isinstance(source.data, bpy.types.Mesh) and len(source.data.polygons) > 0:
        surface = world_vertices(source), mesh_triangles(mesh_data(source))
    elif envelope_obj is not None:
        surface = world_vertices(envelope_obj), mesh_triangles(mesh_data(envelope_obj))
    elif skel is not None:
        _check_for_envelope(skel)  # refused at once
    model_file = properties.model_file(context, _package())
    sphere_preview, keep_previous = bool(settings.sphere_preview), bool(settings.keep_previous)

    def compute(progress: Progress) -> RigComputed:
        found = skel
        skeletonized = None
        rig_span = within(progress, 0.0, 1.0)
        if collected is not None:
            skeletonized = compute_objects(collected, skel_options, model_file, within(progress, 0.0, 0.6))
            name = collected.names[0]
            if name not in skeletonized.results:
                raise InputError(skeletonized.failed.get(name, f"'{name}' was not skeletonized"))
            found, made_envelope, _ = skeletonized.results[name]
            rig_span = within(progress, 0.6, 1.0)
        else:
            made_envelope = None
        assert found is not None
        envelope = None
        vertices, tris = surface if surface is not None else (None, None)
        if vertices is None or tris is None:
            if made_envelope is None:
                made_envelope = envelope = _envelope_of(found, rig_span)
            vertices, tris = _float32(made_envelope)
        rig_options = options
        if root_vertex is not None:
            if root_vertex >= found.num_vertices:
                raise InputError(f"Root Vertex {root_vertex}: the skeleton has {found.num_vertices} vertices")
            x, y, z = (float(c) for c in found.centers[root_vertex])
            rig_options = dataclasses.replace(options, root=(x, y, z))
        rig_span("fitting the bones and weights", 0.3)
        from ..core.rig import build_rig

        try:
            rig = build_rig(vertices, tris, rig_options)
        except InputError as e:
            raise InputError(f"'{base}': {e}") from e
        return RigComputed(skeletonized, envelope, rig)

    def write(context: bpy.types.Context, result: RigComputed) -> set[str]:
        from .operators import _remove_made
        from .rigging import rig_from_skeleton

        made: list[bpy.types.Object] = []
        target_skeleton, envelope = skeleton, envelope_obj
        try:
            if result.skeletonized is not None and collected is not None:
                outcome = build_objects(
                    context,
                    collected,
                    result.skeletonized,
                    skel_options,
                    sphere_preview=sphere_preview,
                    keep_previous=keep_previous,
                )
                made = outcome.created[collected.names[0]]
                target_skeleton = made[0]
                envelope = made[1] if len(made) > 1 else None
            if result.envelope is not None:
                envelope = envelope_object(base, result.envelope, scene_of(context), {"p2s_source": base})
                made.append(envelope)
            assert target_skeleton is not None
            armature, target, used = rig_from_skeleton(
                context, target_skeleton, source, envelope, options, skinning, rig=result.rig
            )
        except (InputError, RuntimeError) as e:
            _remove_made(made)
            report({"ERROR"}, f"'{base}': {e}")
            return {"CANCELLED"}
        bones = armature.data.bones if isinstance(armature.data, bpy.types.Armature) else ()
        orientation = armature.get("p2s_orientation")
        found = f" ({orientation})" if orientation else ""
        note = armature.get("p2s_skinning_note")
        report(
            {"INFO"},
            f"{len(bones)} bones{found}; '{target.name}' skinned with {used} weights" + (f" ({note})" if note else ""),
        )
        return {"FINISHED"}

    return Job("Rigging", compute, write)


def _package() -> str:
    from .operators import PACKAGE

    return PACKAGE["name"]
