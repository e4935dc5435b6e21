"""The long operators' modal path on the installed extension, driven as Blender drives it: the
job's runner started (worker thread, timer), then fed events (timer ticks, Esc, clicks) until it
ends. Each stage of each object is reported; Esc stops the worker at its next stage and leaves
the scene exactly as it was; the result is the one the synchronous path (scripts, ``blender -b``)
gives; a bad selection is refused before anything runs, and the first click says the engine is
loading."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import textwrap
import threading
import time

import bpy
import numpy as np
import pytest

from tests.support.blender import MODULE, capsule_points, mesh_object, skeleton_arrays
from tests.support.procedural import select

POLL_S = 0.05


def _module(name: str):
    return importlib.import_module(f"{MODULE}.point2skeleton_addon.blender.{name}")


class Event:
    """What ``modal`` reads of a ``bpy.types.Event``."""

    def __init__(self, kind: str) -> None:
        self.type = kind


class Reports(list):
    """An operator's ``report``: the (kind, message) pairs it was given."""

    def __call__(self, kind, message) -> None:
        self.append((set(kind), message))

    def text(self) -> str:
        return "\n".join(m for _, m in self)


def _drive(runner, until=None) -> set[str]:
    """Start the runner and tick its timer until it ends (``until``: called before each tick,
    may send other events)."""
    context = bpy.context
    runner.start(context)
    while True:
        if until is not None:
            until(runner)
        result = runner.step(context, Event("TIMER"))
        if result != {"PASS_THROUGH"}:  # a tick while the worker runs passes on to other timers
            return result
        time.sleep(POLL_S)


def _scene_state():
    """Object names and how many of each data-block there are, each object's vertex groups,
    attributes and material slots."""
    data = {k: len(getattr(bpy.data, k)) for k in ("meshes", "collections", "armatures", "actions", "materials")}
    objects = {
        o.name: (
            sorted(g.name for g in o.vertex_groups),
            sorted(a.name for a in getattr(o.data, "attributes", ())),
            len(o.material_slots),
        )
        for o in bpy.data.objects
    }
    return sorted(objects), data, objects


def _capsules():
    a = mesh_object("a", capsule_points(seed=1))
    b = mesh_object("b", capsule_points(seed=2), location=(0.0, 2.0, 0.0))
    return a, b


def _pause_at(stage: str):
    """A worker hook that holds the worker at the first stage whose label contains ``stage``
    until the test lets it go, and a function that sends Esc once it is held there."""
    held, go = threading.Event(), threading.Event()

    def hook(label: str, done: float) -> None:
        if stage in label and not held.is_set():
            held.set()
            assert go.wait(120), "the test did not let the worker go"

    def escape(runner) -> None:
        if held.is_set() and not go.is_set():
            assert runner.step(bpy.context, Event("ESC")) == {"RUNNING_MODAL"}
            go.set()

    return hook, escape


def test_skeletonize_reports_each_stage_of_each_object_and_writes_what_the_script_path_writes(scene):
    a, b = _capsules()
    settings = scene.point2skeleton
    settings.envelope = True
    select(a, b)
    # the synchronous path (a script's call), with the panel's settings
    assert bpy.ops.point2skeleton.skeletonize(envelope=True) == {"FINISHED"}
    before = {n: skeleton_arrays(bpy.data.objects[f"{n}_skeleton"]) for n in "ab"}
    envelopes = {n: len(bpy.data.objects[f"{n}_envelope"].data.vertices) for n in "ab"}
    reports = Reports()
    runner = _module("jobs").Runner(
        _module("operators").skeletonize_job(bpy.context, [a, b], settings, reports), reports
    )
    assert _drive(runner) == {"FINISHED"}
    assert "Skeletonized 2 of 2 objects" in reports.text()
    for n in "ab":  # the first run's objects replaced by the same result
        centers, radii = skeleton_arrays(bpy.data.objects[f"{n}_skeleton"])
        assert np.array_equal(centers, before[n][0]) and np.array_equal(radii, before[n][1])
        assert len(bpy.data.objects[f"{n}_envelope"].data.vertices) == envelopes[n]
    assert "a_skeleton.001" not in bpy.data.objects
    labels = [label for label, _ in runner.progress.stages]
    for prefix in ("a (1/2): ", "b (2/2): "):
        for stage in ("preparing the surface", "predicting the spheres", "building the envelope"):
            assert prefix + stage in labels, (prefix + stage, labels)
    assert labels.index("a (1/2): building the envelope") < labels.index("b (2/2): preparing the surface")
    shares = [done for _, done in runner.progress.stages]
    assert shares == sorted(shares) and shares[-1] == 1.0
    assert 0.4 < dict(runner.progress.stages)["b (2/2): preparing the surface"] < 0.6
    assert "job" not in _module("jobs").RUNNING  # the panel's bar is gone


