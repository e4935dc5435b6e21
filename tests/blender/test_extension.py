"""The installed extension: operator, geometry, placement, attributes, undo and redo, envelope, errors."""

from __future__ import annotations

import importlib

import addon_utils
import bmesh
import bpy
import numpy as np
import pytest

from tests.support.blender import MODULE, USER_RESOURCES, capsule_points, mesh_object, reset_file, skeleton_arrays
from tests.support.procedural import select


def _run(**props):
    return bpy.ops.point2skeleton.skeletonize(**props)


def _cancelled(match: str, **props) -> None:
    """Run expecting CANCELLED with an ERROR report (bpy.ops raises it as RuntimeError) that
    matches ``match``, and check nothing was left behind."""
    before = _count()
    with pytest.raises(RuntimeError, match=match):
        _run(**props)
    assert _count() == before


def _axis_distance(points, start, end):
    d = end - start
    t = np.clip(((points - start) @ d) / (d @ d), 0, 1)
    return np.linalg.norm(points - (start + t[:, None] * d), axis=1)


def test_the_network_runs_from_the_bundled_wheels(extension, bundles_torch):
    """The numpy network on the CPU; torch, where the zip bundles it, imports from the zip (for
    its backend, when asked for); else there is no torch at all."""
    import importlib

    network = importlib.import_module(f"{MODULE}.point2skeleton_addon.core.network.inference").load_network()
    if bundles_torch:
        import torch

        assert torch.__file__.startswith(USER_RESOURCES)
        assert "extensions" in torch.__file__
        assert network.backend == "numpy"
    else:
        with pytest.raises(ImportError):
            import torch
        assert network.backend == "numpy"
    import trimesh

    assert trimesh.__file__.startswith(USER_RESOURCES)


def test_point_cloud_mesh_gives_inscribed_spheres_in_world_space(scene):
    src = mesh_object("capsule", capsule_points(), location=(2.0, 1.0, 0.5))
    select(src)
    assert _run(skeletal_points=100, seed=0) == {"FINISHED"}
    skel = bpy.data.objects["capsule_skeleton"]
    assert skel.users_collection[0].name == "Skeletons"
    assert np.allclose(np.array(skel.matrix_world), np.eye(4))
    attr = skel.data.attributes["radius"]
    assert attr.domain == "POINT" and attr.data_type == "FLOAT"
    centers, radii = skeleton_arrays(skel)
    assert 4 <= len(centers) <= 100 and (radii > 0).all()
    offset = np.array([2.0, 1.0, 0.5])  # the object's location: the skeleton is in world space
    dist = _axis_distance(centers, offset + [-0.8, 0, 0], offset + [0.8, 0, 0])
    assert (dist < 0.25).all()  # inside the capsule
    assert np.median(np.abs(dist + radii - 0.25)) < 0.3 * 0.25  # each sphere touches the surface
    assert skel["p2s_seed"] == 0 and skel["p2s_skeletal_points"] == 100
    assert skel["p2s_model"].startswith("point2skeleton")
    assert skel["p2s_source"] == "capsule"


def _pieces(obj) -> int:
    """Connected parts of a mesh object's vertices over its edges (a face's sides are edges)."""
    from scipy.sparse import coo_matrix  # the extension's own wheel
    from scipy.sparse.csgraph import connected_components

    mesh = obj.data
    ends = np.empty(len(mesh.edges) * 2, dtype=np.int64)
    mesh.edges.foreach_get("vertices", ends)
    a, b = ends.reshape(-1, 2).T
    n = len(mesh.vertices)
    return connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n)), directed=False)[0]


def test_a_sparse_point_cloud_gets_a_skeleton_on_its_axis(scene):
    """600 vertices of a capsule (a low-poly model's, or a sparse scan's), fewer than the
    network's 2000: the repeats that pad them do not count as samples (counted, they put the
    spheres on its surface samples, in 2 pieces)."""
    src = mesh_object("sparse", capsule_points(600), location=(-1.0, 2.0, 0.0))
    select(src)
    assert _run(skeletal_points=100, seed=0) == {"FINISHED"}
    skel = bpy.data.objects["sparse_skeleton"]
    centers, radii = skeleton_arrays(skel)
    offset = np.array([-1.0, 2.0, 0.0])
    dist = _axis_distance(centers, offset + [-0.8, 0, 0], offset + [0.8, 0, 0])
    assert _pieces(skel) == 1 and dist.max() < 0.1 and (radii > 0).all()


