"""Rig from skeletal mesh: armatures on procedural shapes, posing, weights, Skin-modifier handoff."""

from __future__ import annotations

import bpy
import numpy as np
import pytest
from blender_helpers import mesh_object
from mathutils import Euler, Vector
from procedural import QUADRUPED, STICK_FIGURE, capsules, select, tube


def _vertices(obj, evaluated=False):
    src = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()) if evaluated else obj
    mesh = src.to_mesh()
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    src.to_mesh_clear()
    m = np.array(obj.matrix_world)
    return co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]


def _chains(armature):
    return {b.name.split(".")[0] for b in armature.data.bones}


def _junctions(armature):
    """Points where three or more chains end (a chain's first head or last tail)."""
    chains: dict[str, list] = {}
    for b in armature.data.bones:
        chains.setdefault(b.name.split(".")[0], []).append(b)
    ends = [
        tuple(np.round(end, 4))
        for bones in chains.values()
        for end in (min(bones, key=lambda b: b.name).head_local, max(bones, key=lambda b: b.name).tail_local)
    ]
    return {e for e in set(ends) if ends.count(e) >= 3}


def _rig(obj, **props):
    select(obj)
    assert bpy.ops.point2skeleton.armature(**props) == {"FINISHED"}
    return bpy.data.objects[f"{obj.name}_rig"]


@pytest.fixture
def figure(scene):
    return capsules("figure", STICK_FIGURE)


def test_stick_figure_gives_six_chains_at_two_junctions(figure):
    arm = _rig(figure)
    assert len(_chains(arm)) == 6
    assert len(_junctions(arm)) == 2


def test_stick_figure_is_parented_to_its_armature(figure):
    arm = _rig(figure)
    assert figure.parent == arm and any(m.type == "ARMATURE" and m.object == arm for m in figure.modifiers)


def test_stick_figure_poses_cleanly(figure):
    rest = _vertices(figure)
    arm = _rig(figure)
    diag = float(np.linalg.norm(rest.max(0) - rest.min(0)))
    # The right arm's chain is the one whose bone ends nearest the hand; rotate its first bone
    # (the upper arm, from the shoulder junction).
    hand_bone = min(arm.data.bones, key=lambda b: (b.tail_local - Vector((1.0, 0, 1.85))).length)
    upper = arm.pose.bones[hand_bone.name.split(".")[0] + ".000"]
    # Raise it: rotate about the world y axis (across the arm), written in the bone's own frame.
    axis = (arm.matrix_world.to_3x3() @ upper.bone.matrix_local.to_3x3()).inverted() @ Vector((0, 1, 0))
    upper.rotation_mode = "AXIS_ANGLE"
    upper.rotation_axis_angle = (-0.8, *axis)
    bpy.context.view_layer.update()
    moved = np.linalg.norm(_vertices(figure, evaluated=True) - rest, axis=1)
    hand = rest[:, 0] > 0.8
    legs = rest[:, 2] < 0.6
    belly = (np.abs(rest[:, 0]) < 0.17) & (rest[:, 2] > 1.0) & (rest[:, 2] < 1.5)
    assert np.median(moved[hand]) > 0.1 * diag
    assert moved[legs].max() < 0.01 * diag
    assert moved[belly].max() < 0.01 * diag  # the body does not follow the arm


def test_every_vertex_is_weighted_to_a_deforming_bone(figure):
    arm = _rig(figure)
    deform = {b.name for b in arm.data.bones if b.use_deform}
    groups = {g.index for g in figure.vertex_groups if g.name in deform}
    assert all(any(g.group in groups and g.weight > 0 for g in v.groups) for v in figure.data.vertices)
    assert arm["p2s_skinning"] in {"automatic", "radius"}


