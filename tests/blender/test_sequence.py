"""Skeletonize Poses on the installed extension: three wolf poses (separate meshes, with the
Armature option) and a procedural bending limb (one mesh with shape keys). The skeleton has a
shape key per pose at the core's centers, keyed so that the skeleton plays the poses over the
frames; the armature keyed per pose moves the rigged mesh onto each pose; a second run replaces
the first; bad selections are cancelled with nothing made."""

from __future__ import annotations

import importlib
from pathlib import Path

import bpy
import numpy as np
import pytest

from tests.support.blender import MODULE, mesh_object
from tests.support.procedural import select

WOLF = Path("/work/shared/data/characters/wolf")
ANGLES = (0.0, 0.6, 1.2)  # the limb's bend in each pose (radians)
TOLERANCE = 1e-5  # float32 shape-key coordinates against the core's float64 centers (1 m scale)


def _world(obj, evaluated=True):
    """World-space vertices ``(V, 3)`` and triangles ``(F, 3)`` of an object (evaluated: modifiers,
    shape keys and the current frame applied)."""
    src = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()) if evaluated else obj
    mesh = src.to_mesh()
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    mesh.calc_loop_triangles()
    tris = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int64)
    mesh.loop_triangles.foreach_get("vertices", tris)
    src.to_mesh_clear()
    m = np.array(obj.matrix_world)
    return co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3], tris.reshape(-1, 3)


def _core(poses, tris, **options):
    """The core's skeleton across ``poses`` with the panel's Skeletonize settings."""
    trimesh = importlib.import_module("trimesh")  # the extension's bundled wheel
    core = importlib.import_module(f"{MODULE}.point2skeleton_addon.core.sequence")
    props = importlib.import_module(f"{MODULE}.point2skeleton_addon.blender.properties")
    skel = props.core_options(bpy.context.scene.point2skeleton)
    meshes = [trimesh.Trimesh(v, tris, process=False) for v in poses]
    return core.skeletonize_sequence(meshes, core.SequenceOptions(**options), skel)


def _key_positions(skeleton):
    blocks = skeleton.data.shape_keys.key_blocks
    out = []
    for kb in list(blocks)[1:]:
        co = np.empty(len(kb.data) * 3)
        kb.data.foreach_get("co", co)
        out.append(co.reshape(-1, 3))
    return np.stack(out)


def _assert_plays(skeleton, frames, centers):
    """At each pose's frame the evaluated skeleton stands in that pose."""
    scene = bpy.context.scene
    for p, f in enumerate(frames):
        scene.frame_set(f)
        v, _ = _world(skeleton)
        assert np.abs(v - centers[p]).max() < TOLERANCE, (p, f)


def _limb(name="limb"):
    """An elongated sphere (radius 0.12, 1.6 long along z) with a shape key per bend: the upper
    half rotated about x with a smooth blend over 0.3 around the middle."""
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=24, radius=1.0)
    obj = bpy.context.active_object
    obj.name = name
    co = np.empty(len(obj.data.vertices) * 3)
    obj.data.vertices.foreach_get("co", co)
    base = co.reshape(-1, 3) * [0.12, 0.12, 0.8]
    obj.data.vertices.foreach_set("co", base.ravel())
    obj.data.update()
    t = np.clip((base[:, 2] + 0.15) / 0.3, 0, 1)
    blend = t * t * (3 - 2 * t)
    poses = []
    for i, angle in enumerate(ANGLES):
        a = angle * blend
        y, z = base[:, 1], base[:, 2]
        v = np.column_stack([base[:, 0], y * np.cos(a) - z * np.sin(a), y * np.sin(a) + z * np.cos(a)])
        kb = obj.shape_key_add(name="Basis" if i == 0 else f"bend {i}", from_mix=False)
        kb.data.foreach_set("co", v.ravel())
        poses.append(v)
    return obj, poses


@pytest.fixture
def limb(scene):
    return _limb()