def test_surface_mesh_uses_modifiers_and_the_world_transform(scene):
    bpy.ops.mesh.primitive_cylinder_add(vertices=32, radius=0.2, depth=1.0)
    src = bpy.context.active_object
    src.name = "rod"
    mod = src.modifiers.new("array", "ARRAY")
    mod.count = 3
    mod.relative_offset_displace = (0, 0, 1)  # three cylinders stacked along local z: 3 long
    src.rotation_euler = (0, np.pi / 2, 0)  # local z -> world x
    src.location = (0, 5, 0)
    bpy.context.view_layer.update()
    select(src)
    assert _run(skeletal_points=64) == {"FINISHED"}
    centers, radii = skeleton_arrays(bpy.data.objects["rod_skeleton"])
    assert 48 <= len(centers) <= 96  # refinement drops outside spheres and adds at most half as many again
    np.testing.assert_allclose(np.median(centers[:, 1]), 5.0, atol=0.05)
    assert np.abs(centers[:, 2]).max() < 0.2
    assert centers[:, 0].max() - centers[:, 0].min() > 2.0  # the array modifier was applied
    assert 0.08 < np.median(radii) < 0.3


@pytest.mark.skipif(bpy.app.version < (4, 3, 0), reason="Blender 4.2 cannot convert a mesh to a point cloud")
def test_pointcloud_object(scene):
    src = mesh_object("cloud", capsule_points(seed=1))
    select(src)
    bpy.ops.object.convert(target="POINTCLOUD")
    cloud = bpy.context.active_object
    assert cloud.type == "POINTCLOUD"
    select(cloud)
    assert _run() == {"FINISHED"}
    centers, radii = skeleton_arrays(bpy.data.objects[f"{cloud.name}_skeleton"])
    dist = _axis_distance(centers, np.array([-0.8, 0, 0]), np.array([0.8, 0, 0]))
    assert (dist < 0.25).all() and np.median(np.abs(dist + radii - 0.25)) < 0.3 * 0.25


def test_a_mesh_with_faces_wound_the_wrong_way_gets_the_skeleton_of_one_wound_right(scene, capfd):
    """A UV-sphere capsule whose faces on one side were flipped (their normals inwards, as an
    export can leave them): the operator warns that it turned them, and the skeleton is the one
    of the same object with consistent normals."""
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=0.5)
    src = bpy.context.active_object
    src.name = "flipped"
    src.scale = (2.0, 0.5, 0.5)  # an ellipsoid along x
    bpy.ops.object.transform_apply(scale=True)
    select(src)
    assert _run() == {"FINISHED"}
    good, _ = skeleton_arrays(bpy.data.objects["flipped_skeleton"])
    bm = bmesh.new()
    bm.from_mesh(src.data)
    bmesh.ops.reverse_faces(bm, faces=[f for f in bm.faces if f.calc_center_median().y > 0.1])
    bm.to_mesh(src.data)
    bm.free()
    capfd.readouterr()
    select(src)
    assert _run() == {"FINISHED"}
    assert "faces are wound against their neighbours" in "".join(capfd.readouterr())
    again, _ = skeleton_arrays(bpy.data.objects["flipped_skeleton"])  # the first skeleton replaced
    assert "flipped_skeleton.001" not in bpy.data.objects
    np.testing.assert_allclose(again, good, atol=1e-6)