def test_esc_stops_the_worker_and_leaves_the_scene_as_it_was(scene):
    a, b = _capsules()
    select(a, b)
    assert bpy.ops.point2skeleton.skeletonize(skeletal_points=32) == {"FINISHED"}  # a result to keep
    state = _scene_state()
    kept = skeleton_arrays(bpy.data.objects["a_skeleton"])
    reports = Reports()
    settings = scene.point2skeleton
    settings.envelope = True
    runner = _module("jobs").Runner(
        _module("operators").skeletonize_job(bpy.context, [a, b], settings, reports), reports
    )
    hook, escape = _pause_at("a (1/2): predicting the spheres")
    runner.progress.on_update = hook
    context = bpy.context

    def events(r) -> None:
        assert r.step(context, Event("LEFTMOUSE")) == {"RUNNING_MODAL"}  # held back: the scene stays as read
        assert r.step(context, Event("MIDDLEMOUSE")) == {"PASS_THROUGH"}  # the view may still be turned
        assert r.step(context, Event("TIMER_REPORT")) == {"PASS_THROUGH"}  # Blender's own timers go on
        escape(r)

    assert _drive(runner, events) == {"CANCELLED"}
    labels = [label for label, _ in runner.progress.stages]
    assert "a (1/2): predicting the spheres" in labels
    assert not any(label.startswith("b (2/2)") or "envelope" in label for label in labels)  # stopped there
    assert "Cancelled" in reports.text()
    assert _scene_state() == state
    assert all(np.array_equal(x, y) for x, y in zip(skeleton_arrays(bpy.data.objects["a_skeleton"]), kept))
    assert "job" not in _module("jobs").RUNNING


def _limb():
    """A bending capsule as one mesh with a shape key per bend (Basis straight)."""
    bpy.ops.mesh.primitive_uv_sphere_add(segments=24, ring_count=16, radius=1.0)
    obj = bpy.context.active_object
    obj.name = "limb"
    co = np.empty(len(obj.data.vertices) * 3)
    obj.data.vertices.foreach_get("co", co)
    base = co.reshape(-1, 3) * [0.12, 0.12, 0.8]
    obj.data.vertices.foreach_set("co", base.ravel())
    obj.data.update()
    blend = np.clip((base[:, 2] + 0.15) / 0.3, 0, 1)
    for i, angle in enumerate((0.0, 0.7)):
        a = angle * blend
        y, z = base[:, 1], base[:, 2]
        v = np.column_stack([base[:, 0], y * np.cos(a) - z * np.sin(a), y * np.sin(a) + z * np.cos(a)])
        obj.shape_key_add(name="Basis" if i == 0 else "bend", from_mix=False).data.foreach_set("co", v.ravel())
    return obj


def _key_positions(obj) -> np.ndarray:
    out = []
    for kb in obj.data.shape_keys.key_blocks:
        co = np.empty(len(kb.data) * 3, dtype=np.float32)
        kb.data.foreach_get("co", co)
        out.append(co)
    return np.stack(out)


def _face_parts(obj) -> np.ndarray:
    values = np.empty(len(obj.data.polygons), dtype=np.int32)
    obj.data.attributes["p2s_part"].data.foreach_get("value", values)
    return values


