"""Rig from skeletal mesh: armatures on procedural shapes, posing, weights, Skin-modifier handoff."""

from __future__ import annotations

import importlib
import json
import re
from pathlib import Path

import bpy
import numpy as np
import pytest
from mathutils import Euler, Vector

from tests.support.blender import MODULE, mesh_object
from tests.support.procedural import QUADRUPED, STICK_FIGURE, capsules, select, tube


def _vertices(obj, evaluated=False):
    src = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()) if evaluated else obj
    mesh = src.to_mesh()
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    src.to_mesh_clear()
    m = np.array(obj.matrix_world)
    return co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]


def _chains(armature):
    """Chain names: the bones' roles (their generic names) without their ``.001`` numbers (``arm.L``, ``spine``)."""
    role = {v: k for k, v in json.loads(armature["p2s_roles"]).items()}
    return {re.sub(r"\.\d{3}$", "", role[b.name]) for b in armature.data.bones}


def _rig(obj, **props):
    props.setdefault("naming", "GENERIC")
    select(obj)
    assert bpy.ops.point2skeleton.armature(**props) == {"FINISHED"}
    return bpy.data.objects[f"{obj.name}_rig"]


@pytest.fixture
def figure(scene):
    return capsules("figure", STICK_FIGURE)


def test_stick_figure_gets_a_spine_and_mirrored_limbs(figure):
    arm = _rig(figure)
    assert _chains(arm) == {"spine", "arm.L", "arm.R", "leg.L", "leg.R"}
    bones = arm.data.bones
    assert bones["spine"].parent is None and bones["spine"].head_local.z < 1.3  # rooted at the hips
    for side in ("arm", "leg"):
        left, right = bones[f"{side}.L"], bones[f"{side}.R"]
        assert left.head_local.x > 0 and (left.head_local - Vector((-1, 1, 1)) * right.head_local).length < 1e-4
        assert left.parent.name.startswith("spine")


def test_stick_figure_is_parented_to_its_armature(figure):
    arm = _rig(figure)
    assert figure.parent == arm and any(m.type == "ARMATURE" and m.object == arm for m in figure.modifiers)


def test_running_it_again_replaces_the_rig(figure):
    first = _rig(figure).data
    count = len(bpy.data.armatures)
    arm = _rig(figure)
    assert [m.type for m in figure.modifiers] == ["ARMATURE"] and figure.modifiers[0].object == arm
    assert [o.name for o in bpy.data.objects if o.type == "ARMATURE"] == ["figure_rig"]
    assert len(bpy.data.armatures) == count and first not in set(bpy.data.armatures) - {arm.data}
    assert {g.name for g in figure.vertex_groups} == {b.name for b in arm.data.bones}


def test_stick_figure_poses_cleanly(figure):
    rest = _vertices(figure)
    arm = _rig(figure)
    diag = float(np.linalg.norm(rest.max(0) - rest.min(0)))
    upper = arm.pose.bones["arm.L"]  # the arm at +x
    # Raise it: rotate about the world y axis (across the arm), written in the bone's own frame.
    axis = (arm.matrix_world.to_3x3() @ upper.bone.matrix_local.to_3x3()).inverted() @ Vector((0, 1, 0))
    upper.rotation_mode = "AXIS_ANGLE"
    upper.rotation_axis_angle = (0.8, *axis)
    bpy.context.view_layer.update()
    moved = np.linalg.norm(_vertices(figure, evaluated=True) - rest, axis=1)
    hand = rest[:, 0] > 0.8
    legs = rest[:, 2] < 0.6
    other_arm = rest[:, 0] < -0.4
    belly = (np.abs(rest[:, 0]) < 0.15) & (rest[:, 2] > 1.0) & (rest[:, 2] < 1.6)
    assert np.median(moved[hand]) > 0.1 * diag
    assert moved[legs].max() < 0.005 * diag
    assert moved[other_arm].max() < 0.005 * diag
    assert np.mean(moved[belly] > 0.005 * diag) < 0.02  # the body does not follow the arm


def test_every_vertex_is_weighted_to_a_deforming_bone(figure):
    arm = _rig(figure)
    deform = {b.name for b in arm.data.bones if b.use_deform}
    groups = {g.index for g in figure.vertex_groups if g.name in deform}
    assert all(any(g.group in groups and g.weight > 0 for g in v.groups) for v in figure.data.vertices)
    assert arm["p2s_skinning"] in {"automatic", "surface"}
    assert 0.0 <= arm["p2s_heat_off_limb"] <= 1.0