def test_running_again_replaces_the_result_unless_asked_to_keep_it(scene):
    """Skeletonize run again on a source replaces its skeleton and envelope (names kept, no
    ``.001`` copies, the old meshes gone); with Keep Previous the earlier result stays."""
    bpy.ops.mesh.primitive_uv_sphere_add(segments=24, ring_count=12, radius=0.5)
    src = bpy.context.active_object
    src.name = "cap"
    src.scale = (2.0, 0.5, 0.5)
    bpy.ops.object.transform_apply(scale=True)
    select(src)
    assert _run(envelope=True) == {"FINISHED"}
    meshes = len(bpy.data.meshes)
    select(src)
    assert _run(envelope=True, seed=1) == {"FINISHED"}
    names = sorted(o.name for o in bpy.data.objects if o.get("p2s_source") == "cap")
    assert names == ["cap_envelope", "cap_skeleton"] and len(bpy.data.meshes) == meshes
    skeleton = bpy.data.objects["cap_skeleton"]
    assert skeleton.get("p2s_seed") == 1 and skeleton.data.name == "cap_skeleton"
    select(src)
    assert _run(keep_previous=True) == {"FINISHED"}
    kept = sorted(o.name for o in bpy.data.objects if o.get("p2s_source") == "cap")
    assert kept == ["cap_envelope", "cap_skeleton", "cap_skeleton.001"]


def test_an_object_of_overlapping_parts_gets_the_skeleton_of_their_union(scene):
    """Two long capsules (UV spheres scaled along their axes) crossing in a plus, joined into one
    object as separate closed parts, each running through the other: the parts of each surface
    inside the other are left out, and the skeleton is two curves on the two axes, not a sheet of
    triangles across the crossing."""
    made = []
    for rotation in ((0.0, 0.0, 0.0), (0.0, 0.0, np.pi / 2)):
        bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=0.5, rotation=rotation)
        obj = bpy.context.active_object
        obj.scale = (2.0, 0.3, 0.3)
        bpy.ops.object.transform_apply(rotation=True, scale=True)
        made.append(obj)
    select(*made)
    bpy.context.view_layer.objects.active = made[0]
    bpy.ops.object.join()
    plus = bpy.context.active_object
    plus.name = "plus"
    select(plus)
    assert _run() == {"FINISHED"}
    centers, _ = skeleton_arrays(bpy.data.objects["plus_skeleton"])
    off_axis = np.minimum(np.abs(centers[:, 1]), np.abs(centers[:, 0]))  # distance from the nearer axis, in xy
    assert np.median(off_axis) < 0.01 and off_axis.max() < 0.1 and np.abs(centers[:, 2]).max() < 0.05
    assert len(bpy.data.objects["plus_skeleton"].data.polygons) < 10  # with the inner surfaces: 54 triangles


def test_a_head_split_at_its_seams_leaves_its_eye_out(scene):
    """A ball with its left half on copies of its vertices (a seam, as a glTF import leaves it)
    and an eye inside, as one object: the ball is read as closed across the seam, so the eye's
    surface is inside it and left out; the skeleton is the ball's, spheres of radius about 1 at
    its middle. Read as two open halves, it would give 41 spheres of median radius 0.27 and 78
    triangles around the eye."""
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=4, radius=1.0)
    ball = bpy.context.active_object
    v = np.array([x.co[:] for x in ball.data.vertices])
    f = np.array([p.vertices[:] for p in ball.data.polygons])
    bpy.data.objects.remove(ball)
    f[v[f].mean(1)[:, 0] < 0] += len(v)  # the left half on its own copies of the vertices
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=2, radius=0.2)
    eye = bpy.context.active_object
    ev = np.array([x.co[:] for x in eye.data.vertices]) + [0.5, 0.0, 0.0]
    ef = np.array([p.vertices[:] for p in eye.data.polygons])
    bpy.data.objects.remove(eye)
    head = mesh_object("head", np.vstack([v, v, ev]), np.vstack([f, ef + 2 * len(v)]))
    select(head)
    assert _run() == {"FINISHED"}
    _, radii = skeleton_arrays(bpy.data.objects["head_skeleton"])
    assert np.median(radii) > 0.9 and len(bpy.data.objects["head_skeleton"].data.polygons) < 10


