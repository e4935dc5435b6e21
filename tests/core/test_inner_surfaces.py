"""The samples of a closed part inside another part are left out (``core.inner_surfaces``)."""

import numpy as np
import trimesh

from point2skeleton_addon.core import SkeletonizeOptions, skeletonize
from point2skeleton_addon.core.surface.inner_surfaces import face_parts, inner_samples, part_kinds
from point2skeleton_addon.core.surface.prepare import sample_surface
from tests.support.shapes import capsule_mesh, curve_share


def _sphere(center, radius: float, inwards: bool = False) -> trimesh.Trimesh:
    s = trimesh.creation.icosphere(3, radius=radius)
    s.apply_translation(center)
    return trimesh.Trimesh(s.vertices, s.faces[:, ::-1], process=False) if inwards else s


def _inner(mesh: trimesh.Trimesh, count: int = 6000):
    points, face = trimesh.sample.sample_surface(mesh, count, seed=0)
    part = face_parts(mesh.vertices, mesh.faces)
    kind = part_kinds(mesh.vertices, mesh.faces, part)
    inner = inner_samples(np.asarray(points), mesh.face_normals[face], part[face], kind, float(mesh.area))
    return np.asarray(points), part[face], inner


def test_the_samples_of_two_overlapping_balls_inside_each_other_are_inner():
    a, b = _sphere((-0.5, 0, 0), 1.0), _sphere((0.5, 0, 0), 1.0)
    points, part, inner = _inner(trimesh.util.concatenate([a, b]))
    other = np.where(part[:, None] == 0, [[0.5, 0, 0]], [[-0.5, 0, 0]])
    truly = np.linalg.norm(points - other, axis=1) < 1.0
    clear = np.abs(np.linalg.norm(points - other, axis=1) - 1.0) > 0.05  # off the intersection circle
    assert (inner == truly)[clear].all() and (inner == truly).mean() > 0.99


def test_parts_are_told_solid_cavity_wall_or_open():
    sheet = trimesh.Trimesh([[-2, -2, 0], [2, -2, 0], [2, 2, 0]], [[0, 1, 2]])
    mesh = trimesh.util.concatenate([_sphere((0, 0, 0), 1.0), _sphere((0, 0, 0), 0.8, True), sheet])
    part = face_parts(mesh.vertices, mesh.faces)
    assert np.array_equal(part_kinds(mesh.vertices, mesh.faces, part), [1, -1, 0])


def test_an_eyeball_inside_a_head_is_inner_and_a_ball_in_a_cavity_is_not():
    """An eyeball modelled inside the head: all its samples inner, the head's none. A rattle: a
    ball inside a hollow shell whose inner wall is wound into the cavity: nothing inner."""
    _, part, inner = _inner(trimesh.util.concatenate([_sphere((0, 0, 0), 1.0), _sphere((0.5, 0, 0), 0.3)]))
    assert inner[part == 1].all() and not inner[part == 0].any()
    rattle = trimesh.util.concatenate([_sphere((0, 0, 0), 1.0), _sphere((0, 0, 0), 0.8, True), _sphere((0, 0, 0), 0.3)])
    _, _, inner = _inner(rattle)
    assert not inner.any()


def test_an_open_parts_samples_inside_a_closed_part_are_inner():
    """A sheet through a ball (a cloth, a card): it has no inside of its own, so the ball's samples
    are not inner; the sheet's samples inside the ball are, and those outside it stay."""
    sheet = trimesh.Trimesh([[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]], [[0, 1, 2], [0, 2, 3]])
    points, part, inner = _inner(trimesh.util.concatenate([_sphere((0, 0, 0), 1.0), sheet]))
    on_sheet = part == part[np.abs(points[:, 0]).argmax()]  # the sheet reaches x = 2, the ball 1
    in_ball = np.linalg.norm(points, axis=1) < 1.0
    assert not inner[~on_sheet].any()
    edge = np.abs(np.linalg.norm(points, axis=1) - 1.0) < 0.05  # within the dipoles' softened core
    assert (inner[on_sheet & ~edge] == in_ball[on_sheet & ~edge]).all()


def test_a_wall_inside_a_box_does_not_split_its_skeleton():
    """A CAD export's box with one square face across its middle (an open part inside a closed
    one): the face's samples are inside the solid and left out; kept, they split the box into two
    cells (the skeleton's median radius 0.164 -> 0.113)."""
    box = trimesh.creation.box([2.0, 0.5, 0.5])
    wall = trimesh.Trimesh(
        [[0, -0.25, -0.25], [0, 0.25, -0.25], [0, 0.25, 0.25], [0, -0.25, 0.25]], [[0, 1, 2], [0, 2, 3]]
    )
    plain = skeletonize(box, options=SkeletonizeOptions(seed=0))
    walled = skeletonize(trimesh.util.concatenate([box, wall]), options=SkeletonizeOptions(seed=0))
    assert np.median(walled.radii) > 0.95 * np.median(plain.radii)


def test_a_body_split_at_its_seams_is_closed_and_its_eye_inner():
    """A glTF import splits a mesh's vertices at its UV seams: here a ball's left half has its
    own copies of every vertex. Read over positions across the seam (``seam_joins``), the ball is
    closed and the eye inside it is left out; read as two open halves, the eye kept all its
    samples."""
    body = trimesh.creation.icosphere(4, radius=1.0)
    faces = body.faces.copy()
    faces[body.triangles_center[:, 0] < 0] += len(body.vertices)  # the left half on copies: a seam at x = 0
    split = trimesh.Trimesh(np.vstack([body.vertices, body.vertices]), faces, process=False)
    eye = _sphere((0.5, 0, 0), 0.2)
    mesh = trimesh.util.concatenate([split, eye])
    points, _ = sample_surface(mesh.vertices, mesh.faces, 8000)
    assert not (np.linalg.norm(points - [0.5, 0, 0], axis=1) < 0.21).any()
    assert (np.abs(np.linalg.norm(points, axis=1) - 1.0) < 0.01).sum() > 7000  # the ball's samples stay


def test_a_cross_of_three_overlapping_capsules_is_three_curves():
    """Three capsules through one another along x, y and z, each a closed part of its own (an
    assembly, not a union): their surfaces inside each other are left out, and the skeleton is
    curves on the three axes (with those surfaces kept: 93 triangles and 26 % curve edges)."""
    parts = [capsule_mesh(0.2, 1.6) for _ in range(3)]
    parts[1].apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 0, 1]))
    parts[2].apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    cross = trimesh.util.concatenate(parts)
    points, _ = sample_surface(cross.vertices, cross.faces, 8000)
    assert len(points) < 7000  # about a fifth of the area is inside the other capsules
    skel = skeletonize(cross, options=SkeletonizeOptions(seed=0))
    off_axis = np.sort(np.abs(skel.centers), axis=1)[:, :2].max(1)  # distance from the nearest axis, roughly
    assert np.median(off_axis) < 0.02 and off_axis.max() < 0.2 / 2
    assert curve_share(skel) > 0.6 and len(skel.faces) < 30
