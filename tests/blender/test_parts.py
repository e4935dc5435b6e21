"""Segment Parts on the installed extension: face sets, the part attribute and vertex groups of
a table mesh carry the core's labels; a point cloud gets a part and a colour attribute; bad
input is cancelled with nothing written; a second run replaces the first."""

from __future__ import annotations

import bpy
import numpy as np
import pytest

from tests.support.blender import mesh_object


def _box(lo, hi, offset):
    """Eight corners and six quads of an axis-aligned box, its vertex indices from ``offset``."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = [(x, y, z) for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)]
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return v, [tuple(offset + i for i in q) for q in quads]


def _table():
    """A top (2 x 1.2 x 0.08 at height 1) on four square legs that reach up to it."""
    boxes = [((-1.0, -0.6, 0.96), (1.0, 0.6, 1.04))]
    boxes += [((x - 0.06, y - 0.06, 0.0), (x + 0.06, y + 0.06, 0.96)) for x in (-0.85, 0.85) for y in (-0.45, 0.45)]
    verts, faces = [], []
    for lo, hi in boxes:
        v, f = _box(lo, hi, len(verts))
        verts += v
        faces += f
    return mesh_object("table", verts, faces)


def _face_ints(mesh, name):
    attr = mesh.attributes[name]
    out = np.empty(len(mesh.polygons), np.int32)
    attr.data.foreach_get("value", out)
    return out


def _activate(obj):
    for o in bpy.context.selected_objects:
        o.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj


@pytest.fixture
def table(scene):
    obj = _table()
    _activate(obj)
    return obj


def test_table_parts_are_face_sets_groups_and_labels(table, extension):
    assert bpy.ops.point2skeleton.segment_parts(materials=True) == {"FINISHED"}
    mesh = table.data
    part = _face_ints(mesh, "p2s_part")
    faces = _face_ints(mesh, ".sculpt_face_set")
    assert np.array_equal(faces, part + 1)
    groups = sorted(g.name for g in table.vertex_groups if g.name.startswith("p2s_part"))
    assert len(groups) == part.max() + 1 and 5 <= len(groups) <= 6  # the top, four legs (one split in two)
    assert sum(g.endswith("curve") for g in groups) >= 2
    z = np.array([mesh.vertices[p.vertices[0]].co.z for p in mesh.polygons])
    top = np.bincount(part[z > 0.97]).argmax()
    assert (part[z < 0.9] != top).all()  # the legs' faces are not the top's
    assert len([m for m in mesh.materials if m.name.startswith("p2s_part")]) == len(groups)
    index = np.empty(len(mesh.polygons), np.int32)
    mesh.polygons.foreach_get("material_index", index)
    assert all(mesh.materials[i].name == f"p2s_part_{p:02d}" for i, p in zip(index.tolist(), part.tolist()))
    # again, coarser: the previous groups and materials are replaced, not stacked
    assert bpy.ops.point2skeleton.segment_parts(granularity=0.0, materials=True) == {"FINISHED"}
    assert (
        len([g for g in table.vertex_groups if g.name.startswith("p2s_part")]) == _face_ints(mesh, "p2s_part").max() + 1
    )
    assert len([m for m in mesh.materials if m.name.startswith("p2s_part")]) == _face_ints(mesh, "p2s_part").max() + 1


def _point_labels(obj):
    labels = np.empty(len(obj.data.attributes["position"].data), np.int32)
    obj.data.attributes["p2s_part"].data.foreach_get("value", labels)
    return labels


def test_vertex_cloud_gets_part_and_colour_attributes(scene, extension):
    from tests.support.blender import capsule_points

    obj = mesh_object("cloud", capsule_points())
    _activate(obj)
    assert bpy.ops.point2skeleton.segment_parts() == {"FINISHED"}
    assert obj.data.attributes["p2s_part"].domain == "POINT"
    assert _point_labels(obj).min() >= 0
    assert obj.data.attributes["p2s_part_color"].data_type == "FLOAT_COLOR"


@pytest.mark.skipif(bpy.app.version < (4, 3, 0), reason="Blender 4.2 cannot convert a mesh to a point cloud")
def test_point_cloud_object(scene, extension):
    from tests.support.blender import capsule_points

    _activate(mesh_object("cloud", capsule_points(seed=1)))
    bpy.ops.object.convert(target="POINTCLOUD")
    cloud = bpy.context.active_object
    assert cloud.type == "POINTCLOUD"
    assert bpy.ops.point2skeleton.segment_parts() == {"FINISHED"}
    assert len(_point_labels(cloud)) == 3000


def test_bad_input_is_cancelled_with_nothing_written(scene, extension):
    obj = mesh_object("flat", np.zeros((5, 3)), [])
    _activate(obj)
    with pytest.raises(RuntimeError):
        bpy.ops.point2skeleton.segment_parts()
    assert obj.data.attributes.get("p2s_part") is None
    assert not obj.vertex_groups