def test_a_scanned_cloud_with_floaters_is_skeletonized_without_them(scene, capfd):
    """A scanned cloud (a vertex-only mesh, as a scan's PLY imports) with three floaters far from
    it: the operator finishes, warns that it ignored them, and the skeleton lies on the capsule's
    axis, as without them."""
    floaters = np.array([[4.0, 3.0, -2.0], [-5.0, 1.0, 3.0], [0.5, -6.0, 0.5]])
    cloud = mesh_object("scan", np.vstack([capsule_points(seed=1), floaters]))
    select(cloud)
    assert _run() == {"FINISHED"}
    assert "ignored 3 of" in capfd.readouterr().out + capfd.readouterr().err
    centers, _ = skeleton_arrays(bpy.data.objects[f"{cloud.name}_skeleton"])
    dist = _axis_distance(centers, np.array([-0.8, 0, 0]), np.array([0.8, 0, 0]))
    assert dist.max() < 0.25 / 2 and np.ptp(centers[:, 0]) > 1.2


def test_envelope_and_sphere_preview(scene):
    src = mesh_object("capsule", capsule_points())
    select(src)
    assert _run(envelope=True, envelope_mode="watertight", sphere_preview=True) == {"FINISHED"}
    env = bpy.data.objects["capsule_envelope"]
    bm = bmesh.new()
    bm.from_mesh(env.data)
    assert all(e.is_manifold for e in bm.edges)
    assert bm.calc_volume(signed=True) > 0.5 * (np.pi * 0.25**2 * 1.6)
    bm.free()
    skel = bpy.data.objects["capsule_skeleton"]
    assert skel.modifiers[0].type == "NODES" and skel.modifiers[0].node_group is not None
    _, radii = skeleton_arrays(skel)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    scales = [
        inst.matrix_world.to_scale()[0]
        for inst in depsgraph.object_instances
        if inst.is_instance and inst.parent and inst.parent.original == skel
    ]
    assert len(scales) == len(radii)
    np.testing.assert_allclose(sorted(scales), sorted(radii), rtol=1e-4)


def test_primitives_envelope(scene, extension):
    """Closed primitives (every edge between two faces) whose vertices lie on the true envelope of
    the skeleton or inside it (in another primitive), never outside, and reach as far as it."""
    select(mesh_object("capsule", capsule_points()))
    assert _run(envelope=True, envelope_mode="primitives") == {"FINISHED"}
    env = bpy.data.objects["capsule_envelope"]
    bm = bmesh.new()
    bm.from_mesh(env.data)
    assert len(bm.faces) > 0 and all(len(e.link_faces) == 2 for e in bm.edges)
    bm.free()
    core = importlib.import_module(f"{MODULE}.point2skeleton_addon.core.envelope.distance")
    objects = importlib.import_module(f"{MODULE}.point2skeleton_addon.blender.objects")
    skel = objects.skeleton_from_object(bpy.data.objects["capsule_skeleton"])
    co = np.empty(len(env.data.vertices) * 3)
    env.data.vertices.foreach_get("co", co)
    d = core.envelope_distance(skel, co.reshape(-1, 3))
    diag = float(np.linalg.norm(np.ptp(skel.centers, axis=0)) + 2 * skel.radii.max())
    assert d.max() < 1e-4 * diag  # never outside the true envelope
    v = co.reshape(-1, 3)  # and as far out as it: the bounding boxes agree to an edge length
    lo, hi = (skel.centers - skel.radii[:, None]).min(0), (skel.centers + skel.radii[:, None]).max(0)
    assert np.abs(v.min(0) - lo).max() < 0.03 * diag and np.abs(v.max(0) - hi).max() < 0.03 * diag
    assert (np.abs(d) < 1e-4 * diag).mean() > 0.02  # on it wherever no other primitive covers it (a chain of
    # ~100 round cones along an axis covers most of each other)