def test_shape_keys_give_a_skeleton_that_plays_the_bends(limb):
    obj, poses = limb
    select(obj)
    assert bpy.ops.point2skeleton.skeletonize_poses(reference=0) == {"FINISHED"}
    skeleton = bpy.data.objects["limb_skeleton"]
    keys = skeleton.data.shape_keys
    assert [kb.name for kb in keys.key_blocks] == ["Rest", "Basis", "bend 1", "bend 2"]  # a key per pose
    _, tris = _world(obj, evaluated=False)
    stored = []  # the poses as Blender stores them (float32), what the operator reads
    for kb in obj.data.shape_keys.key_blocks:
        co = np.empty(len(kb.data) * 3, dtype=np.float32)
        kb.data.foreach_get("co", co)
        stored.append(co.reshape(-1, 3).astype(np.float64))
    assert np.abs(np.stack(stored) - np.stack(poses)).max() < TOLERANCE
    seq = _core(stored, tris, reference=0)
    assert np.abs(_key_positions(skeleton) - seq.centers).max() < TOLERANCE
    assert keys.animation_data is not None and keys.animation_data.action is not None
    start = bpy.context.scene.frame_start
    _assert_plays(skeleton, [start + p for p in range(len(ANGLES))], seq.centers)
    assert skeleton.data.attributes["radius"].domain == "POINT"
    # the bent pose's skeleton follows the bend: its top spheres turn toward -y
    assert seq.centers[2][seq.centers[0][:, 2] > 0.4][:, 1].mean() < -0.3


def test_running_again_replaces_the_result(limb):
    obj, _ = limb
    select(obj)
    assert bpy.ops.point2skeleton.skeletonize_poses(reference=0) == {"FINISHED"}
    counts = len(bpy.data.meshes), len(bpy.data.actions), len(bpy.data.shape_keys)
    select(obj)
    assert bpy.ops.point2skeleton.skeletonize_poses(reference=0) == {"FINISHED"}
    assert [o.name for o in bpy.data.objects if o.name.startswith("limb_")] == ["limb_skeleton"]
    assert (len(bpy.data.meshes), len(bpy.data.actions), len(bpy.data.shape_keys)) == counts


def _names():
    return (
        sorted(o.name for o in bpy.data.objects),
        len(bpy.data.meshes),
        len(bpy.data.armatures),
        len(bpy.data.actions),
    )


def test_bad_selections_are_cancelled_with_nothing_made(scene):
    plain = mesh_object("plain", [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)], [(0, 1, 2), (0, 1, 3), (0, 2, 3)])
    other = mesh_object("other", [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 1)], [(0, 1, 2), (2, 3, 4)])
    empty = bpy.data.objects.new("empty", None)
    scene.collection.objects.link(empty)
    before = _names()
    for objects, message in (
        ([plain], "without shape keys"),
        ([plain, empty], "empty object"),
        ([plain, other], "vertices"),
    ):
        select(*objects)
        with pytest.raises(RuntimeError, match=message):
            bpy.ops.point2skeleton.skeletonize_poses(correspondence="vertices")
        assert _names() == before


def test_wolf_poses_give_one_rig_that_reproduces_each_pose(scene):
    files = sorted(WOLF.glob("wolf-*.obj"))[:3]
    if len(files) < 3:
        pytest.skip(f"the wolf poses are not under {WOLF} (the shared character data)")
    objects = []
    for f in files:
        bpy.ops.wm.obj_import(filepath=str(f))
        objects.append(bpy.context.selected_objects[0])
    select(*objects)  # the first (wolf-1) is active: the reference
    assert bpy.ops.point2skeleton.skeletonize_poses(rig=True, rig_iterations=4) == {"FINISHED"}
    name = objects[0].name
    skeleton = bpy.data.objects[f"{name}_skeleton"]
    armature = bpy.data.objects[f"{name}_rig"]
    rigged = bpy.data.objects[f"{name}_rigged"]
    poses = [_world(o) for o in sorted(objects, key=lambda o: o.name)]
    seq = _core([v for v, _ in poses], poses[0][1], reference=0)
    assert np.abs(_key_positions(skeleton) - seq.centers).max() < TOLERANCE
    start = bpy.context.scene.frame_start
    frames = [start + p for p in range(len(poses))]
    _assert_plays(skeleton, frames, seq.centers)
    assert {g.name for g in rigged.vertex_groups} == {b.name for b in armature.data.bones}
    assert any(m.type == "ARMATURE" and m.object == armature for m in rigged.modifiers)
    for p, f in enumerate(frames):
        bpy.context.scene.frame_set(f)
        target = poses[p][0]
        diag = float(np.linalg.norm(target.max(0) - target.min(0)))
        error = np.linalg.norm(_world(rigged)[0] - target, axis=1).mean() / diag
        assert error < 0.01, (p, error)


def _write_pc2(path: Path, frames: np.ndarray, start: float) -> None:
    """A PC2 point cache: the 32-byte header (signature, version, points, start frame, sample
    rate, samples), then each sample's float32 coordinates."""
    header = np.zeros(
        1, dtype=[("sig", "S12"), ("ver", "<i4"), ("n", "<i4"), ("start", "<f4"), ("rate", "<f4"), ("k", "<i4")]
    )
    header[0] = (b"POINTCACHE2\0", 1, frames.shape[1], start, 1.0, len(frames))
    path.write_bytes(header.tobytes() + frames.astype("<f4").tobytes())