def test_skeletonize_poses_and_segment_parts_write_what_the_script_path_writes(scene):
    limb = _limb()
    select(limb)
    assert bpy.ops.point2skeleton.skeletonize_poses(reference=0) == {"FINISHED"}
    keys = _key_positions(bpy.data.objects["limb_skeleton"])
    sequence = _module("sequence")
    op = bpy.context.window_manager.operator_properties_last("point2skeleton.skeletonize_poses")
    reports = Reports()
    runner = _module("jobs").Runner(sequence.poses_job(bpy.context, [limb], limb, op, reports), reports)
    assert _drive(runner) == {"FINISHED"}, reports.text()
    assert np.array_equal(_key_positions(bpy.data.objects["limb_skeleton"]), keys)
    labels = [label for label, _ in runner.progress.stages]
    assert "reference pose: preparing the surface" in labels and "carrying the spheres to the poses" in labels

    bpy.ops.mesh.primitive_cylinder_add(vertices=24, radius=0.2, depth=2.0)
    rod = bpy.context.active_object
    select(rod)
    assert bpy.ops.point2skeleton.segment_parts() == {"FINISHED"}
    parts = _face_parts(rod)
    parts_module = _module("parts")
    options = importlib.import_module(f"{MODULE}.point2skeleton_addon.core.parts").SegmentOptions()
    skeleton_options = _module("properties").core_options(scene.point2skeleton)
    reports = Reports()
    job = parts_module.parts_job(rod, options, skeleton_options, False, None, reports)
    runner = _module("jobs").Runner(job, reports)
    assert _drive(runner) == {"FINISHED"}, reports.text()
    assert np.array_equal(_face_parts(rod), parts)
    assert "finding the parts" in [label for label, _ in runner.progress.stages]


def test_an_animated_source_is_read_frame_by_frame_and_esc_there_restores_the_frame(scene):
    """One mesh whose shape key is keyed over the frames 1 to 3: the modal path reads a frame
    per timer tick on the main thread before the worker starts, and gives the script path's
    skeleton; Esc while it reads puts the scene back on its frame with nothing made."""
    limb = _limb()
    bend = limb.data.shape_keys.key_blocks["bend"]
    scene.frame_start, scene.frame_end = 1, 3
    for frame, value in ((1, 0.0), (3, 1.0)):
        bend.value = value
        bend.keyframe_insert("value", frame=frame)
    scene.frame_set(2)
    select(limb)
    assert bpy.ops.point2skeleton.skeletonize_poses(reference=0) == {"FINISHED"}
    keys = _key_positions(bpy.data.objects["limb_skeleton"])
    assert len(keys) == 4  # the rest and a key per frame
    op = bpy.context.window_manager.operator_properties_last("point2skeleton.skeletonize_poses")
    reports = Reports()
    runner = _module("jobs").Runner(_module("sequence").poses_job(bpy.context, [limb], limb, op, reports), reports)
    assert _drive(runner) == {"FINISHED"}, reports.text()
    assert np.array_equal(_key_positions(bpy.data.objects["limb_skeleton"]), keys)
    labels = [label for label, _ in runner.progress.stages]
    assert labels[:3] == ["reading frame 1", "reading frame 2", "reading frame 3"]
    assert labels[3] == "reference pose: preparing the surface" and scene.frame_current == 2

    state = _scene_state()
    runner = _module("jobs").Runner(_module("sequence").poses_job(bpy.context, [limb], limb, op, reports), reports)
    frames = []

    def escape(r) -> None:
        if len(r.progress.stages) == 2 and not r.progress.cancelled:  # frame 1 read, frame 2 next
            frames.append(scene.frame_current)
            assert r.step(bpy.context, Event("ESC")) == {"RUNNING_MODAL"}

    assert _drive(runner, escape) == {"CANCELLED"}
    assert frames == [1] and scene.frame_current == 2  # it had moved the scene, and put it back
    assert [label for label, _ in runner.progress.stages] == ["reading frame 1", "reading frame 2"]
    assert _scene_state() == state