def test_undo_removes_what_skeletonize_made_and_redo_brings_it_back(scene):
    """One real undo step in bpy's background mode: the module has a window and an undo stack
    (``ed.undo`` polls False only while there is no step to go back to). Called as the UI calls
    it (``undo=True``: bpy.ops' Python default is False), the operator pushes its own step
    because of its UNDO flag; without the flag there is no step after the capsule's to undo."""
    assert {"REGISTER", "UNDO"} <= bpy.types.POINT2SKELETON_OT_skeletonize.bl_options  # and Adjust Last Operation
    select(mesh_object("capsule", capsule_points()))
    bpy.ops.ed.undo_push(message="capsule")
    made = {"capsule_skeleton", "capsule_envelope"}
    assert bpy.ops.point2skeleton.skeletonize("EXEC_DEFAULT", True, skeletal_points=100, envelope=True) == {"FINISHED"}
    assert made <= set(bpy.data.objects.keys())
    centers, radii = skeleton_arrays(bpy.data.objects["capsule_skeleton"])
    assert bpy.ops.ed.undo.poll()  # a step to go back to: the operator's own
    bpy.ops.ed.undo()  # Python's object references are stale from here on: look them up again
    assert set(bpy.data.objects.keys()) == {"capsule"}
    assert set(bpy.data.meshes.keys()) == {"capsule"} and "Skeletons" not in bpy.data.collections
    bpy.ops.ed.redo()
    assert made <= set(bpy.data.objects.keys())
    again_centers, again_radii = skeleton_arrays(bpy.data.objects["capsule_skeleton"])
    assert np.array_equal(again_centers, centers) and np.array_equal(again_radii, radii)


def _count():
    return len(bpy.data.objects), len(bpy.data.meshes)


def test_poll_refuses_an_empty_or_wrong_selection(scene):
    select()
    with pytest.raises(RuntimeError, match="poll"):
        _run()
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    bpy.context.scene.collection.objects.link(cam)
    select(cam)
    with pytest.raises(RuntimeError, match="poll"):
        _run()


@pytest.mark.parametrize(
    ("vertices", "message"),
    [
        (np.empty((0, 3)), "no points"),
        (np.eye(3), "at least 4 points"),
        (np.ones((50, 3)), "zero size"),
        (np.vstack([capsule_points(200), [[np.nan, 0, 0]]]), "NaN or inf"),
        (np.vstack([capsule_points(200), [[np.inf, 0, 0]]]), "NaN or inf"),
    ],
    ids=["empty", "three-points", "zero-size", "nan", "inf"],
)
def test_bad_geometry_is_cancelled_and_leaves_nothing(scene, vertices, message):
    select(mesh_object("bad", vertices))
    _cancelled(f"'bad': .*{message}")


def test_multi_object_run_skips_the_bad_object(scene):
    good = mesh_object("good", capsule_points())
    bad = mesh_object("bad", np.ones((10, 3)))
    select(good, bad)
    assert _run() == {"FINISHED"}
    assert "good_skeleton" in bpy.data.objects and "bad_skeleton" not in bpy.data.objects


@pytest.mark.parametrize("content", [None, b"definitely not a torch file"], ids=["missing", "corrupt"])
def test_missing_or_corrupt_weights_are_cancelled(scene, tmp_path, content):
    path = tmp_path / "model.pt"
    if content is not None:
        path.write_bytes(content)
    bpy.context.preferences.addons[MODULE].preferences.model_file = str(path)
    select(mesh_object("capsule", capsule_points()))
    _cancelled(f"model file .*{path.name}")


def test_failed_torch_import_falls_back_to_numpy_inference(scene, monkeypatch):
    import sys

    for name in [m for m in sys.modules if m.startswith(f"{MODULE}.point2skeleton_addon.core")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "torch", None)
    select(mesh_object("capsule", capsule_points()))
    assert _run(skeletal_points=32) == {"FINISHED"}
    centers, _ = skeleton_arrays(bpy.data.objects["capsule_skeleton"])
    assert (_axis_distance(centers, np.array([-0.8, 0, 0]), np.array([0.8, 0, 0])) < 0.25).all()
    assert sys.modules[f"{MODULE}.point2skeleton_addon.core.network.inference"].load_network().backend == "numpy"


def test_failed_engine_import_is_cancelled(scene, monkeypatch):
    import sys

    for name in [m for m in sys.modules if m.startswith(f"{MODULE}.point2skeleton_addon.core")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "trimesh", None)
    select(mesh_object("capsule", capsule_points()))
    _cancelled("cannot import the skeletonization engine")