def test_a_mesh_cache_gives_one_skeleton_keyed_over_the_frames(scene, tmp_path):
    """One mesh deformed by a Mesh Cache modifier reading a PC2 file of the three bends (the
    frames 1 to 3): one skeleton with a shape key per frame, keyed so that it plays the cache."""
    obj, poses = _limb("cached")
    obj.shape_key_clear()  # the poses come from the cache only
    path = tmp_path / "bends.pc2"
    _write_pc2(path, np.stack(poses), 1.0)
    mod = obj.modifiers.new("cache", "MESH_CACHE")
    mod.cache_format = "PC2"
    mod.filepath = str(path)
    mod.frame_start = 1.0
    scene.frame_start, scene.frame_end = 1, len(ANGLES)
    scene.frame_set(2)
    cached = []
    for f in range(1, len(ANGLES) + 1):  # the setup: each frame shows its pose as the cache stores it
        scene.frame_set(f)
        cached.append(_world(obj)[0])
        assert np.abs(cached[-1] - poses[f - 1]).max() < TOLERANCE, f
    scene.frame_set(2)
    select(obj)
    assert bpy.ops.point2skeleton.skeletonize_poses(reference=0) == {"FINISHED"}
    assert scene.frame_current == 2  # the scene goes back to its frame
    skeleton = bpy.data.objects["cached_skeleton"]
    keys = skeleton.data.shape_keys
    assert [kb.name for kb in keys.key_blocks] == ["Rest", "frame 1", "frame 2", "frame 3"]
    seq = _core(cached, _world(obj, evaluated=False)[1], reference=0)
    assert np.abs(_key_positions(skeleton) - seq.centers).max() < TOLERANCE
    _assert_plays(skeleton, [1, 2, 3], seq.centers)
    assert seq.centers[2][seq.centers[0][:, 2] > 0.4][:, 1].mean() < -0.3  # it follows the bend


def _group_weights(obj, names) -> np.ndarray:
    """``(V, B)``: each vertex's weight in the groups ``names``, read as a Geometry Nodes
    modifier reads them (a named attribute stored as a float attribute)."""
    group = bpy.data.node_groups.new("read weights", "GeometryNodeTree")
    group.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    group.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    inp, out = group.nodes.new("NodeGroupInput"), group.nodes.new("NodeGroupOutput")
    named = group.nodes.new("GeometryNodeInputNamedAttribute")
    named.data_type = "FLOAT"
    store = group.nodes.new("GeometryNodeStoreNamedAttribute")
    store.data_type, store.domain = "FLOAT", "POINT"
    store.inputs["Name"].default_value = "weight_read"
    group.links.new(inp.outputs[0], store.inputs["Geometry"])
    group.links.new(named.outputs["Attribute"], store.inputs["Value"])
    group.links.new(store.outputs["Geometry"], out.inputs[0])
    mod = obj.modifiers.new("read weights", "NODES")
    mod.node_group = group
    out_w = np.empty((len(obj.data.vertices), len(names)), dtype=np.float32)
    for b, name in enumerate(names):
        named.inputs["Name"].default_value = name
        evaluated = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        mesh = evaluated.to_mesh()
        mesh.attributes["weight_read"].data.foreach_get("value", out_w[:, b])
        evaluated.to_mesh_clear()
    obj.modifiers.remove(mod)
    return out_w


def test_the_rig_weights_are_written_as_they_are(scene):
    """Vertex groups from a weight matrix of smooth weights, repeated weights, zeros and a bone
    without weights: each group holds exactly the float32 weights (a group stores float32)."""
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16)
    obj = bpy.context.active_object
    n = len(obj.data.vertices)
    rng = np.random.default_rng(0)
    weights = rng.random((n, 5))
    weights[rng.random((n, 5)) < 0.4] = 0.0  # outside the bone's reach
    weights[:, 1] = np.round(weights[:, 1] * 4) / 4  # a few levels, shared by many vertices
    weights[: n // 3, 2] = 1.0
    weights[:, 4] = 0.0  # a bone that moves no vertex
    names = ["root", "levels", "rigid", "smooth", "none"]
    sequence = importlib.import_module(f"{MODULE}.point2skeleton_addon.blender.sequence")
    sequence.write_weights(obj, names, weights)
    assert [g.name for g in obj.vertex_groups] == names
    assert np.array_equal(_group_weights(obj, names), weights.astype(np.float32))