def test_surface_weights(figure):
    rest = _vertices(figure)
    arm = _rig(figure, skinning="SURFACE")
    assert arm["p2s_skinning"] == "surface"
    bone = arm.pose.bones["leg.R"]
    bone.rotation_mode = "XYZ"
    bone.rotation_euler = Euler((0.5, 0, 0))
    bpy.context.view_layer.update()
    moved = np.linalg.norm(_vertices(figure, evaluated=True) - rest, axis=1)
    assert moved[(rest[:, 0] < -0.1) & (rest[:, 2] < 0.5)].max() > 0.05  # the right foot
    assert moved[rest[:, 2] > 1.2].max() < 0.01  # nothing above the hips


def test_automatic_weights_path(scene):
    obj = capsules("rod", [((0, 0, 0), (2, 0, 0), 0.2)])
    arm = _rig(obj, skinning="AUTO")
    assert arm["p2s_skinning"] in {"automatic", "surface"}


def test_u_tube_chains_reach_both_ends(scene):
    s = np.linspace(0, np.pi, 40)
    tube_obj = tube("u", np.column_stack([np.cos(s), np.zeros(40), -np.sin(s)]) * 1.0, 0.08)
    arm = _rig(tube_obj)
    tails = [b.tail_local for b in arm.data.bones if not b.children]
    for end in (Vector((1, 0, 0)), Vector((-1, 0, 0))):
        assert min((t - end).length for t in tails) < 0.2


def test_flat_meshes_give_a_rig_or_a_clean_error(scene):
    bpy.ops.mesh.primitive_plane_add()
    plane = bpy.context.active_object
    plane.name = "plane"
    select(plane)
    try:
        result = bpy.ops.point2skeleton.armature()
    except RuntimeError as e:
        assert "ReferenceError" not in str(e) and "Traceback" not in str(e)
        result = {"CANCELLED"}
    if result == {"CANCELLED"}:
        assert [o.name for o in bpy.data.objects] == ["plane"]
        assert "Skeletons" not in bpy.data.collections or bpy.data.collections["Skeletons"].objects
    else:
        assert bpy.data.objects["plane_rig"].type == "ARMATURE"


def test_skeletonize_refuses_its_own_output(figure):
    select(figure)
    assert bpy.ops.point2skeleton.skeletonize() == {"FINISHED"}
    select(bpy.data.objects["figure_skeleton"])
    with pytest.raises(RuntimeError, match="no mesh or point cloud"):
        bpy.ops.point2skeleton.skeletonize()
    assert "figure_skeleton_skeleton" not in bpy.data.objects


def test_quadruped_gets_four_legs_and_a_tail(scene):
    animal = capsules("animal", QUADRUPED)
    arm = _rig(animal)
    chains = _chains(arm)
    assert sum(c.startswith("leg") for c in chains) == 4
    assert "spine" in chains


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


def test_the_armature_operator_has_every_rig_setting(extension):
    """Its properties come from ``RigOptions``: each field, with its label, doc, default and limits."""
    options = importlib.import_module(f"{MODULE}.point2skeleton_addon.core.rig.options").RigOptions
    props = bpy.ops.point2skeleton.armature.get_rna_type().properties
    for f, s in options.settings():
        assert f.name in props, f.name
        p = props[f.name]
        assert (p.name, p.description) == (s.label, s.doc), f.name
        if p.type == "ENUM":
            assert p.default == f.default and set(dict(s.choices)) <= {i.identifier for i in p.enum_items}
        elif p.type == "BOOLEAN":
            assert p.default == f.default, f.name
        else:
            assert p.default == pytest.approx(f.default), f.name
            assert (p.hard_min, p.hard_max) == pytest.approx((s.min, s.max)), f.name


def test_rig_settings_reach_the_rig(figure):
    capped = _rig(figure, max_bones=6, limb_bones=1)
    assert 1 < len(capped.data.bones) <= 6
    center = _rig(figure, root="center").data.bones[0].head_local.z  # each run replaces the rig
    hips = _rig(figure).data.bones[0].head_local.z
    assert center > hips + 0.05


def test_too_few_bones_or_a_missing_root_vertex_are_cancelled_and_leave_nothing(figure):
    select(figure)
    before = set(bpy.data.objects)
    with pytest.raises(RuntimeError, match="max_bones=2"):
        bpy.ops.point2skeleton.armature(max_bones=2)
    assert set(bpy.data.objects) == before  # the skeleton made for the rig is removed too
    with pytest.raises(RuntimeError, match="Root Vertex 100000"):
        bpy.ops.point2skeleton.armature(root="vertex", root_vertex=100000)
    assert set(bpy.data.objects) == before


