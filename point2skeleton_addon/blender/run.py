"""Skeletonize Blender objects: collect geometry, call the core, build the results.

The operators and the batch script both go through ``skeletonize_objects``.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field

import bpy
import numpy as np

from ..core.errors import USER_ERRORS, DependencyError, InputError
from ..core.options import SkeletonizeOptions
from ..core.preload import Preload
from ..core.surface.prepare import check_vertices  # numpy only: no engine, trimesh or torch
from .context import scene_of
from .geometry import SUPPORTED_TYPES, world_geometry
from .objects import add_sphere_preview, envelope_object, remove_objects, skeleton_object


@dataclass
class Outcome:
    """Objects made per source name, one message per source that failed, and the engine's
    warnings per source that was made (a doubtful orientation of a bare cloud)."""

    created: dict[str, list[bpy.types.Object]] = field(default_factory=dict)
    failed: dict[str, str] = field(default_factory=dict)
    warned: dict[str, str] = field(default_factory=dict)


PRELOAD_ENV = "POINT2SKELETON_PRELOAD"
PRELOAD: dict[str, Preload] = {}  # "job": the preload started at registration, if any
PRELOAD_WAIT_S = 300.0  # a preload that hangs must not hang the click for ever


def preload_wanted(preference: bool) -> bool:
    """Whether to load the engine and model in the background at registration: ``$POINT2SKELETON_PRELOAD``
    (``1`` or ``0``) if set, else in an interactive session when the preference is on (a
    background Blender, such as a render or a script, may never skeletonize)."""
    env = os.environ.get(PRELOAD_ENV)
    if env in ("0", "1"):
        return env == "1"
    return preference and not bpy.app.background


def start_preload(model_file: str | None) -> Preload:
    """Start ``core.preload.Preload`` for ``model_file`` (None: the bundled model); returns at once."""
    PRELOAD["job"] = Preload(model_file).start()
    return PRELOAD["job"]


def wait_for_preload() -> None:
    """Wait for a preload still running (the click then finds the modules and model loaded)."""
    job = PRELOAD.get("job")
    if job is not None:
        job.wait(PRELOAD_WAIT_S)


def unusable_reason(obj: bpy.types.Object) -> str | None:
    """Why an object cannot be skeletonized (a type check; geometry is checked by the core)."""
    if obj.type not in SUPPORTED_TYPES:
        return f"'{obj.name}' is a {obj.type.lower()} object; select a mesh or point cloud"
    if "p2s_source" in obj:
        return f"'{obj.name}' was made by Skeletonize (from '{obj['p2s_source']}'); select the source object"
    return None


def _result_name(name: str, source: str) -> str | None:
    """``<source>_skeleton`` or ``<source>_envelope`` when ``name`` is one of them or a numbered
    copy of one (``.001``), else None."""
    for kind in ("_skeleton", "_envelope"):
        base = source + kind
        if name == base or (name.startswith(base + ".") and name[len(base) + 1 :].isdigit()):
            return base
    return None


def replace_previous(source: str, made: list[bpy.types.Object]) -> None:
    """Remove the earlier ``<source>_skeleton`` and ``<source>_envelope`` objects of ``source`` (and
    their meshes) once ``made`` exist, and give ``made`` those names: running Skeletonize again on
    a source replaces its result instead of stacking ``.001`` copies. The rig is kept."""
    earlier = [
        o
        for o in bpy.data.objects
        if o not in made and o.get("p2s_source") == source and _result_name(o.name, source) is not None
    ]
    remove_objects(earlier)
    for obj in made:
        base = _result_name(obj.name, source)
        if base is not None:
            obj.name = base
            if obj.data is not None:
                obj.data.name = base


def skeletonize_objects(
    context: bpy.types.Context,
    objects: Iterable[bpy.types.Object],
    options: SkeletonizeOptions,
    *,
    sphere_preview: bool = False,
    keep_previous: bool = False,
    model_file: str | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> Outcome:
    """Skeletonize each object; an object with bad geometry is recorded in ``failed`` and skipped.

    Every object's geometry is checked first (numpy only), so that bad input is reported before
    the engine, trimesh and torch load (or before waiting for the preload that loads them).
    Nothing is created for a failed object.

    Raises:
        WeightsError, DependencyError: problems that stop every object (a missing or corrupt
            model file, the engine failing to import), after removing anything made. Any other
            exception is a bug and propagates as it is.
    """
    objects = list(objects)
    depsgraph = context.evaluated_depsgraph_get()
    outcome = Outcome()
    geometry: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for obj in objects:  # every object is checked before the engine loads, so bad input is reported at once
        reason = unusable_reason(obj)
        if reason:
            outcome.failed[obj.name] = reason
            continue
        vertices, tris = world_geometry(obj, depsgraph)
        try:
            # NaN or inf coordinates are refused, not dropped: a broken object is reported, not guessed.
            check_vertices(vertices, len(tris) > 0 and not options.vertices_only)
        except InputError as e:
            outcome.failed[obj.name] = f"'{obj.name}': {e}"
            continue
        geometry[obj.name] = vertices, tris
    if not geometry:
        return outcome
    wait_for_preload()  # after the checks: a bad selection is reported without waiting for torch

    try:
        import trimesh

        from ..core import envelope, model_info, skeletonize
    except ImportError as e:
        raise DependencyError(f"cannot import the skeletonization engine (trimesh or manifold3d): {e}") from e

    info = model_info(model_file)  # a bad model file stops every object: WeightsError, naming the file
    props = {f"p2s_{k}": v for k, v in asdict(options).items() if v is not None}
    props["p2s_sphere_preview"] = sphere_preview
    props["p2s_model"] = info["name"]
    for i, obj in enumerate(objects):
        if progress:
            progress(i, len(objects), obj.name)
        if obj.name not in geometry:
            continue
        try:
            vertices, tris = geometry[obj.name]
            data = trimesh.Trimesh(vertices, tris, process=False) if len(tris) else vertices
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", UserWarning)
                skel = skeletonize(data, None, options, model_file=model_file, drop_nonfinite=False)
            if caught:
                outcome.warned[obj.name] = f"'{obj.name}': " + "; ".join(str(w.message) for w in caught)
            env = envelope(skel, **options.envelope_arguments()) if options.envelope else None
        except InputError as e:
            outcome.failed[obj.name] = f"'{obj.name}': {e}"
            continue
        except USER_ERRORS:  # the model, not this object: nothing of the run is kept
            remove_objects([o for objs in outcome.created.values() for o in objs])
            raise
        made: list[bpy.types.Object] = []
        try:
            skel_obj = skeleton_object(obj.name, skel, scene_of(context), {**props, "p2s_source": obj.name})
            made.append(skel_obj)
            if sphere_preview:
                add_sphere_preview(skel_obj)
            if env is not None:
                made.append(envelope_object(obj.name, env, scene_of(context), {"p2s_source": obj.name}))
        except Exception:
            remove_objects(made)
            raise
        if not keep_previous:
            replace_previous(obj.name, made)
        outcome.created[obj.name] = made
    if progress:
        progress(len(objects), len(objects), "")
    return outcome