def test_radius_weights_fallback(figure):
    rest = _vertices(figure)
    arm = _rig(figure, skinning="RADIUS")
    assert arm["p2s_skinning"] == "radius"
    deform = {b.name for b in arm.data.bones}
    groups = {g.index for g in figure.vertex_groups if g.name in deform}
    assert all(any(g.group in groups and g.weight > 0 for g in v.groups) for v in figure.data.vertices)
    bone = arm.pose.bones[0]
    bone.rotation_mode = "XYZ"
    bone.rotation_euler = Euler((0.5, 0, 0))
    bpy.context.view_layer.update()
    assert np.abs(_vertices(figure, evaluated=True) - rest).max() > 0.01


def test_automatic_weights_path(scene):
    obj = capsules("rod", [((0, 0, 0), (2, 0, 0), 0.2)])
    arm = _rig(obj, skinning="AUTO")
    assert arm["p2s_skinning"] == "automatic"


def test_u_tube_gives_one_chain(scene):
    s = np.linspace(0, np.pi, 40)
    tube_obj = tube("u", np.column_stack([np.cos(s), np.zeros(40), -np.sin(s)]) * 1.0, 0.08)
    assert len(_chains(_rig(tube_obj))) == 1


def test_flat_plate_gets_a_bone_along_its_long_axis(scene):
    bpy.ops.mesh.primitive_cube_add()
    plate = bpy.context.active_object
    plate.name = "plate"
    plate.scale = (1.0, 0.35, 0.02)
    bpy.ops.object.transform_apply(scale=True)
    arm = _rig(plate)
    long = [b for b in arm.data.bones if abs((b.tail_local - b.head_local).normalized().x) > 0.8]
    assert long and sum(b.length for b in long) > 0.8


def test_quadruped_gives_one_chain_per_limb(scene):
    animal = capsules("animal", QUADRUPED)
    arm = _rig(animal)
    leaf_chains = {b.name.split(".")[0] for b in arm.data.bones if not b.children}
    assert len(leaf_chains) == 6  # four legs, the head and the tail


def test_skin_modifier_handoff(scene):
    obj = capsules("rod", [((0, 0, 0), (2, 0, 0), 0.2)])
    select(obj)
    assert bpy.ops.point2skeleton.skeletonize() == {"FINISHED"}
    skel = bpy.data.objects["rod_skeleton"]
    select(skel)
    assert bpy.ops.point2skeleton.skin_modifier() == {"FINISHED"}
    assert skel.modifiers["Skin"].type == "SKIN"
    r = np.empty(len(skel.data.vertices))
    skel.data.attributes["radius"].data.foreach_get("value", r)
    skin = np.empty(2 * len(r))
    skel.data.skin_vertices[0].data.foreach_get("radius", skin)
    np.testing.assert_allclose(skin.reshape(-1, 2), np.repeat(r[:, None], 2, 1), rtol=1e-6)
    roots = np.empty(len(r), dtype=bool)
    skel.data.skin_vertices[0].data.foreach_get("use_root", roots)
    assert roots.sum() >= 1
    before = set(bpy.data.objects)
    assert bpy.ops.object.skin_armature_create(modifier="Skin") == {"FINISHED"}
    assert any(o.type == "ARMATURE" for o in set(bpy.data.objects) - before)


def test_bad_skeletons_are_reported_and_leave_nothing(scene):
    lone = mesh_object("lonely_skeleton", np.eye(3) * 0.5)
    lone["p2s_source"] = "lonely"
    lone.data.attributes.new("radius", "FLOAT", "POINT")
    select(lone)
    before = set(bpy.data.objects)
    with pytest.raises(RuntimeError, match="no edges"):
        bpy.ops.point2skeleton.armature()
    assert set(bpy.data.objects) == before
    with pytest.raises(RuntimeError, match="no edges"):
        bpy.ops.point2skeleton.skin_modifier()
    empty = mesh_object("void_skeleton", np.empty((0, 3)))
    empty["p2s_source"] = "void"
    empty.data.attributes.new("radius", "FLOAT", "POINT")
    select(empty)
    with pytest.raises(RuntimeError, match="empty"):
        bpy.ops.point2skeleton.armature()
    assert set(bpy.data.objects) == before | {empty}