@pytest.mark.parametrize("kind", ["poses", "parts", "armature"])
def test_each_long_operator_cancelled_leaves_nothing(scene, kind):
    """Esc at the first stage: Skeletonize Poses, Segment Parts and Armature (which skeletonizes
    its source first) leave the scene as it was."""
    reports = Reports()
    if kind == "poses":
        limb = _limb()
        op = bpy.context.window_manager.operator_properties_last("point2skeleton.skeletonize_poses")
        job = _module("sequence").poses_job(bpy.context, [limb], limb, op, reports)
    elif kind == "parts":
        src = mesh_object("cloud", capsule_points())
        options = importlib.import_module(f"{MODULE}.point2skeleton_addon.core.parts").SegmentOptions()
        skeleton_options = _module("properties").core_options(scene.point2skeleton)
        job = _module("parts").parts_job(src, options, skeleton_options, True, None, reports)
    else:
        bpy.ops.mesh.primitive_cylinder_add(vertices=24, radius=0.2, depth=2.0)
        src = bpy.context.active_object
        rig = importlib.import_module(f"{MODULE}.point2skeleton_addon.core.rig").RigOptions()
        job = _module("armature").armature_job(bpy.context, None, src, rig, None, "SURFACE", reports)
    state = _scene_state()
    runner = _module("jobs").Runner(job, reports)
    hook, escape = _pause_at("")  # the first stage
    runner.progress.on_update = hook
    assert _drive(runner, escape) == {"CANCELLED"}
    assert len(runner.progress.stages) == 1 and "Cancelled" in reports.text()
    assert _scene_state() == state


def test_a_bad_selection_is_refused_before_the_worker_starts(scene):
    bad = mesh_object("bad", np.ones((10, 3)))
    operators = _module("operators")
    errors = importlib.import_module(f"{MODULE}.point2skeleton_addon.core.errors")
    with pytest.raises(errors.InputError, match=r"'bad': .*zero size"):
        operators.skeletonize_job(bpy.context, [bad], scene.point2skeleton, Reports())
    op = bpy.context.window_manager.operator_properties_last("point2skeleton.skeletonize_poses")
    with pytest.raises(errors.InputError, match="without shape keys"):
        _module("sequence").poses_job(bpy.context, [bad], bad, op, Reports())


def test_the_first_click_says_the_engine_is_loading(extension):
    """A fresh session without the preload: an empty mesh is refused at once with nothing of the
    engine imported; the first run's first stage says the engine is loading, and the second's
    does not."""
    script = textwrap.dedent(f"""
        import sys, time, bpy, addon_utils, numpy as np
        addon_utils.enable("{MODULE}")
        ops = sys.modules["{MODULE}.point2skeleton_addon.blender.operators"]
        jobs = sys.modules["{MODULE}.point2skeleton_addon.blender.jobs"]
        errors = sys.modules["{MODULE}.point2skeleton_addon.core.errors"]
        class Event:
            type = "TIMER"
        def add(name, points):
            mesh = bpy.data.meshes.new(name)
            mesh.from_pydata(points, [], [])
            obj = bpy.data.objects.new(name, mesh)
            bpy.context.scene.collection.objects.link(obj)
            return obj
        try:
            ops.skeletonize_job(bpy.context, [add("empty", [])], bpy.context.scene.point2skeleton, print)
        except errors.InputError as e:
            print("REFUSED", str(e))
        print("LOADED", sorted(m for m in ("torch", "trimesh", "scipy") if m in sys.modules))
        rng = np.random.default_rng(0)
        cloud = add("cloud", (rng.normal(size=(2000, 3)) * [1.0, 0.2, 0.2]).tolist())
        for _ in range(2):
            job = ops.skeletonize_job(bpy.context, [cloud], bpy.context.scene.point2skeleton, print)
            runner = jobs.Runner(job, print)
            runner.start(bpy.context)
            while (result := runner.step(bpy.context, Event())) == {{"PASS_THROUGH"}}:
                time.sleep(0.05)
            print("RESULT", sorted(result), "FIRST", runner.progress.stages[0][0])
    """)
    env = {**os.environ, "POINT2SKELETON_PRELOAD": "0"}
    run = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=600)
    lines = run.stdout.splitlines()
    assert any(line.startswith("REFUSED") and "'empty'" in line and "no points" in line for line in lines), run.stdout
    assert "LOADED []" in lines, run.stdout + run.stderr[-3000:]
    results = [line for line in lines if line.startswith("RESULT")]
    assert results == [
        "RESULT ['FINISHED'] FIRST Loading the skeleton engine…",
        "RESULT ['FINISHED'] FIRST cloud (1/1): preparing the surface",
    ], run.stdout + run.stderr[-3000:]