def test_the_figure_gets_rigify_names_on_its_own_sides(figure):
    """Rigify names by default, the character's left hand on +X (it faces -Y), the role of each
    bone and the orientation saved on the armature."""
    select(figure)
    assert bpy.ops.point2skeleton.armature() == {"FINISHED"}
    arm = bpy.data.objects["figure_rig"]
    names = {b.name for b in arm.data.bones}
    assert {"spine", "upper_arm.L", "forearm.R", "hand.L", "thigh.L", "shin.R"} <= names, names
    assert arm["p2s_orientation"] == "up +Z, facing -Y"
    roles = json.loads(arm["p2s_roles"])
    assert roles[max(r for r in roles if r.startswith("arm.L"))] == "hand.L"  # after the shoulder bone
    assert roles["arm.L"] == "shoulder.L"
    assert (arm.matrix_world @ arm.data.bones["hand.L"].tail_local).x > 0.5


def _group_weights(obj, name):
    g = obj.vertex_groups[name]
    out = np.zeros(len(obj.data.vertices))
    for v in obj.data.vertices:
        for e in v.groups:
            if e.group == g.index:
                out[v.index] = e.weight
    return out


def test_a_fixed_role_is_reapplied_and_the_weights_follow_the_names(figure):
    """The role mapping is saved with the armature: fix one role's name in p2s_roles and Apply
    Names renames that bone and its vertex group; a naming scheme can be applied the same way."""
    select(figure)
    assert bpy.ops.point2skeleton.armature() == {"FINISHED"}
    arm = bpy.data.objects["figure_rig"]
    hand = _group_weights(figure, "hand.L")
    assert hand.max() > 0.5
    roles = json.loads(arm["p2s_roles"])
    role = next(r for r, name in roles.items() if name == "hand.L")
    roles[role] = "palm.L"
    arm["p2s_roles"] = json.dumps(roles)
    select(arm)
    assert bpy.ops.point2skeleton.apply_names() == {"FINISHED"}
    names = {b.name for b in arm.data.bones}
    assert "palm.L" in names and "hand.L" not in names and "hand.R" in names
    assert "hand.L" not in figure.vertex_groups and np.allclose(_group_weights(figure, "palm.L"), hand)
    assert arm.data.bones["palm.L"]["p2s_role"] == role
    assert bpy.ops.point2skeleton.apply_names(naming="MIXAMO", mixamo_prefix=True) == {"FINISHED"}
    names = {b.name for b in arm.data.bones}
    assert {"mixamorig:Hips", "mixamorig:LeftHand", "mixamorig:RightForeArm"} <= names, names
    assert np.allclose(_group_weights(figure, "mixamorig:LeftHand"), hand)
    assert json.loads(arm["p2s_roles"])[role] == "mixamorig:LeftHand"
    assert (arm.matrix_world @ arm.data.bones["mixamorig:LeftHand"].tail_local).x > 0.5


def test_a_bad_role_mapping_is_refused_and_nothing_is_renamed(figure):
    select(figure)
    assert bpy.ops.point2skeleton.armature() == {"FINISHED"}
    arm = bpy.data.objects["figure_rig"]
    before = sorted(b.name for b in arm.data.bones)
    select(arm)
    for bad, message in (
        ({**json.loads(arm["p2s_roles"]), "arm.L.002": "hand.R"}, "two bones would be named hand.R"),
        ({"wing.L": "wing.L"}, "no bone with the role wing.L"),
        ("{not json", "not valid JSON"),
    ):
        arm["p2s_roles"] = bad if isinstance(bad, str) else json.dumps(bad)
        with pytest.raises(RuntimeError, match=message):
            bpy.ops.point2skeleton.apply_names()
        assert sorted(b.name for b in arm.data.bones) == before


def test_the_report_says_why_bone_heat_was_not_kept(figure):
    arm = _rig(figure, skinning="AUTO")
    off, note = arm["p2s_heat_off_limb"], arm["p2s_skinning_note"]
    if arm["p2s_skinning"] == "surface":
        assert off > 0.01 and note.startswith("bone heat ") and note.endswith("surface weights are used instead")
        assert re.search(r"(left \d+ of \d+ vertices unweighted|of [\d.]+ % of the vertices on another limb)", note), (
            note
        )
    else:
        assert off <= 0.01 and note == ""
    assert _rig(figure, skinning="SURFACE")["p2s_skinning_note"] == ""


@pytest.fixture
def rigify():
    import addon_utils

    if bpy.app.version < (4, 3):
        pytest.skip("the bpy 4.2 module crashes when it exits once Rigify has been enabled")
    if addon_utils.enable("rigify", default_set=True) is None:
        pytest.skip("this bpy module has no Rigify add-on")
    yield
    addon_utils.disable("rigify", default_set=True)


