"""Skeletonize Blender objects: collect geometry, call the core, build the results.

The three steps are apart so that the engine's may run off the main thread (the Skeletonize
operator's modal path): ``collect_objects`` and ``build_objects`` on the main thread,
``compute_objects`` anywhere. The batch script and the operator's synchronous path go through
``skeletonize_objects``, the three at once.
"""

from __future__ import annotations

import os
import sys
import warnings
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import bpy
import numpy as np

from ..core.errors import DependencyError, InputError
from ..core.options import SkeletonizeOptions
from ..core.preload import Preload
from ..core.surface.prepare import check_vertices  # numpy only: no engine, trimesh or torch
from .context import scene_of
from .fill import KINDS as FILL_KINDS
from .fill import fill_objects
from .geometry import SUPPORTED_TYPES, world_geometry
from .jobs import ProgressCallback, within
from .objects import add_sphere_preview, envelope_object, remove_objects, skeleton_object

if TYPE_CHECKING:
    import trimesh

    from ..core.completion.fill import Fill
    from ..core.skeleton.skeletal_mesh import SkeletalMesh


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
    for kind in ("_skeleton", "_envelope", *FILL_KINDS):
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


@dataclass
class Collected:
    """The selection as the engine needs it, copied out of Blender on the main thread: the
    objects' names in order, the world-space vertices and triangles of each usable one, and why
    each other one cannot be skeletonized."""

    names: list[str]
    geometry: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    failed: dict[str, str] = field(default_factory=dict)


@dataclass
class Computed:
    """What the engine made of a ``Collected`` (bpy-free): per name the skeletal mesh, the
    envelope (None without one) and the engine's warnings; the model's name; the objects whose
    geometry the engine refused, with why; with Fill Missing, per name the fill."""

    results: dict[str, tuple[SkeletalMesh, trimesh.Trimesh | None, str]] = field(default_factory=dict)
    fills: dict[str, Fill] = field(default_factory=dict)
    failed: dict[str, str] = field(default_factory=dict)
    model: str = ""


def collect_objects(
    context: bpy.types.Context, objects: Iterable[bpy.types.Object], options: SkeletonizeOptions
) -> Collected:
    """Read and check every object's geometry (numpy only), so that bad input is reported
    before the engine, trimesh and torch load (or before waiting for the preload that loads
    them). NaN or inf coordinates are refused, not dropped: a broken object is reported, not
    guessed."""
    objects = list(objects)
    depsgraph = context.evaluated_depsgraph_get()
    collected = Collected([o.name for o in objects])
    for obj in objects:
        reason = unusable_reason(obj)
        if reason:
            collected.failed[obj.name] = reason
            continue
        vertices, tris = world_geometry(obj, depsgraph)
        try:
            check_vertices(vertices, len(tris) > 0 and not options.vertices_only)
        except InputError as e:
            collected.failed[obj.name] = f"'{obj.name}': {e}"
            continue
        collected.geometry[obj.name] = vertices, tris
    return collected


LOADING = "Loading the skeleton engine…"


def engine_loaded() -> bool:
    """Whether the engine is imported and no preload is still loading it."""
    job = PRELOAD.get("job")
    return f"{__name__.rsplit('.', 2)[0]}.core.engine" in sys.modules and (job is None or not job.running)