def test_bad_selection_is_reported_before_the_engine_loads(extension):
    """A fresh Blender session: an empty mesh is refused with neither torch, trimesh nor scipy imported."""
    import subprocess
    import sys
    import textwrap

    script = textwrap.dedent(f"""
        import sys, bpy, addon_utils
        addon_utils.enable("{MODULE}")
        mesh = bpy.data.meshes.new("empty")
        obj = bpy.data.objects.new("empty", mesh)
        bpy.context.scene.collection.objects.link(obj)
        for o in bpy.context.scene.objects:
            o.select_set(o is obj)
        bpy.context.view_layer.objects.active = obj
        try:
            bpy.ops.point2skeleton.skeletonize()
        except RuntimeError as e:
            print("REPORT", str(e).strip().splitlines()[-1])
        print("LOADED", sorted(m for m in ("torch", "trimesh", "manifold3d", "networkx", "scipy") if m in sys.modules))
    """)
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    lines = run.stdout.splitlines()
    assert any(line.startswith("REPORT") and "'empty'" in line and "no points" in line for line in lines), run.stdout
    assert "LOADED []" in lines, run.stdout + run.stderr


def test_preload_at_registration_loads_the_model_once(extension):
    """A fresh session with the preload on (as in an interactive Blender): registration starts
    it and returns, a bad selection is reported without waiting for it, the first Skeletonize
    uses the model it loaded and the second loads nothing again. Quitting while it runs exits
    cleanly (the exit waits for it: torch aborted the process when it ended mid-load)."""
    import os
    import subprocess
    import sys
    import textwrap

    script = textwrap.dedent(f"""
        import sys, bpy, addon_utils, numpy as np
        addon_utils.enable("{MODULE}")
        run = sys.modules["{MODULE}.point2skeleton_addon.blender.run"]
        job = run.PRELOAD["job"]
        def select(mesh):
            obj = bpy.data.objects.new(mesh.name, mesh)
            bpy.context.scene.collection.objects.link(obj)
            for o in bpy.context.scene.objects:
                o.select_set(o is obj)
            bpy.context.view_layer.objects.active = obj
        select(bpy.data.meshes.new("empty"))
        try:
            bpy.ops.point2skeleton.skeletonize()
        except RuntimeError as e:
            print("REPORT", str(e).strip().splitlines()[-1])
        if sys.argv[-1] != "click":  # quit during the imports, or in the warm-up forward pass
            import time, traceback
            def in_forward():
                frame = sys._current_frames().get(job._thread.ident)
                return frame is not None and any(f.name == "predict" for f in traceback.extract_stack(frame))
            while sys.argv[-1] == "forward" and job.running and not in_forward():
                time.sleep(0.001)
            print("QUIT", job.running)
            sys.exit(0)
        mesh = bpy.data.meshes.new("capsule")
        rng = np.random.default_rng(0)
        mesh.from_pydata((rng.normal(size=(2000, 3)) * [1.0, 0.2, 0.2]).tolist(), [], [])
        select(mesh)
        for _ in range(2):
            print("CLICK", sorted(bpy.ops.point2skeleton.skeletonize(skeletal_points=32)))
            select(mesh)
        inference = sys.modules["{MODULE}.point2skeleton_addon.core.network.inference"]
        loads = inference._torch_network.cache_info().misses + inference._load_numpy.cache_info().misses
        print("PRELOAD", job.error, job.network is inference.load_network(), loads)
    """)
    env = {**os.environ, "POINT2SKELETON_PRELOAD": "1"}
    for mode in ("click", "import", "forward"):
        run = subprocess.run([sys.executable, "-c", script, mode], env=env, capture_output=True, text=True, timeout=600)
        lines = run.stdout.splitlines()
        assert run.returncode == 0, run.stdout + run.stderr[-3000:]
        assert "terminate" not in run.stderr and "Exception ignored" not in run.stderr, run.stderr[-3000:]
        assert any(line.startswith("REPORT") and "no points" in line for line in lines), run.stdout
        if mode == "click":
            assert lines.count("CLICK ['FINISHED']") == 2, run.stdout + run.stderr[-3000:]
            assert "PRELOAD None True 1" in lines, run.stdout