def test_a_rigify_metarig_on_the_figure_generates_a_control_rig(figure, rigify):
    """Rigify's human metarig sits on the rig's joints, and Rigify's Generate Rig makes the
    control rig from it, with deform bones where the rig's arms and legs are."""
    select(figure)
    assert bpy.ops.point2skeleton.armature() == {"FINISHED"}
    arm = bpy.data.objects["figure_rig"]
    select(arm)
    assert bpy.ops.point2skeleton.rigify_metarig() == {"FINISHED"}
    meta = bpy.data.objects["figure_rig_metarig"]
    ours, theirs = arm.data.bones, meta.data.bones
    for name in ("hand.L", "hand.R"):
        assert (theirs[name].tail_local - ours[name].tail_local).length < 1e-3, name
    leg = [ours["thigh.L"].head_local, *(ours[n].tail_local for n in ("thigh.L", "shin.L", "foot.L"))]
    knee = theirs["thigh.L"].tail_local  # on the rig's leg, between the hip and the ankle
    assert min((knee - (a + (b - a) * t)).length for a, b in zip(leg, leg[1:]) for t in np.linspace(0, 1, 21)) < 0.02
    assert (theirs["thigh.L"].head_local - ours["thigh.L"].head_local).length < 1e-3
    assert (theirs["upper_arm.L"].head_local - ours["upper_arm.L"].head_local).length < 1e-3
    assert theirs["hand.L"].tail_local.x > 0.5 and theirs["hand.R"].tail_local.x < -0.5
    assert (theirs["spine"].head_local - ours["spine"].head_local).length < 1e-3
    select(meta)
    assert bpy.ops.pose.rigify_generate() == {"FINISHED"}
    control = next(o for o in bpy.data.objects if o.type == "ARMATURE" and o not in (arm, meta))
    names = {b.name for b in control.data.bones}
    assert {"DEF-upper_arm.L", "DEF-forearm.R", "DEF-thigh.L", "DEF-shin.R", "DEF-spine"} <= names
    assert (control.data.bones["DEF-upper_arm.L"].head_local - ours["upper_arm.L"].head_local).length < 1e-3


def test_a_rigify_metarig_needs_a_biped_and_the_rigify_add_on(scene, rigify):
    quadruped = capsules("quadruped", QUADRUPED)
    select(quadruped)
    assert bpy.ops.point2skeleton.armature() == {"FINISHED"}
    arm = bpy.data.objects["quadruped_rig"]
    select(arm)
    before = set(bpy.data.objects)
    with pytest.raises(RuntimeError, match="a Rigify human metarig needs a biped's spine, arms and legs"):
        bpy.ops.point2skeleton.rigify_metarig()
    assert set(bpy.data.objects) == before
    import addon_utils

    addon_utils.disable("rigify", default_set=True)
    with pytest.raises(RuntimeError, match="enable the Rigify add-on"):
        bpy.ops.point2skeleton.rigify_metarig()
    assert set(bpy.data.objects) == before


CHARACTERS = Path(__file__).resolve().parents[3] / "shared" / "data" / "characters"


def test_a_dense_captured_dancer_is_weighted_everywhere_and_read_back_as_written(scene):
    """The captured dancer (20k triangles) subdivided once (60k quads, 120k triangles), rigged
    through the operator with bone heat: every vertex weighted to a deforming bone, and the
    weights read back in one evaluation (``vertex_group_weights``) are those Blender holds,
    vertex by vertex, with the object's modifiers as they were and nothing left behind."""
    rigging = importlib.import_module(f"{MODULE}.point2skeleton_addon.blender.rigging")
    path = CHARACTERS / "crane" / "mesh_0000.obj"
    if not path.exists():
        pytest.skip(f"no {path}")
    bpy.ops.wm.obj_import(filepath=str(path))
    obj = bpy.context.selected_objects[0]
    sub = obj.modifiers.new("subdivide", "SUBSURF")
    sub.levels = 1
    select(obj)
    bpy.ops.object.modifier_apply(modifier=sub.name)
    assert len(obj.data.polygons) == 60_000
    arm = _rig(obj, skinning="AUTO")
    names = [b.name for b in arm.data.bones]
    deform = np.array([b.use_deform for b in arm.data.bones])
    trees = len(bpy.data.node_groups)
    w = rigging.vertex_group_weights(obj, names)
    assert w.shape == (len(obj.data.vertices), len(names))
    assert ((w * deform).sum(1) > 0).all()
    assert np.array_equal(w, rigging._looped_weights(obj, names))
    assert [m.type for m in obj.modifiers] == ["ARMATURE"] and obj.modifiers[0].show_viewport
    assert len(bpy.data.node_groups) == trees