def compute_objects(
    collected: Collected,
    options: SkeletonizeOptions,
    model_file: str | None = None,
    progress: ProgressCallback | None = None,
) -> Computed:
    """Skeletonize (and with ``options.envelope`` envelope) every collected object; no bpy, so
    it may run off the main thread. ``progress`` is told each object's stages (the engine's
    load first, when it is not loaded yet) and the share of the run done; an exception it
    raises stops the run between stages.

    Raises:
        WeightsError, DependencyError: problems that stop every object (a missing or corrupt
            model file, the engine failing to import).
    """
    report = progress or within(None, 0, 1)
    if not engine_loaded():
        report(LOADING, 0.0)
    wait_for_preload()  # after the checks: a bad selection is reported without waiting for torch
    try:
        import trimesh

        from ..core import envelope, model_info, skeletonize
        from ..core.network.inference import load_network
    except ImportError as e:
        raise DependencyError(f"cannot import the skeletonization engine (trimesh or manifold3d): {e}") from e
    computed = Computed(model=model_info(model_file)["name"])  # a bad model file stops every object: WeightsError
    if collected.geometry:
        load_network(model_file)  # cached: the first click's load belongs to the engine's stage
    names = [n for n in collected.names if n in collected.geometry]
    for i, name in enumerate(names):
        span = within(report, i / len(names), (i + 1) / len(names), f"{name} ({i + 1}/{len(names)}): ")
        skeleton_share = 0.8 if options.envelope else 1.0
        vertices, tris = collected.geometry[name]
        try:
            data = trimesh.Trimesh(vertices, tris, process=False) if len(tris) else vertices
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", UserWarning)
                skel = skeletonize(
                    data,
                    None,
                    options,
                    model_file=model_file,
                    drop_nonfinite=False,
                    progress=within(span, 0.0, skeleton_share),
                )
            warned = f"'{name}': " + "; ".join(str(w.message) for w in caught) if caught else ""
            env = None
            if options.envelope:
                span("building the envelope", skeleton_share)
                env = envelope(skel, **options.envelope_arguments())
            if options.fill_missing:
                from ..core.completion.fill import fill_missing

                computed.fills[name] = fill_missing(data, skel, options)
        except InputError as e:
            computed.failed[name] = f"'{name}': {e}"
            continue
        computed.results[name] = skel, env, warned
    report("writing the results", 1.0)
    return computed


def build_objects(
    context: bpy.types.Context,
    collected: Collected,
    computed: Computed,
    options: SkeletonizeOptions,
    *,
    sphere_preview: bool = False,
    keep_previous: bool = False,
) -> Outcome:
    """The Blender objects of a computed run (main thread): ``<source>_skeleton`` (and
    ``<source>_envelope``) per source, replacing the previous ones unless ``keep_previous``.
    An object that fails to build leaves nothing of itself behind."""
    outcome = Outcome(failed={**collected.failed, **computed.failed})
    props = {f"p2s_{k}": v for k, v in asdict(options).items() if v is not None}
    props["p2s_sphere_preview"] = sphere_preview
    props["p2s_model"] = computed.model
    scene = scene_of(context)
    for name in collected.names:
        if name not in computed.results:
            continue
        skel, env, warned = computed.results[name]
        if warned:
            outcome.warned[name] = warned
        made: list[bpy.types.Object] = []
        try:
            skel_obj = skeleton_object(name, skel, scene, {**props, "p2s_source": name})
            made.append(skel_obj)
            if sphere_preview:
                add_sphere_preview(skel_obj)
            if env is not None:
                made.append(envelope_object(name, env, scene, {"p2s_source": name}))
            if name in computed.fills:
                made.extend(fill_objects(name, computed.fills[name], scene, {"p2s_source": name}))
        except Exception:
            remove_objects(made)
            raise
        if not keep_previous:
            replace_previous(name, made)
        outcome.created[name] = made
    return outcome


def skeletonize_objects(
    context: bpy.types.Context,
    objects: Iterable[bpy.types.Object],
    options: SkeletonizeOptions,
    *,
    sphere_preview: bool = False,
    keep_previous: bool = False,
    model_file: str | None = None,
    progress: ProgressCallback | None = None,
) -> Outcome:
    """Skeletonize each object at once (``collect_objects``, ``compute_objects``,
    ``build_objects``); an object with bad geometry is recorded in ``failed`` and skipped.
    Nothing is created for a failed object.

    Raises:
        WeightsError, DependencyError: problems that stop every object (a missing or corrupt
            model file, the engine failing to import), before anything is made. Any other
            exception is a bug and propagates as it is.
    """
    collected = collect_objects(context, objects, options)
    if not collected.geometry:
        return Outcome(failed=collected.failed)
    computed = compute_objects(collected, options, model_file, progress)
    return build_objects(
        context, collected, computed, options, sphere_preview=sphere_preview, keep_previous=keep_previous
    )
