"""Structural decomposition (``core.parts.segment``) on part-labelled unions of primitives, as
meshes and as bare clouds: the Rand Index error against the primitives, each primitive in one
part, the parts' kinds, every point labelled, labels stable under the seed, bad input refused,
and a real character's cloud normals (what the crease weights read)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from point2skeleton_addon.core.engine import skeletonize
from point2skeleton_addon.core.errors import InputError
from point2skeleton_addon.core.options import SkeletonizeOptions
from point2skeleton_addon.core.parts import SegmentOptions, segment
from point2skeleton_addon.core.parts.surface import cloud_normals, power_sphere
from point2skeleton_addon.core.skeleton.skeletal_mesh import SkeletalMesh
from tests.support.real import CHARACTERS
from tools.evaluate_parts import labelled_cloud, labelled_union, rand_error

# measured (tools/evaluate_parts.py), mesh / cloud: table 0.000 / 0.028, tree 0.000 / 0.029, mug 0.000 / 0.025,
# animal 0.000 / 0.118, figure 0.022 / 0.039. The mug is a thick solid cylinder (its skeleton: cones at its ends,
# an axis between) with a thin handle, whose caps are one part with its side (no crease between them); the
# animal's shoulders and hips are its body's, its legs grown up to the crease where they meet it; the figure's
# arm and leg, whose bare cloud's skeleton breaks in two, are one part each
MESH_BOUND = {"table": 0.04, "tree": 0.04, "mug": 0.07}
CLOUD_BOUND = {"table": 0.12, "tree": 0.12, "mug": 0.10, "animal": 0.18, "figure": 0.10}


@pytest.mark.parametrize("name", ["table", "tree", "mug"])
def test_union_mesh_parts_match_its_primitives(name):
    mesh, truth = labelled_union(name)
    parts = segment(mesh)
    assert parts.face_labels is not None and parts.vertex_labels is not None
    assert len(parts.face_labels) == len(mesh.faces) and len(parts.vertex_labels) == len(mesh.vertices)
    assert rand_error(truth, parts.face_labels, mesh.area_faces) <= MESH_BOUND[name]
    assert abs(len(np.unique(parts.face_labels)) - (truth.max() + 1)) <= 1


@pytest.mark.parametrize("name", ["table", "tree", "mug", "animal", "figure"])
def test_union_cloud_parts_match_its_primitives(name):
    points, truth = labelled_cloud(name)
    parts = segment(points)
    assert parts.point_labels is not None
    assert rand_error(truth, parts.point_labels) <= CLOUD_BOUND[name]
    assert abs(len(np.unique(parts.point_labels)) - (truth.max() + 1)) <= 1


@pytest.mark.parametrize(("name", "bound"), [("animal", 0.75), ("mug", 0.9)])
def test_each_primitive_of_a_bare_cloud_lies_in_one_part(name, bound):
    # a leg is the leg's up to the crease where it meets the body, not the body's shoulder's; a mug's side is
    # one part with its caps (measured: the least share is 0.83 on the animal, 0.98 on the mug)
    points, truth = labelled_cloud(name)
    parts = segment(points)
    assert parts.point_labels is not None
    for t in range(int(truth.max()) + 1):
        mine = parts.point_labels[truth == t]
        assert np.bincount(mine).max() >= bound * len(mine), (name, t)


def test_a_real_characters_cloud_normals_match_its_mesh():
    # the bare cloud's normals that the crease weights read: fitted to the neighbours, turned out by the skeleton
    path = CHARACTERS / "wolf" / "wolf-1.obj"
    if not path.is_file():
        pytest.skip(f"the real characters are not here ({path} is absent)")
    mesh = trimesh.load(path, force="mesh")
    assert isinstance(mesh, trimesh.Trimesh)
    points = np.asarray(mesh.vertices)[::4]
    truth = np.asarray(mesh.vertex_normals)[::4]
    skel = skeletonize(points)
    sphere = power_sphere(points, skel.centers, skel.radii)
    found = cloud_normals(points, points - skel.centers[sphere])
    cos = (found * truth).sum(1)
    assert np.allclose(np.linalg.norm(found, axis=1), 1.0)
    # measured 0.95 and 0.92; a random outward side agrees on half the points
    assert np.median(np.abs(cos)) > 0.9  # the tangent planes
    assert (cos > 0).mean() > 0.85  # and the side that is out


def test_plate_with_a_leg_is_one_sheet_and_one_curve():
    plate = trimesh.creation.box(extents=(1.6, 1.6, 0.06))
    leg = trimesh.creation.cylinder(radius=0.05, height=1.2, sections=24)
    leg.apply_translation((0, 0, -0.6))
    mesh = trimesh.boolean.union([plate, leg], engine="manifold")
    parts = segment(mesh)
    assert sorted(parts.kinds) == ["curve", "sheet"]
    assert parts.face_labels is not None
    low = mesh.triangles_center[:, 2] < -0.2
    curve = parts.kinds.index("curve")
    assert (parts.face_labels[low] == curve).mean() > 0.95  # the leg's faces are the curve's
    assert (parts.face_labels[~low & (np.abs(mesh.triangles_center[:, 2]) < 0.04)] != curve).mean() > 0.95


def test_every_point_is_labelled_strays_included():
    points, _ = labelled_cloud("table", 3000)
    strays = np.array([[5.0, 5.0, 5.0], [-4.0, 0.0, 3.0]])
    cloud = np.concatenate([points, strays])
    with pytest.warns(UserWarning, match="ignored 2 of 3002 points as strays"):  # left out of the skeleton
        parts = segment(cloud)
    assert parts.point_labels is not None and len(parts.point_labels) == len(cloud)
    assert parts.point_labels.min() >= 0 and parts.point_labels.max() < parts.count
    assert len(parts.skeleton_labels) == parts.skeleton.num_vertices


def test_labels_are_stable_under_the_seed():
    points, _ = labelled_cloud("table", 3000)
    a = segment(points, skeleton_options=SkeletonizeOptions(seed=0))
    b = segment(points, skeleton_options=SkeletonizeOptions(seed=0))
    c = segment(points, skeleton_options=SkeletonizeOptions(seed=1))
    assert a.point_labels is not None and b.point_labels is not None and c.point_labels is not None
    assert np.array_equal(a.point_labels, b.point_labels) and a.kinds == b.kinds
    assert rand_error(a.point_labels, c.point_labels) < 0.06  # another subsample: nearly the same parts


def test_granularity_gives_fewer_or_more_parts():
    points, _ = labelled_cloud("animal", 3000)
    skel = skeletonize(points)
    coarse = segment(points, skel, SegmentOptions(granularity=0.0))
    fine = segment(points, skel, SegmentOptions(granularity=1.0))
    assert coarse.count <= fine.count


def test_bad_input_is_refused():
    with pytest.raises(InputError):
        segment(np.array([[0.0, 0.0, np.nan]] * 10))
    with pytest.raises(InputError):
        segment(np.zeros((0, 3)))
    with pytest.raises(InputError):
        segment(np.zeros((10, 3)), SkeletalMesh(np.zeros((0, 3)), np.zeros(0)))
    with pytest.raises(InputError):
        SegmentOptions(granularity=2.0)


def _rod_through(body: trimesh.Trimesh, radius: float) -> trimesh.Trimesh:
    """``body`` with a rod of ``radius`` along x from -1 to 1 through it (a manifold union)."""
    rod = trimesh.creation.cylinder(radius=radius, height=2.0, sections=24)
    rod.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0, 1, 0)))
    return trimesh.boolean.union([body, rod], engine="manifold")


def test_a_tube_through_a_thin_plate_is_one_part():
    # a fuselage through its wing: the curve is cut where it meets the sheet, and joined again across it
    mesh = _rod_through(trimesh.creation.box(extents=(0.4, 2.4, 0.04)), 0.1)
    parts = segment(mesh)
    assert parts.face_labels is not None
    c = mesh.triangles_center
    front, back = parts.face_labels[c[:, 0] > 0.5], parts.face_labels[c[:, 0] < -0.5]
    tips = parts.face_labels[np.abs(c[:, 1]) > 0.6]
    assert np.bincount(front).argmax() == np.bincount(back).argmax()
    assert (front == np.bincount(front).argmax()).mean() > 0.9 and (back == np.bincount(front).argmax()).mean() > 0.9
    assert not np.isin(tips, front).any()  # the wing is a part of its own


def test_arms_either_side_of_a_thick_torso_stay_apart():
    # arms straight out (a T pose) face each other on one line, but through a torso far thicker than they are
    torso = trimesh.creation.cylinder(radius=0.3, height=1.4, sections=32)
    mesh = _rod_through(torso, 0.06)
    parts = segment(mesh)
    assert parts.face_labels is not None
    c = mesh.triangles_center
    left, right = parts.face_labels[c[:, 0] < -0.6], parts.face_labels[c[:, 0] > 0.6]
    torso_label = np.bincount(parts.face_labels[np.abs(c[:, 2]) > 0.5]).argmax()
    assert np.bincount(left).argmax() != np.bincount(right).argmax()
    assert torso_label not in (np.bincount(left).argmax(), np.bincount(right).argmax())


def _render_view():
    from tools.render_parts import _view

    return _view


def test_the_parts_picture_hides_the_labels_behind_a_surface():
    # a sampled front sheet (red) over a back one (blue), seen along +Z: every pixel the sheets cover shows the
    # front's colour, as an artist sees a surface (not the back's labels speckled through it)
    u, v = np.meshgrid(np.linspace(0, 1, 60), np.linspace(0, 1, 60))
    sheet = np.column_stack([u.ravel(), v.ravel(), np.zeros(u.size)])
    back = sheet * [0.9, 0.9, 1.0] + [0.05 + 0.5 / 59, 0.05 + 0.5 / 59, 0]  # within the front, in its gaps
    points = np.r_[sheet + [0, 0, 1.0], back]
    colors = np.r_[np.tile([1.0, 0, 0], (len(sheet), 1)), np.tile([0, 0, 1.0], (len(sheet), 1))]
    img = np.asarray(_render_view()(points, colors, (0, 1, 2))).astype(int)
    covered = img.sum(2) < 3 * 255
    blue = img[..., 2] > img[..., 0]
    assert covered.sum() > 0.5 * covered.size
    assert blue[covered].mean() == 0.0


def _coherence_of_mesh(mesh: trimesh.Trimesh, face_labels: np.ndarray) -> tuple[float, int]:
    from point2skeleton_addon.core.parts.surface import mesh_graph
    from tools.evaluate_parts import coherence

    samples, face = trimesh.sample.sample_surface(mesh, 5000, seed=0)[:2]
    speckle = coherence(np.asarray(samples), face_labels[face])[0]
    islands = coherence(np.asarray(mesh.triangles_center), face_labels, links=mesh_graph(mesh)[1])[1]
    return speckle, islands


@pytest.mark.skipif(not (CHARACTERS / "wolf" / "wolf-1.obj").is_file(), reason="the shared characters are absent")
def test_a_real_characters_parts_are_whole_patches():
    # each part of the wolf mesh lies in one patch of each of its three loose pieces at most, and few samples
    # carry a label their 8 nearest do not (measured: 2.9 %, 3 patches: the loose pieces)
    mesh = trimesh.load(CHARACTERS / "wolf" / "wolf-1.obj", force="mesh", process=False)
    assert isinstance(mesh, trimesh.Trimesh)
    parts = segment(mesh)
    assert parts.face_labels is not None
    speckle, islands = _coherence_of_mesh(mesh, parts.face_labels)
    assert speckle < 0.04 and islands <= 3


def _first_validation_cloud(category: str) -> np.ndarray:
    """The first ShapeNet validation cloud of ``category``, ``(N, 3)``; skips where the data is absent."""
    from tools import shapenet

    if not shapenet.DEFAULT_DATA.is_file():
        pytest.skip("the ShapeNet sample is absent")
    data = shapenet.load(shapenet.DEFAULT_DATA, "val")
    return data.points[int(np.flatnonzero(data.categories == category)[0])]


def test_a_shapenet_chairs_parts_are_whole_patches():
    # a bare validation chair: every part one patch, or two where one post runs from a leg up to an armrest
    # past the seat (measured: 0.6 % speckle, 2 patches)
    from tools.evaluate_parts import coherence

    points = _first_validation_cloud("chair")
    parts = segment(points)
    assert parts.point_labels is not None
    speckle, islands = coherence(points, parts.point_labels)
    assert speckle < 0.015 and islands <= 2


def test_a_shapenet_airplanes_wings_are_apart_from_its_fuselage():
    # a bare validation airplane whose skeleton is one sheet, thin wings run on into a thick fuselage: the
    # fuselage (the thick spheres) is a part of its own, the wing tips are another's
    points = _first_validation_cloud("airplane")
    parts = segment(points)
    assert parts.point_labels is not None
    span = np.abs(points[:, 0])  # the wings span x
    tips, axis = parts.point_labels[span > 0.6], parts.point_labels[span < 0.05]
    tip, body = np.bincount(tips).argmax(), np.bincount(axis).argmax()
    assert tip != body
    assert (tips == tip).mean() > 0.9 and (axis == body).mean() > 0.6


def test_a_wolfs_head_part_stops_above_its_forelegs():
    # the wolf (Y-up, facing +Z) has one foreleg whose thin spheres are one part with its thick body: its surface
    # is the body's part, not the head's, whose spheres end at the chest (the head's part once ran down the front
    # of that leg to the paw, at y = -3.47; measured now: no face of it below y = -0.80)
    path = CHARACTERS / "wolf" / "wolf-1.obj"
    if not path.is_file():
        pytest.skip(f"the real characters are not here ({path} is absent)")
    mesh = trimesh.load(path, force="mesh", process=False)
    assert isinstance(mesh, trimesh.Trimesh)
    parts = segment(mesh)
    assert parts.face_labels is not None
    center = np.asarray(mesh.triangles_center)
    head = parts.face_labels[int(np.argmax(center[:, 1]))]  # the part of the top of the head
    # the shoulder height: the underside of the chest on the midline between the forelegs (y = -1.15)
    between = (np.abs(center[:, 0]) < 0.1) & (center[:, 2] > 1.3) & (center[:, 2] < 1.9)
    shoulder = float(center[between, 1].min())
    mine = parts.face_labels == head
    assert center[mine, 1].min() > shoulder