def test_a_failed_preload_is_reported_by_the_click(scene, tmp_path):
    from importlib import import_module

    path = tmp_path / "model.pt"
    path.write_bytes(b"definitely not a torch file")
    run = import_module(f"{MODULE}.point2skeleton_addon.blender.run")
    try:
        job = run.start_preload(str(path))
        assert job.wait(600) and "corrupt" in str(job.error)
        bpy.context.preferences.addons[MODULE].preferences.model_file = str(path)
        select(mesh_object("capsule", capsule_points()))
        _cancelled(f"model file is corrupt .*{path.name}")
    finally:
        run.PRELOAD.pop("job")


def test_unregister_and_register_twice(scene):
    for _ in range(2):
        addon_utils.disable(MODULE)
        assert not hasattr(bpy.types.Scene, "point2skeleton")
        addon_utils.enable(MODULE)
        assert hasattr(bpy.types.Scene, "point2skeleton")
    select(mesh_object("capsule", capsule_points()))
    assert _run(skeletal_points=32) == {"FINISHED"}


def test_panel_and_menu_are_registered(extension):
    assert bpy.types.P2S_PT_skeleton.bl_category == "Skeleton"
    draw_funcs = bpy.types.VIEW3D_MT_object._dyn_ui_initialize()
    assert any(getattr(f, "__module__", "").startswith(MODULE) for f in draw_funcs)


def test_zip_bundles_the_wheels_and_leaves_out_development_files(extension_zip):
    import sys
    import zipfile

    names = zipfile.ZipFile(extension_zip).namelist()
    wheels = [n for n in names if n.startswith("wheels/")]
    # torch 2.13.0 has a Linux x64 CPU wheel for Python 3.11 only; the 3.13 zip runs numpy inference
    assert any(n.startswith("wheels/torch-2.13.0+cpu") for n in wheels) == (sys.version_info < (3, 12))
    assert not any("nvidia" in n or "triton" in n for n in wheels)
    assert any(n.startswith("wheels/trimesh-") for n in wheels) and any("manifold3d" in n for n in wheels)
    assert not any(n.startswith("wheels/numpy-") for n in wheels)
    assert "point2skeleton_addon/weights/point2skeleton_cpu.pt" in names
    assert not any(n.startswith(("tests/", "tools/")) or "__pycache__" in n for n in names)


def test_each_test_starts_from_an_empty_file(scene):
    select(mesh_object("capsule", capsule_points()))
    assert _run(envelope=True, sphere_preview=True) == {"FINISHED"}
    bpy.data.armatures.new("rig")
    assert bpy.data.collections and bpy.data.node_groups and bpy.data.armatures
    reset_file()
    for kind in ("objects", "meshes", "collections", "node_groups", "armatures"):
        assert len(getattr(bpy.data, kind)) == 0, kind
    select(mesh_object("capsule", capsule_points()))
    assert _run(skeletal_points=16) == {"FINISHED"}  # still registered


def test_surface_points_reach_the_engine_and_are_stored(scene):
    # a dense scan read at 8000 surface points: another skeleton than the default 2000's, on the same axis
    points = capsule_points(20000)
    runs = {}
    for k in (2000, 8000):
        src = mesh_object(f"dense{k}", points)
        select(src)
        assert _run(surface_points=k) == {"FINISHED"}
        skel = bpy.data.objects[f"dense{k}_skeleton"]
        assert skel["p2s_surface_points"] == k
        centers, radii = skeleton_arrays(skel)
        axis = _axis_distance(centers, np.array([-0.8, 0, 0]), np.array([0.8, 0, 0]))
        assert _pieces(skel) == 1 and axis.max() < 0.05 and np.median(np.abs(radii - 0.25)) < 0.02
        runs[k] = centers
    assert len(runs[2000]) != len(runs[8000]) or not np.allclose(runs[2000], runs[8000])


def test_the_panel_hints_at_surface_points_for_a_dense_cloud(scene):
    panel = importlib.import_module(f"{MODULE}.point2skeleton_addon.blender.panel")
    dense = mesh_object("dense", capsule_points(9000))
    select(dense)
    assert panel._dense_hint(bpy.context, 2000) == "9000 points: raise Surface Points for finer detail"
    assert panel._dense_hint(bpy.context, 4000) is None
    sparse = mesh_object("sparse", capsule_points(2000))
    select(sparse)
    assert panel._dense_hint(bpy.context, 2000) is None
